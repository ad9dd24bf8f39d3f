"""The vehicle EKF: observation Jacobian, matched filter beats its sensors, adaptive
filter identifies the tyre."""

import numpy as np
import pytest
import torch

from cpidlm.estimation.kalman import batched_jacobian
from cpidlm.vehicle.closed_loop import (
    Cell,
    Trajectories,
    derived_measurements,
    simulate,
)
from cpidlm.vehicle.filter import PARTIAL, FilterModel, VehicleEKF, channel_mask
from cpidlm.vehicle.manoeuvre import Manoeuvre
from cpidlm.vehicle.params import TyreParams, VehicleParams
from tests.vehicle.settings import NOISE, filter_settings, t64

F64 = torch.float64
VEH, TYRE = VehicleParams(), TyreParams()


_t = t64


SETTINGS = filter_settings(
    adapt=("mu",),
    adapt_initial=_t(2.5),
    adapt_initial_var=_t(0.5),
    adapt_process_var=_t(1e-7),
)


def test_observation_jacobian_matches_autograd_and_finite_differences():
    model = FilterModel(VEH, TYRE.tensor(2), torch.tensor([True, False]), adapt=("cy_f", "mu"))
    z = _t(20.0, 0.1, 0.08, 67.5, 66.9, 0.1, -0.2).expand(2, 7).clone()
    u = _t(200.0, 0.02, 0.004).expand(2, 3).clone()
    h, jac, du = model.observe_with_jacobian(z, u)
    h_ref, jac_ref = batched_jacobian(model.observe, z, u)
    torch.testing.assert_close(h, h_ref)
    torch.testing.assert_close(jac, jac_ref)
    eps = 1e-6
    fd = torch.stack(
        [
            (model.observe(z + eps * e, u) - model.observe(z - eps * e, u)) / (2 * eps)
            for e in torch.eye(7, dtype=F64)
        ],
        dim=-1,
    )
    torch.testing.assert_close(jac, fd, rtol=1e-5, atol=1e-6)
    fd_u = torch.stack(
        [
            (model.observe(z, u + eps * e)[:, -1] - model.observe(z, u - eps * e)[:, -1])
            / (2 * eps)
            for e in torch.eye(3, dtype=F64)
        ],
        dim=-1,
    )
    torch.testing.assert_close(du, fd_u, rtol=1e-5, atol=1e-6)


def test_channel_mask_and_unmeasured_channels_leave_the_estimate_alone():
    mask = channel_mask(PARTIAL, 1)
    assert mask.tolist() == [[False, False, True, True, True, True]]
    with pytest.raises(KeyError):
        channel_mask(("speed",), 1)
    model = FilterModel(VEH, TYRE.tensor(1), torch.tensor([True]))
    x0 = _t(20.0, 0.0, 0.0, 20 / VEH.wheel_radius, 20 / VEH.wheel_radius)[None]
    ekf = VehicleEKF(
        model,
        x0,
        _t(0.01, 0.01, 1e-4, 1, 1),
        _t(*[1e-3] * 5),
        _t(10, 1e-4, 0),
        NOISE.measurement_var,
        channel_mask(("vx",), 1),
    )
    y = torch.cat([x0, torch.zeros(1, 1, dtype=F64)], -1)
    y_wild = y.clone()
    y_wild[0, 1:] += 100.0  # channels the filter does not use
    out = ekf.correct(y_wild, torch.zeros(1, 3, dtype=F64))
    torch.testing.assert_close(out.innovation[0, 1:], torch.zeros(5, dtype=F64))
    torch.testing.assert_close(ekf.x, x0)


def _errors(cells, manoeuvre, **kwargs):
    traj = simulate(
        cells, VEH, TYRE, manoeuvre, NOISE, SETTINGS, dt=0.02, plant_substeps=4, **kwargs
    )
    meas = derived_measurements(traj, cells, VEH)
    return traj, ((meas - traj.true) ** 2).mean(1), ((traj.estimate - traj.true) ** 2).mean(1)


@pytest.mark.slow
def test_matched_filter_error_is_below_the_measurement_error():
    cells = [Cell("C", 1), Cell("A", 2), Cell("D", 4)]
    _, meas, est = _errors(cells, Manoeuvre(duration=1.6))
    # every state but the yaw rate (measured almost exactly) at least 3x below the sensors
    direct = [0, 1]
    assert np.all(est[direct][:, [0, 1, 3, 4]] < meas[direct][:, [0, 1, 3, 4]] / 3)
    assert np.all(est[direct, 2] < 1.1 * meas[direct, 2])
    # the indirect environment: its derived vx (wheel spins) is much worse than its estimate
    assert est[2, 0] < meas[2, 0] / 3 and np.all(est[2, 3:] < meas[2, 3:] / 3)


