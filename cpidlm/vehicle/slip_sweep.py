"""The bounded wheel spin against the source paper's Table 7: a sweep of the slip bound.

    python -m cpidlm.vehicle.slip_sweep
    python -m cpidlm.vehicle.slip_sweep sweep.slip_limits=[0.3,0.5] sweep.tunings=[paper] seeds=1

The paper's Table 7 (subset 3: Fiala plant, linear-tyre filter) needs the plant's driven
wheels to spin; its front-spin error, 1.84e3-2.02e3 (rad/s)^2, is 43-45 rad/s rms, some
35-40 % slip over the run. This runs the experiment of ``cpidlm/configs/vehicle.yaml``
(environments A-D x subsets 1-4, ``seeds`` seeds) with a drive torque above the front
grip and traction control (``cpidlm/configs/vehicle_sweep.yaml``), once for each slip
bound of the traction control (``sweep.slip_limits``) and filter tuning
(``sweep.tunings``: ``project``, the filter of ``vehicle.yaml``; ``paper``, the paper's
Table 5 process and measurement covariances). Every run is
:func:`cpidlm.vehicle.experiment.simulate_config` and
:func:`~cpidlm.vehicle.experiment.error_covariances` of one config.

Outputs in the run folder ``outputs/vehicle_sweep/<time>/`` (all but ``cells`` also in
``results_dir``, ``results/vehicle/slip_sweep/``): ``tables.md`` with provenance and
the tables below, each also as CSV, ``provenance.json`` and ``slip_sweep.png`` (subset
3's estimate error against the slip bound per state, both tunings, the paper's Table 7
as lines):

- ``table7``: subset 3 per tuning, slip bound and environment: estimate error of every
  state, its ratio to Table 7 (ours / paper) and the plant's mean front slip;
- ``best_match``: per environment (Table 7 column) and tuning, the setting whose vx,
  front- and rear-spin errors are all closest to Table 7 (smallest largest factor);
- ``direct_over_indirect``: direct over indirect estimate error (A/B, C/D), ours and the
  paper's;
- ``above_sensor``: per setting and subset, how many of its 20 (environment, state)
  estimate errors are above their measurement errors;
- ``cells`` (CSV only): every cell, seed and setting.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from cpidlm.data.errors import DataError
from cpidlm.entrypoints import hydra_command
from cpidlm.reporting import Table, provenance_markdown, provenance_record, write_tables
from cpidlm.vehicle.closed_loop import Trajectories
from cpidlm.vehicle.experiment import (
    TUNINGS,
    build_cells,
    error_covariances,
    simulate_config,
)
from cpidlm.vehicle.params import STATE, VehicleParams

log = logging.getLogger(__name__)

CONFIG = "cpidlm/configs/vehicle_sweep.yaml"

PAPER_TABLE7: dict[str, dict[str, float]] = {
    "A": {"vx": 8.402, "vy": 0.5971, "yaw_rate": 1.81e-4, "omega_f": 2.02e3, "omega_r": 208.6},
    "B": {"vx": 8.4351, "vy": 0.5960, "yaw_rate": 1.81e-4, "omega_f": 2.02e3, "omega_r": 209.4},
    "C": {"vx": 11.93, "vy": 1.2222, "yaw_rate": 4.90e-4, "omega_f": 1.84e3, "omega_r": 295.4},
    "D": {"vx": 11.97, "vy": 1.2188, "yaw_rate": 4.89e-4, "omega_f": 1.84e3, "omega_r": 296.36},
}
"""Estimate error covariances of the paper's Table 7 (subset 3) per environment (A rear
steer + full state, B rear steer + three-state, C and D the same without rear steer),
(m/s)^2 and (rad/s)^2. The text's A yaw rate reads "1481e"; B's, printed clearly, is
1.81e-4, and the others of that table agree between direct and indirect to 0.4 %."""

MATCHED = ("vx", "omega_f", "omega_r")
"""States a setting must match together: the speed and both spins."""

UNITS = {"vx": "(m/s)^2", "vy": "(m/s)^2", "yaw_rate": "(rad/s)^2"}


def setting_config(cfg: DictConfig, tuning: str, slip_limit: float) -> DictConfig:
    """``cfg`` with ``filter.tuning`` and the traction control's slip bound set."""
    return OmegaConf.merge(
        cfg,
        {
            "filter": {"tuning": tuning},
            "manoeuvre": {"traction_control": {"slip_limit": float(slip_limit)}},
        },
    )


