"""Smoothing: Savitzky-Golay with consistent derivatives, the dispatch and the Kalman path."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.signal import savgol_filter

from cpidlm.data.smoothing import (
    DEFAULT_SAVGOL_ORDER,
    DEFAULT_SAVGOL_WINDOW,
    savgol_smooth,
    savgol_window_samples,
    smooth_positions,
)

DT = 0.1


def _trajectory(seconds: float = 60.0):
    """Stop-and-go-like speed oscillation: position, speed, acceleration (SI)."""
    t = DT * np.arange(int(round(seconds / DT)))
    w = 2 * np.pi / 20.0
    v = 10.0 + 3.0 * np.sin(w * t)
    a = 3.0 * w * np.cos(w * t)
    y = 10.0 * t - 3.0 * (np.cos(w * t) - 1.0) / w
    return t, y, v, a


def test_default_window_is_21_samples_of_order_3():
    assert savgol_window_samples(DEFAULT_SAVGOL_WINDOW, DT, DEFAULT_SAVGOL_ORDER) == 21
    assert savgol_window_samples(2.0, DT, 3) == 21  # even sample counts become odd
    with pytest.raises(ValueError, match="too few"):
        savgol_window_samples(0.3, DT, 3)


def test_cubic_trajectory_is_reproduced_exactly_with_its_derivatives():
    t = DT * np.arange(200)
    y = 5.0 + 12.0 * t + 0.4 * t**2 - 0.01 * t**3
    ys, vs, as_ = savgol_smooth(y, DT)
    np.testing.assert_allclose(ys, y, atol=1e-9)
    np.testing.assert_allclose(vs, 12.0 + 0.8 * t - 0.03 * t**2, atol=1e-8)
    np.testing.assert_allclose(as_, 0.8 - 0.06 * t, atol=1e-7)


def test_noise_is_reduced_and_derivatives_follow_the_truth():
    _, y, v, a = _trajectory()
    rng = np.random.default_rng(4)
    noisy = y + rng.normal(0.0, 0.05, y.shape)
    ys, vs, as_ = smooth_positions(noisy, DT, "savgol")
    rmse = lambda e: float(np.sqrt(np.mean(e**2)))  # noqa: E731
    assert rmse(ys - y) < 0.6 * rmse(noisy - y)
    raw_speed = np.gradient(noisy, DT)
    assert rmse(vs - v) < 0.2 * rmse(raw_speed - v)
    assert rmse(vs - v) < 0.1
    assert rmse(as_ - a) < 0.15


def test_integrating_speed_reproduces_position_and_acceleration_speed():
    _, y, _, _ = _trajectory()
    rng = np.random.default_rng(5)
    ys, vs, as_ = savgol_smooth(y + rng.normal(0.0, 0.02, y.shape), DT)
    from_v = ys[0] + cumulative_trapezoid(vs, dx=DT, initial=0.0)
    from_a = vs[0] + cumulative_trapezoid(as_, dx=DT, initial=0.0)
    assert np.abs(from_v - ys).max() < 0.03  # m, over 60 s
    assert np.abs(from_a - vs).max() < 0.1  # m/s
    # on a noise-free trajectory the consistency is at the mm level
    ys, vs, _ = savgol_smooth(y, DT)
    assert np.abs(ys[0] + cumulative_trapezoid(vs, dx=DT, initial=0.0) - ys).max() < 3e-3


def test_rows_of_a_2d_array_are_smoothed_independently():
    _, y, _, _ = _trajectory(30.0)
    stacked = np.stack([y, 2.0 * y + 7.0])
    ys, vs, as_ = savgol_smooth(stacked, DT, window=3.1, polyorder=3)
    one = savgol_smooth(y, DT, window=3.1, polyorder=3)
    np.testing.assert_allclose(ys[0], one[0])
    np.testing.assert_allclose(vs[1], 2.0 * one[1])
    np.testing.assert_allclose(as_[1], 2.0 * one[2], atol=1e-9)


def test_short_or_non_finite_input_is_refused():
    with pytest.raises(ValueError, match="shorter than the 21-sample"):
        savgol_smooth(np.arange(10.0), DT)
    y = np.arange(50.0)
    y[3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        savgol_smooth(y, DT)


def test_none_returns_measurements_or_central_differences():
    _, y, v, a = _trajectory(10.0)
    ys, vs, as_ = smooth_positions(y, DT, "none", v=v, a=a)
    np.testing.assert_array_equal(ys, y)
    np.testing.assert_array_equal(vs, v)
    np.testing.assert_array_equal(as_, a)
    assert vs is not v
    _, vs, as_ = smooth_positions(y, DT, "none")
    np.testing.assert_allclose(vs[1:-1], v[1:-1], atol=0.01)
    np.testing.assert_allclose(as_[2:-2], a[2:-2], atol=0.02)
    with pytest.raises(ValueError, match="unknown smoothing method 'spline'"):
        smooth_positions(y, DT, "spline")
    with pytest.raises(TypeError, match="takes no options"):
        smooth_positions(y, DT, "none", window=2.1)


@pytest.mark.skipif(
    importlib.util.find_spec("cpidlm.estimation.kalman_smoother") is None,
    reason="cpidlm.estimation.kalman_smoother is not written yet",
)
def test_kalman_path_smooths_noisy_positions():
    _, y, v, _ = _trajectory(40.0)
    rng = np.random.default_rng(6)
    noisy = y + rng.normal(0.0, 0.2, y.shape)
    ys, vs, as_ = smooth_positions(noisy, DT, "kalman", position_noise=0.2, jerk_noise=1.0)
    assert ys.shape == vs.shape == as_.shape == y.shape
    assert np.sqrt(np.mean((ys - y) ** 2)) < np.sqrt(np.mean((noisy - y) ** 2))
    assert np.sqrt(np.mean((vs - v) ** 2)) < 0.5
    two = smooth_positions(
        np.stack([noisy, noisy]), DT, "kalman", position_noise=0.2, jerk_noise=1.0
    )
    np.testing.assert_allclose(two[0][1], ys)


@pytest.mark.parametrize(("steps", "window", "order"), [(300, 2.1, 3), (21, 2.1, 3), (80, 4.1, 5)])
def test_edges_match_scipy_interp_mode(steps, window, order):
    rng = np.random.default_rng(steps)
    y = np.cumsum(rng.normal(1.0, 0.1, (2, steps)), axis=1)
    n = savgol_window_samples(window, DT, order)
    got = savgol_smooth(y, DT, window=window, polyorder=order)
    for deriv in range(3):
        ref = savgol_filter(y, n, order, deriv=deriv, delta=DT, mode="interp", axis=-1)
        np.testing.assert_allclose(got[deriv], ref, rtol=1e-9, atol=1e-9)
