"""The Intelligent Driver Model (Treiber, Hennecke, Helbing 2000), batched and differentiable.

    a = a_max [1 - (v / v0)^delta - (s* / s)^2],
    s* = s0 + max(0, v T + v (v - v_lead) / (2 sqrt(a_max b))).

Numerical safety (DESIGN.md, Physics): the net gap ``s`` passes through a smooth floor so
``(s*/s)^2`` stays finite at zero or negative gaps, the ``max`` in ``s*`` is a softplus,
and the acceleration is bounded below by a smooth physical braking limit. Keeping speed
non-negative is the integrator's job (:func:`cpidlm.physics.rollout.euler_step`), shared
by every model.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import torch
import torch.nn.functional as F

PARAM_NAMES: tuple[str, ...] = ("v0", "T", "a_max", "b", "s0")
"""The five learned IDM parameters: desired speed (m/s), time headway (s), maximum
acceleration (m/s^2), comfortable deceleration (m/s^2), jam distance (m)."""

PARAM_UNITS: dict[str, str] = {"v0": "m/s", "T": "s", "a_max": "m/s^2", "b": "m/s^2", "s0": "m"}
"""SI unit of each parameter in :data:`PARAM_NAMES`."""


@dataclass(frozen=True)
class IDMBounds:
    """Box bounds of the IDM parameters, ``(low, high)`` in SI units (DESIGN.md defaults)."""

    v0: tuple[float, float] = (1.0, 40.0)
    T: tuple[float, float] = (0.1, 4.0)
    a_max: tuple[float, float] = (0.1, 5.0)
    b: tuple[float, float] = (0.1, 6.0)
    s0: tuple[float, float] = (0.1, 8.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            lo, hi = getattr(self, f.name)
            if not lo < hi:
                raise ValueError(f"IDM bound {f.name}: low {lo} must be below high {hi}")
            if lo <= 0:
                raise ValueError(f"IDM bound {f.name}: low {lo} must be positive")

    def low(self, **tensor_kw) -> torch.Tensor:
        """Lower bounds in ``PARAM_NAMES`` order, shape (5,)."""
        return torch.tensor([getattr(self, n)[0] for n in PARAM_NAMES], **tensor_kw)

    def high(self, **tensor_kw) -> torch.Tensor:
        """Upper bounds in ``PARAM_NAMES`` order, shape (5,)."""
        return torch.tensor([getattr(self, n)[1] for n in PARAM_NAMES], **tensor_kw)

    def to_params(self, raw: torch.Tensor) -> torch.Tensor:
        """Map unconstrained values (..., 5) into the box: ``lo + (hi - lo) sigmoid(raw)``."""
        lo = self.low(dtype=raw.dtype, device=raw.device)
        hi = self.high(dtype=raw.dtype, device=raw.device)
        return lo + (hi - lo) * torch.sigmoid(raw)

    def to_raw(self, params: torch.Tensor, eps: float = 1e-6) -> torch.Tensor:
        """Inverse of :meth:`to_params` (parameters strictly inside the box)."""
        lo = self.low(dtype=params.dtype, device=params.device)
        hi = self.high(dtype=params.dtype, device=params.device)
        u = ((params - lo) / (hi - lo)).clamp(eps, 1 - eps)
        return torch.log(u) - torch.log1p(-u)

    def low_numpy(self) -> np.ndarray:
        """Lower bounds as a float64 NumPy array (5,)."""
        return np.array([getattr(self, n)[0] for n in PARAM_NAMES], dtype=np.float64)

    def high_numpy(self) -> np.ndarray:
        """Upper bounds as a float64 NumPy array (5,)."""
        return np.array([getattr(self, n)[1] for n in PARAM_NAMES], dtype=np.float64)

    def contains(self, params: torch.Tensor) -> torch.Tensor:
        """Boolean mask (...,) of parameter vectors (..., 5) inside the closed box."""
        lo = self.low(dtype=params.dtype, device=params.device)
        hi = self.high(dtype=params.dtype, device=params.device)
        return ((params >= lo) & (params <= hi)).all(dim=-1)


def smooth_floor(x: torch.Tensor, floor: float, sharpness: float) -> torch.Tensor:
    """A smooth, increasing, everywhere-differentiable ``max(x, floor)``.

    Equals ``floor + softplus(sharpness (x - floor)) / sharpness``: close to ``x`` well above
    the floor and never below ``floor``.
    """
    return floor + F.softplus(x - floor, beta=sharpness)  # = softplus(k (x - floor)) / k


@dataclass(frozen=True)
class IDMSafety:
    """Numerical-safety settings of :func:`idm_acceleration`.

    Attributes:
        gap_floor: smallest effective net gap, m (the smooth floor's asymptote).
        gap_sharpness: 1/m; larger means the floor bends closer to ``max(gap, gap_floor)``.
        smax_sharpness: 1/m; sharpness of the softplus replacing ``max(0, .)`` in s*.
        min_accel: physical braking limit, m/s^2 (negative); about 1 g by default.
        accel_sharpness: s^2/m; sharpness of the smooth lower bound at ``min_accel``.
    """

    gap_floor: float = 0.1
    gap_sharpness: float = 20.0
    smax_sharpness: float = 20.0
    min_accel: float = -9.0
    accel_sharpness: float = 5.0


DEFAULT_SAFETY = IDMSafety()


def idm_acceleration(
    v: torch.Tensor,
    v_lead: torch.Tensor,
    gap: torch.Tensor,
    params: torch.Tensor,
    delta: float | torch.Tensor = 4.0,
    safety: IDMSafety = DEFAULT_SAFETY,
) -> torch.Tensor:
    """IDM acceleration, m/s^2.

    Args:
        v: own speed, m/s, any shape S.
        v_lead: speed of the vehicle ahead, m/s, broadcastable to S.
        gap: net gap to the vehicle ahead, m, broadcastable to S (may be <= 0).
        params: parameters ``(v0, T, a_max, b, s0)`` on the last axis, shape (..., 5)
            with ``...`` broadcastable to S.
        delta: acceleration exponent (4 by default, not learned).
        safety: numerical-safety settings.

    Returns:
        Acceleration of shape S (broadcast), finite for any finite input with positive
        parameters, bounded in ``[safety.min_accel, a_max]``.
    """
    v0, T, a_max, b, s0 = params.unbind(dim=-1)
    v_pos = v.clamp(min=0.0)  # a measured speed of -0.01 m/s must not make (v/v0)^delta complex
    s = smooth_floor(gap, safety.gap_floor, safety.gap_sharpness)
    dynamic = v_pos * T + v_pos * (v_pos - v_lead) / (2.0 * torch.sqrt(a_max * b))
    s_star = s0 + F.softplus(dynamic, beta=safety.smax_sharpness)
    # the tiny floor keeps d/d(delta) of 0**delta finite (0 * log 0 would be NaN); its effect
    # on the value is below 1e-20 m/s^2 for delta >= 4
    free_road = (v_pos / v0).clamp(min=_RATIO_FLOOR) ** delta
    interaction = (s_star / s) ** 2
    accel = a_max * (1.0 - free_road - interaction)
    return smooth_floor(accel, safety.min_accel, safety.accel_sharpness)


_RATIO_FLOOR = 1e-6


def equilibrium_gap(
    v: torch.Tensor, v_lead: torch.Tensor, params: torch.Tensor, delta: float = 4.0
) -> torch.Tensor:
    """Net gap (m) at which the (unsmoothed) IDM acceleration is zero for the given speeds.

    Solves ``1 - (v/v0)^delta - (s*/s)^2 = 0`` for ``s``: ``s = s* / sqrt(1 - (v/v0)^delta)``,
    with ``s* = s0 + max(0, v T + v (v - v_lead) / (2 sqrt(a_max b)))``. Defined for
    ``0 <= v < v0``; shapes broadcast as in :func:`idm_acceleration`.
    """
    v0, T, a_max, b, s0 = params.unbind(dim=-1)
    s_star = s0 + torch.clamp(v * T + v * (v - v_lead) / (2.0 * torch.sqrt(a_max * b)), min=0.0)
    return s_star / torch.sqrt(1.0 - (v / v0) ** delta)


def params_tensor(
    v0: float, T: float, a_max: float, b: float, s0: float, **tensor_kw
) -> torch.Tensor:
    """Parameter vector (5,) from named values, in ``PARAM_NAMES`` order."""
    return torch.tensor([v0, T, a_max, b, s0], **tensor_kw)
