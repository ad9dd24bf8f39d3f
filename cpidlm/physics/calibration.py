"""IDM calibration (the paper's IDM baseline): DIRECT global search, then SLSQP refinement.

The objective is the error of a *closed-loop* simulation: every follower of the data set
is driven by the IDM from its recorded initial state behind the recorded trajectory of
the vehicle ahead (``pairs``), or the whole platoon is rolled out behind its recorded
leader with follower ``i`` reading the *simulated* follower ``i - 1`` (``platoon``). One
parameter set is fitted to the whole set (:func:`calibrate_idm`) or one per driver
(:func:`calibrate_per_driver`). Each objective evaluation simulates every trajectory of
the set as one NumPy batch (float64, no autograd: the optimisers need values only).

The batch is made by :mod:`cpidlm.physics.calibration_data`; the objectives (``speed``,
``gap``, ``mixed``), the simulation errors, the unit box both optimisers work in and the
result record are :mod:`cpidlm.physics.calibration_problem`'s. SLSQP minimises the mean
squared error (smooth, unlike its square root at a perfect fit).

The command line that writes a parameter file is :mod:`cpidlm.calibrate` (``python -m
cpidlm.calibrate``, or ``python -m cpidlm.physics.calibration``, the same command)::

    python -m cpidlm.calibrate split=train out=outputs/calibration/idm_ngsim_train.json
    python -m cpidlm.calibrate data=ngsim_i80_pairs split=all per_driver=true \
        out=outputs/calibration/idm_per_driver.json     # batched over drivers

Per-driver calibration of many drivers is faster batched
(:mod:`cpidlm.physics.batch_calibration`); :func:`calibrate_per_driver` is the sequential
reference.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from scipy import optimize

from cpidlm.data.errors import DataError
from cpidlm.physics.calibration_data import CalibrationData
from cpidlm.physics.calibration_problem import (
    REPORTED_ERROR,
    CalibrationResult,
    Objective,
    UnitBox,
    check_calibration_settings,
    named_bounds,
    named_parameters,
    simulation_errors,
    smooth_objective,
)
from cpidlm.physics.idm import DEFAULT_SAFETY, PARAM_NAMES, PARAM_UNITS, IDMBounds, IDMSafety


def _evaluation_bar(direct_maxfun: int, enabled: bool):
    """A tqdm bar over objective evaluations (DIRECT's budget as the first total), shown on
    a terminal only; None when disabled."""
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=direct_maxfun,
        desc="IDM calibration (DIRECT)",
        unit="eval",
        disable=None,
        leave=False,
        mininterval=1.0,
    )


class _SimulationLoss:
    """The optimisers' objective at a unit-box point (n_free,): the smooth objective of one
    closed-loop simulation of the whole batch, 1e12 where it is not finite. Counts its
    evaluations (``n_evaluations``) and advances the progress bar ``bar`` (or None)."""

    def __init__(
        self,
        data: CalibrationData,
        objective: str,
        box: UnitBox,
        delta: float,
        safety: IDMSafety,
        bar: Any,
    ) -> None:
        self.data, self.objective, self.box = data, objective, box
        self.delta, self.safety, self.bar = delta, safety, bar
        self.n_evaluations = 0

    def __call__(self, u: np.ndarray) -> float:
        self.n_evaluations += 1
        errors = simulation_errors(self.box.to_params(u), self.data, self.delta, self.safety)
        value = smooth_objective(errors, self.objective)
        if self.bar is not None:
            self.bar.update(1)
        return value if np.isfinite(value) else 1e12


def _direct_then_slsqp(
    loss: Callable[[np.ndarray], float],
    n_free: int,
    direct_maxfun: int,
    slsqp_maxiter: int,
    bar: Any,
) -> tuple[np.ndarray, np.ndarray]:
    """DIRECT over the unit box, then SLSQP from DIRECT's best point.

    Returns:
        ``(u_direct, u_best)``: DIRECT's best point and the better of it and SLSQP's end
        point, unit box, each (n_free,).
    """
    direct = optimize.direct(
        loss, [(0.0, 1.0)] * n_free, maxfun=direct_maxfun, locally_biased=True, eps=1e-4
    )
    u_direct = np.asarray(direct.x)
    if bar is not None:
        bar.set_description("IDM calibration (SLSQP)")
    refined = optimize.minimize(
        loss,
        u_direct,
        method="SLSQP",
        bounds=[(0.0, 1.0)] * n_free,
        options={"maxiter": slsqp_maxiter, "ftol": 1e-14},
    )
    if bar is not None:
        bar.close()
    u_best = refined.x if refined.fun <= direct.fun else u_direct
    return u_direct, u_best


def calibrate_idm(
    data: CalibrationData,
    objective: Objective = "speed",
    bounds: IDMBounds | None = None,
    delta: float = 4.0,
    safety: IDMSafety = DEFAULT_SAFETY,
    fixed: dict[str, float] | None = None,
    direct_maxfun: int = 1500,
    slsqp_maxiter: int = 200,
    driver: str | None = None,
    progress: bool = False,
) -> CalibrationResult:
    """Fit one IDM parameter set to every trajectory of ``data``: DIRECT, then SLSQP.

    Args:
        data: trajectories from :func:`prepare_calibration_data`.
        objective: ``speed`` (default, paper), ``gap`` or ``mixed``; see the module doc.
        bounds: search box (default: :func:`cpidlm.physics.idm` bounds).
        delta: IDM exponent (not calibrated).
        safety: IDM numerical-safety settings (as used by every model).
        fixed: parameters to hold at given values, e.g. ``{"b": 1.67}``.
        direct_maxfun: evaluation budget of the DIRECT stage.
        slsqp_maxiter: iteration cap of the SLSQP refinement.
        driver: id recorded in the result (per-driver calibration).
        progress: a tqdm bar over the objective evaluations (on a terminal), for the
            calibrations that take minutes (one global IDM on a whole training split).

    Returns:
        :class:`CalibrationResult`.
    """
    fixed = check_calibration_settings(objective, fixed)
    bounds = bounds or IDMBounds()
    box = UnitBox(bounds, fixed)
    if not box.free.any():
        raise ValueError("every parameter is fixed: nothing to calibrate")
    start = time.perf_counter()
    bar = _evaluation_bar(direct_maxfun, progress)
    loss = _SimulationLoss(data, objective, box, delta, safety, bar)
    u_direct, u_best = _direct_then_slsqp(loss, box.n_free, direct_maxfun, slsqp_maxiter, bar)
    best, at_direct = box.to_params(u_best), box.to_params(u_direct)
    errors = simulation_errors(best, data, delta, safety)
    direct_errors = simulation_errors(at_direct, data, delta, safety)
    key = REPORTED_ERROR[objective]
    return CalibrationResult(
        params=named_parameters(best),
        units=dict(PARAM_UNITS),
        objective=objective,
        objective_value=errors[key],
        rmse_speed=errors["rmse_speed"],
        rmse_gap=errors["rmse_gap"],
        direct_params=named_parameters(at_direct),
        direct_objective_value=direct_errors[key],
        n_evaluations=loss.n_evaluations,
        elapsed_s=time.perf_counter() - start,
        delta=float(delta),
        fixed=fixed,
        bounds=named_bounds(bounds),
        data=dict(data.description, n_samples=data.n_samples),
        driver=driver,
    )


def calibrate_per_driver(
    data: CalibrationData, min_samples: int = 50, progress: bool = False, **kwargs: Any
) -> dict[str, CalibrationResult]:
    """One parameter set per follower id, fitted on all of that driver's pair units.

    Only ``pairs`` data qualifies (in ``platoon`` mode a unit mixes several drivers).

    Args:
        data: ``pairs``-mode :class:`CalibrationData`.
        min_samples: drivers with fewer valid samples are skipped (too little to fit).
        progress: a tqdm bar over the drivers (on a terminal).
        **kwargs: passed to :func:`calibrate_idm` (objective, bounds, budgets, ...).

    Returns:
        ``{driver_id: CalibrationResult}``.
    """
    if data.follower_x.shape[1] != 1:
        raise ValueError("per-driver calibration needs pairs data (mode='pairs')")
    rows_by_driver: dict[str, list[int]] = {}
    for row, ids in enumerate(data.follower_ids):
        rows_by_driver.setdefault(ids[0], []).append(row)
    from tqdm import tqdm

    results = {}
    drivers = tqdm(rows_by_driver.items(), total=len(rows_by_driver), desc="IDM per driver",
                   unit="driver", disable=None if progress else True, leave=False)  # fmt: skip
    for driver, rows in drivers:
        sub = data.select(rows, note=f"driver {driver}")
        if sub.n_samples < min_samples:
            continue
        results[driver] = calibrate_idm(sub, driver=driver, **kwargs)
    return results


def save_parameter_file(
    results: CalibrationResult | dict[str, CalibrationResult],
    path: str | Path,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write calibrated parameters as JSON (names, units, objective, data description).

    One result is written as ``{"kind": "idm_parameters", "global": {...}}``; a dict of
    per-driver results as ``{"kind": "idm_parameters", "drivers": {id: {...}}}``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload: dict[str, Any] = {"kind": "idm_parameters", "parameter_names": list(PARAM_NAMES)}
    if isinstance(results, CalibrationResult):
        payload["global"] = results.to_dict()
    else:
        payload["drivers"] = {k: r.to_dict() for k, r in results.items()}
    if extra:
        payload.update(extra)
    path.write_text(json.dumps(payload, indent=2, default=float) + "\n")
    return path


def load_parameter_file(path: str | Path) -> dict[str, Any]:
    """Read a file written by :func:`save_parameter_file` (plain dicts)."""
    path = Path(path)
    try:
        payload = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise DataError(path, f"cannot read IDM parameter file ({err})") from err
    if payload.get("kind") != "idm_parameters":
        raise DataError(path, "not an IDM parameter file (missing kind: idm_parameters)")
    return payload


if __name__ == "__main__":  # the command reads the application config: cpidlm.calibrate
    from cpidlm.calibrate import main

    sys.exit(main())
