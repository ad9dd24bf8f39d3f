"""PrARX two-stage identification: logistic partition, mode ARX fits, the joint refit."""

import numpy as np
import pytest

from cpidlm.data.errors import DataError
from cpidlm.drivers.arx import ARXModel, ARXStructure
from cpidlm.drivers.prarx import (
    PAPER_MODE_BOUNDS,
    PrARXModel,
    identify_prarx,
    mode_labels,
    multinomial_logistic,
    softmax_probabilities,
)


def _switching_series(n=3000, seed=0):
    """A driver whose acceleration law switches with the sign of the range rate."""
    rng = np.random.default_rng(seed)
    dv = np.sin(np.arange(n) * 0.01) * 2 + rng.normal(size=n) * 0.3
    gap = 20 + np.cumsum(rng.normal(size=n)) * 0.05
    hinv = 1.0 + 0.1 * rng.normal(size=n)
    u = np.column_stack([gap, dv, hinv])
    y = np.where(dv > 0, 0.5 * dv, 0.9 * dv) + 0.01 * rng.normal(size=n)
    return y, u


def test_mode_labels_overlap_as_table_2():
    member = mode_labels(np.array([-1.0, -0.4, 0.0, 0.4, 1.0]), PAPER_MODE_BOUNDS)
    expected = [[1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 1, 1], [0, 0, 1]]
    np.testing.assert_array_equal(member, np.array(expected, dtype=bool))


def test_logistic_regression_separates_and_folds_its_scaling():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(600, 2)) * [5.0, 0.1] + [100.0, 0.0]
    phi = np.column_stack([x, np.ones(600)])
    cls = (x[:, 0] > 100.0).astype(int)
    member = np.eye(2, dtype=bool)[cls]
    eta, info = multinomial_logistic(phi, member, l2=1e-4)
    assert np.all(eta[-1] == 0) and info["accuracy"] > 0.97
    # eta acts on the raw regressors: the probabilities order the classes correctly
    prob = softmax_probabilities(phi, eta)
    assert np.mean(prob.argmax(axis=1) == cls) == pytest.approx(info["accuracy"])


def test_identification_reproduces_a_switching_driver():
    y, u = _switching_series()
    s = ARXStructure(p=0, q=0, delay=0, inputs=("gap", "dv", "inv_headway"))
    bounds = ((-np.inf, 0.0), (0.0, np.inf))
    model = identify_prarx([(y, u)], s, bounds, theta_method="cluster", ridge=0.0)
    single = ARXModel.fit([(y, u)], s)
    assert model.info["one_step_rmse"] < 0.5 * single.info["one_step_rmse"]
    joint = identify_prarx([(y, u)], s, bounds, theta_method="joint", ridge=0.0)
    # the joint fit minimises the mixed-output error the cluster fit only approximates
    assert joint.info["one_step_rmse"] <= model.info["one_step_rmse"] + 1e-12
    assert joint.info["samples_per_mode"] == model.info["samples_per_mode"]


def test_a_mode_without_data_is_a_clear_error():
    y, u = _switching_series(n=500)
    s = ARXStructure(p=1, q=0, delay=3, inputs=("gap", "dv", "inv_headway"))
    with pytest.raises(DataError, match="mode 3"):
        identify_prarx([(y, u)], s, ((-np.inf, 0.0), (0.0, 5.0), (5.0, np.inf)))


def test_single_mode_prarx_is_the_arx_model():
    y, u = _switching_series(n=400)
    s = ARXStructure(p=2, q=1, delay=0, inputs=("gap", "dv"))
    arx = ARXModel.fit([(y, u[:, :2])], s)
    pr = PrARXModel.from_arx(arx)
    from cpidlm.drivers.arx import build_regressors

    phi, _ = build_regressors(y, u[:, :2], s)
    np.testing.assert_allclose(pr.predict(phi), phi @ arx.theta)


def test_decimation_thins_only_cells_fuller_than_average():
    from cpidlm.drivers.prarx import decimate

    # 400 samples in one cell, 10 in each of four others: mean count 88, factor 4 for the full
    target = np.concatenate([np.full(400, 0.05), np.repeat([1.05, 2.05, 3.05, 4.05], 10)])
    keep = decimate(target, cell_width=0.1, max_factor=10)
    assert keep[:400].sum() == 100 and keep[:400][::4].all()  # every 4th, in time order
    assert keep[400:].all()
    capped = decimate(target, cell_width=0.1, max_factor=2)
    assert capped[:400].sum() == 200


def test_identification_with_decimation_keeps_every_mode_identifiable():
    from cpidlm.drivers.prarx import Decimation

    y, u = _switching_series()
    struct = ARXStructure(p=1, q=0, delay=0, inputs=("gap", "dv", "inv_headway"))
    full = identify_prarx([(y, u)], struct)
    thin = identify_prarx([(y, u)], struct, decimation=Decimation(0.1, (50, 4, 2)))
    assert thin.info["n_samples_before_decimation"] == full.info["n_samples"]
    assert thin.info["n_samples"] < full.info["n_samples"]
    assert min(thin.info["samples_per_mode"]) >= 5 * struct.n_regressors
    assert thin.info["decimation_max_factor"] in (50, 4, 2)


def test_prior_shrinks_towards_the_pooled_model():
    y, u = _switching_series()
    struct = ARXStructure(p=1, q=0, delay=0, inputs=("gap", "dv", "inv_headway"))
    pooled = identify_prarx([(y, u)], struct)
    short = (y[:300] * 1.3, u[:300])  # a different, short driver
    held = identify_prarx([short], struct, prior=pooled, prior_samples=1e9)
    np.testing.assert_allclose(held.theta, pooled.theta, atol=1e-5)
    np.testing.assert_array_equal(held.eta, pooled.eta)
    loose = identify_prarx([short], struct, prior=pooled, prior_samples=1.0)
    # a weak prior lets the short recording move the modes: a better fit of its own data
    assert loose.info["one_step_rmse"] < 0.8 * held.info["one_step_rmse"]
