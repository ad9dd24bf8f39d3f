import numpy as np
import pytest
import torch

from cpidlm.estimation.ekf import ConstrainedIDMEKF, EKFConfig
from cpidlm.estimation.ekf_offline import observation_indices, run_ekf
from cpidlm.estimation.speed_observation import rollout_speed, trapezoid_speed
from tests.estimation._ekf_fixtures import follower_behind_wave, interval_inputs


@pytest.mark.parametrize("observation", ["rollout", "trapezoid"])
def test_jacobian_of_observation_matches_finite_differences(observation):
    true = np.array([25.0, 1.4, 1.2, 2.0, 2.0])
    v, vl, gap = follower_behind_wave(true, steps=50)
    cfg = EKFConfig(coordinates="natural", observation=observation)
    ekf = ConstrainedIDMEKF(true[None], cfg)
    inputs, (speed, disp) = interval_inputs(v, vl, gap, 10, 17)
    n_sub = torch.tensor([7])

    def g_fn(theta):
        if observation == "trapezoid":
            return trapezoid_speed(theta, *inputs, torch.tensor([0.7]), cfg.delta, cfg.safety)
        return rollout_speed(
            theta, *inputs[:3], speed, disp, n_sub, cfg.substep, cfg.delta, cfg.safety
        )

    g, jac = ekf._observe(ekf.z, g_fn)
    assert (jac.abs() > 0).all()  # every parameter moves the predicted speed here
    for j in range(5):
        h = torch.zeros(1, 5, dtype=torch.float64)
        h[0, j] = 1e-6
        fd = (g_fn(ekf.theta + h) - g_fn(ekf.theta - h)) / 2e-6
        # abs 1e-7: torch.softplus switches to the identity above 20, a 2e-9 step in g
        assert jac[0, j].item() == pytest.approx(fd.item(), rel=1e-5, abs=1e-7)


def test_rollout_observation_is_exactly_the_synthetic_follower():
    true = np.array([[25.0, 1.4, 1.2, 2.0, 2.0], [18.0, 0.8, 2.5, 1.0, 4.0]])
    runs = [follower_behind_wave(t, steps=400, seed=i) for i, t in enumerate(true)]
    v, vl, gap = (np.concatenate([r[i] for r in runs]) for i in range(3))
    idx = observation_indices(400, 2, (0.1, 1.0), rng=np.random.default_rng(1))
    errors = {}
    for path in ("recorded", "interpolated"):
        cfg = EKFConfig(leader_path=path, initial_std=1e-9, process_std=0.0, fading_memory=None)
        errors[path] = np.abs(run_ekf(v, vl, gap, idx, true, cfg).innovation)
    trapezoid = EKFConfig(observation="trapezoid", initial_std=1e-9, process_std=0.0)
    errors["trapezoid"] = np.abs(run_ekf(v, vl, gap, idx, true, trapezoid).innovation)
    # behind the recorded leader the prediction at the true parameters is the simulation
    assert errors["recorded"].max() < 1e-10
    # the approximate observation functions are off by mm/s to cm/s
    assert 1e-5 < np.median(errors["interpolated"]) < np.median(errors["trapezoid"]) < 0.05


def test_rollout_reads_each_filters_own_interval():
    true = np.array([25.0, 1.4, 1.2, 2.0, 2.0])
    v, vl, gap = follower_behind_wave(true, steps=60)
    ekf = ConstrainedIDMEKF(np.repeat(true[None], 3, 0))
    inputs, (speed, disp) = interval_inputs(v, vl, gap, 5, 15)
    rep = [t.repeat(3) for t in inputs[:3]]
    n_sub = torch.tensor([1, 4, 10])
    cfg = ekf.config
    g = rollout_speed(ekf.theta, *rep, speed.repeat(3, 1), disp.repeat(3, 1), n_sub,
                      cfg.substep, cfg.delta, cfg.safety)  # fmt: skip
    np.testing.assert_allclose(g.numpy(), v[0, [6, 9, 15]], atol=1e-12)
