import numpy as np

from cpidlm.physics.calibration_data import prepare_calibration_data
from cpidlm.physics.calibration_problem import simulation_errors
from tests.physics._calibration_fixtures import stop_and_go_leaders, synthetic_pairs

TRUE = np.array([18.0, 1.3, 1.2, 2.0, 2.5])


def test_windows_subsampling_and_mask_are_described():
    pairs = synthetic_pairs(stop_and_go_leaders(n=3, steps=300), TRUE)
    data = prepare_calibration_data(pairs, window=100, max_units=5, seed=1)
    assert data.n_units == 5 and data.leader_x.shape == (5, 100)
    assert "5 of 9" in data.description["subsampled"]
    assert data.n_samples == 5 * 99  # the initial state of each window is given, not scored
    errors = simulation_errors(TRUE, data)
    assert errors["rmse_speed"] < 1e-9  # true parameters reproduce the windows exactly
