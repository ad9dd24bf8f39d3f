"""evaluate.py on any dataset from the command line, and refusing a run's own data whose
files changed since training (in-process, on tiny interchange files)."""

import json
import shutil

import pandas as pd
import pytest

from cpidlm.cli import evaluate_main, train_main
from tests._commands import assert_one_line, composed, exit_and_message, interchange_file

FAST = ["eval.horizons=[5,10]", "eval.figures.enabled=false", "eval.stride=10"]


def _train(root, data_file, name="r1"):
    run = root / "runs" / name
    cfg = composed(
        "config",
        [
            "model=constant_speed",
            "data=interchange",
            f"data.loader.path={data_file}",
            "data.history=10",
            f"paths.cache={root / 'cache'}",
            f"paths.runs={root / 'runs'}",
        ],
        run_dir=run,
    )
    train_main(cfg)
    return run


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("trained")
    return root, _train(root, interchange_file(root / "train.csv"))


def _evaluate(root, *overrides):
    return composed("evaluate", [f"paths.cache={root / 'cache'}", *FAST, *overrides])


def test_prints_the_run_it_picked(trained, capsys, tmp_path):
    root, run = trained
    evaluate_main(_evaluate(root, f"paths.runs={root / 'runs'}", f"eval.out_dir={tmp_path}"))
    assert f"run {run}: constant_speed, trained on interchange" in capsys.readouterr().out


def test_latest_is_the_newest_run_of_the_dataset_asked_for(trained, capsys, tmp_path):
    root, run = trained
    status, message = exit_and_message(
        capsys, evaluate_main, _evaluate(root, f"paths.runs={root / 'runs'}", "data=synthetic")
    )
    assert_one_line(status, message, "no run trained on synthetic found", "run=<folder>")
    user = interchange_file(tmp_path / "user.csv", n_platoons=2)
    cfg = _evaluate(
        root,
        f"paths.runs={root / 'runs'}",
        "data=interchange",
        f"data.loader.path={user}",
        "data.split.method=all_test",
        f"eval.out_dir={tmp_path / 'out'}",
    )
    evaluate_main(cfg)
    assert f"run {run}:" in capsys.readouterr().out


def test_a_user_file_at_30_hz_with_gaps_by_documented_options(trained, capsys, tmp_path):
    root, run = trained
    user = interchange_file(tmp_path / "user.csv", rate=30.0, gaps=(12.0, 2.5), speed=14.0)
    base = [f"run={run}", "data=interchange", f"data.loader.path={user}"]
    status, message = exit_and_message(capsys, evaluate_main, _evaluate(root, *base))
    assert_one_line(status, message, "user.csv", "resample=true")
    out = tmp_path / "out"
    options = [
        "data.loader.resample=true",
        "data.loader.split_at_gaps=1.0",
        "data.split.method=all_test",
        f"eval.out_dir={out}",
    ]
    evaluate_main(_evaluate(root, *base, *options))
    tables = (out / "tables.md").read_text()
    assert "test split of interchange" in tables
    prov = json.loads((out / "provenance.json").read_text())
    assert "resample: true" in prov["config"] and "all_test" in prov["config"]
    # 6 platoons cut in two at their gaps, every one in the test split
    assert "| constant_speed |" in capsys.readouterr().out


def test_quality_options_of_the_dataset_on_the_command_line(trained, capsys, tmp_path):
    root, run = trained
    user = interchange_file(tmp_path / "user.csv", n_platoons=2)
    cfg = _evaluate(
        root,
        f"run={run}",
        "data=interchange",
        f"data.loader.path={user}",
        "data.quality.max_speed=5",
    )
    status, message = exit_and_message(capsys, evaluate_main, cfg)
    assert_one_line(status, message, "user.csv", "exceeds data.quality.max_speed = 5 m/s")


def test_changed_training_data_is_refused_unless_allowed(tmp_path, capsys):
    data_file = interchange_file(tmp_path / "train.csv")
    run = _train(tmp_path, data_file)
    df = pd.read_csv(data_file)
    df.loc[df["platoon_id"] == "p0", "v"] += 0.01  # the files change after training
    df.to_csv(data_file, index=False)
    cfg = _evaluate(tmp_path, f"run={run}")
    status, message = exit_and_message(capsys, evaluate_main, cfg)
    assert_one_line(
        status,
        message,
        str(run),
        "training data changed since this run was trained",
        "allow_changed_data=true",
    )
    out = tmp_path / "out"
    evaluate_main(
        _evaluate(tmp_path, f"run={run}", "allow_changed_data=true", f"eval.out_dir={out}")
    )
    prov = json.loads((out / "provenance.json").read_text())
    assert "files changed since training" in prov["training data fingerprint"]
    assert prov["data_fingerprint"] not in prov["training data fingerprint"]
    assert "training data fingerprint" in (out / "tables.md").read_text()


def test_unchanged_training_data_needs_no_override(tmp_path, capsys):
    run = _train(tmp_path, interchange_file(tmp_path / "train.csv"))
    shutil.rmtree(tmp_path / "cache")  # rebuilt from the same files: the same fingerprint
    out = tmp_path / "out"
    evaluate_main(_evaluate(tmp_path, f"run={run}", f"eval.out_dir={out}"))
    assert "training data fingerprint" not in json.loads((out / "provenance.json").read_text())


def test_data_and_dataset_together_are_refused(trained, capsys):
    root, run = trained
    cfg = _evaluate(root, f"run={run}", "data=synthetic", "dataset=synthetic")
    status, message = exit_and_message(capsys, evaluate_main, cfg)
    assert_one_line(status, message, "give data=<name> or dataset=synthetic, not both")
