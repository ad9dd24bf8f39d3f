"""Linear and Fiala tyres: agreement at small slip, friction limit, smoothness."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from cpidlm.vehicle.params import TyreParams, VehicleParams
from cpidlm.vehicle.tyres import fiala_forces, linear_forces, slips

TYRE = TyreParams()
FZ = VehicleParams().static_loads[0]
F64 = torch.float64
CX, CY = torch.tensor(TYRE.cx_f, dtype=F64), torch.tensor(TYRE.cy_f, dtype=F64)
MU_S, MU_D = torch.tensor(TYRE.mu_static, dtype=F64), torch.tensor(TYRE.mu_dynamic, dtype=F64)


def _fiala(kappa, tan_alpha):
    k = torch.as_tensor(kappa, dtype=torch.float64)
    t = torch.as_tensor(tan_alpha, dtype=torch.float64)
    return fiala_forces(k, t, FZ, CX, CY, MU_S, MU_D)


@settings(max_examples=200, deadline=None)
@given(kappa=st.floats(-2e-3, 2e-3), tan_alpha=st.floats(-2e-3, 2e-3))
def test_fiala_and_linear_agree_at_small_slip(kappa, tan_alpha):
    fx, fy = _fiala(kappa, tan_alpha)
    lx, ly = linear_forces(
        torch.tensor(kappa, dtype=F64), torch.tensor(tan_alpha, dtype=F64), CX, CY
    )
    # below the critical slip the longitudinal force is exactly linear
    assert float(fx) == pytest.approx(float(lx), rel=1e-12, abs=1e-9)
    # lateral: 1 - H^3 ~ 3 (1 - H), a relative deviation of at most |tan a| / t_sat
    t_sat = 3 * TYRE.mu_dynamic * FZ / TYRE.cy_f
    assert abs(float(fy) - float(ly)) <= abs(float(ly)) * (abs(tan_alpha) / t_sat + 1e-5) + 1e-9


@settings(max_examples=200, deadline=None)
@given(kappa=st.floats(-1.0, 1.0), tan_alpha=st.floats(-2.0, 2.0))
def test_fiala_forces_never_exceed_the_friction_limit(kappa, tan_alpha):
    fx, fy = _fiala(kappa, tan_alpha)
    limit = TYRE.mu_static * FZ
    assert abs(float(fx)) <= limit * (1 + 1e-12)
    assert abs(float(fy)) <= limit * (1 + 1e-12)
    # forces oppose the slip: drive slip pushes forward, slip angle pushes back
    assert float(fx) * kappa >= 0 and float(fy) * tan_alpha <= 0


def test_fiala_saturates_at_sliding_friction_and_is_continuous_at_the_kinks():
    fx, fy = _fiala([1.0, -1.0], [0.0, 0.0])
    # F_m - F_m^2 / (4 |kappa| C_x): within 1 % of the sliding limit at full slip
    torch.testing.assert_close(
        fx.abs(), torch.full((2,), TYRE.mu_dynamic * FZ, dtype=F64), rtol=0.01, atol=0.0
    )
    _, fy = _fiala([0.0], [1.5])
    assert float(fy) == pytest.approx(-TYRE.mu_dynamic * FZ)
    # both branches meet with equal value and slope at the critical longitudinal slip
    mu = TYRE.mu_static - (TYRE.mu_static - TYRE.mu_dynamic) * 0.0068
    k_crit = mu * FZ / (2 * TYRE.cx_f)
    eps = 1e-7
    lo, hi = _fiala([k_crit - eps, k_crit + eps], [0.0, 0.0])[0]
    assert float(hi - lo) == pytest.approx(TYRE.cx_f * 2 * eps, rel=0.02)


def test_fiala_gradients_match_finite_differences():
    rng = np.random.default_rng(0)
    kappa = torch.tensor(rng.uniform(-0.05, 0.05, 8), requires_grad=True)  # float64
    tan_alpha = torch.tensor(rng.uniform(-0.1, 0.1, 8), requires_grad=True)

    def forces(k, t):
        return torch.cat(_fiala(k, t))

    assert torch.autograd.gradcheck(forces, (kappa, tan_alpha), eps=1e-7, atol=1e-5, rtol=1e-4)


def test_slips_of_a_free_rolling_and_a_sliding_wheel():
    u_w = torch.tensor([20.0, 20.0, 0.0], dtype=torch.float64)
    l_w = torch.tensor([0.0, -2.0, 0.0], dtype=torch.float64)
    omega = torch.tensor([20.0 / 0.3, 0.0, 0.0], dtype=torch.float64)
    kappa, tan_alpha = slips(u_w, l_w, omega, 0.3, 1.0)
    torch.testing.assert_close(kappa, torch.tensor([0.0, -1.0, 0.0], dtype=torch.float64))
    torch.testing.assert_close(tan_alpha, torch.tensor([0.0, -0.1, 0.0], dtype=torch.float64))
