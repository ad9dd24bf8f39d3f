"""Small generated raw tables (SI) and the chain invariants, shared by the NGSIM tests."""

from __future__ import annotations

import numpy as np
import pandas as pd

from cpidlm.data.platoon import Platoon

DT = 0.1


def make_raw(
    n_lanes: int = 2,
    n_vehicles: int = 5,
    n_frames: int = 300,
    spacing: float = 20.0,
    prefix: str = "test",
    first_frame: int = 10,
    seed: int = 0,
) -> pd.DataFrame:
    """A raw table of ``n_lanes`` lanes, each a column of ``n_vehicles`` vehicles present at
    every frame, the vehicle ahead in ``preceding`` (None for the first of a lane).

    Vehicle k of lane l has id ``"<prefix>:<l * 100 + k + 1>"``; speeds oscillate around
    10 m/s (amplitude 1 m/s, period 20 s, phase lag by position), lengths 4-5.5 m, so net
    gaps stay near ``spacing - length`` and are always positive.
    """
    rng = np.random.default_rng(seed)
    t = DT * np.arange(n_frames)
    parts = []
    for lane in range(1, n_lanes + 1):
        lengths = rng.uniform(4.0, 5.5, n_vehicles)
        for k in range(n_vehicles):
            phase = 0.3 * k
            w = 2 * np.pi / 20.0
            v = 10.0 + np.sin(w * t - phase)
            a = w * np.cos(w * t - phase)
            y = 200.0 - k * spacing + 10.0 * t - (np.cos(w * t - phase) - np.cos(-phase)) / w
            vid = f"{prefix}:{lane * 100 + k + 1}"
            prec = f"{prefix}:{lane * 100 + k}" if k > 0 else None
            foll = f"{prefix}:{lane * 100 + k + 2}" if k < n_vehicles - 1 else None
            parts.append(
                pd.DataFrame(
                    {
                        "vehicle_id": vid,
                        "frame": first_frame + np.arange(n_frames),
                        "t": (first_frame + np.arange(n_frames)) * DT,
                        "y": y,
                        "v": v,
                        "a": a,
                        "lane": lane,
                        "preceding": prec,
                        "following": foll,
                        "length": lengths[k],
                    }
                )
            )
    raw = pd.concat(parts, ignore_index=True)
    raw.attrs.update({"source": "generated", "dt": DT, "periods": [prefix]})
    return raw


def index_raw(raw: pd.DataFrame) -> pd.DataFrame:
    """``raw`` indexed by (vehicle_id as str, frame), sorted, for :func:`check_chain_invariants`."""
    indexed = raw.assign(vehicle_id=raw["vehicle_id"].astype(str))
    return indexed.set_index(["vehicle_id", "frame"]).sort_index()


def check_chain_invariants(platoon: Platoon, indexed: pd.DataFrame, smoothed: bool = False) -> None:
    """Assert the platoon is a valid chain of the raw table at every one of its frames.

    Ordering (positions decrease front to back), one lane with no lane change, each
    vehicle's ``preceding`` is the vehicle ahead in the platoon at every step, positive net
    gaps; without smoothing the arrays are the raw values.

    Args:
        platoon: an extracted platoon (``meta["frames"]`` = first and last frame).
        indexed: the raw table through :func:`index_raw`.
        smoothed: the platoon's arrays were smoothed (not compared with the raw values).
    """
    first, last = platoon.meta["frames"]
    frames = np.arange(first, last + 1)
    assert platoon.n_steps == len(frames)
    lanes = []
    for k, vid in enumerate(platoon.vehicle_ids):
        rows = indexed.loc[(vid, slice(first, last)), :]
        assert (rows.index.get_level_values("frame") == frames).all(), (platoon.platoon_id, vid)
        lanes.append(rows["lane"].to_numpy())
        if k > 0:
            prec = rows["preceding"].astype(object).to_numpy()
            assert (prec == platoon.vehicle_ids[k - 1]).all(), (platoon.platoon_id, vid)
        if not smoothed:
            np.testing.assert_allclose(platoon.x[k], rows["y"].to_numpy())
            np.testing.assert_allclose(platoon.v[k], rows["v"].to_numpy())
    lanes = np.stack(lanes)
    assert (lanes == lanes[0, 0]).all(), f"{platoon.platoon_id}: lane change or mixed lanes"
    if platoon.lane is not None:
        assert platoon.lane == lanes[0, 0]
    assert (np.diff(platoon.x, axis=0) < 0).all(), f"{platoon.platoon_id}: order not front to back"
    assert (platoon.gap > 0).all(), f"{platoon.platoon_id}: non-positive net gap"
