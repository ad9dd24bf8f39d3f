"""Generate a synthetic raw NGSIM-layout CSV: a "15-minute I-80 period" of IDM traffic.

Each of ``--lanes`` lanes is one long column of heterogeneous IDM drivers
(:func:`cpidlm.physics.idm.idm_acceleration`, integrated with the package's
:func:`cpidlm.physics.rollout.euler_step`) behind a boundary vehicle that drives a
stop-and-go speed profile (Gaussian dips to 2-6 m/s every 60-150 s), so waves travel
upstream through the study area. Vehicles are recorded while their front bumper is in the
study area ``[0, L]``; ``L`` (at most 600 m; I-80's is about 500 m) is chosen so the file
has ``--rows`` rows. Like NGSIM, ``Preceding``/``Following`` name the vehicle ahead /
behind in the lane while it is in the study area (0 otherwise), ids are numbered in order
of entry, and the file is in feet (:func:`cpidlm.data.ngsim.write_ngsim_csv`).
Measurement noise (white; 5 cm on position, 0.1 m/s on speed, 0.3 m/s^2 on acceleration)
is added. No lane changes are simulated.

    python benchmarks/make_ngsim_like_csv.py --out outputs/ngsim_like.csv   # 1.2 M rows
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from tqdm import tqdm

from cpidlm.data.ngsim import write_ngsim_csv
from cpidlm.physics.idm import PARAM_NAMES, idm_acceleration
from cpidlm.physics.rollout import euler_step

DT = 0.1
MAX_SECTION = 600.0  # m: vehicles are recorded up to here, then the section is cut to size
PARAM_RANGES = {  # per-driver IDM parameters, SI
    "v0": (25.0, 32.0),
    "T": (1.0, 1.8),
    "a_max": (0.8, 1.6),
    "b": (1.5, 2.5),
    "s0": (1.5, 3.0),
}


def boundary_speed(t: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Speed (m/s) and acceleration (m/s^2) of a lane's boundary vehicle at times ``t``."""
    v = np.full_like(t, 13.0)
    a = np.zeros_like(t)
    centre = t[0] + rng.uniform(20.0, 60.0)
    while centre < t[-1] + 60.0:
        depth, width = rng.uniform(7.0, 11.0), rng.uniform(6.0, 10.0)
        bump = np.exp(-0.5 * ((t - centre) / width) ** 2)
        v -= depth * bump
        a += depth * bump * (t - centre) / width**2
        centre += rng.uniform(60.0, 150.0)
    return np.maximum(v, 0.5), np.where(v > 0.5, a, 0.0)


def simulate(
    lanes: int, vehicles_per_lane: int, seconds: float, warmup: float, seed: int
) -> pd.DataFrame:
    """Rows (lane, index in lane, frame, y, v, a, length) inside [0, MAX_SECTION] m."""
    rng = np.random.default_rng(seed)
    n_steps = int(round((seconds + warmup) / DT))
    t = DT * np.arange(n_steps) - warmup
    shape = (lanes, vehicles_per_lane)
    params = torch.tensor(
        np.stack([rng.uniform(*PARAM_RANGES[n], size=shape) for n in PARAM_NAMES], axis=-1)
    )
    truck = rng.random(shape) < 0.05
    length = np.where(truck, rng.uniform(10.0, 14.0, shape), rng.uniform(4.0, 5.2, shape))
    spacing = rng.uniform(20.0, 26.0, shape) + length
    spacing[:, 0] = 0.0
    x = torch.tensor(MAX_SECTION + 300.0 - np.cumsum(spacing, axis=1))
    v = torch.full(shape, 10.0, dtype=torch.float64)
    lead_v, lead_a = zip(*(boundary_speed(t, rng) for _ in range(lanes)), strict=True)
    lead_a = torch.tensor(np.stack(lead_a))
    v[:, 0] = torch.tensor(np.stack(lead_v)[:, 0])
    length_t = torch.tensor(length)
    record_from = int(round(warmup / DT))
    parts = []
    lane_idx, veh_idx = np.meshgrid(np.arange(lanes), np.arange(vehicles_per_lane), indexing="ij")
    steps = tqdm(range(n_steps), desc="simulating lanes", unit="step", unit_scale=True,
                 mininterval=1.0, disable=None)  # fmt: skip
    for step in steps:
        gap = x[:, :-1] - x[:, 1:] - length_t[:, :-1]
        acc = torch.empty(shape, dtype=torch.float64)
        acc[:, 0] = lead_a[:, step]
        acc[:, 1:] = idm_acceleration(v[:, 1:], v[:, :-1], gap, params[:, 1:])
        if step >= record_from:
            inside = ((x >= 0.0) & (x <= MAX_SECTION)).numpy()
            if inside.any():
                parts.append(
                    (
                        lane_idx[inside],
                        veh_idx[inside],
                        np.full(int(inside.sum()), step - record_from + 1),
                        x.numpy()[inside],
                        v.numpy()[inside],
                        acc.numpy()[inside],
                    )
                )
        x, v, _ = euler_step(x, v, acc, DT)
    if not parts:
        raise SystemExit(
            "error: no vehicle entered the study area during the recorded period (the first "
            f"60 s warm the traffic up): give more --vehicles-per-lane than {vehicles_per_lane}"
        )
    cols = [np.concatenate(c) for c in zip(*parts, strict=True)]
    rows = pd.DataFrame(dict(zip(("lane", "k", "frame", "y", "v", "a"), cols, strict=True)))
    rows["length"] = length[rows["lane"], rows["k"]]
    if (rows["k"] == vehicles_per_lane - 1).any():
        print("note: the last vehicle of a lane entered the study area; traffic ran out")
    return rows


