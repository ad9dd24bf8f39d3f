"""Noise study of the IDM parameter EKF: the measured data, the filter per setting, and
convergence on synthetic followers with small noise (leaders need no real data here)."""

import numpy as np
import pytest

from cpidlm.drivers.ekf_noise import (
    NoiseSetting,
    filter_config,
    measured,
    noise_study,
    simulate_followers,
)
from cpidlm.estimation.ekf import EKFConfig
from cpidlm.estimation.ekf_offline import observation_indices, run_ekf


def _wave_leaders(n: int, steps: int):
    t = np.arange(steps) * 0.1
    v = np.stack([np.maximum(9 + 5 * np.sin(2 * np.pi * t / (30 + 7 * i))
                             + 2 * np.sin(2 * np.pi * t / 11), 0) for i in range(n)])  # fmt: skip
    steps = np.cumsum(0.5 * (v[:, 1:] + v[:, :-1]) * 0.1, axis=1)
    x = 300 + np.concatenate([np.zeros((n, 1)), steps], axis=1)
    return x, v


def test_measured_data_is_exact_without_noise_and_has_the_stated_std():
    x, v = _wave_leaders(2, 2000)
    rec, _ = simulate_followers("idm", x, v, np.random.default_rng(0))
    v_f, v_l, gap = measured(rec, 0.0, 0.0, np.random.default_rng(1))
    np.testing.assert_array_equal(v_f, rec.follower_v)
    np.testing.assert_array_equal(gap, rec.gap)
    v_f, v_l, gap = measured(rec, 0.2, 0.3, np.random.default_rng(1))
    assert np.std(v_l - rec.leader_v) == pytest.approx(0.2, rel=0.05)
    assert np.std(gap - rec.gap) == pytest.approx(0.3 * np.sqrt(2), rel=0.05)


def test_the_observation_std_grows_with_the_speed_noise():
    base = EKFConfig(observation_std=0.03)
    assert filter_config(base, 0.0).observation_std == pytest.approx(0.03)
    assert filter_config(base, 0.1).observation_std == pytest.approx(np.hypot(0.03, 0.1 * 2**0.5))
    assert filter_config(base, 0.0, 0.01).process_std == 0.01
    assert filter_config(base, 0.0, None, 0.1).observation_std == pytest.approx(0.1)


@pytest.mark.slow
def test_ekf_on_a_synthetic_idm_follower_with_small_speed_noise_converges():
    x, v = _wave_leaders(3, 3200)
    rec, true = simulate_followers("idm", x, v, np.random.default_rng(2))
    v_f, v_l, gap = measured(rec, 0.02, 0.0, np.random.default_rng(3))
    idx = observation_indices(3200, 3, 0.5)[:, :500]
    config = filter_config(EKFConfig(), 0.02)
    hist = run_ekf(v_f, v_l, gap, idx, np.clip(true * 1.3, 0.2, 30.0), config)
    rel = np.abs(hist.theta[:, -1] - true) / true
    assert rel[:, 1].max() < 0.05 and rel[:, 2].max() < 0.10, rel  # T and a_max


@pytest.mark.slow
def test_noise_study_rows_degrade_with_noise_and_gipps_is_judged_against_its_best_fit():
    x, v = _wave_leaders(1, 400)
    profiles = [row for row in v] + [v[0, ::-1]]
    table = noise_study(
        profiles,
        [NoiseSetting("clean"), NoiseSetting("speed", speed_noise=0.3),
         NoiseSetting("gipps", follower="gipps")],
        EKFConfig(), n_trials=6, n_observations=200, converge_by=150, min_speed_std=0.0,
        calibration={"n_design": 16, "n_starts": 1, "max_iter": 5},
    )  # fmt: skip
    assert list(table.index) == ["clean", "speed", "gipps"]
    assert table.loc["clean", "reference_speed_rmse_median_m/s"] == 0.0  # the truth itself
    assert table.loc["gipps", "reference_speed_rmse_median_m/s"] > 0.0  # an IDM fit of Gipps
    assert table.loc["clean", "fit_converged"] >= table.loc["speed", "fit_converged"]
    assert table["n"].eq(6).all()
