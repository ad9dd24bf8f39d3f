"""k-means, agreement measures, ARX order selection and own-category benchmarks."""

import numpy as np
import pytest

from cpidlm.drivers.arx import ARXModel, ARXStructure
from cpidlm.drivers.benchmarks import (
    DriverRecord,
    benchmark_models,
    fit_per_driver,
    own_category_share,
    select_order,
    simulation_error,
)
from cpidlm.drivers.clustering import (
    adjusted_rand_index,
    agreement,
    kmeans,
    share_p_value,
    standardise,
)
from tests.conftest import make_platoon


def test_kmeans_finds_separated_blobs():
    rng = np.random.default_rng(0)
    centres = np.array([[0, 0], [10, 0], [0, 10]])
    x = np.concatenate([c + rng.normal(size=(30, 2)) for c in centres])
    labels, found, _ = kmeans(x, 3, n_init=5, seed=1)
    truth = np.repeat([0, 1, 2], 30)
    assert adjusted_rand_index(truth, labels) == pytest.approx(1.0)
    assert len(np.unique(labels)) == 3 and found.shape == (3, 2)
    z, mean, std = standardise(x)
    np.testing.assert_allclose(z.std(axis=0), 1.0)


def test_agreement_is_invariant_to_cluster_names():
    cats = ["a"] * 5 + ["b"] * 3 + ["c"] * 2
    clusters = [2] * 5 + [0] * 3 + [1] * 2
    out = agreement(cats, clusters)
    assert out["matched_accuracy"] == 1.0 and out["ari"] == pytest.approx(1.0)
    assert out["mapping"] == {2: "a", 0: "b", 1: "c"}
    # one driver in the wrong cluster
    noisy = agreement(cats, [2] * 4 + [0] * 4 + [1] * 2)
    assert noisy["matched_accuracy"] == pytest.approx(0.9) and noisy["ari"] < 1.0


def test_permutation_p_values_separate_structure_from_chance():
    rng = np.random.default_rng(0)
    cats = list(rng.choice(["a", "b", "c"], size=60))
    same = agreement(cats, [{"a": 0, "b": 1, "c": 2}[c] for c in cats], n_permutations=199)
    assert same["ari_p_value"] == pytest.approx(1 / 200)  # no permutation does as well
    assert same["matched_accuracy_p_value"] == pytest.approx(1 / 200)
    unrelated = agreement(cats, list(rng.integers(0, 3, 60)), n_permutations=199)
    assert unrelated["ari_p_value"] > 0.05
    assert 0.3 < unrelated["matched_accuracy_chance"] < 0.6
    assert share_p_value(cats, cats, n_permutations=999) == pytest.approx(1 / 1000)
    assert share_p_value(cats, list(rng.choice(["a", "b", "c"], size=60))) > 0.05


STRUCT = ARXStructure(p=2, q=0, delay=0, inputs=("gap", "dv"))
LAWS = {
    "calm": np.array([1.2, -0.3, 0.01, 0.2, -0.2]),
    "brisk": np.array([0.5, 0.2, 0.05, 0.8, -1.0]),
}


def _records(n_per=4, n=300, seed=0):
    rng = np.random.default_rng(seed)
    recs, cats = [], {}
    platoon = make_platoon(n_vehicles=2, steps=10)
    for cat, theta in LAWS.items():
        for i in range(n_per):
            u = np.column_stack(
                [20 + np.cumsum(rng.normal(size=n)) * 0.2, np.sin(0.05 * np.arange(n) + i)]
            )
            y = ARXModel(STRUCT, theta).simulate(np.zeros(n), u) + 0.005 * rng.normal(size=n)
            split = "train" if i < n_per // 2 else "test"
            recs.append(DriverRecord(f"{cat}{i}", platoon, 1, split, y, u))
            cats[f"{cat}{i}"] = cat
    return recs, cats


def test_benchmarks_reproduce_their_own_category():
    recs, cats = _records()
    train = [r for r in recs if r.split == "train"]
    test = [r for r in recs if r.split == "test"]
    for method in ("medoid", "pooled"):
        bench, info = benchmark_models(train, cats, STRUCT, method=method)
        assert set(bench) == set(LAWS) and (info["n_drivers"] == 2).all()
        table, summary = own_category_share(test, cats, bench)
        assert summary["share"] == 1.0 and summary["n"] == 4
        assert summary["chance"] == pytest.approx(0.5)
    per = fit_per_driver(recs, STRUCT)
    # a driver's own model reproduces it better than the other category's law
    r = test[0]
    assert simulation_error(per[r.driver], r.y, r.u) < simulation_error(
        ARXModel(STRUCT, LAWS["brisk"]), r.y, r.u
    )


def test_order_selection_prefers_enough_lags():
    recs, _ = _records(n_per=2, n=400)
    best, grid = select_order(recs, [1, 2], [0], inputs=("gap", "dv"), ridge=0.0)
    assert best.p == 2 and grid.loc[(2, 0), "mean"] < grid.loc[(1, 0), "mean"]
