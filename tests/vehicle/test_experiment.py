"""The experiment command end to end on a short horizon, and its user errors."""

import json

import pandas as pd
import pytest

from cpidlm.vehicle.experiment import main


@pytest.mark.slow
def test_experiment_writes_tables_summary_and_figure(tmp_path):
    out, results = tmp_path / "run", tmp_path / "results"
    argv = [
        "environments=[A,B]",
        "subsets=[1,3]",
        "seeds=1",
        "manoeuvre.duration=0.4",
        "adaptive.environments=[A]",
        f"hydra.run.dir={out}",
        f"results_dir={results}",
    ]
    assert main(argv) == 0
    for name in ("tables.md", "summary.json", "subset1.csv", "subset3.csv", "cells.csv"):
        assert (out / name).is_file() and (results / name).is_file()
    assert (out / "velocities.png").stat().st_size > 10_000
    table = pd.read_csv(out / "subset3.csv", index_col=0)
    assert list(table.index) == ["vx", "vy", "yaw_rate", "omega_f", "omega_r"]
    assert list(table.columns) == ["A measurement", "A estimate", "B measurement", "B estimate"]
    assert (table > 0).all().all()
    cells = pd.read_csv(out / "cells.csv")
    assert len(cells) == 5 and set(cells["filter"]) == {"ekf", "adaptive"}
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["subsets"]) == {"subset1", "subset3", "subset3_adaptive"}
    ident = pd.read_csv(out / "identified_tyre.csv")
    assert set(ident["parameter"]) == {"mu_static", "mu_dynamic"}  # the default: friction
    assert "## subset3: Fiala plant / linear filter" in (out / "tables.md").read_text()


def test_unknown_environment_is_one_line_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as err:
        main(["environments=[E]", f"hydra.run.dir={tmp_path}", "results_dir=null"])
    assert err.value.code == 2
    msg = capsys.readouterr().err
    assert "environments must be among" in msg and "Traceback" not in msg
