import itertools

import numpy as np
import torch

from cpidlm.estimation.box_projection import project_onto_box


def _brute_force_box_qp(c, w, lo, hi):
    """Exact minimiser by enumerating every active set (3^d) and keeping the best feasible."""
    d = c.size
    best, best_val = None, np.inf
    for pattern in itertools.product((0, 1, 2), repeat=d):  # 0 free, 1 at low, 2 at high
        theta = np.where(np.array(pattern) == 1, lo, np.where(np.array(pattern) == 2, hi, 0.0))
        free = np.array(pattern) == 0
        if free.any():
            fixed = ~free
            rhs = -w[np.ix_(free, fixed)] @ (theta[fixed] - c[fixed])
            theta[free] = c[free] + np.linalg.solve(w[np.ix_(free, free)], rhs)
        if (theta < lo - 1e-12).any() or (theta > hi + 1e-12).any():
            continue
        val = (theta - c) @ w @ (theta - c)
        if val < best_val:
            best, best_val = theta, val
    return best


def test_box_projection_is_the_exact_qp_solution():
    rng = np.random.default_rng(0)
    n, d = 60, 5
    a = rng.normal(size=(n, d, d))
    w = a @ a.transpose(0, 2, 1) + 0.05 * np.eye(d)
    c = rng.normal(scale=2.0, size=(n, d))
    lo, hi = -np.ones(d), np.ones(d)
    out = project_onto_box(
        torch.tensor(c), torch.tensor(w), torch.tensor(lo), torch.tensor(hi)
    ).numpy()
    for i in range(n):
        ref = _brute_force_box_qp(c[i], w[i], lo, hi)
        np.testing.assert_allclose(out[i], ref, atol=1e-8)
    inside = np.clip(c, lo, hi)
    same = project_onto_box(
        torch.tensor(inside), torch.tensor(w), torch.tensor(lo), torch.tensor(hi)
    )
    np.testing.assert_array_equal(same.numpy(), inside)  # points in the box are unchanged
