"""The Gipps follower: one decision by hand, equilibrium, linear speed between decisions."""

import numpy as np
import pytest

from cpidlm.drivers.gipps import gipps_equilibrium_gap, gipps_follower, gipps_next_speed

# a, b, V, tau, s0, b_hat
P = np.array([[2.0, 3.0, 30.0, 1.0, 2.0, 3.0]])


def test_one_decision_by_hand():
    # v_free = 10 + 2.5 * 2 * 1 * (1 - 1/3) * sqrt(0.025 + 1/3) = 11.99536...
    v_free = 10 + 5 * (2 / 3) * np.sqrt(0.025 + 1 / 3)
    # gap 15 m: 9 + 3 (2 (15 - 2) - 10 + 64 / 3) = 121, v_safe = -3 + 11 = 8 (binds)
    assert gipps_next_speed(np.array([10.0]), np.array([8.0]), np.array([15.0]), P)[0] == (
        pytest.approx(8.0, abs=1e-12)
    )
    # gap 100 m: v_safe = -3 + sqrt(631) = 22.1 > v_free, the free term binds
    assert gipps_next_speed(np.array([10.0]), np.array([8.0]), np.array([100.0]), P)[0] == (
        pytest.approx(v_free, abs=1e-12)
    )
    # no real root (far too close): a full stop
    assert gipps_next_speed(np.array([10.0]), np.array([0.0]), np.array([0.5]), P)[0] == 0.0


def test_equilibrium_gap_keeps_a_follower_behind_a_constant_leader():
    p = P.copy()
    p[0, 2] = 1e3  # V far above: the safe term alone sets the equilibrium
    v = 12.0
    gap0 = gipps_equilibrium_gap(np.array([v]), p)
    assert gap0[0] == pytest.approx(2.0 + 1.5 * v * 1.0)
    lead_x = 200 + v * 0.1 * np.arange(300)
    x, vf, gap = gipps_follower(p, lead_x[None], np.full((1, 300), v), gap0, np.array([v]), 4.5)
    np.testing.assert_allclose(vf, v, atol=1e-9)
    np.testing.assert_allclose(gap, gap0[0], atol=1e-8)


def test_speed_is_linear_between_decisions_and_reaches_the_decided_speed():
    lead_v = np.full((1, 40), 8.0)
    lead_x = 100 + np.cumsum(lead_v, axis=1) * 0.1
    x, v, gap = gipps_follower(P, lead_x, lead_v, np.array([15.0]), np.array([10.0]), 4.5, 0.1)
    target = gipps_next_speed(np.array([10.0]), np.array([8.0]), np.array([15.0]), P)[0]
    assert v[0, 10] == pytest.approx(target, abs=1e-12)  # tau = 1 s = 10 steps
    np.testing.assert_allclose(np.diff(v[0, :11]), (target - 10.0) / 10, atol=1e-12)
    np.testing.assert_allclose(np.diff(x[0]), 0.5 * (v[0, 1:] + v[0, :-1]) * 0.1, atol=1e-12)


def test_reaction_time_off_the_grid_is_rejected():
    p = P.copy()
    p[0, 3] = 0.55
    with pytest.raises(ValueError, match="multiple of dt"):
        gipps_follower(p, np.zeros((1, 5)), np.zeros((1, 5)), np.array([10.0]), np.zeros(1), 4.5)
