"""The training loop in-process: checkpoints, resume, curriculum, budget, TensorBoard, DDP
sharding rules (without a process group)."""

import json
import subprocess
import sys
import textwrap
import time
from dataclasses import replace

import numpy as np
import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from cpidlm.data.datamodule import prepare_data
from cpidlm.data.errors import DataError
from cpidlm.data.history_inputs import NoiseAugmentation
from cpidlm.physics.idm import PARAM_NAMES
from cpidlm.training import trainer
from cpidlm.training.checkpoints import save_checkpoint
from cpidlm.training.config import Curriculum, TrainConfig
from cpidlm.training.distributed import DistContext, shard_batch
from cpidlm.training.runs import build_model
from cpidlm.training.step import loss_fn, truncate
from cpidlm.training.trainer import epoch_batches, epoch_windows, fit

FUTURE = 10
# a small CPIDLM-like model: learned IDM parameters + LSTM data branch, fused by the gate
MODEL_CFG = {
    "name": "tiny_gate",
    "net": {
        "_target_": "cpidlm.models.hybrid.HybridPredictor",
        "physics": {
            "params": "learned",
            "future": FUTURE,
            "encoder": {"kind": "lstm", "hidden_size": 8},
        },
        "data_branch": {"kind": "lstm", "hidden_size": 8},
        "fusion": "gate",
        "gate": {"hidden_size": 4, "k_max": 0.4},
    },
}


@pytest.fixture(scope="module")
def data():
    cfg = {
        "name": "synthetic",
        "history": 50,
        "loader": {
            "_target_": "cpidlm.data.synthetic.generate_platoons",
            "n_platoons": 10,
            "n_vehicles": 3,
            "duration": 12.0,
            "seed": 0,
        },
        "split": {"method": "groups", "fractions": [0.6, 0.2, 0.2], "seed": 0},
    }
    return prepare_data(cfg, cache_root=None)


def _model(data, seed=0):
    torch.manual_seed(seed)
    return build_model(MODEL_CFG, 0.1, data.normalizer)


def _cfg(**kw):
    base = dict(epochs=3, batch_size=16, future=FUTURE, max_train_windows=96, checkpoint_every=2)
    return TrainConfig(**{**base, **kw})


def test_tensorboard_has_losses_horizon_rmse_lr_and_parameter_histograms(data, tmp_path):
    result = fit(_model(data), data, _cfg(epochs=2), tmp_path, seed=1)
    acc = EventAccumulator(str(tmp_path / "tensorboard"), size_guidance={"histograms": 0})
    acc.Reload()
    scalars, hists = set(acc.Tags()["scalars"]), set(acc.Tags()["histograms"])
    horizons = [1, 5, 10]  # the logged horizons <= train.future
    expected = {"loss/train", "loss/train_step", "train/lr", "train/horizon", "gate/k_mean"}
    expected |= {f"val/{q}_rmse_h{h}" for q in ("speed", "gap") for h in horizons}
    assert expected <= scalars
    assert not {t for t in scalars if t.endswith("_h20")}
    assert {f"idm/{n}" for n in PARAM_NAMES} | {"gate/k"} <= hists
    logged = [e.value for e in acc.Scalars(f"val/speed_rmse_h{FUTURE}")]
    assert logged == pytest.approx([h["val_speed_rmse"] for h in result["history"]], rel=1e-6)
    assert [e.value for e in acc.Scalars("train/lr")] == pytest.approx([1e-3, 1e-3])
    # k lies in [0, k_max] and the IDM parameters inside their box
    k = acc.Histograms("gate/k")[-1].histogram_value
    assert 0 <= k.min and k.max <= 0.4 + 1e-6
    v0 = acc.Histograms("idm/v0")[-1].histogram_value
    assert 1.0 <= v0.min and v0.max <= 40.0
    assert len(acc.Scalars("loss/train_step")) == result["optimiser_steps"]


def test_epoch_subsample_and_batch_order_depend_on_seed_and_epoch_only(data):
    windows = data.windows("train", FUTURE, 5)
    assert len(windows) > 96
    a = epoch_windows(windows, 96, seed=4, epoch=2)
    b = epoch_windows(windows, 96, seed=4, epoch=2)
    assert len(a) == 96 and np.array_equal(a.window_start, b.window_start)
    assert np.array_equal(a.window_platoon, b.window_platoon)
    other = epoch_windows(windows, 96, seed=4, epoch=3)
    assert not (
        np.array_equal(a.window_start, other.window_start)
        and np.array_equal(a.window_first, other.window_first)
        and np.array_equal(a.window_platoon, other.window_platoon)
    )
    assert epoch_windows(windows, 0, seed=4, epoch=2) is windows
    batches = epoch_batches(a, 16, seed=4, epoch=2)
    same = lambda xs, ys: all(map(np.array_equal, xs, ys)) and len(xs) == len(ys)  # noqa: E731
    assert same(batches, epoch_batches(a, 16, 4, 2))
    assert sorted(np.concatenate(batches).tolist()) == list(range(96))  # each window once
    assert not same(batches, epoch_batches(a, 16, 5, 2))


