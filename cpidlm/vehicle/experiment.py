"""The source paper's experiment as one command, and the adaptive filter beside it.

    python -m cpidlm.vehicle.experiment
    python -m cpidlm.vehicle.experiment environments=[A,C] subsets=[1,3] seeds=1
    python -m cpidlm.vehicle.experiment manoeuvre.duration=12 adaptive.enabled=false
    python -m cpidlm.vehicle.experiment filter.tuning=paper

Every cell (environment A-D x tyre subset 1-4, plus the adaptive filter on subset 3 in
``adaptive.environments``) is simulated ``seeds`` times in one vectorised batch
(:func:`cpidlm.vehicle.closed_loop.simulate`). Error covariance of a signal is the mean
over the run of its squared error against the plant's true state (bias included), averaged
over the seeds:

- measurement error: what the cell's sensors give (direct: the measured state; indirect:
  the state derived from them, see :func:`derived_measurements`);
- estimate error: the EKF's estimate.

Outputs in the run folder ``outputs/vehicle/<time>/``: ``tables.md`` with one table per
subset (paper Tables 6-7 layout: states x environments x measurement/estimate), the cell
table, the adaptive filter's identified tyre parameters; CSVs of each; ``summary.json``;
``velocities.png`` (paper Fig. 2: true, measured and estimated longitudinal and lateral
velocity). The small files are also written to ``results_dir`` (``results/vehicle``).
Configuration: ``cpidlm/configs/vehicle.yaml``; ``filter.tuning=paper`` replaces the
filter's covariances with the paper's Table 5 (``filter_tunings.paper``,
:func:`filter_design`).
"""

from __future__ import annotations

import json
import logging
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from cpidlm.config_dir import plain
from cpidlm.data.errors import DataError
from cpidlm.entrypoints import hydra_command, set_threads
from cpidlm.reporting import git_revision
from cpidlm.vehicle.closed_loop import (
    ENVIRONMENTS,
    SUBSETS,
    Cell,
    FilterSettings,
    NoiseSettings,
    Trajectories,
    derived_measurements,
    simulate,
)
from cpidlm.vehicle.filter import ADAPTIVE_PARAMETERS, MEASUREMENT
from cpidlm.vehicle.manoeuvre import Manoeuvre, NoiseProfile, as_floats
from cpidlm.vehicle.params import INPUT, STATE, TyreParams, VehicleParams, check_config_keys

log = logging.getLogger(__name__)

CONFIG = "cpidlm/configs/vehicle.yaml"

SUBSET_NAMES = {
    1: "linear plant / linear filter, time-varying noise",
    2: "Fiala plant / Fiala filter, time-varying noise",
    3: "Fiala plant / linear filter, time-varying noise",
    4: "Fiala plant / Fiala filter, stationary noise",
}


def build_cells(cfg: DictConfig) -> list[Cell]:
    """The batch: every (environment, subset, seed), then the adaptive cells."""
    envs = [str(e) for e in cfg.environments]
    subsets = [int(s) for s in cfg.subsets]
    bad_env = [e for e in envs if e not in ENVIRONMENTS]
    bad_sub = [s for s in subsets if s not in SUBSETS]
    if bad_env or bad_sub:
        raise DataError(
            CONFIG,
            f"environments must be among {list(ENVIRONMENTS)} and "
            f"subsets among {list(SUBSETS)}; got environments={envs}, subsets={subsets}",
        )
    seeds = int(cfg.seeds)
    if seeds < 1:
        raise DataError(CONFIG, f"seeds must be >= 1, got {seeds}")
    cells = [Cell(e, s, k) for k in range(seeds) for e in envs for s in subsets]
    if cfg.adaptive.enabled:
        adaptive_envs = [str(e) for e in cfg.adaptive.environments]
        if any(e not in ENVIRONMENTS for e in adaptive_envs):
            raise DataError(CONFIG, f"adaptive.environments must be among {list(ENVIRONMENTS)}")
        cells += [Cell(e, 3, k, adaptive=True) for k in range(seeds) for e in adaptive_envs]
    return cells


TUNINGS = ("project", "paper")
"""Filter designs: ``project`` (the ``filter`` entries as they are) and ``paper`` (the
source paper's Table 5 process and measurement covariances, ``filter_tunings.paper``)."""

TUNED = ("process_var", "input_var", "measurement_var", "initial_var")
"""Filter entries a tuning may replace."""


