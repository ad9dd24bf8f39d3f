import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from cpidlm.physics.idm import (
    PARAM_NAMES,
    IDMBounds,
    equilibrium_gap,
    idm_acceleration,
    params_tensor,
)
from cpidlm.physics.rollout import euler_step

BOUNDS = IDMBounds()
LOW, HIGH = BOUNDS.low_numpy(), BOUNDS.high_numpy()


def test_free_road_start_from_standstill_gives_a_max():
    p = params_tensor(30.0, 1.5, 1.3, 2.0, 2.0, dtype=torch.float64)
    a = idm_acceleration(torch.tensor(0.0), torch.tensor(0.0), torch.tensor(1e4), p)
    assert a.item() == pytest.approx(1.3 * (1 - (2.0 / 1e4) ** 2 - 1e-24), rel=1e-6)


def test_textbook_value_in_interaction():
    # v=20, v_lead=15, s=30, v0=30, T=1.5, a=1, b=2, s0=2: s* = 2 + 30 + 100/(2 sqrt 2)
    p = params_tensor(30.0, 1.5, 1.0, 2.0, 2.0, dtype=torch.float64)
    a = idm_acceleration(torch.tensor(20.0), torch.tensor(15.0), torch.tensor(30.0), p)
    s_star = 2 + 30 + 20 * 5 / (2 * np.sqrt(2.0))
    assert a.item() == pytest.approx(1 - (20 / 30) ** 4 - (s_star / 30) ** 2, rel=1e-6)


def test_equilibrium_gap_gives_zero_acceleration():
    p = params_tensor(30.0, 1.2, 1.0, 2.0, 2.0, dtype=torch.float64)
    v = torch.linspace(1.0, 25.0, 20, dtype=torch.float64)
    gap = equilibrium_gap(v, v, p)
    a = idm_acceleration(v, v, gap, p)
    assert a.abs().max().item() < 1e-3  # only the softplus smoothing of max(0, .) remains


def test_bounded_maps_roundtrip_and_stay_inside():
    raw = torch.linspace(-30, 30, 61, dtype=torch.float64)[:, None].repeat(1, 5)
    params = BOUNDS.to_params(raw)
    assert bool(BOUNDS.contains(params).all())
    mid = torch.tensor(LOW + 0.3 * (HIGH - LOW))
    assert torch.allclose(BOUNDS.to_params(BOUNDS.to_raw(mid)), mid, atol=1e-9)
    assert not bool(BOUNDS.contains(torch.tensor(LOW - 0.01)))


def test_gradcheck_idm_float64():
    torch.manual_seed(0)
    v = (torch.rand(6, dtype=torch.float64) * 30 + 0.5).requires_grad_()
    v_lead = (torch.rand(6, dtype=torch.float64) * 30).requires_grad_()
    gap = (torch.rand(6, dtype=torch.float64) * 40 + 0.05).requires_grad_()
    raw = torch.randn(6, 5, dtype=torch.float64)
    params = BOUNDS.to_params(raw).requires_grad_()
    assert torch.autograd.gradcheck(
        lambda *a: idm_acceleration(*a), (v, v_lead, gap, params), eps=1e-6, atol=1e-5
    )


unit = st.floats(0.0, 1.0, allow_nan=False)


@pytest.mark.slow
@settings(max_examples=1000, deadline=None)
@given(
    v=st.floats(0.0, 40.0),
    v_lead=st.floats(0.0, 40.0),
    gap=st.one_of(st.just(0.0), st.floats(0.0, 1.0), st.floats(0.0, 300.0)),
    u=st.tuples(unit, unit, unit, unit, unit),
    dt=st.sampled_from([0.1, 0.5, 1.0]),
)
def test_no_nan_inf_no_negative_speed_any_state_any_params(v, v_lead, gap, u, dt):
    params = torch.tensor(LOW + (HIGH - LOW) * np.array(u), dtype=torch.float32)
    for dtype in (torch.float32, torch.float64):
        p = params.to(dtype).requires_grad_()
        vt = torch.tensor(v, dtype=dtype, requires_grad=True)
        a = idm_acceleration(
            vt, torch.tensor(v_lead, dtype=dtype), torch.tensor(gap, dtype=dtype), p
        )
        assert torch.isfinite(a).all()
        assert a.item() <= p[2].item() + 1e-5  # never above a_max
        grad_p, grad_v = torch.autograd.grad(a, (p, vt))
        assert torch.isfinite(grad_p).all() and torch.isfinite(grad_v).all()
        _, v_next, a_applied = euler_step(
            torch.tensor(0.0, dtype=dtype), vt.detach(), a.detach(), dt
        )
        assert v_next.item() >= 0.0
        assert torch.isfinite(a_applied).all()


def test_param_names_order():
    assert PARAM_NAMES == ("v0", "T", "a_max", "b", "s0")


def test_precomputed_terms_give_the_same_acceleration_bit_for_bit():
    from cpidlm.physics.idm import idm_terms

    gen = torch.Generator().manual_seed(0)
    params = IDMBounds().low() + torch.rand(4, 3, 6, 5, generator=gen) * (
        IDMBounds().high() - IDMBounds().low()
    )
    v, v_lead = 30 * torch.rand(4, 3, 6, generator=gen), 30 * torch.rand(4, 3, 6, generator=gen)
    gap = 40 * torch.rand(4, 3, 6, generator=gen) - 2.0
    direct = idm_acceleration(v, v_lead, gap, params)
    assert torch.equal(idm_acceleration(v, v_lead, gap, idm_terms(params)), direct)
    per_step = idm_terms(params).unbind(2)  # one set of terms per step, as the rollout uses
    for t, terms in enumerate(per_step):
        step = idm_acceleration(v[:, :, t], v_lead[:, :, t], gap[:, :, t], terms)
        assert torch.equal(step, direct[:, :, t])
