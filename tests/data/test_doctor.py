"""The data doctor (python -m cpidlm.data.check): every problem at once with the override
that repairs it, and the three situations of raw public files loading after one run of
it and one command with its overrides."""

from __future__ import annotations

import time

import numpy as np
import pandas as pd
import pytest

from cpidlm.data.check import main
from cpidlm.data.datamodule import prepare_data
from cpidlm.data.doctor import diagnose, position_noise
from cpidlm.data.doctor_targets import data_config
from cpidlm.data.edge_repairs import COPY_TOLERANCE
from cpidlm.data.errors import DataError
from cpidlm.data.findings import Findings
from cpidlm.data.interchange import read_interchange, to_frame
from cpidlm.data.loading import load_checked
from cpidlm.data.quality import QualityConfig
from tests.conftest import make_platoon
from tests.data._doctor_cases import LAP, raw_swap_file, ring_file, track_gaps_file


def _load_with(path, overrides):
    """What train.py and evaluate.py read with the doctor's overrides (data=interchange)."""
    cfg, _ = data_config(str(path), [f"{k}={v}" for k, v in overrides.items()])
    cfg = {**cfg, "history": 10, "split": {"method": "all_test"}}
    return prepare_data(cfg)


def test_ring_road_with_a_lap_offset_and_a_shared_vehicle(tmp_path):
    diag = diagnose(str(ring_file(tmp_path / "ring.csv")))
    assert diag.overrides == {
        "data.quality.lap_length": str(LAP).rstrip("0").rstrip("."),
        "data.quality.repeated_ids": "same_vehicle",
    }
    assert {"position_jump", "negative_gap", "repeated_ids"} <= {f.rule for f in diag.findings}
    assert diag.loads and len(diag.platoons) == 2
    data = _load_with(tmp_path / "ring.csv", diag.overrides)
    for p in data.splits["test"]:
        np.testing.assert_allclose(p.gap, 15.5, atol=1e-9)  # 20 m apart, 4.5 m long


def test_test_track_with_gaps_an_overlap_and_a_pull_away_mismatch(tmp_path):
    diag = diagnose(str(track_gaps_file(tmp_path / "track.csv")))
    assert diag.overrides == {
        "data.loader.resample": "true",
        "data.loader.split_at_gaps": "1",
        "data.quality.speed_ratio": "2.1",  # the worst ratio and 10 % more
        "data.loader.negative_gaps": "trim",
    }
    ratio = next(f for f in diag.findings if f.rule == "speed_ratio")
    assert ratio.detail["unit"] is None and 1.8 < ratio.detail["worst"] < 1.91
    data = _load_with(tmp_path / "track.csv", diag.overrides)
    assert [p.platoon_id for p in data.splits["test"]] == ["track-1#0", "track-1#1", "track-1#2"]
    assert all((p.gap > 0).all() for p in data.splits["test"])


def test_raw_file_with_an_id_swap_is_split_and_smoothed(tmp_path):
    diag = diagnose(str(raw_swap_file(tmp_path / "raw.csv")))
    assert diag.noise == pytest.approx(0.3, abs=0.03)
    assert diag.overrides == {
        "data.loader.smooth": "{method:kalman,position_noise:0.3,jerk_noise:1}",
        "data.loader.split_at_jumps": "true",
    }
    assert "data.quality.speed_ratio" not in diag.overrides  # the rule stays on
    data = _load_with(tmp_path / "raw.csv", diag.overrides)
    pieces = {p.platoon_id: p for p in data.splits["test"]}
    assert sorted(pieces) == ["raw-1#0", "raw-1#1", "raw-2"]
    assert pieces["raw-1#0"].time[-1] < 20.0 and pieces["raw-1#1"].time[0] >= 30.0
    for p in pieces.values():
        assert np.abs(p.a).max() < 5.0 and np.diff(p.x, axis=0).min() < -COPY_TOLERANCE


