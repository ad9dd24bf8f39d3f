import numpy as np
import pytest

from cpidlm.physics.batch_calibration import (
    BatchSearch,
    _chunks,
    batch_rows,
    calibrate_drivers_batched,
)
from cpidlm.physics.calibration_data import prepare_calibration_data
from cpidlm.physics.calibration_problem import simulation_errors
from tests.physics._calibration_fixtures import stop_and_go_leaders, synthetic_pairs

TRUE_A = np.array([18.0, 1.3, 1.2, 2.0, 2.5])
TRUE_B = np.array([25.0, 1.0, 1.8, 1.5, 2.0])
FAST = BatchSearch(n_design=16, n_starts=2, max_iter=25)


@pytest.fixture(scope="module")
def two_drivers():
    a = synthetic_pairs(stop_and_go_leaders(2, steps=150, seed=1), TRUE_A, ids=["a", "a"])
    b = synthetic_pairs(stop_and_go_leaders(1, steps=120, seed=2), TRUE_B, ids=["b"])
    return prepare_calibration_data(a + b)


@pytest.fixture(scope="module")
def fitted(two_drivers):
    return calibrate_drivers_batched(two_drivers, search=FAST)


def test_recovers_each_drivers_parameters(fitted):
    assert set(fitted) == {"a", "b"}
    np.testing.assert_allclose(fitted["a"].vector(), TRUE_A, rtol=1e-3)
    np.testing.assert_allclose(fitted["b"].vector(), TRUE_B, rtol=1e-3)
    assert fitted["a"].rmse_speed < 1e-4
    # the refinement improves on the coarse design
    assert fitted["a"].direct_objective_value > fitted["a"].objective_value


def test_errors_match_the_sequential_calibration(two_drivers, fitted):
    """Each driver's reported errors are those of the one simulation path, on its rows."""
    for driver, res in fitted.items():
        sub = two_drivers.select(batch_rows(two_drivers, [driver]))
        ref = simulation_errors(res.vector(), sub)
        assert res.rmse_speed == pytest.approx(ref["rmse_speed"], rel=1e-9, abs=1e-12)
        assert res.rmse_gap == pytest.approx(ref["rmse_gap"], rel=1e-9, abs=1e-12)
        assert res.data["n_samples"] == sub.n_samples


def test_fixed_parameter_is_held(two_drivers):
    res = calibrate_drivers_batched(
        two_drivers.select(batch_rows(two_drivers, ["b"])),
        fixed={"b": 1.5},
        search=BatchSearch(n_design=16, n_starts=1, max_iter=20),
    )
    assert res["b"].params["b"] == 1.5
    np.testing.assert_allclose(res["b"].vector(), TRUE_B, rtol=1e-3)


def test_gap_objective_and_short_drivers(two_drivers):
    res = calibrate_drivers_batched(
        two_drivers,
        objective="gap",
        search=BatchSearch(n_design=8, n_starts=1, max_iter=2),
        min_samples=200,
    )
    assert list(res) == ["a"]  # b has 119 samples
    assert res["a"].objective_value == res["a"].rmse_gap
    assert res["a"].objective_value <= res["a"].direct_objective_value


def test_chunks_cover_rows_within_budget():
    lengths = np.sort(np.random.default_rng(0).integers(1, 50, 200))
    chunks = _chunks(lengths, 300)
    assert chunks[0][0] == 0 and chunks[-1][1] == len(lengths)
    assert all(a[1] == b[0] for a, b in zip(chunks, chunks[1:], strict=False))
    assert all((stop - start) * lengths[stop - 1] <= 300 or stop - start == 1
               for start, stop in chunks)  # fmt: skip


def test_rejects_unknown_names(two_drivers):
    with pytest.raises(ValueError, match="not IDM parameters"):
        calibrate_drivers_batched(two_drivers, fixed={"tau": 1.0})
    with pytest.raises(ValueError, match="objective"):
        calibrate_drivers_batched(two_drivers, objective="jerk")
