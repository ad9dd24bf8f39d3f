"""Figures of closed-loop platoon simulations (CPIDLM paper, Fig. 10): PNG through
matplotlib's Agg canvas (no pyplot state); each function writes ``path`` and returns the
figure, so tests can read what was drawn."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from cpidlm.simulation.closed_loop import ClosedLoopResult


def closed_loop_figure(
    results: Sequence[ClosedLoopResult], path: str | Path, title: str = ""
) -> Figure:
    """One row per model: position (left) and speed (right) over time of every vehicle:
    the leader (vehicle 0, its recording) black, each follower in its own colour, recorded
    dashed and simulated solid; the grey line marks the end of the warm-up. Line labels
    are ``"recorded veh <i>"`` and ``"<model> veh <i>"`` (followers only).

    Args:
        results: simulations of one platoon by different models.
        path: the PNG file.
        title: figure title.
    """
    if not results:
        raise ValueError("no simulation results to draw")
    first = results[0]
    n = first.n_vehicles
    t = first.time - first.time[0]
    colours = ["black"] + [f"C{(i - 1) % 10}" for i in range(1, n)]
    fig = Figure(figsize=(11, 2.6 * len(results) + 0.6), layout="constrained")
    axes = np.atleast_2d(fig.subplots(len(results), 2, sharex=True, squeeze=False))
    for row, res in enumerate(results):
        if res.platoon_id != first.platoon_id:
            raise ValueError("all results must simulate the same platoon")
        err = res.errors().loc["all"]
        for col, (rec, sim, label) in enumerate(
            (
                (res.recorded_x, res.simulated_x, "position (m)"),
                (res.recorded_v, res.simulated_v, "speed (m/s)"),
            )
        ):
            ax = axes[row, col]
            for i in range(n):
                style = {"ls": "-", "lw": 1.4} if i == 0 else {"ls": "--", "lw": 0.9}
                ax.plot(t, rec[i], color=colours[i], label=f"recorded veh {i}", **style)
                if i > 0:
                    ax.plot(t, sim[i], color=colours[i], lw=1.3, label=f"{res.model} veh {i}")
            ax.axvline(t[res.warmup - 1], color="grey", lw=0.8)
            ax.set_ylabel(label, fontsize=8)
            ax.grid(alpha=0.3)
        axes[row, 0].set_title(
            f"{res.model}: speed RMSE {err['speed_rmse']:.3f} m/s, gap RMSE "
            f"{err['gap_rmse']:.3f} m (followers, after warm-up)",
            fontsize=9,
            loc="left",
        )
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(
        title
        or f"platoon {first.platoon_id}: leader black, followers recorded (dashed) and "
        f"simulated (solid); warm-up {first.warmup} steps",
        fontsize=10,
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return fig


def trajectory_table(results: Sequence[ClosedLoopResult]) -> pd.DataFrame:
    """Long table of every result: ``model, vehicle, position, t, x_recorded, v_recorded,
    x_simulated, v_simulated, gap_recorded, gap_simulated`` (gap NaN for the leader)."""
    parts = []
    for res in results:
        n, n_t = res.simulated_x.shape
        nan_row = np.full((1, n_t), np.nan)
        gap_rec = np.concatenate([nan_row, res.recorded_gap])
        gap_sim = np.concatenate([nan_row, res.simulated_gap])
        parts.append(
            pd.DataFrame(
                {
                    "model": res.model,
                    "vehicle": np.repeat(np.array(res.vehicle_ids), n_t),
                    "position": np.repeat(np.arange(n), n_t),
                    "t": np.tile(res.time, n),
                    "x_recorded": res.recorded_x.ravel(),
                    "v_recorded": res.recorded_v.ravel(),
                    "x_simulated": res.simulated_x.ravel(),
                    "v_simulated": res.simulated_v.ravel(),
                    "gap_recorded": gap_rec.ravel(),
                    "gap_simulated": gap_sim.ravel(),
                }
            )
        )
    return pd.concat(parts, ignore_index=True)


def ring_image(run, columns: int = 600, cell: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The time-space image of a ring run: every ``cell`` m of the ring (rows) at up to
    ``columns`` times, the speed of the car covering it (NaN where no car is); returns the
    image (rows, columns) and its times (s)."""
    s = run.settings
    take = np.linspace(0, run.v.shape[1] - 1, min(columns, run.v.shape[1])).astype(int)
    front = np.mod(run.position[:, take], s.circumference)  # (N, T')
    centres = (np.arange(int(np.ceil(s.circumference / cell))) + 0.5) * cell
    # a cell is covered by a car when it lies within its length behind the front bumper
    behind = np.mod(front[None] - centres[:, None, None], s.circumference)  # (cells, N, T')
    covered = behind < s.length
    speeds = np.where(covered, run.v[None, :, take], -np.inf).max(axis=1)
    return np.where(np.isfinite(speeds), speeds, np.nan), run.time[take] - run.time[0]


def ring_figure(runs: Sequence, path: str | Path, max_speed: float | None = None) -> Figure:
    """Time-space diagrams of ring runs (:class:`~cpidlm.simulation.sumo_ring.RingRun`), one
    panel per run: the ring's positions (m) over time, each car drawn over its length in
    the colour of its speed (one scale for all panels); a stop-and-go wave is a red band
    that drifts down the ring, against the traffic."""
    if not runs:
        raise ValueError("no ring runs to draw")
    top = max_speed or max(float(np.nanmax(r.v)) for r in runs)
    fig = Figure(figsize=(11, 2.4 * len(runs) + 0.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(runs), 1, sharex=True, squeeze=False)[:, 0])
    shown = None
    for ax, run in zip(axes, runs, strict=True):
        image, times = ring_image(run)
        shown = ax.imshow(
            image, origin="lower", aspect="auto", cmap="RdYlGn", vmin=0.0, vmax=top,
            interpolation="nearest",
            extent=(times[0], times[-1], 0.0, run.settings.circumference),
        )  # fmt: skip
        ax.set_ylabel("position on ring (m)", fontsize=8)
        ax.set_title(
            f"{run.label}: {run.settings.vehicles} cars, {run.settings.circumference:g} m ring, "
            f"{run.collisions} collisions",
            fontsize=9,
        )
    axes[-1].set_xlabel("time (s)")
    fig.colorbar(shown, ax=list(axes), label="speed (m/s)", shrink=0.8)
    fig.savefig(path, dpi=110)
    return fig


def fundamental_diagram_figure(
    points: dict, curves: dict, edges: np.ndarray, path: str | Path, max_points: int = 20000
) -> Figure:
    """Speed against density (veh/km per lane), one panel per source (the recording first):
    a sample of the points in grey and the binned median of every source in colour, the
    panel's own thick."""
    fig = Figure(figsize=(4.2 * len(points), 3.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(points), sharex=True, sharey=True, squeeze=False)[0])
    centres = 0.5 * (edges[1:] + edges[:-1])
    rng = np.random.default_rng(0)
    for ax, (label, (k, v)) in zip(axes, points.items(), strict=True):
        take = rng.choice(len(k), size=min(max_points, len(k)), replace=False)
        ax.scatter(k[take], v[take], s=1, color="0.6", alpha=0.3, rasterized=True)
        for i, (name, curve) in enumerate(curves.items()):
            ax.plot(centres, curve, color=f"C{i}", lw=2.5 if name == label else 1.0,
                    label=name)  # fmt: skip
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("density (veh/km per lane)")
        ax.set_xlim(0, edges[-1])
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("speed (m/s)")
    axes[0].legend(fontsize=7)
    fig.savefig(path, dpi=110)
    return fig
