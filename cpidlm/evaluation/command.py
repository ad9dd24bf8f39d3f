"""What ``python evaluate.py`` does (``configs/evaluate.yaml``, ``configs/eval/default.yaml``).

1. Runs: ``run=<folder>|latest`` (one), ``runs=[<folder or glob>, ...]`` or
   ``runs_dir=<folder>`` (every run folder below it, e.g. a Hydra multirun folder). All
   runs must share the step, the history length and, on their own data, the data
   fingerprint and the saved split; they are evaluated on the same windows.
2. Windows of ``eval.split`` in ``eval.setting`` (``pair``, ``platoon``,
   ``platoon-predicted-leader``, ``pair-predicted-leader``; the last two predict the front
   vehicle's future with ``eval.leader_model``: a kinematic extrapolation, or a learned
   leader model's run folder from ``python -m cpidlm.training.leader``), optionally only
   one regime (``eval.regime``), every ``eval.stride`` steps, future = the largest horizon.
3. Every model, plus the constant-speed and constant-acceleration reference rows: tables
   of pooled / final-step RMSE and MAPE by horizon, by platoon position, per step, by
   regime and by speed bin; runs that share a model name give mean ± std over seeds.
4. Figures (``eval.figures``): RMSE versus horizon, one window's trajectories and its
   time-space diagram (the first run of each model name; the time-space diagram shows the
   first run's model), error by speed bin, and the learned-parameter figures (Figs. 8-9,
   :func:`cpidlm.export.parameters.parameter_sequences`) for models that emit learned
   IDM parameters.

Everything goes into one folder (``eval.out_dir``, default ``<run or runs folder>/eval/
<setting>-<split>[-<regime>]``), with ``tables.md`` and ``provenance.json`` recording the
command, config, data fingerprint and git revision.
"""

from __future__ import annotations

import glob
import json
import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from cpidlm.data.datamodule import PreparedData, prepare_data
from cpidlm.data.errors import DataError
from cpidlm.data.splits import load_split
from cpidlm.data.windows import PREDICTED_BOUNDARY_KINDS, WINDOW_KINDS, WindowSet
from cpidlm.entrypoints import CONFIG_DIR
from cpidlm.evaluation import figures, horizon_figure
from cpidlm.evaluation.evaluate import (
    Evaluation,
    evaluate_model,
    leader_errors,
    pooled_leader_rmse,
    predict_windows,
    regime_grouping,
    speed_bin_grouping,
)
from cpidlm.evaluation.metrics import mape_floor_record
from cpidlm.evaluation.regimes import (
    REGIMES,
    RegimeRule,
    SpeedBins,
    front_vehicle_series,
    select_regime,
    window_regimes,
)
from cpidlm.evaluation.tables import grouped_table, horizon_table, per_step_table, position_table
from cpidlm.models.base import Predictor
from cpidlm.models.ensemble import SeedEnsemble
from cpidlm.models.hybrid import BRANCHES, branch_view
from cpidlm.models.reference import (
    ConstantAcceleration,
    ConstantAccelerationLeader,
    ConstantSpeed,
    ConstantSpeedLeader,
    LeaderModel,
    build_leader_model,
)
from cpidlm.reporting import (
    Table,
    provenance_markdown,
    provenance_record,
    to_markdown,
    write_tables,
)
from cpidlm.training.checkpoints import LAST
from cpidlm.training.runs import find_run, load_run

log = logging.getLogger("cpidlm")

METRICS = ("speed_rmse", "gap_rmse", "speed_final", "gap_final", "speed_mape", "gap_mape")


@dataclass
class LoadedRun:
    """A run folder with its model and checkpoint.

    Attributes:
        path: the run folder.
        model: the predictor with its best weights.
        ckpt: the checkpoint dict (model config, dt, history, data fingerprint, ...).
        seed: the training seed from ``.hydra/config.yaml`` (None when absent).
    """

    path: Path
    model: Predictor
    ckpt: dict[str, Any]
    seed: int | None

    @property
    def name(self) -> str:
        return str(self.ckpt["model_cfg"]["name"])


# -- runs -------------------------------------------------------------------------------


