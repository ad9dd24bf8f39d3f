"""Readers and writer of the official NGSIM layout and of the pairs-lanes table."""

from __future__ import annotations

import datetime as _dt

import numpy as np
import pandas as pd
import pytest
import scipy.io

from cpidlm.data.errors import DataError
from cpidlm.data.ngsim import (
    NGSIM_COLUMNS,
    RAW_COLUMNS,
    pairs_lanes_to_raw,
    read_ngsim,
    read_ngsim_pairs_lanes,
    write_ngsim_csv,
)
from cpidlm.data.units import DEFAULT_VEHICLE_LENGTH, FOOT
from tests.conftest import require_folder
from tests.data._ngsim_fixtures import make_raw


@pytest.fixture
def raw() -> pd.DataFrame:
    return make_raw(n_lanes=2, n_vehicles=3, n_frames=60)


@pytest.fixture
def csv_table(raw, tmp_path) -> pd.DataFrame:
    """The official-layout table of ``raw`` as written by :func:`write_ngsim_csv`."""
    path = write_ngsim_csv(raw, tmp_path / "written.csv")
    return pd.read_csv(path)


def _write(table: pd.DataFrame, tmp_path, name: str = "bad.csv"):
    path = tmp_path / name
    table.to_csv(path, index=False)
    return path


def _error(path, **kw) -> str:
    with pytest.raises(DataError) as info:
        read_ngsim(path, **kw)
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message
    return message


# -- round trip ----------------------------------------------------------------------------


def test_write_then_read_round_trip_converts_feet_and_keeps_links(raw, tmp_path):
    path = write_ngsim_csv(raw, tmp_path / "trajectories.csv")
    table = pd.read_csv(path)
    assert list(table.columns) == list(NGSIM_COLUMNS)
    first = table.iloc[0]
    assert first["Local_Y"] == pytest.approx(raw["y"].iloc[0] / FOOT, abs=1e-3)
    # Space_Headway is front to front, in feet, from the preceding vehicle's row
    follower = table[(table.Vehicle_ID == 102) & (table.Frame_ID == 20)].iloc[0]
    leader = table[(table.Vehicle_ID == 101) & (table.Frame_ID == 20)].iloc[0]
    assert follower["Space_Headway"] == pytest.approx(
        leader["Local_Y"] - follower["Local_Y"], abs=2e-3
    )
    assert follower["Preceding"] == 101 and leader["Following"] == 102 and leader["Preceding"] == 0

    back, report = read_ngsim(path, period="test")
    assert list(back.columns) == list(RAW_COLUMNS)
    assert back.attrs["source"] == str(path)
    assert len(back) == len(raw)
    expected = raw.sort_values(["vehicle_id", "frame"]).reset_index(drop=True)
    assert (back["vehicle_id"].astype(str).to_numpy() == expected["vehicle_id"].to_numpy()).all()
    for col in ("y", "v", "a", "length"):
        np.testing.assert_allclose(back[col], expected[col], atol=1e-3 * FOOT)
    np.testing.assert_allclose(back["t"], back["frame"] * 0.1)
    prec = back["preceding"].astype(object).where(back["preceding"].notna(), None)
    assert (prec.to_numpy() == expected["preceding"].to_numpy()).all()
    assert back["following"].astype(str)[back["vehicle_id"] == "test:101"].eq("test:102").all()
    assert any("ft to SI" in n for n in report.notes)


def test_default_namespace_is_the_file_name(raw, tmp_path):
    path = write_ngsim_csv(raw, tmp_path / "Trajectories-0400-0415.csv")
    back, _ = read_ngsim(path)
    assert back["vehicle_id"].astype(str).iloc[0] == "trajectories-0400-0415:101"


def test_case_insensitive_names_and_export_columns_with_location_filter(csv_table, tmp_path):
    other = csv_table.copy()
    other["Vehicle_ID"] += 1000
    other.loc[other.Preceding > 0, "Preceding"] += 1000
    other.loc[other.Following > 0, "Following"] += 1000
    both = pd.concat([csv_table.assign(Location="i-80"), other.assign(Location="us-101")])
    for extra in ("O_Zone", "D_Zone", "Int_ID", "Section_ID", "Direction", "Movement"):
        both[extra] = 0
    both = both.rename(columns={c: c.lower() for c in both.columns})  # v_length, vehicle_id, ...
    path = _write(both, tmp_path, "export.csv")

    raw80, report = read_ngsim(path, location="I80")  # case and dash ignored
    assert len(raw80) == len(csv_table)
    assert raw80["vehicle_id"].astype(str).str.startswith("i-80:").all()
    assert {d["count"] for d in report.dropped if d["what"] == "rows"} == {len(other)}
    assert "several locations" in _error(path)
    assert "no rows of location" in _error(path, location="peachtree")


