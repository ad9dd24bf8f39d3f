"""Closed-loop rollout of a platoon: the one integrator every model predicts through.

The platoon leader's future is the boundary (true, or predicted by a leader model). At
every future step all followers advance together: follower ``i`` reads the *predicted*
state of vehicle ``i - 1`` at the current step (a pair is a platoon of two). What
produces each follower's acceleration is a callback, so the IDM, a neural network or a
gated fusion of both share the same integration and the same safety rules.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from cpidlm.data.features import follower_features
from cpidlm.physics.idm import DEFAULT_SAFETY, IDMSafety, idm_acceleration


def euler_step(
    x: torch.Tensor, v: torch.Tensor, a: torch.Tensor, dt: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Advance one step: explicit Euler on speed, ballistic position update.

    The acceleration is first raised to ``-v / dt`` where needed, so the speed never turns
    negative (a vehicle brakes to a stop, it does not reverse).

    Args:
        x, v, a: position (m), speed (m/s) and commanded acceleration (m/s^2), same shape.
        dt: step, s.

    Returns:
        ``(x_next, v_next, a_applied)``, each of the input shape.
    """
    a_applied = torch.maximum(a, -v.clamp(min=0.0) / dt)
    v_next = (v + a_applied * dt).clamp(min=0.0)
    x_next = x + v * dt + 0.5 * a_applied * dt * dt
    return x_next, v_next, a_applied


@dataclass
class PlatoonState:
    """State of all vehicles at one time step.

    Attributes:
        x, v, a: position (m), speed (m/s), acceleration (m/s^2), shape (B, n); index 0 is
            the platoon leader.
        length: vehicle lengths, m, shape (B, n).
    """

    x: torch.Tensor
    v: torch.Tensor
    a: torch.Tensor
    length: torch.Tensor

    def features(self) -> torch.Tensor:
        """Car-following variables of the followers, shape (B, n - 1, 5)."""
        return follower_features(self.x, self.v, self.a, self.length, vehicle_axis=-1)


AccelerationFn = Callable[[int, PlatoonState], torch.Tensor]
"""``accel_fn(step, state) -> (B, n - 1)`` accelerations (m/s^2) of the followers at future
step ``step`` (0-based) given the current state of the whole platoon."""


@dataclass
class Trajectory:
    """Predicted trajectories of the whole platoon over the future steps.

    Attributes:
        x, v: position (m) and speed (m/s) at steps t+1..t+F, shape (B, n, F); row 0 is the
            leader boundary.
        a: acceleration applied over each step [t+k, t+k+1], shape (B, n, F).
        length: vehicle lengths, m, shape (B, n).
    """

    x: torch.Tensor
    v: torch.Tensor
    a: torch.Tensor
    length: torch.Tensor

    @property
    def gap(self) -> torch.Tensor:
        """Net gaps of the followers, m, shape (B, n - 1, F)."""
        return self.x[:, :-1] - self.x[:, 1:] - self.length[:, :-1, None]


def rollout(
    accel_fn: AccelerationFn,
    initial: PlatoonState,
    leader_x: torch.Tensor,
    leader_v: torch.Tensor,
    leader_a: torch.Tensor,
    dt: float,
) -> Trajectory:
    """Roll a platoon forward closed-loop for F steps.

    Args:
        accel_fn: follower accelerations from the current state, see :data:`AccelerationFn`.
        initial: state of every vehicle at the last history step t, tensors (B, n).
        leader_x, leader_v, leader_a: the leader's boundary trajectory at t+1..t+F, (B, F).
        dt: step, s.

    Returns:
        :class:`Trajectory` of shape (B, n, F).
    """
    n_future = leader_x.shape[-1]
    state = initial
    xs, vs, as_ = [], [], []
    for step in range(n_future):
        accel = accel_fn(step, state)
        x_f, v_f, a_f = euler_step(state.x[:, 1:], state.v[:, 1:], accel, dt)
        x = torch.cat([leader_x[:, step : step + 1], x_f], dim=1)
        v = torch.cat([leader_v[:, step : step + 1], v_f], dim=1)
        a_applied = torch.cat([leader_a[:, step : step + 1], a_f], dim=1)
        xs.append(x)
        vs.append(v)
        as_.append(a_applied)
        state = PlatoonState(x=x, v=v, a=a_applied, length=initial.length)
    return Trajectory(
        x=torch.stack(xs, dim=-1),
        v=torch.stack(vs, dim=-1),
        a=torch.stack(as_, dim=-1),
        length=initial.length,
    )


def idm_accel_fn(
    params: torch.Tensor, delta: float = 4.0, safety: IDMSafety = DEFAULT_SAFETY
) -> AccelerationFn:
    """An :data:`AccelerationFn` driving every follower with the IDM.

    Args:
        params: IDM parameters, either constant, shape (5,) / (B, 5) / (B, n - 1, 5), or
            time-varying with one set per future step, shape (B, n - 1, F, 5).
    """

    def accel(step: int, state: PlatoonState) -> torch.Tensor:
        p = params[:, :, step] if params.ndim == 4 else params
        if p.ndim == 2:  # (B, 5): the same parameters for every follower
            p = p[:, None]
        feats = state.features()
        return idm_acceleration(
            v=feats[..., 1], v_lead=feats[..., 0], gap=feats[..., 3], params=p, delta=delta,
            safety=safety,
        )

    return accel