def test_collect_mode_reports_what_load_mode_raises_first(tmp_path):
    path = ring_file(tmp_path / "ring.csv")
    loader = {"_target_": "cpidlm.data.interchange.read_interchange", "path": str(path)}
    with pytest.raises(DataError) as first:
        load_checked({**loader, "negative_gaps": "keep"}, QualityConfig(), "ring")
    sink = Findings(collect=True)
    load_checked(loader, QualityConfig(), "ring", sink)
    assert str(first.value) == f"{sink.items[0].where}: {sink.items[0].message}"
    assert len(sink) == 6 and sink.items[0].detail["lap"] == LAP


def test_command_exit_status_and_fix(tmp_path, capsys):
    path = raw_swap_file(tmp_path / "raw.csv")
    out = tmp_path / "fixed.csv"
    assert main([f"target={path}", f"fix={out}"]) == 1
    printed = capsys.readouterr().out
    assert "[position_jump]" in printed and "loads into 3 platoons" in printed
    repairs = (tmp_path / "fixed.csv.repairs.txt").read_text()
    assert "split_at_jumps=true" in repairs and "positions smoothed by kalman" in repairs
    assert main([f"target={out}"]) == 0  # the repaired file loads as it is
    assert "0 problems" in capsys.readouterr().out
    assert len(read_interchange(out).platoons) == 3


def test_a_clean_file_has_no_problems(tmp_path, capsys):
    path = tmp_path / "clean.csv"
    to_frame([make_platoon(3, pid="a"), make_platoon(3, pid="b")]).to_csv(path, index=False)
    assert main([f"target={path}"]) == 0
    assert "loads into 2 platoons, 6 vehicles as given" in capsys.readouterr().out


def test_the_command_takes_key_values_and_names_what_is_wrong_in_one_line(tmp_path, capsys):
    """target= and fix= are the command's; data= and data.<key>= are the reader overrides
    the doctor reads with; the old positional forms are refused with the new spelling."""
    path = tmp_path / "clean.csv"
    to_frame([make_platoon(3, pid="a")]).to_csv(path, index=False)
    cases = [
        ([str(path)], f"error: {path}: name the data to check as target={path}"),
        ([f"target={path}", "--fix", "x.csv"], "error: --fix: write the repaired data with fix="),
        ([], "error: target: give the data to check: target=<file or folder>, or data=<name>"),
        ([f"target={path}", "data=synthetic"], "error: target: give target=<path> or data="),
        ([f"target={path}", "fix=out.txt"], "error: fix: out.txt: the interchange format"),
    ]
    for args, expected in cases:
        with pytest.raises(SystemExit) as exit_:
            main(args)
        message = capsys.readouterr().err.strip()
        assert exit_.value.code == 2 and "\n" not in message and message.startswith(expected)
    # a reader override reaches the doctor: the given unit is read, reported and kept
    assert main([f"target={path}", "data.loader.negative_gaps=drop"]) == 0


def test_overrides_given_are_kept_and_not_suggested_again(tmp_path):
    diag = diagnose(str(ring_file(tmp_path / "ring.csv")), ["data.quality.lap_length=400"])
    assert diag.overrides == {"data.quality.repeated_ids": "same_vehicle"} and diag.loads


def test_a_bad_override_is_one_line(tmp_path):
    path = ring_file(tmp_path / "ring.csv")
    with pytest.raises(DataError, match="an override is data"):
        diagnose(str(path), ["lap_length=400"])
    with pytest.raises(DataError, match="unknown key"):
        diagnose(str(path), ["data.quality.lap=400"])


def test_position_noise_of_smooth_and_raw_positions():
    smooth = make_platoon(3, accel=0.5)
    assert position_noise([smooth]) < 1e-6
    rng = np.random.default_rng(1)
    noisy = make_platoon(3, steps=2000)
    object.__setattr__(noisy, "x", noisy.x + 0.2 * rng.standard_normal(noisy.x.shape))
    assert position_noise([noisy]) == pytest.approx(0.2, rel=0.1)


