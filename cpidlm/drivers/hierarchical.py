"""Hierarchical per-driver models for short recordings: a pooled prior, and every driver's
own fit shrunk towards it by as much as its data leaves undecided.

A driver identified on 30-90 s of car following has little to say about the parts of its
behaviour the recording never exercised; a model of many drivers has. Both models here
weigh the two by the driver's sample count ``n`` against a prior worth ``n0`` samples:

- **IDM**: each parameter, in logarithms (all are positive), the weighted mean
  ``w log theta_own + (1 - w) log theta_prior``, ``w = n / (n + n0)``; the prior is the
  median of the training drivers' own calibrations (:func:`idm_prior`);
- **PrARX**: each mode's least squares with the penalty ``n0 |theta - theta_prior|^2``
  (regressors scaled to unit RMS; :func:`cpidlm.drivers.prarx.identify_prarx`), the prior
  the PrARX of the whole training split, then refined as the driver's own model is.

``n0`` is chosen on the validation drivers, by the speed RMSE of their held-out rests
driven closed loop (:func:`choose_prior_samples`): 0 is the driver's own model, a large
``n0`` the pooled one, so the choice says how much personalisation the data supports.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from cpidlm.data.platoon import Platoon


def shrink_idm(
    own: np.ndarray, prior: np.ndarray, n_samples: int, prior_samples: float
) -> np.ndarray:
    """IDM parameters (5,) of one driver shrunk towards the prior (module docstring).

    Args:
        own, prior: (5,) positive parameters in ``PARAM_NAMES`` order, SI units.
        n_samples: the driver's identification samples.
        prior_samples: ``n0``, the prior's weight in samples (0: ``own``).
    """
    if prior_samples < 0 or n_samples < 0:
        raise ValueError(f"sample counts must be >= 0, got {n_samples} and {prior_samples}")
    own, prior = np.asarray(own, float), np.asarray(prior, float)
    if (own <= 0).any() or (prior <= 0).any():
        raise ValueError("IDM parameters must be positive to be shrunk in logarithms")
    w = n_samples / (n_samples + prior_samples) if n_samples + prior_samples > 0 else 1.0
    return np.exp(w * np.log(own) + (1.0 - w) * np.log(prior))


def idm_prior(fitted: Mapping[str, object]) -> np.ndarray:
    """The median over drivers of each calibrated IDM parameter, (5,); ``fitted``: platoon id
    -> :class:`~cpidlm.physics.calibration_problem.CalibrationResult`."""
    if not fitted:
        raise ValueError("an IDM prior needs at least one calibrated driver")
    return np.median(np.stack([res.vector() for res in fitted.values()]), axis=0)


def rest_speed_rmse(
    profiles: Mapping[str, np.ndarray], pairs: Sequence[Platoon], cuts: Mapping[str, int]
) -> float:
    """Follower speed RMSE (m/s) over the simulated rests ``cut..`` of every pair with a
    profile, pooled over samples."""
    err = np.concatenate([profiles[p.platoon_id][cuts[p.platoon_id]:] - p.v[1, cuts[p.platoon_id]:]
                          for p in pairs if p.platoon_id in profiles])  # fmt: skip
    return float(np.sqrt(np.mean(err**2)))


@dataclass(frozen=True)
class ShrinkageChoice:
    """The prior strength chosen on validation drivers.

    Attributes:
        model: which model (``idm`` or ``prarx``).
        grid: the ``n0`` values tried, samples.
        val_speed_rmse: the validation drivers' held-out speed RMSE at each, m/s.
        chosen: the ``n0`` with the lowest (the smallest of ties).
    """

    model: str
    grid: tuple[float, ...]
    val_speed_rmse: tuple[float, ...]
    chosen: float

    def table(self) -> pd.DataFrame:
        """One row per ``n0``: the validation RMSE and whether it was chosen."""
        return pd.DataFrame(
            {
                "model": self.model,
                "prior_samples": list(self.grid),
                "val_speed_rmse_m/s": list(self.val_speed_rmse),
                "chosen": [g == self.chosen for g in self.grid],
            }
        )


def choose_prior_samples(
    model: str, grid: Sequence[float], val_error: Callable[[float], float]
) -> ShrinkageChoice:
    """The ``n0`` of ``grid`` with the lowest ``val_error(n0)`` (a held-out validation
    error; non-finite counts as worst).

    Raises:
        ValueError: for an empty grid or a negative value.
    """
    values = tuple(float(g) for g in grid)
    if not values or min(values) < 0:
        raise ValueError(f"hierarchical prior_samples grid must be non-empty and >= 0: {grid}")
    errors = tuple(float(val_error(g)) for g in values)
    finite = [e if np.isfinite(e) else np.inf for e in errors]
    return ShrinkageChoice(model, values, errors, values[int(np.argmin(finite))])
