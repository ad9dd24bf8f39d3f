"""PrARX identified on each driver's own recording and driven over it: the PrARX paper's
protocol (Wilhelem et al. 2017, sec. IV-VI), in sample. The paper leaves speeds below
5 m/s out of its identification data ("the driving behavior changes significantly in
traffic jams and in creeping situations"): ``min_speed`` does the same here, the model
identified on the stretches of the recording at or above it and then driven over the
whole recording, standstills included, as the paper's whole-trip fuel counts them.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from cpidlm.config_dir import group_config
from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.drivers.pairs import fast_segments
from cpidlm.energy.metrics import divergent, error_summary
from cpidlm.energy.road_load import relative_error
from cpidlm.models.base import Predictor

log = logging.getLogger(__name__)

@dataclass
class PersonalModels:
    """Every driver's own model and what it drove.

    Attributes:
        profiles: platoon id -> simulated follower speed (T,), m/s.
        models: platoon id -> the identified model.
        notes: one line per driver that could not be identified.
    """

    profiles: dict[str, np.ndarray] = field(default_factory=dict)
    models: dict[str, Predictor] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def _own_model(cfg: dict, pair: Platoon, stretches: Sequence[Platoon], min_speed: float,
               min_segment: int, notes: list[str]) -> Predictor | None:
    """A driver's PrARX of ``cfg`` identified on ``stretches`` of its pair, or None (with a
    line in ``notes``) when there is no stretch or a mode cannot be identified."""
    from cpidlm.training.runs import build_model

    if not stretches:
        notes.append(f"{pair.platoon_id}: not identified (no stretch of {min_segment} "
                     f"samples at {min_speed:g} m/s or faster)")  # fmt: skip
        return None
    model = build_model(cfg, pair.dt, None)
    try:
        model.identify(stretches)
    except DataError as err:
        notes.append(f"{pair.platoon_id}: not identified ({err.problem})")
        return None
    return model


def whole_recording_prarx(
    pairs: Sequence[Platoon],
    model_cfg_name: str,
    simulate,
    min_speed: float = 0.0,
    min_segment: int = 100,
) -> PersonalModels:
    """PrARX (``cpidlm/configs/model/<model_cfg_name>.yaml``) identified on each pair's
    own recording, its stretches at ``min_speed`` m/s or faster of at least
    ``min_segment`` samples (:func:`cpidlm.drivers.pairs.fast_segments`), and driven over
    the whole recording by ``simulate(model, pair) -> speed (T,)``."""
    cfg = group_config("model", model_cfg_name)
    out = PersonalModels()
    for i, p in enumerate(pairs):
        log.info("personal %s: driver %d of %d (%s)", model_cfg_name, i + 1, len(pairs),
                 p.platoon_id)  # fmt: skip
        stretches = fast_segments(p, min_speed, min_segment)
        model = _own_model(cfg, p, stretches, min_speed, min_segment, out.notes)
        if model is not None:
            out.models[p.platoon_id] = model
            out.profiles[p.platoon_id] = simulate(model, p)
    return out


@dataclass
class StretchProfiles:
    """The paper's protocol on every driver's fast stretches (:func:`paper_protocol`).

    Attributes:
        recorded, simulated, leader: stretch id (``<platoon id>#<k>``) -> speed (T_k,), m/s:
            the recorded follower, the follower driven by its own model, the leader.
        driver: stretch id -> the platoon id of its driver.
        notes: one line per driver that could not be identified.
    """

    recorded: dict[str, np.ndarray] = field(default_factory=dict)
    simulated: dict[str, np.ndarray] = field(default_factory=dict)
    leader: dict[str, np.ndarray] = field(default_factory=dict)
    driver: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def paper_protocol(
    pairs: Sequence[Platoon],
    model_cfg_name: str,
    simulate,
    min_speed: float,
    min_segment: int,
) -> StretchProfiles:
    """The PrARX paper's protocol, in sample: each driver's PrARX identified on the stretches
    of its recording at ``min_speed`` m/s or faster (at least ``min_segment`` samples), and
    driven over those same stretches, each from its own recorded start
    (``simulate(model, stretch) -> speed (T_k,)``), so that the model drives only where it
    was identified, as the paper's reference profiles stay above the speeds it excludes."""
    from dataclasses import replace

    cfg = group_config("model", model_cfg_name)
    out = StretchProfiles()
    for i, p in enumerate(pairs):
        log.info("paper protocol %s: driver %d of %d (%s)", model_cfg_name, i + 1, len(pairs),
                 p.platoon_id)  # fmt: skip
        stretches = [replace(s, platoon_id=f"{p.platoon_id}#{k}")
                     for k, s in enumerate(fast_segments(p, min_speed, min_segment))]  # fmt: skip
        model = _own_model(cfg, p, stretches, min_speed, min_segment, out.notes)
        if model is None:
            continue
        for s in stretches:
            out.recorded[s.platoon_id], out.leader[s.platoon_id] = s.v[1], s.v[0]
            out.simulated[s.platoon_id] = simulate(model, s)
            out.driver[s.platoon_id] = p.platoon_id
    return out


def paper_protocol_table(
    sp: StretchProfiles, model_name: str, energy_table, dt: float, start: int
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The relative energy errors of the paper's protocol per driver, its stretches' energies
    summed: ``(summary rows "<model> [<metric>]" and "leader [<metric>]", per-driver
    table)``. ``energy_table(profiles, label)`` gives the energies of profiles by id
    (columns ``energy_kj`` and ``sumo_kj[<class>]``, :func:`cpidlm.energy.metrics.energies`)
    over samples ``start..``; a driver counts as divergent when one of its stretches did."""
    drivers = pd.Series(sp.driver)
    per = {name: energy_table(prof, name).groupby(drivers).sum()
           for name, prof in (("recorded", sp.recorded), ("simulated", sp.simulated),
                              ("leader", sp.leader))}  # fmt: skip
    diverged = pd.Series({k: divergent(sp.recorded[k], v, start + 1, dt)
                          for k, v in sp.simulated.items()}).groupby(drivers).any()  # fmt: skip
    rows, per_driver = {}, pd.DataFrame(index=per["recorded"].index)
    per_driver["divergent"] = diverged
    for metric in per["recorded"].columns:
        if metric not in ("energy_kj",) and not metric.startswith("sumo_kj["):
            continue
        label = "road load" if metric == "energy_kj" else metric[len("sumo_kj["):-1]
        for name, row_name in (("simulated", model_name), ("leader", "leader")):
            rows[f"{row_name} [{label}]"] = {
                **error_summary(per["recorded"], per[name], metric),
                "divergent": int(diverged.sum()) if name == "simulated" else 0,
            }
            per_driver[f"error_%[{row_name} {label}]"] = relative_error(
                per[name][metric], per["recorded"][metric])
        per_driver[f"recorded {metric}"] = per["recorded"][metric]
    per_driver["stretches"] = drivers.value_counts()
    per_driver["stretch_s"] = pd.Series({k: len(v) * dt for k, v in sp.recorded.items()}
                                        ).groupby(drivers).sum()  # fmt: skip
    return pd.DataFrame.from_dict(rows, orient="index"), per_driver
