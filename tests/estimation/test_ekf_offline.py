import numpy as np
import pytest

from cpidlm.estimation.ekf import ConstrainedIDMEKF, EKFConfig
from cpidlm.estimation.ekf_offline import observation_indices, run_ekf
from cpidlm.physics.idm import IDMBounds
from tests.estimation._ekf_fixtures import follower_behind_wave, interval_inputs

BOUNDS = IDMBounds()
LOW, HIGH = BOUNDS.low_numpy(), BOUNDS.high_numpy()


@pytest.mark.parametrize(
    "config",
    [
        EKFConfig(),
        EKFConfig(leader_path="interpolated", observation_std=0.01, model_error_std=0.1),
        EKFConfig(coordinates="natural"),
        EKFConfig(observation="trapezoid", observation_std=0.01, model_error_std=0.04),
    ],
    ids=["default", "interpolated", "natural", "trapezoid"],
)
@pytest.mark.parametrize("interval", [0.5, (0.1, 1.0)])
@pytest.mark.slow
def test_filter_converges_on_an_exciting_leader_and_stays_in_bounds(config, interval):
    true = np.array([[25.0, 1.4, 1.2, 2.0, 2.0], [30.0, 0.9, 2.0, 3.0, 3.5]])
    runs = [follower_behind_wave(t, steps=3200, seed=i) for i, t in enumerate(true)]
    v, vl, gap = (np.concatenate([r[i] for r in runs]) for i in range(3))
    idx = observation_indices(v.shape[1], 2, interval, rng=np.random.default_rng(3))[:, :500]
    theta0 = np.array([[10.0, 2.5, 0.5, 4.0, 5.0], [15.0, 2.0, 0.6, 1.0, 1.0]])
    hist = run_ekf(v, vl, gap, idx, theta0, config)
    assert ((hist.theta >= LOW) & (hist.theta <= HIGH)).all()
    rel = np.abs(hist.theta[:, -1] - true) / true
    assert rel[:, 1].max() < 0.05 and rel[:, 2].max() < 0.05, rel  # T and a_max
    assert np.abs(hist.innovation[:, -50:]).mean() < 0.02  # speed error at the end, m/s


@pytest.mark.parametrize("path", ["recorded", "interpolated"])
def test_online_updates_equal_the_offline_run(path):
    true = np.array([25.0, 1.4, 1.2, 2.0, 2.0])
    v, vl, gap = follower_behind_wave(true, steps=400)
    idx = observation_indices(400, 1, (0.1, 1.0), rng=np.random.default_rng(2))
    theta0 = np.array([[20.0, 2.0, 1.0, 1.0, 1.0]])
    config = EKFConfig(leader_path=path)
    offline = run_ekf(v, vl, gap, idx, theta0, config)
    ekf = ConstrainedIDMEKF(theta0, config)
    for k in range(1, idx.shape[1]):
        i, j = idx[0, k - 1], idx[0, k]
        inputs, lead_path = interval_inputs(v, vl, gap, i, j)
        ekf.update(*inputs, 0.1 * (j - i), lead_path if path == "recorded" else None)
    np.testing.assert_allclose(ekf.theta.numpy(), offline.theta[:, -1], rtol=1e-12)


def test_variable_observation_intervals_lie_on_the_grid_in_range():
    idx = observation_indices(2000, 4, (0.1, 1.0), rng=np.random.default_rng(0))
    steps = np.diff(idx, axis=1)
    assert idx[:, 0].tolist() == [0, 0, 0, 0] and idx.max() < 2000
    assert steps.min() >= 1 and steps.max() <= 10 and len(np.unique(steps)) == 10
