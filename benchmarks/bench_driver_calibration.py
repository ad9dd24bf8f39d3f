"""Per-driver IDM calibration on the NGSIM I-80 pairs: sequential DIRECT + SLSQP against
the batched search (not a test).

    python benchmarks/bench_driver_calibration.py                      # both, in one run
    python benchmarks/bench_driver_calibration.py --part old --save old.json
    python benchmarks/bench_driver_calibration.py --part new --old-results old.json
    python benchmarks/bench_driver_calibration.py --part compare --old-results old.json \
        --new-results new.json          # the comparison of two saved runs

``old``: :func:`cpidlm.physics.calibration.calibrate_per_driver` (DIRECT, then SLSQP, one
driver after the other) on a seeded sample of drivers. ``new``:
:func:`cpidlm.physics.batch_calibration.calibrate_drivers_batched` on every driver and on
the same sample. Prints wall and CPU times (a shared machine stretches the wall time),
per-driver speed RMSE of both on the sample (median, and how many drivers the batched
search fits as well or better), and the load (``uptime``). Target (2-core CPU): the 120
drivers in <= 5 minutes, with speed RMSE no higher than DIRECT + SLSQP on the sample.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import torch

from cpidlm.calibrate import load_named_split
from cpidlm.physics.calibration import calibrate_per_driver
from cpidlm.physics.calibration_data import prepare_calibration_data


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return f"load average {os.getloadavg()}"


def run_old(data, sample: list[str], save: Path | None = None, resume: bool = False) -> dict:
    """DIRECT + SLSQP one driver after the other; the figures so far are written to ``save``
    after every driver (a slow machine may stop the run before the sample is done). With
    ``resume``, the drivers already in ``save`` are kept and the times add up."""
    up = _uptime()
    out: dict = {"elapsed_s": 0.0, "cpu_s": 0.0, "uptime_start": up, "drivers": {}}
    if resume and save is not None and save.exists():
        out = json.loads(save.read_text())["old"]
        out.setdefault("resumed", []).append(up)
        if "cpu_s" not in out:  # saved before CPU time was recorded
            out["cpu_s"], out["cpu_s_covers"] = 0.0, "the resumed parts only"
    todo = [d for d in sample if d not in out["drivers"]]
    print(f"[old] DIRECT + SLSQP on {len(todo)} of {len(sample)} drivers, one after the "
          f"other; {up}")  # fmt: skip
    start = time.perf_counter() - out["elapsed_s"]
    cpu = time.process_time() - out["cpu_s"]
    for driver in todo:
        rows = [i for i, ids in enumerate(data.follower_ids) if ids[0] == driver]
        for d, r in calibrate_per_driver(data.select(rows)).items():
            out["drivers"][d] = {
                "params": r.vector().tolist(),
                "rmse_speed": r.rmse_speed,
                "rmse_gap": r.rmse_gap,
                "elapsed_s": r.elapsed_s,
                "n_evaluations": r.n_evaluations,
            }
            print(f"[old] driver {d}: {r.elapsed_s:.1f} s, speed RMSE {r.rmse_speed:.4f} m/s",
                  flush=True)  # fmt: skip
        out["elapsed_s"] = time.perf_counter() - start
        out["cpu_s"] = time.process_time() - cpu
        out["uptime_end"] = _uptime()
        if save is not None:
            save.parent.mkdir(parents=True, exist_ok=True)
            save.write_text(json.dumps({"old": out}, indent=1) + "\n")
    per = [r["elapsed_s"] for r in out["drivers"].values()]
    print(
        f"[old] {out['elapsed_s']:.1f} s for {len(per)} drivers (median {np.median(per):.1f} s "
        f"per driver); {out['uptime_end']}"
    )
    return out


def run_new(data, sample: list[str]) -> dict:
    from cpidlm.physics.batch_calibration import calibrate_drivers_batched

    out = {}
    for name, drivers in (("all", None), ("sample", sample)):
        if drivers is None:
            sub = data
        else:
            rows = [i for i, ids in enumerate(data.follower_ids) if ids[0] in drivers]
            sub = data.select(rows)
        print(f"[new] batched search on {sub.n_units} drivers; {_uptime()}")
        start, cpu = time.perf_counter(), time.process_time()
        res = calibrate_drivers_batched(sub)
        elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
        out[name] = {
            "elapsed_s": elapsed,
            "cpu_s": cpu,
            "drivers": {
                d: {"params": r.vector().tolist(), "rmse_speed": r.rmse_speed,
                    "rmse_gap": r.rmse_gap}
                for d, r in res.items()
            },
            "uptime_end": _uptime(),
        }  # fmt: skip
        print(f"[new] {elapsed:.1f} s wall, {cpu:.1f} s CPU for {len(res)} drivers; "
              f"{out[name]['uptime_end']}")  # fmt: skip
    return out


def compare(old: dict, new: dict) -> None:
    drivers = sorted(old["drivers"])
    r_old = np.array([old["drivers"][d]["rmse_speed"] for d in drivers])
    r_new = np.array([new["sample"]["drivers"][d]["rmse_speed"] for d in drivers])
    r_all = np.array([new["all"]["drivers"][d]["rmse_speed"] for d in drivers])
    n_all = len(new["all"]["drivers"])
    per_old = np.median([old["drivers"][d]["elapsed_s"] for d in drivers])
    print("\nspeed RMSE (m/s) on the sample, per driver: old | new (sample run) | new (all run)")
    for d, a, b, c in zip(drivers, r_old, r_new, r_all, strict=True):
        print(f"  {d.split(':')[-1]:>6}  {a:.4f} | {b:.4f} | {c:.4f}")
    print(
        f"median speed RMSE: old {np.median(r_old):.4f}, new {np.median(r_new):.4f} m/s; new <= "
        f"old + 1e-4 on {(r_new <= r_old + 1e-4).sum()}/{len(drivers)} drivers, mean "
        f"difference {np.mean(r_new - r_old):+.4f} m/s"
    )
    print(
        f"wall time: old {old['elapsed_s']:.1f} s for {len(drivers)} drivers of the sample (median "
        f"{per_old:.1f} s per driver; x {n_all} drivers = {per_old * n_all / 60:.0f} min "
        f"extrapolated); new {new['all']['elapsed_s']:.1f} s for all {n_all}, "
        f"{new['sample']['elapsed_s']:.1f} s for the sample of {len(new['sample']['drivers'])}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="ngsim_i80_pairs")
    parser.add_argument("--sample", type=int, default=10, help="drivers the old path fits")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--part", choices=["both", "old", "new", "compare"], default="both")
    parser.add_argument("--old-results", type=Path, help="JSON of an earlier --part old run")
    parser.add_argument("--new-results", type=Path, help="JSON of an earlier --part new run")
    parser.add_argument("--save", type=Path, help="write the measured figures here (JSON)")
    parser.add_argument(
        "--resume", action="store_true", help="--part old: keep the drivers already in --save"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    platoons, source = load_named_split(args.data, "all")
    data = prepare_calibration_data(platoons, mode="pairs", source=source)
    drivers = sorted({ids[0] for ids in data.follower_ids})
    rng = np.random.default_rng(args.seed)
    sample = sorted(rng.choice(drivers, size=min(args.sample, len(drivers)), replace=False))
    print(f"{source}: {len(drivers)} drivers, sample of {len(sample)} (seed {args.seed})")
    record: dict = {"source": source, "sample": list(sample), "torch_threads": 1}
    if args.part in ("both", "old"):
        record["old"] = run_old(
            data, list(sample), args.save if args.part == "old" else None, args.resume
        )
    elif args.old_results:
        record["old"] = json.loads(args.old_results.read_text())["old"]
        print(
            f"[old] read from {args.old_results} (measured earlier: {record['old']['uptime_end']})"
        )
    if args.part in ("both", "new"):
        record["new"] = run_new(data, list(sample))
    elif args.new_results:
        record["new"] = json.loads(args.new_results.read_text())["new"]
    if "old" in record and "new" in record:
        compare(record["old"], record["new"])
    if args.save:
        args.save.parent.mkdir(parents=True, exist_ok=True)
        args.save.write_text(json.dumps(record, indent=1) + "\n")
        print(f"wrote {args.save}")


if __name__ == "__main__":
    main()
