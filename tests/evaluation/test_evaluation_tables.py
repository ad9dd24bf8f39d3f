"""Tables: mean and std over runs, Markdown cells, CSV columns, provenance."""

import numpy as np
import pytest
import torch

from cpidlm.evaluation.metrics import ErrorAccumulator
from cpidlm.evaluation.tables import (
    aggregate,
    grouped_table,
    horizon_table,
    per_step_table,
    position_table,
)
from cpidlm.reporting import (
    to_markdown,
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
