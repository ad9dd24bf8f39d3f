import numpy as np
import pandas as pd
import pytest

from cpidlm.data.errors import DataError
from cpidlm.data.interchange import COLUMNS, read_interchange, to_frame, write_interchange
from tests.conftest import make_platoon


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_round_trip(tmp_path, suffix):
    platoons = [make_platoon(3, pid="a", accel=0.3), make_platoon(2, pid="b", speed=5.0)]
    path = write_interchange(platoons, tmp_path / f"d{suffix}")
    back = read_interchange(path).platoons
    assert [p.platoon_id for p in back] == ["a", "b"]
    for p, q in zip(platoons, back, strict=True):
        assert q.vehicle_ids == p.vehicle_ids
        for name in ("x", "v", "a", "length"):
            np.testing.assert_allclose(getattr(q, name), getattr(p, name))
        assert q.t0 == pytest.approx(p.t0)


def _frame():
    return to_frame([make_platoon(3, steps=30, pid="a")])


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda df: df.drop(columns=["v"]), "missing column"),
        (lambda df: df.assign(x=df["x"].where(df.index != 4)), "'x' has NaN"),
        (
            lambda df: df.assign(v=df["v"].astype(object).where(df.index != 2, "fast")),
            "non-numbers",
        ),
        (lambda df: df.drop(index=[5]), "not dt"),
        (lambda df: pd.concat([df, df.iloc[[3]]]), "duplicate frame"),
        (
            lambda df: df.assign(x=np.where(df["position"] == 2, df["x"] + 30.0, df["x"])),
            "negative net gap",
        ),
        (
            lambda df: df.assign(t=np.where(df["position"] == 1, df["t"] + 0.1, df["t"])),
            "same time steps",
        ),
    ],
)
def test_bad_input_is_one_line_naming_the_file(tmp_path, mutate, message):
    path = tmp_path / "bad.csv"
    mutate(_frame()).to_csv(path, index=False)
    with pytest.raises(DataError, match=message) as err:
        read_interchange(path)
    assert "bad.csv" in str(err.value) and "\n" not in str(err.value)


def test_columns_are_documented():
    assert COLUMNS == ("platoon_id", "vehicle_id", "position", "t", "x", "v", "a", "length", "lane")
