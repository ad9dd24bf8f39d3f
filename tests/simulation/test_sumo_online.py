"""A trained run driving SUMO online: the recorded-leader scenario against the closed loop."""

import importlib.util

import numpy as np
import pytest
import torch

from cpidlm.config_dir import group_config
from cpidlm.data.synthetic import generate_platoons
from cpidlm.data.windows import Normalizer
from cpidlm.simulation.sumo_recorded import drive_recorded, step_consistent
from cpidlm.training.runs import build_model

BACKENDS = ["traci"] + (["libsumo"] if importlib.util.find_spec("libsumo") else [])


@pytest.fixture(scope="module")
def platoon():
    return generate_platoons(n_platoons=1, n_vehicles=4, duration=16.0, seed=3).platoons[0]


def test_step_consistent_keeps_speeds_and_integrates_positions(platoon):
    rec = step_consistent(platoon)
    np.testing.assert_array_equal(rec.v, platoon.v)
    np.testing.assert_allclose(rec.x[:, 0], platoon.x[:, 0])
    np.testing.assert_allclose(np.diff(rec.x, axis=1), 0.5 * (rec.v[:, 1:] + rec.v[:, :-1]) * 0.1)
    np.testing.assert_allclose(rec.a[:, 1:], np.diff(rec.v, axis=1) / 0.1)
    assert (rec.a[:, 0] == 0).all()
    # the synthetic recording is smooth: positions stay within centimetres of the recorded
    assert np.abs(rec.x - platoon.x).max() < 0.5


@pytest.mark.slow
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("replan", [1, 10])
def test_online_cpidlm_in_sumo_matches_the_closed_loop(platoon, tmp_path, backend, replan):
    """Issue point: online CPIDLM in SUMO within 0.01 m/s of our closed loop (it is within
    float32 rounding: SUMO applies the speeds exactly under speed mode 0)."""
    torch.manual_seed(0)
    model = build_model(group_config("model", "cpidlm"), 0.1, Normalizer.fit([platoon])).eval()
    res = drive_recorded(model, platoon, tmp_path, warmup=60, replan=replan, backend=backend)
    assert res.collisions == 0 and res.guarded == 0
    assert np.isfinite(res.sumo_v).all()
    assert res.speed_rmse < 1e-3 and res.position_rmse < 1e-2
    # the leader is the recording, the warm-up is replayed
    np.testing.assert_allclose(res.sumo_v[0], res.platoon.v[0], atol=1e-9)
    np.testing.assert_allclose(res.sumo_v[:, :60], res.platoon.v[:, :60], atol=1e-9)
    # and the run does drive: the followers leave their recording
    assert np.abs(res.sumo_v[1:, 60:] - res.platoon.v[1:, 60:]).max() > 0.05
