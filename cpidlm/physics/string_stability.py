"""Linear string stability of the IDM at a driver's parameters and an equilibrium speed.

For a car-following model ``dv/dt = f(s, dv, v)`` (net gap ``s``, relative speed
``dv = v_lead - v``, own speed ``v``), a platoon in equilibrium at speed ``v`` (gap
``s_e(v)``) damps a small disturbance on its way upstream, at every frequency, if and only if

    f_v^2 / 2 - f_dv f_v - f_s >= 0

with the partial derivatives at the equilibrium (Wilson and Ward, "Car-following models:
fifty years of linear stability analysis - a mathematical perspective", Transportation
Planning and Technology 34 (2011); the follower's transfer function has gain at most 1).
The partials here are those of the project's own IDM (:func:`cpidlm.physics.idm.idm_acceleration`,
its numerical smoothing included) by automatic differentiation, at the closed-form
equilibrium gap (:func:`cpidlm.physics.idm.equilibrium_gap`): ``f_s = da/ds``,
``f_dv = da/dv_lead`` and ``f_v = da/dv + da/dv_lead`` (own speed changed at fixed relative
speed).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from cpidlm.physics.idm import DEFAULT_SAFETY, IDMSafety, equilibrium_gap, idm_acceleration


@dataclass(frozen=True)
class StabilityPoint:
    """The IDM linearised at equilibria; every tensor of the broadcast shape S.

    Attributes:
        gap: equilibrium net gap, m.
        f_s: 1/s^2; f_dv, f_v: 1/s.
        margin: ``f_v^2 / 2 - f_dv f_v - f_s``, 1/s^2: >= 0 string stable, < 0 unstable.
    """

    gap: torch.Tensor
    f_s: torch.Tensor
    f_dv: torch.Tensor
    f_v: torch.Tensor
    margin: torch.Tensor

    @property
    def stable(self) -> torch.Tensor:
        """bool S: the equilibrium is string stable."""
        return self.margin >= 0


def idm_string_stability(
    params: torch.Tensor,
    v: torch.Tensor | float,
    delta: float = 4.0,
    safety: IDMSafety = DEFAULT_SAFETY,
) -> StabilityPoint:
    """The criterion of the module docstring.

    Args:
        params: IDM parameters ``(v0, T, a_max, b, s0)`` on the last axis, (..., 5).
        v: equilibrium speed(s), m/s, broadcastable against ``params[..., 0]``; below v0.
        delta: the IDM's acceleration exponent.
        safety: the IDM's numerical safety settings.

    Returns:
        :class:`StabilityPoint` (float64).
    """
    params = torch.as_tensor(params, dtype=torch.float64)
    speed = torch.as_tensor(v, dtype=torch.float64)
    speed, v0 = torch.broadcast_tensors(speed, params[..., 0])
    if bool((speed >= v0).any()) or bool((speed < 0).any()):
        raise ValueError("equilibrium speeds must lie in [0, v0) of every driver")
    p = params.expand(*speed.shape, 5)
    with torch.enable_grad():
        own = speed.clone().requires_grad_(True)
        lead = speed.clone().requires_grad_(True)
        gap = equilibrium_gap(speed, speed, p, delta).requires_grad_(True)
        accel = idm_acceleration(own, lead, gap, p, delta, safety)
        a_v, a_lead, a_s = torch.autograd.grad(accel.sum(), (own, lead, gap))
    f_v = a_v + a_lead
    margin = 0.5 * f_v**2 - a_lead * f_v - a_s
    return StabilityPoint(gap=gap.detach(), f_s=a_s, f_dv=a_lead, f_v=f_v, margin=margin)
