"""Per-driver models of the personalised-energy study (:mod:`cpidlm.drivers.personal`):
each pair's first part identifies the driver's own PrARX or calibrates its IDM, which then
drives the rest; and the hierarchical versions of both (:mod:`cpidlm.drivers.hierarchical`),
their prior strength chosen on the validation drivers' held-out rests.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.drivers.hierarchical import (
    ShrinkageChoice,
    choose_prior_samples,
    idm_prior,
    rest_speed_rmse,
    shrink_idm,
)
from cpidlm.drivers.pairs import build_prarx, calibrate_pairs, drive

log = logging.getLogger(__name__)


def personal_prarx(
    pairs: Sequence[Platoon],
    cuts: Mapping[str, int],
    model_cfg: Mapping[str, Any],
    history: int,
    horizon: int,
    prior: Any = None,
    prior_samples: float = 0.0,
    label: str = "prarx_personal",
) -> tuple[dict[str, np.ndarray], pd.DataFrame]:
    """PrARX identified on each pair's first part, driving its rest; ``(profiles by pair,
    identification table)``. A pair whose first part cannot identify every mode is left
    out (its reason in the table). ``prior`` (a :class:`~cpidlm.drivers.prarx.PrARXModel`)
    and ``prior_samples``: shrink each driver's model towards it."""
    profiles, rows = {}, {}
    for i, p in enumerate(pairs):
        log.info("%s: pair %d of %d (%s)", label, i + 1, len(pairs), p.platoon_id)
        cut = cuts[p.platoon_id]
        model = build_prarx(model_cfg, p.dt)
        try:
            ident = model.identify([p.slice_time(0, cut)], prior, prior_samples)
        except DataError as err:
            rows[p.platoon_id] = {"identified": False, "reason": err.problem}
            continue
        rows[p.platoon_id] = {
            "identified": True,
            **{k: ident.info[k] for k in ("n_samples_before_decimation", "n_samples",
                                           "decimation_max_factor", "one_step_rmse")},
            "samples_per_mode": "/".join(str(c) for c in ident.info["samples_per_mode"]),
        }  # fmt: skip
        profiles[p.platoon_id] = drive(model, p, cut, history, horizon, label)
    return profiles, pd.DataFrame.from_dict(rows, orient="index")


def personal_idm(
    pairs: Sequence[Platoon],
    cuts: Mapping[str, int],
    idm_cfg: Mapping[str, Any],
    history: int,
    horizon: int,
) -> tuple[dict[str, np.ndarray], pd.DataFrame, dict[str, Any]]:
    """The IDM calibrated on each pair's first part (all pairs in one batched search),
    driving its rest; ``(profiles by pair, parameter table, calibration results by
    pair)``."""
    from cpidlm.physics.idm import PARAM_NAMES
    from cpidlm.simulation.predictors import ConstantIDM

    fitted = calibrate_pairs(pairs, cuts, idm_cfg)
    profiles, rows = {}, {}
    for p in pairs:
        res = fitted[p.platoon_id]
        model = ConstantIDM(res.vector(), dt=p.dt, name="idm_personal")
        profiles[p.platoon_id] = drive(model, p, cuts[p.platoon_id], history, horizon,
                                        "idm_personal")  # fmt: skip
        rows[p.platoon_id] = {**res.params, "fit_rmse_speed": res.rmse_speed}
    table = pd.DataFrame.from_dict(rows, orient="index")
    return profiles, table[[*PARAM_NAMES, "fit_rmse_speed"]], fitted


def idm_profiles(
    pairs: Sequence[Platoon],
    cuts: Mapping[str, int],
    params: Mapping[str, np.ndarray],
    history: int,
    horizon: int,
    label: str,
) -> dict[str, np.ndarray]:
    """Each pair's rest driven by the IDM of its own parameters (5,): profiles by pair."""
    from cpidlm.simulation.predictors import ConstantIDM

    return {p.platoon_id: drive(ConstantIDM(params[p.platoon_id], dt=p.dt, name=label), p,
                                cuts[p.platoon_id], history, horizon, label)
            for p in pairs}  # fmt: skip


def hierarchical_idm(
    pairs: Sequence[Platoon],
    cuts: Mapping[str, int],
    fitted: Mapping[str, Any],
    val: tuple[Sequence[Platoon], Mapping[str, int]],
    train: Sequence[Platoon],
    idm_cfg: Mapping[str, Any],
    grid: Sequence[float],
    history: int,
    horizon: int,
) -> tuple[dict[str, np.ndarray], ShrinkageChoice]:
    """``idm_hierarchical``: each driver's IDM (``fitted``, calibrated on its first part)
    shrunk towards the median of the training drivers' (each calibrated on its whole
    recording), ``n0`` chosen on the validation pairs ``val = (pairs, cuts)``: ``(profiles
    by pair, the choice)``."""
    prior = idm_prior(calibrate_pairs(train, {p.platoon_id: p.n_steps for p in train}, idm_cfg,
                                      source="training recordings"))  # fmt: skip
    val_pairs, val_cuts = val
    val_fit = calibrate_pairs(val_pairs, val_cuts, idm_cfg, source="validation first parts")

    def shrunk(ps, cs, fit, n0):
        return {p.platoon_id: shrink_idm(fit[p.platoon_id].vector(), prior, cs[p.platoon_id], n0)
                for p in ps}  # fmt: skip

    choice = choose_prior_samples("idm", grid, lambda n0: rest_speed_rmse(
        idm_profiles(val_pairs, val_cuts, shrunk(val_pairs, val_cuts, val_fit, n0), history,
                     horizon, "idm_hierarchical"), val_pairs, val_cuts))  # fmt: skip
    params = shrunk(pairs, cuts, fitted, choice.chosen)
    return idm_profiles(pairs, cuts, params, history, horizon, "idm_hierarchical"), choice


def hierarchical_prarx(
    pairs: Sequence[Platoon],
    cuts: Mapping[str, int],
    pooled: Any,
    val: tuple[Sequence[Platoon], Mapping[str, int]],
    model_cfg: Mapping[str, Any],
    grid: Sequence[float],
    history: int,
    horizon: int,
) -> tuple[dict[str, np.ndarray], ShrinkageChoice]:
    """``prarx_hierarchical``: each driver's PrARX identified on its first part with the
    pooled model ``pooled`` as prior, ``n0`` (``prior_samples``) chosen on the validation
    pairs ``val = (pairs, cuts)``: ``(profiles by pair, the choice)``."""
    val_pairs, val_cuts = val

    def val_error(n0: float) -> float:
        prof, _ = personal_prarx(val_pairs, val_cuts, model_cfg, history, horizon, pooled, n0,
                                 "prarx_hierarchical")  # fmt: skip
        return rest_speed_rmse(prof, val_pairs, val_cuts) if prof else float("inf")

    choice = choose_prior_samples("prarx", grid, val_error)
    profiles, _ = personal_prarx(pairs, cuts, model_cfg, history, horizon, pooled,
                                 choice.chosen, "prarx_hierarchical")  # fmt: skip
    return profiles, choice