def _utc_ms(year, month, day, hour, minute) -> int:
    when = _dt.datetime(year, month, day, hour, minute, tzinfo=_dt.timezone.utc)
    return int(when.timestamp() * 1000)


def test_several_recording_periods_are_told_apart_by_global_time(csv_table, tmp_path):
    # I-80 4:00 pm and 5:00 pm PDT (UTC-7) on 13 April 2005, the same vehicle ids reused
    p1 = csv_table.assign(Global_Time=_utc_ms(2005, 4, 13, 22, 59) + 100 * csv_table.Frame_ID)
    p2 = csv_table.assign(Global_Time=_utc_ms(2005, 4, 14, 0, 0) + 100 * csv_table.Frame_ID)
    path = _write(pd.concat([p1, p2]).assign(Location="i-80"), tmp_path, "periods.csv")

    both, report = read_ngsim(path, location="i-80")
    ids = set(both["vehicle_id"].astype(str))
    assert "i-80-0400:101" in ids and "i-80-0500:101" in ids
    assert len(both) == 2 * len(csv_table)
    assert both.attrs["periods"] == ["i-80-0400", "i-80-0500"]
    linked = both[both["vehicle_id"] == "i-80-0500:102"]["preceding"].astype(str)
    assert (linked == "i-80-0500:101").all()

    late, _ = read_ngsim(path, location="i-80", period="0500-0515")
    assert len(late) == len(csv_table)
    assert late["vehicle_id"].astype(str).str.startswith("0500-0515:").all()
    assert "matches none" in _error(path, location="i-80", period="0515-0530")


def test_rows_out_of_order_are_sorted_and_reported(csv_table, raw, tmp_path):
    shuffled = csv_table.sample(frac=1.0, random_state=3)
    back, report = read_ngsim(_write(shuffled, tmp_path, "shuffled.csv"), period="test")
    ordered, _ = read_ngsim(_write(csv_table, tmp_path, "ordered.csv"), period="test")
    pd.testing.assert_frame_equal(back, ordered)
    assert any("not contiguous" in n for n in report.notes)


def test_headerless_whitespace_txt(csv_table, tmp_path):
    path = tmp_path / "trajectories-0400-0415.txt"
    csv_table.to_csv(path, sep=" ", header=False, index=False)
    back, _ = read_ngsim(path, period="test")
    assert len(back) == len(csv_table)
    np.testing.assert_allclose(back["y"].iloc[0], csv_table["Local_Y"].iloc[0] * FOOT)


def test_mat_layout_with_zero_lengths_gets_default_length(csv_table, tmp_path):
    data = csv_table[list(NGSIM_COLUMNS)].to_numpy(dtype=float)
    for name in ("v_Length", "Global_Time", "Space_Headway", "Time_Headway"):
        data[:, NGSIM_COLUMNS.index(name)] = 0.0
    path = tmp_path / "Coifman.mat"
    scipy.io.savemat(path, {"data": data})
    back, report = read_ngsim(path, period="cl")
    assert len(back) == len(csv_table)
    np.testing.assert_allclose(back["length"], DEFAULT_VEHICLE_LENGTH)
    assert any("default 4.5 m" in n for n in report.notes)
    np.testing.assert_allclose(np.sort(back["v"]), np.sort(csv_table["v_Vel"] * FOOT))
    assert back["vehicle_id"].astype(str).str.startswith("cl:").all()

    scipy.io.savemat(tmp_path / "wide.mat", {"data": np.zeros((4, 17))})
    assert "expected (rows, 18)" in _error(tmp_path / "wide.mat")
    assert "no variable 'other'" in _error(path, variable="other")


# -- bad input -----------------------------------------------------------------------------


def test_missing_column_is_named(csv_table, tmp_path):
    message = _error(_write(csv_table.drop(columns=["v_Vel"]), tmp_path))
    assert "missing column(s) v_Vel" in message


def test_metric_file_declared_in_feet_is_rejected(raw, tmp_path):
    metric = raw.copy()
    for col in ("y", "v", "a", "length"):
        metric[col] = metric[col] * FOOT  # the writer's division by FOOT leaves metres
    path = write_ngsim_csv(metric, tmp_path / "metric.csv")
    message = _error(path)
    assert "feet/metres mismatch suspected" in message and "v_Vel" in message
    back, _ = read_ngsim(path, units="m")
    np.testing.assert_allclose(back["v"].max(), raw["v"].max(), atol=1e-3)


def test_lengths_in_metres_are_rejected_even_with_plausible_speeds(csv_table, tmp_path):
    table = csv_table.assign(v_Length=csv_table.v_Length * FOOT)
    message = _error(_write(table, tmp_path))
    assert "median v_Length" in message


