"""Readers (and a writer) of the official NGSIM trajectory layout, into one raw table.

NGSIM (US DOT FHWA, public domain) publishes vehicle trajectories at 0.1 s, one row per
vehicle and frame, in feet. This module reads

- the per-location files and the data.transportation.gov all-locations export as CSV
  (:func:`read_ngsim_csv`; header names matched case-insensitively, extra export columns
  ``O_Zone, D_Zone, Int_ID, Section_ID, Direction, Movement, Location`` tolerated, the
  ``Location`` column filtered), the headerless whitespace-separated ``.txt`` files,
- the 18-column MATLAB layout (:func:`read_ngsim_mat`, e.g. the Coifman and Li (2017)
  re-extraction of I-80),
- the NGSIM-column leader-follower pair table ``ngsim-i80-pairs-lanes`` (metric), as
  2-vehicle platoons (:func:`read_ngsim_pairs_lanes`) or as a raw table
  (:func:`pairs_lanes_to_raw`) for chain extraction,

and :func:`read_ngsim` dispatches on the file suffix. Every reader returns the same
**raw table** (a :class:`pandas.DataFrame`, SI units, one row per vehicle and frame,
sorted by vehicle then frame):

==============  ===========  ==================================================================
column          dtype        meaning
==============  ===========  ==================================================================
``vehicle_id``  category/str ``"<period>:<NGSIM id>"``, unique across files and periods
``frame``       int64        frame number (0.1 s steps)
``t``           float64      ``frame * dt``, s since the start of the recording period
``y``           float64      front-bumper position along the lane (NGSIM ``Local_Y``), m
``v``           float64      speed, m/s
``a``           float64      acceleration, m/s^2
``lane``        int64        lane id (1 = leftmost; NGSIM numbering)
``preceding``   category/str ``vehicle_id`` of the vehicle ahead, missing (NaN) when none (0)
``following``   category/str ``vehicle_id`` of the vehicle behind, missing (NaN) when none (0)
``length``      float64      vehicle length, m (a documented default where the file has none)
==============  ===========  ==================================================================

``df.attrs`` holds ``source`` (the file), ``dt`` and ``periods``. Every row dropped,
every default and every reordering is recorded in the returned
:class:`~cpidlm.data.report.LoadReport`; every problem is a one-line
:class:`~cpidlm.data.errors.DataError` naming the file, the column and the line.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.data.quality import GapPolicy, apply_gap_policy
from cpidlm.data.report import LoadReport, LoadResult
from cpidlm.data.units import DEFAULT_DT, DEFAULT_VEHICLE_LENGTH, FOOT

# -- layouts ----------------------------------------------------------------------------

NGSIM_COLUMNS: tuple[str, ...] = (
    "Vehicle_ID",
    "Frame_ID",
    "Total_Frames",
    "Global_Time",
    "Local_X",
    "Local_Y",
    "Global_X",
    "Global_Y",
    "v_Length",
    "v_Width",
    "v_Class",
    "v_Vel",
    "v_Acc",
    "Lane_ID",
    "Preceding",
    "Following",
    "Space_Headway",
    "Time_Headway",
)
"""The 18 columns of the official NGSIM trajectory layout, in file order (also the column
order of the ``.mat`` layout). Units: ft, ft/s, ft/s^2; ``Global_Time`` in ms since
1970-01-01 UTC; ``Local_Y`` is the front centre of the vehicle."""

NGSIM_EXPORT_COLUMNS: tuple[str, ...] = (
    "O_Zone",
    "D_Zone",
    "Int_ID",
    "Section_ID",
    "Direction",
    "Movement",
    "Location",
)
"""Columns the data.transportation.gov all-locations export adds to the official 18."""

REQUIRED_COLUMNS: tuple[str, ...] = (
    "Vehicle_ID",
    "Frame_ID",
    "Local_Y",
    "v_Length",
    "v_Vel",
    "v_Acc",
    "Lane_ID",
    "Preceding",
    "Following",
)
"""Columns the raw table is built from; a file missing one of them is rejected."""

_ID_COLUMNS: tuple[str, ...] = ("Vehicle_ID", "Frame_ID", "Lane_ID", "Preceding", "Following")

RAW_COLUMNS: tuple[str, ...] = (
    "vehicle_id",
    "frame",
    "t",
    "y",
    "v",
    "a",
    "lane",
    "preceding",
    "following",
    "length",
)
"""Columns of the canonical raw table (see the module docstring)."""

PAIRS_LANES_COLUMNS: tuple[str, ...] = (
    "pair_id",
    "vehicle_id",
    "frame_id",
    "local_y",
    "v_length",
    "v_vel",
    "v_acc",
    "lane_id",
    "preceding",
    "space_headway",
    "preceding_local_y",
    "preceding_length",
    "preceding_vel",
    "preceding_acc",
)
"""Columns of the ``ngsim-i80-pairs-lanes`` table this module uses (metric units; the table
has more: ``time, duration, local_x, v_width, v_class, time_headway, preceding_width,
preceding_class``, which are not needed)."""

UNITS: dict[str, float] = {"ft": FOOT, "m": 1.0}
"""Metres per unit of the units a file may declare."""

MISSING_TIME_HEADWAY = 9999.99
"""NGSIM's value of ``Time_Headway`` when it is undefined (vehicle at rest)."""

RECORDING_UTC_OFFSET_HOURS: dict[str, int] = {
    "i80": -7,
    "us101": -7,
    "lankershim": -7,
    "peachtree": -5,
}
"""Local time of the NGSIM recordings (I-80 April 2005, US-101 and Lankershim June 2005:
Pacific daylight time; Peachtree November 2006: Eastern standard time), used to name
recording periods by their local start time, as the per-location file names do."""

