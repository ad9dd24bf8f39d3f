import itertools

import numpy as np
import pytest
import torch

from cpidlm.estimation.convergence import converged_index, convergence_study
from cpidlm.estimation.ekf import (
    ConstrainedIDMEKF,
    EKFConfig,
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


def test_jacobian_of_observation_matches_finite_differences():
    true = np.array([25.0, 1.4, 1.2, 2.0, 2.0])
    v, vl, gap = _follower_behind_wave(true, steps=50)
    ekf = ConstrainedIDMEKF(true[None], EKFConfig(coordinates="natural"))
    inputs = [torch.tensor(a[:, k]) for k in (10, 15) for a in (v, vl, gap)]
    inputs = inputs[:3] + [inputs[3], inputs[4], inputs[5]]
    g, jac = ekf._observe(ekf.z, inputs, torch.tensor([0.5]))
    for j in range(5):
        h = torch.zeros(1, 5, dtype=torch.float64)
        h[0, j] = 1e-6
        gp = ekf.predicted_speed(ekf.theta + h, *inputs, torch.tensor([0.5]))
        gm = ekf.predicted_speed(ekf.theta - h, *inputs, torch.tensor([0.5]))
        # abs 1e-7: torch.softplus switches to the identity above 20, a 2e-9 step in g
        assert jac[0, j].item() == pytest.approx(((gp - gm) / 2e-6).item(), rel=1e-5, abs=1e-7)


@pytest.mark.parametrize("coordinates", ["natural", "inverse_v0"])
@pytest.mark.parametrize("interval", [0.5, (0.1, 1.0)])
def test_filter_converges_on_an_exciting_leader_and_stays_in_bounds(coordinates, interval):
    true = np.array([[25.0, 1.4, 1.2, 2.0, 2.0], [30.0, 0.9, 2.0, 3.0, 3.5]])
    runs = [_follower_behind_wave(t, steps=3200, seed=i) for i, t in enumerate(true)]
    v, vl, gap = (np.concatenate([r[i] for r in runs]) for i in range(3))
    idx = observation_indices(v.shape[1], 2, interval, rng=np.random.default_rng(3))[:, :500]
    theta0 = np.array([[10.0, 2.5, 0.5, 4.0, 5.0], [15.0, 2.0, 0.6, 1.0, 1.0]])
    hist = run_ekf(v, vl, gap, idx, theta0, EKFConfig(coordinates=coordinates))
    assert ((hist.theta >= LOW) & (hist.theta <= HIGH)).all()
    rel = np.abs(hist.theta[:, -1] - true) / true
    assert rel[:, 1].max() < 0.05 and rel[:, 2].max() < 0.05, rel  # T and a_max
    assert np.abs(hist.innovation[:, -50:]).mean() < 0.02  # speed error at the end, m/s


def test_online_updates_equal_the_offline_run():
    true = np.array([25.0, 1.4, 1.2, 2.0, 2.0])
    v, vl, gap = _follower_behind_wave(true, steps=400)
    idx = observation_indices(400, 1, 0.5)
    theta0 = np.array([[20.0, 2.0, 1.0, 1.0, 1.0]])
    offline = run_ekf(v, vl, gap, idx, theta0)
    ekf = ConstrainedIDMEKF(theta0)
    for k in range(1, idx.shape[1]):
        i, j = idx[0, k - 1], idx[0, k]
        ekf.update(v[:, i], vl[:, i], gap[:, i], v[:, j], vl[:, j], gap[:, j], 0.1 * (j - i))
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
def test_small_convergence_study_behind_real_ngsim_leaders(ngsim_speed_profiles):
    study = convergence_study(
        ngsim_speed_profiles,
        n_trials=16,
        interval=0.5,
        n_observations=600,
        seed=0,
        min_speed_std=2.0,
    )
    assert study.in_bounds
    s = study.summary()
    # measured on 50 trials in benchmarks/ekf_convergence.py: T ~0.9, T and a_max ~0.75
    assert s["T_converged"] >= 0.75
    assert s["T_and_a_max_converged"] >= 0.5
