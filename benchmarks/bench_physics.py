"""Throughput of the physics core (not a test): platoon rollout, EKF updates, smoother.

    python benchmarks/bench_physics.py [--threads 2] [--repeats 20]

Prints wall-clock figures; targets (2-core CPU): 1,024 six-vehicle platoons rolled 50
steps in < 50 ms; >= 20,000 EKF updates per second (batched filters, each driver's
update counted); Kalman smoothing of 1.2 million samples in a few seconds.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from cpidlm.estimation.ekf import ConstrainedIDMEKF, EKFConfig
from cpidlm.estimation.kalman_smoother import kalman_smooth
from cpidlm.physics.rollout import PlatoonState, idm_accel_fn, rollout


def _best_of(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times), float(np.median(times))


def bench_rollout(batch: int, n_vehicles: int, steps: int, repeats: int, varying: bool):
    dt = 0.1
    gen = torch.Generator().manual_seed(0)
    x0 = torch.arange(n_vehicles, 0, -1, dtype=torch.float32)[None].repeat(batch, 1) * 20.0
    v0 = 8.0 + torch.rand(batch, n_vehicles, generator=gen) * 4.0
    state = PlatoonState(
        x=x0, v=v0, a=torch.zeros(batch, n_vehicles), length=torch.full((batch, n_vehicles), 4.5)
    )
    t = torch.arange(1, steps + 1, dtype=torch.float32) * dt
    lv = (v0[:, :1] + torch.sin(t)[None]).clamp(min=0)
    lx = x0[:, :1] + torch.cumsum(lv * dt, dim=1)
    la = torch.cos(t)[None].repeat(batch, 1)
    shape = (batch, n_vehicles - 1, steps, 5) if varying else (batch, n_vehicles - 1, 5)
    params = torch.tensor([25.0, 1.4, 1.2, 2.0, 2.0]).expand(shape).contiguous()
    fn = idm_accel_fn(params)

    def run():
        with torch.inference_mode():
            rollout(fn, state, lx, lv, la, dt)

    return _best_of(run, repeats)


def bench_ekf(n_filters: int, n_updates: int, iterations: int):
    rng = np.random.default_rng(0)
    cfg = EKFConfig(iterations=iterations)
    lo, hi = cfg.bounds.low_numpy(), cfg.bounds.high_numpy()
    ekf = ConstrainedIDMEKF(lo + (hi - lo) * rng.uniform(0.2, 0.8, (n_filters, 5)), cfg)
    obs = [
        torch.tensor(rng.uniform(lo_, hi_, (n_updates + 1, n_filters)))
        for lo_, hi_ in ((3, 15), (3, 15), (5, 40))
    ]
    v, vl, gap = obs
    dt = torch.tensor(rng.uniform(0.1, 1.0, (n_updates, n_filters)))
    with torch.no_grad():
        ekf.update(v[0], vl[0], gap[0], v[1], vl[1], gap[1], dt[0])  # warm-up
        start = time.perf_counter()
        for k in range(1, n_updates):
            ekf.update(v[k - 1], vl[k - 1], gap[k - 1], v[k], vl[k], gap[k], dt[k])
        elapsed = time.perf_counter() - start
    return (n_updates - 1) * n_filters / elapsed


def bench_smoother(n_vehicles: int, n_samples: int):
    rng = np.random.default_rng(0)
    x = np.cumsum(rng.uniform(0.5, 1.5, (n_vehicles, n_samples)), axis=1)
    x += rng.normal(0, 0.5, x.shape)
    start = time.perf_counter()
    for row in x:
        kalman_smooth(row, 0.1)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1: project default)")
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    for varying in (False, True):
        best, median = bench_rollout(1024, 6, 50, args.repeats, varying)
        kind = "time-varying (B, 5, 50, 5)" if varying else "constant (B, 5, 5)"
        print(
            f"IDM platoon rollout, 1024 x 6 vehicles x 50 steps, float32, {kind} params: "
            f"best {best * 1e3:.1f} ms, median {median * 1e3:.1f} ms (target < 50 ms)"
        )
    for n_filters, iterations in ((1000, 1), (1000, 3), (10000, 3)):
        rate = bench_ekf(n_filters, 50, iterations)
        print(
            f"EKF, {n_filters} filters batched, {iterations} Gauss-Newton iteration(s), "
            f"float64: {rate:,.0f} updates/s (target >= 20,000)"
        )
    elapsed = bench_smoother(1200, 1000)
    print(f"Kalman smoother, 1,200 vehicles x 1,000 samples (1.2 M): {elapsed:.2f} s")


if __name__ == "__main__":
    main()
