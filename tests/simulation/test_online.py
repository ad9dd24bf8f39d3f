"""The online driver: a trained run stepped on observed states, against the closed loop."""

import numpy as np
import pytest
import torch

from cpidlm.config_dir import group_config
from cpidlm.data.synthetic import generate_platoons
from cpidlm.data.windows import Normalizer
from cpidlm.models.ensemble import SeedEnsemble
from cpidlm.simulation.closed_loop import closed_loop_states
from cpidlm.simulation.online import Observations, OnlineDriver, PairHistories, guard_chain
from cpidlm.simulation.predictors import ConstantIDM
from cpidlm.training.runs import build_model

WARMUP = 60


@pytest.fixture(scope="module")
def platoon():
    return generate_platoons(n_platoons=1, n_vehicles=4, duration=13.0, seed=2).platoons[0]


@pytest.fixture(scope="module")
def cpidlm(platoon):
    torch.manual_seed(0)
    return build_model(group_config("model", "cpidlm"), 0.1, Normalizer.fit([platoon])).eval()


def observe(platoon, x, v, a, t, ids):
    f = np.arange(1, platoon.n_vehicles)
    gap = x[f - 1, t] - x[f, t] - platoon.length[f - 1]
    return Observations(
        ids, x[f, t], v[f, t], a[f, t], platoon.length[f], gap, v[f - 1, t], a[f - 1, t],
        platoon.length[f - 1],
    )  # fmt: skip


def drive(driver, platoon, warmup=WARMUP):
    """A ballistic simulator of our own: the recorded leader, the followers recorded up to
    ``warmup - 1`` (observed from ``warmup - P``), then moved by the driver's speeds."""
    x, v, a = platoon.x.copy(), platoon.v.copy(), platoon.a.copy()
    ids = [f"f{i}" for i in range(1, platoon.n_vehicles)]
    f, dt = np.arange(1, platoon.n_vehicles), platoon.dt
    for t in range(warmup - driver.history, platoon.n_steps - 1):
        speeds = driver.step(observe(platoon, x, v, a, t, ids))
        if t < warmup - 1:
            assert speeds == {}  # no full history yet
            continue
        vn = np.array([speeds[vid] for vid in ids])
        x[f, t + 1] = x[f, t] + 0.5 * (v[f, t] + vn) * dt
        a[f, t + 1] = (vn - v[f, t]) / dt
        v[f, t + 1] = vn
    return x, v


@pytest.mark.parametrize("replan", [1, 7])
def test_online_drive_equals_the_closed_loop(platoon, cpidlm, replan):
    """Stepped on what happens, a plan encoded every `replan` steps is the closed loop's
    prediction with horizon = replan (float32 rounding apart)."""
    x, v = drive(OnlineDriver(cpidlm, history=50, replan=replan), platoon)
    ref = closed_loop_states(
        cpidlm, platoon.x[None], platoon.v[None], platoon.a[None], platoon.length[None],
        WARMUP, horizon=replan, replan=replan,
    )  # fmt: skip
    assert not ref.guarded.any()
    np.testing.assert_allclose(v[1:, WARMUP:], ref.v[0, 1:, WARMUP:], atol=2e-4)
    np.testing.assert_allclose(x[1:, WARMUP:], ref.x[0, 1:, WARMUP:], atol=2e-4)
    # and the model does drive: the followers leave their recording
    assert np.abs(v[1:, WARMUP:] - platoon.v[1:, WARMUP:]).max() > 0.05


def test_replanning_changes_a_window_model_but_not_a_markov_one(platoon, cpidlm):
    a1 = drive(OnlineDriver(cpidlm, replan=1), platoon)[1]
    a10 = drive(OnlineDriver(cpidlm, replan=10), platoon)[1]
    assert np.abs(a1 - a10)[1:, WARMUP:].max() > 1e-3
    idm = ConstantIDM(np.array([16.0, 1.2, 1.2, 1.8, 2.0]))
    b1 = drive(OnlineDriver(idm, replan=1), platoon)[1]
    b10 = drive(OnlineDriver(idm, replan=10), platoon)[1]
    np.testing.assert_allclose(b1, b10, atol=1e-5)


