"""Platoon extraction from a raw trajectory table (NGSIM's ``Preceding`` links).

Input: the raw table of :mod:`cpidlm.data.ngsim` (one row per vehicle and frame, SI,
columns ``vehicle_id, frame, y, v, a, lane, preceding, length``). Output: platoons, i.e.
fixed, ordered chains of vehicles ``v0 <- v1 <- ... <- v(n-1)`` (index 0 the platoon
leader) over a common interval of frames ``[s, e]`` such that at **every** frame of it

1. each follower's ``preceding`` is the vehicle in front of it in the chain, and that
   vehicle has a row at that frame,
2. both are in the same lane, and no follower changes lane during the interval
   (``require_same_lane``; the leader's lane equals its follower's at every frame, so it
   does not change either),
3. the vehicle ahead is ahead (larger ``y``) and, with ``check_immediate``, no other
   vehicle of the table is between the two in that lane,
4. the net gap ``y_ahead - y - length_ahead`` is positive (``negative_gaps="break"``
   treats a link with a non-positive gap as broken at that frame; ``"error"`` raises),

with at least ``min_vehicles`` vehicles and at least ``min_duration`` seconds.

Algorithm (vectorised over rows; Python loops only over links and chains):

1. Rows are sorted by vehicle and frame; the row of every ``preceding`` vehicle at the
   same frame is found by binary search on an integer key; conditions 1-4 give a
   boolean "link holds" per follower row. Each rejected link-frame is counted, by
   reason, in the report.
2. **Link runs**: maximal runs of consecutive frames over which a (follower, leader)
   link holds in one lane. Runs shorter than the minimum duration are discarded.
3. **Chains**: depth-first search from every run as the front link, appending the
   runs of the last vehicle's followers while the intersection of the intervals stays
   at least the minimum duration. A chain is a candidate if it is **maximal**: no
   follower run covers its whole interval (it cannot grow at the back) and the front
   vehicle has no leader run covering it (it cannot grow at the front). With
   ``max_vehicles`` chains stop growing at that size, so long columns yield
   overlapping chains of exactly ``max_vehicles`` (as ``ngsim-i80-platoons`` does).
4. **Selection, longest chain first**: candidates are ranked by number of vehicles,
   then duration, then (deterministically) start frame and ids, and taken greedily. A
   candidate is kept unless more than ``max_overlap`` of its link-frames (follower,
   frame) already belong to kept platoons; ``max_overlap=1`` keeps every maximal
   chain, ``0`` makes the platoons' link-frames disjoint. A vehicle may therefore be in
   several platoons (as a follower over different frames, or as leader of one platoon
   and follower of another), as in the shared data; splits must group platoons that
   share a vehicle (docs/protocol.md).
5. Optional smoothing (:func:`cpidlm.data.smoothing.smooth_positions`) per vehicle, on
   the vehicle's whole contiguous trajectory (so the platoon's edges carry no filter edge
   effect), then cut to the platoon's frames. A platoon whose net gap turns non-positive
   after smoothing is trimmed to its longest positive stretch, or dropped if that is
   too short (reported).

Platoon ids are ``"<namespace>:<id0>_<id1>_..._<idn>@<first frame>-<last frame>"``,
deterministic for a given table and settings.
"""

from __future__ import annotations

import math
from collections import defaultdict
from typing import Literal

import numpy as np
import pandas as pd

from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.data.quality import apply_gap_policy
from cpidlm.data.report import LoadReport, LoadResult
from cpidlm.data.smoothing import SMOOTHING_METHODS, smooth_positions
from cpidlm.data.units import DEFAULT_DT

REQUIRED_RAW_COLUMNS: tuple[str, ...] = (
    "vehicle_id",
    "frame",
    "y",
    "v",
    "a",
    "lane",
    "preceding",
    "length",
)
"""Raw-table columns the extraction needs (see :mod:`cpidlm.data.ngsim`)."""

NegativeGapPolicy = Literal["break", "error"]


# -- the raw table as sorted arrays -------------------------------------------------------