# Plausible ranges, in SI, used to catch a file whose declared unit is wrong.
_SPEED_P99_RANGE = (7.0, 45.0)  # m/s: the 99th percentile speed of a traffic recording
_LENGTH_MEDIAN_RANGE = (2.5, 9.0)  # m: median vehicle length

_FRONT_BUMPER_TOLERANCE = 0.5  # m: |median(space_headway - (y_lead - y))| accepted


# -- small helpers ----------------------------------------------------------------------


class _Rows:
    """Turns 0-based data-row positions into the words a user finds the row with."""

    def __init__(self, word: str, offset: int) -> None:
        self.word, self.offset = word, offset

    def __call__(self, position: int) -> str:
        return f"{self.word} {int(position) + self.offset}"


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "ngsim"


def _location_key(text: object) -> str:
    return re.sub(r"[^a-z0-9]", "", str(text).lower())


def canonical_column_names(columns: Sequence[str], where: object) -> dict[str, str]:
    """Map a file's column names onto the official spelling, ignoring case.

    ``v_length`` (the export's spelling) becomes ``v_Length`` and so on; names outside the
    official and export layouts are kept as they are.

    Returns:
        ``{name in the file: official name}`` for every column.

    Raises:
        DataError: if two columns of the file map to the same official name.
    """
    official = {c.lower(): c for c in NGSIM_COLUMNS + NGSIM_EXPORT_COLUMNS}
    mapping: dict[str, str] = {}
    seen: dict[str, str] = {}
    for col in columns:
        name = official.get(str(col).strip().lower(), str(col).strip())
        if name in seen:
            raise DataError(where, f"columns {seen[name]!r} and {col!r} both mean {name!r}")
        seen[name] = str(col)
        mapping[str(col)] = name
    return mapping


def _require(columns: Sequence[str], required: Sequence[str], where: object, layout: str) -> None:
    missing = [c for c in required if c not in columns]
    if missing:
        raise DataError(
            where,
            f"missing column(s) {', '.join(missing)} of the {layout} layout "
            f"(found: {', '.join(map(str, columns))})",
        )


def _numeric(df: pd.DataFrame, columns: Sequence[str], where: object, rows: _Rows) -> None:
    """Coerce ``columns`` to float64 in place; raise on NaN, inf or text, naming the row."""
    for col in columns:
        raw = df[col]
        values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=np.float64)
        bad = ~np.isfinite(values)
        if bad.any():
            first = int(np.flatnonzero(bad)[0])
            shown = raw.iloc[first]
            raise DataError(
                where,
                f"column {col!r} has {int(bad.sum())} NaN, inf or non-numeric value(s) "
                f"(first {shown!r} at {rows(df.index[first])}); fix or remove those rows",
            )
        df[col] = values


def _integral(df: pd.DataFrame, columns: Sequence[str], where: object, rows: _Rows) -> None:
    for col in columns:
        values = df[col].to_numpy()
        bad = values != np.round(values)
        if bad.any():
            first = int(np.flatnonzero(bad)[0])
            raise DataError(
                where,
                f"column {col!r} must hold whole numbers, found {values[first]!r} at "
                f"{rows(df.index[first])}",
            )


def _check_units(table: pd.DataFrame, to_m: float, units: str, where: object) -> None:
    """Raise if speeds or lengths are implausible in the declared unit (feet vs metres)."""
    other = "metres" if units == "ft" else "feet"
    fix = f"declare units={'m' if units == 'ft' else 'ft'!r}, or pass check_units=False"
    speed = np.abs(table["v_Vel"].to_numpy())
    if len(speed):
        p99 = float(np.percentile(speed, 99)) * to_m
        lo, hi = _SPEED_P99_RANGE
        if not lo <= p99 <= hi:
            raise DataError(
                where,
                f"feet/metres mismatch suspected: 99th percentile of v_Vel is {p99 / to_m:.1f} "
                f"{units}/s = {p99:.1f} m/s, outside the plausible {lo:.0f}-{hi:.0f} m/s of "
                f"traffic; the file looks like it is in {other} ({fix})",
            )
    lengths = table["v_Length"].to_numpy()
    lengths = lengths[lengths > 0]
    if len(lengths):
        med = float(np.median(lengths)) * to_m
        lo, hi = _LENGTH_MEDIAN_RANGE
        if not lo <= med <= hi:
            raise DataError(
                where,
                f"feet/metres mismatch suspected: median v_Length is {med / to_m:.2f} {units} = "
                f"{med:.2f} m, outside the plausible {lo}-{hi} m of road vehicles; the file "
                f"looks like it is in {other} ({fix})",
            )


def _shared_ids(prefix: np.ndarray | str, columns: Sequence[np.ndarray]) -> list[pd.Categorical]:
    """Namespaced string ids ``"<prefix>:<id>"`` of integer-id columns, sharing one set of
    categories (sorted by prefix, then id). NGSIM's ``0`` (no vehicle) becomes missing.

    Args:
        prefix: one namespace, or one per row (several recording periods).
        columns: integer id arrays of equal length (vehicle, preceding, following).
    """
    n = len(columns[0])
    prefixes = np.broadcast_to(np.asarray(prefix, dtype=object), (n,))
    pcodes, puniq = pd.factorize(prefixes)
    ids = np.stack([np.asarray(c, dtype=np.int64) for c in columns])  # (k, n)
    width = int(ids.max(initial=0)) + 1
    keys = pcodes[None, :].astype(np.int64) * width + ids
    valid = ids != 0
    uniq = np.unique(keys[valid])
    names = [f"{puniq[k // width]}:{k % width}" for k in uniq]
    codes = np.where(valid, np.searchsorted(uniq, keys), -1)
    return [pd.Categorical.from_codes(c, categories=names) for c in codes]


# -- recording periods ------------------------------------------------------------------


