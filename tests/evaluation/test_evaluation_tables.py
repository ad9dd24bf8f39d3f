"""Tables: mean and std over runs, Markdown cells, CSV columns, provenance."""

import json

import numpy as np
import pandas as pd
import pytest
import torch

from cpidlm.evaluation.metrics import ErrorAccumulator
from cpidlm.evaluation.tables import (
    Table,
    aggregate,
    grouped_table,
    horizon_table,
    per_step_table,
    position_table,
    provenance_markdown,
    provenance_record,
    to_markdown,
    write_tables,
)


def _acc(error: float, future: int = 3, positions=(1, 2)) -> ErrorAccumulator:
    """Every follower off by ``error`` m/s and 2 * ``error`` m at every step."""
    acc = ErrorAccumulator(future)
    n = len(positions)
    true = torch.full((4, n, future), 10.0, dtype=torch.float64)
    acc.update(true + error, true, true + 2 * error, true, np.tile(positions, (4, 1)))
    return acc


def test_mean_and_sample_std_over_seeds():
    results = {"lstm": [_acc(1.0), _acc(2.0), _acc(4.0)], "constant_speed": _acc(3.0)}
    table = horizon_table(results, "speed_rmse", [1, 3])
    assert list(table.mean.index) == ["lstm", "constant_speed"]
    assert table.mean.loc["lstm", "h=3"] == pytest.approx(7.0 / 3)
    assert table.std.loc["lstm", "h=3"] == pytest.approx(np.std([1.0, 2.0, 4.0], ddof=1))
    assert np.isnan(table.std.loc["constant_speed", "h=1"])
    md = to_markdown(table)
    assert f"| lstm | 2.333 ± {np.std([1, 2, 4], ddof=1):.3f} |" in md
    assert "| constant_speed | 3.000 | 3.000 |" in md
    csv = table.to_csv_frame()
    assert list(csv.columns) == ["h=1", "h=3", "h=1 std", "h=3 std"]


def test_aggregate_by_hand():
    table = aggregate({"a": [{"x": 1.0, "y": 2.0}, {"x": 3.0, "y": 2.0}], "b": [{"x": 5.0}]})
    assert table.mean.loc["a", "x"] == 2.0 and table.std.loc["a", "x"] == pytest.approx(2**0.5)
    assert table.std.loc["a", "y"] == 0.0 and np.isnan(table.mean.loc["b", "y"])


def test_position_step_and_grouped_tables():
    results = {"m": [_acc(1.0), _acc(3.0)]}
    pos = position_table(results, "gap_rmse", 3)
    assert list(pos.mean.index) == [1, 2] and list(pos.mean.columns) == ["m"]
    assert pos.mean.loc[2, "m"] == pytest.approx(4.0) and pos.std.loc[2, "m"] == pytest.approx(
        np.std([2.0, 6.0], ddof=1)
    )
    steps = per_step_table(results)
    assert not steps.markdown and list(steps.mean.index) == [("m", 1), ("m", 2), ("m", 3)]
    assert steps.mean.loc[("m", 2), "speed_rmse"] == pytest.approx(2.0)
    groups = {"steady": {"m": [_acc(1.0)]}, "oscillation": {"m": [_acc(5.0)]}}
    grouped = grouped_table(groups, "speed_rmse", [3], "regime")
    assert list(grouped.mean.index) == [("steady", "m"), ("oscillation", "m")]
    assert grouped.mean.loc[("oscillation", "m"), "h=3"] == pytest.approx(5.0)
    assert grouped.mean.loc[("steady", "m"), "n"] == 8  # 4 windows x 2 followers
    md = to_markdown(grouped)
    assert md.splitlines()[0] == "| regime | model | n | h=3 |"
    assert "| oscillation | m | 8 | 5.000 |" in md


def test_write_tables_carries_provenance(tmp_path):
    record = provenance_record("eval:\n  setting: pair\n", "abc123", {"setting": "pair"})
    assert {"command", "git_revision", "data_fingerprint", "config"} <= set(record)
    assert record["git_revision"] != "unknown"  # the package lives in a git checkout
    tables = {
        "speed_rmse": horizon_table({"m": [_acc(1.0), _acc(2.0)]}, "speed_rmse", [1]),
        "plain": pd.DataFrame({"x": [1.0]}, index=["r"]),
        "curve": Table(mean=pd.DataFrame({"x": [1.0]}), markdown=False),
    }
    md = write_tables(tmp_path, "T", tables, provenance_markdown(record), record)
    text = md.read_text()
    for needle in (
        "- command: `",
        "- git revision: `",
        "- data fingerprint: `abc123`",
        "setting: pair",
    ):
        assert needle in text, needle
    assert "CSV only: `curve.csv`" in text and "## plain" in text
    saved = json.loads((tmp_path / "provenance.json").read_text())
    assert saved["data_fingerprint"] == "abc123" and "setting: pair" in saved["config"]
    csv = pd.read_csv(tmp_path / "speed_rmse.csv", index_col=0)
    assert list(csv.columns) == ["h=1", "h=1 std"] and csv.loc["m", "h=1"] == pytest.approx(1.5)
