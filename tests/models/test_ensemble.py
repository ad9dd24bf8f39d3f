"""The seed ensemble: the mean trajectory of its members."""

import numpy as np
import pytest
import torch

from cpidlm.config_dir import group_config
from cpidlm.data.synthetic import generate_platoons
from cpidlm.data.windows import Normalizer, make_windows
from cpidlm.models.ensemble import SeedEnsemble
from cpidlm.training.runs import build_model
from tests.conftest import REPO

MODEL_DIR = REPO / "cpidlm" / "configs" / "model"


@pytest.fixture(scope="module")
def members_and_batch():
    platoons = generate_platoons(n_platoons=3, duration=12.0, seed=5).platoons
    norm = Normalizer.fit(platoons)
    batch = make_windows(platoons, history=50, future=20, stride=10, kind="platoon").gather(
        np.arange(3)
    )
    cfg = group_config("model", "lstm")
    members = []
    for seed in (0, 1, 2):
        torch.manual_seed(seed)
        members.append(build_model(cfg, dt=0.1, normalizer=norm).eval())
    return members, batch


def test_the_ensemble_is_the_mean_trajectory_and_kinematically_consistent(members_and_batch):
    members, batch = members_and_batch
    assert SeedEnsemble(members).name == "ensemble of 3"
    ensemble = SeedEnsemble(members, name="lstm (ensemble of 3)")
    with torch.no_grad():
        pred = ensemble(batch)
        each = [m(batch) for m in members]
    speeds = torch.stack([p.speed for p in each])
    assert not torch.allclose(speeds[0], speeds[1])  # the members differ
    assert torch.allclose(pred.speed, speeds.mean(0), atol=1e-6)
    assert torch.allclose(pred.gap, torch.stack([p.gap for p in each]).mean(0), atol=1e-5)
    # the mean speeds are the integral of the mean accelerations (Euler, one step dt)
    v0 = batch.v[:, 1:, batch.history - 1]
    integrated = v0[..., None] + 0.1 * pred.trajectory.a[:, 1:].cumsum(-1)
    assert torch.allclose(pred.speed, integrated, atol=1e-4)
    assert torch.equal(pred.trajectory.v[:, 0], each[0].trajectory.v[:, 0])  # the boundary


def test_an_ensemble_needs_two_members_with_one_step(members_and_batch):
    members, _ = members_and_batch
    with pytest.raises(ValueError, match="two or more"):
        SeedEnsemble(members[:1])
    other = type(members[1]).__new__(type(members[1]))
    other.__dict__.update(members[1].__dict__)
    other.dt = 0.2
    with pytest.raises(ValueError, match="different steps"):
        SeedEnsemble([members[0], other])


def test_an_ensemble_drives_closed_loop_with_its_members_guard(members_and_batch):
    """closed_loop_states reads the model's collision-guard gap; an ensemble has its
    members' (it failed before: the ensemble had no min_gap)."""
    from cpidlm.simulation.closed_loop import closed_loop_states

    members, _ = members_and_batch
    ensemble = SeedEnsemble(members)
    assert ensemble.min_gap == members[0].min_gap is not None
    platoon = generate_platoons(n_platoons=1, duration=12.0, seed=6).platoons[0]
    with torch.no_grad():
        states = closed_loop_states(
            ensemble, platoon.x[None], platoon.v[None], platoon.a[None], platoon.length[None],
            warmup=50, history=50, horizon=20,
        )
    assert np.isfinite(states.v).all() and states.guarded is not None
    assert states.guarded.shape == (1, platoon.n_vehicles - 1, platoon.n_steps)
