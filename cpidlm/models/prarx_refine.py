"""PrARX refined on its simulation error: identified models that stay stable in closed loop.

The two-stage least squares of :func:`cpidlm.drivers.prarx.identify_prarx` fits each
mode's *equation error*, one step ahead from recorded regressors. Driving a follower, the
model reads its own past outputs and the gaps they produce, and with the 0.3 s input delay
a one-step fit can close into an oscillating loop (on NGSIM, in-sample per-driver models
whose simulated acceleration swings at 3-5 times the recorded amplitude). Output-error
identification removes that: starting from the least-squares parameters, every mode's
``theta`` is moved (L-BFGS, the partition ``eta`` fixed) to minimise the *closed-loop*
error of the shared rollout over windows of the identification data,

    mean over windows and steps of
        (v_sim - v)^2 + gap_weight (gap_sim - gap)^2 + accel_weight (a_sim - a)^2,

each window starting from ``history`` recorded steps and driven ``horizon`` steps behind
its recorded leader (``a`` the recorded speed differences; the acceleration term keeps a
model from tracking the speed with a chattering acceleration, which the energy of a
profile would count). Short windows first (``stages``, then ``horizon``): over a long
window an oscillating start gives a rugged objective, over a short one a smooth one, and
each stage starts from the last (a start 40 times too stiff comes back this way, tested).
The parameters are scaled by their regressors' RMS, so one step size suits a gap in
metres and an inverse headway in 1/s.

The last stage's windows are long (40 s by default): a model fitted over 10 s windows can
still close into a slow oscillation over a minute's drive, which only a long window sees.
A stage longer than the longest recording allows (``history`` + horizon steps) is cut to
it, so short identification data is refined over the longest windows it has.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.data.windows import make_windows
from cpidlm.drivers.arx import build_regressors, driver_series

if TYPE_CHECKING:
    from cpidlm.models.prarx import PrARXPredictor


@dataclass(frozen=True)
class RefineSettings:
    """The output-error refinement.

    Attributes:
        horizon: closed-loop steps per window (the last stage); cut to the longest
            recording's length minus ``history`` where that is shorter.
        stages: shorter horizons refined on first, in order (cut the same way).
        stride: steps between window starts.
        history: recorded steps each window starts from (>= the model's lags).
        iterations: L-BFGS iterations.
        gap_weight: weight of the squared gap error (m^2) against the speed error ((m/s)^2).
        accel_weight: weight of the squared acceleration error ((m/s^2)^2).
        max_windows: at most this many windows (evenly spaced) per refinement.
    """

    horizon: int = 400
    stages: tuple[int, ...] = (20, 50, 100, 200)
    stride: int = 10
    history: int = 50
    iterations: int = 40
    gap_weight: float = 0.1
    accel_weight: float = 0.1
    max_windows: int = 2048

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None) -> RefineSettings | None:
        """``model.net.refine`` (None: no refinement)."""
        if cfg is None:
            return None
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(cfg) - known)
        if unknown:
            raise ValueError(f"model.net.refine: unknown keys {unknown}; known {sorted(known)}")
        kwargs = dict(cfg)
        if "stages" in kwargs:
            kwargs["stages"] = tuple(int(h) for h in kwargs["stages"])
        return cls(**kwargs)


def closed_loop_loss(model: PrARXPredictor, batch, settings: RefineSettings) -> torch.Tensor:
    """The objective of the module docstring on one batch of pair windows."""
    p = batch.history
    traj = model(batch).trajectory
    v_true = batch.v[:, 1, p:]
    gap_true = batch.x[:, 0, p:] - batch.x[:, 1, p:] - batch.length[:, :1]
    a_true = torch.diff(batch.v[:, 1, p - 1 :], dim=-1) / model.dt
    return (
        ((traj.v[:, 1] - v_true) ** 2).mean()
        + settings.gap_weight * ((traj.gap[:, 0] - gap_true) ** 2).mean()
        + settings.accel_weight * ((traj.a[:, 1] - a_true) ** 2).mean()
    )


def _windows(platoons: Sequence[Platoon], settings: RefineSettings, horizon: int):
    """At most ``max_windows`` pair windows of ``horizon`` steps, evenly spaced."""
    windows = make_windows(
        platoons, history=settings.history, future=horizon, stride=settings.stride
    )
    take = np.unique(np.linspace(0, len(windows) - 1, min(len(windows), settings.max_windows)))
    return windows.gather(take.astype(np.int64))


def _stage(model: PrARXPredictor, batch, scale: torch.Tensor, settings: RefineSettings) -> None:
    """One L-BFGS run on ``batch``, ``model.theta`` updated in place."""
    z = (model.theta.detach() * scale).requires_grad_(True)
    opt = torch.optim.LBFGS([z], max_iter=settings.iterations, line_search_fn="strong_wolfe")

    def closure() -> torch.Tensor:
        opt.zero_grad()
        model.theta = z / scale  # the buffer, as a function of z for the gradient
        loss = closed_loop_loss(model, batch, settings)
        loss.backward()
        return loss

    with torch.enable_grad():
        opt.step(closure)
    model.theta = (z / scale).detach().clone()


def refine_by_simulation(
    model: PrARXPredictor, platoons: Sequence[Platoon], settings: RefineSettings
) -> dict[str, Any]:
    """Refine ``model``'s identified ``theta`` in place (module docstring).

    Returns:
        ``{"windows", "loss_before", "loss_after"}`` (the last stage's windows and
        objective); the least-squares parameters are kept when the refinement does not
        lower the objective.

    Raises:
        DataError: when no recording is longer than ``history`` steps.
    """
    longest = max(p.n_steps for p in platoons) - settings.history
    if longest < 1:
        raise DataError("PrARX refinement", f"no recording is longer than the {settings.history}"
                        " history steps a window starts from")  # fmt: skip
    final_horizon = min(settings.horizon, longest)
    final = _windows(platoons, settings, final_horizon)
    series = [driver_series(p, i, model.structure.inputs) for p in platoons
              for i in range(1, p.n_vehicles)]  # fmt: skip
    phi = np.concatenate([build_regressors(y, u, model.structure)[0] for y, u in series])
    scale = torch.tensor(np.sqrt(np.mean(phi**2, axis=0)), dtype=model.theta.dtype)
    scale = scale.clamp(min=1e-6)
    start = model.theta.detach().clone()
    with torch.no_grad():
        before = float(closed_loop_loss(model, final, settings))
    for horizon in [h for h in settings.stages if h < final_horizon]:
        _stage(model, _windows(platoons, settings, horizon), scale, settings)
    _stage(model, final, scale, settings)
    with torch.no_grad():
        after = float(closed_loop_loss(model, final, settings))
    if not np.isfinite(after) or after > before:
        model.theta = start
        after = before
    return {"windows": int(final.x.shape[0]), "loss_before": before, "loss_after": after}