def _runs_below(folder: Path) -> list[Path]:
    """The finished run folders below ``folder``.

    A folder with a training state (``last.pt``) but no ``train_summary.json`` is still
    training (or was interrupted): its checkpoint is only the best epoch so far, so it is
    skipped, with a warning saying how to finish it, rather than evaluated as if it were
    done. A model without gradient training (the calibrated IDM) has neither file.
    """
    found = sorted(p.parent for p in folder.rglob("checkpoint.pt"))
    unfinished = [
        run for run in found if (run / LAST).exists() and not (run / "train_summary.json").exists()
    ]
    for run in unfinished:
        log.warning(
            "%s: skipped, its training has not finished (no train_summary.json); "
            "finish it with: python train.py resume=%s",
            run,
            run,
        )
    return [run for run in found if run not in unfinished]


def resolve_runs(cfg: DictConfig) -> list[Path]:
    """Run folders from ``runs`` (folders, globs, or folders holding runs), ``runs_dir``, or
    else ``run`` (a folder or ``latest``).

    Raises:
        DataError: when an entry matches no run folder.
    """
    runs_dir = cfg.get("runs_dir")
    entries = cfg.get("runs")
    if entries is not None and isinstance(entries, str):
        entries = [entries]
    if runs_dir and entries:
        raise DataError("runs_dir", "give runs=[...] or runs_dir=..., not both")
    if runs_dir:
        folder = Path(runs_dir)
        found = _runs_below(folder) if folder.is_dir() else []
        if not found:
            raise DataError(
                folder,
                "no finished run folder below runs_dir (checkpoint.pt, and train_summary.json "
                "where training left a last.pt)",
            )
        return found
    if entries:
        out: list[Path] = []
        for entry in entries:
            entry = str(entry)
            if glob.has_magic(entry):
                matches = [Path(m) for m in sorted(glob.glob(entry))]
                found = [m for m in matches if (m / "checkpoint.pt").exists()]
                found += [r for m in matches if m.is_dir() for r in _runs_below(m)]
            else:
                path = Path(entry)
                found = [path] if (path / "checkpoint.pt").exists() else []
                found = found or (_runs_below(path) if path.is_dir() else [])
            if not found:
                raise DataError(entry, "no run folder (with checkpoint.pt) matches this runs entry")
            out += found
        return list(dict.fromkeys(out))  # unique, in order
    # run=latest with a dataset: the newest run trained on that dataset
    dataset = chosen_dataset(cfg)
    name = None if dataset is None else str(getattr(dataset, "name", dataset))
    return [find_run(cfg.run, cfg.paths.runs, data_name=name)]


def _seed(run_dir: Path) -> int | None:
    cfg_file = run_dir / ".hydra" / "config.yaml"
    if not cfg_file.exists():
        return None
    seed = OmegaConf.load(cfg_file).get("seed")
    return int(seed) if seed is not None else None


def load_runs(paths: Sequence[Path]) -> list[LoadedRun]:
    out = []
    for path in paths:
        model, ckpt = load_run(path)
        out.append(LoadedRun(path=path, model=model, ckpt=ckpt, seed=_seed(path)))
    return out


def check_compatible(runs: Sequence[LoadedRun], own_data: bool) -> None:
    """All runs can be evaluated on the same windows.

    Raises:
        DataError: naming the runs that differ in step, history, data fingerprint or
            (``own_data``) saved split.
    """
    first = runs[0]

    def differ(what: str, values: dict[Path, Any], hint: str) -> None:
        ref = values[first.path]
        bad = [p for p, v in values.items() if v != ref]
        if bad:
            raise DataError(
                bad[0],
                f"{what} {values[bad[0]]!r} differs from {ref!r} of {first.path} "
                f"({len(bad)} of {len(runs)} runs differ); {hint}",
            )

    differ("dt", {r.path: float(r.ckpt["dt"]) for r in runs}, "evaluate them separately")
    differ("history", {r.path: int(r.ckpt["history"]) for r in runs}, "evaluate them separately")
    if not own_data:
        return
    differ(
        "data fingerprint",
        {r.path: r.ckpt.get("data_fingerprint") for r in runs},
        "the runs were trained on different data: evaluate them separately, or all on one "
        "dataset with data=<data config>",
    )
    splits = {}
    for r in runs:
        split_file = r.path / "split.json"
        if not split_file.exists():
            raise DataError(split_file, "missing: the run's saved split is needed to evaluate")
        splits[r.path] = json.loads(split_file.read_text())
    differ("split", splits, "the runs used different splits: evaluate them separately")
    names: dict[str, Any] = {}
    for r in runs:
        if names.setdefault(r.name, r.ckpt["model_cfg"]) != r.ckpt["model_cfg"]:
            log.warning(
                "runs named %s have different model configs; they are grouped by name anyway",
                r.name,
            )