TABLE_CASES = [
    # (id, mutation of a clean two-platoon table, rule, fragment of the one-line error)
    ("header only", lambda df: df.iloc[:0], "empty", "header but no rows"),
    (
        "time goes back",  # the second half of vehicle a:1 restarts its clock
        lambda df: df.assign(
            t=np.where((df.vehicle_id == "a:1") & (df.t >= 6.0), df.t - 5.95, df.t)
        ),
        "time_order",
        "time goes back from t = 5.9 s to 0.05 s for vehicle a:1",
    ),
    (
        "hole in positions",
        lambda df: df[df.position != 1].reset_index(drop=True),
        "position_hole",
        "positions [0, 2] are not 0, 1, 2",
    ),
]


@pytest.mark.parametrize(
    "case, mutate, rule, fragment", TABLE_CASES, ids=[c[0] for c in TABLE_CASES]
)
def test_table_problems_are_one_line_and_found_by_the_doctor(
    tmp_path, case, mutate, rule, fragment
):
    path = tmp_path / "user.csv"
    frame = to_frame([make_platoon(3, pid="a"), make_platoon(3, pid="b")])
    mutate(frame).to_csv(path, index=False)
    with pytest.raises(DataError, match="user.csv") as err:
        read_interchange(path)
    assert fragment in str(err.value) and "\n" not in str(err.value)
    diag = diagnose(str(path))
    assert rule in {f.rule for f in diag.findings} and not diag.loads
    assert fragment in diag.remaining


def test_a_reader_returning_no_platoons_names_the_file(tmp_path):
    path = tmp_path / "overlaps.csv"
    frame = to_frame([make_platoon(2, spacing=3.0, pid="a")])  # 3 m apart, 4.5 m long
    frame.to_csv(path, index=False)
    loader = {
        "_target_": "cpidlm.data.interchange.read_interchange",
        "path": str(path),
        "negative_gaps": "drop",
    }
    with pytest.raises(DataError) as err:
        load_checked(loader, QualityConfig(), "mine")
    message = str(err.value)
    assert message.startswith(str(path)) and "1 platoons dropped: a: net gap <= 0" in message
    assert "python -m cpidlm.data.check" in message


def test_layouts_are_told_apart(tmp_path):
    wide = tmp_path / "w.csv"
    pd.DataFrame({"t1": [0.0, 0.1], "ID1": [1, 1], "Y1": [0.0, 1.0]}).to_csv(wide, index=False)
    assert data_config(str(wide))[1] == "wide platoons"
    other = tmp_path / "o.csv"
    pd.DataFrame({"time": [0.0], "pos": [1.0]}).to_csv(other, index=False)
    with pytest.raises(DataError, match="none of the layouts"):
        data_config(str(other))


@pytest.mark.realdata
@pytest.mark.parametrize(
    "name",
    ["ngsim_i80_platoons", "ngsim_i80_pairs", "openacc_astazero", "ngsim_coifman_li"],
)
def test_the_shared_data_sets_load_as_configured(data_root, name):
    start = time.perf_counter()
    diag = diagnose(f"data={name}", [f"data.loader.path={_path(data_root, name)}"])
    assert time.perf_counter() - start < 60.0
    assert diag.loads and not diag.findings and not diag.overrides, diag.findings
    assert diag.notes  # what the readers report: lengths, units, repairs


def _path(root, name):
    return {
        "ngsim_i80_platoons": root / "ngsim-i80-platoons",
        "ngsim_i80_pairs": root / "ngsim-i80-pairs",
        "openacc_astazero": root / "openacc-astazero",
        "ngsim_coifman_li": root / "ngsim-i80-coifman-li-2017" / "CoifmanAndLi2017.mat",
    }[name]
