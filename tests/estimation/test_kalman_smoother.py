import time

import numpy as np
import pytest

from cpidlm.estimation.kalman_smoother import kalman_smooth, kalman_smooth_batch, rts_smooth

DT = 0.1


def _truth(n=1500, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    v = np.maximum(
        8 + 5 * np.sin(2 * np.pi * t / 40) + 1.5 * np.sin(2 * np.pi * t / 9 + rng.uniform(0, 6)), 0
    )
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * DT)])
    return x, v, np.gradient(v, DT)


def test_banded_solution_equals_rts_smoother():
    x, _, _ = _truth(400)
    z = x + np.random.default_rng(1).normal(0, 0.5, x.size)
    xs, vs, as_ = kalman_smooth(z, DT)
    means, covs = rts_smooth(z, DT)
    np.testing.assert_allclose(xs, means[:, 0], atol=1e-4)
    np.testing.assert_allclose(vs, means[:, 1], atol=1e-4)
    np.testing.assert_allclose(as_, means[:, 2], atol=1e-4)
    assert (covs[:, 1, 1] > 0).all()


def test_smoother_cuts_speed_error_versus_raw_differences():
    x, v, a = _truth()
    z = x + np.random.default_rng(2).normal(0, 0.5, x.size)
    _, vs, as_ = kalman_smooth(z, DT, position_noise=0.5, jerk_noise=1.0)
    raw_v = np.gradient(z, DT)
    rmse_raw = np.sqrt(np.mean((raw_v - v) ** 2))
    rmse_kf = np.sqrt(np.mean((vs - v) ** 2))
    assert rmse_kf < rmse_raw / 10, (rmse_kf, rmse_raw)
    assert np.sqrt(np.mean((as_ - a) ** 2)) < 0.5


def test_noise_free_constant_acceleration_is_reproduced():
    t = np.arange(200) * DT
    x = 3.0 + 12.0 * t + 0.5 * 0.8 * t**2
    xs, vs, as_ = kalman_smooth(x, DT, position_noise=0.01, jerk_noise=0.01)
    np.testing.assert_allclose(vs, 12.0 + 0.8 * t, atol=1e-3)
    np.testing.assert_allclose(as_, 0.8, atol=1e-3)


def test_input_checks_say_what_to_do():
    with pytest.raises(ValueError, match="1-D"):
        kalman_smooth(np.zeros((2, 10)), DT)
    with pytest.raises(ValueError, match="NaN"):
        kalman_smooth(np.array([0.0, np.nan, 1.0]), DT)


def test_batch_and_speed_for_many_samples():
    x, _, _ = _truth(1000)
    zs = x + np.random.default_rng(3).normal(0, 0.5, (120, x.size))
    start = time.perf_counter()
    xb, vb, ab = kalman_smooth_batch(zs, DT)
    elapsed = time.perf_counter() - start
    assert xb.shape == vb.shape == ab.shape == (120, 1000)
    np.testing.assert_allclose(vb[7], kalman_smooth(zs[7], DT)[1])
    assert elapsed < 2.0  # 120k samples; 1.2M take ~0.6 s on the 2-core CI machine