def chosen_dataset(cfg: DictConfig) -> DictConfig | str | None:
    """The dataset to evaluate on: a composed data config (``data=<name>
    data.<key>=<value>``), a data config name (``dataset=<name>``), or None for the run's
    own data."""
    data = cfg.get("data")
    composed = data if isinstance(data, DictConfig) and "loader" in data else None
    name = cfg.get("dataset")
    if composed is not None and name is not None:
        raise DataError("dataset", f"give data=<name> or dataset={name}, not both")
    return composed if composed is not None else name


def saved_data_cfg(ckpt: dict[str, Any]) -> dict[str, Any]:
    """The data config a run was trained with. Runs saved before ``data.quality`` existed
    read their data under the quality rules of their data config as it is now
    (``configs/data/<name>.yaml``): without them a rule that config relaxes for its files
    (e.g. ids repeated across files) would refuse the very data the run was trained on."""
    data_cfg = dict(ckpt["data_cfg"])
    current = CONFIG_DIR / "data" / f"{data_cfg.get('name')}.yaml"
    if "quality" not in data_cfg and current.exists():
        quality = OmegaConf.load(current).get("quality")
        if quality is not None:
            data_cfg["quality"] = OmegaConf.to_container(quality, resolve=True)
            log.info("run saved without data.quality: the rules of %s apply", current.name)
    return data_cfg


def data_for_eval(cfg: DictConfig, ckpt: dict[str, Any], run_dir: Path) -> tuple[PreparedData, str]:
    """The run's own data with its saved split (no dataset chosen), or another dataset
    (:func:`chosen_dataset`).

    The run's own data is refused when its files changed since training (the data
    fingerprint differs from the checkpoint's) unless ``allow_changed_data`` is true.
    """
    dataset = chosen_dataset(cfg)
    if dataset is None:
        data = prepare_data(saved_data_cfg(ckpt), cache_root=cfg.paths.cache)
        trained_on = ckpt.get("data_fingerprint")
        if trained_on and data.fingerprint != trained_on and not cfg.get("allow_changed_data"):
            raise DataError(
                run_dir,
                f"the training data changed since this run was trained (data fingerprint "
                f"{trained_on} then, {data.fingerprint} now): restore the files, evaluate "
                "on them as another dataset with data=<data config>, or pass "
                "allow_changed_data=true (the tables record both fingerprints)",
            )
        # the saved split, not a re-derived one: the test split is exactly the run's own
        data.splits = load_split(
            run_dir / "split.json", [p for s in data.splits.values() for p in s]
        )
        return data, ckpt["data_cfg"]["name"]
    if isinstance(dataset, DictConfig):  # composed from configs/data/<name>.yaml
        return prepare_data(dataset, cache_root=cfg.paths.cache), str(dataset.get("name"))
    data_file = CONFIG_DIR / "data" / f"{dataset}.yaml"
    if not data_file.exists():
        names = sorted(p.stem for p in (CONFIG_DIR / "data").glob("*.yaml"))
        raise DataError(data_file, f"no such data config; choose one of {names}")
    merged = OmegaConf.merge({"paths": cfg.paths}, {"data": OmegaConf.load(data_file)})
    return prepare_data(merged.data, cache_root=cfg.paths.cache), str(dataset)


def default_out_dir(cfg: DictConfig, runs: Sequence[LoadedRun], label: str) -> Path:
    """``eval.out_dir``, else ``<folder>/eval/<label>`` with folder the run (one run), the
    ``runs_dir``, or the runs' common parent folder."""
    if cfg.eval.out_dir:
        return Path(cfg.eval.out_dir)
    if len(runs) == 1:
        base = runs[0].path
    elif cfg.get("runs_dir"):
        base = Path(cfg.runs_dir)
    else:
        base = Path(os.path.commonpath([str(r.path.resolve()) for r in runs]))
    return base / "eval" / label


# -- evaluation -------------------------------------------------------------------------


def _branches(ev: DictConfig) -> list[str]:
    """The branch-alone rows ``eval.branches`` asks for (``fused`` is the model's own row)."""
    branches = [str(b) for b in (ev.get("branches") or [])]
    bad = sorted(set(branches) - set(BRANCHES))
    if bad:
        raise DataError("eval.branches", f"unknown {bad}; choose from {list(BRANCHES)}")
    return [b for b in branches if b != "fused"]


