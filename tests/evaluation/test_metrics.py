import numpy as np
import pytest
import torch

from cpidlm.evaluation.metrics import ErrorAccumulator


def _acc_with(errors_v, errors_gap, true_v=None, positions=None, future=4):
    acc = ErrorAccumulator(future)
    ev = torch.tensor(errors_v, dtype=torch.float64)
    eg = torch.tensor(errors_gap, dtype=torch.float64)
    tv = torch.full_like(ev, 10.0) if true_v is None else torch.tensor(true_v, dtype=torch.float64)
    tg = torch.full_like(eg, 20.0)
    pos = np.ones(ev.shape[:2], dtype=int) if positions is None else np.asarray(positions)
    acc.update(tv + ev, tv, tg + eg, tg, pos)
    return acc


def test_pooled_and_final_rmse_by_hand():
    # two windows, one follower, four steps
    ev = [[[1.0, 2.0, 3.0, 4.0]], [[1.0, 0.0, -1.0, 0.0]]]
    acc = _acc_with(ev, ev)
    s = acc.summary([1, 2, 4])
    assert s["speed_rmse"][1] == pytest.approx(1.0)
    assert s["speed_rmse"][2] == pytest.approx(np.sqrt((1 + 4 + 1 + 0) / 4))
    assert s["speed_rmse"][4] == pytest.approx(np.sqrt((1 + 4 + 9 + 16 + 1 + 0 + 1 + 0) / 8))
    assert s["speed_final"][4] == pytest.approx(np.sqrt(16 / 2))
    np.testing.assert_allclose(acc.curve("gap"), np.sqrt([1, 2, 5, 8]))


def test_accumulating_batches_equals_one_pass():
    rng = np.random.default_rng(0)
    e = rng.normal(size=(10, 2, 4))
    whole = _acc_with(e.tolist(), e.tolist(), positions=np.tile([1, 2], (10, 1)))
    parts = ErrorAccumulator(4)
    for chunk in (slice(0, 3), slice(3, 10)):
        t = torch.tensor(e[chunk])
        parts.update(
            t + 10,
            torch.full_like(t, 10.0),
            t + 20,
            torch.full_like(t, 20.0),
            np.tile([1, 2], (t.shape[0], 1)),
        )
    assert whole.summary([4]) == parts.summary([4])


def test_mape_floor_and_positions():
    # true speed 0.5 m/s is floored at 1 m/s: |0.5| / 1 = 50 %
    acc = _acc_with(
        [[[0.5, 0.5, 0.5, 0.5]], [[1.0, 1.0, 1.0, 1.0]]],
        [[[0.0] * 4]] * 2,
        true_v=[[[0.5] * 4], [[10.0] * 4]],
        positions=[[1], [3]],
    )
    assert acc.summary([4])["speed_mape"][4] == pytest.approx((50 + 10) / 2)
    assert acc.positions == [1, 3]
    assert acc.summary([4], position=3)["speed_rmse"][4] == pytest.approx(1.0)
    assert acc.summary([4], position=1)["speed_rmse"][4] == pytest.approx(0.5)
