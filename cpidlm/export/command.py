"""What ``python export.py`` does (``cpidlm/configs/export.yaml``).

1. Parameters of every driver of ``export.split``, from ``export.source``:

   - ``model``: the run's model (``run=<folder>|latest``), the parameters it emits at the
     first predicted step of each window (CPIDLM, the *_idm family; a run of ``idm`` gives
     its calibrated global parameters);
   - ``ekf``: the constrained EKF run offline over each driver's recording;
   - ``calibration``: a parameter file of ``python -m cpidlm.calibrate``
     (``export.calibration_file``; global or per driver).

2. Files in ``export.out_dir`` (default ``<run>/export/<data>-<source>-<split>`` or
   ``outputs/export/<data>-<source>-<split>``, ``<data>`` the data config's name):
   ``parameters.csv``, ``parameters.parquet`` (the long table), ``summary.csv`` (median,
   quartiles, IQR per driver), ``parameters.json`` (both, with the provenance),
   ``drivers.rou.xml`` (SUMO vTypes and distributions), ``vtype_distribution.json`` (the
   fitted distribution) and ``export.md`` / ``provenance.json``.
3. Every file is read back and compared with what was written (round trip); SUMO loads the
   route file (``export.sumo.load_check``) and, with ``export.sumo.check.enabled``, drives
   ``export.sumo.check.platoons`` recorded platoons of the split with the exported vTypes
   and compares the followers with the project's rollout (``sumo_check.csv``).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from cpidlm.config_dir import plain
from cpidlm.data.datamodule import PreparedData
from cpidlm.data.errors import DataError
from cpidlm.data.run_data import data_for_eval
from cpidlm.export import formats, sumo
from cpidlm.export.parameters import (
    constant_parameter_sequences,
    describe_source,
    driver_lengths,
    ekf_parameter_sequences,
    parameter_sequences,
)
from cpidlm.output_folders import check_output_folder
from cpidlm.physics.idm import PARAM_NAMES
from cpidlm.reporting import provenance_markdown, provenance_record, to_markdown
from cpidlm.training.runs import find_run, load_run

log = logging.getLogger("cpidlm")
SOURCES = ("model", "ekf", "calibration")


def load_dataset(
    cfg: DictConfig, ckpt: dict[str, Any] | None, run_dir: Path | None
) -> tuple[PreparedData, str]:
    """``cfg.dataset`` (a data config name, split as that config splits it), else the
    run's own data with its saved split.

    (The key is ``dataset``, not ``data``: ``data`` is train.py's config group, and Hydra
    reads ``data=<name>`` on the command line as a group override.)"""
    if cfg.dataset is None and ckpt is None:
        raise DataError(
            "dataset",
            "this needs a dataset: pass dataset=<data config> (e.g. dataset=ngsim_i80_pairs), "
            "or run=<folder> to use that run's data and split",
        )
    view = OmegaConf.create({"dataset": cfg.dataset, "paths": plain(cfg.paths)})
    return data_for_eval(view, ckpt or {}, run_dir or Path("."))


def _calibration_params(path: str | Path) -> tuple[dict[str, np.ndarray] | np.ndarray, float]:
    """Global (5,) or per-driver parameters and delta from a calibration parameter file."""
    from cpidlm.physics.calibration import load_parameter_file

    payload = load_parameter_file(path)

    def vec(entry: dict[str, Any]) -> np.ndarray:
        try:
            return np.array([float(entry["params"][n]) for n in PARAM_NAMES])
        except (KeyError, TypeError, ValueError) as err:
            raise DataError(path, f"malformed parameters ({err}): expected params.v0 ...") from err

    if "global" in payload:
        return vec(payload["global"]), float(payload["global"].get("delta", 4.0))
    if "drivers" in payload and payload["drivers"]:
        drivers = payload["drivers"]
        deltas = {float(e.get("delta", 4.0)) for e in drivers.values()}
        if len(deltas) != 1:
            raise DataError(path, f"drivers calibrated with different delta {sorted(deltas)}")
        return {str(d): vec(e) for d, e in drivers.items()}, deltas.pop()
    raise DataError(path, "the calibration file has neither 'global' nor 'drivers' parameters")


def collect_parameters(cfg: DictConfig) -> tuple[pd.DataFrame, PreparedData, dict[str, Any]]:
    """The sequence table of ``export.source``, the data and the provenance fields."""
    ex = cfg.export
    if ex.source not in SOURCES:
        raise DataError("export.source", f"must be one of {SOURCES}, got {ex.source!r}")
    split, stride = str(ex.split), int(ex.stride)
    source: dict[str, Any] = {"source": ex.source, "split": split, "stride": stride}
    if ex.source == "model":
        run_dir = find_run(cfg.run, cfg.paths.runs)
        model, ckpt = load_run(run_dir)
        data, data_name = load_dataset(cfg, ckpt, run_dir)
        name = ckpt["model_cfg"]["name"]
        try:
            seq = parameter_sequences(model, data, split, stride)
        except DataError as err:
            raise DataError(run_dir, f"model {name}: {err.problem}") from err
        source.update(run=str(run_dir), model=name)
    elif ex.source == "ekf":
        from cpidlm.estimation.ekf import EKFConfig

        if cfg.dataset is None:  # the run's data and split
            run_dir = find_run(cfg.run, cfg.paths.runs)
            data, data_name = load_dataset(cfg, load_run(run_dir)[1], run_dir)
            source["run"] = str(run_dir)
        else:
            data, data_name = load_dataset(cfg, None, None)
        ekf_cfg = plain(ex.ekf)
        interval = float(ekf_cfg.pop("interval"))
        config = EKFConfig(**ekf_cfg)
        seq = ekf_parameter_sequences(data, split, config, interval=interval, stride=stride)
        source.update(
            model="ekf", ekf_interval_s=interval, **{f"ekf.{k}": v for k, v in ekf_cfg.items()}
        )
    else:
        if not ex.calibration_file:
            raise DataError(
                "export.calibration_file",
                "export.source=calibration needs the parameter file of "
                "`python -m cpidlm.calibrate` (export.calibration_file=<json>)",
            )
        params, delta = _calibration_params(ex.calibration_file)
        if cfg.dataset is None:
            run_dir = find_run(cfg.run, cfg.paths.runs)
            _, ckpt = load_run(run_dir)
            data, data_name = load_dataset(cfg, ckpt, run_dir)
            source["run"] = str(run_dir)
        else:
            data, data_name = load_dataset(cfg, None, None)
        seq = constant_parameter_sequences(
            params, data, split, stride, delta=delta, missing=str(ex.missing_drivers)
        )
        source.update(model="calibration", calibration_file=str(ex.calibration_file))
    source.update(data=data_name, data_fingerprint=data.fingerprint)
    return seq, data, describe_source(**source)


def export_label(data_name: str, source: str, split: str) -> str:
    """The name of an export folder: ``<data>-<source>-<split>``, so exports of one run on
    different datasets, sources or splits sit side by side."""
    return f"{data_name}-{source}-{split}"


def default_out_dir(cfg: DictConfig, source: dict[str, Any]) -> Path:
    """``export.out_dir``, else ``<run>/export/<label>`` (the run's model, or the run's data
    and split), else ``outputs/export/<label>`` (:func:`export_label`)."""
    if cfg.export.out_dir:
        return Path(cfg.export.out_dir)
    label = export_label(source["data"], source["source"], source["split"])
    if "run" in source:
        return Path(source["run"]) / "export" / label
    return Path(cfg.paths.root) / "outputs" / "export" / label


def find_export(folder: Path, data_name: str, split: str, own_data: bool = False) -> Path:
    """The parameter file of the export of ``data_name``'s ``split`` in ``folder``: a run
    folder (its ``export/<data>-<source>-<split>/``, the model's when there are several
    sources) or an export folder itself. ``own_data``: ``data_name`` is the run's own data
    (the command that writes the export then needs no ``dataset=``).

    Raises:
        DataError: naming the exports that are there and the command that writes the one
            asked for.
    """
    folder = Path(folder)
    if (folder / "parameters.json").exists():
        return folder / "parameters.json"
    found = sorted((folder / "export").glob(f"{data_name}-*-{split}/parameters.json"))
    own = folder / "export" / export_label(data_name, "model", split) / "parameters.json"
    if own in found or len(found) == 1:
        return own if own in found else found[0]
    there = sorted(p.parent.name for p in (folder / "export").glob("*/parameters.json"))
    if found:
        raise DataError(folder, f"several exports of {data_name} ({split}): pass one of {there}")
    dataset = "" if own_data else f" dataset={data_name}"
    hint = f"python export.py run={folder}{dataset} export.split={split}"
    raise DataError(
        folder,
        f"no export of {data_name} ({split} split) here"
        + (f" (there are {there})" if there else "")
        + f": write it with `{hint}`, or pass the parameter file",
    )


def write_export(
    seq: pd.DataFrame,
    out_dir: Path,
    lengths: dict[str, float] | float,
    source: dict[str, Any],
    settings: sumo.SumoSettings,
) -> dict[str, Path]:
    """Write every format and check that each reads back to what was written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = formats.summarize(seq)
    paths = {
        "csv": formats.write_sequences(seq, out_dir / "parameters.csv"),
        "parquet": formats.write_sequences(seq, out_dir / "parameters.parquet"),
        "summary": formats.write_summary(summary, out_dir / "summary.csv"),
        "json": formats.write_parameter_json(seq, out_dir / "parameters.json", source),
    }
    route, fit = sumo.write_route_file(
        summary, out_dir / "drivers.rou.xml", lengths, settings, source
    )
    paths["sumo"] = route
    paths["distribution"] = out_dir / "vtype_distribution.json"
    paths["distribution"].write_text(json.dumps(fit, indent=1) + "\n")
    check_round_trip(seq, summary, paths)
    return paths