def _id_codes(series: pd.Series, categories: pd.Index) -> np.ndarray:
    """Position of every id of ``series`` in ``categories``; -1 for missing, "" or unknown."""
    if isinstance(series.dtype, pd.CategoricalDtype):
        mapping = categories.get_indexer(series.cat.categories.astype(str))
        codes = series.cat.codes.to_numpy()
        return np.where(codes >= 0, mapping[np.maximum(codes, 0)], -1).astype(np.int64)
    values = series.astype(object)
    missing = values.isna().to_numpy()
    text = values.astype(str)
    codes = categories.get_indexer(text).astype(np.int64)
    codes[missing | (text == "").to_numpy()] = -1
    return codes


class _Rows:
    """The raw table as NumPy arrays sorted by (vehicle, frame), with an integer key."""

    def __init__(self, raw: pd.DataFrame, where: str) -> None:
        missing = [c for c in REQUIRED_RAW_COLUMNS if c not in raw.columns]
        if missing:
            raise DataError(where, f"raw table lacks column(s) {', '.join(missing)}")
        if len(raw) == 0:
            raise DataError(where, "raw table has no rows")
        for col in ("frame", "y", "v", "a", "length", "lane"):
            values = pd.to_numeric(raw[col], errors="coerce").to_numpy(dtype=np.float64)
            bad = ~np.isfinite(values)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise DataError(
                    where,
                    f"column {col!r} has {int(bad.sum())} NaN or inf value(s) (first at row "
                    f"{raw.index[i]!r}, vehicle {raw['vehicle_id'].iloc[i]})",
                )
        vid = raw["vehicle_id"]
        if vid.isna().any():
            i = int(np.flatnonzero(vid.isna().to_numpy())[0])
            raise DataError(where, f"vehicle_id is missing at row {raw.index[i]!r}")
        # sorted, so codes (and every tie-break on them) do not depend on the row order
        if isinstance(vid.dtype, pd.CategoricalDtype):
            self.ids = pd.Index(np.sort(vid.cat.categories.astype(str).to_numpy(dtype=object)))
        else:
            self.ids = pd.Index(np.sort(pd.unique(vid.astype(str).to_numpy(dtype=object))))
        vcode = _id_codes(vid, self.ids)
        frame = raw["frame"].to_numpy()
        if (frame != np.round(frame)).any():
            raise DataError(where, "column 'frame' must hold whole numbers")
        frame = frame.astype(np.int64)
        order = np.lexsort((frame, vcode))
        self.fmin = int(frame.min())
        self.width = int(frame.max()) - self.fmin + 1
        self.vcode = vcode[order]
        self.frame = frame[order]
        self.key = self.vcode * self.width + (self.frame - self.fmin)
        dup = np.flatnonzero(np.diff(self.key) == 0)
        if len(dup):
            i = dup[0] + 1
            raise DataError(
                where,
                f"duplicate frames for vehicle {self.ids[self.vcode[i]]}: frame {self.frame[i]} "
                f"appears {int((self.key == self.key[i]).sum())} times ({len(dup)} duplicates)",
            )
        self.y = raw["y"].to_numpy(dtype=np.float64)[order]
        self.v = raw["v"].to_numpy(dtype=np.float64)[order]
        self.a = raw["a"].to_numpy(dtype=np.float64)[order]
        self.length = raw["length"].to_numpy(dtype=np.float64)[order]
        self.lane = raw["lane"].to_numpy().astype(np.int64)[order]
        self.pcode = _id_codes(raw["preceding"], self.ids)[order]
        self.n = len(order)

    def row_of(self, vcode: np.ndarray | int, frame: np.ndarray | int) -> np.ndarray:
        """Row index of (vehicle, frame), or -1 where the vehicle has no row then."""
        key = np.asarray(vcode, dtype=np.int64) * self.width + (np.asarray(frame) - self.fmin)
        idx = np.searchsorted(self.key, key)
        idx_c = np.minimum(idx, self.n - 1)
        return np.where((idx < self.n) & (self.key[idx_c] == key), idx_c, -1)

    def segments(self) -> np.ndarray:
        """Id of the contiguous trajectory piece (same vehicle, consecutive frames) of each row."""
        start = np.r_[True, (np.diff(self.vcode) != 0) | (np.diff(self.frame) != 1)]
        return np.cumsum(start) - 1