@pytest.mark.parametrize("bad", [np.nan, np.inf, "fast"])
def test_nan_inf_or_text_names_column_and_line(csv_table, tmp_path, bad):
    table = csv_table.astype({"v_Vel": object})
    table.loc[7, "v_Vel"] = bad
    message = _error(_write(table, tmp_path))
    assert "'v_Vel'" in message and "line 9" in message  # header is line 1, row 7 is line 9


def test_time_not_increasing_within_a_vehicle(csv_table, tmp_path):
    table = csv_table.copy()
    table.loc[[3, 4], "Frame_ID"] = table.loc[[4, 3], "Frame_ID"].to_numpy()
    message = _error(_write(table, tmp_path))
    assert "time not increasing within vehicle 101" in message and "line 6" in message


def test_global_time_going_back_within_a_vehicle(csv_table, tmp_path):
    table = csv_table.copy()
    table.loc[5, "Global_Time"] = table.loc[4, "Global_Time"] - 100
    message = _error(_write(table, tmp_path))
    assert "time not increasing within vehicle 101: Global_Time" in message


def test_duplicate_frames_for_a_vehicle(csv_table, tmp_path):
    table = pd.concat([csv_table, csv_table.iloc[[10]]], ignore_index=True)
    message = _error(_write(table, tmp_path))
    assert "duplicate frames for vehicle 101" in message and "Frame_ID" in message


def test_fractional_ids_and_unknown_suffix(csv_table, tmp_path):
    table = csv_table.astype({"Lane_ID": float})
    table.loc[2, "Lane_ID"] = 1.5
    assert "whole numbers" in _error(_write(table, tmp_path))
    assert "unknown NGSIM file type" in _error(tmp_path / "x.xlsx")
    assert "file not found" in _error(tmp_path / "absent.csv")


# -- ngsim-i80-pairs-lanes -----------------------------------------------------------------


def _pairs_lanes_table(raw: pd.DataFrame) -> pd.DataFrame:
    """Pairs 102-101 (frames 10-69) and 103-102 (frames 20-69 without 45) in that layout."""
    by = raw.set_index(["vehicle_id", "frame"])
    parts = []
    for follower, leader, frames in (
        (102, 101, range(10, 70)),
        (103, 102, [f for f in range(20, 70) if f != 45]),
    ):
        f = by.loc[[(f"test:{follower}", fr) for fr in frames]]
        lead = by.loc[[(f"test:{leader}", fr) for fr in frames]]
        parts.append(
            pd.DataFrame(
                {
                    "pair_id": f"{follower}-{leader}",
                    "time": 0.1 * np.arange(len(frames)),
                    "vehicle_id": str(follower),
                    "frame_id": np.asarray(frames, dtype=float),
                    "local_y": f["y"].to_numpy(),
                    "v_length": f["length"].to_numpy(),
                    "v_vel": f["v"].to_numpy(),
                    "v_acc": f["a"].to_numpy(),
                    "lane_id": "1",
                    "preceding": str(leader),
                    "space_headway": lead["y"].to_numpy() - f["y"].to_numpy(),
                    "preceding_local_y": lead["y"].to_numpy(),
                    "preceding_length": lead["length"].to_numpy(),
                    "preceding_vel": lead["v"].to_numpy(),
                    "preceding_acc": lead["a"].to_numpy(),
                }
            )
        )
    table = pd.concat(parts, ignore_index=True)
    return table.astype({"vehicle_id": "category", "preceding": "category", "lane_id": "category"})


def test_pairs_lanes_reader_builds_pairs_and_splits_at_missing_frames(tmp_path):
    raw = make_raw(n_lanes=1, n_vehicles=3, n_frames=60)
    path = tmp_path / "pairs.parquet"
    _pairs_lanes_table(raw).to_parquet(path)
    result = read_ngsim_pairs_lanes(path)
    by_id = {p.platoon_id: p for p in result.platoons}
    assert sorted(by_id) == ["102-101", "103-102/s1", "103-102/s2"]
    p = by_id["102-101"]
    assert p.vehicle_ids == ("i80-0400:101", "i80-0400:102")
    assert p.n_steps == 60 and p.t0 == pytest.approx(1.0) and p.lane == 1
    lead = raw[raw.vehicle_id == "test:101"]
    np.testing.assert_allclose(p.x[0], lead["y"])
    np.testing.assert_allclose(p.length[0], lead["length"].iloc[0])
    assert by_id["103-102/s1"].meta["frames"] == (20, 44)
    assert by_id["103-102/s2"].meta["frames"] == (46, 69)
    assert any("front bumper" in n for n in result.report.notes)
    assert any("split into contiguous pieces" in n for n in result.report.notes)