def _check_settings(ev: DictConfig) -> list[int]:
    if not isinstance(ev.get("ensemble", False), bool):
        raise DataError("eval.ensemble", f"must be true or false, got {ev.ensemble!r}")
    if ev.setting not in WINDOW_KINDS:
        raise DataError("eval.setting", f"must be one of {list(WINDOW_KINDS)}, got {ev.setting!r}")
    _branches(ev)
    if ev.regime not in ("all", *REGIMES):
        raise DataError("eval.regime", f"must be all, steady or oscillation, got {ev.regime!r}")
    horizons = sorted({int(h) for h in ev.horizons})
    if not horizons or horizons[0] < 1:
        raise DataError("eval.horizons", f"must be steps >= 1, got {list(ev.horizons)}")
    return horizons


def _figure_window(windows: WindowSet, choice: int | None) -> int:
    """``eval.figures.window``, else the window with the largest front-vehicle speed range
    among those with the most vehicles (a strong oscillation of a full platoon)."""
    if choice is not None:
        if not 0 <= int(choice) < len(windows):
            raise DataError("eval.figures.window", f"must be in [0, {len(windows)}), got {choice}")
        return int(choice)
    v, _ = front_vehicle_series(windows)
    spread = np.where(windows.window_n == windows.window_n.max(), np.ptp(v, axis=1), -np.inf)
    return int(np.argmax(spread))


def _emits_learned_parameters(model: Predictor) -> bool:
    return getattr(model, "param_net", None) is not None


