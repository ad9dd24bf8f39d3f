import numpy as np
import pytest
import torch

from cpidlm.data.errors import DataError
from cpidlm.data.features import follower_features
from cpidlm.data.platoon import FEATURES, Platoon
from tests.conftest import make_platoon


def test_gap_and_features_by_name():
    p = make_platoon(n_vehicles=3, spacing=20.0)
    assert p.gap.shape == (2, p.n_steps)
    np.testing.assert_allclose(p.gap, 15.5)  # 20 m front to front minus a 4.5 m car
    f = p.features()
    assert f.shape == (2, p.n_steps, len(FEATURES))
    np.testing.assert_allclose(f[..., FEATURES.index("gap")], 15.5)
    np.testing.assert_allclose(f[..., FEATURES.index("dv")], 0.0)
    np.testing.assert_allclose(f[..., FEATURES.index("v_lead")], p.v[:-1])


def test_features_numpy_and_torch_agree_on_any_vehicle_axis():
    rng = np.random.default_rng(1)
    x, v, a = (rng.normal(size=(4, 3, 7)) for _ in range(3))
    length = rng.uniform(3, 6, size=(4, 3))
    ref = follower_features(x, v, a, length[:, :, None][..., 0], vehicle_axis=-2)
    got = follower_features(*(torch.tensor(z) for z in (x, v, a, length)), vehicle_axis=-2).numpy()
    np.testing.assert_allclose(ref, got)
    # (B, n) at one step with vehicle axis -1 equals slicing the time series
    step = follower_features(x[..., 2], v[..., 2], a[..., 2], length, vehicle_axis=-1)
    np.testing.assert_allclose(step, ref[:, :, 2])
    np.testing.assert_allclose(ref[..., 3], x[:, :-1] - x[:, 1:] - length[:, :-1, None])


def test_pair_and_slice_keep_ids_and_time():
    p = make_platoon(n_vehicles=4)
    pair = p.pair(2)
    assert pair.vehicle_ids == (p.vehicle_ids[1], p.vehicle_ids[2])
    np.testing.assert_array_equal(pair.x, p.x[1:3])
    s = p.slice_time(10, 60)
    assert s.n_steps == 50 and s.t0 == pytest.approx(1.0)
    with pytest.raises(IndexError):
        p.pair(0)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d["x"].__setitem__((1, 5), np.nan), "NaN or inf"),
        (lambda d: d["v"].__setitem__((0, 3), np.inf), "NaN or inf"),
        (lambda d: d["x"].__setitem__((1, slice(None)), d["x"][0] - 1.0), "negative net gap"),
    ],
)
def test_validate_names_the_problem(mutate, message):
    p = make_platoon()
    fields = {"x": p.x.copy(), "v": p.v.copy(), "a": p.a.copy()}
    mutate(fields)
    bad = Platoon(
        "bad", p.vehicle_ids, fields["x"], fields["v"], fields["a"], p.length, source="f.csv"
    )
    with pytest.raises(DataError, match=message) as err:
        bad.validate()
    assert str(err.value).startswith("f.csv")
    assert "\n" not in str(err.value)


def test_validate_short_platoon_and_shapes():
    p = make_platoon(steps=40)
    with pytest.raises(DataError, match="fewer than the 100 needed"):
        p.validate(min_steps=100)
    with pytest.raises(DataError, match="expected"):
        Platoon("p", ("a", "b"), np.zeros((3, 5)), np.zeros((3, 5)), np.zeros((3, 5)), np.ones(2))
    with pytest.raises(DataError, match="repeat"):
        Platoon("p", ("a", "a"), np.zeros((2, 5)), np.zeros((2, 5)), np.zeros((2, 5)), np.ones(2))