def test_an_ensemble_is_called_whole_at_every_step(platoon, cpidlm):
    torch.manual_seed(1)
    other = build_model(group_config("model", "cpidlm"), 0.1, Normalizer.fit([platoon])).eval()
    ensemble = SeedEnsemble([cpidlm, other])
    drivers = [OnlineDriver(m) for m in (ensemble, cpidlm, other)]
    ids = [f"f{i}" for i in range(1, platoon.n_vehicles)]
    for t in range(50):
        obs = observe(platoon, platoon.x, platoon.v, platoon.a, t, ids)
        mean, first, second = (d.step(obs) for d in drivers)
    assert set(mean) == set(ids)
    for vid in ids:  # the ensemble's speed is its members' mean
        assert mean[vid] == pytest.approx(0.5 * (first[vid] + second[vid]), abs=1e-5)
    with pytest.raises(ValueError, match="replan=1"):
        OnlineDriver(ensemble, replan=5)
    with pytest.raises(ValueError, match="replan must be >= 1"):
        OnlineDriver(cpidlm, replan=0)


def _obs(ids, gap):
    n = len(ids)
    one = np.ones(n)
    return Observations(ids, one * 3, one * 10, one * 0, one * 4, np.asarray(gap, float),
                        one * 10, one * 0, one * 4)  # fmt: skip


def test_pair_histories_restart_without_a_leader_and_reuse_slots():
    hist = PairHistories(history=3)
    for _ in range(2):
        assert not hist.append(_obs(["a", "b"], [5.0, 6.0])).any()
    ready = hist.append(_obs(["a", "b"], [5.0, np.nan]))  # b loses its leader
    assert ready.tolist() == [True, False]
    np.testing.assert_allclose(hist.windows(["a"])[0, :, 3], 3 + 5 + 4)  # x_lead = x + gap + L
    assert hist.append(_obs(["b"], [6.0])).tolist() == [False]  # b starts again
    hist.forget(["a", "b"])
    for _ in range(3):
        ready = hist.append(_obs([f"c{i}" for i in range(5)], np.full(5, 7.0)))
    assert ready.all() and len(hist._count) >= 5


def test_vehicles_join_at_the_next_plan_and_drop_out_without_leader(cpidlm):
    driver = OnlineDriver(cpidlm, history=50, replan=5)
    for _ in range(50):
        out = driver.step(_obs(["a"], [8.0]))
    assert set(out) == {"a"}
    joined = []
    for _ in range(56):  # b's history fills at its 50th step, mid-plan: it waits
        joined.append("b" in driver.step(_obs(["a", "b"], [8.0, 9.0])))
    assert joined[-1]
    assert 49 <= joined.index(True) < 54  # full at index 49, then at most replan - 1 more
    assert set(driver.step(_obs(["a", "b"], [8.0, np.nan]))) == {"a"}


def test_the_guard_keeps_ballistic_vehicles_apart_down_a_chain_and_round_a_ring():
    """A reckless driver (it keeps its speed) behind a standing vehicle, four deep, and on a
    ring: moved ballistically, no gap ever drops below min_gap, and the guard counts."""
    dt, min_gap, length = 0.1, 0.1, 4.0
    for ring in (False, True):
        n = 5
        x = np.array([100.0, 88.0, 75.0, 60.0, 44.0])  # front first
        v = np.array([0.0, 10.0, 12.0, 14.0, 15.0])
        ids = [f"c{i}" for i in range(n)]
        held = 0
        for _ in range(60):
            ahead = np.roll(np.arange(n), 1)  # vehicle i follows i - 1; c0 follows c4 on a ring
            gap = x[ahead] - x - length
            if ring:
                gap[0] = x[-1] + 200.0 - x[0] - length
            drive = slice(0, n) if ring else slice(1, n)
            obs = Observations(
                ids[drive], x[drive], v[drive], np.zeros(n)[drive], np.full(n, length)[drive],
                gap[drive], v[ahead][drive], np.zeros(n)[drive], np.full(n, length)[drive],
                leader=[ids[j] for j in ahead[drive]],
            )  # fmt: skip
            wanted = {vid: float(s) for vid, s in zip(ids[drive], v[drive], strict=True)}
            known = {} if ring else {"c0": 0.0}
            speeds, k = guard_chain(obs, wanted, known, min_gap, dt)
            held += k
            v_new = np.array([speeds.get(vid, 0.0) for vid in ids])
            x, v = x + 0.5 * (v + v_new) * dt, v_new
            gap = x[ahead] - x - length
            if ring:
                gap[0] = x[-1] + 200.0 - x[0] - length
            assert (gap[drive] >= min_gap - 1e-9).all()
        assert held > 0 and (v[1:] < 1e-6).all()  # all stand behind the standing one
