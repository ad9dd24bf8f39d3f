import itertools

import numpy as np
import pytest
import torch

from cpidlm.estimation.convergence import converged_index, convergence_study
from cpidlm.estimation.ekf import (
    ConstrainedIDMEKF,
    EKFConfig,
    displacement_of,
    observation_indices,
    project_onto_box,
    run_ekf,
)
from cpidlm.physics.idm import IDMBounds, equilibrium_gap
from cpidlm.physics.synthetic import idm_follower

BOUNDS = IDMBounds()
LOW, HIGH = BOUNDS.low_numpy(), BOUNDS.high_numpy()


def _brute_force_box_qp(c, w, lo, hi):
    """Exact minimiser by enumerating every active set (3^d) and keeping the best feasible."""
    d = c.size
    best, best_val = None, np.inf
    for pattern in itertools.product((0, 1, 2), repeat=d):  # 0 free, 1 at low, 2 at high
        theta = np.where(np.array(pattern) == 1, lo, np.where(np.array(pattern) == 2, hi, 0.0))
        free = np.array(pattern) == 0
        if free.any():
            fixed = ~free
            rhs = -w[np.ix_(free, fixed)] @ (theta[fixed] - c[fixed])
            theta[free] = c[free] + np.linalg.solve(w[np.ix_(free, free)], rhs)
        if (theta < lo - 1e-12).any() or (theta > hi + 1e-12).any():
            continue
        val = (theta - c) @ w @ (theta - c)
        if val < best_val:
            best, best_val = theta, val
    return best


def test_box_projection_is_the_exact_qp_solution():
    rng = np.random.default_rng(0)
    n, d = 60, 5
    a = rng.normal(size=(n, d, d))
    w = a @ a.transpose(0, 2, 1) + 0.05 * np.eye(d)
    c = rng.normal(scale=2.0, size=(n, d))
    lo, hi = -np.ones(d), np.ones(d)
    out = project_onto_box(
        torch.tensor(c), torch.tensor(w), torch.tensor(lo), torch.tensor(hi)
    ).numpy()
    for i in range(n):
        ref = _brute_force_box_qp(c[i], w[i], lo, hi)
        np.testing.assert_allclose(out[i], ref, atol=1e-8)
    inside = np.clip(c, lo, hi)
    same = project_onto_box(
        torch.tensor(inside), torch.tensor(w), torch.tensor(lo), torch.tensor(hi)
    )
    np.testing.assert_array_equal(same.numpy(), inside)  # points in the box are unchanged


