"""Inference latency and throughput of a model (default CPIDLM), not a timed test.

Single window: one 6-vehicle platoon, 5 s of history (P = 50), 50 steps ahead, batch 1,
one CPU thread (the real-time budget at 10 Hz is 100 ms; target 10 ms). Batched: 1,024
platoon windows at once. Weights are untrained: latency does not depend on their values.

    python benchmarks/bench_inference.py [--model cpidlm] [--repeats 50]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from cpidlm.data.synthetic import generate_platoons
from cpidlm.data.windows import Normalizer, make_windows
from cpidlm.training.runs import build_model

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "model"


def measure(model, batch, repeats: int) -> list[float]:
    with torch.inference_mode():
        for _ in range(3):
            model(batch)
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            model(batch)
            times.append(time.perf_counter() - start)
    return times


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="cpidlm")
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--batch", type=int, default=1024)
    args = parser.parse_args(argv)
    platoons = generate_platoons(n_platoons=40, duration=60.0, seed=0).platoons
    windows = make_windows(platoons, history=50, future=50, stride=5, kind="platoon")
    cfg = OmegaConf.to_container(OmegaConf.load(CONFIGS / f"{args.model}.yaml"))
    model = build_model(cfg, dt=0.1, normalizer=Normalizer.fit(platoons)).eval()

    torch.set_num_threads(1)
    single = measure(model, windows.gather([0]), args.repeats)
    index = np.arange(min(args.batch, len(windows)))
    batch = windows.gather(index)
    threads = torch.get_num_threads()
    one_thread_batched = measure(model, batch, max(3, args.repeats // 10))
    torch.set_num_threads(2)
    two_thread_batched = measure(model, batch, max(3, args.repeats // 10))
    out = {
        "model": args.model,
        "single_window_ms_median": 1e3 * statistics.median(single),
        "single_window_ms_p90": 1e3 * float(np.percentile(single, 90)),
        "batch": len(index),
        "batched_ms_1_thread": 1e3 * statistics.median(one_thread_batched),
        "batched_windows_per_s_1_thread": len(index) / statistics.median(one_thread_batched),
        "batched_windows_per_s_2_threads": len(index) / statistics.median(two_thread_batched),
        "threads_single": threads,
    }
    for key, value in out.items():
        print(f"{key:>32}: {value:.2f}" if isinstance(value, float) else f"{key:>32}: {value}")
    return out


if __name__ == "__main__":
    main()
