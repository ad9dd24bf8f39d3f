"""End to end: train.py (smoke), then export.py with the SUMO load check and SUMO check."""

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from cpidlm.export import formats, sumo

REPO = Path(__file__).resolve().parents[2]


def _run(args):
    return subprocess.run([sys.executable, *args], cwd=REPO, capture_output=True, text=True)


@pytest.fixture(scope="module")
def smoke_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("export_runs")
    runs = {}
    for model in ("pl_idm", "lstm"):
        run_dir = tmp / model
        done = _run(
            ["train.py", "experiment=smoke", f"model={model}", f"hydra.run.dir={run_dir}",
             f"paths.cache={tmp / 'cache'}"]
        )  # fmt: skip
        assert done.returncode == 0, done.stderr[-2000:]
        runs[model] = run_dir
    return tmp, runs


@pytest.mark.slow
def test_export_writes_every_format_and_sumo_agrees(smoke_runs):
    tmp, runs = smoke_runs
    out = tmp / "out"
    done = _run(
        ["export.py", f"run={runs['pl_idm']}", f"export.out_dir={out}",
         f"paths.cache={tmp / 'cache'}", "export.sumo.check.enabled=true",
         "export.sumo.check.platoons=2"]
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert "read back identical" in done.stdout and "without warnings" in done.stdout
    for name in (
        "parameters.csv",
        "parameters.parquet",
        "summary.csv",
        "parameters.json",
        "drivers.rou.xml",
        "vtype_distribution.json",
        "export.md",
        "sumo_check.csv",
    ):
        assert (out / name).exists(), name  # fmt: skip
    seq = formats.read_sequences(out / "parameters.csv")
    vtypes, dists = sumo.read_route_file(out / "drivers.rou.xml")
    assert set(vtypes[vtypes["id"].isin(dists["cpidlm_drivers"])]["driver"]) == set(seq["driver"])
    check = pd.read_csv(out / "sumo_check.csv")
    assert len(check) == 2 and (check["speed_rmse"] < 0.1).all() and (check["warnings"] == 0).all()
    record = json.loads((out / "provenance.json").read_text())
    assert record["model"] == "pl_idm" and record["sumo_load_warnings"] == 0
    assert record["git_revision"] and record["data_fingerprint"]


@pytest.mark.slow
def test_export_errors_are_one_line(smoke_runs, tmp_path):
    tmp, runs = smoke_runs
    cache = f"paths.cache={tmp / 'cache'}"
    lstm = _run(["export.py", f"run={runs['lstm']}", cache, f"export.out_dir={tmp_path / 'l'}"])
    assert lstm.returncode == 2 and "Traceback" not in lstm.stderr
    assert lstm.stderr.strip().count("\n") == 0 and "physics branch" in lstm.stderr
    bad = tmp_path / "cal.json"
    bad.write_text(json.dumps({"kind": "idm_parameters", "global": {"params": {"v0": 20}}}))
    cal = _run(["export.py", "export.source=calibration", f"export.calibration_file={bad}",
                f"run={runs['pl_idm']}", cache])  # fmt: skip
    assert cal.returncode == 2 and "malformed parameters" in cal.stderr
    ekf = _run(["export.py", "export.source=ekf", f"paths.runs={tmp_path / 'none'}", cache])
    assert ekf.returncode == 2 and "train.py" in ekf.stderr  # no run, no dataset
