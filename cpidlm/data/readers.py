"""Readers of the tabular trajectory formats into :class:`~cpidlm.data.platoon.Platoon`.

- :func:`read_wide_platoons`: one CSV per platoon with columns ``t1, ID1, Y1, v1, a1, ...,
  ID6, Y6, v6, a6`` (``ngsim-i80-platoons``), metric.
- :func:`read_pair_manifest`: a folder of leader-follower pair CSVs listed by a
  ``manifest.csv`` (``ngsim-i80-pairs`` in feet, ``openacc-astazero`` in metres); the
  pairs of one run can be chained back into platoons.

The official NGSIM layout has its own reader in :mod:`cpidlm.data.ngsim`, the interchange
format in :mod:`cpidlm.data.interchange`. Every reader validates what it builds and
returns a :class:`~cpidlm.data.report.LoadResult` saying what it dropped or assumed.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.data.quality import GapPolicy, apply_gap_policy
from cpidlm.data.report import LoadReport, LoadResult
from cpidlm.data.resample import Piece, VehicleTrack, regrid
from cpidlm.data.units import DEFAULT_DT, DEFAULT_VEHICLE_LENGTH, FOOT


def check_time_column(
    t: np.ndarray, where: object, dt: float = DEFAULT_DT, column: str = "t"
) -> None:
    """Raise :class:`DataError` unless ``t`` is finite, strictly increasing and on a ``dt`` grid.

    Args:
        t: sample times, s, shape (T,).
        where: file name for the message.
        dt: expected step, s.
        column: name of the time column, for the message.
    """
    if len(t) == 0:
        raise DataError(where, "file has no rows")
    if not np.isfinite(t).all():
        row = int(np.flatnonzero(~np.isfinite(t))[0])
        raise DataError(where, f"column {column!r} has NaN or inf at row {row}")
    steps = np.diff(t)
    if (steps == 0).any():
        row = int(np.flatnonzero(steps == 0)[0]) + 1
        raise DataError(where, f"duplicate frame: {column} = {t[row]} repeats at row {row}")
    if (steps < 0).any():
        row = int(np.flatnonzero(steps < 0)[0]) + 1
        raise DataError(where, f"time not increasing: {column} goes back at row {row}")
    off_grid = np.abs(steps - dt) > 0.01 * dt
    if off_grid.any():
        row = int(np.flatnonzero(off_grid)[0]) + 1
        raise DataError(
            where,
            f"time step {steps[row - 1]:.4g} s at row {row} is not dt = {dt} s: missing frames "
            "or a different sampling rate; read it with resample=true (another rate) or "
            "split_at_gaps=<seconds> (gaps), options of the interchange and wide readers",
        )


def _require_columns(df: pd.DataFrame, columns: list[str], where: object) -> None:
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise DataError(where, f"missing column(s) {missing}; found {list(df.columns)}")


def _check_finite(df: pd.DataFrame, columns: list[str], where: object) -> None:
    values = df[columns].to_numpy(dtype=np.float64)
    bad = ~np.isfinite(values)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise DataError(where, f"column {columns[col]!r} has NaN or inf at row {int(row)}")


def _read_csv(path: Path) -> pd.DataFrame:
    try:
        return pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise DataError(path, f"cannot parse as CSV ({type(err).__name__}: {err})") from None


# -- wide platoon CSVs ---------------------------------------------------------------------
_WIDE_COLUMN = re.compile(r"^(ID|Y|v|a)(\d+)$")


def read_wide_platoon_file(
    path: str | Path,
    vehicle_length: float = DEFAULT_VEHICLE_LENGTH,
    id_prefix: str = "ngsim-i80-platoons",
    dt: float = DEFAULT_DT,
    resample: bool = False,
    split_at_gaps: float | None = None,
) -> Platoon | list[Platoon]:
    """Read one wide platoon CSV (``t1`` then ``IDk, Yk, vk, ak`` for k = 1..n, 1 = front).

    Args:
        path: the CSV file. Positions in m, speeds in m/s, accelerations in m/s^2.
        vehicle_length: length given to every vehicle (the files have none), m.
        id_prefix: namespace for the vehicle ids, so they are unique across datasets.
        dt: expected sampling step, s.
        resample, split_at_gaps: another sampling rate and gaps in the recording, see
            :mod:`cpidlm.data.resample`; with either, a list of platoons is returned.
    """
    path = Path(path)
    df = _read_csv(path)
    _require_columns(df, ["t1"], path)
    positions = sorted({int(m.group(2)) for c in df.columns if (m := _WIDE_COLUMN.match(c))})
    if not positions:
        raise DataError(path, "no vehicle columns (ID1, Y1, v1, a1, ...) found")
    columns = [f"{q}{k}" for k in positions for q in ("ID", "Y", "v", "a")]
    _require_columns(df, columns, path)
    if positions != list(range(1, len(positions) + 1)):
        raise DataError(
            path, f"vehicle columns are numbered {positions}, expected 1..n without holes"
        )
    _check_finite(df, ["t1", *columns], path)
    regridding = bool(resample) or split_at_gaps is not None
    if not regridding:
        check_time_column(df["t1"].to_numpy(np.float64), path, dt=dt, column="t1")
    ids = []
    for k in positions:
        unique = df[f"ID{k}"].unique()
        if len(unique) != 1:
            raise DataError(
                path, f"column ID{k} holds several vehicle ids {unique[:5]}; one expected"
            )
        ids.append(f"{id_prefix}:{int(unique[0])}")
    x = np.stack([df[f"Y{k}"].to_numpy(np.float64) for k in positions])
    v = np.stack([df[f"v{k}"].to_numpy(np.float64) for k in positions])
    a = np.stack([df[f"a{k}"].to_numpy(np.float64) for k in positions])
    if np.median(v) > 45.0:  # 45 m/s ~ 100 mph: a median above it means feet per second
        raise DataError(
            path, f"median speed {np.median(v):.1f} is implausible in m/s: are the units feet?"
        )
    t = df["t1"].to_numpy(np.float64)
    if regridding:
        tracks = [VehicleTrack(i, t, x[k], v[k], a[k]) for k, i in enumerate(ids)]
        pieces = regrid(tracks, dt, bool(resample), split_at_gaps, str(path))
    else:
        pieces = [Piece(t0=float(t[0]), x=x, v=v, a=a)]
    platoons = [
        Platoon(
            platoon_id=path.stem if len(pieces) == 1 else f"{path.stem}#{k}",
            vehicle_ids=tuple(ids),
            x=piece.x,
            v=piece.v,
            a=piece.a,
            length=np.full(len(ids), float(vehicle_length)),
            dt=dt,
            t0=piece.t0,
            source=str(path),
        ).validate(allow_negative_gaps=True)
        for k, piece in enumerate(pieces)
    ]
    return platoons if regridding else platoons[0]


def read_wide_platoons(
    path: str | Path,
    vehicle_length: float = DEFAULT_VEHICLE_LENGTH,
    id_prefix: str = "ngsim-i80-platoons",
    dt: float = DEFAULT_DT,
    negative_gaps: GapPolicy = "error",
    min_steps: int = 1,
    resample: bool = False,
    split_at_gaps: float | None = None,
) -> LoadResult:
    """Read every wide platoon CSV of a folder (or one file). See :func:`read_wide_platoon_file`.

    ``negative_gaps`` and ``min_steps`` choose what happens to overlapping vehicles, see
    :func:`cpidlm.data.quality.apply_gap_policy`; ``resample`` and ``split_at_gaps``
    another sampling rate and gaps, see :mod:`cpidlm.data.resample`.
    """
    path = Path(path)
    files = sorted(path.glob("*.csv")) if path.is_dir() else [path]
    if not path.exists():
        raise DataError(path, "no such file or folder; set paths.data_root or $CPIDLM_DATA")
    if not files:
        raise DataError(path, "folder has no *.csv platoon files")
    report = LoadReport(str(path))
    report.note(f"no vehicle lengths in the files: every vehicle given {vehicle_length} m")
    platoons = []
    for f in files:
        read = read_wide_platoon_file(f, vehicle_length, id_prefix, dt, resample, split_at_gaps)
        platoons += read if isinstance(read, list) else [read]
    if resample:
        report.note(f"resample=true: every vehicle interpolated linearly onto the {dt} s grid")
    if split_at_gaps is not None and len(platoons) > len(files):
        report.note(
            f"split_at_gaps={split_at_gaps} s: {len(files)} files cut into "
            f"{len(platoons)} platoons at their gaps"
        )
    return LoadResult(apply_gap_policy(platoons, negative_gaps, report, min_steps), report)


# -- pair CSVs with a manifest ------------------------------------------------------------
PAIR_COLUMNS = [
    "t",
    "x_follower",
    "v_follower",
    "a_follower",
    "x_leader",
    "v_leader",
    "a_leader",
    "leader_length",
    "spacing",
    "dv",
]

MAKE_LENGTHS_M = {
    # Overall lengths from the makers' published specifications (rounded to 5 cm), for
    # the OpenACC AstaZero vehicles, whose files carry leader_length = 0.
    "Audi A8": 5.17,
    "Audi A6": 4.94,
    "BMW X5": 4.92,
    "Mercedes AClass": 4.42,
    "Tesla Model3": 4.69,
}


def _pair_length(value: float, make: str | None, units: float, report: LoadReport) -> float:
    if value > 0:
        return float(value) * units
    if make in MAKE_LENGTHS_M:
        report.note("leader_length 0 in the files: lengths taken from the vehicle makes")
        return MAKE_LENGTHS_M[make]
    report.note(f"leader_length 0 and unknown make: default length {DEFAULT_VEHICLE_LENGTH} m")
    return DEFAULT_VEHICLE_LENGTH


def _manifest_units(row: pd.Series, manifest: Path) -> float:
    unit = str(row.get("units", "m")).strip().lower()
    if unit in ("ft", "feet", "foot"):
        return FOOT
    if unit in ("m", "metre", "meter", "metres", "meters", "si"):
        return 1.0
    raise DataError(manifest, f"unknown units {unit!r} in column 'units' (use 'ft' or 'm')")


def _read_pair_file(
    path: Path, units: float, dt: float, spacing: str, leader_make: str | None, report: LoadReport
) -> pd.DataFrame:
    """Read, check and convert one pair file; adds ``net_gap`` (m) from ``spacing`` and
    ``attrs["leader_length_m"]``."""
    df = _read_csv(path)
    _require_columns(df, PAIR_COLUMNS, path)
    _check_finite(df, PAIR_COLUMNS, path)
    check_time_column(df["t"].to_numpy(np.float64), path, dt=dt)
    for col in PAIR_COLUMNS[1:]:  # everything but time scales with the length unit
        df[col] = df[col].to_numpy(np.float64) * units
    median_speed = float(np.median(df["v_follower"]))
    if median_speed > 45.0:
        raise DataError(
            path,
            f"median speed {median_speed:.1f} m/s after conversion is implausible: "
            "are the units in manifest.csv right (feet versus metres)?",
        )
    # The files' "spacing" must agree with the positions, as either front-to-front distance
    # or net gap (ngsim-i80-pairs turns out to store the net gap: x_l - x_f - leader_length).
    front_to_front = df["x_leader"] - df["x_follower"]
    error_front = float(np.abs(front_to_front - df["spacing"]).max())
    error_net = float(np.abs(front_to_front - df["leader_length"] - df["spacing"]).max())
    if min(error_front, error_net) > 0.5:
        raise DataError(
            path,
            f"spacing differs from x_leader - x_follower (and from the net gap) by up to "
            f"{min(error_front, error_net):.2f} m: positions and spacing disagree",
        )
    if float(df["leader_length"].iloc[0]) <= 0:
        df.attrs["spacing_is"] = "undetermined by the file (leader_length 0)"
    else:
        df.attrs["spacing_is"] = "the net gap" if error_net <= error_front else "front-to-front"
    leader_length = _pair_length(float(df["leader_length"].iloc[0]), leader_make, 1.0, report)
    df.attrs["leader_length_m"] = leader_length
    if spacing == "auto":
        if float(df["leader_length"].iloc[0]) <= 0:
            raise DataError(
                path,
                "leader_length is 0, so spacing could be front-to-front or bumper-to-"
                "bumper: set spacing='net' or spacing='front' for this dataset",
            )
        df["net_gap"] = front_to_front - df["leader_length"]
    elif spacing == "net":
        df["net_gap"] = df["spacing"]
    elif spacing == "front":
        df["net_gap"] = df["spacing"] - leader_length
    else:
        raise ValueError(f"spacing must be 'auto', 'net' or 'front', got {spacing!r}")
    return df


def read_pair_manifest(
    path: str | Path,
    id_prefix: str | None = None,
    assemble_platoons: bool = False,
    include_unlisted: bool = False,
    follower_length: float = DEFAULT_VEHICLE_LENGTH,
    dt: float = DEFAULT_DT,
    negative_gaps: GapPolicy = "error",
    min_steps: int = 1,
    spacing: str = "auto",
    select: Mapping[str, Any] | None = None,
) -> LoadResult:
    """Read leader-follower pair CSVs listed in ``<path>/manifest.csv``.

    Each manifest row names a file (``path`` column, resolved against the folder, with a
    fallback to the bare file name) and gives ``units`` (``ft`` or ``m``), the follower and
    leader ids (``follower``/``leader``) or positions (``follower_position``/
    ``leader_position``), and the recording (``src`` or ``run``). Vehicle ids become
    ``"<prefix>:<run>:<id>"``, unique across recordings.

    Args:
        path: the folder holding ``manifest.csv``.
        id_prefix: namespace of the vehicle ids (default: the folder name).
        assemble_platoons: chain the pairs of one run whose follower and leader positions
            link up (OpenACC) into one platoon on their common time base.
        include_unlisted: also read pair CSVs in the folder that the manifest does not list
            (files identical to a listed one are skipped and reported).
        follower_length: length of a follower when nothing else gives it, m (used only for
            gaps behind it when pairs are chained).
        dt: expected sampling step, s.
        negative_gaps, min_steps: what to do with overlapping vehicles, see
            :func:`cpidlm.data.quality.apply_gap_policy`.
        spacing: how to read the ``spacing`` column: ``"auto"`` uses the positions and
            ``leader_length`` (and refuses when the length is 0), ``"net"`` takes it as the
            bumper-to-bumper gap, ``"front"`` as front-to-front distance. The net gap is
            what the platoon keeps: follower positions are re-referenced to
            ``x_leader - length_leader - net_gap``.
        select: keep only manifest rows whose columns equal these values, e.g.
            ``{"acc_engaged": False}`` for OpenACC's human-driven runs (compared as text,
            case-insensitively, so ``False`` matches ``false`` and ``FALSE``).
    """
    folder = Path(path)
    manifest_path = folder / "manifest.csv"
    if not manifest_path.exists():
        raise DataError(folder, "no manifest.csv; set paths.data_root or $CPIDLM_DATA")
    manifest = _read_csv(manifest_path)
    _require_columns(manifest, ["path", "units"], manifest_path)
    prefix = id_prefix or folder.name
    report = LoadReport(str(folder))
    has_ids = {"follower", "leader"} <= set(manifest.columns)
    has_positions = {"follower_position", "leader_position"} <= set(manifest.columns)
    if not (has_ids or has_positions):
        raise DataError(
            manifest_path,
            "needs columns follower/leader (ids) or follower_position/leader_position",
        )
    run_col = "src" if "src" in manifest.columns else "run" if "run" in manifest.columns else None

    def resolve(p: str) -> Path:
        candidate = folder / p
        return candidate if candidate.exists() else folder / Path(p).name

    listed = [resolve(p) for p in manifest["path"]]
    for f in listed:
        if not f.exists():
            raise DataError(manifest_path, f"lists {f.name}, which is not in {folder}")
    all_listed = set(listed)
    if select:
        keep = np.ones(len(manifest), dtype=bool)
        for column, value in select.items():
            if column not in manifest.columns:
                raise DataError(
                    manifest_path,
                    f"data.loader.select names column {column!r}, which the manifest lacks; "
                    f"it has {list(manifest.columns)}",
                )
            keep &= manifest[column].astype(str).str.lower().eq(str(value).lower()).to_numpy()
        if not keep.any():
            raise DataError(
                manifest_path, f"no manifest row matches data.loader.select={dict(select)}"
            )
        report.drop("pair files", int((~keep).sum()), f"not selected by {dict(select)}")
        manifest = manifest[keep].reset_index(drop=True)
        listed = [f for f, k in zip(listed, keep, strict=True) if k]

    pairs = []  # (run, follower_key, leader_key, frame, row)
    for row, file in zip(manifest.itertuples(index=False), listed, strict=True):
        row_s = pd.Series(row._asdict())
        units = _manifest_units(row_s, manifest_path)
        run = str(getattr(row, run_col)) if run_col else folder.name
        if has_ids:
            f_key, l_key = f"{int(row.follower)}", f"{int(row.leader)}"
        else:
            f_key, l_key = f"p{int(row.follower_position)}", f"p{int(row.leader_position)}"
        df = _read_pair_file(file, units, dt, spacing, row_s.get("leader_make"), report)
        report.note(
            f"spacing column checked against positions: {df.attrs['spacing_is']}; read as "
            + {
                "auto": "the file says",
                "net": "the net gap (spacing=net)",
                "front": "front-to-front (spacing=front)",
            }[spacing]
        )
        pairs.append((run, f_key, l_key, df, row_s, file))

    unlisted = sorted(set(folder.rglob("*.csv")) - all_listed - {manifest_path})
    if unlisted and not include_unlisted:
        report.drop(
            "pair files",
            len(unlisted),
            "not listed in manifest.csv (include_unlisted=true reads them)",
        )
    elif unlisted:
        digests = {hashlib.md5(f.read_bytes()).hexdigest() for f in listed}
        duplicates = 0
        for file in unlisted:
            digest = hashlib.md5(file.read_bytes()).hexdigest()
            if digest in digests:
                duplicates += 1
                continue
            digests.add(digest)
            m = re.search(r"run(.+)_f(\d+)_l(\d+)_\d+\.csv$", file.name)
            if not m:
                report.drop(
                    "pair files", 1, f"{file.name}: name does not give run, follower and leader"
                )
                continue
            units = FOOT if "ngsim" in file.name else 1.0
            df = _read_pair_file(file, units, dt, spacing, None, report)
            pairs.append((m.group(1), m.group(2), m.group(3), df, None, file))
        report.drop("pair files", duplicates, "byte-identical copies of another pair file")

    if assemble_platoons:
        platoons = _assemble(pairs, prefix, follower_length, dt, report)
    else:
        platoons = []
        for run, f_key, l_key, df, row_s, file in pairs:
            length_lead = df.attrs["leader_length_m"]
            x_follower = df["x_leader"].to_numpy() - length_lead - df["net_gap"].to_numpy()
            meta = {"run": run} if row_s is None else {**row_s.to_dict(), "run": run}
            meta["file"] = file.name
            platoons.append(
                Platoon(
                    platoon_id=file.stem,
                    vehicle_ids=(f"{prefix}:{run}:{l_key}", f"{prefix}:{run}:{f_key}"),
                    x=np.stack([df["x_leader"].to_numpy(), x_follower]),
                    v=np.stack([df["v_leader"], df["v_follower"]]),
                    a=np.stack([df["a_leader"], df["a_follower"]]),
                    length=np.array([length_lead, follower_length]),
                    dt=dt,
                    t0=float(df["t"].iloc[0]),
                    source=str(file),
                    lane=_lane(meta),
                    meta=meta,
                ).validate(allow_negative_gaps=True)
            )
    return LoadResult(apply_gap_policy(platoons, negative_gaps, report, min_steps), report)


def _lane(meta: dict) -> int | None:
    lane = meta.get("lane")
    try:
        return None if lane is None or pd.isna(lane) else int(lane)
    except (TypeError, ValueError):
        return None


def _assemble(
    pairs, prefix: str, follower_length: float, dt: float, report: LoadReport
) -> list[Platoon]:
    """Chain pairs of each run (leader of pair k = follower of pair k-1) on their common time."""
    by_run: dict[str, list] = {}
    for item in pairs:
        by_run.setdefault(item[0], []).append(item)
    platoons = []
    for run, items in sorted(by_run.items()):
        followers = {it[1]: it for it in items}
        leaders = {it[2] for it in items}
        heads = [it for it in items if it[2] not in followers]  # pairs whose leader leads
        if len(heads) != 1:
            report.drop("runs", 1, f"run {run}: pairs do not form one chain ({len(heads)} heads)")
            continue
        chain = [heads[0]]
        while True:
            nxt = [it for it in items if it[2] == chain[-1][1]]
            if not nxt:
                break
            chain.append(nxt[0])
        if len(chain) != len(items) or len(leaders) != len(items):
            report.drop("runs", 1, f"run {run}: pairs branch, not one chain")
            continue
        t_common = chain[0][3]["t"].to_numpy()
        for it in chain[1:]:
            t_common = np.intersect1d(np.round(t_common, 3), np.round(it[3]["t"].to_numpy(), 3))
        if len(t_common) == 0:
            report.drop("runs", 1, f"run {run}: pairs share no time steps")
            continue
        frames = [it[3].set_index(np.round(it[3]["t"].to_numpy(), 3)).loc[t_common] for it in chain]
        lengths = [it[3].attrs["leader_length_m"] for it in chain]
        last_make = None if chain[-1][4] is None else chain[-1][4].get("follower_make")
        lengths.append(MAKE_LENGTHS_M.get(last_make, follower_length))
        # Pair files of one run may reference positions differently (OpenACC: a drift of a
        # few metres between files for the same car), so positions are rebuilt from the
        # platoon leader's and the measured net gaps, which is what gap errors are about.
        x = [frames[0]["x_leader"].to_numpy()]
        for k, frame in enumerate(frames):
            x.append(x[-1] - lengths[k] - frame["net_gap"].to_numpy())
        v = [frames[0]["v_leader"].to_numpy()] + [f["v_follower"].to_numpy() for f in frames]
        a = [frames[0]["a_leader"].to_numpy()] + [f["a_follower"].to_numpy() for f in frames]
        speed_mismatch = (
            max(
                float(
                    np.abs(
                        frames[k]["v_leader"].to_numpy() - frames[k - 1]["v_follower"].to_numpy()
                    ).max()
                )
                for k in range(1, len(frames))
            )
            if len(frames) > 1
            else 0.0
        )
        if speed_mismatch > 0.1:
            report.drop(
                "runs",
                1,
                f"run {run}: chained pairs disagree on speeds by {speed_mismatch:.2f} m/s",
            )
            continue
        report.note("chained platoons: follower positions rebuilt from the leader and the net gaps")
        ids = [f"{prefix}:{run}:{chain[0][2]}"] + [f"{prefix}:{run}:{it[1]}" for it in chain]
        meta = {"run": run, "files": [it[5].name for it in chain]}
        if chain[0][4] is not None:
            meta.update(
                {
                    k: chain[0][4].get(k)
                    for k in ("acc_engaged", "is_av_follower")
                    if k in chain[0][4]
                }
            )
        platoons.append(
            Platoon(
                platoon_id=f"{prefix}:{run}",
                vehicle_ids=tuple(ids),
                x=np.stack(x),
                v=np.stack(v),
                a=np.stack(a),
                length=np.array(lengths),
                dt=dt,
                t0=float(t_common[0]),
                source=str(chain[0][5].parent),
                meta=meta,
            ).validate(allow_negative_gaps=True)
        )
    return platoons