def test_curriculum_grows_the_horizon_and_the_loss_covers_the_first_h_steps(data, tmp_path):
    cur = Curriculum(enabled=True, start=4, epochs=3)
    assert [cur.horizon(e, FUTURE) for e in range(5)] == [4, 6, 8, 10, 10]
    assert Curriculum().horizon(0, FUTURE) == FUTURE  # off by default
    assert TrainConfig().curriculum.enabled is False
    windows = data.windows("train", FUTURE, 5)
    full = windows.gather(np.arange(8))
    short = truncate(full, 4)
    assert short.future == 4 and short.history == full.history
    v_full, gap_full = full.future_truth()
    v_short, gap_short = short.future_truth()
    assert torch.equal(v_short, v_full[..., :4]) and torch.equal(gap_short, gap_full[..., :4])
    cfg = _cfg(epochs=3, curriculum={"enabled": True, "start": 4, "epochs": 2})
    result = fit(_model(data), data, cfg, tmp_path, seed=0)
    assert [h["horizon"] for h in result["history"]] == [4, 7, 10]
    # validation stays at the full horizon
    assert set(result["history"][0]["val_rmse_by_horizon"]["speed"]) == {"h1", "h5", "h10"}


def test_time_budget_stops_after_the_epoch_it_is_exceeded_in(data, tmp_path):
    result = fit(_model(data), data, _cfg(epochs=5, time_budget_s=1e-6), tmp_path, seed=0)
    assert result["epochs_run"] == 1 and result["stopped_by"] == "time_budget"
    summary = json.loads((tmp_path / "train_summary.json").read_text())
    assert summary["stopped_by"] == "time_budget" and summary["time_budget_s"] == 1e-6
    assert torch.load(tmp_path / "last.pt", weights_only=False)["state"]["finished"]


class _Interrupt(Exception):
    pass


def test_interrupted_fit_resumes_to_the_same_weights_in_process(data, tmp_path, monkeypatch):
    """The in-process twin of the SIGKILL test: stop after step 9 (mid-epoch 1; last.pt at
    step 8), resume with a freshly built model, compare with an uninterrupted run."""
    cfg = _cfg(epochs=3, curriculum={"enabled": True, "start": 5, "epochs": 2})
    ref = fit(_model(data), data, cfg, tmp_path / "ref", seed=2)
    real_step, calls = trainer.train_step, {"n": 0}

    def failing_step(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 9:
            raise _Interrupt
        return real_step(*args, **kwargs)

    monkeypatch.setattr(trainer, "train_step", failing_step)
    with pytest.raises(_Interrupt):
        fit(_model(data), data, cfg, tmp_path / "run", seed=2)
    monkeypatch.setattr(trainer, "train_step", real_step)
    state = torch.load(tmp_path / "run" / "last.pt", weights_only=False)["state"]
    n_batches = 96 // 16
    assert state["steps"] == 8 and state["epoch"] == 1 and state["batch_index"] == 8 - n_batches
    torch.manual_seed(99)  # the resumed model's own init and RNG must not matter
    res = fit(_model(data, seed=99), data, cfg, tmp_path / "run", seed=2, resume=True)
    assert [h["val_speed_rmse"] for h in res["history"]] == [
        h["val_speed_rmse"] for h in ref["history"]
    ]
    assert [h["train_loss"] for h in res["history"]] == [h["train_loss"] for h in ref["history"]]
    a = torch.load(tmp_path / "ref" / "last.pt", weights_only=False)
    b = torch.load(tmp_path / "run" / "last.pt", weights_only=False)
    for name, tensor in a["model_state"].items():
        assert torch.equal(tensor, b["model_state"][name]), name
    # TensorBoard: the steps the interrupted session logged after last.pt are purged
    acc = EventAccumulator(str(tmp_path / "run" / "tensorboard"))
    acc.Reload()
    steps = [e.step for e in acc.Scalars("loss/train_step")]
    assert steps == list(range(1, 3 * n_batches + 1))
    # different settings are refused
    with pytest.raises(Exception, match="settings"):
        fit(_model(data), data, _cfg(epochs=4), tmp_path / "run", seed=2, resume=True)


def test_a_failed_save_leaves_the_previous_checkpoint_whole(tmp_path, monkeypatch):
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, {"v": 1, "w": torch.arange(10)})

    def broken_save(obj, f):
        f.write(b"PK\x03\x04 half a checkpoint")
        raise OSError("disk full")

    monkeypatch.setattr(trainer.torch, "save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        save_checkpoint(path, {"v": 2})
    monkeypatch.undo()
    assert torch.load(path, weights_only=False)["v"] == 1
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


WRITER = textwrap.dedent(
    """
    import sys, torch
    from pathlib import Path
    from cpidlm.training.checkpoints import save_checkpoint
    path, i = Path(sys.argv[1]), 0
    while True:
        i += 1
        save_checkpoint(path, {"v": i, "blob": torch.full((1_000_000,), float(i))})
    """
)


@pytest.mark.slow
def test_sigkill_while_saving_never_leaves_a_half_written_checkpoint(tmp_path):
    path = tmp_path / "last.pt"
    rng = np.random.default_rng(0)
    versions = []
    for _ in range(3):
        proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)])
        while not path.exists() and proc.poll() is None:  # no deadline: slow is not wrong
            time.sleep(0.01)
        time.sleep(float(rng.uniform(0.05, 0.4)))  # somewhere inside a later save
        proc.kill()
        proc.wait()
        ckpt = torch.load(path, weights_only=False)  # whole: loads, and is one version
        assert torch.equal(ckpt["blob"], torch.full((1_000_000,), float(ckpt["v"])))
        versions.append(ckpt["v"])
    assert max(versions) > 1  # the kills did land after several saves


