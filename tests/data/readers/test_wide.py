"""The wide platoon CSV reader (cpidlm.data.readers.wide)."""

import numpy as np
import pandas as pd
import pytest

from cpidlm.data.errors import DataError
from cpidlm.data.readers import read_wide_platoons
from cpidlm.data.units import FOOT
from tests.conftest import require_folder


def _wide_frame(n_vehicles=3, steps=60, speed=10.0, spacing=20.0):
    t = 0.1 * np.arange(steps)
    cols = {"t1": t}
    for k in range(1, n_vehicles + 1):
        cols[f"ID{k}"] = 100 + k
        cols[f"Y{k}"] = speed * t - spacing * (k - 1) + 100
        cols[f"v{k}"] = speed
        cols[f"a{k}"] = 0.0
    return pd.DataFrame(cols)


def test_wide_platoon_reader_reads_front_to_back(tmp_path):
    _wide_frame().to_csv(tmp_path / "p.csv", index=False)
    result = read_wide_platoons(tmp_path)
    (p,) = result.platoons
    assert p.vehicle_ids == (
        "ngsim-i80-platoons:101",
        "ngsim-i80-platoons:102",
        "ngsim-i80-platoons:103",
    )
    np.testing.assert_allclose(p.gap, 20.0 - 4.5)
    assert any("4.5 m" in n for n in result.report.notes)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda df: df.drop(columns=["v2"]), "missing column"),
        (lambda df: df.assign(Y2=df["Y2"].where(df.index != 7)), "NaN or inf at row 7"),
        (lambda df: df.assign(t1=df["t1"].where(df.index != 9, 0.5)), "time not increasing"),
        (lambda df: df.assign(t1=df["t1"].where(df.index != 9, df["t1"][8])), "duplicate frame"),
        (lambda df: df.assign(**{f"v{k}": df[f"v{k}"] * 5 / FOOT for k in (1, 2, 3)}), "feet"),
        (lambda df: df.assign(Y2=df["Y1"] - 1.0), "negative net gap"),
    ],
)
def test_wide_reader_bad_input_is_one_line(tmp_path, mutate, message):
    mutate(_wide_frame()).to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(DataError, match=message) as err:
        read_wide_platoons(tmp_path / "bad.csv")
    assert "bad.csv" in str(err.value) and "\n" not in str(err.value)


def test_negative_gap_policies(tmp_path):
    df = _wide_frame(steps=200)
    df.loc[:20, "Y3"] = df.loc[:20, "Y2"] - 2.0  # overlap in the first 21 steps
    df.to_csv(tmp_path / "p.csv", index=False)
    trimmed = read_wide_platoons(tmp_path, negative_gaps="trim", min_steps=100)
    assert trimmed.platoons[0].n_steps == 179
    assert trimmed.report.dropped[0]["count"] == 21
    dropped = read_wide_platoons(tmp_path, negative_gaps="drop")
    assert dropped.platoons == [] and dropped.report.dropped[0]["what"] == "platoons"


# -- the real folder ----------------------------------------------------------------------
@pytest.mark.realdata
def test_ngsim_i80_platoons_folder(data_root):
    result = read_wide_platoons(
        require_folder(data_root, "ngsim-i80-platoons"), negative_gaps="trim", min_steps=100
    )
    assert len(result.platoons) == 75
    assert all(p.n_vehicles == 6 for p in result.platoons)
    assert len({v for p in result.platoons for v in p.vehicle_ids}) == 210
    assert all((p.gap > 0).all() for p in result.platoons)
    assert len(result.report.dropped) == 3  # three files overlap for a few steps