def check_round_trip(seq: pd.DataFrame, summary: pd.DataFrame, paths: dict[str, Path]) -> None:
    """Read every written file back; raise if any value differs from what was written."""
    expected = formats.check_sequences(seq)
    for key in ("csv", "parquet"):
        pd.testing.assert_frame_equal(
            formats.read_sequences(paths[key]), expected, check_exact=True
        )
    back, _, _ = formats.read_parameter_json(paths["json"])
    pd.testing.assert_frame_equal(back, expected, check_exact=True)
    cols = formats.summary_columns(formats.has_response(summary))
    pd.testing.assert_frame_equal(
        formats.read_summary(paths["summary"])[cols], summary[cols], check_exact=True,
        check_dtype=False,
    )  # fmt: skip
    vtypes, dists = sumo.read_route_file(paths["sumo"])
    drivers = vtypes[vtypes["id"].isin(dists[sumo.DRIVER_DISTRIBUTION])].set_index("driver")
    medians = summary[[f"{n}_median" for n in PARAM_NAMES]].to_numpy(float)
    if list(drivers.index) != [str(d) for d in summary.index] or not np.array_equal(
        drivers[list(PARAM_NAMES)].to_numpy(float), medians
    ):
        raise AssertionError(f"{paths['sumo']}: vTypes do not read back to the driver medians")