def mean_front_slip(traj: Trajectories, veh: VehicleParams) -> np.ndarray:
    """Per cell, the plant's front slip ``(R omega_f - vx) / max(vx, u_min)`` averaged
    over the run, (N,)."""
    vx, omega_f = traj.true[..., 0], traj.true[..., 3]
    slip = (veh.wheel_radius * omega_f - vx) / np.maximum(vx, veh.slip_speed_floor)
    return slip.mean(axis=1)


def run_setting(cfg: DictConfig, tuning: str, slip_limit: float) -> tuple[pd.DataFrame, float]:
    """Every cell of one setting: its error covariances (:func:`error_covariances`) and
    mean front slip, with the setting's columns first; and the simulation's wall time, s."""
    sub = setting_config(cfg, tuning, slip_limit)
    cells = build_cells(sub)
    traj, veh, _, _, elapsed = simulate_config(sub, cells)
    errors = error_covariances(traj, cells, veh)
    errors["front_slip"] = mean_front_slip(traj, veh)
    errors.insert(0, "tuning", tuning)
    errors.insert(1, "slip_limit", float(slip_limit))
    return errors, elapsed


def sweep_settings(cfg: DictConfig) -> tuple[list[str], list[float]]:
    """The tunings and slip bounds of ``cfg.sweep``, checked."""
    tunings = [str(t) for t in cfg.sweep.tunings]
    limits = [float(s) for s in cfg.sweep.slip_limits]
    if not tunings or any(t not in TUNINGS for t in tunings):
        raise DataError(CONFIG, f"sweep.tunings must be among {list(TUNINGS)}, got {tunings}")
    if not limits or any(not s > 0 for s in limits):
        raise DataError(CONFIG, f"sweep.slip_limits must be positive, got {limits}")
    return tunings, sorted(set(limits))


def table7(cells: pd.DataFrame) -> pd.DataFrame:
    """Subset 3 per (tuning, slip_limit, environment), seed means: the estimate error of
    every state, its ratio to :data:`PAPER_TABLE7` and the plant's mean front slip."""
    sel = cells[(cells.subset == 3) & (cells["filter"] == "ekf")]
    keys = ["tuning", "slip_limit", "environment"]
    mean = sel.groupby(keys, sort=False).mean(numeric_only=True)
    out = pd.DataFrame(index=mean.index)
    paper = pd.DataFrame(PAPER_TABLE7).T.reindex(mean.index.get_level_values("environment"))
    for s in STATE:
        out[s] = mean[f"estimate_{s}"]
        out[f"{s} / paper"] = mean[f"estimate_{s}"].to_numpy() / paper[s].to_numpy()
    out["front slip"] = mean["front_slip"]
    return out


def best_match(table: pd.DataFrame) -> pd.DataFrame:
    """Per environment and tuning, the slip bound whose :data:`MATCHED` ratios to Table 7
    are all closest to 1 (smallest ``factor``, the largest of ``max(r, 1/r)``); ``best``
    marks the closest of each environment over the tunings."""
    ratios = table[[f"{s} / paper" for s in MATCHED]]
    factor = np.exp(np.abs(np.log(ratios.to_numpy())).max(axis=1))
    scored = ratios.assign(factor=factor).reset_index()
    rows = scored.loc[scored.groupby(["environment", "tuning"], sort=False)["factor"].idxmin()]
    rows = rows.sort_values(["environment", "tuning"]).set_index(["environment", "tuning"])
    best = rows.groupby(level="environment")["factor"].transform("min")
    return rows.assign(best=rows["factor"] == best)


