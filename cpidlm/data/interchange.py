"""The interchange format every command accepts: one long table, CSV or parquet.

One row per vehicle and time step, SI units, dt = 0.1 s:

=============  ======================================================================
column         meaning
=============  ======================================================================
platoon_id     name of the platoon (a pair is a platoon of two)
vehicle_id     vehicle id, unique across the file
position       0 for the platoon leader, then 1, 2, ... front to back
t              time, s (the same steps for every vehicle of a platoon)
x              front-bumper position along the lane, m (increasing in travel direction)
v              speed, m/s
a              acceleration, m/s^2
length         vehicle length, m
lane           lane id (integer; may be empty)
=============  ======================================================================
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.data.quality import GapPolicy, apply_gap_policy
from cpidlm.data.readers import check_time_column
from cpidlm.data.report import LoadReport, LoadResult
from cpidlm.data.units import DEFAULT_DT

COLUMNS: tuple[str, ...] = (
    "platoon_id",
    "vehicle_id",
    "position",
    "t",
    "x",
    "v",
    "a",
    "length",
    "lane",
)
_NUMERIC = ("position", "t", "x", "v", "a", "length")


def to_frame(platoons: list[Platoon]) -> pd.DataFrame:
    """Platoons as one long interchange table (columns :data:`COLUMNS`)."""
    parts = []
    for p in platoons:
        n, steps = p.n_vehicles, p.n_steps
        parts.append(
            pd.DataFrame(
                {
                    "platoon_id": p.platoon_id,
                    "vehicle_id": np.repeat(np.array(p.vehicle_ids, dtype=object), steps),
                    "position": np.repeat(np.arange(n), steps),
                    "t": np.tile(np.round(p.time, 6), n),
                    "x": p.x.ravel(),
                    "v": p.v.ravel(),
                    "a": p.a.ravel(),
                    "length": np.repeat(p.length, steps),
                    "lane": pd.array([p.lane] * (n * steps), dtype="Int64"),
                }
            )
        )
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=list(COLUMNS))


def write_interchange(platoons: list[Platoon], path: str | Path) -> Path:
    """Write platoons to ``path`` (``.csv`` or ``.parquet``)."""
    path = Path(path)
    df = to_frame(platoons)
    if path.suffix == ".parquet":
        df.to_parquet(path, index=False)
    elif path.suffix == ".csv":
        df.to_csv(path, index=False)
    else:
        raise ValueError(f"{path}: interchange files end in .csv or .parquet")
    return path


def read_interchange(
    path: str | Path,
    dt: float = DEFAULT_DT,
    negative_gaps: GapPolicy = "error",
    min_steps: int = 1,
) -> LoadResult:
    """Read an interchange file (``.csv`` or ``.parquet``) into platoons.

    Raises :class:`~cpidlm.data.errors.DataError` naming the file and the problem for a
    missing column, NaN/inf values, time not increasing, duplicate frames, vehicles of a
    platoon on different time steps, or (by default) negative net gaps.
    """
    path = Path(path)
    if not path.exists():
        raise DataError(path, "no such file; set paths.data_root or $CPIDLM_DATA")
    try:
        df = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    except Exception as err:  # noqa: BLE001 - any parser failure becomes one line for the user
        raise DataError(
            path, f"cannot read as {path.suffix or 'CSV'} ({type(err).__name__}: {err})"
        ) from None
    missing = [c for c in COLUMNS if c not in df.columns and c != "lane"]
    if missing:
        raise DataError(path, f"missing column(s) {missing}; expected {list(COLUMNS)}")
    for col in _NUMERIC:
        values = pd.to_numeric(df[col], errors="coerce").to_numpy(np.float64)
        bad = ~np.isfinite(values)
        if bad.any():
            raise DataError(
                path,
                f"column {col!r} has NaN, inf or non-numbers at row {int(np.flatnonzero(bad)[0])}",
            )
    report = LoadReport(str(path))
    platoons = []
    for platoon_id, group in df.groupby("platoon_id", sort=False):
        group = group.sort_values(["position", "t"], kind="stable")
        where = f"{path} [platoon {platoon_id}]"
        times = None
        x, v, a, ids, lengths = [], [], [], [], []
        for position, veh in group.groupby("position", sort=True):
            vid = veh["vehicle_id"].unique()
            if len(vid) != 1:
                raise DataError(
                    where, f"position {position} holds several vehicle ids {list(vid[:3])}"
                )
            t = veh["t"].to_numpy(np.float64)
            check_time_column(t, f"{where} vehicle {vid[0]}", dt=dt)
            if times is not None and (len(t) != len(times) or np.abs(t - times).max() > 1e-6):
                raise DataError(
                    where, f"vehicle {vid[0]} is not on the same time steps as the leader"
                )
            times = t
            ids.append(vid[0])
            x.append(veh["x"].to_numpy(np.float64))
            v.append(veh["v"].to_numpy(np.float64))
            a.append(veh["a"].to_numpy(np.float64))
            lengths.append(float(veh["length"].iloc[0]))
        lane = group["lane"].iloc[0] if "lane" in group.columns else None
        platoons.append(
            Platoon(
                platoon_id=str(platoon_id),
                vehicle_ids=tuple(str(i) for i in ids),
                x=np.stack(x),
                v=np.stack(v),
                a=np.stack(a),
                length=np.array(lengths),
                dt=dt,
                t0=float(times[0]),
                source=str(path),
                lane=None if lane is None or pd.isna(lane) else int(lane),
            ).validate(allow_negative_gaps=True)
        )
    return LoadResult(apply_gap_policy(platoons, negative_gaps, report, min_steps), report)