# -- links and runs -----------------------------------------------------------------------


def _link_mask(
    rows: _Rows,
    require_same_lane: bool,
    check_immediate: bool,
    negative_gaps: NegativeGapPolicy,
    report: LoadReport,
    where: str,
) -> tuple[np.ndarray, np.ndarray]:
    """Per follower row: does its ``preceding`` link hold (conditions 1-4)? And the leader row."""
    has = rows.pcode >= 0
    lead = np.full(rows.n, -1, dtype=np.int64)
    lead[has] = rows.row_of(rows.pcode[has], rows.frame[has])
    ok = has & (lead >= 0)
    report.drop(
        "link-frames",
        int((has & (lead < 0)).sum()),
        "the preceding vehicle has no row at that frame",
    )
    li = np.maximum(lead, 0)
    if require_same_lane:
        other_lane = ok & (rows.lane[li] != rows.lane)
        report.drop(
            "link-frames", int(other_lane.sum()), "the preceding vehicle is in another lane"
        )
        ok &= ~other_lane
    behind = ok & (rows.y[li] <= rows.y)
    report.drop("link-frames", int(behind.sum()), "the preceding vehicle is not ahead (y)")
    ok &= ~behind
    if check_immediate and require_same_lane:
        # the vehicle immediately ahead in the same lane and frame, by position
        order = np.lexsort((rows.y, rows.frame, rows.lane))
        same = (rows.lane[order[1:]] == rows.lane[order[:-1]]) & (
            rows.frame[order[1:]] == rows.frame[order[:-1]]
        )
        next_ahead = np.full(rows.n, -1, dtype=np.int64)
        next_ahead[order[:-1][same]] = order[1:][same]
        between = ok & (next_ahead != lead)
        report.drop(
            "link-frames",
            int(between.sum()),
            "another vehicle is between the follower and its preceding vehicle",
        )
        ok &= ~between
    gap = rows.y[li] - rows.y - rows.length[li]
    overlap = ok & (gap <= 0)
    if overlap.any():
        if negative_gaps == "error":
            i = int(np.flatnonzero(overlap)[0])
            raise DataError(
                where,
                f"negative net gap {gap[i]:.2f} m between {rows.ids[rows.pcode[i]]} and "
                f"{rows.ids[rows.vcode[i]]} at frame {rows.frame[i]} ({int(overlap.sum())} "
                "link-frames): check the lengths, the order and whether positions are in feet",
            )
        report.drop(
            "link-frames",
            int(overlap.sum()),
            "net gap <= 0 (overlapping vehicles: lengths or positions wrong)",
        )
        ok &= ~overlap
    return ok, lead


def _link_runs(rows: _Rows, ok: np.ndarray, require_same_lane: bool) -> dict[str, np.ndarray]:
    """Maximal runs of consecutive frames over which one (follower, leader) link holds."""
    cont = np.zeros(rows.n, dtype=bool)
    cont[1:] = (
        ok[1:]
        & ok[:-1]
        & (rows.vcode[1:] == rows.vcode[:-1])
        & (rows.frame[1:] == rows.frame[:-1] + 1)
        & (rows.pcode[1:] == rows.pcode[:-1])
    )
    if require_same_lane:
        cont[1:] &= rows.lane[1:] == rows.lane[:-1]
    start = np.flatnonzero(ok & ~cont)
    run_of_row = np.cumsum(ok & ~cont) - 1
    ends = np.zeros(len(start), dtype=np.int64)
    valid_rows = np.flatnonzero(ok)
    # last row of each run: the last valid row with that run id
    np.maximum.at(ends, run_of_row[valid_rows], valid_rows)
    return {
        "follower": rows.vcode[start],
        "leader": rows.pcode[start],
        "s": rows.frame[start],
        "e": rows.frame[ends],
        "lane": rows.lane[start],
    }


# -- chains ---------------------------------------------------------------------------------


