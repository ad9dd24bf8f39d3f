"""PrARX, the probability-weighted ARX driver-vehicle model (Wilhelem et al. 2017).

    y_k = sum_i P_i(phi_k) theta_i^T phi_k,   P_i = softmax_i(eta^T phi_k),  eta_s = 0   (eq. 1-2)

``phi_k = [r_k; 1]`` is the ARX regressor of :mod:`cpidlm.drivers.arx` (the same code as
the per-driver ARX models): with the paper's structure, the input-delayed vector
``r_k = i_{k - tau}``, ``i = (acceleration, range, range rate, (v + 1) / range)``
(eq. 3-4), tau = 0.3 s.

Two-stage identification (section III-C):

1. *Modes by classification.* Samples are labelled by the acceleration they predict
   (Table II: deceleration below -0.35 m/s^2, low band -0.45..0.45, acceleration above
   0.35; the 0.1 m/s^2 overlaps belong to both neighbours), and the partition ``eta`` is
   fitted by L2-regularised multinomial logistic regression on ``phi`` (L-BFGS).
2. *Mode dynamics.* ``theta_i`` by least squares, either on each mode's samples
   (``cluster``, one ARX fit per mode) or jointly on the mixed output with ``eta`` fixed
   (``joint``): that objective is the paper's steepest-descent cost, and with ``eta`` fixed
   it is linear in theta, so its exact minimiser replaces the gradient iterations.

Closed-loop simulation (the model driving a follower) lives in
:class:`cpidlm.models.prarx.PrARXPredictor`, through the shared rollout.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize

from cpidlm.data.errors import DataError
from cpidlm.drivers.arx import ARXModel, ARXStructure, build_regressors, least_squares

PAPER_MODE_BOUNDS: tuple[tuple[float, float], ...] = (
    (-np.inf, -0.35),
    (-0.45, 0.45),
    (0.35, np.inf),
)
"""Table II of Wilhelem et al.: acceleration intervals (m/s^2) of the three modes."""

THETA_METHODS = ("cluster", "joint")


def softmax_probabilities(phi: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Mode probabilities (N, s) of regressors phi (N, n) for partition eta (s, n)."""
    logits = phi @ eta.T
    logits -= logits.max(axis=1, keepdims=True)
    e = np.exp(logits)
    return e / e.sum(axis=1, keepdims=True)


def mode_labels(target: np.ndarray, bounds: Sequence[tuple[float, float]]) -> np.ndarray:
    """Membership (N, s) of every sample in every mode's acceleration interval (closed)."""
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    return (target[:, None] >= lo) & (target[:, None] <= hi)


def multinomial_logistic(
    phi: np.ndarray, member: np.ndarray, l2: float = 1e-3, bias: bool = True
) -> tuple[np.ndarray, dict[str, Any]]:
    """L2-regularised multinomial logistic regression with the last class as reference.

    A sample in several classes (an overlap) counts once, its weight split between them.

    Args:
        phi: regressors (N, n); member: class membership (N, s) booleans.
        l2: penalty on the non-intercept coefficients (of standardised regressors).
        bias: the last column of phi is the constant 1 (not standardised, not penalised).

    Returns:
        ``(eta, info)`` with eta (s, n), ``eta[-1] = 0``, acting on raw (unscaled) phi.
    """
    n_samples, n = phi.shape
    s = member.shape[1]
    counts = member.sum(axis=1)
    if (counts == 0).any():
        raise DataError("PrARX", "the mode intervals leave some accelerations in no mode")
    y = member / counts[:, None]  # target distribution per sample
    mean = phi.mean(axis=0)
    std = phi.std(axis=0)
    if bias:
        mean[-1], std[-1] = 0.0, 1.0
    else:
        mean[:] = 0.0  # without an intercept a centring could not be folded back into eta
    std[std < 1e-12] = 1.0
    z = (phi - mean) / std
    if bias:
        z[:, -1] = 1.0
    penalty = np.ones(n)
    if bias:
        penalty[-1] = 0.0

    def loss(w: np.ndarray) -> tuple[float, np.ndarray]:
        eta = np.vstack([w.reshape(s - 1, n), np.zeros((1, n))])
        p = softmax_probabilities(z, eta)
        nll = -np.sum(y * np.log(np.clip(p, 1e-300, None))) / n_samples
        grad = ((p - y).T @ z / n_samples)[: s - 1] + l2 * eta[: s - 1] * penalty
        return nll + 0.5 * l2 * np.sum(penalty * eta[: s - 1] ** 2), grad.ravel()

    res = optimize.minimize(loss, np.zeros((s - 1) * n), jac=True, method="L-BFGS-B")
    eta_z = np.vstack([res.x.reshape(s - 1, n), np.zeros((1, n))])
    # fold the standardisation into eta: eta_z . (phi - mean) / std = eta . phi
    eta = eta_z / std
    if bias:
        eta[:, -1] = eta_z[:, -1] - (eta_z[:, :-1] * mean[:-1] / std[:-1]).sum(axis=1)
    accuracy = float(
        member[np.arange(n_samples), softmax_probabilities(phi, eta).argmax(axis=1)].mean()
    )
    return eta, {"nll": float(res.fun), "converged": bool(res.success), "accuracy": accuracy}


