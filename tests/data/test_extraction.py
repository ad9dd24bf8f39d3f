"""Platoon extraction from Preceding links: the chain rules, selection, smoothing, real data."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpidlm.data.errors import DataError
from cpidlm.data.extraction import extract_platoons
from cpidlm.data.ngsim import read_ngsim
from tests.conftest import require_folder
from tests.data._ngsim_fixtures import check_chain_invariants, index_raw, make_raw


def _ids(platoon) -> list[int]:
    return [int(v.rsplit(":", 1)[1]) for v in platoon.vehicle_ids]


def _by_frames(result):
    return sorted(result.platoons, key=lambda p: (p.meta["frames"], p.vehicle_ids))


def test_full_columns_give_one_platoon_per_lane_in_front_to_back_order():
    raw = make_raw(n_lanes=2, n_vehicles=5, n_frames=300)
    result = extract_platoons(raw, min_vehicles=4, min_duration=15.0)
    assert [_ids(p) for p in result.platoons] == [
        [101, 102, 103, 104, 105],
        [201, 202, 203, 204, 205],
    ]
    p = result.platoons[0]
    assert p.platoon_id == "test:101_102_103_104_105@10-309"
    assert p.n_steps == 300 and p.t0 == pytest.approx(1.0) and p.dt == pytest.approx(0.1)
    assert p.lane == 1 and p.meta["frames"] == (10, 309)
    first = raw[raw.vehicle_id == "test:101"]
    np.testing.assert_allclose(p.x[0], first["y"])
    np.testing.assert_allclose(p.length[0], first["length"].iloc[0])
    indexed = index_raw(raw)
    for q in result.platoons:
        check_chain_invariants(q, indexed)
    # a shorter minimum keeps the same maximal chains; a longer one finds none
    assert len(extract_platoons(raw, min_vehicles=2, min_duration=1.0).platoons) == 2
    assert extract_platoons(raw, min_vehicles=2, min_duration=31.0).platoons == []


def test_rows_in_any_order_give_the_same_platoons():
    raw = make_raw(n_lanes=2, n_vehicles=4, n_frames=200)
    shuffled = raw.sample(frac=1.0, random_state=1)
    a = extract_platoons(raw, min_vehicles=3, min_duration=10.0).platoons
    b = extract_platoons(shuffled, min_vehicles=3, min_duration=10.0).platoons
    assert [p.platoon_id for p in a] == [p.platoon_id for p in b]
    np.testing.assert_array_equal(a[0].x, b[0].x)


def _change_lane(raw: pd.DataFrame, vehicle: str, from_frame: int, new_lane: int) -> pd.DataFrame:
    """Move ``vehicle`` to ``new_lane`` from ``from_frame`` on; its follower then follows the
    vehicle ahead of it, and it has no leader or follower in the new lane."""
    raw = raw.copy()
    lane_of = raw.set_index("vehicle_id")["lane"].groupby(level=0).first()
    n = int(vehicle.rsplit(":", 1)[1])
    prefix = vehicle.rsplit(":", 1)[0]
    ahead, behind = f"{prefix}:{n - 1}", f"{prefix}:{n + 1}"
    late = raw["frame"] >= from_frame
    raw.loc[late & (raw.vehicle_id == vehicle), ["lane", "preceding", "following"]] = [
        new_lane,
        None,
        None,
    ]
    raw.loc[late & (raw.vehicle_id == behind), "preceding"] = ahead
    raw.loc[late & (raw.vehicle_id == ahead), "following"] = behind
    assert lane_of[vehicle] != new_lane
    return raw


def test_lane_change_ends_the_chain_and_a_new_one_starts():
    raw = _change_lane(make_raw(n_lanes=1, n_vehicles=5, n_frames=300), "test:103", 160, 4)
    # vehicle 103 keeps x ahead of 104 but is in lane 4: 104 now follows 102 (gap ~ 35 m)
    result = extract_platoons(raw, min_vehicles=4, min_duration=10.0)
    got = [(_ids(p), p.meta["frames"]) for p in _by_frames(result)]
    assert got == [([101, 102, 103, 104, 105], (10, 159)), ([101, 102, 104, 105], (160, 309))]
    indexed = index_raw(raw)
    for p in result.platoons:
        check_chain_invariants(p, indexed)
    # without the lane rule the vehicle in lane 4 is still a valid leader until 160
    loose = extract_platoons(raw, min_vehicles=4, min_duration=10.0, require_same_lane=False)
    assert [(_ids(p), p.meta["frames"]) for p in _by_frames(loose)] == got
    assert all(p.lane is None for p in loose.platoons)


def test_a_missing_link_frame_splits_the_chain_and_is_reported():
    raw = make_raw(n_lanes=1, n_vehicles=4, n_frames=300)
    raw.loc[(raw.vehicle_id == "test:103") & (raw.frame == 150), "preceding"] = None
    raw = raw[~((raw.vehicle_id == "test:101") & (raw.frame.between(200, 201)))]
    result = extract_platoons(raw, min_vehicles=3, min_duration=4.0, max_overlap=1.0)
    got = {(tuple(_ids(p)), p.meta["frames"]) for p in result.platoons}
    assert ((101, 102, 103, 104), (10, 149)) in got
    assert ((101, 102, 103, 104), (151, 199)) in got
    assert ((101, 102, 103, 104), (202, 309)) in got
    assert ((102, 103, 104), (151, 309)) in got  # 101's missing frames do not break 102-104
    dropped = {d["reason"]: d["count"] for d in result.report.dropped}
    assert dropped["the preceding vehicle has no row at that frame"] == 2


def test_link_to_a_vehicle_that_is_not_immediately_ahead_is_rejected():
    raw = make_raw(n_lanes=1, n_vehicles=4, n_frames=200)
    raw.loc[raw.vehicle_id == "test:104", "preceding"] = "test:102"  # skips 103
    result = extract_platoons(raw, min_vehicles=2, min_duration=5.0)
    assert [_ids(p) for p in result.platoons] == [[101, 102, 103]]
    reasons = {d["reason"] for d in result.report.dropped}
    assert "another vehicle is between the follower and its preceding vehicle" in reasons
    lax = extract_platoons(raw, min_vehicles=2, min_duration=5.0, check_immediate=False)
    # 102 then leads two followers: two chains share the 101-102 link (50 % overlap)
    assert sorted(_ids(p) for p in lax.platoons) == [[101, 102, 103], [101, 102, 104]]


def test_negative_net_gaps_break_the_link_or_raise():
    raw = make_raw(n_lanes=1, n_vehicles=3, n_frames=200)
    sel = (raw.vehicle_id == "test:102") & raw.frame.between(100, 104)
    raw.loc[sel, "length"] = 40.0  # longer than the spacing: 103 overlaps it
    result = extract_platoons(raw, min_vehicles=3, min_duration=5.0)
    assert [p.meta["frames"] for p in _by_frames(result)] == [(10, 99), (105, 209)]
    assert any("net gap <= 0" in d["reason"] and d["count"] == 5 for d in result.report.dropped)
    with pytest.raises(
        DataError, match=r"negative net gap .* between test:102 and test:103 at frame 100"
    ):
        extract_platoons(raw, min_vehicles=3, negative_gaps="error")


def test_platoon_shorter_than_the_required_steps_raises():
    raw = make_raw(n_lanes=1, n_vehicles=3, n_frames=80)
    with pytest.raises(DataError, match=r"lasts the 100 steps \(10.0 s\) required; the longest"):
        extract_platoons(raw, min_vehicles=3, min_duration=1.0, min_steps=100)
    ok = extract_platoons(raw, min_vehicles=3, min_duration=1.0, min_steps=80)
    assert ok.platoons[0].n_steps == 80
    with pytest.raises(DataError, match="fewer than the 100 needed"):
        ok.platoons[0].validate(min_steps=100)


def test_max_vehicles_gives_sliding_chains_and_max_overlap_thins_them():
    raw = make_raw(n_lanes=1, n_vehicles=8, n_frames=200, spacing=15.0)
    every = extract_platoons(raw, min_vehicles=6, max_vehicles=6, min_duration=5.0, max_overlap=1.0)
    assert [_ids(p)[0] for p in every.platoons] == [101, 102, 103]
    assert all(p.n_vehicles == 6 for p in every.platoons)
    thin = extract_platoons(raw, min_vehicles=6, max_vehicles=6, min_duration=5.0, max_overlap=0.5)
    assert [_ids(p)[0] for p in thin.platoons] == [101]
    assert any(d["what"] == "candidate platoons" and d["count"] == 2 for d in thin.report.dropped)


def test_disjoint_selection_never_reuses_a_link_frame():
    raw = _change_lane(make_raw(n_lanes=1, n_vehicles=6, n_frames=300), "test:104", 150, 3)
    result = extract_platoons(raw, min_vehicles=2, min_duration=5.0, max_overlap=0.0)
    used = set()
    for p in result.platoons:
        s, e = p.meta["frames"]
        for vid in p.vehicle_ids[1:]:
            cells = {(vid, f) for f in range(s, e + 1)}
            assert not cells & used
            used |= cells


def test_savgol_smoothing_per_vehicle_keeps_the_chain_and_is_consistent():
    raw = make_raw(n_lanes=1, n_vehicles=3, n_frames=300)
    rng = np.random.default_rng(2)
    noisy = raw.assign(y=raw["y"] + rng.normal(0.0, 0.05, len(raw)))
    plain = extract_platoons(noisy, min_vehicles=3).platoons[0]
    smooth = extract_platoons(noisy, min_vehicles=3, smoothing="savgol").platoons[0]
    assert smooth.meta["smoothing"] == "savgol"
    truth = extract_platoons(raw, min_vehicles=3).platoons[0]
    err = lambda p: float(np.sqrt(np.mean((p.x - truth.x) ** 2)))  # noqa: E731
    assert err(smooth) < 0.6 * err(plain)
    assert np.sqrt(np.mean((smooth.v - truth.v) ** 2)) < 0.1  # derived from positions
    assert np.sqrt(np.mean((smooth.a - truth.a) ** 2)) < 0.3
    check_chain_invariants(smooth, index_raw(noisy), smoothed=True)
    wide = extract_platoons(
        noisy, min_vehicles=3, smoothing="savgol", smoothing_kwargs={"window": 4.1}
    ).platoons[0]
    assert err(wide) < err(smooth)


def test_bad_raw_tables_are_refused():
    raw = make_raw(n_lanes=1, n_vehicles=3, n_frames=50)
    with pytest.raises(DataError, match="lacks column"):
        extract_platoons(raw.drop(columns=["preceding"]))
    bad = raw.copy()
    bad.loc[5, "y"] = np.nan
    with pytest.raises(DataError, match=r"column 'y' has 1 NaN or inf"):
        extract_platoons(bad)
    dup = pd.concat([raw, raw.iloc[[3]]])
    with pytest.raises(DataError, match="duplicate frames for vehicle test:101: frame 13"):
        extract_platoons(dup)
    with pytest.raises(ValueError, match="unknown smoothing"):
        extract_platoons(raw, smoothing="lowess")


@st.composite
def _corrupted_tables(draw):
    raw = make_raw(n_lanes=2, n_vehicles=5, n_frames=120, seed=draw(st.integers(0, 5)))
    rng = np.random.default_rng(draw(st.integers(0, 10_000)))
    n_bad = draw(st.integers(0, 40))
    rows = rng.choice(len(raw), size=n_bad, replace=False)
    ids = raw["vehicle_id"].unique()
    raw.loc[raw.index[rows], "preceding"] = rng.choice(np.r_[ids, [None]], size=n_bad)
    drop = rng.choice(len(raw), size=draw(st.integers(0, 20)), replace=False)
    raw.loc[raw.index[rng.choice(len(raw), size=5)], "lane"] = 3
    return raw.drop(index=raw.index[drop])


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_corrupted_tables(), st.sampled_from([0.0, 0.5, 1.0]))
def test_every_platoon_satisfies_the_chain_invariants_on_corrupted_tables(raw, overlap):
    result = extract_platoons(raw, min_vehicles=2, min_duration=1.0, max_overlap=overlap)
    indexed = index_raw(raw)
    for p in result.platoons:
        check_chain_invariants(p, indexed)
    assert len({p.platoon_id for p in result.platoons}) == len(result.platoons)


# -- real data -----------------------------------------------------------------------------


@pytest.mark.realdata
@pytest.mark.parametrize(
    ("folder", "name", "min_platoons"),
    [
        ("ngsim-i80-coifman-li-2017", "CoifmanAndLi2017.mat", 5),
        ("ngsim-i80-pairs-lanes", "pairs.parquet", 12),
    ],
)
def test_chains_of_four_in_real_ngsim_satisfy_the_invariants(data_root, folder, name, min_platoons):
    path = require_folder(data_root, folder) / name
    raw, _ = read_ngsim(path)
    result = extract_platoons(raw, min_vehicles=4, min_duration=15.0)
    assert len(result.platoons) >= min_platoons
    indexed = index_raw(raw)
    for p in result.platoons:
        assert p.n_vehicles >= 4 and p.duration >= 15.0
        check_chain_invariants(p, indexed)
    smoothed = extract_platoons(raw, min_vehicles=4, min_duration=15.0, smoothing="savgol")
    for p in smoothed.platoons:
        check_chain_invariants(p, indexed, smoothed=True)
