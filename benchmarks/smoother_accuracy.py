"""Speed and acceleration error of the smoothers on noisy positions (not a test).

Truth: the positions, speeds and accelerations of every vehicle of
``ngsim-i80-platoons`` (an EMD-smoothed reconstruction, consistent by construction).
White noise of standard deviation sigma is added to the positions (NGSIM-like
measurement noise), then speed and acceleration are estimated by raw differences
(``smoothing: none`` without measured speeds), Savitzky-Golay and the Kalman (RTS)
smoother, all through :func:`cpidlm.data.smoothing.smooth_positions`.

    CPIDLM_DATA=../shared/data python benchmarks/smoother_accuracy.py
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from cpidlm.data.readers import read_wide_platoons
from cpidlm.data.smoothing import smooth_positions


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--data-root", type=Path, default=Path(os.environ.get("CPIDLM_DATA", "data/raw"))
    )
    parser.add_argument("--noise", type=float, nargs="+", default=[0.3, 0.5, 1.0])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    platoons = read_wide_platoons(
        args.data_root / "ngsim-i80-platoons", negative_gaps="trim"
    ).platoons
    x = [p.x for p in platoons]
    v = np.concatenate([p.v.ravel() for p in platoons])
    a = np.concatenate([p.a.ravel() for p in platoons])
    rng = np.random.default_rng(args.seed)
    rows = []
    print(f"{sum(len(p.x) for p in platoons)} vehicle trajectories, {v.size} samples")
    print("| position noise (m) | method | speed RMSE (m/s) | acceleration RMSE (m/s^2) |")
    print("|---|---|---|---|")
    for sigma in args.noise:
        noisy = [xi + rng.normal(0.0, sigma, xi.shape) for xi in x]
        for method in ("none", "savgol", "kalman"):
            kw = {"position_noise": sigma} if method == "kalman" else {}
            est = [smooth_positions(xi, 0.1, method=method, **kw) for xi in noisy]
            ev = np.concatenate([e[1].ravel() for e in est]) - v
            ea = np.concatenate([e[2].ravel() for e in est]) - a
            row = {
                "noise_m": sigma,
                "method": "raw differences" if method == "none" else method,
                "speed_rmse": float(np.sqrt(np.mean(ev**2))),
                "accel_rmse": float(np.sqrt(np.mean(ea**2))),
            }
            rows.append(row)
            print(
                f"| {sigma} | {row['method']} | {row['speed_rmse']:.3f} | {row['accel_rmse']:.3f} |"
            )
    return rows


if __name__ == "__main__":
    main()