def direct_over_indirect(table: pd.DataFrame) -> pd.DataFrame:
    """Direct over indirect estimate error, A/B (rear steer) and C/D (none), of vx and
    the front spin per setting, and the paper's Table 7 as the last row."""
    envs = set(table.index.get_level_values("environment"))
    pairs = [(d, i) for d, i in (("A", "B"), ("C", "D")) if {d, i} <= envs]
    wide = table[["vx", "omega_f"]].unstack("environment")
    rows = []
    for (tuning, slip), row in wide.iterrows():
        entry: dict[str, Any] = {"tuning": tuning, "slip_limit": slip}
        for d, i in pairs:
            for s in ("vx", "omega_f"):
                entry[f"{d}/{i} {s}"] = row[(s, d)] / row[(s, i)]
        rows.append(entry)
    paper: dict[str, Any] = {"tuning": "paper Table 7", "slip_limit": "-"}
    for d, i in pairs:
        for s in ("vx", "omega_f"):
            paper[f"{d}/{i} {s}"] = PAPER_TABLE7[d][s] / PAPER_TABLE7[i][s]
    return pd.DataFrame([*rows, paper]).set_index(["tuning", "slip_limit"])


def above_sensor(cells: pd.DataFrame) -> pd.DataFrame:
    """Per setting (rows) and subset (columns): how many (environment, state) seed-mean
    estimate errors are above their measurement errors."""
    sel = cells[cells["filter"] == "ekf"]
    mean = sel.groupby(["tuning", "slip_limit", "subset", "environment"], sort=False).mean(
        numeric_only=True
    )
    above = sum((mean[f"estimate_{s}"] > mean[f"measurement_{s}"]).astype(int) for s in STATE)
    out = above.groupby(level=["tuning", "slip_limit", "subset"], sort=False).sum().unstack()
    out.columns = [f"subset {s}" for s in out.columns]
    return out


def _load(load: tuple[float, ...]) -> str:
    return " / ".join(f"{v:.1f}" for v in load)


def _fmt(df: pd.DataFrame) -> pd.DataFrame:
    """Three significant digits (the errors span 1e-6 .. 1e3); booleans and text as they are."""
    return df.map(
        lambda v: (
            f"{v:.3g}" if isinstance(v, (float, np.floating)) and not isinstance(v, bool) else v
        )
    )


