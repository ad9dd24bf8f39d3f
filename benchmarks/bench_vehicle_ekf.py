"""Speed of one vehicle-state EKF step (not a test): predict + correct for a batch.

    python benchmarks/bench_vehicle_ekf.py [--batch 1000] [--repeats 15] [--threads 1]

One step = the filter model integrated over the 20 ms sampling step (4 semi-implicit
sub-steps), the Jacobians by autograd and their discretisation, the covariance
prediction, and the correction with the full-state measurement. Reported for the plain
EKF (5 states) and the adaptive one (5 states + 3 tyre scales), Fiala tyres, as the
median and best of the repeats, with the machine load from ``uptime``.
"""

from __future__ import annotations

import argparse
import subprocess
import time

import numpy as np
import torch

from cpidlm.vehicle.filter import FULL, FilterModel, VehicleEKF, channel_mask
from cpidlm.vehicle.params import TyreParams, VehicleParams


def make_filter(batch: int, adaptive: bool) -> tuple[VehicleEKF, torch.Tensor, torch.Tensor]:
    gen = torch.Generator().manual_seed(0)
    f64 = torch.float64
    veh = VehicleParams()
    adapt = ("cy_f", "cy_r", "mu") if adaptive else ()
    model = FilterModel(
        veh, TyreParams().tensor(batch), torch.ones(batch, dtype=torch.bool), 0.02, 4, adapt=adapt
    )
    speed = 10.0 + 15.0 * torch.rand(batch, generator=gen, dtype=f64)
    x0 = torch.stack(
        [
            speed,
            torch.zeros_like(speed),
            0.05 * torch.ones_like(speed),
            speed / veh.wheel_radius,
            speed / veh.wheel_radius,
        ],
        -1,
    )
    ekf = VehicleEKF(
        model,
        x0,
        torch.tensor([0.01, 0.01, 1e-4, 1.0, 1.0], dtype=f64),
        torch.full((5,), 1e-3, dtype=f64),
        torch.tensor([10.0, 1e-4, 0.0], dtype=f64),
        torch.tensor([0.0376, 0.0376, 3.76e-5, 3.76, 3.76, 1e-3], dtype=f64),
        channel_mask(FULL, batch),
        param_var0=0.1 if adaptive else 0.0,
        param_process_var=1e-7 if adaptive else 0.0,
    )
    u = torch.stack(
        [300.0 * torch.ones_like(speed), 0.02 * torch.ones_like(speed), torch.zeros_like(speed)], -1
    )
    y = torch.cat([x0, torch.zeros(batch, 1, dtype=f64)], -1) + 0.1 * torch.randn(
        batch, 6, generator=gen, dtype=f64
    )
    return ekf, u, y


def bench(batch: int, repeats: int, adaptive: bool) -> tuple[float, float]:
    ekf, u, y = make_filter(batch, adaptive)

    def one_step() -> None:
        ekf.predict(u)
        ekf.correct(y, u)

    one_step()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        one_step()
        times.append(time.perf_counter() - start)
    return float(np.median(times)), float(min(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"load before: {load}")
    for adaptive in (False, True):
        med, best = bench(args.batch, args.repeats, adaptive)
        kind = "adaptive EKF (8 states)" if adaptive else "EKF (5 states)"
        print(
            f"{kind}: one step for {args.batch} vehicles: median {med * 1e3:.1f} ms, "
            f"best {best * 1e3:.1f} ms ({args.repeats} repeats, {args.threads} thread)"
        )
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"load after: {load}")


if __name__ == "__main__":
    main()
