"""The test manoeuvre of the source paper: drivers, rear-wheel steer, disturbance, noise.

The vehicle accelerates to a steady speed, then turns right. The longitudinal driver is
proportional on the speed error (drive torque, clipped), the lateral driver proportional
on the yaw-rate error (front steer angle, clipped) behind a yaw-rate reference that ramps
up at the start of the turn. The rear-wheel steer (RWS) law is the steady-state
zero-sideslip ratio of the linear bicycle model (after Sharp's formulation the paper
cites), driven by the *estimated* forward speed:

    delta_r = K(vx) delta_f,   K = (-b + M a vx^2 / (C_r L)) / (a + M b vx^2 / (C_f L)).

The plant disturbance scales the front traction force the body receives by
``traction_factor`` on stated intervals (x 0.9 then x 1.1 between 15 and 20 s: climbing
and descending a gradient). Noise is stationary, or time-varying with its variance
multiplied by ``1 + A sin(2 pi t / P)`` (mean 1, so the average variance is the stated one).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import torch

from cpidlm.data.errors import DataError
from cpidlm.vehicle.params import TyreParams, VehicleParams


@dataclass(frozen=True)
class Manoeuvre:
    """Accelerate to ``target_speed``, then a right-hand turn (SI units, SAE signs).

    Attributes:
        duration: s.
        initial_speed: forward speed at t = 0, m/s (wheels rolling freely).
        target_speed: steady speed of the speed driver, m/s.
        speed_gain: proportional gain of the speed driver, N m per m/s.
        torque_min, torque_max: drive-torque limits, N m.
        turn_start: time the yaw-rate reference starts to rise, s.
        turn_ramp: time it takes to reach ``turn_yaw_rate``, s.
        turn_yaw_rate: yaw-rate reference of the turn, rad/s (positive: right turn).
        yaw_gain: proportional gain of the lateral driver, rad of steer per rad/s.
        steer_limit: largest front steer angle, rad.
        disturbance: ``(start, end, traction factor)`` intervals, s, s, -.
    """

    duration: float = 25.0
    initial_speed: float = 10.0
    target_speed: float = 25.0
    speed_gain: float = 200.0
    torque_min: float = -200.0
    torque_max: float = 467.0
    turn_start: float = 10.0
    turn_ramp: float = 1.0
    turn_yaw_rate: float = 0.2
    yaw_gain: float = 0.5
    steer_limit: float = 0.3
    disturbance: tuple[tuple[float, float, float], ...] = field(
        default=((15.0, 17.5, 0.9), (17.5, 20.0, 1.1))
    )

    @classmethod
    def from_config(cls, node: Mapping[str, Any]) -> Manoeuvre:
        known = {f.name for f in fields(cls)}
        unknown = set(node) - known
        if unknown:
            raise DataError(
                "manoeuvre", f"unknown manoeuvre key(s) {sorted(unknown)}; known: {sorted(known)}"
            )
        kwargs = {k: float(v) for k, v in node.items() if k != "disturbance"}
        if "disturbance" in node:
            kwargs["disturbance"] = tuple(
                tuple(float(a) for a in row) for row in node["disturbance"]
            )
            if any(len(row) != 3 for row in kwargs["disturbance"]):
                raise DataError(
                    "manoeuvre", "manoeuvre.disturbance rows must be [start_s, end_s, factor]"
                )
        return cls(**kwargs)

    def yaw_reference(self, t: float) -> float:
        """Yaw-rate reference at time ``t``, rad/s."""
        frac = min(max((t - self.turn_start) / self.turn_ramp, 0.0), 1.0)
        return self.turn_yaw_rate * frac

    def traction_factor(self, t: float) -> float:
        """Factor on the front traction force at time ``t`` (1 outside the intervals)."""
        for start, end, factor in self.disturbance:
            if start <= t < end:
                return factor
        return 1.0

    def torque(self, vx: torch.Tensor) -> torch.Tensor:
        """Speed driver: drive torque, N m, from the forward speed (N,)."""
        return (self.speed_gain * (self.target_speed - vx)).clamp(self.torque_min, self.torque_max)

    def front_steer(self, yaw_rate: torch.Tensor, t: float) -> torch.Tensor:
        """Lateral driver: front steer angle, rad, from the yaw rate (N,) at time ``t``."""
        steer = self.yaw_gain * (self.yaw_reference(t) - yaw_rate)
        return steer.clamp(-self.steer_limit, self.steer_limit)


def rear_steer_gain(vx: torch.Tensor, veh: VehicleParams, tyre: TyreParams) -> torch.Tensor:
    """Zero-sideslip rear/front steer ratio ``K(vx)`` of the linear bicycle model (N,)."""
    length = veh.wheelbase
    v2 = vx * vx
    num = -veh.b + veh.mass * veh.a * v2 / (tyre.cy_r * length)
    den = veh.a + veh.mass * veh.b * v2 / (tyre.cy_f * length)
    return num / den


@dataclass(frozen=True)
class NoiseProfile:
    """Variance multiplier of the noise over time.

    Attributes:
        amplitude: ``A`` of ``1 + A sin(2 pi t / P)``, in [0, 1); 0 is stationary.
        period: ``P``, s.
    """

    amplitude: float = 0.5
    period: float = 5.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.amplitude < 1.0 or not self.period > 0:
            raise DataError(
                "noise.time_varying",
                f"noise profile needs 0 <= amplitude < 1 and period > 0, got "
                f"amplitude={self.amplitude}, period={self.period}",
            )

    def scale(self, t: float, stationary: torch.Tensor) -> torch.Tensor:
        """Variance multiplier at time ``t`` per vehicle: 1 where ``stationary`` (N,)."""
        varying = 1.0 + self.amplitude * math.sin(2.0 * math.pi * t / self.period)
        return torch.where(stationary, 1.0, varying).to(torch.float64)


def as_floats(values: Sequence[float] | Mapping[str, float], names: Sequence[str], what: str):
    """A named config entry as a float64 tensor in ``names`` order (a mapping must name
    every entry; a list must have one value per name)."""
    if isinstance(values, Mapping):
        missing = set(names) - set(values)
        extra = set(values) - set(names)
        if missing or extra:
            raise DataError(
                what,
                f"must give exactly {list(names)}; missing {sorted(missing)}, "
                f"unknown {sorted(extra)}",
            )
        values = [values[n] for n in names]
    values = [float(v) for v in values]
    if len(values) != len(names):
        raise DataError(what, f"needs {len(names)} values ({list(names)}), got {len(values)}")
    return torch.tensor(values, dtype=torch.float64)
