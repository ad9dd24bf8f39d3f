"""The one ARX model: lags, least squares, simulation, closed-loop regressor consistency."""

import numpy as np
import pytest
import torch

from cpidlm.data.errors import DataError
from cpidlm.drivers.arx import (
    ARXModel,
    ARXStructure,
    build_regressors,
    channels,
    driver_series,
    least_squares,
    regressor_from_buffers,
)
from tests.conftest import make_platoon


def _known_system(theta, structure, n=400, seed=0):
    """Outputs of a known ARX driven by random smooth inputs (noise-free)."""
    rng = np.random.default_rng(seed)
    u = np.cumsum(rng.normal(size=(n, len(structure.inputs))), axis=0) * 0.1
    y = np.zeros(n)
    lag0 = structure.max_lag
    y[:lag0] = rng.normal(size=lag0) * 0.1
    model = ARXModel(structure, np.asarray(theta, float))
    return model.simulate(y, u, clip=1e9), u


def test_lags_follow_eq_11_and_the_prarx_delay():
    s = ARXStructure(p=2, q=1, delay=0, inputs=("gap", "dv", "v"))
    assert s.output_lags == (1, 2) and s.input_lags == (0, 1)
    assert s.n_regressors == 2 + 3 * 2 + 1 and s.max_lag == 2
    d = ARXStructure(p=1, q=0, delay=3, inputs=("gap", "dv", "inv_headway"))
    assert d.output_lags == (3,) and d.input_lags == (3,)
    assert d.regressor_names == ("a[k-3]", "gap[k-3]", "dv[k-3]", "inv_headway[k-3]", "1")
    with pytest.raises(ValueError, match="unknown ARX inputs"):
        ARXStructure(inputs=("speed",))


def test_least_squares_recovers_a_known_system():
    s = ARXStructure(p=2, q=1, delay=0, inputs=("gap", "dv"))
    theta = np.array([0.6, -0.2, 0.05, -0.3, -0.02, 0.1, 0.01])
    y, u = _known_system(theta, s)
    fitted = ARXModel.fit([(y, u)], s, ridge=0.0)
    np.testing.assert_allclose(fitted.theta, theta, atol=1e-8)
    # and its free-run simulation with the recorded inputs reproduces the output
    np.testing.assert_allclose(fitted.simulate(y, u, clip=1e9), y, atol=1e-7)


def test_ridge_shrinks_but_not_the_intercept():
    rng = np.random.default_rng(1)
    phi = np.column_stack([rng.normal(size=200), np.ones(200)])
    target = 2.0 * phi[:, 0] + 5.0
    free = least_squares(phi, target)
    shrunk = least_squares(phi, target, ridge=10.0)
    assert abs(shrunk[0]) < abs(free[0]) and shrunk[1] == pytest.approx(5.0, abs=0.5)
    with pytest.raises(DataError, match="cannot identify"):
        least_squares(phi[:1], target[:1])


def test_closed_loop_regressor_equals_the_identification_regressor():
    s = ARXStructure(p=3, q=2, delay=1, inputs=("gap", "dv", "inv_headway"))
    rng = np.random.default_rng(2)
    y, u = rng.normal(size=50), rng.normal(size=(50, 3))
    phi, target = build_regressors(y, u, s)
    k = 30  # the row that predicts y[k]
    from_buf = regressor_from_buffers(
        torch.tensor(y[k - 10 : k]), torch.tensor(u[k - 10 : k + 1]), s
    ).numpy()
    np.testing.assert_allclose(from_buf, phi[k - s.max_lag])
    assert target[k - s.max_lag] == y[k]


def test_driver_series_uses_the_integrators_acceleration():
    p = make_platoon(n_vehicles=2, steps=50, speed=8.0, accel=0.5)
    y, u = driver_series(p, 1, ("gap", "v", "inv_headway"))
    assert y.shape == (49,) and u.shape == (49, 3)
    np.testing.assert_allclose(y, np.diff(p.v[1]) / p.dt)
    # inverse headway (v + 1) / gap with the gap floored
    np.testing.assert_allclose(u[:, 2], (p.v[1, :-1] + 1) / np.maximum(p.gap[0, :-1], 1.0))
    feats = torch.tensor([[0.0, 3.0, 0.0, 0.2, 0.0]])
    assert channels(feats, ["inv_headway"]).item() == pytest.approx(4.0)  # floor 1 m


def test_too_short_series_is_refused():
    with pytest.raises(DataError, match="too short"):
        build_regressors(np.zeros(3), np.zeros((3, 3)), ARXStructure(p=4))
