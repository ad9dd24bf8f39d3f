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

from cpidlm.config_dir import group_config
from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.drivers.pairs import fast_segments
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


def personal_prarx(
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
    from cpidlm.training.runs import build_model

    cfg = group_config("model", model_cfg_name)
    out = PersonalModels()
    for i, p in enumerate(pairs):
        log.info("personal %s: driver %d of %d (%s)", model_cfg_name, i + 1, len(pairs),
                 p.platoon_id)  # fmt: skip
        segments = fast_segments(p, min_speed, min_segment)
        if not segments:
            out.notes.append(f"{p.platoon_id}: not identified (no stretch of {min_segment} "
                             f"samples at {min_speed:g} m/s or faster)")  # fmt: skip
            continue
        model = build_model(cfg, p.dt, None)
        try:
            model.identify(segments)
        except DataError as err:
            out.notes.append(f"{p.platoon_id}: not identified ({err.problem})")
            continue
        out.models[p.platoon_id] = model
        out.profiles[p.platoon_id] = simulate(model, p)
    return out
