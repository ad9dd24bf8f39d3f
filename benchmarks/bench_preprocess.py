"""Benchmark of the raw NGSIM path: CSV -> raw table -> platoons -> smoothing -> windows -> cache.

It runs the pipeline a user runs (:func:`cpidlm.data.datamodule.prepare_data` with the
``load_ngsim_platoons`` loader, then the windows of every split) and measures wall time
per stage, rows per second end to end and peak resident memory
(``resource.getrusage(RUSAGE_SELF).ru_maxrss``, which includes the interpreter, NumPy,
pandas and torch). Targets: 1.2 M rows in under 60 s, peak memory under 4 GB.

    python benchmarks/make_ngsim_like_csv.py --out outputs/ngsim_like.csv
    python benchmarks/bench_preprocess.py outputs/ngsim_like.csv

Stages:

1. ``read+extract+smooth+split+cache``: ``prepare_data`` reads the CSV
   (:func:`cpidlm.data.ngsim.read_ngsim`: feet -> SI, checks), extracts platoons
   (:func:`cpidlm.data.extraction.extract_platoons`, Savitzky-Golay per vehicle), splits
   them by vehicle groups, fits the normaliser and writes the cache entry (fingerprint of
   the CSV's content and the settings).
2. ``windows``: pair windows (stride 1) of the training split and platoon windows (stride 5)
   of validation and test, P = 50, F = 50, each saved into the cache entry.
3. ``cache hit``: the same call again reads everything back from the cache.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cpidlm.data.datamodule import prepare_data


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far, MB (Linux reports KiB, macOS bytes)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024 * 1024) if sys.platform == "darwin" else peak / 1024


def run(args: argparse.Namespace) -> dict:
    baseline = peak_rss_mb()
    data_cfg = {
        "name": "ngsim-like",
        "history": 50,
        "loader": {
            "_target_": "cpidlm.data.extraction.load_ngsim_platoons",
            "path": str(args.csv.resolve()),  # the loader reads relative paths from the data root
            "period": "sim",
            "min_vehicles": args.min_vehicles,
            "min_duration": args.min_duration,
            "smoothing": args.smoothing,
            "smoothing_kwargs": {"window": args.window},
            "max_overlap": args.max_overlap,
        },
        "split": {"method": "groups", "fractions": [0.6, 0.2, 0.2], "seed": 0, "weight": "steps"},
    }
    times: dict[str, float] = {}
    start = clock = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        times[name] = now - clock
        clock = now

    data = prepare_data(data_cfg, cache_root=args.cache)
    lap("read+extract+smooth+split+cache")
    pair = data.windows("train", 50, 1, "pair")
    platoon = {s: data.windows(s, 50, 5, "platoon") for s in ("val", "test")}
    lap("windows")
    total = time.perf_counter() - start
    again = prepare_data(data_cfg, cache_root=args.cache)
    back = again.windows("train", 50, 1, "pair")
    lap("cache hit")
    assert len(back) == len(pair), "cache round trip lost windows"
    platoons = [p for split in data.splits.values() for p in split]
    sizes = np.bincount([p.n_vehicles for p in platoons])
    rows = sum(1 for _ in open(args.csv)) - 1
    return {
        "rows": rows,
        "platoons": len(platoons),
        "platoon_sizes": {int(n): int(c) for n, c in enumerate(sizes) if c},
        "vehicles_in_platoons": len({v for p in platoons for v in p.vehicle_ids}),
        "train_pair_windows": len(pair),
        "val_test_platoon_windows": {s: len(w) for s, w in platoon.items()},
        "seconds": {k: round(v, 2) for k, v in times.items()},
        "total_seconds": round(total, 2),
        "rows_per_second": round(rows / total),
        "peak_rss_mb": round(peak_rss_mb()),
        "rss_after_imports_mb": round(baseline),
        "cache": str(data.cache_dir),
    }


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv", type=Path, help="NGSIM-layout CSV (make_ngsim_like_csv.py)")
    parser.add_argument("--cache", type=Path, default=None, help="cache root (default: temp)")
    parser.add_argument("--min-vehicles", type=int, default=2)
    parser.add_argument("--min-duration", type=float, default=15.0)
    parser.add_argument("--smoothing", default="savgol", choices=["none", "savgol", "kalman"])
    parser.add_argument("--window", type=float, default=2.1, help="Savitzky-Golay window, s")
    parser.add_argument("--max-overlap", type=float, default=0.5)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        if args.cache is None:
            args.cache = Path(tmp)
        out = run(args)
    for key, value in out.items():
        print(f"{key:>22}: {value}")
    ok = out["total_seconds"] < 60 and out["peak_rss_mb"] < 4096
    print("targets (< 60 s, < 4 GB):", "met" if ok else "NOT met")
    return out


if __name__ == "__main__":
    main()
