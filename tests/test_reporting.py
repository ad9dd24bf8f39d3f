"""Reporting helpers: Markdown and CSV tables with provenance, provenance records."""

import json
from pathlib import Path

import pandas as pd
import pytest

from cpidlm.evaluation.metrics import mape_floor_record
from cpidlm.reporting import (
    Table,
    provenance_markdown,
    provenance_record,
    to_markdown,
    write_tables,
)


def test_markdown_cells_mean_and_std():
    table = Table(
        mean=pd.DataFrame({"x": [1.0, 2.0], "n": [3, 4]}, index=["a", "b"]),
        std=pd.DataFrame({"x": [0.25, float("nan")], "n": [float("nan")] * 2}, index=["a", "b"]),
    )
    assert to_markdown(table).splitlines() == [
        "|  | x | n |",
        "|---|---|---|",
        "| a | 1.000 ± 0.250 | 3 |",
        "| b | 2.000 | 4 |",
    ]


def test_write_tables_carries_provenance(tmp_path):
    record = provenance_record(
        "eval:\n  setting: pair\n", "abc123", {"mape_floor": mape_floor_record(), "setting": "pair"}
    )
    assert {"command", "git_revision", "data_fingerprint", "config"} <= set(record)
    assert record["git_revision"] != "unknown"  # the package lives in a git checkout
    tables = {
        "speed_rmse": Table(  # two runs of model m: 1.0 and 2.0
            mean=pd.DataFrame({"h=1": [1.5]}, index=pd.Index(["m"], name="model")),
            std=pd.DataFrame({"h=1": [2**0.5 / 2]}, index=pd.Index(["m"], name="model")),
        ),
        "plain": pd.DataFrame({"x": [1.0]}, index=["r"]),
        "curve": Table(mean=pd.DataFrame({"x": [1.0]}), markdown=False),
    }
    md = write_tables(tmp_path, "T", tables, provenance_markdown(record), record)
    text = md.read_text()
    for needle in (
        "- command: `",
        "- git revision: `",
        "- data fingerprint: `abc123`",
        "- MAPE floor: 1.0 m/s for speed, 1.0 m for gap",
        "- setting: pair",
        "setting: pair",
    ):
        assert needle in text, needle
    assert "CSV only: `curve.csv`" in text and "## plain" in text
    saved = json.loads((tmp_path / "provenance.json").read_text())
    assert saved["data_fingerprint"] == "abc123" and "setting: pair" in saved["config"]
    csv = pd.read_csv(tmp_path / "speed_rmse.csv", index_col=0)
    assert list(csv.columns) == ["h=1", "h=1 std"] and csv.loc["m", "h=1"] == pytest.approx(1.5)


def test_provenance_without_mape_floor_has_no_floor_line():
    """Commands without MAPE columns (driver analytics, energy, export) state no floor."""
    record = provenance_record("a: 1\n", "fp", {"source": "ekf"})
    text = provenance_markdown(record)
    assert "MAPE" not in text and "- source: ekf" in text and "mape_floor" not in record


def test_command_line_names_a_package_module_run_with_dash_m():
    from cpidlm import reporting

    module_file = str(Path(reporting.__file__).resolve().parent / "drivers" / "personal.py")
    assert reporting.command_line([module_file, "split=all"]) == (
        "python -m cpidlm.drivers.personal split=all"
    )
    assert reporting.command_line(["train.py", "seed=1"]) == "train.py seed=1"
