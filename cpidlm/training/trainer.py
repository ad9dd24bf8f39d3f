"""The training loop shared by every trainable predictor.

Loss: mean squared speed error plus ``gap_weight`` times mean squared gap error over
all followers and all future steps of the training horizon, both from the closed-loop
rollout (the model never sees the follower's true future). Early stopping and the
checkpoint kept use the validation split only.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from cpidlm.data.datamodule import PreparedData
from cpidlm.evaluation.evaluate import evaluate_predictor
from cpidlm.models.base import Predictor

log = logging.getLogger(__name__)


@dataclass
class TrainConfig:
    """Settings of :func:`fit` (``configs/train/*.yaml``).

    Attributes:
        epochs: passes over the (possibly subsampled) training windows.
        batch_size: windows per optimiser step.
        lr: Adam learning rate.
        weight_decay: Adam weight decay.
        future: F, training horizon, steps.
        train_stride, eval_stride: steps between window starts in training and validation.
        gap_weight: weight of the gap term in the loss (speed term weight 1).
        grad_clip: maximum gradient norm (0: off).
        patience: epochs without validation improvement before stopping.
        max_train_windows: windows drawn per epoch at most (0: all).
        max_val_windows: validation windows used at most (0: all).
    """

    epochs: int = 10
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 0.0
    future: int = 50
    train_stride: int = 5
    eval_stride: int = 5
    gap_weight: float = 0.1
    grad_clip: float = 1.0
    patience: int = 3
    max_train_windows: int = 0
    max_val_windows: int = 0


def save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    """Write atomically: a killed run never leaves a half-written checkpoint."""
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)


def loss_fn(model: Predictor, batch, gap_weight: float) -> tuple[torch.Tensor, dict[str, float]]:
    pred = model(batch)
    true_v, true_gap = batch.future_truth()
    mse_v = torch.mean((pred.speed - true_v) ** 2)
    mse_gap = torch.mean((pred.gap - true_gap) ** 2)
    loss = mse_v + gap_weight * mse_gap
    parts = {"mse_speed": mse_v.item(), "mse_gap": mse_gap.item()}
    extra = model.extra_loss(batch, pred)
    if extra is not None:
        loss = loss + extra
        parts["extra"] = extra.item()
    return loss, parts


def fit(
    model: Predictor,
    data: PreparedData,
    cfg: TrainConfig,
    run_dir: Path,
    seed: int = 0,
    checkpoint_extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Train ``model`` on ``data``; keep the best validation checkpoint in ``run_dir``.

    Returns:
        A summary: epochs run, best validation RMSEs at the training horizon, wall time,
        windows per second, checkpoint path.
    """
    torch.manual_seed(seed)
    run_dir.mkdir(parents=True, exist_ok=True)
    train_windows = data.windows("train", cfg.future, cfg.train_stride)
    val_windows = data.windows("val", cfg.future, cfg.eval_stride)
    optimiser = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    writer = SummaryWriter(log_dir=str(run_dir / "tensorboard"))
    ckpt_path = run_dir / "checkpoint.pt"
    best, best_epoch, stale, seen, started = math.inf, -1, 0, 0, time.perf_counter()
    history = []
    rng = np.random.default_rng(seed)
    for epoch in range(cfg.epochs):
        model.train()
        epoch_windows = train_windows
        if cfg.max_train_windows and len(train_windows) > cfg.max_train_windows:
            keep = np.zeros(len(train_windows), dtype=bool)
            keep[rng.choice(len(train_windows), cfg.max_train_windows, replace=False)] = True
            epoch_windows = train_windows.subset(keep)
        losses = []
        batches = list(
            epoch_windows.batches(cfg.batch_size, shuffle=True, seed=seed * 1000 + epoch)
        )
        for index in tqdm(batches, desc=f"epoch {epoch}", leave=False, disable=None):
            batch = epoch_windows.gather(index)
            loss, parts = loss_fn(model, batch, cfg.gap_weight)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip:
                torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
            optimiser.step()
            losses.append(loss.item())
            seen += len(index)
        acc = evaluate_predictor(model, val_windows, max_windows=cfg.max_val_windows or None)
        summary = acc.summary([cfg.future])
        val_v, val_gap = summary["speed_rmse"][cfg.future], summary["gap_rmse"][cfg.future]
        val_score = val_v**2 + cfg.gap_weight * val_gap**2
        train_loss = float(np.mean(losses))
        writer.add_scalar("loss/train", train_loss, epoch)
        writer.add_scalar(f"val/speed_rmse_h{cfg.future}", val_v, epoch)
        writer.add_scalar(f"val/gap_rmse_h{cfg.future}", val_gap, epoch)
        history.append(
            {
                "epoch": epoch,
                "train_loss": train_loss,
                "val_speed_rmse": val_v,
                "val_gap_rmse": val_gap,
            }
        )
        log.info(
            "epoch %d: train loss %.4f, val speed RMSE %.3f m/s, gap RMSE %.3f m (h=%d)",
            epoch,
            train_loss,
            val_v,
            val_gap,
            cfg.future,
        )
        if val_score < best:
            best, best_epoch, stale = val_score, epoch, 0
            save_checkpoint(
                ckpt_path,
                {
                    "model_state": model.state_dict(),
                    "epoch": epoch,
                    "val": {"speed_rmse": val_v, "gap_rmse": val_gap},
                    **(checkpoint_extra or {}),
                },
            )
        else:
            stale += 1
            if stale >= cfg.patience:
                log.info("early stop: no validation improvement for %d epochs", stale)
                break
    writer.close()
    elapsed = time.perf_counter() - started
    result = {
        "epochs_run": len(history),
        "best_epoch": best_epoch,
        "history": history,
        "wall_time_s": elapsed,
        "train_windows_per_s": seen / elapsed,
        "checkpoint": str(ckpt_path),
    }
    (run_dir / "train_summary.json").write_text(json.dumps(result, indent=1))
    return result