def check_default_out_dir(cfg: DictConfig) -> None:
    """The folder the default ``export.out_dir`` lies in (``<run>/export`` or
    ``outputs/export``, :func:`default_out_dir`) is writable, checked before the parameters
    are computed (an explicit ``export.out_dir`` is checked with the config)."""
    if cfg.export.out_dir:
        return
    if cfg.export.source == "model" or cfg.dataset is None:
        base, key = find_run(cfg.run, cfg.paths.runs) / "export", "export.out_dir"
    else:
        base, key = Path(cfg.paths.root) / "outputs" / "export", "paths.root"
    check_output_folder(base, key)


def run_export(cfg: DictConfig) -> dict[str, Any]:
    """``python export.py``: see the module docstring."""
    check_default_out_dir(cfg)
    seq, data, source = collect_parameters(cfg)
    ex = cfg.export
    out_dir = default_out_dir(cfg, source)
    sumo_cfg = plain(ex.sumo)
    settings = sumo.SumoSettings(**sumo_cfg["settings"])
    lengths = driver_lengths(data)
    paths = write_export(seq, out_dir, lengths, source, settings)
    summary = formats.summarize(seq)
    record = provenance_record(
        OmegaConf.to_yaml(cfg),
        data.fingerprint,
        {**source, "drivers": len(summary), "rows": len(seq), "round_trip": "identical"},
    )
    notes: list[str] = []
    if sumo_cfg["load_check"]:
        problems = sumo.load_check(paths["sumo"], out_dir / "sumo_load")
        record["sumo_load_warnings"] = len(problems)
        notes.append(
            "SUMO loads `drivers.rou.xml` "
            + ("without warnings." if not problems else f"with {len(problems)} warnings:")
        )
        notes += [f"    {p}" for p in problems]
        for p in problems:
            log.warning("SUMO: %s", p)
    check = sumo_cfg["check"]
    table = None
    if check["enabled"]:
        drivers = set(summary.index)
        chosen = [
            p
            for p in data.splits[str(ex.split)]
            if p.n_vehicles >= 2 and set(p.vehicle_ids[1:]) <= drivers
        ][: int(check["platoons"])]
        if not chosen:
            raise DataError(out_dir, "no platoon of the split has all its followers exported")
        table = sumo.sumo_check(chosen, paths["sumo"], out_dir / "sumo_check", settings)
        table.to_csv(out_dir / "sumo_check.csv")
        record["sumo_check_max_speed_rmse"] = float(table["speed_rmse"].max())
    md = [f"# Driver parameter export: {source.get('model')} on {source['data']} ({ex.split})",
          "", provenance_markdown(record), "", "## Files", ""]  # fmt: skip
    md += [f"- `{p.name}`" for p in paths.values()]
    md += ["", "## Per-driver medians (first 20 drivers)", ""]
    med = summary[[f"{n}_median" for n in formats.summarised(summary)]].head(20)
    md += [to_markdown(med), ""]
    if notes:
        md += ["## SUMO", "", *notes, ""]
    if table is not None:
        md += [
            "## SUMO check (speed RMSE in m/s, gap RMSE in m: SUMO vs our rollout)",
            "",
            to_markdown(table.reset_index(drop=True).assign(platoon=table.index.tolist())
                        .set_index("platoon"), digits=4),
            "",
        ]  # fmt: skip
    (out_dir / "export.md").write_text("\n".join(md))
    (out_dir / "provenance.json").write_text(json.dumps(record, indent=1, default=str))
    print(
        f"exported {len(summary)} drivers ({len(seq)} rows, source {source.get('model')}) "
        f"to {out_dir}; files read back identical"
    )
    for n in notes[:1]:
        print(n)
    if table is not None:
        print(
            "SUMO vs our rollout, follower speed RMSE (m/s): "
            + ", ".join(f"{v:.2e}" for v in table["speed_rmse"])
        )
    return {"out_dir": str(out_dir), "drivers": len(summary), "rows": len(seq),
            "sumo_check": None if table is None else table.to_dict(orient="index")}  # fmt: skip


def export_main(cfg: DictConfig) -> dict[str, Any]:
    """Entry point of ``export.py``: the config checked first, one-line errors (exit 2),
    the configured threads."""
    from cpidlm.config_checks import check_export_command
    from cpidlm.entrypoints import set_threads as _set_threads
    from cpidlm.entrypoints import user_errors

    @user_errors
    def run() -> dict[str, Any]:
        check_export_command(cfg)
        _set_threads(cfg)
        return run_export(cfg)

    return run()