def _follower_behind_wave(true, steps=3000, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * 0.1
    v_lead = np.maximum(
        8 + 5 * np.sin(2 * np.pi * t / 40) + 2 * np.sin(2 * np.pi * t / 13 + rng.uniform(0, 6)), 0
    )
    x_lead = 300 + np.concatenate([[0.0], np.cumsum(0.5 * (v_lead[1:] + v_lead[:-1]) * 0.1)])
    g0 = equilibrium_gap(
        torch.tensor(v_lead[:1]), torch.tensor(v_lead[:1]), torch.tensor(true)
    ).numpy()
    _, v, _, gap = idm_follower(true, x_lead[None], v_lead[None], g0, v_lead[:1])
    return v, v_lead[None], gap


def _interval_inputs(v, vl, gap, i, j):
    """Measured (v, v_lead, gap) at samples i and j, and the leader's recorded path."""
    inputs = [torch.tensor(a[:, k]) for k in (i, j) for a in (v, vl, gap)]
    speed = torch.tensor(vl[:, i + 1 : j + 1])
    return inputs, (speed, displacement_of(inputs[1], speed, 0.1))


@pytest.mark.parametrize("observation", ["rollout", "trapezoid"])
def test_jacobian_of_observation_matches_finite_differences(observation):
    true = np.array([25.0, 1.4, 1.2, 2.0, 2.0])
    v, vl, gap = _follower_behind_wave(true, steps=50)
    ekf = ConstrainedIDMEKF(true[None], EKFConfig(coordinates="natural", observation=observation))
    inputs, (speed, disp) = _interval_inputs(v, vl, gap, 10, 17)
    n_sub = torch.tensor([7])

    def g_fn(theta):
        if observation == "trapezoid":
            return ekf.predicted_speed(theta, *inputs, torch.tensor([0.7]))
        return ekf.rollout_speed(theta, *inputs[:3], speed, disp, n_sub)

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
    runs = [_follower_behind_wave(t, steps=400, seed=i) for i, t in enumerate(true)]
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
    v, vl, gap = _follower_behind_wave(true, steps=60)
    ekf = ConstrainedIDMEKF(np.repeat(true[None], 3, 0))
    inputs, (speed, disp) = _interval_inputs(v, vl, gap, 5, 15)
    rep = [t.repeat(3) for t in inputs[:3]]
    n_sub = torch.tensor([1, 4, 10])
    g = ekf.rollout_speed(ekf.theta, *rep, speed.repeat(3, 1), disp.repeat(3, 1), n_sub)
    np.testing.assert_allclose(g.numpy(), v[0, [6, 9, 15]], atol=1e-12)


def test_fading_reopens_an_overconfident_filter_only():
    true = np.array([25.0, 1.4, 1.2, 2.0, 2.0])
    v, vl, gap = _follower_behind_wave(true, steps=200)
    wrong = np.array([25.0, 2.2, 0.6, 2.0, 2.0])
    # natural coordinates: the natural-unit covariance is the filter's own (no map)
    ekf = ConstrainedIDMEKF(np.stack([true, wrong]), EKFConfig(coordinates="natural"))
    prior_var = ekf.cov.diagonal(dim1=-2, dim2=-1).clone()
    ekf.z_cov = ekf.z_cov * 1e-8  # both filters (over)confident, one of them wrongly
    lam = []
    for k in range(10):
        i, j = 5 * k, 5 * k + 5
        inputs, path = _interval_inputs(v, vl, gap, i, j)
        ekf.update(*[t.repeat(2) for t in inputs], 0.5, tuple(t.repeat(2, 1) for t in path))
        lam.append(ekf.last_fading.clone())
    lam = torch.stack(lam)
    assert (lam[:, 0] == 1.0).all()  # the exact model at the truth: nothing to re-open
    assert (lam <= EKFConfig().fading_max).all()
    assert lam[:, 1].prod() > 1e3  # re-opened by orders of magnitude within 10 updates
    # re-opening never exceeds the prior variance of any parameter
    assert (ekf.cov.diagonal(dim1=-2, dim2=-1) <= prior_var * 1.01).all()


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
    runs = [_follower_behind_wave(t, steps=3200, seed=i) for i, t in enumerate(true)]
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
    v, vl, gap = _follower_behind_wave(true, steps=400)
    idx = observation_indices(400, 1, (0.1, 1.0), rng=np.random.default_rng(2))
    theta0 = np.array([[20.0, 2.0, 1.0, 1.0, 1.0]])
    config = EKFConfig(leader_path=path)
    offline = run_ekf(v, vl, gap, idx, theta0, config)
    ekf = ConstrainedIDMEKF(theta0, config)
    for k in range(1, idx.shape[1]):
        i, j = idx[0, k - 1], idx[0, k]
        inputs, lead_path = _interval_inputs(v, vl, gap, i, j)
        ekf.update(*inputs, 0.1 * (j - i), lead_path if path == "recorded" else None)
    np.testing.assert_allclose(ekf.theta.numpy(), offline.theta[:, -1], rtol=1e-12)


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


def test_variable_observation_intervals_lie_on_the_grid_in_range():
    idx = observation_indices(2000, 4, (0.1, 1.0), rng=np.random.default_rng(0))
    steps = np.diff(idx, axis=1)
    assert idx[:, 0].tolist() == [0, 0, 0, 0] and idx.max() < 2000
    assert steps.min() >= 1 and steps.max() <= 10 and len(np.unique(steps)) == 10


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
