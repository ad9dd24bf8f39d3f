"""End to end: simulate.py with a trained run and an exported parameter file."""

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[2]


def _run(args):
    return subprocess.run([sys.executable, *args], cwd=REPO, capture_output=True, text=True)


@pytest.mark.slow
def test_simulate_writes_figure_and_error_table(tmp_path):
    cache = f"paths.cache={tmp_path / 'cache'}"
    run_dir = tmp_path / "lstm"
    done = _run(["train.py", "experiment=smoke", "model=lstm", f"hydra.run.dir={run_dir}", cache])
    assert done.returncode == 0, done.stderr[-2000:]
    # an "export" of constant parameters for every driver, in the export's own format
    from cpidlm.export.formats import write_sequences

    split = json.loads((run_dir / "split.json").read_text())
    drivers = split["test"]["vehicles"]
    seq = pd.DataFrame(
        {"driver": drivers, "platoon": "p", "t": 0.0, "v0": 15.0, "T": 1.2, "a_max": 1.0,
         "b": 1.5, "s0": 2.0, "delta": 4.0, "k": 0.0}
    )  # fmt: skip
    params = write_sequences(seq, tmp_path / "parameters.csv")
    out = tmp_path / "sim"
    done = _run(
        ["simulate.py", f"runs={{lstm:{run_dir}}}", f"exported={{idm_const:{params}}}",
         f"out_dir={out}", cache]
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert (out / "platoon.png").exists() and (out / "trajectories.csv").exists()
    errors = pd.read_csv(out / "errors.csv", index_col=0)
    assert list(errors.index) == ["lstm", "idm_const", "constant_speed", "constant_acceleration"]
    assert (errors["speed_rmse"] > 0).all() and "speed_rmse_f5" in errors.columns
    md = (out / "tables.md").read_text()
    assert "git revision" in md and "data fingerprint" in md
    missing = _run(["simulate.py", f"runs={{lstm:{run_dir}}}", "platoon=nope", cache])
    assert missing.returncode == 2 and "no platoon 'nope'" in missing.stderr