def sweep_figure(table: pd.DataFrame, sensor: pd.Series, path: Path) -> Path:
    """Subset 3's estimate error against the slip bound: one panel per state, indirect
    (B, D) above and direct (A, C) below; solid the project's tuning, dashed the paper's,
    dotted Table 7, grey the sensors' (measurement) error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cpidlm.reporting import write_png

    rows = (("indirect", ("B", "D")), ("direct", ("A", "C")))
    colour = {"A": "tab:blue", "B": "tab:blue", "C": "tab:orange", "D": "tab:orange"}
    style = {"project": ("-", "o"), "paper": ("--", "s")}
    fig, axes = plt.subplots(2, len(STATE), figsize=(3.3 * len(STATE), 6.4), sharex=True)
    envs = set(table.index.get_level_values("environment"))
    for r, (kind, pair) in enumerate(rows):
        for c, state in enumerate(STATE):
            ax = axes[r, c]
            for env in (e for e in pair if e in envs):
                sel = table.xs(env, level="environment")
                for tuning in dict.fromkeys(sel.index.get_level_values("tuning")):
                    curve = sel.xs(tuning, level="tuning")[state]
                    ls, marker = style.get(tuning, (":", "x"))
                    ax.plot(curve.index, curve.to_numpy(), ls=ls, marker=marker, ms=4,
                            color=colour[env], label=f"{env}, {tuning} tuning")  # fmt: skip
                ax.axhline(PAPER_TABLE7[env][state], ls=":", lw=1.4, color=colour[env],
                           label=f"{env}, paper Table 7")  # fmt: skip
                ax.axhline(sensor[(env, state)], lw=0.8, color="0.6",
                           label="measurement error" if env == pair[0] else None)  # fmt: skip
            ax.set_yscale("log")
            ax.grid(alpha=0.3, which="both")
            ax.set_title(f"{state} ({kind}), {UNITS.get(state, '(rad/s)^2')}", fontsize=9)
            if r == 1:
                ax.set_xlabel("slip bound of the traction control (-)")
        axes[r, 0].set_ylabel(f"subset 3 estimate error ({kind})")
        if any(e in envs for e in pair):
            axes[r, -1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.03, 1.0))
    return write_png(fig, path)


def run_sweep(cfg: DictConfig, out_dir: Path) -> dict[str, Any]:
    """Every (tuning, slip bound) run, the tables, the figure; returns the tables."""
    tunings, limits = sweep_settings(cfg)
    start, load0 = time.perf_counter(), os.getloadavg()
    parts, sim_time = [], 0.0
    for tuning in tunings:
        for slip in limits:
            errors, elapsed = run_setting(cfg, tuning, slip)
            sim_time += elapsed
            log.info("tuning %s, slip bound %g: %.1f s", tuning, slip, elapsed)
            parts.append(errors)
    cells = pd.concat(parts, ignore_index=True)
    t7 = table7(cells)
    sub3 = cells[(cells.subset == 3) & (cells["filter"] == "ekf")]
    sensor = sub3.groupby("environment")[[f"measurement_{s}" for s in STATE]].mean()
    sensor.columns = list(STATE)
    tables = {
        "table7": Table(mean=_fmt(t7)),
        "best_match": Table(mean=_fmt(best_match(t7))),
        "direct_over_indirect": Table(mean=_fmt(direct_over_indirect(t7))),
        "above_sensor": Table(mean=above_sensor(cells)),
        "cells": Table(mean=cells, markdown=False),
    }
    wall = time.perf_counter() - start
    record = provenance_record(
        OmegaConf.to_yaml(cfg),
        "-",
        {
            "settings": f"{len(tunings)} tunings x {len(limits)} slip bounds, "
            f"{len(cells) // (len(tunings) * len(limits))} cells each (seeds: {cfg.seeds})",
            "wall time": f"{wall:.0f} s ({sim_time:.0f} s simulating)",
            "load average (1, 5, 15 min)": f"{_load(load0)} at the start, "
            f"{_load(os.getloadavg())} at the end",
            "error covariance": "mean squared error over the run against the true state, "
            "seed mean; (m/s)^2, (rad/s)^2",
        },
    )
    notes = {
        "table7": "subset 3 (Fiala plant, linear filter): estimate error, ours / paper "
        "Table 7, plant's mean front slip over the run",
        "best_match": f"the slip bound whose {', '.join(MATCHED)} ratios to Table 7 are all "
        "closest to 1; factor: the largest of max(ratio, 1/ratio)",
        "direct_over_indirect": "subset 3 estimate error, direct over indirect sensing",
        "above_sensor": "of the 20 (environment, state) estimate errors, those above their "
        "measurement errors",
    }
    title = "Slip-bound sweep of the vehicle EKF against the source paper's Table 7"
    md = write_tables(out_dir, title, tables, provenance_markdown(record), record, notes)
    fig = sweep_figure(t7, sensor.stack(), out_dir / "slip_sweep.png")
    if cfg.results_dir:
        dest = Path(str(cfg.results_dir))
        dest.mkdir(parents=True, exist_ok=True)
        # every table but the per-cell one (120 kB), which stays in the run folder
        small = [f for f in out_dir.glob("*.csv") if f.name != "cells.csv"]
        for f in [*small, md, out_dir / "provenance.json", fig]:
            shutil.copy2(f, dest / f.name)
    print(f"tables written to {md}" + (f" and {cfg.results_dir}" if cfg.results_dir else ""))
    return {"cells": cells, "table7": t7, "wall_s": wall}


def main(argv: list[str] | None = None) -> int:
    """Hydra entry point; a :class:`DataError` is printed as one line (exit status 2)."""
    return hydra_command("vehicle_sweep", run_sweep, argv, pass_output_dir=True)


if __name__ == "__main__":
    sys.exit(main())
