"""The EKF core: Jacobians by autograd, and the update against the closed-form posterior."""

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from cpidlm.estimation import kalman


def _spd(rng: np.random.Generator, n: int, d: int) -> torch.Tensor:
    a = rng.normal(size=(n, d, d))
    return torch.tensor(a @ a.transpose(0, 2, 1) + 0.1 * np.eye(d))


def test_batched_jacobian_matches_the_analytic_one():
    x = torch.tensor([[1.0, 2.0, 0.5], [-0.3, 0.7, 2.0]], dtype=torch.float64)

    def fn(z, scale):
        return torch.stack([z[:, 0] * z[:, 1], scale * torch.sin(z[:, 2])], dim=-1)

    value, jac = kalman.batched_jacobian(fn, x, torch.tensor(3.0, dtype=torch.float64))
    expected = torch.zeros(2, 2, 3, dtype=torch.float64)
    expected[:, 0, 0], expected[:, 0, 1] = x[:, 1], x[:, 0]
    expected[:, 1, 2] = 3.0 * torch.cos(x[:, 2])
    torch.testing.assert_close(jac, expected)
    torch.testing.assert_close(value, fn(x, 3.0))
    # scalar outputs give one row per filter
    _, grad = kalman.batched_jacobian(lambda z: (z**2).sum(-1), x)
    torch.testing.assert_close(grad, 2 * x)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 4), m=st.integers(1, 3))
def test_correction_is_the_gaussian_posterior(seed, n, m):
    """For a linear observation the update is exact: information-form posterior."""
    rng = np.random.default_rng(seed)
    batch = 3
    p = _spd(rng, batch, n)
    r = _spd(rng, batch, m)
    h = torch.tensor(rng.normal(size=(batch, m, n)))
    x = torch.tensor(rng.normal(size=(batch, n)))
    y = torch.tensor(rng.normal(size=(batch, m)))
    out = kalman.correct(x, p, y, (h @ x[..., None])[..., 0], h, r)
    info = torch.linalg.inv(p) + h.transpose(-1, -2) @ torch.linalg.solve(r, h)
    post_cov = torch.linalg.inv(info)
    rhs = torch.linalg.solve(p, x[..., None]) + h.transpose(-1, -2) @ torch.linalg.solve(
        r, y[..., None]
    )
    torch.testing.assert_close(out.cov, post_cov, rtol=1e-8, atol=1e-10)
    torch.testing.assert_close(out.state, (post_cov @ rhs)[..., 0], rtol=1e-8, atol=1e-10)
    torch.testing.assert_close(out.cov, out.cov.transpose(-1, -2))


def test_scalar_observation_path_equals_the_matrix_path():
    rng = np.random.default_rng(1)
    p = _spd(rng, 5, 4)
    h = torch.tensor(rng.normal(size=(5, 1, 4)))
    r = torch.tensor(rng.uniform(0.1, 1.0, size=(5, 1, 1)))
    k, s = kalman.gain(p, h, r)
    s_ref = h @ p @ h.transpose(-1, -2) + r
    torch.testing.assert_close(s, s_ref)
    torch.testing.assert_close(k, p @ h.transpose(-1, -2) @ torch.linalg.inv(s_ref))
    # diagonal and per-filter scalar noise forms give the same update
    x = torch.zeros(5, 4, dtype=torch.float64)
    y = torch.ones(5, 1, dtype=torch.float64)
    a = kalman.correct(x, p, y, torch.zeros_like(y), h, r)
    b = kalman.correct(x, p, y, torch.zeros_like(y), h, r[:, :, 0])
    torch.testing.assert_close(a.state, b.state)
    torch.testing.assert_close(a.cov, b.cov)


def test_prediction_propagates_the_covariance():
    rng = np.random.default_rng(2)
    p, q = _spd(rng, 2, 3), _spd(rng, 2, 3)
    f = torch.tensor(rng.normal(size=(2, 3, 3)))
    torch.testing.assert_close(kalman.predict_covariance(p, f, q), f @ p @ f.transpose(-1, -2) + q)
    torch.testing.assert_close(kalman.predict_covariance(p, None, q), p + q)
