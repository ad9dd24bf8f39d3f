"""The orientation step: additive-noise chains and colliders oriented right, forbidden
edges kept out, the strengths of the skeleton kept, bad settings named."""

import numpy as np
import pytest
import torch

from cpidlm.causal.discover import cache_key
from cpidlm.causal.orient import (
    ResitSettings,
    additive_residuals,
    hsic_pvalues,
    orient_skeleton,
    reorient_matrix,
    spacing_entropy,
    spline_basis,
)
from cpidlm.causal.sam import SAMConfig
from cpidlm.data.errors import DataError

FAST = {"hsic_samples": 300, "fit_samples": 1000}
PATH = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]])  # skeleton x0 - x1 - x2


def _chain(n=1000, seed=0):
    """x0 -> x1 -> x2 with non-linear mechanisms and Gaussian noise."""
    rng = np.random.default_rng(seed)
    x0 = rng.standard_normal(n)
    x1 = np.tanh(2 * x0) + 0.4 * rng.standard_normal(n)
    x2 = x1**3 / 3 + 0.4 * rng.standard_normal(n)
    return np.column_stack([x0, x1, x2])


def _collider(n=1000, seed=0):
    """x0 -> x1 <- x2."""
    rng = np.random.default_rng(seed)
    x0, x2 = rng.standard_normal(n), rng.standard_normal(n)
    x1 = np.sin(2 * x0) + x2**2 - 1 + 0.4 * rng.standard_normal(n)
    return np.column_stack([x0, x1, x2])


@pytest.mark.parametrize("method", ["entropy", "hsic"])
@pytest.mark.parametrize(
    ("data", "truth"),
    [(_chain, [(0, 1), (1, 2)]), (_collider, [(0, 1), (2, 1)])],
    ids=["chain", "collider"],
)
def test_additive_noise_chain_and_collider_are_oriented_right(method, data, truth):
    result = orient_skeleton(data(), PATH, settings=ResitSettings(method=method, **FAST))
    expected = np.zeros((3, 3), bool)
    for i, j in truth:
        expected[i, j] = True
    assert np.array_equal(result.adjacency, expected), result.adjacency.astype(int)


def test_reversed_data_give_the_reversed_chain():
    # the same chain with the columns in the other order: the step follows the data
    result = orient_skeleton(_chain()[:, ::-1], PATH, settings=ResitSettings(**FAST))
    assert result.adjacency[2, 1] and result.adjacency[1, 0]
    assert result.order == [2, 1, 0]


@pytest.mark.parametrize("method", ["entropy", "hsic"])
def test_forbidden_edges_stay_forbidden(method):
    settings = ResitSettings(method=method, **FAST)
    forbidden = np.zeros((3, 3), bool)
    forbidden[0, 1] = True  # the data say x0 -> x1; the edge is known to be impossible
    dag = orient_skeleton(_chain(), PATH, forbidden, settings).adjacency
    assert dag[1, 0] and not dag[0, 1]
    assert dag.sum() == 2  # every skeleton edge is kept, one way
    # a sink (every edge out of x1 forbidden, like a_sink) only receives edges
    sink = np.zeros((3, 3), bool)
    sink[1, :] = True
    dag = orient_skeleton(_chain(), PATH, sink, settings).adjacency
    assert dag[0, 1] and dag[2, 1] and not dag[1].any()


def test_forbidden_edges_that_admit_no_dag_are_an_error():
    triangle = np.ones((3, 3), int) - np.eye(3, dtype=int)
    forbidden = np.zeros((3, 3), bool)
    forbidden[0, 1] = forbidden[1, 2] = forbidden[2, 0] = True  # forces 1->0, 2->1, 0->2
    for method in ("entropy", "hsic"):
        with pytest.raises(ValueError, match="admit no orientation"):
            orient_skeleton(_chain(), triangle, forbidden, ResitSettings(method=method, **FAST))


def test_reorient_matrix_keeps_the_skeleton_and_its_strengths():
    # SAM split the x0 - x1 pair between both directions (0.3 + 0.4) and got x1 -> x2
    # backwards; a weak pair x0 - x2 (0.1 + 0.1) stays below the threshold
    matrix = np.array([[0.0, 0.3, 0.1], [0.4, 0.0, 0.0], [0.1, 0.9, 0.0]])
    forbidden = np.zeros((3, 3), bool)
    forbidden[2, 0] = True
    out = reorient_matrix(matrix, _chain(), 0.5, forbidden, ResitSettings(**FAST))
    assert out[0, 1] == pytest.approx(0.7) and out[1, 0] == 0.0
    assert out[1, 2] == pytest.approx(0.9) and out[2, 1] == 0.0
    assert out[0, 2] == pytest.approx(0.1) and out[2, 0] == 0.0  # below: kept, forbidden: 0
    assert np.all(np.diag(out) == 0)


def test_hsic_tells_dependent_from_independent_samples():
    rng = np.random.default_rng(1)
    x = torch.as_tensor(rng.standard_normal((2, 400, 1)))
    y = torch.stack([torch.as_tensor(rng.standard_normal((400, 1))), x[1] ** 2])
    p = hsic_pvalues(x, y)
    assert p[0] > 0.01 and p[1] < 1e-6  # x0 independent of y0; y1 = x1^2 depends on x1


def test_spline_regression_leaves_the_noise_and_entropy_matches_a_gaussian():
    rng = np.random.default_rng(2)
    u = rng.standard_normal(2000)
    noise = 0.3 * rng.standard_normal(2000)
    y = u**3 + np.sin(3 * u) + noise
    resid = additive_residuals([spline_basis(u, 20)], y, [0], np.logspace(-4, 3, 8))
    assert np.std(resid - noise) < 0.05
    gaussian = 0.5 * np.log(2 * np.pi * np.e * 0.3**2)
    assert spacing_entropy(noise) == pytest.approx(gaussian, abs=0.05)


def test_bad_reorient_value_names_the_key():
    with pytest.raises(DataError, match="causal.reorient must be one of"):
        SAMConfig(reorient="resit")


def test_cache_key_without_the_step_is_unchanged_and_with_it_follows_the_threshold():
    # reorient: none leaves the keys of the graphs computed before the step existed (the
    # trained models' cached graphs); with the step the threshold decides the skeleton
    from cpidlm.causal.car_following import CarFollowingSamples
    from cpidlm.causal.discover import SAM_IMPLEMENTATION_VERSION
    from cpidlm.data.cache import combine, fingerprint_config

    fp = "f" * 16
    off = SAMConfig(reorient="none")
    before = {k: v for k, v in off.to_dict().items() if k not in ("threshold", "workers")}
    del before["reorient"]
    before["samples"] = CarFollowingSamples().to_dict()
    legacy = combine(fp, fingerprint_config(before), f"sam-v{SAM_IMPLEMENTATION_VERSION}")
    assert cache_key(fp, off) == legacy
    assert cache_key(fp, off) == cache_key(fp, SAMConfig(reorient="none", threshold=0.4))
    on = SAMConfig(reorient="entropy")
    assert cache_key(fp, on) != cache_key(fp, off)
    assert cache_key(fp, on) != cache_key(fp, SAMConfig(reorient="entropy", threshold=0.4))