def run_evaluation(cfg: DictConfig) -> dict[str, list[dict[str, dict[int, float]]]]:
    """Evaluate the configured runs; returns ``{model: [summary per run]}``, each summary
    ``{metric: {h: value}}``."""
    ev = cfg.eval
    horizons = _check_settings(ev)
    runs = load_runs(resolve_runs(cfg))
    for r in runs:  # which runs were picked (run=latest picks the newest)
        print(f"run {r.path}: {r.name}, trained on {r.ckpt['data_cfg'].get('name')}")
    check_compatible(runs, own_data=chosen_dataset(cfg) is None)
    data, data_name = data_for_eval(cfg, runs[0].ckpt, runs[0].path)
    dt = float(runs[0].ckpt["dt"])
    future = max(horizons)
    all_windows = data.windows(ev.split, future, int(ev.stride), kind=ev.setting)
    rule = RegimeRule(**OmegaConf.to_container(ev.regimes, resolve=True))
    all_codes = window_regimes(all_windows, rule)
    windows, codes = select_regime(all_windows, all_codes, ev.regime)
    leader: LeaderModel | None = None
    if ev.setting in PREDICTED_BOUNDARY_KINDS:
        spec = ev.leader_model
        leader = build_leader_model(
            OmegaConf.to_container(spec, resolve=True) if isinstance(spec, DictConfig) else spec,
            dt,
        )
        leader.check_data(data.fingerprint, data_name)
    bins = SpeedBins.from_edges(ev.speed_bins.edges)
    groupings = [regime_grouping(codes), speed_bin_grouping(bins)]

    models: dict[str, list[Predictor]] = {}
    for r in runs:
        models.setdefault(r.name, []).append(r.model)
    if ev.get("ensemble", False):  # eval.ensemble: the mean trajectory of each model's seeds
        for name, members in list(models.items()):
            if len(members) > 1:
                ensemble = SeedEnsemble(members, name=f"{name} (ensemble of {len(members)})")
                models[ensemble.name] = [ensemble]
    for name, members in list(models.items()):  # eval.branches: branch-alone rows
        for branch in _branches(ev):
            if branch in getattr(members[0], "branches", ()):
                models[f"{name} ({branch} branch)"] = [branch_view(m, branch) for m in members]
    if ev.reference_rows:
        for ref in (ConstantSpeed(dt=dt), ConstantAcceleration(dt=dt)):
            models.setdefault(ref.name, [ref])
    results: dict[str, list[Evaluation]] = {}
    for name, members in models.items():
        results[name] = [
            evaluate_model(
                m, windows, leader=leader, groupings=groupings, batch_size=int(ev.batch_size)
            )
            for m in members
        ]
        log.info("evaluated %s (%d run(s)) on %d windows", name, len(members), len(windows))
    overall = {name: [e.overall for e in evs] for name, evs in results.items()}

    tables: dict[str, Table] = {}
    for metric in METRICS:
        tables[metric] = horizon_table(overall, metric, horizons)
    for metric in ("speed_rmse", "gap_rmse", "speed_mape", "gap_mape"):
        tables[f"{metric}_by_position"] = position_table(overall, metric, future)
    tables["per_step_rmse"] = per_step_table(overall)
    # windows per regime in the split, before eval.regime selects one
    regime_counts = {r: int((all_codes == i).sum()) for i, r in enumerate(REGIMES)}
    # the speed-bin figure's horizon is a column of the speed-bin tables too
    bin_horizons = sorted({*horizons, min(int(ev.speed_bins.horizon), future)})
    for grouping, labels, hs in (
        ("regime", REGIMES, horizons),
        ("speed_bin", bins.labels, bin_horizons),
    ):
        grouped = {
            label: {name: [e.groups[grouping][label] for e in evs] for name, evs in results.items()}
            for label in labels
        }
        for metric in ("speed_rmse", "gap_rmse"):
            tables[f"{grouping}_{metric}"] = grouped_table(grouped, metric, hs, grouping)
    if leader is not None:
        # the leader model's own errors, beside the two extrapolations for reference
        rows = {}
        for model in (leader, ConstantSpeedLeader(dt=dt), ConstantAccelerationLeader(dt=dt)):
            if model.name in rows:
                continue
            errs = leader_errors(model, windows)
            rows[model.name] = {
                f"{what} h={h}": value
                for what in ("speed", "position")
                for h, value in pooled_leader_rmse(errs, horizons, what).items()
            }
        tables["leader_model_rmse"] = Table(mean=_frame(rows, "leader model"))
    tables["runs"] = Table(
        mean=_frame(
            {
                str(r.path): {"model": r.name, "seed": "-" if r.seed is None else r.seed}
                for r in runs
            },
            "run",
        )
    )

    label = "-".join(
        [ev.setting]
        + ([leader.name] if leader is not None else [])
        + [ev.split]
        + ([ev.regime] if ev.regime != "all" else [])
        + ([data_name] if chosen_dataset(cfg) is not None else [])
    )
    out_dir = default_out_dir(cfg, runs, label)
    seeds = {name: len(evs) for name, evs in results.items()}
    title = (
        f"{ev.setting} setting, {ev.split} split of {data_name}"
        + (f", {ev.regime} windows" if ev.regime != "all" else "")
        + f": {len(windows)} windows"
    )
    record = provenance_record(
        OmegaConf.to_yaml(cfg),
        data.fingerprint,
        {
            **_changed_data_note(cfg, runs[0], data),
            "mape_floor": mape_floor_record(),
            "protocol": "docs/protocol.md",
            "setting": ev.setting,
            "split": ev.split,
            "leader model (eq. 1)": (
                leader.describe() if leader is not None else "none (recorded)"
            ),
            "windows": f"{len(windows)} (stride {ev.stride}, P = {data.history}, F = {future})",
            "regime selection": ev.regime,
            "regime rule": rule.describe(),
            "windows per regime in the split": ", ".join(
                f"{r} {n}" for r, n in regime_counts.items()
            ),
            "speed bins": "follower speed at the prediction time, m/s: " + ", ".join(bins.labels),
            "runs per model (mean ± sample std over seeds when > 1)": ", ".join(
                f"{n} {k}" for n, k in seeds.items()
            ),
            "runs": [f"{r.path} ({r.name}, seed {r.seed})" for r in runs],
        },
    )
    notes = _table_notes(future, horizons)
    md = write_tables(out_dir, title, tables, provenance_markdown(record), record, notes)
    if ev.figures.enabled:
        _write_figures(cfg, runs, results, models, tables, windows, leader, data, out_dir, record)
    print(f"\n{title}\n")
    for metric, unit in (("speed_rmse", "m/s"), ("gap_rmse", "m")):
        print(f"{metric} ({unit}, pooled over steps 1..h)\n{to_markdown(tables[metric])}\n")
    print(f"tables written to {md}")
    return {name: [e.overall.summary(horizons) for e in evs] for name, evs in results.items()}


def _changed_data_note(cfg: DictConfig, run: LoadedRun, data: PreparedData) -> dict[str, str]:
    """The training data fingerprint, when the run's own data changed since training."""
    trained_on = run.ckpt.get("data_fingerprint")
    if chosen_dataset(cfg) is not None or not trained_on or trained_on == data.fingerprint:
        return {}
    return {
        "training data fingerprint": f"{trained_on}: the files changed since training; "
        "evaluated anyway with allow_changed_data=true"
    }


def _frame(rows: dict[str, dict[str, Any]], index_name: str) -> pd.DataFrame:
    df = pd.DataFrame.from_dict(rows, orient="index")
    df.index.name = index_name
    return df


