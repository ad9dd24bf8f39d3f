"""``torchrun --nproc_per_node=2 train.py`` trains like one process (same script)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parents[2]
SETTINGS = ["experiment=smoke", "train.epochs=3", "seed=1"]
# per-epoch validation RMSEs of 1 and 2 processes agree to this relative tolerance: every
# optimiser step sees the same global batch (the ranks split it), so only the order of
# floating-point sums differs
RTOL = 1e-4


def _run(args, cwd=REPO):
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True)


def _summary(runs: Path) -> tuple[Path, dict]:
    (run_dir,) = runs.iterdir()  # one run folder: only rank 0 writes
    return run_dir, json.loads((run_dir / "train_summary.json").read_text())


@pytest.mark.slow
def test_two_processes_give_the_validation_trend_of_one(tmp_path):
    cache = f"paths.cache={tmp_path / 'cache'}"
    one = _run([sys.executable, "train.py", *SETTINGS, cache, f"paths.runs={tmp_path / 'one'}"])
    assert one.returncode == 0, one.stderr[-2000:]
    two = _run(
        [
            sys.executable,
            "-m",
            "torch.distributed.run",
            "--standalone",
            "--nproc_per_node=2",
            "train.py",
            *SETTINGS,
            cache,
            f"paths.runs={tmp_path / 'two'}",
        ]
    )
    assert two.returncode == 0, (two.stdout + two.stderr)[-3000:]
    # the heads' gradients come in their parameters' strides (cpidlm.nn.sequence.head_column)
    assert "Grad strides do not match" not in two.stderr
    dir_one, s_one = _summary(tmp_path / "one")
    dir_two, s_two = _summary(tmp_path / "two")
    assert s_one["world_size"] == 1 and s_two["world_size"] == 2
    assert s_one["optimiser_steps"] == s_two["optimiser_steps"]  # same global batches
    for key in ("val_speed_rmse", "val_gap_rmse"):
        a = [h[key] for h in s_one["history"]]
        b = [h[key] for h in s_two["history"]]
        assert len(a) == len(b) == 3
        assert a[-1] < a[0] and b[-1] < b[0]  # both learn
        assert b == pytest.approx(a, rel=RTOL), key
    for name in ("checkpoint.pt", "last.pt", "split.json", ".hydra/config.yaml"):
        assert (dir_two / name).exists(), name
    last = torch.load(dir_two / "last.pt", weights_only=False)
    assert last["world_size"] == 2 and last["state"]["finished"]
