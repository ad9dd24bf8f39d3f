"""Sequence tables, summaries and JSON: exact round trips and clear errors for bad files."""

import json

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpidlm.data.errors import DataError
from cpidlm.export import formats
from cpidlm.export.parameters import SEQUENCE_COLUMNS
from cpidlm.physics.idm import PARAM_NAMES


def make_sequences(n_drivers=3, n_rows=5, seed=0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    for d in range(n_drivers):
        for r in range(n_rows):
            rows.append(
                {
                    "driver": f"set:{d}",  # ids are strings with separators in real data
                    "platoon": f"p{d // 2}",
                    "t": 5.0 + r,
                    "v0": rng.uniform(5, 30),
                    "T": rng.uniform(0.5, 2.5),
                    "a_max": rng.uniform(0.3, 3),
                    "b": rng.uniform(0.5, 4),
                    "s0": rng.uniform(0.5, 5),
                    "delta": 4.0,
                    "k": rng.uniform(0, 0.4),
                }
            )
    return pd.DataFrame(rows)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_sequences_round_trip_exactly(tmp_path, suffix):
    df = make_sequences()
    path = formats.write_sequences(df, tmp_path / f"p{suffix}")
    back = formats.read_sequences(path)
    pd.testing.assert_frame_equal(back, df[list(SEQUENCE_COLUMNS)], check_exact=True)


@pytest.mark.slow
@settings(max_examples=25, deadline=None)
@given(
    st.lists(
        st.floats(min_value=1e-6, max_value=1e6, allow_nan=False, allow_infinity=False),
        min_size=5,
        max_size=5,
    )
)
def test_any_positive_float_survives_csv_and_json(tmp_path_factory, values):
    tmp = tmp_path_factory.mktemp("rt")
    df = make_sequences(1, 1)
    df.loc[0, list(PARAM_NAMES)] = values
    pd.testing.assert_frame_equal(
        formats.read_sequences(formats.write_sequences(df, tmp / "p.csv")), df, check_exact=True
    )
    back, summary, _ = formats.read_parameter_json(formats.write_parameter_json(df, tmp / "p.json"))
    pd.testing.assert_frame_equal(back, df, check_exact=True)
    assert summary[[f"{n}_median" for n in PARAM_NAMES]].to_numpy().ravel().tolist() == values


def test_summary_median_and_iqr(tmp_path):
    df = make_sequences(2, 5)
    v0 = np.array([10.0, 12.0, 11.0, 30.0, 13.0])
    df.loc[df["driver"] == "set:0", "v0"] = v0
    summary = formats.summarize(df)
    row = summary.loc["set:0"]
    assert row["v0_median"] == 12.0
    assert row["v0_q25"] == 11.0 and row["v0_q75"] == 13.0 and row["v0_iqr"] == 2.0
    assert row["n"] == 5 and row["platoons"] == "p0" and row["t_start"] == 5.0
    path = formats.write_summary(summary, tmp_path / "s.csv")
    back = formats.read_summary(path)
    cols = formats.summary_columns()
    pd.testing.assert_frame_equal(back[cols], summary[cols], check_exact=True, check_dtype=False)
    medians = formats.driver_parameters(back)
    assert medians["set:0"][0] == 12.0 and set(medians) == {"set:0", "set:1"}
    assert formats.driver_parameters(df)["set:0"][0] == 12.0  # from the sequences too


def test_json_holds_summary_sequences_and_source(tmp_path):
    df = make_sequences()
    path = formats.write_parameter_json(df, tmp_path / "p.json", {"run": "r", "model": "cpidlm"})
    payload = json.loads(path.read_text())
    assert payload["kind"] == "cpidlm_driver_parameters" and payload["units"]["v0"] == "m/s"
    assert payload["drivers"]["set:1"]["median"]["T"] == pytest.approx(
        float(df[df["driver"] == "set:1"]["T"].median())
    )
    seq, summary, source = formats.read_parameter_json(path)
    assert source == {"run": "r", "model": "cpidlm"}
    pd.testing.assert_frame_equal(seq, df, check_exact=True)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda df: df.drop(columns=["s0"]), "missing column"),
        (
            lambda df: df.assign(b=df["b"].astype(object).where(df.index != 2, "fast")),
            "non-numeric",
        ),
        (lambda df: df.assign(T=df["T"].where(df.index != 1, np.nan)), "missing or non-numeric"),
        (lambda df: df.assign(a_max=df["a_max"].where(df.index != 0, -1.0)), "must be positive"),
        (lambda df: df.assign(k=1.5), "must lie in"),
        (lambda df: df.iloc[:0], "no rows"),
    ],
)
def test_malformed_tables_name_the_problem(tmp_path, edit, message):
    path = tmp_path / "bad.csv"
    edit(make_sequences()).to_csv(path, index=False)
    with pytest.raises(DataError, match=message) as err:
        formats.read_sequences(path)
    assert str(path) in str(err.value)