def _period_labels(
    table: pd.DataFrame,
    label: str | None,
    location: str | None,
    stem: str,
    report: LoadReport,
    where: object,
    rows: _Rows,
) -> tuple[np.ndarray | str, np.ndarray | None]:
    """The id namespace of every row (one label, or one per recording period), and the
    rows to keep (None: all).

    A file may hold several recording periods of one location (the all-locations export
    holds all three I-80 periods, whose vehicle ids and frames restart). Periods are told
    apart by ``Global_Time - 100 ms * Frame_ID``, the period's start, constant within it.
    With several periods and a ``label`` like ``"0400-0415"`` only the period whose local
    start time (12-hour HHMM) matches is kept; with ``label=None`` all are kept and
    named ``"<location>-<HHMM>"``.
    """
    base = label or (_slug(location) if location else _slug(stem))
    if "Global_Time" not in table.columns or not table["Global_Time"].to_numpy().any():
        return base, None
    start_ms = table["Global_Time"].to_numpy() - 100.0 * table["Frame_ID"].to_numpy()
    minutes = np.round(start_ms / 60_000.0).astype(np.int64)
    uniq = np.unique(minutes)
    # one period = minute stamps within 5 min of each other (tolerates clock jitter)
    group_of_uniq = np.concatenate([[0], np.cumsum(np.diff(uniq) > 5)])
    if group_of_uniq[-1] == 0:
        return base, None
    period_of_row = group_of_uniq[np.searchsorted(uniq, minutes)]
    offset_h = RECORDING_UTC_OFFSET_HOURS.get(_location_key(location or stem), 0)
    names = []
    for g in range(int(group_of_uniq[-1]) + 1):
        start_min = int(np.median(minutes[period_of_row == g])) + 60 * offset_h
        start_min = 5 * round(start_min / 5)  # nominal start, e.g. 15:58:55 -> 16:00
        hh, mm = divmod(start_min % (24 * 60), 60)
        names.append(f"{(hh - 1) % 12 + 1:02d}{mm:02d}")
    if offset_h == 0:
        report.note("recording periods named by their UTC start time (location unknown)")
    if label is not None:
        found = re.search(r"(?<!\d)\d{4}(?!\d)", label)
        wanted = found.group(0) if found else ""
        matches = [g for g, name in enumerate(names) if name == wanted]
        if not matches:
            raise DataError(
                where,
                f"file holds {len(names)} recording periods starting at {', '.join(names)} "
                f"(local time); period={label!r} matches none of them",
            )
        keep = period_of_row == matches[0]
        report.drop("rows", int((~keep).sum()), f"other recording periods than {label!r}")
        return label, keep
    report.note(
        f"file holds {len(names)} recording periods, ids namespaced as "
        + ", ".join(f"{base}-{n}" for n in names)
    )
    return np.array([f"{base}-{n}" for n in names], dtype=object)[period_of_row], None


# -- the official layout -> raw table ----------------------------------------------------


