"""What SAM sees of car-following data: variables, the response lag, the implied edges."""

import numpy as np
import pytest

from cpidlm.causal.car_following import CarFollowingSamples, training_samples
from cpidlm.causal.recovery import SAM_CONFIG_FILE, car_following_scores
from cpidlm.data.errors import DataError
from cpidlm.data.platoon import FEATURES, Platoon
from tests.conftest import make_platoon


def _ramp_platoon(steps: int = 40) -> Platoon:
    # every follower's acceleration is its step index, so a lag shows as an offset
    p = make_platoon(3, steps=steps, pid="r")
    a = np.tile(np.arange(steps, dtype=float), (3, 1))
    return Platoon(
        platoon_id="r", vehicle_ids=p.vehicle_ids, x=p.x, v=p.v, a=a, length=p.length, dt=p.dt
    )


def test_implied_discovers_without_v_lead_and_lag_takes_a_later():
    platoon = _ramp_platoon()
    spec = CarFollowingSamples(exact_relation="implied", response_lag=0.5)
    assert spec.names == ("v", "a", "gap", "dv")
    rows = spec.rows([platoon])
    # 2 followers x (40 - 5) steps; a comes from 5 steps (0.5 s at dt 0.1 s) later
    assert rows.shape == (2 * 35, 4)
    assert np.array_equal(rows[:35, 1], np.arange(5, 40))
    full = platoon.features()[0]
    assert np.array_equal(rows[:35, 2], full[:35, FEATURES.index("gap")])
    # no lag, all five: the plain follower steps
    keep = CarFollowingSamples(exact_relation="keep")
    assert np.array_equal(keep.rows([platoon]), training_samples([platoon]))


def test_full_matrix_adds_the_edges_of_the_definition_of_dv():
    spec = CarFollowingSamples(exact_relation="implied")
    sub = np.arange(16, dtype=float).reshape(4, 4) / 16  # over v, a, gap, dv
    full = spec.full_matrix(np.stack([sub, sub]))  # per-run matrices too
    assert full.shape == (2, 5, 5)
    i = {n: FEATURES.index(n) for n in FEATURES}
    assert full[0, i["gap"], i["a"]] == sub[2, 1]
    assert full[0, i["v_lead"], i["dv"]] == 1.0 and full[0, i["v"], i["dv"]] == 1.0
    assert full[0, i["dv"], i["v"]] == 0.0
    assert not full[0, i["v_lead"], [i["v"], i["a"], i["gap"]]].any()
    assert not full[0, :, i["v_lead"]].any()
    keep = CarFollowingSamples(exact_relation="keep")
    assert np.array_equal(keep.full_matrix(np.ones((5, 5))), np.ones((5, 5)))


def test_bad_sample_settings_are_one_line_errors():
    with pytest.raises(DataError, match="exact_relation must be one of"):
        CarFollowingSamples(exact_relation="drop")
    with pytest.raises(DataError, match="response_lag must be >= 0"):
        CarFollowingSamples(response_lag=-1.0)
    with pytest.raises(DataError, match=r"unknown causal.samples setting\(s\) \['lag'\]"):
        CarFollowingSamples.from_mapping({"lag": 1.0})
    with pytest.raises(DataError, match="no follower is longer"):
        CarFollowingSamples(response_lag=10.0).rows([_ramp_platoon(40)])


def test_config_file_samples_node_equals_the_dataclass_defaults():
    from omegaconf import OmegaConf

    node = OmegaConf.to_container(OmegaConf.load(SAM_CONFIG_FILE))["samples"]
    assert CarFollowingSamples.from_mapping(node) == CarFollowingSamples()


def test_car_following_scores_count_the_edges_of_a():
    i = {n: FEATURES.index(n) for n in FEATURES}
    m = np.zeros((5, 5))
    m[i["gap"], i["a"]] = 0.9
    m[i["dv"], i["a"]] = 0.6
    m[i["v"], i["a"]] = 0.2
    m[i["a"], i["v"]] = 0.7  # backwards: a false edge
    scores = car_following_scores(m, 0.5)
    assert scores["recall_into_a"] == pytest.approx(2 / 3)
    assert scores["false_edges_of_a"] == 1
    assert scores["gap -> a"] == 0.9 and scores["max a -> x"] == 0.7


def test_a_sink_forbids_every_edge_out_of_a():
    spec = CarFollowingSamples(a_sink=True)
    assert spec.forbidden == (("a", "v"), ("a", "gap"), ("a", "dv"))
    assert CarFollowingSamples(a_sink=False).forbidden == ()