def filter_design(cfg: DictConfig) -> dict[str, Any]:
    """The ``filter`` node as plain Python with ``filter.tuning`` applied: ``project``
    keeps its entries, another tuning replaces those it names with
    ``filter_tunings.<tuning>``'s."""
    design = dict(plain(cfg.filter))
    tuning = str(design.pop("tuning", "project"))
    if tuning not in TUNINGS:
        raise DataError(CONFIG, f"filter.tuning must be one of {list(TUNINGS)}, got {tuning!r}")
    if tuning == "project":
        return design
    node = (plain(cfg.get("filter_tunings")) or {}).get(tuning)
    if not node:
        raise DataError(CONFIG, f"filter.tuning={tuning} needs the entries filter_tunings.{tuning}")
    check_config_keys(node, TUNED, f"filter_tunings.{tuning}", "filter entries")
    return design | node


def build_settings(cfg: DictConfig) -> tuple[NoiseSettings, FilterSettings]:
    """Plant noise and filter design from the config (named entries, SI units; the filter
    as :func:`filter_design` gives it)."""
    noise = NoiseSettings(
        measurement_var=as_floats(
            plain(cfg.noise.measurement_var), MEASUREMENT, "noise.measurement_var"
        ),
        input_var=as_floats(plain(cfg.noise.input_var), INPUT, "noise.input_var"),
        profile=NoiseProfile(**{k: float(v) for k, v in cfg.noise.time_varying.items()}),
    )
    ad = cfg.adaptive
    names = tuple(str(p) for p in ad.parameters)
    unknown = [p for p in names if p not in ADAPTIVE_PARAMETERS]
    if unknown:
        raise DataError(
            CONFIG,
            f"adaptive.parameters {unknown} unknown; choose from {list(ADAPTIVE_PARAMETERS)}",
        )
    f = filter_design(cfg)
    settings = FilterSettings(
        process_var=as_floats(f["process_var"], STATE, "filter.process_var"),
        input_var=as_floats(f["input_var"], INPUT, "filter.input_var"),
        measurement_var=as_floats(f["measurement_var"], MEASUREMENT, "filter.measurement_var"),
        initial_var=as_floats(f["initial_var"], STATE, "filter.initial_var"),
        adapt=names,
        adapt_initial=as_floats(plain(ad.initial_scale), names, "adaptive.initial_scale"),
        adapt_initial_var=as_floats(plain(ad.initial_var), names, "adaptive.initial_var"),
        adapt_process_var=as_floats(plain(ad.process_var), names, "adaptive.process_var"),
    )
    return noise, settings


def error_covariances(traj: Trajectories, cells: list[Cell], veh: VehicleParams) -> pd.DataFrame:
    """Per cell: mean squared measurement and estimate error of each state over the run."""
    meas = derived_measurements(traj, cells, veh)
    m_err = ((meas - traj.true) ** 2).mean(axis=1)
    e_err = ((traj.estimate - traj.true) ** 2).mean(axis=1)
    rows = []
    for i, c in enumerate(cells):
        row = {
            "environment": c.environment,
            "subset": c.subset,
            "filter": "adaptive" if c.adaptive else "ekf",
            "seed": c.seed,
        }
        row |= {f"measurement_{s}": m_err[i, j] for j, s in enumerate(STATE)}
        row |= {f"estimate_{s}": e_err[i, j] for j, s in enumerate(STATE)}
        rows.append(row)
    return pd.DataFrame(rows)


def paper_table(errors: pd.DataFrame, subset: int, filter_kind: str = "ekf") -> pd.DataFrame:
    """Paper Table 6/7 layout for one subset: rows the states, columns
    ``<environment> measurement`` and ``<environment> estimate`` (seed means)."""
    sel = errors[(errors.subset == subset) & (errors["filter"] == filter_kind)]
    mean = sel.groupby("environment").mean(numeric_only=True)
    cols = {}
    for env in mean.index:
        for kind in ("measurement", "estimate"):
            cols[f"{env} {kind}"] = [mean.loc[env, f"{kind}_{s}"] for s in STATE]
    return pd.DataFrame(cols, index=pd.Index(STATE, name="state"))


def identified_tyre(
    traj: Trajectories, cells: list[Cell], tyre: TyreParams, names: tuple[str, ...], tol: float
) -> pd.DataFrame:
    """Adaptive cells: identified tyre parameters at the end of the run against the
    plant's, relative error and whether it is within ``tol``."""
    rows = []
    for i, c in enumerate(cells):
        if not c.adaptive:
            continue
        for j, name in enumerate(names):
            scale = float(traj.tyre_scale[i, -1, j])
            for target in ADAPTIVE_PARAMETERS[name]:
                true = getattr(tyre, target)
                rows.append(
                    {
                        "environment": c.environment,
                        "seed": c.seed,
                        "parameter": target,
                        "plant": true,
                        "identified": true * scale,
                        "relative_error": scale - 1.0,
                        "within_tolerance": bool(abs(scale - 1.0) <= tol),
                    }
                )
    return pd.DataFrame(rows)


