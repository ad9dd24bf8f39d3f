"""Extended Kalman filter with box constraints for online IDM parameter estimation.

Monteil et al. (2015, docs/references.md), section III, batched over many drivers' filters:

- parameter model, a random walk (eq. 7): ``theta_k = theta_{k-1} + q_k``,
  ``q_k ~ N(0, Q dt_k)`` (the drift variance grows with the time between observations,
  so fixed and variable observation intervals share one setting);
- observation, the follower's measured speed (eq. 8): ``y_k = g(theta, X_{k-1}, ...) + r_k``
  with ``X = (v, gap, v_lead)`` measured. Two observation functions:

  * ``observation="rollout"`` (default): ``g`` is the follower's speed at the end of the
    interval *predicted* from its measured state at the start, integrating the IDM over
    the interval's 0.1 s sub-steps with the shared integrator
    (:func:`cpidlm.physics.rollout.rollout`, :func:`idm_accel_fn`) behind the leader's
    path over the interval: its recorded sub-step samples (``leader_path="recorded"``,
    the default of :func:`run_ekf`), or a linear interpolation of its two measured end
    speeds (``"interpolated"``, all that an observation pair alone gives). With the
    recorded path ``g`` is *exactly* the model that generates the synthetic followers.
  * ``observation="trapezoid"``: paper eq. 10, ``g = v_{k-1} + (f(X_{k-1}) + f(X_k)) / 2
    dt_k`` with ``f`` the IDM acceleration at the measured states; it differs from the
    Euler-integrated follower by O(dt_k^2), a bias of several percent on ``a_max``/``b``.
- Jacobian ``H = dg/dtheta`` by autograd through the same IDM (and, for the rollout, through
  every sub-step of the integrator), exact rather than a one-step approximation;
- optional strong-tracking fading (Zhou & Frank 1996; ``EKFConfig.fading_memory``): the
  predicted covariance is multiplied by ``lambda_k = max(1, (C_k - beta R_k) / (H P H^T))``,
  ``C_k`` an exponentially weighted mean of the squared innovations, capped so no
  parameter's variance exceeds its prior when inflated. A filter that collapsed its
  covariance around a wrong estimate early on (common from a random start) sees
  innovations far larger than it predicts and is re-opened, instead of crawling back at
  the random-walk rate;
- update (eq. 13-16) in Joseph form, then the unconstrained estimate ``theta~`` is
  projected onto the box ``[d-, d+]`` by the quadratic program
  ``min (theta - theta~)^T W (theta - theta~)``. ``W = P^{-1}`` (``projection="mahalanobis"``,
  default) is the maximum-likelihood projection of Simon & Chia (2002), which the paper's
  argument (maximise the Gaussian conditional density) leads to; ``W = P`` as printed in
  the paper's equation is ``projection="paper"``. See :func:`project_onto_box`.

Everything is a torch tensor with a leading filter axis N (one filter per driver), float64
by default. Use :class:`ConstrainedIDMEKF` online (one observation at a time) or
:func:`run_ekf` offline over recorded trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import torch

from cpidlm.estimation import kalman
from cpidlm.physics.idm import IDMBounds, IDMSafety, idm_acceleration
from cpidlm.physics.rollout import PlatoonState, idm_accel_fn, rollout

Projection = Literal["mahalanobis", "paper"]
Observation = Literal["rollout", "trapezoid"]
LeaderPath = Literal["interpolated", "recorded"]
Coordinates = Literal["natural", "inverse_v0", "inverse_v0_log"]
COORDINATE_SETS: dict[str, tuple[str, ...]] = {
    "natural": ("identity",) * 5,
    "inverse_v0": ("inverse_power", "identity", "identity", "identity", "identity"),
    "inverse_v0_log": ("inverse_power", "log", "log", "log", "log"),
}
"""Per-parameter coordinate of the filter state for each ``EKFConfig.coordinates``."""

FILTER_SAFETY = IDMSafety(min_accel=-1000.0, accel_sharpness=1.0)
"""IDM safety settings inside the filter: gap and s* smoothing as everywhere, braking
floor far out (see :class:`EKFConfig`)."""


def project_onto_box(
    theta_tilde: torch.Tensor,
    weight: torch.Tensor,
    low: torch.Tensor,
    high: torch.Tensor,
    max_iter: int = 12,
    polish_sweeps: int = 2,
) -> torch.Tensor:
    """Batched exact ``min (theta - c)^T W (theta - c)`` subject to ``low <= theta <= high``.

    A primal-dual active-set method: guess which coordinates sit on a bound, solve the
    equality-constrained problem for the rest (one batched linear solve), and move
    coordinates in or out of the active set by the sign of their KKT multiplier until the
    set repeats. Filters already inside the box are returned unchanged. A few sweeps of
    exact coordinate descent (convergent for any SPD ``W``) finish filters whose active set
    did not settle; the result always lies inside the box.

    Args:
        theta_tilde: unconstrained points ``c``, (N, d).
        weight: symmetric positive-definite ``W``, (N, d, d).
        low, high: bounds, (d,) or (N, d).
        max_iter: active-set iterations.
        polish_sweeps: coordinate-descent sweeps afterwards.

    Returns:
        The projected points, (N, d).
    """
    low = torch.broadcast_to(low, theta_tilde.shape)
    high = torch.broadcast_to(high, theta_tilde.shape)
    outside = ((theta_tilde < low) | (theta_tilde > high)).any(dim=-1)
    if not bool(outside.any()):
        return theta_tilde
    c, w = theta_tilde[outside], weight[outside]
    lo, hi = low[outside], high[outside]
    n, d = c.shape
    eye = torch.eye(d, dtype=c.dtype, device=c.device).expand(n, d, d)
    at_low, at_high = c < lo, c > hi
    theta = c.clamp(lo, hi)
    for _ in range(max_iter):
        active = at_low | at_high
        # rows of active coordinates become theta_i = bound_i; free rows keep W (theta - c) = 0
        matrix = torch.where(active[:, :, None], eye, w)
        bound = torch.where(at_low, lo, hi)
        rhs = torch.where(active, bound - c, torch.zeros_like(c))
        theta = c + torch.linalg.solve(matrix, rhs)
        grad = (w @ (theta - c)[..., None])[..., 0]
        new_low = (~active & (theta < lo)) | (at_low & (grad >= 0))
        new_high = (~active & (theta > hi)) | (at_high & (grad <= 0))
        settled = bool(((new_low == at_low) & (new_high == at_high)).all())
        at_low, at_high = new_low, new_high
        if settled:
            break
    theta = theta.clamp(lo, hi)
    diag = torch.diagonal(w, dim1=-2, dim2=-1)
    for _ in range(polish_sweeps):
        for i in range(d):
            # exact minimiser along coordinate i, the others held, then clipped to the box
            off = (w[:, i] * (theta - c)).sum(-1) - diag[:, i] * (theta[:, i] - c[:, i])
            theta[:, i] = (c[:, i] - off / diag[:, i]).clamp(lo[:, i], hi[:, i])
    out = theta_tilde.clone()
    out[outside] = theta
    return out


@dataclass(frozen=True)
class EKFConfig:
    """Settings of :class:`ConstrainedIDMEKF`.

    Attributes:
        bounds: the physical box of the parameters (default: :mod:`cpidlm.physics.idm`'s).
        observation_std: std of the speed observation noise ``r_k``, m/s (the synthetic
            followers are noise-free; with the exact rollout observation this is a small
            regularising floor).
        model_error_std: added to ``observation_std`` times ``dt_k^2`` (m/s per s^2): the
            error of an approximate observation function (trapezoid, interpolated leader)
            grows with the square of the observation interval; 0 for the exact rollout.
        process_std: std of the random-walk drift of each parameter per sqrt(second), as a
            fraction of the parameter's range (scalar or 5 values); 0 for a fixed driver.
        initial_std: std of the initial estimate as a fraction of the range (scalar or 5
            values); the default 1/sqrt(12) is the std of a uniform prior over the box.
        coordinates: parameterisation of the filter state, see :class:`ConstrainedIDMEKF`;
            ``natural`` is the paper's, ``inverse_v0`` (default) converges markedly more
            often on congested data (measured in ``benchmarks/ekf_convergence.py``).
        projection: weight of the projection QP, ``mahalanobis`` (W = P^-1) or ``paper``
            (W = P), see the module doc.
        iterations: Gauss-Newton iterations of the measurement update (1 = the EKF of the
            paper, more = iterated EKF, relinearising ``g`` at the updated estimate).
        observation: ``rollout`` (default) or ``trapezoid`` (paper eq. 10), see the module doc.
        leader_path: leader over the interval for the rollout observation in
            :func:`run_ekf`: ``recorded`` sub-step samples (default) or ``interpolated``
            from the two end speeds. :meth:`ConstrainedIDMEKF.update` uses the path it is
            given (``lead_path``) and interpolates otherwise.
        substep: integration step of the rollout observation, s (the simulation step).
        fading_memory: weight ``rho`` of the past in the innovation power
            ``C_k = (rho C_{k-1} + nu_k^2) / (1 + rho)`` of the strong-tracking fading
            factor; ``None`` disables fading (the plain EKF of the paper).
        fading_threshold: ``beta``, the multiple of ``R_k`` the innovation power must exceed
            before the covariance is inflated.
        fading_max: largest inflation of the predicted covariance in one update.
        standstill_speed: observations where the speed at either end of the interval is
            below this (m/s) are skipped (see :meth:`ConstrainedIDMEKF.update`).
        delta: IDM exponent (fixed).
        safety: IDM numerical-safety settings of the observation function. The default
            moves the braking floor far out (-1000 m/s^2): the floor is a simulation
            safeguard, and inside the filter it would flatten ``g`` (zero Jacobian) for a
            poor initial guess such as ``v0`` far below the current speed, freezing it.
        dtype: floating type of the filter state.
    """

    bounds: IDMBounds = field(default_factory=IDMBounds)
    observation_std: float = 0.003
    model_error_std: float = 0.0
    process_std: float | tuple[float, ...] = 3e-4
    initial_std: float | tuple[float, ...] = 1.0 / np.sqrt(12.0)
    projection: Projection = "mahalanobis"
    standstill_speed: float = 0.1
    iterations: int = 1
    coordinates: Coordinates = "inverse_v0"
    observation: Observation = "rollout"
    leader_path: LeaderPath = "recorded"
    substep: float = 0.1
    fading_memory: float | None = 10.0
    fading_threshold: float = 1.0
    fading_max: float = 10.0
    delta: float = 4.0
    safety: IDMSafety = field(default_factory=lambda: FILTER_SAFETY)
    dtype: torch.dtype = torch.float64

    def __post_init__(self) -> None:
        if self.projection not in ("mahalanobis", "paper"):
            raise ValueError(
                f"projection must be 'mahalanobis' or 'paper', got {self.projection!r}"
            )
        if not self.observation_std > 0:
            raise ValueError(f"observation_std must be positive (m/s), got {self.observation_std}")
        if self.observation not in ("rollout", "trapezoid"):
            raise ValueError(
                f"observation must be 'rollout' or 'trapezoid', got {self.observation!r}"
            )
        if self.leader_path not in ("recorded", "interpolated"):
            raise ValueError(
                f"leader_path must be 'recorded' or 'interpolated', got {self.leader_path!r}"
            )
        if not self.substep > 0:
            raise ValueError(f"substep must be positive (s), got {self.substep}")
        if self.fading_memory is not None and not (
            self.fading_memory >= 0 and self.fading_max >= 1
        ):
            raise ValueError("fading_memory must be >= 0 and fading_max >= 1")


@dataclass
class EKFStep:
    """Diagnostics of one update, each with a leading filter axis N.

    Attributes:
        innovation: ``y_k - g(theta_pred)``, m/s, (N,).
        innovation_var: ``S_k``, (m/s)^2, (N,).
        projected: True where the unconstrained estimate left the box, (N,).
    """

    innovation: torch.Tensor
    innovation_var: torch.Tensor
    projected: torch.Tensor


class ConstrainedIDMEKF:
    """A batch of N constrained EKFs on the IDM parameters ``(v0, T, a_max, b, s0)``.

    The filter state ``z`` is the parameter vector in the coordinates chosen by
    ``config.coordinates``: ``natural`` (``z = theta``, the paper) or ``inverse_v0``
    (``z_0 = (v_ref / v0)^delta``, the other four unchanged). The IDM's free-road term is
    *linear* in ``(v_ref / v0)^delta``, whereas in ``v0`` its sensitivity vanishes as
    ``v0^-(delta+1)``: an EKF in ``v0`` that has visited a low ``v0`` (where the data is
    informative) keeps a collapsed variance and creeps back up very slowly, dragging
    ``T`` and ``a_max`` with it. Both maps are monotone per coordinate, so the box stays a
    box and the projection QP is unchanged; covariances are carried between coordinates
    by the (diagonal) Jacobian of the map, and the random walk of eq. 7 keeps its
    variance in natural units.

    Args:
        theta0: initial estimates, (N, 5) inside the bounds (SI units).
        config: filter settings.
        cov0: initial covariance in natural units (N, 5, 5); default from
            ``config.initial_std``.
    """

    V_REF = 10.0
    """Reference speed of the ``inverse_v0`` coordinate, m/s (a typical congested speed,
    so the coordinate is O(1) where the data lives)."""

    def __init__(
        self,
        theta0: torch.Tensor | np.ndarray,
        config: EKFConfig | None = None,
        cov0: torch.Tensor | None = None,
    ) -> None:
        self.config = config or EKFConfig()
        dtype = self.config.dtype
        theta0 = torch.as_tensor(theta0, dtype=dtype)
        if theta0.ndim != 2 or theta0.shape[-1] != 5:
            raise ValueError(f"theta0 must have shape (N, 5), got {tuple(theta0.shape)}")
        low = self.config.bounds.low(dtype=dtype)
        high = self.config.bounds.high(dtype=dtype)
        if not bool(self.config.bounds.contains(theta0).all()):
            raise ValueError("theta0 has values outside the bounds; start the filter in the box")
        span = high - low
        self._process_var = (torch.as_tensor(self.config.process_std, dtype=dtype) * span) ** 2
        self._process_var = torch.broadcast_to(self._process_var, (5,))
        n = theta0.shape[0]
        if cov0 is None:
            init_var = (torch.as_tensor(self.config.initial_std, dtype=dtype) * span) ** 2
            cov0 = torch.diag_embed(torch.broadcast_to(init_var, (n, 5)).clone())
        self._coords = COORDINATE_SETS[self.config.coordinates]
        z_a, z_b = self._to_z(low[None]), self._to_z(high[None])
        self.z_low, self.z_high = torch.minimum(z_a, z_b)[0], torch.maximum(z_a, z_b)[0]
        self.z = self._to_z(theta0)
        jac = self._dz_dtheta(self.z)
        self.z_cov = jac[:, :, None] * torch.as_tensor(cov0, dtype=dtype) * jac[:, None, :]
        self.n_updates = 0
        self._init_var = torch.diagonal(torch.as_tensor(cov0, dtype=dtype), dim1=-2, dim2=-1)
        self._innov_power: torch.Tensor | None = None
        self.last_fading = torch.ones(n, dtype=dtype)

    # -- coordinates ------------------------------------------------------------------
    def _to_z(self, theta: torch.Tensor) -> torch.Tensor:
        parts = []
        for i, kind in enumerate(self._coords):
            t = theta[..., i]
            if kind == "log":
                t = torch.log(t)
            elif kind == "inverse_power":
                t = (self.V_REF / t) ** self.config.delta
            parts.append(t)
        return torch.stack(parts, dim=-1)

    def _to_theta(self, z: torch.Tensor) -> torch.Tensor:
        parts = []
        for i, kind in enumerate(self._coords):
            t = z[..., i]
            if kind == "log":
                t = torch.exp(t)
            elif kind == "inverse_power":
                t = self.V_REF * t ** (-1.0 / self.config.delta)
            parts.append(t)
        return torch.stack(parts, dim=-1)

    def _dz_dtheta(self, z: torch.Tensor) -> torch.Tensor:
        """Diagonal of the Jacobian of the coordinate map at ``z``, (N, 5)."""
        theta = self._to_theta(z)
        parts = []
        for i, kind in enumerate(self._coords):
            if kind == "log":
                parts.append(1.0 / theta[..., i])
            elif kind == "inverse_power":
                parts.append(-self.config.delta * z[..., i] / theta[..., i])
            else:
                parts.append(torch.ones_like(z[..., i]))
        return torch.stack(parts, dim=-1)

    @property
    def theta(self) -> torch.Tensor:
        """Current estimates in natural units, (N, 5)."""
        return self._to_theta(self.z)

    @property
    def cov(self) -> torch.Tensor:
        """Covariance of the estimates in natural units (first order), (N, 5, 5)."""
        inv = 1.0 / self._dz_dtheta(self.z)
        return inv[:, :, None] * self.z_cov * inv[:, None, :]

    @property
    def std(self) -> torch.Tensor:
        """Posterior standard deviations of the parameters in natural units, (N, 5)."""
        return torch.diagonal(self.cov, dim1=-2, dim2=-1).clamp(min=0).sqrt()

    def predicted_speed(
        self,
        theta: torch.Tensor,
        v_prev: torch.Tensor,
        v_lead_prev: torch.Tensor,
        gap_prev: torch.Tensor,
        v: torch.Tensor,
        v_lead: torch.Tensor,
        gap: torch.Tensor,
        dt: torch.Tensor,
    ) -> torch.Tensor:
        """Trapezoidal observation function ``g`` (paper eq. 10), m/s, (N,); theta (N, 5)."""
        cfg = self.config
        f_prev = idm_acceleration(v_prev, v_lead_prev, gap_prev, theta, cfg.delta, cfg.safety)
        f_now = idm_acceleration(v, v_lead, gap, theta, cfg.delta, cfg.safety)
        return v_prev + 0.5 * (f_prev + f_now) * dt

    def leader_path(
        self,
        v_lead_prev: torch.Tensor,
        v_lead: torch.Tensor,
        n_sub: torch.Tensor,
        n_steps: int,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Leader speed and displacement at the sub-steps ``1..n_steps`` of an interval.

        Built from the two measured end speeds only: speed linear in time over each filter's
        ``n_sub`` sub-steps (held after the end), displacement its trapezoidal integral.

        Returns:
            ``(speed, displacement)``, m/s and m from the leader's position at the start of
            the interval, each (N, n_steps).
        """
        j = torch.arange(1, n_steps + 1, dtype=v_lead.dtype)
        frac = (j[None] / n_sub[:, None]).clamp(max=1.0)
        speed = v_lead_prev[:, None] + (v_lead - v_lead_prev)[:, None] * frac
        return speed, displacement_of(v_lead_prev, speed, self.config.substep)

    def rollout_speed(
        self,
        theta: torch.Tensor,
        v_prev: torch.Tensor,
        v_lead_prev: torch.Tensor,
        gap_prev: torch.Tensor,
        lead_speed: torch.Tensor,
        lead_disp: torch.Tensor,
        n_sub: torch.Tensor,
    ) -> torch.Tensor:
        """Rollout observation function ``g``: the follower's speed at the end of the interval.

        The follower starts from its measured speed and gap at the start of the interval and
        is driven by :func:`cpidlm.physics.rollout.rollout` with the IDM (the integrator and
        IDM every model uses) for ``n_sub`` sub-steps of ``config.substep`` behind the
        leader's path over the interval (see :meth:`leader_path`).

        Args:
            theta: parameters, (N, 5).
            v_prev, v_lead_prev, gap_prev: measured state at the start, (N,).
            lead_speed, lead_disp: leader speed (m/s) and displacement since the start (m)
                at sub-steps ``1..F``, (N, F), F >= max ``n_sub``.
            n_sub: sub-steps of each filter's interval, integer (N,), 1 <= n_sub <= F.

        Returns:
            Predicted speed after ``n_sub`` sub-steps, m/s, (N,).
        """
        cfg = self.config
        zeros = torch.zeros_like(v_prev)
        # the leader's rear bumper sits at gap_prev ahead of the follower's front (length 0)
        state = PlatoonState(
            x=torch.stack([gap_prev, zeros], dim=1),
            v=torch.stack([v_lead_prev, v_prev], dim=1),
            a=torch.zeros(v_prev.shape[0], 2, dtype=v_prev.dtype),
            length=torch.zeros(v_prev.shape[0], 2, dtype=v_prev.dtype),
        )
        traj = rollout(
            idm_accel_fn(theta, cfg.delta, cfg.safety),
            state,
            gap_prev[:, None] + lead_disp,
            lead_speed,
            torch.zeros_like(lead_speed),
            cfg.substep,
        )
        # later sub-steps do not influence the speed at step n_sub (causality), so filters
        # with shorter intervals simply read their own step
        return traj.v[:, 1].gather(1, (n_sub - 1)[:, None])[:, 0]

    def _fade(
        self,
        cov: torch.Tensor,
        innovation: torch.Tensor,
        jac: torch.Tensor,
        r_var: torch.Tensor,
        moving: torch.Tensor,
    ) -> torch.Tensor:
        """Strong-tracking fading factor: inflate the predicted covariance when the recent
        innovations are larger than the filter predicts (an overconfident filter)."""
        cfg = self.config
        rho = cfg.fading_memory
        nu2 = innovation**2
        if self._innov_power is None:
            self._innov_power = nu2.clone()
        else:
            upd = (rho * self._innov_power + nu2) / (1.0 + rho)
            self._innov_power = torch.where(moving, upd, self._innov_power)
        hph = (jac * (cov @ jac[..., None])[..., 0]).sum(-1)
        lam = (self._innov_power - cfg.fading_threshold * r_var) / hph.clamp(min=1e-300)
        lam = lam.clamp(min=1.0, max=cfg.fading_max)
        # never inflate beyond the initial (prior) variance of any parameter
        nat_var = torch.diagonal(cov, dim1=-2, dim2=-1) / self._dz_dtheta(self.z) ** 2
        room = (self._init_var / nat_var.clamp(min=1e-300)).min(-1).values.clamp(min=1.0)
        lam = torch.where(moving, torch.minimum(lam, room), torch.ones_like(lam))
        self.last_fading = lam
        return cov * lam[:, None, None]

    def _observe(self, z: torch.Tensor, g_fn) -> tuple[torch.Tensor, torch.Tensor]:
        """``g`` at filter state ``z`` and its Jacobian ``dg/dz`` by autograd, (N,), (N, 5)."""
        with torch.enable_grad():
            return kalman.batched_jacobian(lambda zz: g_fn(self._to_theta(zz)), z)

    def update(
        self,
        v_prev: torch.Tensor,
        v_lead_prev: torch.Tensor,
        gap_prev: torch.Tensor,
        v: torch.Tensor,
        v_lead: torch.Tensor,
        gap: torch.Tensor,
        dt: torch.Tensor | float,
        lead_path: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> EKFStep:
        """Assimilate one speed observation per filter.

        Args:
            v_prev, v_lead_prev, gap_prev: measured own speed (m/s), leader speed (m/s)
                and net gap (m) at the previous observation, (N,).
            v, v_lead, gap: the same at this observation, (N,); ``v`` is also the
                observation ``y_k``.
            dt: time since the previous observation, s, scalar or (N,) (0.1-1 s); with the
                rollout observation a whole number of ``config.substep``.
            lead_path: for ``config.leader_path="recorded"``, the leader's recorded speed
                (m/s) and displacement since the previous observation (m) at every sub-step
                of the interval, each (N, F) with F >= the longest interval's sub-steps.

        Returns:
            :class:`EKFStep` diagnostics; the estimates are in :attr:`theta` and :attr:`cov`.
        """
        cfg = self.config
        dtype = cfg.dtype
        inputs = [torch.as_tensor(t, dtype=dtype) for t in (v_prev, v_lead_prev, gap_prev, v)]
        inputs += [torch.as_tensor(t, dtype=dtype) for t in (v_lead, gap)]
        dt_t = torch.broadcast_to(torch.as_tensor(dt, dtype=dtype), inputs[0].shape)
        if cfg.observation == "rollout":
            n_sub = torch.round(dt_t / cfg.substep).to(torch.long).clamp(min=1)
            if lead_path is None:
                lead_path = self.leader_path(inputs[1], inputs[4], n_sub, int(n_sub.max()))
            lead_speed, lead_disp = (torch.as_tensor(t, dtype=dtype) for t in lead_path)

            def g_fn(theta: torch.Tensor) -> torch.Tensor:
                return self.rollout_speed(
                    theta, inputs[0], inputs[1], inputs[2], lead_speed, lead_disp, n_sub
                )
        else:

            def g_fn(theta: torch.Tensor) -> torch.Tensor:
                return self.predicted_speed(theta, *inputs, dt_t)

        # prediction (eq. 11-12): random walk with its variance in natural units
        dz = self._dz_dtheta(self.z)
        cov = self.z_cov + torch.diag_embed(dz**2 * self._process_var * dt_t[:, None])
        # near standstill the integrator's no-reversing floor, not the IDM, sets the speed:
        # such observations carry no information on the parameters and are skipped
        moving = torch.minimum(inputs[0], inputs[3]) > cfg.standstill_speed
        # the trapezoidal g has an O(dt^2) model error, so long intervals get a larger R
        r_std = cfg.observation_std + cfg.model_error_std * dt_t**2
        r_var = r_std**2
        z_pred = self.z
        z_lin = z_pred
        g0, jac0 = self._observe(z_pred, g_fn)
        jac0 = jac0 * moving[:, None]
        innovation = torch.where(moving, inputs[3] - g0, torch.zeros_like(g0))
        if cfg.fading_memory is not None:
            cov = self._fade(cov, innovation, jac0, r_var, moving)
        for it in range(max(1, cfg.iterations)):
            # iterated EKF (Gauss-Newton on the update): relinearise g at the latest iterate
            # (kept inside the box so every parameter stays valid while iterating)
            if it:
                z_lin = torch.minimum(torch.maximum(z_lin, self.z_low), self.z_high)
                g, jac = self._observe(z_lin, g_fn)
                jac = jac * moving[:, None]
            else:
                g, jac = g0, jac0
            k, s = kalman.gain(cov, jac[:, None, :], r_var[:, None, None])
            gain, s = k[..., 0], s[:, 0, 0]
            residual = inputs[3] - g - (jac * (z_pred - z_lin)).sum(-1)
            residual = torch.where(moving, residual, torch.zeros_like(g))
            z_lin = z_pred + gain * residual[:, None]
        z_tilde = z_lin
        # covariance update (eq. 16) in Joseph form keeps P symmetric positive definite
        cov = kalman.joseph_update(cov, k, jac[:, None, :], r_var[:, None, None])
        outside = ((z_tilde < self.z_low) | (z_tilde > self.z_high)).any(-1)
        if bool(outside.any()):
            weight = torch.linalg.inv(cov) if cfg.projection == "mahalanobis" else cov
            z_tilde = project_onto_box(z_tilde, weight, self.z_low, self.z_high)
        self.z = z_tilde
        self.z_cov = cov
        self.n_updates += 1
        return EKFStep(innovation=innovation, innovation_var=s, projected=outside)


def displacement_of(speed0: torch.Tensor, speed: torch.Tensor, step: float) -> torch.Tensor:
    """Trapezoidal displacement (m) at samples ``1..F`` of speeds ``speed`` (N, F) after
    ``speed0`` (N,), sampled every ``step`` s, (N, F)."""
    full = torch.cat([speed0[:, None], speed], dim=1)
    return torch.cumsum(0.5 * (full[:, 1:] + full[:, :-1]) * step, dim=1)


@dataclass
class EKFHistory:
    """Estimates over a run of :func:`run_ekf`.

    Attributes:
        theta: estimate after each observation, (N, K + 1, 5); index 0 is the initial guess.
        std: posterior std after each observation, (N, K + 1, 5).
        innovation: innovations, m/s, (N, K).
        time: time of each observation, s, (N, K + 1).
        projected: where the projection was active, (N, K).
    """

    theta: np.ndarray
    std: np.ndarray
    innovation: np.ndarray
    time: np.ndarray
    projected: np.ndarray


def observation_indices(
    n_steps: int,
    n_filters: int,
    interval: float | tuple[float, float] = 0.5,
    dt: float = 0.1,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Sample indices of the observations of each filter, (n_filters, K + 1).

    Args:
        n_steps: samples in each recorded trajectory.
        n_filters: number of filters N.
        interval: fixed observation interval (s), or ``(min, max)`` for intervals drawn
            uniformly on the ``dt`` grid in that range (the paper's variable steps).
        dt: sampling step of the trajectories, s.
        rng: generator for variable intervals.

    Returns:
        Integer indices, all filters having the same number K + 1 of observations (the
        largest that fits every filter), starting at sample 0.
    """
    if isinstance(interval, (int, float)):
        step = int(round(interval / dt))
        if step < 1:
            raise ValueError(f"interval {interval} s is shorter than the sampling step {dt} s")
        idx = np.arange(0, n_steps, step)
        return np.broadcast_to(idx, (n_filters, idx.size)).copy()
    lo, hi = (int(round(b / dt)) for b in interval)
    if not 1 <= lo <= hi:
        raise ValueError(f"interval range {interval} s must satisfy {dt} <= min <= max")
    rng = rng or np.random.default_rng(0)
    max_obs = n_steps // lo + 1
    steps = rng.integers(lo, hi + 1, size=(n_filters, max_obs))
    idx = np.concatenate([np.zeros((n_filters, 1), dtype=int), np.cumsum(steps, axis=1)], axis=1)
    n_fit = int((idx < n_steps).sum(axis=1).min())
    return idx[:, :n_fit]


def run_ekf(
    v: np.ndarray,
    v_lead: np.ndarray,
    gap: np.ndarray,
    obs_index: np.ndarray,
    theta0: np.ndarray,
    config: EKFConfig | None = None,
    dt: float = 0.1,
) -> EKFHistory:
    """Run N filters offline over recorded follower trajectories.

    Args:
        v, v_lead, gap: follower speed (m/s), leader speed (m/s) and net gap (m) sampled
            every ``dt``, (N, T).
        obs_index: sample index of each observation, (N, K + 1) (see
            :func:`observation_indices`); observation 0 only sets the starting state.
        theta0: initial estimates, (N, 5).
        config: filter settings.
        dt: sampling step, s.

    Returns:
        :class:`EKFHistory`.
    """
    v, v_lead, gap = (np.atleast_2d(np.asarray(a, dtype=np.float64)) for a in (v, v_lead, gap))
    obs_index = np.atleast_2d(obs_index)
    ekf = ConstrainedIDMEKF(np.atleast_2d(theta0), config)
    dtype = ekf.config.dtype
    rows = np.arange(v.shape[0])[:, None]
    vo = torch.as_tensor(v[rows, obs_index], dtype=dtype)
    vlo = torch.as_tensor(v_lead[rows, obs_index], dtype=dtype)
    go = torch.as_tensor(gap[rows, obs_index], dtype=dtype)
    times = obs_index * dt
    intervals = torch.as_tensor(np.diff(times, axis=1), dtype=dtype)
    n_obs = obs_index.shape[1]
    recorded = ekf.config.observation == "rollout" and ekf.config.leader_path == "recorded"
    if recorded:
        ratio = ekf.config.substep / dt
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"substep {ekf.config.substep} s is not a multiple of dt {dt} s")
        stride = int(round(ratio))
        n_path = int(np.diff(obs_index, axis=1).max()) // stride
        lead_all = torch.as_tensor(v_lead, dtype=dtype)
        offsets = torch.arange(1, n_path + 1) * stride
    thetas, stds = [ekf.theta.clone()], [ekf.std.clone()]
    innovations, projected = [], []
    with torch.no_grad():
        for k in range(1, n_obs):
            lead_path = None
            if recorded:
                # the leader's own samples over the interval (clipped at the record's end)
                cols = (torch.as_tensor(obs_index[:, k - 1])[:, None] + offsets).clamp(
                    max=lead_all.shape[1] - 1
                )
                speed = lead_all.gather(1, cols)
                lead_path = (speed, displacement_of(vlo[:, k - 1], speed, ekf.config.substep))
            info = ekf.update(
                vo[:, k - 1],
                vlo[:, k - 1],
                go[:, k - 1],
                vo[:, k],
                vlo[:, k],
                go[:, k],
                intervals[:, k - 1],
                lead_path,
            )
            thetas.append(ekf.theta.clone())
            stds.append(ekf.std.clone())
            innovations.append(info.innovation)
            projected.append(info.projected)
    return EKFHistory(
        theta=torch.stack(thetas, 1).numpy(),
        std=torch.stack(stds, 1).numpy(),
        innovation=torch.stack(innovations, 1).numpy(),
        time=times,
        projected=torch.stack(projected, 1).numpy(),
    )
