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
commanded acceleration goes through the same driver response and integration step as
the rollout of :mod:`cpidlm.physics.rollout`; the next speed is returned. So a window
model is used as it predicts: its history encoded once, then stepped on the states that
happen; with ``replan = 1`` it re-encodes at every step. The
collision guard (:func:`guard_chain`, on when the model's is) is the rollout's for a
simulator that moves every vehicle at once, ballistically: no vehicle ends a step closer
than the model's ``min_gap`` to the one ahead, given that one's next speed (chosen in the
same step when it is driven too, known to the simulator, or its acceleration held). Where
the guard does not act, an online drive of a recorded platoon equals
:func:`cpidlm.simulation.closed_loop.closed_loop_states` with ``horizon = replan``
(tested); where it acts, the two differ by construction (the rollout can stop a vehicle
within one step, a ballistic simulator cannot, so this guard acts a step earlier).

A vehicle without ``P`` steps of history with a leader (just inserted, or alone) is not
returned and drives on the simulator's own model; one that becomes ready mid-plan joins
at the next plan. Models without an acceleration callback (a seed ensemble, a learned
initial acceleration) are called whole at every step (``replan = 1`` only).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from cpidlm.data.windows import WindowBatch
from cpidlm.physics.rollout import (
    PlatoonState,
    euler_step,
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
        leader: that vehicle's id (None: none, or not known); the collision guard uses
            the next speed the driver or the simulator gives it in the same step.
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
    leader: Sequence[str | None] | None = None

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
        members = getattr(model, "members", None)  # a seed ensemble: its members' guard
        self.min_gap = getattr(model if members is None else members[0], "min_gap", None)
        self.histories = PairHistories(self.history)
        self.stepped = _has_callback(model)
        if not self.stepped and self.replan != 1:
            raise ValueError(
                f"{type(model).__name__} has no acceleration callback to step a plan on: "
                "use replan=1 (it is called whole at every step)"
            )
        self._plan: _Plan | None = None
        self.guarded = 0  # vehicle-steps the collision guard held back

    def forget(self, vehicle_ids: Sequence[str]) -> None:
        """Drop the histories of vehicles that left the simulation."""
        self.histories.forget(vehicle_ids)

    @torch.inference_mode()
    def step(self, obs: Observations, known: Mapping[str, float] | None = None) -> dict[str, float]:
        """Observe one step; the next speed (m/s) of every vehicle the model drives now.

        Args:
            obs: the controlled vehicles now.
            known: next speeds the simulator has already set for other vehicles this step
                (e.g. a recorded leader), read by the collision guard.
        """
        ready = self.histories.append(obs)
        ids = [vid for vid, ok in zip(obs.ids, ready, strict=True) if ok]
        if not self.stepped:
            speeds = self._whole(ids) if ids else {}
        else:
            if self._plan is None or self._plan.step >= self.replan:
                self._plan = self._encode(ids) if ids else None
            speeds = self._advance(self._plan, obs) if self._plan is not None else {}
        if self.min_gap is not None and speeds:
            speeds, held = guard_chain(obs, speeds, known or {}, self.min_gap, self.dt)
            self.guarded += held
        return speeds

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
        return _Plan(
            ids=ids, row={vid: i for i, vid in enumerate(ids)}, accel_fn=accel_fn,
            alpha=alpha, shift=shift, length=batch.length,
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
        _, v_next, _ = euler_step(x[:, 1:], v[:, 1:], accel, self.dt)
        plan.step += 1
        speeds = v_next[:, 0].double().numpy()
        observed = {vid for vid, ok in zip(obs.ids, np.isfinite(obs.gap), strict=True) if ok}
        keep = [vid for vid in plan.ids if vid in observed]
        return _checked(keep, speeds[[plan.row[vid] for vid in keep]])


def guard_chain(
    obs: Observations,
    speeds: Mapping[str, float],
    known: Mapping[str, float],
    min_gap: float,
    dt: float,
    max_passes: int = 50,
) -> tuple[dict[str, float], int]:
    """Hold back driven vehicles that could not stay ``min_gap`` behind the vehicle ahead,
    for a simulator that moves them ballistically (``x += (v + v') dt / 2``).

    In such a simulator a vehicle at speed ``v'`` moves at least ``v' dt / 2`` in the next
    step, even braking to a stop. So the guard keeps, after every step, room for that:
    ``(v + v') dt / 2 + v' dt / 2 <= d``, with ``d`` the gap plus the move of the vehicle
    ahead minus ``min_gap``; a held-back vehicle gets ``v' = max(d / dt - v / 2, 0)``.
    Kept from step to step, this leaves no collision behind a vehicle whose move is known.
    The vehicle ahead moves by its own next speed: the one just chosen for it (driven
    too), the one in ``known``, or else its present acceleration held. Holding back a
    vehicle shortens the move of the one behind it, so the passes repeat until nothing
    changes (a chain of n vehicles needs at most n passes; a ring as many).

    Returns:
        The guarded speeds and the number of vehicles held back.
    """
    index = {vid: i for i, vid in enumerate(obs.ids)}
    driven = [vid for vid in speeds if vid in index]
    rows = np.array([index[vid] for vid in driven], dtype=np.int64)
    v_next = np.array([speeds[vid] for vid in driven], dtype=np.float64)
    v, gap = np.asarray(obs.v, float)[rows], np.asarray(obs.gap, float)[rows]
    v_lead, a_lead = np.asarray(obs.v_lead, float)[rows], np.asarray(obs.a_lead, float)[rows]
    leaders = list(obs.leader) if obs.leader is not None else [None] * len(obs.ids)
    lead_ids = [leaders[r] for r in rows]
    pos = {vid: i for i, vid in enumerate(driven)}
    ahead = np.array([pos.get(lid, -1) for lid in lead_ids], dtype=np.int64)
    lead_next = np.maximum(v_lead + a_lead * dt, 0.0)  # unknown: its acceleration held
    for i, lid in enumerate(lead_ids):
        if lid in known:
            lead_next[i] = known[lid]
    free = np.ones(len(driven), dtype=bool)
    for _ in range(max_passes):
        if (ahead >= 0).any():
            lead_next = np.where(ahead >= 0, v_next[np.maximum(ahead, 0)], lead_next)
        allowed = gap + 0.5 * (v_lead + lead_next) * dt - min_gap
        # this step's ballistic move, plus the least the next one can move (braking to 0)
        over = 0.5 * v * dt + v_next * dt > allowed + 1e-12
        if not over.any():
            break
        v_next = np.where(over, np.maximum(allowed / dt - 0.5 * v, 0.0), v_next)
        free &= ~over
    out = dict(speeds)
    out.update({vid: float(s) for vid, s in zip(driven, v_next, strict=True)})
    return out, int((~free).sum())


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
