"""PrARX refined on its simulation error: an oscillating fit comes back bounded."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from cpidlm.config_dir import group_config
from cpidlm.data.errors import DataError
from cpidlm.data.synthetic import generate_platoons
from cpidlm.energy.metrics import divergent
from cpidlm.models.prarx_refine import RefineSettings, refine_by_simulation
from cpidlm.simulation.closed_loop import simulate_closed_loop
from cpidlm.training.runs import build_model

SETTINGS = RefineSettings(horizon=100, stages=(20, 50), stride=10, iterations=40)


@pytest.fixture(scope="module")
def platoons():
    return generate_platoons(n_platoons=3, n_vehicles=2, duration=40.0, seed=7).platoons


def _drive(model, platoon):
    with torch.inference_mode():
        res = simulate_closed_loop(model, platoon, warmup=50, horizon=50)
    return res.simulated_v[1]


@pytest.mark.slow  # about 15 s: three stages of closed-loop L-BFGS
def test_an_oscillating_fit_is_refined_into_a_bounded_one(platoons):
    """The least-squares fit with its gap and range-rate gains made 40 times stiffer (the
    loop a one-step fit can close with a 0.3 s delay): its simulated acceleration swings
    far beyond the recording; refined on the simulation error, it follows the recording."""
    model = build_model(group_config("model", "prarx"), 0.1, None)
    model.identify(platoons)
    stiff = model.theta.clone()
    names = model.structure.regressor_names
    for i, name in enumerate(names):
        if name.startswith(("gap", "dv")):
            stiff[:, i] *= 40.0
    model.theta = stiff
    test = platoons[0]
    before = _drive(model, test)
    assert divergent(test.v[1], before, 50, 0.1)
    info = refine_by_simulation(model, platoons, SETTINGS)
    after = _drive(model, test)
    assert info["loss_after"] < 0.2 * info["loss_before"]
    assert not divergent(test.v[1], after, 50, 0.1)
    rmse = lambda v: np.sqrt(np.mean((v[50:] - test.v[1, 50:]) ** 2))  # noqa: E731
    assert rmse(after) < 0.5 * rmse(before)


@pytest.mark.slow
def test_prarx_se_refines_when_it_identifies(platoons):
    plain = build_model(group_config("model", "prarx"), 0.1, None)
    refined = build_model(group_config("model", "prarx_se"), 0.1, None)
    assert plain.refine is None and refined.refine.horizon == 400
    plain.identify(platoons)
    record = refined.identify(platoons).info["refine"]
    assert record["loss_after"] <= record["loss_before"] and record["windows"] > 0
    # the least squares start is the plain model; the refinement moved theta from it
    assert not torch.allclose(plain.theta, refined.theta)
    np.testing.assert_allclose(refined.eta.numpy(), plain.eta.numpy())


def test_settings_and_short_data_are_checked(platoons):
    with pytest.raises(ValueError, match="unknown keys"):
        RefineSettings.from_config({"horizon": 10, "epochs": 3})
    assert RefineSettings.from_config(None) is None
    model = build_model(group_config("model", "prarx"), 0.1, None)
    model.identify(platoons)
    with pytest.raises(DataError, match="no recording is longer than the 50 history steps"):
        refine_by_simulation(model, [platoons[0].slice_time(0, 50)], SETTINGS)


def test_stages_longer_than_the_data_are_cut_to_it(platoons):
    """A 12 s recording cannot hold the 10 s windows after 5 s of history: it is refined
    over the one 7 s window it has."""
    model = build_model(group_config("model", "prarx"), 0.1, None)
    model.identify(platoons)
    short = platoons[0].slice_time(0, 120)
    info = refine_by_simulation(model, [short], replace(SETTINGS, iterations=3))
    assert info["windows"] == 1 and info["loss_after"] <= info["loss_before"]


def test_divergence_criterion():
    t = np.arange(0, 30, 0.1)
    rec = 8 + np.sin(t)
    assert not divergent(rec, rec + 0.05 * np.sin(3 * t), 50, 0.1)
    assert divergent(rec, rec + 1.0 * np.sin(9 * t), 50, 0.1)  # acceleration RMS x9
    assert divergent(rec, rec * 2.0, 50, 0.1)  # faster than 1.5 x the recorded maximum
    assert divergent(rec, np.full_like(rec, np.nan), 50, 0.1)