def test_pairs_lanes_to_raw_merges_roles_without_duplicates():
    raw = make_raw(n_lanes=1, n_vehicles=3, n_frames=60)
    table = _pairs_lanes_table(raw)
    back = pairs_lanes_to_raw(table, period="p")
    assert not back.duplicated(["vehicle_id", "frame"]).any()
    sizes = back.groupby("vehicle_id", observed=True).size()
    assert sizes.to_dict() == {"p:101": 60, "p:102": 60, "p:103": 49}
    v2 = back[back["vehicle_id"] == "p:102"].set_index("frame")
    assert (v2["preceding"].astype(str) == "p:101").all()  # its own follower rows win
    assert v2.loc[30, "following"] == "p:103" and pd.isna(v2.loc[45, "following"])
    v1 = back[back["vehicle_id"] == "p:101"]
    assert v1["preceding"].isna().all() and (v1["lane"] == 1).all()
    truth = raw[raw.vehicle_id == "test:102"].set_index("frame")
    np.testing.assert_allclose(v2["y"], truth.loc[v2.index, "y"])


def test_pairs_lanes_rear_bumper_positions_are_rejected(tmp_path):
    table = _pairs_lanes_table(make_raw(n_lanes=1, n_vehicles=3, n_frames=60))
    table["space_headway"] -= table["preceding_length"]  # as if positions were not fronts
    path = tmp_path / "pairs.parquet"
    table.to_parquet(path)
    with pytest.raises(DataError, match="not the front bumper"):
        read_ngsim_pairs_lanes(path)
    table = _pairs_lanes_table(make_raw(n_lanes=1, n_vehicles=3, n_frames=60))
    table.loc[3, "v_vel"] = np.nan
    table.to_parquet(path)
    with pytest.raises(DataError, match="'v_vel' has 1 NaN"):
        read_ngsim_pairs_lanes(path)
    with pytest.raises(DataError, match="missing column"):
        pairs_lanes_to_raw(table.drop(columns=["preceding_vel"]))


# -- the real files ------------------------------------------------------------------------


@pytest.mark.realdata
def test_coifman_li_mat_reads_in_si(data_root):
    folder = require_folder(data_root, "ngsim-i80-coifman-li-2017")
    raw, report = read_ngsim(folder / "CoifmanAndLi2017.mat", period="coifman-li")
    assert len(raw) == 215_244
    assert raw["vehicle_id"].nunique() == 2_283
    assert raw["frame"].min() >= 1 and raw["frame"].max() == 10_031
    assert set(raw["lane"].unique()) == {1, 2, 3, 4, 5, 6, 9}  # 7 and 8 never occur
    # Local_Y 1242.4-1518.4 ft: an 84 m camera view
    assert raw["y"].min() == pytest.approx(1242.4 * FOOT)
    assert raw["y"].max() - raw["y"].min() == pytest.approx(84.1, abs=0.1)
    assert 5.0 < raw["v"].median() < 10.0
    assert (raw["length"] == DEFAULT_VEHICLE_LENGTH).all()
    assert any("2283 of 2283 vehicles have no length" in n for n in report.notes)
    ahead = raw.dropna(subset=["preceding"]).merge(
        raw[["vehicle_id", "frame", "y"]].rename(columns={"vehicle_id": "preceding", "y": "y_p"}),
        on=["preceding", "frame"],
    )
    assert (ahead["y_p"] > ahead["y"]).all()


@pytest.mark.realdata
def test_pairs_lanes_real_table(data_root):
    folder = require_folder(data_root, "ngsim-i80-pairs-lanes")
    result = read_ngsim_pairs_lanes(folder / "pairs.parquet")
    assert len({p.meta["pair_id"] for p in result.platoons}) == 142
    assert len(result.platoons) == 145  # three pairs miss frames and are split
    assert all((p.gap > 0).all() for p in result.platoons)
    assert {p.lane for p in result.platoons} == {1, 2, 3}
    raw, _ = read_ngsim(folder / "pairs.parquet")
    assert not raw.duplicated(["vehicle_id", "frame"]).any()
    assert raw["vehicle_id"].nunique() == 222


def test_official_layout_in_parquet(csv_table, tmp_path):
    path = tmp_path / "trajectories.parquet"
    csv_table.to_parquet(path)
    back, _ = read_ngsim(path, period="pq")
    assert len(back) == len(csv_table)
    np.testing.assert_allclose(back["v"].max(), csv_table["v_Vel"].max() * FOOT)
    table = csv_table.drop(columns=["Lane_ID"])
    table.to_parquet(path)
    assert "missing column(s) Lane_ID" in _error(path)
