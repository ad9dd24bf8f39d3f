"""Killing train.py mid-epoch and resuming gives the weights of an uninterrupted run."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from cpidlm.data.errors import DataError
from cpidlm.training.runs import resumed_config

REPO = Path(__file__).resolve().parents[2]
# 4 epochs of 16 batches, last.pt every 3 optimiser steps (so mid-epoch ones exist)
SETTINGS = [
    "experiment=smoke",
    "train.epochs=4",
    "train.batch_size=32",
    "train.checkpoint_every=3",
    "train.patience=10",
    "seed=3",
]


def _train(args, cwd=REPO, **kw):
    return subprocess.Popen(
        [sys.executable, "train.py", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def _load(path: Path) -> dict:
    return torch.load(path, map_location="cpu", weights_only=False)


def _assert_same_weights(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for name in a:
        assert torch.equal(a[name], b[name]), name


@pytest.mark.slow
def test_sigkill_mid_epoch_then_resume_gives_the_uninterrupted_weights(tmp_path):
    common = [f"paths.cache={tmp_path / 'cache'}", *SETTINGS]
    ref_dir, killed_dir = tmp_path / "reference", tmp_path / "killed"
    ref = _train([*common, f"paths.runs={tmp_path}", f"hydra.run.dir={ref_dir}"])
    out, err = ref.communicate()
    assert ref.returncode == 0, err[-2000:]

    proc = _train([*common, f"paths.runs={tmp_path}", f"hydra.run.dir={killed_dir}"])
    last, at_kill = killed_dir / "last.pt", None
    while proc.poll() is None:  # no deadline: a loaded machine is slow, not wrong
        if last.exists():
            state = _load(last)["state"]  # the file is replaced atomically: always whole
            if state["batch_index"] > 0 and not state["finished"]:
                os.kill(proc.pid, signal.SIGKILL)
                at_kill = state
                break
        time.sleep(0.005)
    proc.communicate()
    assert at_kill is not None, "training ended before a mid-epoch last.pt was seen"
    assert proc.returncode == -signal.SIGKILL
    # what the killed run left is loadable and says where it stopped, mid-epoch
    left = _load(last)
    assert not left["state"]["finished"]
    assert left["state"]["steps"] >= at_kill["steps"]

    resumed = _train([f"resume={killed_dir}"])
    out, err = resumed.communicate()
    assert resumed.returncode == 0, err[-2000:]
    assert f"resuming {killed_dir} at epoch" in err + out

    ref_last, res_last = _load(ref_dir / "last.pt"), _load(last)
    assert ref_last["state"]["finished"] and res_last["state"]["finished"]
    assert ref_last["state"]["steps"] == res_last["state"]["steps"] == 4 * 16
    _assert_same_weights(ref_last["model_state"], res_last["model_state"])  # final weights
    _assert_same_weights(  # and the best validation weights evaluate.py loads
        _load(ref_dir / "checkpoint.pt")["model_state"],
        _load(killed_dir / "checkpoint.pt")["model_state"],
    )
    ref_hist = json.loads((ref_dir / "train_summary.json").read_text())["history"]
    res_hist = json.loads((killed_dir / "train_summary.json").read_text())["history"]
    assert [h["val_speed_rmse"] for h in ref_hist] == [h["val_speed_rmse"] for h in res_hist]
    assert len(res_hist) == 4
    # the run's own config is kept; the resume command's composition sits beside it
    saved = (killed_dir / ".hydra" / "config.yaml").read_text()
    assert saved == (ref_dir / ".hydra" / "config.yaml").read_text()
    assert list((killed_dir / ".hydra").glob("resumed-*/overrides.yaml"))


def test_resume_refuses_other_overrides_and_folders_without_state(tmp_path):
    with pytest.raises(DataError, match="no last.pt"):
        resumed_config(tmp_path, [f"resume={tmp_path}"])
    torch.save({"format": 1}, tmp_path / "last.pt")
    with pytest.raises(DataError, match="saved config is missing"):
        resumed_config(tmp_path, [f"resume={tmp_path}"])
    (tmp_path / ".hydra").mkdir()
    (tmp_path / ".hydra" / "config.yaml").write_text("seed: 4\nresume: null\n")
    with pytest.raises(DataError, match="drop the other overrides"):
        resumed_config(tmp_path, [f"resume={tmp_path}", "train.epochs=3"])
    cfg = resumed_config(tmp_path, [f"resume={tmp_path}"])
    assert cfg.seed == 4 and cfg.resume == str(tmp_path)
