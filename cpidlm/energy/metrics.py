"""The energy of speed profiles and how far a simulated one is from the recorded one:
road-load and SUMO energies of many profiles, relative-error summaries (paper eq. 6),
and the test of a diverged closed-loop profile. Shared by the energy comparison
(:mod:`cpidlm.energy.compare`), its in-sample protocol (:mod:`cpidlm.energy.in_sample`)
and the personalised study (:mod:`cpidlm.drivers.personal`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from cpidlm.energy.road_load import VehicleParams, profile_energy, relative_error
from cpidlm.energy.sumo_cycle import sumo_profile_energy


def energies(
    profiles: Mapping[str, np.ndarray],
    dt: float,
    start: int,
    vehicle: VehicleParams,
    sumo_classes: Sequence[str],
    lhv: float,
    label: str,
) -> pd.DataFrame:
    """Road-load (and SUMO) energy of each profile's samples ``start..``, by platoon id."""
    rows = []
    for pid, v in profiles.items():
        seg = np.asarray(v[start:], dtype=float)
        where = f"{label} profile of {pid}"
        rl = profile_energy(seg, dt, vehicle, where=where)
        row = {
            "platoon": pid,
            "energy_kj": float(rl.energy_j) / 1e3,
            "distance_m": float(rl.distance_m),
            "kwh_per_100km": float(rl.kwh_per_100km),
        }
        for cls in sumo_classes:
            row[f"sumo_kj[{cls}]"] = (
                sumo_profile_energy(seg, dt, cls, vehicle, lhv, where).energy_j / 1e3
            )
        rows.append(row)
    return pd.DataFrame(rows).set_index("platoon")


def error_summary(rec: pd.DataFrame, sim: pd.DataFrame, column: str) -> dict[str, float]:
    """Mean, std (ddof 1), median, mean |.|, min and max of the relative error (%)."""
    common = sim.index.intersection(rec.index)
    err = relative_error(sim.loc[common, column].to_numpy(), rec.loc[common, column].to_numpy())
    return {
        "n": int(len(err)),
        "mean_%": float(err.mean()),
        "std_%": float(err.std(ddof=1)) if len(err) > 1 else float("nan"),
        "median_%": float(np.median(err)),
        "mean_abs_%": float(np.abs(err).mean()),
        "min_%": float(err.min()),
        "max_%": float(err.max()),
    }


DIVERGENCE_FACTOR = 3.0
"""A simulated profile diverges when its acceleration's RMS exceeds this many times the
recorded one's (see :func:`divergent`)."""


def divergent(rec_v: np.ndarray, sim_v: np.ndarray, start: int, dt: float) -> bool:
    """Whether a closed-loop profile diverged: over samples ``start..``, its acceleration
    RMS above :data:`DIVERGENCE_FACTOR` times the recorded one's (an oscillating or
    runaway model), or a speed outside [0, 1.5 x the recorded maximum], or non-finite."""
    sim, rec = np.asarray(sim_v[start:], float), np.asarray(rec_v[start:], float)
    if not np.isfinite(sim).all():
        return True
    rms = lambda v: float(np.sqrt(np.mean((np.diff(v) / dt) ** 2)))  # noqa: E731
    too_fast = sim.max() > 1.5 * rec.max() or sim.min() < -1e-9
    return bool(too_fast or rms(sim) > DIVERGENCE_FACTOR * max(rms(rec), 1e-9))
