import numpy as np
import pytest
import torch

from cpidlm.estimation.convergence import converged_index, convergence_study
from cpidlm.estimation.ekf import ConstrainedIDMEKF, EKFConfig
from cpidlm.physics.idm import IDMBounds
from tests.estimation._ekf_fixtures import follower_behind_wave, interval_inputs

BOUNDS = IDMBounds()
LOW, HIGH = BOUNDS.low_numpy(), BOUNDS.high_numpy()


def test_fading_reopens_an_overconfident_filter_only():
    true = np.array([25.0, 1.4, 1.2, 2.0, 2.0])
    v, vl, gap = follower_behind_wave(true, steps=200)
    wrong = np.array([25.0, 2.2, 0.6, 2.0, 2.0])
    # natural coordinates: the natural-unit covariance is the filter's own (no map)
    ekf = ConstrainedIDMEKF(np.stack([true, wrong]), EKFConfig(coordinates="natural"))
    prior_var = ekf.cov.diagonal(dim1=-2, dim2=-1).clone()
    ekf.z_cov = ekf.z_cov * 1e-8  # both filters (over)confident, one of them wrongly
    lam = []
    for k in range(10):
        i, j = 5 * k, 5 * k + 5
        inputs, path = interval_inputs(v, vl, gap, i, j)
        ekf.update(*[t.repeat(2) for t in inputs], 0.5, tuple(t.repeat(2, 1) for t in path))
        lam.append(ekf.last_fading.clone())
    lam = torch.stack(lam)
    assert (lam[:, 0] == 1.0).all()  # the exact model at the truth: nothing to re-open
    assert (lam <= EKFConfig().fading_max).all()
    assert lam[:, 1].prod() > 1e3  # re-opened by orders of magnitude within 10 updates
    # re-opening never exceeds the prior variance of any parameter
    assert (ekf.cov.diagonal(dim1=-2, dim2=-1) <= prior_var * 1.01).all()


def test_projection_keeps_every_step_inside_bounds_for_wild_inputs():
    rng = np.random.default_rng(5)
    n = 64
    theta0 = LOW + (HIGH - LOW) * rng.random((n, 5))
    ekf = ConstrainedIDMEKF(theta0, EKFConfig(coordinates="natural", observation_std=0.01))
    for _ in range(30):  # inconsistent, noisy "measurements" push the estimates hard
        v_prev, v = rng.uniform(0.5, 30, n), rng.uniform(0.5, 30, n)
        info = ekf.update(
            v_prev,
            rng.uniform(0, 30, n),
            rng.uniform(0, 60, n),
            v,
            rng.uniform(0, 30, n),
            rng.uniform(0, 60, n),
            rng.uniform(0.1, 1.0, n),
        )
        theta = ekf.theta.numpy()
        assert np.isfinite(theta).all()
        assert ((theta >= LOW - 1e-12) & (theta <= HIGH + 1e-12)).all()
    assert info.projected.any()  # the test exercised the projection


def test_converged_index_requires_staying_within_tolerance():
    err = np.array([[0.5, 0.04, 0.06, 0.03, 0.02], [0.5, 0.3, 0.2, 0.1, 0.06]])[..., None]
    np.testing.assert_array_equal(converged_index(err, 0.05)[:, 0], [3, -1])


def test_initial_guess_outside_bounds_is_rejected():
    with pytest.raises(ValueError, match="outside the bounds"):
        ConstrainedIDMEKF(np.array([[50.0, 1.0, 1.0, 1.0, 1.0]]))


@pytest.mark.slow
@pytest.mark.realdata
@pytest.mark.parametrize("interval", [0.5, (0.1, 1.0)])
def test_small_convergence_study_behind_real_ngsim_leaders(ngsim_speed_profiles, interval):
    study = convergence_study(
        ngsim_speed_profiles,
        n_trials=20,
        interval=interval,
        n_observations=600,
        seed=7,
        min_speed_std=2.0,
    )
    assert study.in_bounds
    s = study.summary()
    # measured on 50 trials (seed 0) in benchmarks/ekf_convergence.py: 100 % for both
    # intervals; the trapezoidal EKFs reach 44 % (paper settings) and 74 % (previous default)
    assert s["T_converged"] >= 0.95
    assert s["T_and_a_max_converged"] >= 0.9