def ngsim_table_to_raw(
    table: pd.DataFrame,
    where: object,
    period: str | None = None,
    location: str | None = None,
    units: str = "ft",
    check_units: bool = True,
    rows: _Rows | None = None,
    report: LoadReport | None = None,
    dt: float = DEFAULT_DT,
) -> tuple[pd.DataFrame, LoadReport]:
    """Validate a table in the official NGSIM layout and convert it to the raw table.

    Args:
        table: official column names (any case), one row per vehicle and frame; its index
            is the 0-based data-row position in the file (used in messages).
        where: the file, for messages and ``attrs["source"]``.
        period: id namespace (``"<period>:<Vehicle_ID>"``); default: the location or the
            file name. In a file with several recording periods, selects one of them (see
            :func:`_period_labels`).
        location: keep only rows of this ``Location`` (case and dashes ignored), for the
            all-locations export.
        units: ``"ft"`` (the NGSIM layout) or ``"m"`` (a file converted already).
        check_units: reject files whose speeds or lengths are implausible in ``units``.
        rows: how to name a row in messages (default ``"row <n>"``, 0-based).
        report: report to add to (default: a new one).
        dt: frame interval, s.

    Returns:
        ``(raw, report)``: the raw table (module docstring) and what was dropped or assumed.
    """
    rows = rows or _Rows("row", 0)
    report = report or LoadReport(str(where))
    if units not in UNITS:
        raise ValueError(f"units must be one of {sorted(UNITS)}, got {units!r}")
    to_m = UNITS[units]
    table = table.rename(columns=canonical_column_names(list(table.columns), where))
    _require(list(table.columns), REQUIRED_COLUMNS, where, "NGSIM trajectory")
    if len(table) == 0:
        raise DataError(where, "file has no data rows")

    # -- location filter (all-locations export) --
    if "Location" in table.columns:
        loc = table["Location"].astype(str).map(_location_key)
        present = sorted(pd.unique(loc))
        if location is None and len(present) > 1:
            raise DataError(
                where, f"file holds several locations ({', '.join(present)}): pass location="
            )
        if location is not None:
            keep = (loc == _location_key(location)).to_numpy()
            if not keep.any():
                raise DataError(
                    where, f"no rows of location {location!r}; the file has {', '.join(present)}"
                )
            report.drop("rows", int((~keep).sum()), f"Location is not {location!r}")
            table = table.loc[keep]
            location = str(table["Location"].iloc[0]).strip()  # the file's spelling, for ids
    elif location is not None:
        report.note(f"file has no Location column; all rows taken as location {location!r}")
    # (pandas copy-on-write: assigning converted columns below never touches the input)

    # -- numbers --
    numeric = list(REQUIRED_COLUMNS) + (["Global_Time"] if "Global_Time" in table.columns else [])
    _numeric(table, numeric, where, rows)
    _integral(table, _ID_COLUMNS, where, rows)
    if check_units:
        _check_units(table, to_m, units, where)
    if (table["v_Length"].to_numpy() < 0).any():
        first = int(np.flatnonzero(table["v_Length"].to_numpy() < 0)[0])
        raise DataError(where, f"negative v_Length at {rows(table.index[first])}")

    prefix, keep = _period_labels(
        table, period, location, Path(str(where)).stem, report, where, rows
    )
    if keep is not None:
        table = table.loc[keep]

    # -- order, duplicates, time --
    vid = table["Vehicle_ID"].to_numpy(dtype=np.int64)
    frame = table["Frame_ID"].to_numpy(dtype=np.int64)
    group = pd.factorize(prefix)[0] if not isinstance(prefix, str) else np.zeros(len(vid), np.int64)
    pos = np.arange(len(vid))
    block_start = np.r_[True, (vid[1:] != vid[:-1]) | (group[1:] != group[:-1])]
    block_id = np.cumsum(block_start) - 1
    key_vehicle = group * (int(vid.max()) + 1) + vid
    n_blocks_per_vehicle = pd.Series(block_id).groupby(key_vehicle).nunique().to_numpy()
    contiguous = (n_blocks_per_vehicle == 1).all()
    if contiguous:
        # one block per vehicle (the FHWA and .mat layouts): frames must increase down it
        back = (~block_start[1:]) & (frame[1:] <= frame[:-1])
        if back.any():
            i = int(np.flatnonzero(back)[0]) + 1
            what = "repeats" if frame[i] == frame[i - 1] else "goes back"
            raise DataError(
                where,
                f"time not increasing within vehicle {vid[i]}: Frame_ID {what} from "
                f"{frame[i - 1]} to {frame[i]} at {rows(table.index[i])}",
            )
    order = np.lexsort((frame, key_vehicle))
    if not contiguous:
        report.note("rows of a vehicle are not contiguous in the file: sorted by vehicle, frame")
    if not (order == pos).all():
        table = table.iloc[order]
        vid, frame, group, key_vehicle = vid[order], frame[order], group[order], key_vehicle[order]
        if not isinstance(prefix, str):
            prefix = prefix[order]
    same = key_vehicle[1:] == key_vehicle[:-1]
    dup = same & (frame[1:] == frame[:-1])
    if dup.any():
        i = int(np.flatnonzero(dup)[0]) + 1
        raise DataError(
            where,
            f"duplicate frames for vehicle {vid[i]}: Frame_ID {frame[i]} at "
            f"{rows(table.index[i - 1])} and {rows(table.index[i])} ({int(dup.sum())} "
            "duplicates); a file with several recording periods needs Global_Time to tell "
            "them apart",
        )
    if "Global_Time" in table.columns and table["Global_Time"].to_numpy().any():
        gt = table["Global_Time"].to_numpy()
        back = same & (gt[1:] <= gt[:-1])
        if back.any():
            i = int(np.flatnonzero(back)[0]) + 1
            raise DataError(
                where,
                f"time not increasing within vehicle {vid[i]}: Global_Time {gt[i]:.0f} ms at "
                f"frame {frame[i]} ({rows(table.index[i])}) is not after {gt[i - 1]:.0f} ms "
                f"at frame {frame[i - 1]}",
            )
    gaps = int((same & (frame[1:] - frame[:-1] > 1)).sum())
    if gaps:
        report.note(f"{gaps} gaps of missing frames within vehicles (kept; platoons split there)")

    # -- build the raw table --
    ids = _shared_ids(
        prefix,
        [vid, table["Preceding"].to_numpy(np.int64), table["Following"].to_numpy(np.int64)],
    )
    length = table["v_Length"].to_numpy() * to_m
    no_length = length <= 0
    if no_length.any():
        n_veh = len(np.unique(key_vehicle[no_length]))
        n_all = len(np.unique(key_vehicle))
        report.note(
            f"{n_veh} of {n_all} vehicles have no length (v_Length = 0): the default "
            f"{DEFAULT_VEHICLE_LENGTH} m is used for their net gaps"
        )
        length = np.where(no_length, DEFAULT_VEHICLE_LENGTH, length)
    report.note(f"units converted from {units} to SI (1 {units} = {to_m} m)")
    raw = pd.DataFrame(
        {
            "vehicle_id": ids[0],
            "frame": frame,
            "t": frame * dt,
            "y": table["Local_Y"].to_numpy() * to_m,
            "v": table["v_Vel"].to_numpy() * to_m,
            "a": table["v_Acc"].to_numpy() * to_m,
            "lane": table["Lane_ID"].to_numpy(dtype=np.int64),
            "preceding": ids[1],
            "following": ids[2],
            "length": length,
        }
    )
    periods = [prefix] if isinstance(prefix, str) else sorted(pd.unique(prefix))
    raw.attrs.update({"source": str(where), "dt": dt, "periods": periods})
    return raw, report


def _read_header(path: Path, sep: str | None) -> list[str]:
    with open(path, encoding="utf-8", errors="replace") as fh:
        first = fh.readline()
    if not first.strip():
        raise DataError(path, "file is empty")
    return first.strip().split(sep) if sep else first.split()


