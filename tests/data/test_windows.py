import numpy as np
import pytest
import torch

from cpidlm.data.errors import DataError
from cpidlm.data.platoon import FEATURES
from cpidlm.data.windows import Normalizer, WindowSet, make_windows
from tests.conftest import make_platoon


def _platoons():
    rng = np.random.default_rng(0)
    out = []
    for k, steps in enumerate((130, 160)):
        p = make_platoon(3, steps=steps, pid=f"p{k}", accel=0.1 * k)
        noisy = {k: getattr(p, k) + rng.normal(0, 0.01, p.x.shape) for k in ("x", "v", "a")}
        out.append(type(p)(p.platoon_id, p.vehicle_ids, length=p.length, **noisy))
    return out


def test_pair_window_count_and_content():
    platoons = _platoons()
    ws = make_windows(platoons, history=50, future=30, stride=5, kind="pair")
    # starts 0, 5, ... up to T - 80, for each of the two followers
    expected = sum(2 * len(range(0, p.n_steps - 80 + 1, 5)) for p in platoons)
    assert len(ws) == expected
    k = 7
    batch = ws.gather([k])
    p = platoons[ws.window_platoon[k]]
    first, start = ws.window_first[k], ws.window_start[k]
    np.testing.assert_allclose(
        batch.v[0].numpy(), p.v[first : first + 2, start : start + 80], rtol=1e-5
    )
    # positions are shifted so the follower is at 0 at the prediction time, gaps unchanged
    assert batch.x[0, 1, 49].item() == pytest.approx(0.0, abs=1e-5)
    _, gap = batch.future_truth()
    np.testing.assert_allclose(gap[0, 0].numpy(), p.gap[first, start + 50 : start + 80], atol=1e-4)
    assert batch.history_features().shape == (1, 1, 50, len(FEATURES))


def test_platoon_windows_and_batches_group_vehicle_counts():
    platoons = _platoons() + [make_platoon(2, steps=120, pid="pair")]
    ws = make_windows(platoons, history=50, future=20, stride=10, kind="platoon")
    sizes = set()
    for index in ws.batches(4, shuffle=True, seed=1):
        b = ws.gather(index)
        sizes.add(b.n_vehicles)
        assert b.x.shape[1:] == (b.n_vehicles, 70)
    assert sizes == {2, 3}
    with pytest.raises(ValueError, match="mixes windows"):
        ws.gather(np.arange(len(ws)))
    seen = np.concatenate(list(ws.batches(5, shuffle=True, seed=2)))
    assert sorted(seen) == list(range(len(ws)))


def test_short_platoons_give_a_clear_error():
    with pytest.raises(DataError, match="needs \\(P = 50 \\+ F = 50\\)|steps one window needs"):
        make_windows([make_platoon(3, steps=60)], history=50, future=50)


def test_save_load_round_trip(tmp_path):
    ws = make_windows(_platoons(), 50, 30, 3)
    back = WindowSet.load(ws.save(tmp_path / "w.npz"))
    assert len(back) == len(ws) and back.history == 50 and back.kind == "pair"
    idx = np.arange(0, len(ws), 4)
    torch.testing.assert_close(back.gather(idx).x, ws.gather(idx).x)


def test_normalizer_uses_only_given_platoons():
    train = _platoons()
    other = [make_platoon(3, speed=30.0, pid="fast")]
    norm = Normalizer.fit(train)
    feats = np.concatenate([p.features().reshape(-1, 5) for p in train])
    np.testing.assert_allclose(norm.mean, feats.mean(axis=0))
    assert not np.allclose(norm.mean, Normalizer.fit(train + other).mean)
    z = norm(torch.tensor(feats, dtype=torch.float64))
    np.testing.assert_allclose(z.mean(0).numpy(), 0.0, atol=1e-9)
    assert Normalizer.from_dict(norm.to_dict()).std.tolist() == norm.std.tolist()


def test_constant_feature_is_reported():
    with pytest.raises(DataError, match="constant"):
        Normalizer.fit([make_platoon(3)])  # every feature constant


def test_short_platoons_are_counted_or_refused():
    platoons = [
        make_platoon(3, steps=150, pid="long", accel=0.2),
        make_platoon(3, steps=70, pid="short"),
    ]
    ws = make_windows(platoons, 50, 50, 5)
    assert ws.n_short_platoons == 1 and set(ws.window_platoon) == {0}
    with pytest.raises(DataError, match="short.*shorter than P \\+ F = 100"):
        make_windows(platoons, 50, 50, 5, short="error")


def test_pair_predicted_leader_windows_are_the_pair_windows_without_a_given_boundary():
    from cpidlm.data.windows import PREDICTED_BOUNDARY_KINDS, WINDOW_KINDS

    assert "pair-predicted-leader" in WINDOW_KINDS
    assert "pair-predicted-leader" in PREDICTED_BOUNDARY_KINDS
    pair = make_windows(_platoons(), history=50, future=30, stride=5, kind="pair")
    pred = make_windows(_platoons(), history=50, future=30, stride=5, kind="pair-predicted-leader")
    assert len(pred) == len(pair) and set(pred.window_n) == {2}
    for name in ("window_platoon", "window_first", "window_n", "window_start"):
        np.testing.assert_array_equal(getattr(pair, name), getattr(pred, name))
    a, b = pair.gather(np.arange(len(pair))), pred.gather(np.arange(len(pred)))
    torch.testing.assert_close(a.v, b.v, rtol=0, atol=0)
    torch.testing.assert_close(a.x, b.x, rtol=0, atol=0)
    assert a.boundary_given and not b.boundary_given
    with pytest.raises(ValueError, match="predicted from its history"):
        b.leader_future()
