"""Hierarchical driver models: shrinkage towards a prior and its choice on validation."""

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cpidlm.drivers.hierarchical import (
    choose_prior_samples,
    idm_prior,
    rest_speed_rmse,
    shrink_idm,
)
from tests.conftest import make_platoon

OWN = np.array([20.0, 1.0, 1.5, 2.0, 2.0])
PRIOR = np.array([30.0, 1.6, 1.0, 2.5, 3.0])

positive = st.floats(0.1, 50.0)


def test_shrinkage_weighs_the_driver_by_its_samples():
    np.testing.assert_allclose(shrink_idm(OWN, PRIOR, 500, 0.0), OWN)
    np.testing.assert_allclose(shrink_idm(OWN, PRIOR, 0, 100.0), PRIOR)
    half = shrink_idm(OWN, PRIOR, 300, 300.0)
    np.testing.assert_allclose(half, np.sqrt(OWN * PRIOR))  # the geometric mean
    with pytest.raises(ValueError, match="positive"):
        shrink_idm(-OWN, PRIOR, 10, 10.0)
    with pytest.raises(ValueError, match=">= 0"):
        shrink_idm(OWN, PRIOR, 10, -1.0)


@given(st.lists(positive, min_size=5, max_size=5), st.lists(positive, min_size=5, max_size=5),
       st.integers(0, 2000), st.floats(0.0, 5000.0))  # fmt: skip
def test_shrunk_parameters_lie_between_the_own_and_the_prior(own, prior, n, n0):
    own, prior = np.array(own), np.array(prior)
    out = shrink_idm(own, prior, n, n0)
    lo, hi = np.minimum(own, prior), np.maximum(own, prior)
    assert ((out >= lo * (1 - 1e-9)) & (out <= hi * (1 + 1e-9))).all()
    # more prior weight moves every parameter closer to the prior (in logarithms)
    more = shrink_idm(own, prior, n, n0 + 100.0)
    assert (np.abs(np.log(more / prior)) <= np.abs(np.log(out / prior)) + 1e-9).all()


def test_the_prior_is_the_median_driver():
    fitted = {str(i): SimpleNamespace(vector=lambda i=i: OWN * (1 + i)) for i in range(3)}
    np.testing.assert_allclose(idm_prior(fitted), OWN * 2)
    with pytest.raises(ValueError, match="at least one"):
        idm_prior({})


def test_the_lowest_validation_error_is_chosen():
    errors = {0.0: 0.9, 100.0: 0.5, 1000.0: 0.5, 1e4: float("nan")}
    choice = choose_prior_samples("idm", list(errors), errors.__getitem__)
    assert choice.chosen == 100.0  # the smaller of the tied strengths
    table = choice.table()
    assert table["chosen"].tolist() == [False, True, False, False]
    assert table["val_speed_rmse_m/s"].iloc[0] == 0.9
    with pytest.raises(ValueError, match="grid"):
        choose_prior_samples("idm", [], errors.__getitem__)


def test_rest_speed_rmse_pools_the_rests():
    pairs = [make_platoon(n_vehicles=2, steps=100, speed=5.0, pid=f"p{i}") for i in range(2)]
    cuts = {"p0": 50, "p1": 80}
    profiles = {"p0": pairs[0].v[1] + 1.0, "p1": pairs[1].v[1] - 2.0}
    profiles["p0"][:50] += 100.0  # before the cut: not counted
    expected = np.sqrt((50 * 1.0 + 20 * 4.0) / 70)
    assert rest_speed_rmse(profiles, pairs, cuts) == pytest.approx(expected)
