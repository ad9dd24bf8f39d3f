"""Pair helpers of the driver studies: the fast stretches of a recording."""

import numpy as np

from cpidlm.data.platoon import Platoon
from cpidlm.drivers.pairs import fast_segments


def _pair(follower_speed: np.ndarray) -> Platoon:
    v = np.stack([follower_speed + 0.5, follower_speed])
    x = np.cumsum(v, axis=1) * 0.1 + np.array([[25.0], [0.0]])
    return Platoon("p", ("l", "f"), x, v, np.zeros_like(v), np.array([4.5, 4.5]), 0.1, t0=2.0)


def test_fast_segments_keep_long_stretches_at_or_above_the_speed():
    speed = np.concatenate([np.full(120, 8.0), np.full(50, 2.0), np.full(30, 6.0),
                            np.full(40, 1.0), np.full(150, 5.0)])  # fmt: skip
    pair = _pair(speed)
    segments = fast_segments(pair, 5.0, 100)
    assert [s.n_steps for s in segments] == [120, 150]  # the 30-sample stretch is too short
    assert all((s.v[1] >= 5.0).all() for s in segments)
    assert segments[1].t0 == 2.0 + (120 + 50 + 30 + 40) * 0.1  # times stay those recorded
    np.testing.assert_array_equal(segments[0].x, pair.x[:, :120])
    assert [s.n_steps for s in fast_segments(pair, 5.0, 20)] == [120, 30, 150]
    assert fast_segments(pair, 0.0, 100) == [pair]
    assert fast_segments(pair, 9.0, 10) == []
