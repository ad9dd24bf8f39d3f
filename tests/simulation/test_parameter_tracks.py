"""Closed-loop IDM followers with time-varying parameters: the known-estimate lookup, no
look-ahead, padding, and agreement with the closed-loop simulation of a constant IDM."""

import numpy as np
import pytest

from cpidlm.simulation.closed_loop import simulate_closed_loop
from cpidlm.simulation.parameter_tracks import PairRecording, known_parameters, rollout_tracks
from cpidlm.simulation.predictors import ConstantIDM
from tests.conftest import make_platoon

IDM = np.array([25.0, 1.2, 1.5, 2.0, 2.0])


def _wave_pair(steps: int, pid: str, seed: int = 0):
    """A pair: leader on a speed wave, follower the leader shifted back 20 m at 0.9 its speed."""
    p = make_platoon(n_vehicles=2, steps=steps, speed=10.0, pid=pid)
    t = np.arange(steps) * p.dt
    v = 10 + 3 * np.sin(2 * np.pi * t / (15 + seed))
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * p.dt)])
    p.v[0], p.x[0] = v, 100 + x
    p.v[1], p.x[1] = 0.9 * v, 80 + 0.9 * x
    p.a[:] = np.gradient(p.v, p.dt, axis=1)
    return p


def test_known_parameters_take_the_last_estimate_at_or_before_each_sample():
    obs = np.array([[0, 3, 5]])
    theta = np.arange(3 * 5, dtype=float).reshape(1, 3, 5)  # guess, after obs 1, after obs 2
    known = known_parameters(obs, theta, 8)
    np.testing.assert_array_equal(known[0, :, 0], [0, 0, 0, 5, 5, 10, 10, 10])


def test_a_later_estimate_never_reaches_earlier_simulated_samples():
    pair = _wave_pair(200, "a")
    rec = PairRecording.from_pairs([pair])
    start, change = 40, 30  # the parameters change at sample start + change
    params = np.broadcast_to(IDM, (1, 200, 5)).copy()
    base = rollout_tracks(rec, params, np.array([start]))
    params[:, start + change :, 2] = 4.0  # a_max from sample start + change on
    moved = rollout_tracks(rec, params, np.array([start]))
    # step k -> k + 1 uses the parameters of sample k: columns 0..change are unchanged
    np.testing.assert_array_equal(moved.speed[:, : change + 1], base.speed[:, : change + 1])
    assert np.abs(moved.speed[:, change + 1] - base.speed[:, change + 1]).max() > 1e-6


def test_padded_pairs_match_their_own_simulation_and_the_constant_idm_closed_loop():
    pairs = [_wave_pair(150, "short", 0), _wave_pair(260, "long", 3)]
    rec = PairRecording.from_pairs(pairs)
    start = np.array([60, 100])
    both = rollout_tracks(rec, np.stack([IDM, IDM]), start)
    for i, p in enumerate(pairs):
        alone = rollout_tracks(PairRecording.from_pairs([p]), IDM[None], start[i : i + 1])
        assert both.speed_rmse[i] == pytest.approx(alone.speed_rmse[0], rel=1e-12)
        assert both.gap_rmse[i] == pytest.approx(alone.gap_rmse[0], rel=1e-12)
        # the package's window-based closed loop (float32) with the same IDM
        res = simulate_closed_loop(ConstantIDM(IDM, dt=p.dt), p, warmup=int(start[i]) + 1)
        err = res.errors().loc["all"]
        assert both.speed_rmse[i] == pytest.approx(err["speed_rmse"], rel=1e-3)
        assert both.gap_rmse[i] == pytest.approx(err["gap_rmse"], rel=1e-3)
        assert both.mask[i].sum() == p.n_steps - 1 - start[i]


def test_a_start_without_a_simulated_sample_is_rejected():
    rec = PairRecording.from_pairs([_wave_pair(100, "a")])
    with pytest.raises(ValueError, match="start"):
        rollout_tracks(rec, IDM[None], np.array([99]))
