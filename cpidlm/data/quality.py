"""Quality rules applied after reading, with every change reported."""

from __future__ import annotations

from typing import Literal

import numpy as np

from cpidlm.data.platoon import Platoon
from cpidlm.data.report import LoadReport

GapPolicy = Literal["error", "trim", "drop"]


def _longest_true_run(mask: np.ndarray) -> tuple[int, int]:
    """(start, stop) of the longest run of True in a 1-D boolean mask ((0, 0) if none)."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    starts, stops = edges[0::2], edges[1::2]
    if len(starts) == 0:
        return 0, 0
    k = int(np.argmax(stops - starts))
    return int(starts[k]), int(stops[k])


def apply_gap_policy(
    platoons: list[Platoon], policy: GapPolicy, report: LoadReport, min_steps: int = 1
) -> list[Platoon]:
    """Handle platoons whose net gaps turn negative somewhere (overlapping vehicles).

    Args:
        platoons: platoons to check.
        policy: ``"error"`` raises :class:`~cpidlm.data.errors.DataError` naming the file,
            vehicles and time; ``"trim"`` keeps each platoon's longest stretch with all gaps
            positive (dropping it if that stretch is shorter than ``min_steps``);
            ``"drop"`` drops the platoon.
        report: where trimmed and dropped steps are recorded.
        min_steps: the least number of steps a trimmed platoon must keep.

    Returns:
        The platoons kept, in order.
    """
    if policy not in ("error", "trim", "drop"):
        raise ValueError(f"negative_gaps must be 'error', 'trim' or 'drop', got {policy!r}")
    kept = []
    for p in platoons:
        if p.n_vehicles < 2 or (p.gap > 0).all():
            kept.append(p)
            continue
        if policy == "error":
            p.validate()  # raises with the file, the vehicles and the time
        ok = (p.gap > 0).all(axis=0)
        start, stop = _longest_true_run(ok)
        if policy == "drop" or stop - start < min_steps:
            report.drop("platoons", 1, f"{p.platoon_id}: net gap <= 0 at {int((~ok).sum())} steps")
            continue
        report.drop(
            "steps",
            p.n_steps - (stop - start),
            f"{p.platoon_id}: trimmed to its longest stretch with positive net gaps",
        )
        kept.append(p.slice_time(start, stop))
    return kept