def _chains(
    runs: dict[str, np.ndarray],
    min_len: int,
    min_vehicles: int,
    max_vehicles: int | None,
) -> list[tuple[tuple[int, ...], int, int]]:
    """Maximal chains ``(run indices front to back, first frame, last frame)``."""
    s_arr, e_arr = runs["s"].tolist(), runs["e"].tolist()
    foll_arr, lead_arr = runs["follower"].tolist(), runs["leader"].tolist()
    followers_of: dict[int, list[int]] = defaultdict(list)
    leader_runs_of: dict[int, list[int]] = defaultdict(list)  # runs where the vehicle follows
    for r, (f, lead) in enumerate(zip(foll_arr, lead_arr, strict=True)):
        followers_of[lead].append(r)
        leader_runs_of[f].append(r)
    cap = max_vehicles if max_vehicles is not None else math.inf
    out: list[tuple[tuple[int, ...], int, int]] = []

    def front_covered(vehicle: int, s: int, e: int) -> bool:
        return any(s_arr[r] <= s and e_arr[r] >= e for r in leader_runs_of.get(vehicle, ()))

    def grow(chain: list[int], last: int, s: int, e: int) -> None:
        n_vehicles = len(chain) + 1
        grown_same = False
        if n_vehicles < cap:
            for r in followers_of.get(last, ()):
                s2, e2 = max(s, s_arr[r]), min(e, e_arr[r])
                if e2 - s2 + 1 >= min_len:
                    grown_same |= s2 == s and e2 == e
                    chain.append(r)
                    grow(chain, foll_arr[r], s2, e2)
                    chain.pop()
        if n_vehicles < min_vehicles or grown_same:
            return
        front = lead_arr[chain[0]]
        if n_vehicles < cap and front_covered(front, s, e):
            return
        out.append((tuple(chain), s, e))

    for r in range(len(s_arr)):
        if max_vehicles is None and front_covered(lead_arr[r], s_arr[r], e_arr[r]):
            continue  # every chain starting here can grow at the front
        grow([r], foll_arr[r], s_arr[r], e_arr[r])
    return out


def _select(
    candidates: list[tuple[tuple[int, ...], int, int]],
    runs: dict[str, np.ndarray],
    rows: _Rows,
    max_overlap: float,
) -> tuple[list[tuple[tuple[int, ...], int, int]], int]:
    """Longest chain first, greedy; skip candidates overlapping kept ones by > max_overlap."""
    follower = runs["follower"]
    foll_list, lead_list = follower.tolist(), runs["leader"].tolist()

    def rank(c):
        # vehicle codes follow the sorted ids, so this order is deterministic
        chain, s, e = c
        return (-len(chain), -(e - s), s, lead_list[chain[0]], [foll_list[r] for r in chain])

    covered: dict[int, np.ndarray] = {}
    kept, redundant = [], 0
    for cand in sorted(candidates, key=rank):
        chain, s, e = cand
        a, b = s - rows.fmin, e - rows.fmin + 1
        masks = [covered.get(int(follower[r])) for r in chain]
        overlap = sum(int(m[a:b].sum()) for m in masks if m is not None)
        if overlap > max_overlap * len(chain) * (b - a):
            redundant += 1
            continue
        kept.append(cand)
        for r in chain:
            v = int(follower[r])
            if v not in covered:
                covered[v] = np.zeros(rows.width, dtype=bool)
            covered[v][a:b] = True
    return kept, redundant


# -- platoons -------------------------------------------------------------------------------


def _platoon_id(vehicle_ids: list[str], s: int, e: int) -> str:
    heads = {i.rsplit(":", 1)[0] if ":" in i else "" for i in vehicle_ids}
    if len(heads) == 1 and "" not in heads:
        tails = "_".join(i.rsplit(":", 1)[1] for i in vehicle_ids)
        return f"{heads.pop()}:{tails}@{s}-{e}"
    return "_".join(vehicle_ids) + f"@{s}-{e}"


