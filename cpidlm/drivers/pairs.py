"""What the driver studies do to recorded leader-follower pairs: smooth them, split them
at the identification cut, build and drive a model from the cut on, and calibrate one IDM
per pair. Shared by the personalised-energy study (:mod:`cpidlm.drivers.personal`) and
the EKF-tracked drivers (:mod:`cpidlm.drivers.ekf_recorded`,
:mod:`cpidlm.drivers.personal_tracked`), which import it and not each other.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from cpidlm.config_dir import CONFIG_DIR, group_config
from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.data.smoothing import smooth_positions


def smooth_pair(pair: Platoon, method: str, **options: float) -> Platoon:
    """The pair with positions, speeds and accelerations smoothed per vehicle
    (:func:`cpidlm.data.smoothing.smooth_positions`); ``none`` returns it unchanged."""
    if method == "none":
        return pair
    x, v, a = smooth_positions(pair.x, pair.dt, method, **options)
    return Platoon(
        platoon_id=pair.platoon_id,
        vehicle_ids=pair.vehicle_ids,
        x=x,
        v=np.maximum(v, 0.0),  # a smoother may overshoot below zero at a standstill
        a=a,
        length=pair.length,
        dt=pair.dt,
        t0=pair.t0,
        source=pair.source,
        lane=pair.lane,
        meta=dict(pair.meta),
    )


def cut_index(n_steps: int, fit_fraction: float, history: int) -> int:
    """First simulated sample: ``round(fit_fraction * T)``, at least ``history`` and at
    most ``T - 2`` (so both parts are non-empty)."""
    if not 0.0 < fit_fraction < 1.0:
        raise DataError("fit_fraction", f"must be in (0, 1), got {fit_fraction}")
    return int(min(max(round(fit_fraction * n_steps), history), n_steps - 2))


def split_pairs(platoons: Sequence[Platoon]) -> list[Platoon]:
    """Every follower of the platoons as a leader-follower pair (pairs kept as they are)."""
    return [p.pair(i) if p.n_vehicles > 2 else p for p in platoons for i in range(1, p.n_vehicles)]


def fast_segments(pair: Platoon, min_speed: float, min_steps: int) -> list[Platoon]:
    """The stretches of a pair's recording where the follower drives at ``min_speed`` (m/s)
    or faster, each at least ``min_steps`` samples long, as pairs of their own (the PrARX
    paper leaves speeds below 5 m/s out of its identification data: creeping in a jam
    is driven differently). ``min_speed <= 0`` returns the whole pair."""
    if min_speed <= 0:
        return [pair]
    fast = np.concatenate([[False], pair.v[1] >= min_speed, [False]])
    edges = np.flatnonzero(np.diff(fast.astype(np.int8)))
    return [pair.slice_time(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)
            if b - a >= min_steps]  # fmt: skip


def prarx_model_config(section: Mapping[str, Any], key: str = "prarx") -> dict[str, Any]:
    """The model config ``cpidlm/configs/model/<section["model"]>.yaml`` with ``section["net"]``
    on top (e.g. the decimation); ``key`` names the config section in an error."""
    path = CONFIG_DIR / "model" / f"{section['model']}.yaml"
    if not path.exists():
        raise DataError(
            f"{key}.model", f"no model config {path}; name one of cpidlm/configs/model/"
        )
    model_cfg = group_config("model", path.stem)
    model_cfg["net"].update(dict(section.get("net") or {}))
    return model_cfg


def build_prarx(model_cfg: Mapping[str, Any], dt: float):
    """An unidentified :class:`~cpidlm.models.prarx.PrARXPredictor` of ``model_cfg``."""
    from cpidlm.training.runs import build_model

    return build_model(dict(model_cfg), dt, None)


def drive(model, pair: Platoon, cut: int, history: int, horizon: int, label: str) -> np.ndarray:
    """Follower speed (T,) with the model driving from sample ``cut`` on."""
    import torch

    from cpidlm.simulation.closed_loop import simulate_closed_loop

    with torch.inference_mode():
        res = simulate_closed_loop(model, pair, warmup=cut, history=history, horizon=horizon,
                                   label=label)  # fmt: skip
    return res.simulated_v[1]


def calibrate_pairs(
    pairs: Sequence[Platoon],
    stops: Mapping[str, int],
    idm_cfg: Mapping[str, Any],
    source: str = "first parts",
) -> dict[str, Any]:
    """The IDM calibrated on samples ``0 .. stops[pair] - 1`` of each pair, every pair a
    driver of its own, all in one batched search (:mod:`cpidlm.physics.batch_calibration`;
    ``idm_cfg``: ``objective`` and :class:`~cpidlm.physics.batch_calibration.BatchSearch`
    fields); ``{platoon_id: CalibrationResult}``."""
    from cpidlm.physics.batch_calibration import BatchSearch, calibrate_drivers_batched
    from cpidlm.physics.calibration_data import prepare_calibration_data

    cfg = dict(idm_cfg)
    objective = cfg.pop("objective", "speed")
    parts = [p.slice_time(0, stops[p.platoon_id]) for p in pairs]
    # the calibration pools a driver's rows; here every pair is a driver of its own
    parts = [
        Platoon(f.platoon_id, (f.vehicle_ids[0], f.platoon_id), f.x, f.v, f.a, f.length, f.dt)
        for f in parts
    ]
    data = prepare_calibration_data(parts, mode="pairs", source=source)
    return calibrate_drivers_batched(data, objective=objective, search=BatchSearch(**cfg),
                                     min_samples=1)  # fmt: skip