def test_ddp_shards_partition_each_global_batch_and_weight_the_loss():
    batch = np.arange(7)
    shares = [shard_batch(batch, DistContext(rank=r, world_size=2)) for r in range(2)]
    assert sorted(np.concatenate([s for s, _ in shares]).tolist()) == list(range(7))
    # sum over ranks of weight * mean(share) / world == mean(batch)
    means = [w * s.mean() / 2 for s, w in shares]
    assert sum(means) == pytest.approx(batch.mean())
    lone = [shard_batch(np.array([5]), DistContext(rank=r, world_size=2)) for r in range(2)]
    assert lone[0][1] == 2.0 and lone[1][1] == 0.0 and lone[1][0].tolist() == [5]
    assert shard_batch(batch, DistContext())[1] == 1.0


def test_validation_shards_cover_what_one_process_evaluates(data):
    val = data.windows("val", FUTURE, 5)
    parts = [trainer._validation_shard(val, 20, DistContext(r, 2)) for r in range(2)]
    assert sum(len(p) for p in parts) == 20
    keys = lambda w: set(  # noqa: E731
        zip(w.window_platoon, w.window_first, w.window_start, strict=True)
    )
    assert not keys(parts[0]) & keys(parts[1])
    first = val.subset(np.arange(len(val)) < 20)  # one process takes the first 20 in order
    assert keys(parts[0]) | keys(parts[1]) == keys(first)


def test_cosine_learning_rate_falls_from_lr_to_its_floor():
    from cpidlm.training.config import TrainConfig
    from cpidlm.training.trainer import epoch_lr

    cfg = TrainConfig(epochs=5, lr=1e-3, lr_decay="cosine", lr_min_fraction=0.1)
    lrs = [epoch_lr(cfg, e) for e in range(5)]
    assert lrs[0] == pytest.approx(1e-3) and lrs[-1] == pytest.approx(1e-4)
    assert lrs[2] == pytest.approx(0.55e-3)
    assert all(a > b for a, b in zip(lrs[:-1], lrs[1:], strict=True))
    flat = TrainConfig(epochs=5, lr=1e-3)
    assert [epoch_lr(flat, e) for e in range(5)] == [1e-3] * 5
    with pytest.raises(DataError, match="train.lr_decay"):
        TrainConfig(lr_decay="step")