@dataclass
class PrARXModel:
    """An identified PrARX model.

    Attributes:
        structure: the regressor (shared with ARX).
        theta: ARX parameters of each mode, (s, n_regressors).
        eta: softmax partition, (s, n_regressors), ``eta[-1] = 0``.
        info: identification record (samples per mode, fit errors, ...).
    """

    structure: ARXStructure
    theta: np.ndarray
    eta: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def n_modes(self) -> int:
        return int(self.theta.shape[0])

    def probabilities(self, phi: np.ndarray) -> np.ndarray:
        """Mode probabilities (N, s)."""
        return softmax_probabilities(phi, self.eta)

    def predict(self, phi: np.ndarray) -> np.ndarray:
        """PrARX output (N,) for regressors (N, n) (eq. 1)."""
        return np.sum(self.probabilities(phi) * (phi @ self.theta.T), axis=1)

    @classmethod
    def from_arx(cls, arx: ARXModel) -> PrARXModel:
        """A single-mode PrARX, i.e. the ARX model itself."""
        return cls(
            arx.structure, arx.theta[None].copy(), np.zeros((1, len(arx.theta))), dict(arx.info)
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "structure": self.structure.to_dict(),
            "regressors": list(self.structure.regressor_names),
            "theta": self.theta.tolist(),
            "eta": self.eta.tolist(),
            "info": self.info,
        }


def identify_prarx(
    series: Sequence[tuple[np.ndarray, np.ndarray]],
    structure: ARXStructure,
    mode_bounds: Sequence[tuple[float, float]] = PAPER_MODE_BOUNDS,
    theta_method: str = "cluster",
    ridge: float = 1e-4,
    logistic_l2: float = 1e-3,
    min_mode_samples: int | None = None,
) -> PrARXModel:
    """Identify a PrARX model from ``(acceleration, inputs)`` series (two-stage, see module).

    Args:
        series: ``(y (T,), u (T, n_inputs))`` per driver/segment, e.g. from
            :func:`cpidlm.drivers.arx.driver_series`.
        structure: the regressor (paper: ``ARXStructure(p=1, q=0, delay=3, inputs=("gap",
            "dv", "inv_headway"))``).
        mode_bounds: acceleration interval (m/s^2) of each mode.
        theta_method: ``cluster`` or ``joint``.
        ridge: ridge penalty of the least-squares fits.
        logistic_l2: penalty of the logistic regression.
        min_mode_samples: fewest samples a mode needs (default 5 x the regressor size).

    Raises:
        DataError: when a mode has too few samples to be identified.
    """
    if theta_method not in THETA_METHODS:
        raise ValueError(f"theta_method must be one of {THETA_METHODS}, got {theta_method!r}")
    if not series:
        raise DataError("PrARX", "no series to identify from")
    rows = [build_regressors(y, u, structure) for y, u in series]
    phi = np.concatenate([r[0] for r in rows])
    target = np.concatenate([r[1] for r in rows])
    member = mode_labels(target, mode_bounds)
    n_per_mode = member.sum(axis=0)
    need = min_mode_samples or 5 * structure.n_regressors
    for i, count in enumerate(n_per_mode):
        if count < need:
            raise DataError(
                "PrARX",
                f"mode {i + 1} (acceleration in {mode_bounds[i]}) has {int(count)} samples, "
                f"fewer than {need}: widen the mode bounds or use fewer modes",
            )
    if len(mode_bounds) == 1:
        eta, logit = np.zeros((1, structure.n_regressors)), {"accuracy": 1.0}
    else:
        eta, logit = multinomial_logistic(phi, member, l2=logistic_l2, bias=structure.bias)
    if theta_method == "cluster" or len(mode_bounds) == 1:
        theta = np.stack(
            [
                least_squares(
                    phi[member[:, i]], target[member[:, i]], ridge=ridge, bias=structure.bias
                )
                for i in range(len(mode_bounds))
            ]
        )
    else:
        prob = softmax_probabilities(phi, eta)
        mixed = (prob[:, :, None] * phi[:, None, :]).reshape(len(target), -1)
        theta = least_squares(mixed, target, ridge=ridge, bias=False).reshape(len(mode_bounds), -1)
    model = PrARXModel(structure, theta, eta)
    fit = model.predict(phi)
    model.info = {
        "n_samples": int(len(target)),
        "n_series": len(series),
        "samples_per_mode": [int(c) for c in n_per_mode],
        "mode_bounds": [[float(lo), float(hi)] for lo, hi in mode_bounds],
        "theta_method": theta_method,
        "ridge": ridge,
        "logistic_l2": logistic_l2,
        "logistic_accuracy": logit.get("accuracy"),
        "one_step_rmse": float(np.sqrt(np.mean((fit - target) ** 2))),
    }
    return model
