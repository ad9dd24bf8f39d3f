"""Readers that resample to the 0.1 s grid and cut recordings at gaps."""

import numpy as np
import pandas as pd
import pytest

from cpidlm.data.interchange import read_interchange, write_interchange
from cpidlm.data.resample import VehicleTrack, regrid
from tests._commands import assert_one_line, exit_and_message, interchange_file
from tests.conftest import make_platoon


def _track(t, vid="v"):
    return VehicleTrack(vid, t, 10.0 * t + np.sin(t), 10.0 + np.cos(t), -np.sin(t))


def test_resampling_a_recording_on_the_grid_changes_nothing(tmp_path):
    platoons = [make_platoon(3, steps=80, pid="a", accel=0.1)]
    path = write_interchange(platoons, tmp_path / "d.csv")
    plain = read_interchange(path).platoons[0]
    resampled = read_interchange(path, resample=True).platoons[0]
    np.testing.assert_allclose(resampled.x, plain.x, atol=1e-9)
    np.testing.assert_allclose(resampled.v, plain.v, atol=1e-12)
    assert resampled.t0 == plain.t0 and resampled.n_steps == plain.n_steps


@pytest.mark.parametrize("rate", [30.0, 25.0, 1.0])
def test_other_rates_are_interpolated_linearly_onto_the_grid(rate):
    t = np.arange(0.0, 20.0 + 1e-9, 1.0 / rate)
    (piece,) = regrid([_track(t)], 0.1, resample=True, split_at_gaps=None, where="f")
    grid = piece.t0 + 0.1 * np.arange(piece.x.shape[1])
    np.testing.assert_allclose(piece.x[0], np.interp(grid, t, 10.0 * t + np.sin(t)))
    assert piece.t0 == 0.0 and piece.x.shape[1] == 201
    if rate > 10:  # dense samples: linear interpolation is close to the true curve
        np.testing.assert_allclose(piece.v[0], 10.0 + np.cos(grid), atol=2e-3)


def test_a_jittered_clock_is_resampled():
    rng = np.random.default_rng(0)
    t = np.sort(np.arange(0.0, 10.0, 0.1) + rng.uniform(-0.03, 0.03, 100))
    (piece,) = regrid([_track(t)], 0.1, resample=True, split_at_gaps=None, where="f")
    grid = piece.t0 + 0.1 * np.arange(piece.v.shape[1])
    assert t[0] <= grid[0] and grid[-1] <= t[-1]  # inside the recorded span only
    np.testing.assert_allclose(piece.v[0], 10.0 + np.cos(grid), atol=5e-3)


def test_split_at_gaps_cuts_the_platoon_into_pieces(tmp_path):
    path = interchange_file(tmp_path / "u.csv", n_platoons=2, rate=10.0, gaps=(10.0, 3.0))
    result = read_interchange(path, split_at_gaps=1.0)
    ids = [p.platoon_id for p in result.platoons]
    assert ids == ["p0#0", "p0#1", "p1#0", "p1#1"]
    first, second = result.platoons[:2]
    assert first.time[-1] == pytest.approx(9.9) and second.t0 == pytest.approx(13.0)
    assert first.vehicle_ids == second.vehicle_ids
    assert any("cut into 2 platoons" in line for line in result.report.lines())


def test_vehicles_recorded_over_different_spans_share_their_common_span():
    lead, follower = np.arange(0.0, 12.0, 1 / 30), np.arange(2.0, 10.0, 1 / 30)
    (piece,) = regrid([_track(lead, "a"), _track(follower, "b")], 0.1, True, None, where="f")
    assert piece.t0 == pytest.approx(2.0) and piece.x.shape == (2, 80)


RAW_PROBLEMS = [
    ("gap without split_at_gaps", {"gaps": (8.0, 3.0)}, {"resample": True}, "split_at_gaps"),
    ("30 Hz without resample", {"rate": 30.0}, {}, "resample=true"),
    (
        "off the grid inside a piece",
        {"rate": 30.0, "gaps": (8.0, 3.0)},
        {"split_at_gaps": 1.0},
        "not on the 0.1 s grid: set resample=true",
    ),
    ("split_at_gaps of 0", {}, {"split_at_gaps": 0}, "split_at_gaps: 0 is not seconds > 0"),
]


@pytest.mark.parametrize(
    "case, make, options, fragment", RAW_PROBLEMS, ids=[c[0] for c in RAW_PROBLEMS]
)
def test_recordings_the_options_do_not_cover_are_one_line(
    tmp_path, capsys, case, make, options, fragment
):
    path = interchange_file(tmp_path / "u.csv", n_platoons=1, **make)
    status, message = exit_and_message(capsys, lambda: read_interchange(path, **options))
    assert_one_line(status, message, fragment)


def test_duplicate_times_are_refused_when_resampling(tmp_path, capsys):
    path = interchange_file(tmp_path / "u.csv", n_platoons=1)
    df = pd.read_csv(path)
    pd.concat([df, df.iloc[[5]]]).to_csv(path, index=False)
    status, message = exit_and_message(capsys, lambda: read_interchange(path, resample=True))
    assert_one_line(status, message, "u.csv", "duplicate frame at t = 0.500 s")


def test_wide_platoon_files_resample_and_split_too(tmp_path):
    from cpidlm.data.readers import read_wide_platoons

    t = np.arange(0.0, 30.0, 1 / 30)
    t = t[(t < 10.0) | (t >= 12.0)]
    columns = {"t1": np.round(t, 6)}
    for k in (1, 2, 3):
        phase = 0.3 * t - 0.7 * k
        columns |= {f"ID{k}": k, f"Y{k}": 10 * t + 3 * np.sin(phase) - 25 * k + 100}
        columns |= {f"v{k}": 10 + 0.9 * np.cos(phase), f"a{k}": -0.27 * np.sin(phase)}
    pd.DataFrame(columns).to_csv(tmp_path / "w.csv", index=False)
    result = read_wide_platoons(tmp_path, resample=True, split_at_gaps=1.0)
    assert [p.platoon_id for p in result.platoons] == ["w#0", "w#1"]
    assert [p.n_steps for p in result.platoons] == [100, 180]
    assert any("cut into 2 platoons" in line for line in result.report.lines())