@pytest.mark.slow
def test_adaptive_filter_identifies_the_tyre_on_the_mismatched_subset():
    """Fiala plant, filter started from a near-linear tyre (friction x 2.5): a steady
    right turn at 25 m/s identifies the friction."""
    manoeuvre = Manoeuvre(duration=12.0, initial_speed=25.0, turn_start=1.0, disturbance=())
    cells = [Cell("C", 3), Cell("C", 3, adaptive=True)]
    traj, meas, est = _errors(cells, manoeuvre, filter_substeps=4)
    scale = traj.tyre_scale[1, -1]
    np.testing.assert_allclose(scale, 1.0, atol=0.15)
    assert abs(float(traj.tyre_scale[1, 0, 0]) - 2.5) < 1e-12  # it did move there
    assert np.all(est[1] < meas[1])
    # the plain linear filter on the same plant does worse in the lateral velocity
    assert est[1, 1] < est[0, 1]


def test_transition_jacobians_match_finite_differences():
    """F and G of the prediction step are the step's own derivatives (through the
    integrator's sub-steps), for linear and Fiala filters with a tyre scale."""
    model = FilterModel(
        VEH, TYRE.tensor(2), torch.tensor([True, False]), 0.02, 4, adapt=("cy_f", "mu")
    )
    z = _t(20.0, 0.1, 0.08, 101.5, 100.4, 0.1, -0.2).expand(2, 7).clone()
    u = _t(200.0, 0.02, 0.004).expand(2, 3).clone()
    z_next, f, g = model.linearised_transition(z, u)
    torch.testing.assert_close(z_next, model.transition(z, u))
    eps = 1e-6
    fd_z = torch.stack(
        [
            (model.transition(z + eps * e, u) - model.transition(z - eps * e, u)) / (2 * eps)
            for e in torch.eye(7, dtype=F64)
        ],
        dim=-1,
    )
    fd_u = torch.stack(
        [
            (model.transition(z, u + eps * e) - model.transition(z, u - eps * e)) / (2 * eps)
            for e in torch.eye(3, dtype=F64)
        ],
        dim=-1,
    )
    torch.testing.assert_close(f, fd_z, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(g, fd_u, rtol=1e-5, atol=1e-6)


def test_a_wheel_started_off_its_slip_does_not_move_the_friction_estimate():
    """An adaptive filter started with a front-spin error (1 rad/s, its initial standard
    deviation) on a straight run, its tyre well inside the linear range (friction x 2.5):
    the wheel relaxes to its slip within a millisecond, so the step carries no friction
    information and one predict/correct leaves the friction log-scale where it was."""
    model = FilterModel(VEH, TYRE.tensor(1), torch.tensor([True]), 0.02, 4, adapt=("mu",))
    speed, slip = 10.0, 467.0 / VEH.wheel_radius / TYRE.cx_f  # its own equilibrium slip
    true = _t(speed, 0.0, 0.0, speed * (1 + slip) / VEH.wheel_radius, speed / VEH.wheel_radius)
    start = true + _t(0.0, 0.0, 0.0, 1.0, 0.0)
    log_mu = float(np.log(2.5))
    ekf = VehicleEKF(
        model,
        start[None],
        _t(0.01, 0.01, 1e-4, 1.0, 1.0),
        SETTINGS.process_var,
        SETTINGS.input_var,
        SETTINGS.measurement_var,
        channel_mask(PARTIAL, 1),
        param0=_t(log_mu)[None],
        param_var0=0.5,
        param_process_var=1e-7,
    )
    u = _t(467.0, 0.0, 0.0)[None]
    ekf.predict(u)
    ekf.correct(torch.cat([true, _t(0.0)])[None], u)
    assert abs(float(ekf.z[0, -1]) - log_mu) < 0.005


def test_indirect_speed_comes_from_the_undriven_rear_wheel():
    """The indirect environments' derived speed is R omega_r: a spinning front wheel does
    not enter it; the direct environment's speed is its sensor's."""
    k = 5
    time = 0.02 * np.arange(k + 1)
    true = np.zeros((2, k + 1, 5))
    true[..., 0] = 20.0
    true[..., 3] = 30.0 / VEH.wheel_radius  # the front wheel spins 10 m/s above the car
    true[..., 4] = 20.0 / VEH.wheel_radius
    measured = np.concatenate([true, np.zeros((2, k + 1, 1))], axis=-1)
    measured[..., 0] = 19.0  # the direct speed sensor's reading
    traj = Trajectories(
        time, true, measured, true.copy(), np.zeros((2, k, 3)), np.full((2, k + 1, 1), np.nan)
    )
    out = derived_measurements(traj, [Cell("D", 3), Cell("C", 3)], VEH)
    np.testing.assert_allclose(out[0, :, 0], 20.0)
    np.testing.assert_allclose(out[1, :, 0], 19.0)
    np.testing.assert_allclose(out[0, :, 1], 0.0, atol=1e-12)  # a_y = vx r = 0: no drift
