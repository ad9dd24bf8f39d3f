"""A trained predictor driving vehicles one step at a time, from what it observes.

A simulator (SUMO through :mod:`cpidlm.simulation.sumo_online`, or any other loop) hands
:meth:`OnlineDriver.step` one :class:`Observations` per step: for every vehicle it
controls, its own odometer position, speed, acceleration and length, and the vehicle
ahead as seen at that step (net gap, speed, acceleration, length; NaN gap when there is
none in sight). The driver keeps the last ``P`` steps of every such pair as observed, so
a lane change or a ring road's wrap changes nothing: the leader's position is rebuilt
from the follower's and the observed gap, ``x_leader = x + gap + length_leader``.

**Plans.** Every ``replan`` steps the driver encodes the pair histories of all vehicles
that have ``P`` steps of them, in one batch (``pair`` windows, ``replan`` future steps),
through the model's acceleration callback (:meth:`~cpidlm.models.base.Predictor.acceleration_fn`).
At each step of the plan the callback reads the *observed* state of the pair, and the
commanded acceleration goes through the same driver response, integration step and
collision guard as the rollout of :mod:`cpidlm.physics.rollout`; the next speed is
returned. So a window model is used as it predicts: its history encoded once, then
stepped on the states that happen; with ``replan = 1`` it re-encodes at every step. The
leader's next position, which the guard reads, is extrapolated at the leader's present
acceleration (its future is the simulator's to decide); with the guard inactive, an
online drive of a recorded platoon equals
:func:`cpidlm.simulation.closed_loop.closed_loop_states` with ``horizon = replan``
(tested).

A vehicle without ``P`` steps of history with a leader (just inserted, or alone) is not
returned and drives on the simulator's own model; one that becomes ready mid-plan joins
at the next plan. Models without an acceleration callback (a seed ensemble, a learned
initial acceleration) are called whole at every step (``replan = 1`` only).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from cpidlm.data.windows import WindowBatch
from cpidlm.physics.rollout import (
    PlatoonState,
    euler_step,
    guard_gaps,
    guard_offsets,
    respond,
    response_alpha,
)

# the columns of one observed pair state in the history buffer
PAIR_FIELDS = ("x", "v", "a", "x_lead", "v_lead", "a_lead", "length", "length_lead")
_COL = {name: i for i, name in enumerate(PAIR_FIELDS)}


@dataclass
class Observations:
    """The controlled vehicles at one step, SI units, each array (N,).

    Attributes:
        ids: vehicle ids (N,).
        x: distance travelled (any origin that does not jump, e.g. SUMO's odometer), m.
        v, a: speed (m/s) and acceleration over the last step (m/s^2).
        length: the vehicle's length, m.
        gap: net gap to the vehicle ahead (rear bumper to front bumper), m; NaN: none.
        v_lead, a_lead, length_lead: that vehicle's speed, acceleration and length.
    """

    ids: Sequence[str]
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    length: np.ndarray
    gap: np.ndarray
    v_lead: np.ndarray
    a_lead: np.ndarray
    length_lead: np.ndarray

    def rows(self) -> np.ndarray:
        """The pair states in :data:`PAIR_FIELDS` order, (N, 8)."""
        x_lead = self.x + self.gap + self.length_lead
        cols = (self.x, self.v, self.a, x_lead, self.v_lead, self.a_lead, self.length,
                self.length_lead)  # fmt: skip
        return np.stack([np.asarray(c, dtype=np.float64) for c in cols], axis=1)


class PairHistories:
    """The last ``P`` observed pair states of every vehicle, in one array.

    A vehicle's history restarts when it is observed without a leader (a pair history
    needs one at every step). Slots of vehicles that are gone are reused.
    """

    def __init__(self, history: int) -> None:
        self.history = int(history)
        self._slot: dict[str, int] = {}
        self._free: list[int] = []
        self._buf = np.zeros((0, self.history, len(PAIR_FIELDS)))
        self._count = np.zeros(0, dtype=np.int64)

    def _slots(self, ids: Sequence[str]) -> np.ndarray:
        missing = [vid for vid in ids if vid not in self._slot]
        grow = len(missing) - len(self._free)
        if grow > 0:
            old = len(self._count)
            new = max(grow, old)  # double, amortised
            self._buf = np.concatenate([self._buf, np.zeros((new, *self._buf.shape[1:]))])
            self._count = np.concatenate([self._count, np.zeros(new, dtype=np.int64)])
            self._free.extend(range(old + new - 1, old - 1, -1))
        for vid in missing:
            slot = self._free.pop()
            self._count[slot] = 0
            self._slot[vid] = slot
        return np.fromiter((self._slot[vid] for vid in ids), dtype=np.int64, count=len(ids))

    def forget(self, ids: Sequence[str]) -> None:
        """Drop the histories of ``ids`` (vehicles that left)."""
        for vid in ids:
            slot = self._slot.pop(vid, None)
            if slot is not None:
                self._free.append(slot)

    def append(self, obs: Observations) -> np.ndarray:
        """Add one step; returns a bool (N,) mask of the vehicles with ``P`` steps."""
        has_leader = np.isfinite(np.asarray(obs.gap, dtype=np.float64))
        ids = [vid for vid, ok in zip(obs.ids, has_leader, strict=True) if ok]
        self.forget([vid for vid, ok in zip(obs.ids, has_leader, strict=True) if not ok])
        ready = np.zeros(len(obs.ids), dtype=bool)
        if not ids:
            return ready
        slots = self._slots(ids)
        self._buf[slots, :-1] = self._buf[slots, 1:]
        self._buf[slots, -1] = obs.rows()[has_leader]
        self._count[slots] = np.minimum(self._count[slots] + 1, self.history)
        ready[has_leader] = self._count[slots] == self.history
        return ready

    def windows(self, ids: Sequence[str]) -> np.ndarray:
        """The full histories of ``ids``, (B, P, 8)."""
        return self._buf[self._slots(ids)]


def pair_batch(rows: np.ndarray, future: int, dt: float) -> tuple[WindowBatch, np.ndarray]:
    """``pair`` windows from histories (B, P, 8) with ``future`` steps: the leader at its
    present speed, the follower unknown (NaN); positions shifted so the follower is at 0
    at the prediction time (as evaluation's windows). Returns the batch and the shifts,
    m, (B,)."""
    b, p, _ = rows.shape
    x = np.full((b, 2, p + future), np.nan)
    v, a = x.copy(), x.copy()
    for vehicle, suffix in ((0, "_lead"), (1, "")):
        x[:, vehicle, :p] = rows[..., _COL["x" + suffix]]
        v[:, vehicle, :p] = rows[..., _COL["v" + suffix]]
        a[:, vehicle, :p] = rows[..., _COL["a" + suffix]]
    steps = np.arange(1, future + 1)
    x[:, 0, p:] = x[:, 0, p - 1, None] + v[:, 0, p - 1, None] * dt * steps
    v[:, 0, p:], a[:, 0, p:] = v[:, 0, p - 1, None], 0.0
    shift = x[:, 1, p - 1].copy()
    length = rows[:, -1, [_COL["length_lead"], _COL["length"]]]
    as_t = lambda arr: torch.from_numpy(np.ascontiguousarray(arr, dtype=np.float32))  # noqa: E731
    batch = WindowBatch(
        x=as_t(x - shift[:, None, None]), v=as_t(v), a=as_t(a), length=as_t(length),
        history=p, index=torch.arange(b),
    )  # fmt: skip
    return batch, shift


@dataclass
class _Plan:
    """One encoding of a set of vehicles, stepped on their observed states."""

    ids: list[str]
    row: dict[str, int]
    accel_fn: Any
    alpha: torch.Tensor | None
    shift: np.ndarray
    length: torch.Tensor
    offset: torch.Tensor | None
    last: np.ndarray  # the last observed pair states (B, 8), for rows not observed
    step: int = 0


class OnlineDriver:
    """The step-by-step controller of the module docstring.

    Args:
        model: any trained predictor (its ``dt`` the simulator's step).
        history: P, the history steps the model reads (50 in every run of this project).
        replan: steps between encodings of the histories (1: every step).
    """

    def __init__(self, model: Any, history: int = 50, replan: int = 1) -> None:
        self.model = model.eval()
        self.history = int(history)
        self.replan = int(replan)
        if self.replan < 1:
            raise ValueError(f"replan must be >= 1 step, got {replan}")
        self.dt = float(model.dt)
        self.min_gap = getattr(model, "min_gap", None)
        self.histories = PairHistories(self.history)
        self.stepped = _has_callback(model)
        if not self.stepped and self.replan != 1:
            raise ValueError(
                f"{type(model).__name__} has no acceleration callback to step a plan on: "
                "use replan=1 (it is called whole at every step)"
            )
        self._plan: _Plan | None = None

    def forget(self, vehicle_ids: Sequence[str]) -> None:
        """Drop the histories of vehicles that left the simulation."""
        self.histories.forget(vehicle_ids)

    @torch.inference_mode()
    def step(self, obs: Observations) -> dict[str, float]:
        """Observe one step; the next speed (m/s) of every vehicle the model drives now."""
        ready = self.histories.append(obs)
        if not self.stepped:
            ids = [vid for vid, ok in zip(obs.ids, ready, strict=True) if ok]
            return self._whole(ids) if ids else {}
        if self._plan is None or self._plan.step >= self.replan:
            ids = [vid for vid, ok in zip(obs.ids, ready, strict=True) if ok]
            self._plan = self._encode(ids) if ids else None
        if self._plan is None:
            return {}
        return self._advance(self._plan, obs)

    def _whole(self, ids: list[str]) -> dict[str, float]:
        batch, _ = pair_batch(self.histories.windows(ids), 1, self.dt)
        speeds = self.model(batch).trajectory.v[:, 1, 0].double().numpy()
        return _checked(ids, speeds)

    def _encode(self, ids: list[str]) -> _Plan:
        rows = self.histories.windows(ids)
        batch, shift = pair_batch(rows, self.replan, self.dt)
        accel_fn, extras = self.model.acceleration_fn(batch)
        tau = extras.get("tau")
        alpha = response_alpha(tau, self.dt) if isinstance(tau, torch.Tensor) else None
        offset = None if self.min_gap is None else guard_offsets(batch.length, self.min_gap)
        return _Plan(
            ids=ids, row={vid: i for i, vid in enumerate(ids)}, accel_fn=accel_fn,
            alpha=alpha, shift=shift, length=batch.length, offset=offset,
            last=rows[:, -1].copy(),
        )  # fmt: skip

    def _advance(self, plan: _Plan, obs: Observations) -> dict[str, float]:
        """One step of the plan on the observed states of its vehicles."""
        seen = [(plan.row[vid], i) for i, vid in enumerate(obs.ids) if vid in plan.row]
        if seen:
            rows_now = obs.rows()
            at, src = (np.array(s) for s in zip(*seen, strict=True))
            usable = np.isfinite(rows_now[src]).all(axis=1)
            plan.last[at[usable]] = rows_now[src[usable]]
        state = plan.last
        c = _COL
        as_t = lambda arr: torch.from_numpy(np.ascontiguousarray(arr, dtype=np.float32))  # noqa: E731
        x = as_t(np.stack([state[:, c["x_lead"]], state[:, c["x"]]], axis=1) - plan.shift[:, None])
        v = as_t(np.stack([state[:, c["v_lead"]], state[:, c["v"]]], axis=1))
        a = as_t(np.stack([state[:, c["a_lead"]], state[:, c["a"]]], axis=1))
        target = plan.accel_fn(plan.step, PlatoonState(x=x, v=v, a=a, length=plan.length))
        accel = respond(a[:, 1:], target, plan.alpha)
        x_next, v_next, a_next = euler_step(x[:, 1:], v[:, 1:], accel, self.dt)
        if plan.offset is not None:  # the leader's next position at its present acceleration
            lead_v_next = (v[:, :1] + a[:, :1] * self.dt).clamp(min=0.0)
            lead_next = x[:, :1] + 0.5 * (v[:, :1] + lead_v_next) * self.dt
            x_next, v_next, *_ = guard_gaps(
                lead_next, x[:, 1:], v[:, 1:], x_next, v_next, a_next, plan.offset, self.dt
            )
        plan.step += 1
        speeds = v_next[:, 0].double().numpy()
        observed = {vid for vid, ok in zip(obs.ids, np.isfinite(obs.gap), strict=True) if ok}
        keep = [vid for vid in plan.ids if vid in observed]
        return _checked(keep, speeds[[plan.row[vid] for vid in keep]])


def _has_callback(model: Any) -> bool:
    """Whether the model predicts through an acceleration callback (the plan path)."""
    from cpidlm.models.base import Predictor

    if not isinstance(model, Predictor):
        return False
    return getattr(model, "initial_acceleration", None) is None


def _checked(ids: Sequence[str], speeds: np.ndarray) -> dict[str, float]:
    """``{id: speed}``, refusing non-finite speeds (a diverging model) by name."""
    if not np.isfinite(speeds).all():
        bad = [vid for vid, s in zip(ids, speeds, strict=True) if not np.isfinite(s)]
        raise ValueError(f"the model produced non-finite speeds for vehicles {bad[:5]}")
    return {vid: max(float(s), 0.0) for vid, s in zip(ids, speeds, strict=True)}
