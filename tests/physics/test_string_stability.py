"""The IDM's linear string stability: the partials against their closed forms, and the
criterion against a simulated platoon."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from cpidlm.physics.rollout import simulate_followers
from cpidlm.physics.string_stability import idm_string_stability


@settings(max_examples=40, deadline=None)
@given(
    v0=st.floats(10.0, 35.0), T=st.floats(0.5, 2.5), a=st.floats(0.3, 3.0),
    b=st.floats(0.5, 4.0), s0=st.floats(1.0, 4.0), frac=st.floats(0.05, 0.9),
)  # fmt: skip
def test_partials_are_the_closed_forms(v0, T, a, b, s0, frac):
    v = frac * v0
    point = idm_string_stability(torch.tensor([v0, T, a, b, s0], dtype=torch.float64), v)
    s_star = s0 + v * T
    s = s_star / np.sqrt(1 - (v / v0) ** 4)
    assert float(point.gap) == pytest.approx(s, rel=1e-9)
    assert float(point.f_s) == pytest.approx(2 * a * s_star**2 / s**3, rel=1e-2)
    assert float(point.f_dv) == pytest.approx(a * s_star * v / (np.sqrt(a * b) * s**2), rel=1e-2)
    f_v = -a * (4 * v**3 / v0**4 + 2 * s_star * T / s**2)
    # the project's IDM smooths max(0, .) and the gap floor: up to 1 % at gaps near 1 m
    assert float(point.f_v) == pytest.approx(f_v, rel=1e-2)
    f_s, f_dv = 2 * a * s_star**2 / s**3, a * s_star * v / (np.sqrt(a * b) * s**2)
    terms = (0.5 * f_v**2, -f_dv * f_v, -f_s)
    scale = sum(abs(x) for x in terms)
    assert float(point.margin) == pytest.approx(sum(terms), abs=1e-2 * scale)


def _upstream_growth(params, v, n=40, dt=0.1):
    """Peak speed deviation of the last follower over the first's, after the leader of a
    platoon in equilibrium at v slows by 0.5 m/s for 2 s."""
    point = idm_string_stability(torch.tensor(params), v)
    t = np.arange(0, 200.0, dt)
    lead_v = v - 0.5 * ((t > 5) & (t < 7))
    lead_x = 500.0 * n + np.concatenate([[0.0], np.cumsum(0.5 * (lead_v[1:] + lead_v[:-1]) * dt)])
    spacing = float(point.gap) + 5.0
    x0 = lead_x[0] - spacing * np.arange(1, n + 1)
    _, vs = simulate_followers(np.array(params), lead_x[None], lead_v[None], x0[None],
                               np.full((1, n), v), np.full(n + 1, 5.0), dt)  # fmt: skip
    dev = np.abs(vs[0] - v).max(axis=1)
    return float(point.margin), dev[-1] / dev[0]


def test_the_criterion_predicts_a_simulated_platoon():
    # Treiber's highway IDM with a small a_max: string unstable at moderate speed
    margin, growth = _upstream_growth([33.3, 1.6, 0.5, 3.0, 2.0], 10.0)
    assert margin < 0 and growth > 1.5
    # a quick, gentle driver is stable there
    margin, growth = _upstream_growth([33.3, 1.6, 2.5, 1.5, 2.0], 10.0)
    assert margin > 0 and growth < 1.0


def test_shapes_broadcast_and_speeds_are_checked():
    params = torch.tensor([[30.0, 1.2, 1.0, 1.5, 2.0], [20.0, 0.8, 0.3, 2.0, 1.5]])
    speeds = torch.tensor([[2.0], [5.0], [10.0]])  # (3, 1) x (2, 5) -> (3, 2)
    point = idm_string_stability(params, speeds)
    assert point.margin.shape == (3, 2) and point.stable.dtype == torch.bool
    with pytest.raises(ValueError, match="v0"):
        idm_string_stability(params, 25.0)