def test_noisy_windows_are_scored_against_constant_speed_on_the_same_inputs(data):
    windows = data.windows("train", FUTURE, 5)
    batch = windows.gather(np.arange(12))
    weights = TrainConfig(future=FUTURE).objective.step_weights(windows, FUTURE)
    model = _model(data)
    plain, _ = loss_fn(model, batch, 1.0, weights=weights)
    none_noisy, _ = loss_fn(model, batch, 1.0, weights=weights, noisy=np.zeros(12, dtype=bool))
    assert float(none_noisy) == pytest.approx(float(plain), rel=1e-6)
    noisy_batch, stds = NoiseAugmentation(0.3, probability=1.0, dt=0.1).apply(batch, seed=0)
    all_noisy, parts = loss_fn(model, noisy_batch, 1.0, weights=weights, noisy=stds > 0)
    # every window noisy: the loss is the relative loss alone
    assert float(all_noisy) == pytest.approx(parts["objective_noisy"], rel=1e-6)
    # half noisy: the share-weighted mix of the two losses
    half = np.arange(12) < 6
    mixed_x = torch.where(torch.from_numpy(half)[:, None, None], noisy_batch.x, batch.x)
    mixed_v = torch.where(torch.from_numpy(half)[:, None, None], noisy_batch.v, batch.v)
    mixed_a = torch.where(torch.from_numpy(half)[:, None, None], noisy_batch.a, batch.a)
    mixed = replace(batch, x=mixed_x, v=mixed_v, a=mixed_a)
    loss, parts = loss_fn(model, mixed, 1.0, weights=weights, noisy=half)
    clean_part, _ = loss_fn(model, replace(batch, **_rows(batch, ~half)), 1.0, weights=weights)
    assert float(loss) == pytest.approx(
        0.5 * float(clean_part) + 0.5 * parts["objective_noisy"], rel=1e-5
    )
    with pytest.raises(ValueError, match="noisy has 3 entries"):
        loss_fn(model, batch, 1.0, weights=weights, noisy=np.ones(3, dtype=bool))


def _rows(batch, keep):
    index = torch.from_numpy(np.flatnonzero(keep))
    return {
        "x": batch.x[index], "v": batch.v[index], "a": batch.a[index],
        "length": batch.length[index], "index": batch.index[index],
    }  # fmt: skip


def test_training_with_augmentation_is_deterministic_and_reports_the_noisy_loss(data, tmp_path):
    cfg = _cfg(epochs=2, augment={"position_noise": 0.3, "probability": 0.5})
    first = fit(_model(data), data, cfg, tmp_path / "a", seed=0)
    again = fit(_model(data), data, cfg, tmp_path / "b", seed=0)
    clean = fit(_model(data), data, _cfg(epochs=2), tmp_path / "c", seed=0)
    losses = [h["train_loss"] for h in first["history"]]
    assert losses == [h["train_loss"] for h in again["history"]]
    assert losses != [h["train_loss"] for h in clean["history"]]
    with pytest.raises(DataError, match="train.augment"):
        _cfg(augment={"noise": 0.3})


def test_epoch_line_logs_the_validation_score_that_selects_and_its_best_epoch(
    data, tmp_path, caplog
):
    with caplog.at_level("INFO", logger="cpidlm.training.trainer"):
        result = fit(_model(data), data, _cfg(epochs=3), tmp_path, seed=0)
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("epoch ")]
    assert len(lines) == 3
    best_so_far, best_epoch = float("inf"), -1
    for record, line in zip(result["history"], lines, strict=True):
        if record["val_score"] < best_so_far:
            best_so_far, best_epoch = record["val_score"], record["epoch"]
        assert f"val score {record['val_score']:.4f} (horizon-balanced h=1,5,10: " in line
        assert f"best {best_so_far:.4f} at epoch {best_epoch};" in line
    assert best_epoch == result["best_epoch"]


def test_weight_average_is_what_validation_scores_and_the_checkpoint_keeps(data, tmp_path):
    """With train.weight_average the best checkpoint holds the averaged weights, which
    differ from the optimiser's own (last.pt), and a resume restores the average."""
    cfg = _cfg(epochs=2, weight_average=0.8)
    fit(_model(data), data, cfg, tmp_path / "avg", seed=0)
    best = torch.load(tmp_path / "avg" / "checkpoint.pt", weights_only=False)
    last = torch.load(tmp_path / "avg" / "last.pt", weights_only=False)
    shadow = last["weight_average"]["shadow"]
    assert last["weight_average"]["updates"] == 2 * 96 // 16
    name = next(iter(shadow))
    assert not torch.equal(shadow[name], last["model_state"][name])
    if best["epoch"] == 1:  # the last epoch scored best: its checkpoint is the average
        assert torch.equal(best["model_state"][name], shadow[name])
    # the validation score of the averaged weights differs from the plain run's
    plain = fit(_model(data), data, _cfg(epochs=2), tmp_path / "plain", seed=0)
    averaged = json.loads((tmp_path / "avg" / "train_summary.json").read_text())
    assert averaged["history"][-1]["val_score"] != plain["history"][-1]["val_score"]
    # the training itself is the same: the average never feeds back into the steps
    assert averaged["history"][-1]["train_loss"] == pytest.approx(
        plain["history"][-1]["train_loss"], rel=1e-9
    )
