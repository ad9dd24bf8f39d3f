"""The 5-DOF bicycle model: Jacobians, coast-down physics, integrators."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from cpidlm.estimation.kalman import batched_jacobian
from cpidlm.vehicle.dynamics import derivative, propagate
from cpidlm.vehicle.params import G, TyreParams, VehicleParams

VEH, TYRE = VehicleParams(), TyreParams()
F64 = torch.float64


def _rates(fiala: bool):
    def fn(xu: torch.Tensor) -> torch.Tensor:
        n = xu.shape[0]
        mask = torch.full((n,), fiala)
        dx, a_y = derivative(xu[:, :5], xu[:, 5:], VEH, TYRE.tensor(n), mask)
        return torch.cat([dx, a_y[:, None]], dim=-1)

    return fn


@pytest.mark.parametrize("fiala", [False, True])
def test_jacobian_matches_central_finite_differences(fiala):
    # operating points of the manoeuvre: accelerating, cornering, steering both axles
    xu = torch.tensor(
        [
            [12.0, 0.05, 0.02, 41.0, 40.1, 600.0, 0.01, 0.0],
            [25.0, -0.3, 0.1, 84.0, 83.6, 150.0, 0.03, 0.005],
            [18.0, 0.2, -0.05, 60.5, 60.0, -100.0, -0.02, -0.01],
        ],
        dtype=F64,
    )
    fn = _rates(fiala)
    _, jac = batched_jacobian(fn, xu)
    scale = torch.tensor([0.1, 0.01, 0.001, 0.1, 0.1, 1.0, 1e-4, 1e-4], dtype=F64)
    fd = torch.empty_like(jac)
    for j in range(xu.shape[1]):
        step = torch.zeros_like(xu)
        step[:, j] = 1e-3 * scale[j]
        fd[:, :, j] = (fn(xu + step) - fn(xu - step)) / (2e-3 * scale[j])
    torch.testing.assert_close(jac, fd, rtol=1e-5, atol=1e-5 * float(fd.abs().max()))


def test_coast_down_matches_drag_and_rolling_resistance():
    """No torque, straight ahead: m_eff v' = -(f_r m g + rho C_d A v^2 / 2), with the
    spinning wheels adding I / R^2 to the mass."""
    v0 = np.array([25.0, 15.0])
    x = torch.tensor([[v, 0.0, 0.0, v / VEH.wheel_radius, v / VEH.wheel_radius] for v in v0])
    x = x.to(F64)
    u = torch.zeros(2, 3, dtype=F64)
    n_steps, dt = 10, 0.2
    for _ in range(n_steps):
        x = propagate(x, u, VEH, TYRE.tensor(2), torch.tensor([True, False]), dt, 20)
    m_eff = VEH.mass + (VEH.spin_inertia_f + VEH.spin_inertia_r) / VEH.wheel_radius**2
    v = v0.copy()
    h = 1e-3
    for _ in range(int(round(n_steps * dt / h))):
        v = v - h * (VEH.rolling_resistance * VEH.mass * G + VEH.drag_factor * v * v) / m_eff
    lost_sim = v0 - x[:, 0].numpy()
    np.testing.assert_allclose(lost_sim, v0 - v, rtol=0.01)
    # the lateral states stay at rest and the wheels keep rolling with the body
    assert float(x[:, 1:3].abs().max()) < 1e-12
    slip = x[:, 3].numpy() * VEH.wheel_radius / x[:, 0].numpy() - 1
    assert np.all(np.abs(slip) < 1e-3)


@settings(max_examples=20, deadline=None)
@given(speed=st.floats(5.0, 30.0), steer=st.floats(-0.05, 0.05))
def test_mirror_symmetry_of_the_lateral_dynamics(speed, steer):
    """Steering left is steering right mirrored: vy, r and a_y change sign, the rest not."""
    x = torch.tensor(
        [[speed, 0.1, 0.02, speed / VEH.wheel_radius, speed / VEH.wheel_radius]], dtype=F64
    )
    u = torch.tensor([[200.0, steer, 0.3 * steer]], dtype=F64)
    flip = torch.tensor([1.0, -1.0, -1.0, 1.0, 1.0], dtype=F64)
    uflip = torch.tensor([1.0, -1.0, -1.0], dtype=F64)
    for fiala in (False, True):
        mask = torch.tensor([fiala])
        dx, a_y = derivative(x, u, VEH, TYRE.tensor(1), mask)
        dxm, a_ym = derivative(x * flip, u * uflip, VEH, TYRE.tensor(1), mask)
        torch.testing.assert_close(dxm, dx * flip, rtol=1e-10, atol=1e-10)
        torch.testing.assert_close(a_ym, -a_y, rtol=1e-10, atol=1e-12)


@pytest.mark.slow
def test_semi_implicit_integration_agrees_with_fine_rk4():
    """The default scheme at the filter's 5 ms step against RK4 at 0.5 ms over an
    accelerating, turning second."""
    x0 = torch.tensor([[12.0, 0.0, 0.0, 60.0, 60.0]] * 2, dtype=F64)
    u = torch.tensor([[400.0, 0.03, 0.0]] * 2, dtype=F64)
    mask = torch.tensor([False, True])
    a, b = x0.clone(), x0.clone()
    for _ in range(25):
        a = propagate(a, u, VEH, TYRE.tensor(2), mask, 0.02, 4, "semi_implicit")
        b = propagate(b, u, VEH, TYRE.tensor(2), mask, 0.02, 40, "rk4")
    # well inside the sensor noise (0.19 m/s, 1.9 rad/s std)
    assert float((a[:, 0] - b[:, 0]).abs().max()) < 0.02
    assert float((a[:, 1:3] - b[:, 1:3]).abs().max()) < 2e-3
    assert float((a[:, 3:] - b[:, 3:]).abs().max()) < 0.1
