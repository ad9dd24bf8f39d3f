"""Personalised driver models and their energy: cut, smoothing, the command end to end."""

import json

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir

from cpidlm.data.errors import DataError
from cpidlm.drivers.personal import (
    cut_index,
    personal_main,
    prarx_model_config,
    rest_energy,
    smooth_pair,
)
from cpidlm.energy.road_load import VehicleParams
from cpidlm.entrypoints import CONFIG_DIR
from tests.conftest import make_platoon


def test_cut_index_leaves_history_and_a_rest():
    assert cut_index(1000, 0.6, 50) == 600
    assert cut_index(60, 0.1, 50) == 50
    assert cut_index(52, 0.99, 50) == 50
    with pytest.raises(DataError, match="fit_fraction"):
        cut_index(100, 1.0, 10)


def test_an_unknown_prarx_model_names_its_key():
    with pytest.raises(DataError, match=r"clustering.prarx.model: no model config"):
        prarx_model_config({"model": "prarx_typo"}, key="clustering.prarx")
    cfg = prarx_model_config({"model": "prarx", "net": {"decimation": {"cell_width": 0.2}}})
    assert cfg["net"]["decimation"] == {"cell_width": 0.2} and cfg["net"]["n_modes"] == 3


def test_kalman_smoothing_removes_position_noise_and_keeps_the_layout():
    p = make_platoon(n_vehicles=2, steps=400, speed=5.0, accel=0.3)
    rng = np.random.default_rng(0)
    noisy = make_platoon(n_vehicles=2, steps=400, speed=5.0, accel=0.3)
    noisy.x[:] = p.x + rng.normal(0, 0.3, p.x.shape)
    noisy.v[:] = np.gradient(noisy.x, p.dt, axis=1)
    smooth = smooth_pair(noisy, "kalman", position_noise=0.3, jerk_noise=1.0)
    assert smooth.x.shape == p.x.shape and smooth.vehicle_ids == p.vehicle_ids
    err_raw = np.sqrt(np.mean((noisy.v - p.v) ** 2))
    err_smooth = np.sqrt(np.mean((smooth.v - p.v) ** 2))
    assert err_smooth < 0.2 * err_raw
    assert smooth_pair(noisy, "none") is noisy


def test_rest_energy_counts_from_the_last_shared_sample():
    v = np.concatenate([np.full(10, 5.0), np.linspace(5.0, 10.0, 11)])
    veh = VehicleParams()
    whole = rest_energy(v, 1, 0.1, veh, "test")
    rest = rest_energy(v, 10, 0.1, veh, "test")
    assert 0 < rest < whole


@pytest.mark.slow
def test_personal_command_on_synthetic_pairs(tmp_path):
    overrides = [
        "data=synthetic",
        "data.loader.n_platoons=6",
        "data.loader.n_vehicles=2",
        "data.loader.duration=40.0",
        f"paths.cache={tmp_path / 'cache'}",
        "split=all",
        "idm.n_design=16",
        "idm.n_starts=1",
        "idm.max_iter=5",
        "prarx.net.decimation=null",
        "hierarchical.idm_grid=[0,1000000]",
        "hierarchical.prarx_grid=[0,1000]",
    ]
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(config_name="personal", overrides=overrides)
    summary = personal_main(cfg, tmp_path / "run")
    errors = summary["energy_relative_error"]
    assert {"idm_personal", "prarx_pooled", "idm_hierarchical", "prarx_hierarchical"} <= set(errors)
    choice = pd.read_csv(tmp_path / "run" / "hierarchical_prior_choice.csv")
    assert sorted(choice["model"].unique()) == ["idm", "prarx"]
    assert (choice.groupby("model")["chosen"].sum() == 1).all()  # one strength per model
    best = choice.loc[choice.groupby("model")["val_speed_rmse_m/s"].idxmin()]
    assert best["chosen"].all()  # the lowest validation error is the one chosen
    ranking = pd.read_csv(tmp_path / "run" / "energy_ranking.csv", index_col=0)
    assert "idm_personal" in ranking.index
    assert ranking["own leader permutation_p"].between(0, 1).all()
    assert errors["idm_personal"]["n"] == 6
    # synthetic followers are IDM drivers (with drifting parameters): the IDM calibrated on
    # their first part reproduces the energy of the rest to some 10 %
    assert abs(errors["idm_personal"]["mean_%"]) < 20.0
    # the generator's measurement noise adds traction energy that smoothing removes
    assert summary["smoothing_effect"]["change_mean_%"] < 0.0
    for name in ("tables.md", "energy_per_pair.csv", "energy_errors.png", "summary.json"):
        assert (tmp_path / "run" / name).exists()
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["data"]