def _fmt(df: pd.DataFrame) -> pd.DataFrame:
    """Three significant digits for Markdown (covariances span 1e-6 .. 1e3)."""
    return df.map(lambda v: f"{v:.3g}" if isinstance(v, (float, np.floating)) else v)


def figure(
    traj: Trajectories,
    cells: list[Cell],
    veh: VehicleParams,
    environment: str,
    subsets: list[int],
    seed: int,
    path: Path,
) -> Path | None:
    """Paper Fig. 2: true, measured and estimated vx and vy over time, one column per
    subset (and the adaptive filter when simulated) in ``environment``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cpidlm.reporting import write_png

    picks = [(f"subset {s}: {SUBSET_NAMES[s]}", Cell(environment, s, seed)) for s in subsets]
    picks.append(("subset 3, adaptive filter", Cell(environment, 3, seed, adaptive=True)))
    picks = [(title, cells.index(c)) for title, c in picks if c in cells]
    if not picks:
        return None
    meas = derived_measurements(traj, cells, veh)
    fig, axes = plt.subplots(
        2, len(picks), figsize=(4.6 * len(picks), 6.0), sharex=True, squeeze=False
    )
    t = traj.time
    for col, (title, i) in enumerate(picks):
        for row, (j, label) in enumerate(
            ((0, "longitudinal velocity vx (m/s)"), (1, "lateral velocity vy (m/s)"))
        ):
            ax = axes[row, col]
            ax.plot(t, meas[i, :, j], color="0.7", lw=0.5, label="measured")
            ax.plot(t, traj.true[i, :, j], color="black", lw=1.4, label="true")
            ax.plot(
                t, traj.estimate[i, :, j], color="tab:red", lw=1.0, ls="--", label="EKF estimate"
            )
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(label)
            if row == 0:
                ax.set_title(f"environment {environment}, {title}", fontsize=9)
            else:
                ax.set_xlabel("time (s)")
    axes[0, 0].legend(loc="lower right", fontsize=8)
    return write_png(fig, path)


def simulate_config(
    cfg: DictConfig, cells: list[Cell]
) -> tuple[Trajectories, VehicleParams, TyreParams, FilterSettings, float]:
    """Simulate ``cells`` with the config's vehicle, tyre, manoeuvre, noise, filter design
    and integrator; returns the trajectories, the vehicle and tyre, the filter settings
    and the wall time of the simulation, s."""
    set_threads(cfg)
    veh = VehicleParams.from_config(plain(cfg.vehicle))
    tyre = TyreParams.from_config(plain(cfg.tyre))
    manoeuvre = Manoeuvre.from_config(plain(cfg.manoeuvre))
    noise, settings = build_settings(cfg)
    dt = float(cfg.sampling_step)
    if not dt > 0 or int(cfg.plant_substeps) < 1 or int(cfg.filter_substeps) < 1:
        raise DataError(CONFIG, "sampling_step > 0 and substeps >= 1 are needed")
    start = time.perf_counter()
    traj = simulate(
        cells,
        veh,
        tyre,
        manoeuvre,
        noise,
        settings,
        dt=dt,
        plant_substeps=int(cfg.plant_substeps),
        filter_substeps=int(cfg.filter_substeps),
        integrator=str(cfg.integrator),
        seed=int(cfg.seed),
    )
    elapsed = time.perf_counter() - start
    log.info("simulated %d cells x %d steps in %.1f s", len(cells), len(traj.time) - 1, elapsed)
    return traj, veh, tyre, settings, elapsed


def run_experiment(cfg: DictConfig, out_dir: Path) -> dict[str, Any]:
    """Simulate, tabulate, draw; returns the summary written to ``summary.json``."""
    cells = build_cells(cfg)
    traj, veh, tyre, settings, elapsed = simulate_config(cfg, cells)
    dt = float(cfg.sampling_step)
    errors = error_covariances(traj, cells, veh)
    tables: dict[str, pd.DataFrame] = {}
    for s in sorted({c.subset for c in cells if not c.adaptive}):
        tables[f"subset{s}"] = paper_table(errors, s)
    if any(c.adaptive for c in cells):
        tables["subset3_adaptive"] = paper_table(errors, 3, "adaptive")
        ident = identified_tyre(traj, cells, tyre, settings.adapt, float(cfg.adaptive.tolerance))
    else:
        ident = pd.DataFrame()
    header = [
        f"- command: `python -m cpidlm.vehicle.experiment {' '.join(sys.argv[1:])}`",
        f"- git revision: `{git_revision()}`",
        f"- cells: {len(cells)} ({cfg.seeds} seeds each), {len(traj.time) - 1} steps of {dt} s",
        f"- filter tuning: {cfg.filter.get('tuning', 'project')}",
        "- error covariance: mean squared error over the run against the true state, "
        "seed mean; units (m/s)^2, (rad/s)^2",
    ]
    write_tables_markdown(out_dir, header, tables, errors, ident, float(cfg.adaptive.tolerance))
    summary = _summary(tables, ident, cfg, elapsed)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1))
    fig = figure(
        traj,
        cells,
        veh,
        str(cfg.figure.environment),
        [int(s) for s in cfg.figure.subsets],
        int(cfg.figure.seed),
        out_dir / "velocities.png",
    )
    if cfg.results_dir:
        dest = Path(str(cfg.results_dir))
        dest.mkdir(parents=True, exist_ok=True)
        for f in [*out_dir.glob("*.csv"), out_dir / "tables.md", out_dir / "summary.json"]:
            shutil.copy2(f, dest / f.name)
        if fig is not None:
            shutil.copy2(fig, dest / fig.name)
    print(
        f"tables written to {out_dir / 'tables.md'}"
        + (f" and {cfg.results_dir}" if cfg.results_dir else "")
    )
    return summary


def write_tables_markdown(
    out_dir: Path,
    header: list[str],
    tables: dict[str, pd.DataFrame],
    errors: pd.DataFrame,
    ident: pd.DataFrame,
    tolerance: float,
) -> Path:
    """``tables.md`` (header lines, one table per subset, the identified tyre) and the
    CSV of every table, the cells and the identified tyre."""
    out_dir.mkdir(parents=True, exist_ok=True)
    parts = ["# Vehicle state estimation: error covariances", "", *header, ""]
    for name, tab in tables.items():
        adaptive = name.endswith("adaptive")
        subset = 3 if adaptive else int(name[len("subset") :])
        title = SUBSET_NAMES[subset] + (", adaptive filter" if adaptive else "")
        parts += [f"## {name}: {title}", "", _markdown(tab), ""]
        tab.to_csv(out_dir / f"{name}.csv")
    errors.to_csv(out_dir / "cells.csv", index=False)
    if not ident.empty:
        ident.to_csv(out_dir / "identified_tyre.csv", index=False)
        parts += [
            f"## identified tyre (adaptive filter, end of run; tolerance {tolerance:.0%})",
            "",
            _markdown(ident.set_index(["environment", "seed", "parameter"])),
            "",
        ]
    path = out_dir / "tables.md"
    path.write_text("\n".join(parts))
    return path


def _markdown(df: pd.DataFrame) -> str:
    from cpidlm.reporting import to_markdown

    return to_markdown(_fmt(df))


def _summary(
    tables: dict[str, pd.DataFrame], ident: pd.DataFrame, cfg: DictConfig, elapsed: float
) -> dict[str, Any]:
    """Estimate/measurement error ratios per subset and environment (below 1: the filter
    improves on its sensors), the x-velocity figures and the adaptive identification."""
    out: dict[str, Any] = {"elapsed_s": round(elapsed, 1), "subsets": {}}
    for name, tab in tables.items():
        envs = sorted({c.split()[0] for c in tab.columns})
        entry = {}
        for env in envs:
            ratio = tab[f"{env} estimate"] / tab[f"{env} measurement"]
            entry[env] = {
                "vx_measurement": float(tab.loc["vx", f"{env} measurement"]),
                "vx_estimate": float(tab.loc["vx", f"{env} estimate"]),
                "estimate_over_measurement": {s: float(ratio[s]) for s in STATE},
                "all_states_below_measurement": bool((ratio < 1).all()),
            }
        out["subsets"][name] = entry
    if not ident.empty:
        worst = ident.groupby("parameter")["relative_error"].apply(lambda e: float(e.abs().max()))
        out["adaptive"] = {
            "tolerance": float(cfg.adaptive.tolerance),
            "max_abs_relative_error": worst.to_dict(),
            "all_within_tolerance": bool(ident["within_tolerance"].all()),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    """Hydra entry point; a :class:`DataError` is printed as one line (exit status 2)."""
    return hydra_command("vehicle", run_experiment, argv, pass_output_dir=True)


if __name__ == "__main__":
    sys.exit(main())