def _table_notes(future: int, horizons: Sequence[int]) -> dict[str, str]:
    pooled = "pooled over all windows, followers and steps 1..h"
    notes = {
        "speed_rmse": f"m/s, {pooled}",
        "gap_rmse": f"m, {pooled}",
        "speed_final": "m/s, RMSE at step h alone",
        "gap_final": "m, RMSE at step h alone",
        "speed_mape": f"%, {pooled}",
        "gap_mape": f"%, {pooled}",
        "regime_speed_rmse": "m/s; n = follower-windows in the regime",
        "regime_gap_rmse": "m; n = follower-windows in the regime",
        "speed_bin_speed_rmse": "m/s; n = follower-windows whose speed at t is in the bin",
        "speed_bin_gap_rmse": "m; n = follower-windows whose speed at t is in the bin",
        "leader_model_rmse": (
            "the leader model's own speed (m/s) and position (m) RMSE (first row), and the "
            "two extrapolations from the leader's history for reference"
        ),
    }
    for metric in ("speed_rmse", "gap_rmse", "speed_mape", "gap_mape"):
        notes[f"{metric}_by_position"] = (
            f"{metric} over steps 1..{future}, each follower position alone"
        )
    return notes


def _description(record: dict[str, Any]) -> str:
    return (
        f"cpidlm evaluate.py; command: {record['command']}; git revision: "
        f"{record['git_revision']}; data fingerprint: {record['data_fingerprint']}"
    )


def _write_figures(
    cfg: DictConfig,
    runs: Sequence[LoadedRun],
    results: dict[str, list[Evaluation]],
    models: dict[str, list[Predictor]],
    tables: dict[str, Table],
    windows: WindowSet,
    leader: LeaderModel | None,
    data: PreparedData,
    out_dir: Path,
    record: dict[str, Any],
) -> None:
    ev, fig_cfg = cfg.eval, cfg.eval.figures
    desc = _description(record)
    dt = float(runs[0].ckpt["dt"])
    setting = ev.setting + (f" ({leader.name} leader)" if leader is not None else "")
    horizon_figure.rmse_horizon_figure(
        tables["speed_rmse"],
        tables["gap_rmse"],
        out_dir / "rmse_vs_horizon.png",
        title=f"{setting}, {ev.split} split, {len(windows)} windows",
        description=desc,
    )
    # one window: the first run of every model name (and the references)
    w = _figure_window(windows, fig_cfg.window)
    preds = {}
    batch = None
    for name, members in models.items():
        batch, preds[name] = predict_windows(members[0], windows, [w], leader)
    frame = figures.trajectory_frame(batch, preds, dt)
    frame.to_csv(out_dir / "trajectories.csv", index=False)
    pid = windows.platoon_ids[windows.window_platoon[w]]
    where = f"window {w}: platoon {pid}, start step {windows.window_start[w]}"
    figures.platoon_trajectory_figure(
        frame, out_dir / "trajectories.png", title=f"{setting}, {where}", description=desc
    )
    main = runs[0].name
    figures.time_space_figure(
        frame,
        main,
        out_dir / "time_space.png",
        title=f"{main}, {setting}, {where}\nrecorded solid, predicted dashed",
        description=desc,
    )
    horizon = min(int(ev.speed_bins.horizon), windows.future)
    figures.speed_bin_figure(
        tables["speed_bin_speed_rmse"],
        tables["speed_bin_gap_rmse"],
        horizon,
        out_dir / "rmse_by_speed_bin.png",
        title=f"{setting}, {ev.split} split: RMSE over steps 1..{horizon} by follower speed",
        description=desc,
    )
    if not fig_cfg.parameters:
        return
    learned = [r for r in runs if _emits_learned_parameters(r.model)]
    done = set()
    for r in learned:
        if r.name in done:
            continue
        done.add(r.name)
        from cpidlm.export.parameters import parameter_sequences

        params = parameter_sequences(r.model, data, ev.split, int(fig_cfg.parameter_stride))
        _, summary = figures.parameter_distribution_figure(
            params,
            out_dir / f"parameters_{r.name}_drivers.png",
            title=f"{r.name}: learned IDM parameters per driver, {ev.split} split",
            description=desc,
        )
        summary.to_csv(out_dir / f"parameters_{r.name}_drivers.csv")
        _, rows = figures.driver_parameters_figure(
            params,
            out_dir / f"parameters_{r.name}_driver_over_time.png",
            driver=fig_cfg.driver,
            description=desc,
        )
        rows.to_csv(out_dir / f"parameters_{r.name}_driver_over_time.csv", index=False)