def to_raw(rows: pd.DataFrame, section: float, seed: int) -> pd.DataFrame:
    """Cut to [0, section], number the vehicles by entry, link Preceding/Following, add noise."""
    rows = rows[rows["y"] <= section].reset_index(drop=True)
    veh = rows["lane"].to_numpy() * 100_000 + rows["k"].to_numpy()
    first = rows.groupby(veh)["frame"].transform("min").to_numpy()
    # NGSIM numbers vehicles as they enter: by first frame, then downstream first
    at_entry = rows["frame"].to_numpy() == first
    order = pd.DataFrame(
        {"first": first[at_entry], "y": rows["y"].to_numpy()[at_entry]}, index=veh[at_entry]
    )
    order = order.sort_values(["first", "y"], ascending=[True, False])
    number = pd.Series(np.arange(1, len(order) + 1), index=order.index)
    ids = number.reindex(veh).to_numpy()
    key = pd.Series(ids, index=pd.MultiIndex.from_arrays([veh, rows["frame"].to_numpy()]))

    def neighbour(offset: int) -> np.ndarray:
        found = key.reindex(pd.MultiIndex.from_arrays([veh + offset, rows["frame"].to_numpy()]))
        return found.fillna(0).to_numpy(dtype=np.int64)

    prec, foll = neighbour(-1), neighbour(+1)
    rng = np.random.default_rng(seed + 1)
    n = len(rows)
    name = np.array([f"sim:{i}" for i in range(int(ids.max()) + 1)], dtype=object)
    raw = pd.DataFrame(
        {
            "vehicle_id": name[ids],
            "frame": rows["frame"].to_numpy(),
            "t": rows["frame"].to_numpy() * DT,
            "y": rows["y"].to_numpy() + rng.normal(0.0, 0.05, n),
            "v": np.maximum(rows["v"].to_numpy() + rng.normal(0.0, 0.1, n), 0.0),
            "a": rows["a"].to_numpy() + rng.normal(0.0, 0.3, n),
            "lane": rows["lane"].to_numpy() + 1,
            "preceding": np.where(prec > 0, name[prec], None),
            "following": np.where(foll > 0, name[foll], None),
            "length": rows["length"].to_numpy(),
        }
    )
    return raw


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("ngsim_like_i80.csv"))
    parser.add_argument("--rows", type=int, default=1_200_000, help="rows of the file")
    parser.add_argument("--lanes", type=int, default=6)
    parser.add_argument("--seconds", type=float, default=900.0, help="recorded period, s")
    parser.add_argument("--vehicles-per-lane", type=int, default=520)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    start = time.perf_counter()
    torch.set_num_threads(1)
    with torch.no_grad():
        rows = simulate(args.lanes, args.vehicles_per_lane, args.seconds, 60.0, args.seed)
    if len(rows) < args.rows:
        raise SystemExit(
            f"only {len(rows)} rows within {MAX_SECTION} m: raise --vehicles-per-lane or --lanes"
        )
    print(f"simulated {len(rows)} rows in {time.perf_counter() - start:.0f} s", flush=True)
    section = float(np.sort(rows["y"].to_numpy())[args.rows - 1])
    raw = to_raw(rows, section, args.seed)
    print(f"writing {len(raw)} rows to {args.out} (NGSIM layout, feet)", flush=True)
    write_ngsim_csv(raw, args.out)
    n_veh = raw["vehicle_id"].nunique()
    print(
        f"{args.out}: {len(raw)} rows, {n_veh} vehicles, {args.lanes} lanes, study area "
        f"{section:.0f} m, {args.seconds:.0f} s, mean speed {raw['v'].mean():.1f} m/s, "
        f"{time.perf_counter() - start:.1f} s"
    )
    return args.out


if __name__ == "__main__":
    main()
