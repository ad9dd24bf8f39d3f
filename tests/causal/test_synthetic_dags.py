"""The random non-linear DAG generator: acyclic, seeded, and its samples follow the graph."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpidlm.causal.synthetic_dags import random_dag, sample_nonlinear_dag, topological_order


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 12), degree=st.floats(0.5, 4.0), seed=st.integers(0, 10_000))
def test_random_dag_is_acyclic_without_self_loops(n, degree, seed):
    adj = random_dag(n, degree, np.random.default_rng(seed))
    assert adj.shape == (n, n) and set(np.unique(adj)) <= {0, 1}
    assert np.trace(adj) == 0
    order = topological_order(adj)  # raises on a cycle
    position = {node: k for k, node in enumerate(order)}
    for i, j in zip(*np.nonzero(adj), strict=True):
        assert position[i] < position[j]


def test_topological_order_rejects_a_cycle():
    with pytest.raises(ValueError, match="cycle"):
        topological_order(np.array([[0, 1], [1, 0]]))


def test_same_seed_same_graph_and_samples_other_seed_differs():
    a = sample_nonlinear_dag(6, 500, seed=3)
    b = sample_nonlinear_dag(6, 500, seed=3)
    c = sample_nonlinear_dag(6, 500, seed=4)
    assert np.array_equal(a.adjacency, b.adjacency) and np.array_equal(a.samples, b.samples)
    assert not np.array_equal(a.samples, c.samples)
    assert a.samples.shape == (500, 6) and a.names == tuple(f"x{i}" for i in range(6))


def test_min_edges_is_honoured():
    for seed in range(5):
        assert sample_nonlinear_dag(7, 50, seed=seed, expected_degree=0.5, min_edges=6).n_edges >= 6


def test_children_depend_on_parents_and_roots_on_nothing():
    g = sample_nonlinear_dag(5, 4000, seed=1, min_edges=4)
    x = (g.samples - g.samples.mean(0)) / g.samples.std(0)
    for j in range(5):
        parents = np.flatnonzero(g.adjacency[:, j])
        if len(parents) == 0:
            # a root is pure noise: standard normal, independent of the other roots
            assert abs(g.samples[:, j].std() - 1.0) < 0.05
            assert g.mechanisms[j] == f"x{j} = 1.00*N"
        else:
            # a child is explained by a flexible fit of its parents far better than by zero
            feats = [np.ones(len(x))]
            for i in parents:
                feats += [
                    x[:, i],
                    x[:, i] ** 2,
                    x[:, i] ** 3,
                    np.tanh(2 * x[:, i]),
                    np.sin(2 * x[:, i]),
                ]
            design = np.column_stack(feats)
            coef, *_ = np.linalg.lstsq(design, x[:, j], rcond=None)
            residual = np.mean((x[:, j] - design @ coef) ** 2)
            assert residual < 0.6, (j, residual, g.mechanisms[j])
