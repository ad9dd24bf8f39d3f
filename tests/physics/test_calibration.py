import json

import numpy as np
import pytest

from cpidlm.physics.calibration import (
    calibrate_idm,
    calibrate_per_driver,
    load_parameter_file,
    save_parameter_file,
)
from cpidlm.physics.calibration_data import prepare_calibration_data
from cpidlm.physics.idm import PARAM_NAMES
from tests.physics._calibration_fixtures import stop_and_go_leaders, synthetic_pairs

TRUE = np.array([18.0, 1.3, 1.2, 2.0, 2.5])


@pytest.mark.parametrize(
    "objective",
    [
        pytest.param("speed", marks=pytest.mark.slow),
        pytest.param("gap", marks=pytest.mark.slow),
        pytest.param("mixed", marks=pytest.mark.slow),
    ],
)
def test_recovers_parameters_behind_synthetic_stop_and_go_leaders(objective):
    data = prepare_calibration_data(synthetic_pairs(stop_and_go_leaders(n=3, steps=300), TRUE))
    result = calibrate_idm(data, objective=objective, direct_maxfun=400)
    rel = np.abs(result.vector() - TRUE) / TRUE
    assert rel[[1, 2, 4]].max() < 0.05, rel
    assert rel[[0, 3]].max() < 0.15, rel
    assert result.rmse_speed < 0.02
    assert result.objective_value <= result.direct_objective_value + 1e-12


@pytest.mark.slow
@pytest.mark.realdata
def test_recovers_parameters_behind_real_ngsim_leaders(ngsim_platoons):
    leaders = [(p.x[0], p.v[0], p.a[0], p.gap[0, 0], p.v[1, 0]) for p in ngsim_platoons[:20]]
    data = prepare_calibration_data(synthetic_pairs(leaders, TRUE))
    result = calibrate_idm(data, direct_maxfun=1500)
    rel = np.abs(result.vector() - TRUE) / TRUE
    # NGSIM I-80 speeds are 3-11 m/s: every parameter is excited at v0 = 18 m/s
    assert rel[[1, 2, 4]].max() < 0.05, rel
    assert rel[[0, 3]].max() < 0.15, rel


@pytest.mark.slow
def test_fixed_parameters_stay_fixed_and_others_are_fitted():
    data = prepare_calibration_data(synthetic_pairs(stop_and_go_leaders(n=2, steps=250), TRUE))
    result = calibrate_idm(data, fixed={"v0": 18.0, "b": 2.0}, direct_maxfun=150, slsqp_maxiter=30)
    assert result.params["v0"] == 18.0 and result.params["b"] == 2.0
    assert abs(result.params["T"] - 1.3) / 1.3 < 0.05


@pytest.mark.slow
def test_per_driver_calibration_separates_drivers():
    leaders = stop_and_go_leaders(n=2, steps=250)
    slow = np.array([15.0, 2.0, 0.8, 1.5, 3.0])
    pairs = synthetic_pairs(leaders, TRUE, ids=["A", "A"]) + synthetic_pairs(
        leaders, slow, ids=["B", "B"]
    )
    results = calibrate_per_driver(prepare_calibration_data(pairs), direct_maxfun=300)
    assert set(results) == {"A", "B"}
    assert abs(results["A"].params["T"] - 1.3) < 0.065
    assert abs(results["B"].params["T"] - 2.0) < 0.1
    assert results["B"].data["n_units"] == 2 and results["B"].driver == "B"


def test_parameter_file_has_names_units_objective_and_data(tmp_path):
    data = prepare_calibration_data(
        synthetic_pairs(stop_and_go_leaders(n=1, steps=200), TRUE), source="unit test"
    )
    # the file's layout is under test, not the fit: the smallest budgets
    result = calibrate_idm(data, direct_maxfun=20, slsqp_maxiter=1)
    path = save_parameter_file(result, tmp_path / "idm.json")
    payload = load_parameter_file(path)
    g = payload["global"]
    assert payload["parameter_names"] == list(PARAM_NAMES)
    assert g["units"] == {"v0": "m/s", "T": "s", "a_max": "m/s^2", "b": "m/s^2", "s0": "m"}
    assert g["objective"] == "speed" and g["objective_value"] == pytest.approx(result.rmse_speed)
    assert g["data"]["source"] == "unit test" and g["data"]["n_units"] == 1
    json.loads(path.read_text())  # plain JSON


def test_bad_parameter_file_error_says_what_is_wrong(tmp_path):
    bad = tmp_path / "x.json"
    bad.write_text('{"kind": "other"}')
    with pytest.raises(ValueError, match="not an IDM parameter file"):
        load_parameter_file(bad)