def read_ngsim_csv(
    path: str | Path,
    period: str | None = None,
    location: str | None = None,
    units: str = "ft",
    check_units: bool = True,
) -> tuple[pd.DataFrame, LoadReport]:
    """Read an official NGSIM trajectory CSV (or the headerless whitespace ``.txt``).

    Only the needed columns are read, so the multi-GB all-locations export fits in memory.

    Args:
        path: ``.csv`` with a header row (names in any case) or ``.txt`` as published
            (whitespace-separated, 18 columns, no header; a header row is accepted too).
        period, location, units, check_units: see :func:`ngsim_table_to_raw`.

    Returns:
        ``(raw, report)``, see the module docstring.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "file not found")
    whitespace = path.suffix.lower() == ".txt"
    header = [h.strip().strip('"') for h in _read_header(path, None if whitespace else ",")]
    has_header = any(re.search(r"[A-Za-z]", h) for h in header)
    try:
        if has_header:
            names = canonical_column_names(header, path)
            wanted = set(REQUIRED_COLUMNS) | {"Global_Time", "Location"}
            usecols = [h for h in header if names[h] in wanted]
            _require([names[h] for h in header], REQUIRED_COLUMNS, path, "NGSIM trajectory")
            dtype = {h: "str" for h in usecols if names[h] == "Location"}
            if whitespace:
                table = pd.read_csv(path, sep=r"\s+", usecols=usecols, dtype=dtype)
            else:
                try:
                    table = pd.read_csv(path, usecols=usecols, dtype=dtype, engine="pyarrow")
                except Exception:  # pyarrow refuses some valid files: the C parser decides
                    table = pd.read_csv(path, usecols=usecols, dtype=dtype, low_memory=False)
            rows = _Rows("line", 2)
        else:
            if len(header) != len(NGSIM_COLUMNS):
                raise DataError(
                    path,
                    f"headerless file has {len(header)} columns on line 1, the NGSIM layout "
                    f"has {len(NGSIM_COLUMNS)}",
                )
            sep = r"\s+" if whitespace else ","
            table = pd.read_csv(path, sep=sep, header=None, names=list(NGSIM_COLUMNS))
            rows = _Rows("line", 1)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as err:
        if isinstance(err, DataError):
            raise
        msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise DataError(path, f"cannot parse as an NGSIM trajectory file ({msg})") from None
    table.index = pd.RangeIndex(len(table))
    return ngsim_table_to_raw(table, path, period, location, units, check_units, rows)


def read_ngsim_mat(
    path: str | Path,
    period: str | None = None,
    variable: str = "data",
    units: str = "ft",
    check_units: bool = True,
) -> tuple[pd.DataFrame, LoadReport]:
    """Read the 18-column MATLAB layout (``scipy.io.loadmat``; columns :data:`NGSIM_COLUMNS`).

    Columns holding only zeros are "not given": zero lengths get the documented default
    length (noted in the report), an all-zero ``Global_Time`` is not used.

    Args:
        path: a MATLAB v4-v7.2 ``.mat`` file.
        period: id namespace (default: the file name in lower case).
        variable: name of the (N, 18) matrix in the file.
        units, check_units: see :func:`ngsim_table_to_raw`.

    Returns:
        ``(raw, report)``, see the module docstring.
    """
    from scipy.io import loadmat  # scipy.io is slow to import; only needed here

    path = Path(path)
    if not path.is_file():
        raise DataError(path, "file not found")
    try:
        content = loadmat(path, variable_names=[variable])
    except NotImplementedError:
        raise DataError(
            path, "MATLAB v7.3 (HDF5) files are not supported: save with -v7 or export to CSV"
        ) from None
    except Exception as err:  # scipy raises several types for damaged files
        raise DataError(
            path, f"cannot read as a MATLAB file ({type(err).__name__}: {err})"
        ) from None
    if variable not in content:
        raise DataError(path, f"no variable {variable!r} in the file (pass variable=)")
    data = np.asarray(content[variable])
    if data.ndim != 2 or data.shape[1] != len(NGSIM_COLUMNS):
        raise DataError(
            path,
            f"variable {variable!r} has shape {data.shape}, expected (rows, {len(NGSIM_COLUMNS)}) "
            "in the official NGSIM column order",
        )
    if not np.issubdtype(data.dtype, np.number):
        raise DataError(path, f"variable {variable!r} is not numeric ({data.dtype})")
    table = pd.DataFrame(data.astype(np.float64, copy=False), columns=list(NGSIM_COLUMNS))
    report = LoadReport(str(path))
    empty = [c for c in NGSIM_COLUMNS if not table[c].to_numpy().any()]
    if empty:
        report.note(f"columns holding only zeros (not given): {', '.join(empty)}")
    return ngsim_table_to_raw(
        table, path, period or _slug(path.stem), None, units, check_units, _Rows("row", 1), report
    )


def read_ngsim(
    path: str | Path,
    period: str | None = None,
    location: str | None = None,
    **kwargs,
) -> tuple[pd.DataFrame, LoadReport]:
    """Read any supported NGSIM-layout file into the raw table, by its suffix.

    - ``.csv``, ``.txt``: :func:`read_ngsim_csv`;
    - ``.mat``: :func:`read_ngsim_mat`;
    - ``.parquet``: the ``ngsim-i80-pairs-lanes`` table (recognised by its
      ``preceding_local_y`` column) through :func:`pairs_lanes_to_raw`, otherwise the
      official layout.

    Args:
        path: the file.
        period: id namespace / recording period (see :func:`ngsim_table_to_raw`).
        location: ``Location`` to keep in the all-locations export.
        **kwargs: passed on (``units``, ``check_units``; ``variable`` for ``.mat``).

    Returns:
        ``(raw, report)``, see the module docstring.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".csv", ".txt"):
        return read_ngsim_csv(path, period, location, **kwargs)
    if suffix == ".mat":
        return read_ngsim_mat(path, period, **kwargs)
    if suffix == ".parquet":
        if not path.is_file():
            raise DataError(path, "file not found")
        try:
            table = pd.read_parquet(path)
        except Exception as err:
            raise DataError(path, f"cannot read as parquet ({type(err).__name__}: {err})") from None
        if "preceding_local_y" in {str(c).lower() for c in table.columns}:
            report = LoadReport(str(path))
            return pairs_lanes_to_raw(table, period or "i80-0400", str(path), report), report
        table.index = pd.RangeIndex(len(table))
        return ngsim_table_to_raw(table, path, period, location, rows=_Rows("row", 0), **kwargs)
    raise DataError(
        path, f"unknown NGSIM file type {suffix!r}: expected .csv, .txt, .mat or .parquet"
    )