def extract_platoons(
    raw: pd.DataFrame,
    min_vehicles: int = 2,
    min_duration: float = 15.0,
    smoothing: str = "none",
    smoothing_kwargs: dict | None = None,
    require_same_lane: bool = True,
    max_vehicles: int | None = None,
    max_overlap: float = 0.5,
    check_immediate: bool = True,
    negative_gaps: NegativeGapPolicy = "break",
    min_steps: int | None = None,
    dt: float | None = None,
) -> LoadResult:
    """Platoons of vehicles linked by ``preceding`` in a raw table (module docstring).

    Args:
        raw: the raw table of :mod:`cpidlm.data.ngsim`; ``attrs["source"]`` and
            ``attrs["dt"]`` are used when present.
        min_vehicles: least number of vehicles per platoon (2 = leader-follower pairs).
        min_duration: least common duration, s (``n_steps * dt``).
        smoothing: ``"none"``, ``"savgol"`` or ``"kalman"``, see
            :func:`cpidlm.data.smoothing.smooth_positions`.
        smoothing_kwargs: options of the smoothing method (``window``, ``polyorder``;
            ``position_noise``, ``jerk_noise``).
        require_same_lane: a follower and its leader must share the lane and the
            follower must not change lane within a platoon.
        max_vehicles: largest platoon; longer columns give overlapping chains of this
            size. ``None``: no limit.
        max_overlap: fraction of a candidate's link-frames that may already belong to
            kept platoons (selection, module docstring).
        check_immediate: reject a link where another vehicle of the table is between the
            follower and its preceding vehicle (needs ``require_same_lane``).
        negative_gaps: ``"break"`` treats links with net gap <= 0 as broken (reported);
            ``"error"`` raises :class:`DataError` naming the vehicles and frame.
        min_steps: steps a platoon needs where one is required (e.g. history P + future
            F); raises :class:`DataError` if no platoon has that many.
        dt: frame interval, s (default ``raw.attrs["dt"]`` or 0.1 s).

    Returns:
        :class:`LoadResult`: the platoons (front vehicle first) and the report.
    """
    where = str(raw.attrs.get("source", "") or "raw table")
    dt = float(dt if dt is not None else raw.attrs.get("dt", DEFAULT_DT))
    if min_vehicles < 2:
        raise ValueError(f"min_vehicles must be at least 2, got {min_vehicles}")
    if max_vehicles is not None and max_vehicles < min_vehicles:
        raise ValueError(f"max_vehicles ({max_vehicles}) is below min_vehicles ({min_vehicles})")
    if not 0.0 <= max_overlap <= 1.0:
        raise ValueError(f"max_overlap must be in [0, 1], got {max_overlap}")
    if negative_gaps not in ("break", "error"):
        raise ValueError(f"negative_gaps must be 'break' or 'error', got {negative_gaps!r}")
    if smoothing not in SMOOTHING_METHODS:
        raise ValueError(f"unknown smoothing {smoothing!r}: expected one of {SMOOTHING_METHODS}")
    smoothing_kwargs = dict(smoothing_kwargs or {})
    min_len = max(1, math.ceil(min_duration / dt - 1e-9), int(min_steps or 1))

    report = LoadReport(where)
    rows = _Rows(raw, where)
    ok, _ = _link_mask(rows, require_same_lane, check_immediate, negative_gaps, report, where)
    runs = _link_runs(rows, ok, require_same_lane)
    length = runs["e"] - runs["s"] + 1
    longest_run = int(length.max(initial=0))
    long_enough = length >= min_len
    report.drop(
        "link runs",
        int((~long_enough).sum()),
        f"shorter than {min_len} steps ({min_len * dt:.1f} s)",
    )
    runs = {k: v[long_enough] for k, v in runs.items()}
    candidates = _chains(runs, min_len, min_vehicles, max_vehicles)
    kept, redundant = _select(candidates, runs, rows, max_overlap)
    report.drop(
        "candidate platoons",
        redundant,
        f"more than {max_overlap:.0%} of their link-frames already in longer platoons",
    )

    segment = rows.segments()
    smoothed: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, int]] = {}

    def trajectory(v: int, s: int, e: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        first = int(rows.row_of(v, s))
        stop = first + (e - s + 1)
        veh_length = float(np.median(rows.length[first:stop]))
        if smoothing == "none":
            return rows.y[first:stop], rows.v[first:stop], rows.a[first:stop], veh_length
        seg = int(segment[first])
        if seg not in smoothed:
            lo = int(np.searchsorted(segment, seg, side="left"))
            hi = int(np.searchsorted(segment, seg, side="right"))
            try:
                ys, vs, as_ = smooth_positions(rows.y[lo:hi], dt, smoothing, **smoothing_kwargs)
            except ValueError as err:
                raise DataError(where, f"vehicle {rows.ids[v]}: {err}") from None
            smoothed[seg] = (ys, vs, as_, lo)
        ys, vs, as_, lo = smoothed[seg]
        a, b = first - lo, stop - lo
        return ys[a:b], vs[a:b], as_[a:b], veh_length

    platoons: list[Platoon] = []
    follower, leader_of = runs["follower"], runs["leader"]
    for chain, s, e in kept:
        codes = [int(leader_of[chain[0]])] + [int(follower[r]) for r in chain]
        parts = [trajectory(c, s, e) for c in codes]
        vehicle_ids = [str(rows.ids[c]) for c in codes]
        lane = int(runs["lane"][chain[0]]) if require_same_lane else None
        platoons.append(
            Platoon(
                platoon_id=_platoon_id(vehicle_ids, s, e),
                vehicle_ids=tuple(vehicle_ids),
                x=np.stack([p[0] for p in parts]),
                v=np.stack([p[1] for p in parts]),
                a=np.stack([p[2] for p in parts]),
                length=np.array([p[3] for p in parts]),
                dt=dt,
                t0=s * dt,
                source=where,
                lane=lane,
                meta={
                    "frames": (int(s), int(e)),
                    "lane": lane,
                    "smoothing": smoothing,
                    "smoothing_kwargs": dict(smoothing_kwargs),
                    "periods": list(raw.attrs.get("periods", [])),
                },
            )
        )
    if smoothing != "none":
        platoons = apply_gap_policy(platoons, "trim", report, min_steps=min_len)
    for p in platoons:
        p.validate(min_steps=min_len)
    if min_steps is not None and not platoons:
        raise DataError(
            where,
            f"no platoon of >= {min_vehicles} vehicles lasts the {min_len} steps "
            f"({min_len * dt:.1f} s) required; the longest unbroken leader-follower link "
            f"lasts {longest_run} steps",
        )
    in_platoons = sum(p.n_vehicles * p.n_steps for p in platoons)
    report.note(
        f"{len(platoons)} platoons of {min_vehicles}"
        f"{'-' + str(max_vehicles) if max_vehicles else '+'} vehicles, >= {min_len * dt:.1f} s, "
        f"from {len(candidates)} maximal chains (longest first, max_overlap {max_overlap}); "
        f"{in_platoons} vehicle-frames in platoons of {rows.n} rows"
    )
    if smoothing != "none":
        report.note(
            f"positions smoothed per vehicle ({smoothing}, {smoothing_kwargs or 'defaults'})"
        )
    return LoadResult(platoons, report)


def load_ngsim_platoons(
    path: str,
    period: str | None = None,
    location: str | None = None,
    min_vehicles: int = 2,
    min_duration: float = 15.0,
    smoothing: str = "none",
    smoothing_kwargs: dict | None = None,
    require_same_lane: bool = True,
    max_vehicles: int | None = None,
    max_overlap: float = 0.5,
    check_immediate: bool = True,
    negative_gaps: NegativeGapPolicy = "break",
    min_steps: int | None = None,
    units: str = "ft",
    check_units: bool = True,
) -> LoadResult:
    """Read an NGSIM-layout file and extract its platoons: the loader of the data configs.

    :func:`cpidlm.data.ngsim.read_ngsim` (``path``, ``period``, ``location``, ``units``,
    ``check_units``; ``units`` and ``check_units`` do not apply to the metric pairs-lanes
    parquet), then :func:`extract_platoons` with the other arguments. The two reports are
    merged.
    """
    from cpidlm.data.ngsim import read_ngsim

    raw, read_report = read_ngsim(
        path, period=period, location=location, units=units, check_units=check_units
    )
    result = extract_platoons(
        raw,
        min_vehicles=min_vehicles,
        min_duration=min_duration,
        smoothing=smoothing,
        smoothing_kwargs=smoothing_kwargs,
        require_same_lane=require_same_lane,
        max_vehicles=max_vehicles,
        max_overlap=max_overlap,
        check_immediate=check_immediate,
        negative_gaps=negative_gaps,
        min_steps=min_steps,
    )
    read_report.merge(result.report)
    return LoadResult(result.platoons, read_report)