def test_malformed_json_files(tmp_path):
    with pytest.raises(DataError, match="no such parameter file"):
        formats.read_parameter_json(tmp_path / "absent.json")
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    with pytest.raises(DataError, match="cannot read"):
        formats.read_parameter_json(broken)
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"kind": "idm_parameters"}))
    with pytest.raises(DataError, match="not a driver parameter file"):
        formats.read_parameter_json(other)
    good = formats.write_parameter_json(make_sequences(), tmp_path / "good.json")
    payload = json.loads(good.read_text())
    payload["drivers"]["set:0"]["median"]["v0"] += 1.0
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(payload))
    with pytest.raises(DataError, match="disagree"):
        formats.read_parameter_json(tampered)
    del payload["drivers"]["set:0"]["sequence"]
    tampered.write_text(json.dumps(payload))
    with pytest.raises(DataError, match="malformed sequence"):
        formats.read_parameter_json(tampered)


def test_unknown_suffix_and_missing_file(tmp_path):
    with pytest.raises(DataError, match=r"\.csv or \.parquet"):
        formats.write_sequences(make_sequences(), tmp_path / "p.txt")
    with pytest.raises(DataError, match="export.py"):
        formats.read_sequences(tmp_path / "absent.csv")
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(b"not parquet")
    with pytest.raises(DataError, match="cannot read"):
        formats.read_sequences(bad)


def test_response_time_round_trips_through_every_format(tmp_path):
    df = make_sequences(3, 5)
    df["tau_response"] = np.linspace(0.2, 1.6, len(df))
    for suffix in (".csv", ".parquet"):
        back = formats.read_sequences(formats.write_sequences(df, tmp_path / f"p{suffix}"))
        pd.testing.assert_frame_equal(back, df, check_exact=True)
    summary = formats.summarize(df)
    assert list(summary.columns) == formats.summary_columns(with_response=True)
    first = df[df["driver"] == "set:0"]["tau_response"]
    assert summary.loc["set:0", "tau_response_median"] == float(np.median(first))
    assert summary.loc["set:0", "tau_response_iqr"] == pytest.approx(
        float(np.quantile(first, 0.75) - np.quantile(first, 0.25))
    )
    back = formats.read_summary(formats.write_summary(summary, tmp_path / "s.csv"))
    np.testing.assert_array_equal(back["tau_response_median"], summary["tau_response_median"])
    path = formats.write_parameter_json(df, tmp_path / "p.json")
    payload = json.loads(path.read_text())
    assert payload["units"]["tau_response"] == "s"
    assert payload["drivers"]["set:0"]["median"]["tau_response"] == float(np.median(first))
    seq, _, _ = formats.read_parameter_json(path)
    pd.testing.assert_frame_equal(seq, df, check_exact=True)
    bad = df.copy()
    bad.loc[2, "tau_response"] = 0.0
    with pytest.raises(DataError, match="'tau_response' must be positive"):
        formats.check_sequences(bad)