# -- writer -----------------------------------------------------------------------------


def _integer_ids(raw: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """NGSIM integer ids of the ``vehicle_id``, ``preceding`` and ``following`` columns.

    The number after the last ``:`` of each id when those are positive whole numbers,
    distinct for distinct ids; otherwise 1..N in sorted id order. Missing ids become 0.
    """
    values = []
    for col in ("vehicle_id", "preceding", "following"):
        if col in raw.columns:
            values.append(raw[col].astype("object").to_numpy())
        else:
            values.append(np.full(len(raw), None, dtype=object))
    stacked = np.concatenate(values)
    present = pd.notna(stacked)
    present[present] = stacked[present].astype(str) != ""
    text = stacked[present].astype(str)
    uniq = np.unique(text)
    tails = [u.rsplit(":", 1)[-1] for u in uniq]
    if all(t.isdigit() and int(t) > 0 for t in tails) and len(set(tails)) == len(tails):
        numbers = np.array([int(t) for t in tails], dtype=np.int64)
    else:
        numbers = np.arange(1, len(uniq) + 1, dtype=np.int64)
    out = np.zeros(len(stacked), dtype=np.int64)
    out[present] = numbers[np.searchsorted(uniq, text)]
    vid, prec, foll = out.reshape(3, len(raw))
    return vid, prec, foll


def write_ngsim_csv(raw: pd.DataFrame, path: str | Path, float_format: str = "%.3f") -> Path:
    """Write a raw table (SI) as an official-layout NGSIM CSV (feet, 18 columns, header).

    ``Space_Headway`` (front to front, ft) and ``Time_Headway`` (s; 9999.99 when the
    follower stands) are computed from the ``preceding`` vehicle's row at the same frame;
    ``Global_Time`` is ``frame * 100`` ms; ``Total_Frames`` is the vehicle's row count.
    Columns the raw table does not hold (``Local_X``, ``Global_X``, ``Global_Y``,
    ``v_Width``, ``v_Class``) are written as 0, as the Coifman-Li file does.

    Args:
        raw: the raw table (module docstring).
        path: output ``.csv``.
        float_format: format of the real-valued columns (``%.3f``: 0.3 mm resolution).

    Returns:
        ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    vid, prec, foll = _integer_ids(raw)
    frame = raw["frame"].to_numpy(dtype=np.int64)
    y_ft = raw["y"].to_numpy(dtype=np.float64) / FOOT
    v_ft = raw["v"].to_numpy(dtype=np.float64) / FOOT
    # the preceding vehicle's position at the same frame (0 where it has no row)
    key = pd.MultiIndex.from_arrays([vid, frame])
    y_of = pd.Series(y_ft, index=key)
    y_of = y_of[~y_of.index.duplicated()]
    ahead = y_of.reindex(pd.MultiIndex.from_arrays([prec, frame])).to_numpy()
    has = (prec > 0) & np.isfinite(ahead)
    space = np.where(has, ahead - y_ft, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        thw = np.where(has & (v_ft > 0), space / v_ft, np.where(has, MISSING_TIME_HEADWAY, 0.0))
    total = pd.Series(vid).groupby(vid).transform("size").to_numpy()
    zeros = np.zeros(len(raw))
    table = pd.DataFrame(
        {
            "Vehicle_ID": vid,
            "Frame_ID": frame,
            "Total_Frames": total,
            "Global_Time": frame * 100,
            "Local_X": raw["local_x"].to_numpy() / FOOT if "local_x" in raw.columns else zeros,
            "Local_Y": y_ft,
            "Global_X": zeros,
            "Global_Y": zeros,
            "v_Length": raw["length"].to_numpy(dtype=np.float64) / FOOT,
            "v_Width": zeros,
            "v_Class": np.zeros(len(raw), dtype=np.int64),
            "v_Vel": v_ft,
            "v_Acc": raw["a"].to_numpy(dtype=np.float64) / FOOT,
            "Lane_ID": raw["lane"].to_numpy(dtype=np.int64),
            "Preceding": prec,
            "Following": foll,
            "Space_Headway": space,
            "Time_Headway": thw,
        },
        columns=list(NGSIM_COLUMNS),
    )
    table.to_csv(path, index=False, float_format=float_format)
    return path


# -- ngsim-i80-pairs-lanes --------------------------------------------------------------


def check_pairs_lanes_table(table: pd.DataFrame, where: object, report: LoadReport) -> pd.DataFrame:
    """Validate the ``ngsim-i80-pairs-lanes`` table; return it with numeric columns.

    Checks the columns, finite values, metric units (median vehicle length), one follower
    row per pair and frame, and that ``local_y`` is the front bumper: NGSIM's
    ``space_headway`` is front to front, so it must match ``preceding_local_y -
    local_y`` (median within 0.5 m). The result is noted in ``report``.
    """
    table = table.rename(columns={c: str(c).lower() for c in table.columns})
    _require(list(table.columns), PAIRS_LANES_COLUMNS, where, "ngsim-i80-pairs-lanes")
    if len(table) == 0:
        raise DataError(where, "table has no rows")
    table = table.reset_index(drop=True)
    rows = _Rows("row", 0)
    out = pd.DataFrame({"pair_id": table["pair_id"].astype(str)})
    for col in ("vehicle_id", "preceding"):
        out[col] = table[col].astype(str)
    numeric = [c for c in PAIRS_LANES_COLUMNS if c not in ("pair_id", "vehicle_id", "preceding")]
    num = table[numeric].copy()
    num = num.apply(lambda s: pd.to_numeric(s.astype("object"), errors="coerce"))
    num.index = table.index
    _numeric(num, numeric, where, rows)
    _integral(num, ["frame_id", "lane_id"], where, rows)
    for col in numeric:
        out[col] = num[col].to_numpy()
    out["frame_id"] = out["frame_id"].astype(np.int64)
    out["lane_id"] = out["lane_id"].astype(np.int64)

    lengths = np.r_[out["v_length"].to_numpy(), out["preceding_length"].to_numpy()]
    med = float(np.median(lengths[lengths > 0])) if (lengths > 0).any() else DEFAULT_VEHICLE_LENGTH
    lo, hi = _LENGTH_MEDIAN_RANGE
    if not lo <= med <= hi:
        raise DataError(
            where,
            f"feet/metres mismatch suspected: median vehicle length {med:.2f} is implausible "
            "in metres (this table is expected in metres; convert feet with 0.3048)",
        )
    dup = out.duplicated(["pair_id", "frame_id"]).to_numpy()
    if dup.any():
        i = int(np.flatnonzero(dup)[0])
        raise DataError(
            where,
            f"duplicate frames for pair {out['pair_id'].iloc[i]}: frame_id "
            f"{out['frame_id'].iloc[i]} repeats at row {i}",
        )
    residual = out["space_headway"] - (out["preceding_local_y"] - out["local_y"])
    med_res = float(residual.median())
    if abs(med_res) > _FRONT_BUMPER_TOLERANCE:
        raise DataError(
            where,
            f"space_headway differs from preceding_local_y - local_y by {med_res:.2f} m "
            "(median): local_y is not the front bumper of both vehicles, net gaps would be wrong",
        )
    report.note(
        "local_y taken as the front bumper: space_headway (front to front) matches "
        f"preceding_local_y - local_y, median difference {med_res:.3f} m, "
        f"95th percentile |difference| {float(residual.abs().quantile(0.95)):.2f} m"
    )
    report.note("table is metric already (NGSIM columns converted at the source)")
    return out


def _read_pairs_lanes_table(path: str | Path, report: LoadReport) -> pd.DataFrame:
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "file not found")
    try:
        table = pd.read_parquet(path)
    except Exception as err:
        raise DataError(path, f"cannot read as parquet ({type(err).__name__}: {err})") from None
    return check_pairs_lanes_table(table, path, report)


def _contiguous_runs(frames: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) row slices of the runs of consecutive frame numbers."""
    breaks = np.flatnonzero(np.diff(frames) != 1) + 1
    edges = np.r_[0, breaks, len(frames)]
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def read_ngsim_pairs_lanes(
    path: str | Path,
    period: str = "i80-0400",
    negative_gaps: GapPolicy = "trim",
    min_steps: int = 1,
) -> LoadResult:
    """Read ``ngsim-i80-pairs-lanes/pairs.parquet`` as 2-vehicle platoons, one per pair.

    The follower is ``vehicle_id``, the leader comes from the ``preceding_*`` columns
    (positions ``local_y``, front bumper, see :func:`check_pairs_lanes_table`). A pair
    whose frames have gaps (three pairs of the shipped table miss frames, though its
    ``time`` column runs on regardless) is split into one platoon per contiguous run,
    named ``<pair_id>/s<k>``; ``time`` is not used, the clock is ``frame_id * 0.1 s``.

    Args:
        path: the parquet file.
        period: id namespace: vehicle ids become ``"<period>:<NGSIM id>"``.
        negative_gaps: what to do with pairs whose net gap turns <= 0 (``"error"``,
            ``"trim"`` to the longest positive stretch, ``"drop"``), see
            :func:`cpidlm.data.quality.apply_gap_policy`.
        min_steps: platoons (after splitting and trimming) with fewer steps are dropped.

    Returns:
        :class:`LoadResult` with one platoon per pair (or contiguous piece of a pair).
    """
    report = LoadReport(str(path))
    table = _read_pairs_lanes_table(path, report)
    table = table.sort_values(["pair_id", "frame_id"], kind="stable")
    platoons: list[Platoon] = []
    short = 0
    split = 0
    for pair_id, rows in table.groupby("pair_id", sort=True):
        for col in ("vehicle_id", "preceding", "lane_id"):
            if rows[col].nunique() != 1:
                raise DataError(
                    path,
                    f"pair {pair_id}: column {col!r} changes within the pair, expected one value",
                )
        frames = rows["frame_id"].to_numpy()
        runs = _contiguous_runs(frames)
        split += len(runs) > 1
        follower, leader = rows["vehicle_id"].iloc[0], rows["preceding"].iloc[0]
        for k, (a, b) in enumerate(runs):
            if b - a < min_steps:
                short += 1
                continue
            r = rows.iloc[a:b]
            platoons.append(
                Platoon(
                    platoon_id=str(pair_id) if len(runs) == 1 else f"{pair_id}/s{k + 1}",
                    vehicle_ids=(f"{period}:{leader}", f"{period}:{follower}"),
                    x=np.stack([r["preceding_local_y"].to_numpy(), r["local_y"].to_numpy()]),
                    v=np.stack([r["preceding_vel"].to_numpy(), r["v_vel"].to_numpy()]),
                    a=np.stack([r["preceding_acc"].to_numpy(), r["v_acc"].to_numpy()]),
                    length=np.array(
                        [r["preceding_length"].median(), r["v_length"].median()], dtype=np.float64
                    ),
                    dt=DEFAULT_DT,
                    t0=float(frames[a]) * DEFAULT_DT,
                    source=str(path),
                    lane=int(r["lane_id"].iloc[0]),
                    meta={
                        "pair_id": str(pair_id),
                        "frames": (int(frames[a]), int(frames[b - 1])),
                        "period": period,
                    },
                )
            )
    if split:
        report.note(f"{split} pairs have missing frames: split into contiguous pieces")
    report.drop("pair pieces", short, f"fewer than min_steps = {min_steps} steps")
    platoons = apply_gap_policy(platoons, negative_gaps, report, min_steps=min_steps)
    for p in platoons:
        p.validate(min_steps=min_steps)
    return LoadResult(platoons, report)


def pairs_lanes_to_raw(
    table: pd.DataFrame,
    period: str = "i80-0400",
    source: str = "ngsim-i80-pairs-lanes",
    report: LoadReport | None = None,
) -> pd.DataFrame:
    """The pair table as a raw table, so chains can be extracted from it.

    Rows: every follower row, plus one row per leader and frame built from the
    ``preceding_*`` columns, deduplicated by (vehicle, frame); where a vehicle is a
    follower in one pair and a leader in another at the same frame, its follower row is
    kept (it carries its own ``preceding``) and the two must agree on position, speed and
    length. ``following`` is the follower whose ``preceding`` is the vehicle at that
    frame, missing otherwise. Leader rows take the follower's lane.

    Args:
        table: the pair table (raw from parquet, or already checked by
            :func:`check_pairs_lanes_table`).
        period: id namespace, ids become ``"<period>:<NGSIM id>"``.
        source: stored in ``attrs["source"]``.
        report: where the checks are noted (default: a new, discarded report).

    Returns:
        The raw table (module docstring).
    """
    report = report or LoadReport(source)
    table = check_pairs_lanes_table(table, source, report)
    follower = pd.DataFrame(
        {
            "vid": table["vehicle_id"].astype(str).to_numpy(),
            "frame": table["frame_id"].to_numpy(dtype=np.int64),
            "y": table["local_y"].to_numpy(),
            "v": table["v_vel"].to_numpy(),
            "a": table["v_acc"].to_numpy(),
            "lane": table["lane_id"].to_numpy(dtype=np.int64),
            "prec": table["preceding"].astype(str).to_numpy(),
            "length": table["v_length"].to_numpy(),
            "is_follower_row": True,
        }
    )
    leader = pd.DataFrame(
        {
            "vid": follower["prec"].to_numpy(),
            "frame": follower["frame"].to_numpy(),
            "y": table["preceding_local_y"].to_numpy(),
            "v": table["preceding_vel"].to_numpy(),
            "a": table["preceding_acc"].to_numpy(),
            "lane": follower["lane"].to_numpy(),
            "prec": "0",
            "length": table["preceding_length"].to_numpy(),
            "is_follower_row": False,
        }
    )
    # consistency where a vehicle appears in both roles at one frame
    both = follower.merge(leader, on=["vid", "frame"], suffixes=("", "_l"))
    if len(both):
        worst = max(float((both[c] - both[f"{c}_l"]).abs().max()) for c in ("y", "v", "length"))
        if worst > 0.01:
            raise DataError(
                source,
                f"a vehicle's follower and leader rows disagree at the same frame by {worst:.2f} "
                "(m or m/s): the pair table is inconsistent",
            )
    # a vehicle is leader of at most one follower per frame
    lead_dups = leader.duplicated(["vid", "frame"])
    if lead_dups.any():
        i = int(np.flatnonzero(lead_dups.to_numpy())[0])
        report.note(
            f"{int(lead_dups.sum())} leader rows repeat (two followers claim one leader at a "
            f"frame, first: vehicle {leader['vid'].iloc[i]} at frame {leader['frame'].iloc[i]})"
        )
    rows = pd.concat([follower, leader], ignore_index=True)
    rows = rows.sort_values(["vid", "frame", "is_follower_row"], ascending=[True, True, False])
    rows = rows.drop_duplicates(["vid", "frame"], keep="first")
    # following: the follower row whose preceding is this vehicle at this frame
    claims = follower[["prec", "frame", "vid"]].drop_duplicates(["prec", "frame"])
    rows = rows.merge(
        claims.rename(columns={"prec": "vid", "vid": "foll"}), on=["vid", "frame"], how="left"
    )
    num = pd.to_numeric(rows["vid"], errors="coerce")
    rows = rows.assign(_n=num.fillna(np.inf)).sort_values(["_n", "vid", "frame"], kind="stable")
    ids = pd.concat([rows["vid"], rows["prec"], rows["foll"]], ignore_index=True)
    ids = ids.where(~(ids.isna() | (ids.astype(str) == "0")), None)
    uniq = sorted({i for i in ids.dropna().unique()}, key=lambda s: (len(s), s))
    cats = [f"{period}:{u}" for u in uniq]
    codes = pd.Categorical(ids, categories=uniq).codes.reshape(3, len(rows))
    cols = [pd.Categorical.from_codes(c, categories=cats) for c in codes]
    frame = rows["frame"].to_numpy(dtype=np.int64)
    raw = pd.DataFrame(
        {
            "vehicle_id": cols[0],
            "frame": frame,
            "t": frame * DEFAULT_DT,
            "y": rows["y"].to_numpy(),
            "v": rows["v"].to_numpy(),
            "a": rows["a"].to_numpy(),
            "lane": rows["lane"].to_numpy(dtype=np.int64),
            "preceding": cols[1],
            "following": cols[2],
            "length": rows["length"].to_numpy(),
        }
    )
    n_leader_only = int((~rows["is_follower_row"]).sum())
    report.note(
        f"raw table from pairs: {len(follower)} follower rows and {n_leader_only} "
        "leader-only rows (from the preceding_* columns)"
    )
    raw.attrs.update({"source": source, "dt": DEFAULT_DT, "periods": [period]})
    return raw
