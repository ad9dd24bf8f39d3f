"""String stability of exported drivers: ``python -m cpidlm.simulation.driver_stability``.

For every export in ``exports`` (``{label: [export, ...]}``, an export being a run folder
holding one ``python export.py`` export, its folder, or its ``summary.csv``), each driver's
median IDM parameters are linearised at every equilibrium speed of ``speeds`` below the
driver's v0 (:func:`cpidlm.physics.string_stability.idm_string_stability`). The table
gives, per label and speed, the share of string-unstable drivers (mean +- std over the
label's exports, e.g. its training seeds); the figure shows that share against the speed
and each driver's stability margin. Configuration: ``cpidlm/configs/driver_stability.yaml``.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from matplotlib.figure import Figure
from omegaconf import DictConfig, OmegaConf

from cpidlm.data.errors import DataError
from cpidlm.entrypoints import hydra_command
from cpidlm.export.formats import driver_parameters, read_summary
from cpidlm.physics.string_stability import idm_string_stability
from cpidlm.reporting import Table, provenance_markdown, provenance_record, write_tables

log = logging.getLogger("cpidlm")


def find_summary(source: str | Path) -> Path:
    """The ``summary.csv`` of an export given as the file, its folder or a run folder: its
    one export, or among several the run's own, ``<its data>-model-test`` (what
    ``python export.py run=<run>`` writes)."""
    path = Path(source)
    if path.is_file():
        return path
    if (path / "summary.csv").exists():
        return path / "summary.csv"
    found = sorted(path.glob("export/*/summary.csv"))
    if len(found) == 1:
        return found[0]
    if found:
        own = path / "export" / f"{_run_data_name(path)}-model-test" / "summary.csv"
        if own in found:
            return own
        there = [p.parent.name for p in found]
        raise DataError(path, f"several exports here ({there}): pass one export folder")
    raise DataError(path, "no export here: write one with `python export.py run=<run folder>`")


def _run_data_name(run_dir: Path) -> str | None:
    """The data a run was trained on (its checkpoint's data config), None when unknown."""
    ckpt = run_dir / "checkpoint.pt"
    if not ckpt.exists():
        return None
    data_cfg = torch.load(ckpt, map_location="cpu", weights_only=False).get("data_cfg") or {}
    return data_cfg.get("name")


def driver_margins(summary: pd.DataFrame, speeds: np.ndarray, delta: float) -> pd.DataFrame:
    """One row per (driver, speed below its v0): the stability margin (1/s^2) and verdict."""
    params = driver_parameters(summary)
    drivers = list(params)
    p = torch.tensor(np.stack([params[d] for d in drivers]), dtype=torch.float64)  # (D, 5)
    v = torch.tensor(speeds, dtype=torch.float64)[:, None].expand(len(speeds), len(drivers))
    below = v < p[:, 0]
    safe_v = torch.where(below, v, 0.5 * p[:, 0].expand_as(v))  # evaluated, then dropped
    point = idm_string_stability(p, safe_v, delta)
    rows = pd.DataFrame({
        "driver": np.tile(drivers, len(speeds)), "speed": v.reshape(-1).numpy(),
        "margin": point.margin.reshape(-1).numpy(), "gap": point.gap.reshape(-1).numpy(),
        "below_v0": below.reshape(-1).numpy(),
    })  # fmt: skip
    rows = rows[rows["below_v0"]].drop(columns="below_v0")
    rows["unstable"] = rows["margin"] < 0
    return rows.reset_index(drop=True)


def study(cfg: DictConfig) -> tuple[pd.DataFrame, dict[str, pd.DataFrame]]:
    """Every export's driver margins; returns the per-driver rows and the first export of
    each label (for the figure)."""
    if not cfg.exports:
        raise DataError("exports", "give {label: [export, ...]}, e.g. exports={cpidlm: [<run>]}")
    speeds = np.asarray(list(cfg.speeds), dtype=float)
    if (speeds < 0).any() or len(speeds) == 0:
        raise DataError("speeds", f"need speeds >= 0 m/s, got {list(speeds)}")
    tables, first = [], {}
    for label, sources in cfg.exports.items():
        sources = [sources] if isinstance(sources, str) else list(sources)
        for i, source in enumerate(sources):
            path = find_summary(source)
            summary = read_summary(path)
            delta = float(summary["delta"].iloc[0]) if "delta" in summary else 4.0
            rows = driver_margins(summary, speeds, delta).assign(
                label=str(label), export=i, source=str(path)
            )
            log.info("%s (%s): %d drivers, %.0f %% of driver-speeds string unstable", label,
                     path, summary.shape[0], 100 * rows["unstable"].mean())  # fmt: skip
            tables.append(rows)
            first.setdefault(str(label), rows)
    return pd.concat(tables, ignore_index=True), first


def unstable_shares(rows: pd.DataFrame, labels: list[str], speeds: list[float]) -> Table:
    """Share of string-unstable drivers, label x speed: mean and std over each label's
    exports (NaN where no driver has an equilibrium at that speed)."""
    per_export = rows.groupby(["label", "export", "speed"])["unstable"].mean().reset_index()
    grouped = per_export.groupby(["label", "speed"])["unstable"]
    shape = {"index": labels, "columns": [float(v) for v in speeds]}
    mean = grouped.mean().unstack("speed").reindex(**shape)
    std = grouped.std().unstack("speed").reindex(**shape)
    mean.columns = std.columns = [f"{s:g} m/s" for s in mean.columns]
    return Table(mean=mean, std=std)


def stability_figure(rows: pd.DataFrame, first: dict[str, pd.DataFrame], path: Path) -> Figure:
    """Left: share of unstable drivers against the equilibrium speed (mean over exports,
    band +- std). Right, per label: each driver's margin sign at each speed (red:
    unstable, blank above the driver's v0), drivers sorted by their summed margin."""
    n_panels = max(1, sum(not t.empty for t in first.values()))
    fig = Figure(figsize=(12, 3.2 + 1.2 * n_panels), layout="constrained")
    grid = fig.add_gridspec(n_panels, 2)
    ax = fig.add_subplot(grid[:, 0])
    per_export = rows.groupby(["label", "export", "speed"])["unstable"].mean()
    drawn = {label: t for label, t in first.items() if not t.empty}
    for label in drawn:
        curve = per_export.loc[label].groupby("speed")
        mean, std = curve.mean(), curve.std().fillna(0.0)
        ax.plot(mean.index, 100 * mean.values, marker="o", label=label)
        ax.fill_between(mean.index, 100 * (mean - std), 100 * (mean + std), alpha=0.2)
    ax.set_xlabel("equilibrium speed (m/s)")
    ax.set_ylabel("string-unstable drivers (%)")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    for i, (label, table) in enumerate(drawn.items()):
        sub = fig.add_subplot(grid[i, 1])
        grid_m = table.pivot(index="driver", columns="speed", values="margin")
        order = grid_m.abs().sum(axis=1).sort_values().index
        signs = np.sign(grid_m.loc[order].to_numpy())  # NaN: the speed is above v0
        speeds = grid_m.columns.to_numpy(dtype=float)
        mids = 0.5 * (speeds[1:] + speeds[:-1])
        edges = np.concatenate([[speeds[0] - 0.5], mids, [speeds[-1] + 0.5]])
        sub.pcolormesh(edges, np.arange(len(order) + 1), np.ma.masked_invalid(signs),
                       cmap="RdYlGn", vmin=-1, vmax=1)  # fmt: skip
        sub.set_title(f"{label}: each driver (row) stable (green) or not (red)", fontsize=9)
        sub.set_ylabel("drivers", fontsize=8)
        sub.set_xlabel("equilibrium speed (m/s)", fontsize=8)
    fig.savefig(path, dpi=110)
    return fig


def run_driver_stability(cfg: DictConfig) -> dict[str, Any]:
    """``python -m cpidlm.simulation.driver_stability``: see the module docstring."""
    rows, first = study(cfg)
    out_dir = Path(cfg.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    shares = unstable_shares(rows, list(first), list(cfg.speeds))
    figure = out_dir / "string_stability.png"
    stability_figure(rows, first, figure)
    record = provenance_record(
        OmegaConf.to_yaml(cfg), "-",
        {"exports": sorted(set(rows["source"])), "criterion": "f_v^2/2 - f_dv f_v - f_s >= 0"},
    )  # fmt: skip
    notes = {"string_stability": "share of string-unstable drivers at each equilibrium speed "
             "(drivers whose v0 is above it), mean +- std over each label's exports"}  # fmt: skip
    tables = {"string_stability": shares, "drivers": Table(mean=rows, markdown=False)}
    title = "string stability of the exported drivers' IDM parameters"
    md = write_tables(out_dir, title, tables, provenance_markdown(record), record, notes)
    print(f"\n{title}\n\n{shares.mean.to_string(float_format='%.2f')}\n\ntables {md}")
    return {"out_dir": str(out_dir), "shares": shares, "rows": rows}


def driver_stability_command(argv: list[str] | None = None) -> int:
    """Hydra entry point; a :class:`DataError` is printed as one line (exit status 2)."""
    return hydra_command("driver_stability", run_driver_stability, argv)


if __name__ == "__main__":  # python -m cpidlm.simulation.driver_stability
    import sys

    sys.exit(driver_stability_command())
