"""The training loop shared by every trainable predictor.

:func:`fit` runs a :class:`TrainingRun` through its named steps: start (fresh or resumed),
then per epoch the optimiser steps (:func:`cpidlm.training.step.train_step`) and the
epoch's end (validation, best checkpoint, logging, the decision to stop). Settings:
:mod:`cpidlm.training.config`; checkpoint files: :mod:`cpidlm.training.checkpoints`.

Loss: ``speed_weight`` times the speed term plus ``gap_weight`` times the gap term, each
a weighted sum of per-step mean squared errors over all followers and the first h future
steps (h = the training horizon, ``future``, or the curriculum's horizon of the epoch),
from the closed-loop rollout (the model never sees the follower's true future). The
per-step weights are those of ``train.objective`` (:mod:`cpidlm.training.objective`; by
default every protocol horizon weighs the same, relative to constant acceleration).
Fused models add their branch-alone rollouts, scored the same way, with the weights of
``model.net.branch_loss``. Early stopping and the best checkpoint use the same weighted
score on the validation split only.

Two checkpoints live in the run folder, both written atomically
(:mod:`cpidlm.training.checkpoints`):

- ``checkpoint.pt``: the best validation weights (what ``evaluate.py`` loads);
- ``last.pt``: everything needed to continue exactly where training stopped (weights,
  optimiser, RNG states, epoch and batch within it, early-stopping state, history),
  written every ``checkpoint_every`` optimiser steps and at the end of every epoch.

Resuming is exact: each epoch's window subsample and batch order derive from
``(seed, epoch)`` only, so a resumed run skips the batches already done and, on CPU,
ends with bit-identical weights to an uninterrupted run with the same seed.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.nn.parallel import DistributedDataParallel
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from cpidlm.data.cache import atomic_write_text
from cpidlm.data.datamodule import PreparedData
from cpidlm.data.history_inputs import NoiseAugmentation
from cpidlm.data.windows import WindowSet
from cpidlm.evaluation.evaluate import evaluate_predictor
from cpidlm.evaluation.metrics import ErrorAccumulator
from cpidlm.models.base import Predictor
from cpidlm.physics.idm import PARAM_NAMES
from cpidlm.training.averaging import WeightAverage
from cpidlm.training.checkpoints import (
    BEST,
    LAST,
    LAST_FORMAT,
    check_same_settings,
    load_last,
    rng_states,
    save_checkpoint,
    set_rng_states,
)
from cpidlm.training.config import TrainConfig, TrainState
from cpidlm.training.distributed import DistContext, all_reduce_errors, shard_batch
from cpidlm.training.step import train_step, truncate

log = logging.getLogger(__name__)

# validation horizons logged to TensorBoard (those <= train.future), steps
LOGGED_HORIZONS: tuple[int, ...] = (1, 5, 10, 20, 30, 50)
HISTOGRAM_WINDOWS = 256  # validation windows whose IDM parameters and k are histogrammed
_SUBSAMPLE, _SHUFFLE, _AUGMENT = 0, 1, 2  # purposes of the per-epoch seeds


def epoch_lr(cfg: TrainConfig, epoch: int) -> float:
    """The learning rate of ``epoch`` (0-based): ``train.lr`` throughout (``lr_decay: none``)
    or a cosine from ``lr`` at epoch 0 down to ``lr_min_fraction * lr`` at the last epoch."""
    if cfg.lr_decay == "none" or cfg.epochs <= 1:
        return cfg.lr
    frac = min(epoch, cfg.epochs - 1) / (cfg.epochs - 1)
    low = cfg.lr_min_fraction * cfg.lr
    return low + 0.5 * (cfg.lr - low) * (1.0 + math.cos(math.pi * frac))


def derived_seed(seed: int, epoch: int, purpose: int) -> int:
    """A seed that depends on ``(seed, epoch, purpose)`` only (not on earlier epochs)."""
    return int(np.random.SeedSequence([seed % 2**63, epoch, purpose]).generate_state(1)[0])


def epoch_windows(windows: WindowSet, max_windows: int, seed: int, epoch: int) -> WindowSet:
    """The training windows of ``epoch``: at most ``max_windows`` (0: all), drawn from
    ``(seed, epoch)``."""
    if not max_windows or len(windows) <= max_windows:
        return windows
    rng = np.random.default_rng(derived_seed(seed, epoch, _SUBSAMPLE))
    keep = np.zeros(len(windows), dtype=bool)
    keep[rng.choice(len(windows), max_windows, replace=False)] = True
    return windows.subset(keep)


def epoch_batches(windows: WindowSet, batch_size: int, seed: int, epoch: int) -> list[np.ndarray]:
    """The shuffled global batches of ``epoch`` (window indices), from ``(seed, epoch)``."""
    return list(windows.batches(batch_size, shuffle=True, seed=derived_seed(seed, epoch, _SHUFFLE)))


def _validation_shard(windows: WindowSet, max_windows: int, ctx: DistContext) -> WindowSet:
    """This rank's part of the validation windows one process would use: the first
    ``max_windows`` in :meth:`WindowSet.batches` order, every ``world_size``-th."""
    order = np.concatenate(list(windows.batches(max(1, len(windows)))))
    if max_windows:
        order = order[:max_windows]
    keep = np.zeros(len(windows), dtype=bool)
    keep[order[ctx.rank :: ctx.world_size]] = True
    return windows.subset(keep)


def validate(
    model: Predictor,
    windows: WindowSet,
    max_windows: int,
    ctx: DistContext,
    shard: WindowSet | None = None,
) -> ErrorAccumulator:
    """Validation errors; under DDP each rank evaluates ``shard`` and the sums are pooled."""
    if not ctx.enabled:
        return evaluate_predictor(model, windows, max_windows=max_windows or None)
    if shard is not None and len(shard):
        acc = evaluate_predictor(model, shard)
    else:
        acc = ErrorAccumulator(windows.future)
    return all_reduce_errors(acc, ctx)


def _log_histograms(writer: SummaryWriter, model: Predictor, windows: WindowSet, step: int):
    """Histograms of the emitted IDM parameters (per name, SI units) and of gate k on the
    first validation windows."""
    index = next(windows.batches(HISTOGRAM_WINDOWS))
    model.eval()
    with torch.inference_mode():
        extras = model(windows.gather(index).model_input()).extras
    params = extras.get("idm_params")  # (B, n - 1, F, 5)
    if params is not None:
        for i, name in enumerate(PARAM_NAMES):
            writer.add_histogram(f"idm/{name}", params[..., i].reshape(-1), step)
    if "k" in extras:  # (B, n - 1, F)
        writer.add_histogram("gate/k", extras["k"].reshape(-1), step)
        writer.add_scalar("gate/k_mean", float(extras["k"].mean()), step)


class TrainingRun:
    """One call of :func:`fit`, as named steps: :meth:`start` (a fresh run or a resume),
    :meth:`train_epoch` (the optimiser steps of one epoch), :meth:`end_epoch`
    (validation, the best checkpoint, logging and the decision to stop) and
    :meth:`summary`. Arguments: see :func:`fit`."""

    def __init__(
        self,
        model: Predictor,
        data: PreparedData,
        cfg: TrainConfig,
        run_dir: Path,
        seed: int,
        ctx: DistContext,
        checkpoint_extra: dict[str, Any] | None,
    ) -> None:
        self.model, self.cfg, self.seed, self.ctx = model, cfg, seed, ctx
        self.main = ctx.is_main
        self.run_dir = Path(run_dir)
        if self.main:
            self.run_dir.mkdir(parents=True, exist_ok=True)
        self.checkpoint_extra = checkpoint_extra or {}
        self.train_windows = data.windows("train", cfg.future, cfg.train_stride)
        self.val_windows = data.windows("val", cfg.future, cfg.eval_stride)
        self.step_weights = cfg.objective.step_weights(self.train_windows, cfg.future)
        aug = cfg.augment
        self.augment = NoiseAugmentation(
            aug.position_noise,
            aug.probability,
            float(self.train_windows.dt),
            levels=tuple(aug.levels) if aug.levels else None,
            smoother=dict(aug.smoother) if aug.smoother else None,
        )
        self.quantity_weights = {"speed": cfg.speed_weight, "gap": cfg.gap_weight}
        self.val_shard = (
            _validation_shard(self.val_windows, cfg.max_val_windows, ctx) if ctx.enabled else None
        )
        self.optimiser = torch.optim.Adam(
            model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay
        )
        self.average = WeightAverage(model, cfg.weight_average)
        self.best_path, self.last_path = self.run_dir / BEST, self.run_dir / LAST
        self.state = TrainState()
        self.horizons = sorted({h for h in LOGGED_HORIZONS if h <= cfg.future} | {cfg.future})
        self.forward: torch.nn.Module = model
        self.writer: SummaryWriter | None = None
        self._session_start = time.perf_counter()
        self._elapsed_before = 0.0

    # -- start and checkpoints ------------------------------------------------------------
    def start(self, resume: bool) -> None:
        """Restore ``last.pt`` (``resume``) or seed a fresh run; open TensorBoard; write a
        first ``last.pt``, so a run killed before its first step can be resumed too."""
        rng = None
        if resume:
            rng = self._restore()
        else:
            torch.manual_seed(self.seed)
        if self.ctx.enabled:
            self.forward = DistributedDataParallel(self.model)
        if self.main:
            # purge_step hides events a killed session logged after its last checkpoint
            self.writer = SummaryWriter(
                log_dir=str(self.run_dir / "tensorboard"),
                purge_step=self.state.steps + 1 if resume else None,
            )
        if rng is not None:  # last: nothing after this may draw from the global generators
            set_rng_states(rng)
        else:
            self.write_last()
        self._session_start = time.perf_counter()
        self._elapsed_before = self.state.elapsed_s

    def _restore(self) -> dict[str, Any]:
        """Load ``last.pt`` into the model, optimiser and state; returns its RNG states."""
        payload = load_last(self.last_path)
        check_same_settings(payload, self.cfg, self.seed, self.last_path)
        if payload["world_size"] != self.ctx.world_size:
            log.warning(
                "resuming a %d-process run on %d processes: the global batches are the same, "
                "the floating-point sums are not",
                payload["world_size"],
                self.ctx.world_size,
            )
        self.model.load_state_dict(payload["model_state"])
        self.optimiser.load_state_dict(payload["optimiser_state"])
        if self.average.enabled:
            self.average.load_state_dict(payload["weight_average"])
        self.state = TrainState(**payload["state"])
        if not self.main:  # rank 0 carries the epoch's running loss sums
            self.state.sums = {k: 0.0 for k in self.state.sums}
        log.info(
            "resuming %s at epoch %d, batch %d (step %d)",
            self.run_dir,
            self.state.epoch,
            self.state.batch_index,
            self.state.steps,
        )
        return payload["rng"]

    def write_last(self) -> None:
        """``last.pt`` with everything a resume needs (the ranks' loss sums pooled first)."""
        state, ctx = self.state, self.ctx
        keys = sorted(state.sums)
        if keys and ctx.enabled:  # pool the ranks' partial sums on rank 0
            total = ctx.sum_([state.sums[k] for k in keys])
            state.sums = {
                k: float(v) if self.main else 0.0 for k, v in zip(keys, total, strict=True)
            }
        if self.main:
            self.writer.flush()  # TensorBoard holds every step up to this state (purge_step)
            save_checkpoint(
                self.last_path,
                {
                    "format": LAST_FORMAT,
                    "model_state": self.model.state_dict(),
                    "optimiser_state": self.optimiser.state_dict(),
                    "weight_average": self.average.state_dict(),
                    "state": asdict(state),
                    "rng": rng_states(),
                    "seed": self.seed,
                    "train_cfg": asdict(self.cfg),
                    "world_size": ctx.world_size,
                },
            )

    def _elapsed(self) -> float:
        return self._elapsed_before + time.perf_counter() - self._session_start

    # -- one epoch ------------------------------------------------------------------------
    def train_epoch(self) -> dict[str, float]:
        """The optimiser steps of the epoch in progress, from the batch it stopped at;
        returns the epoch's mean training loss and parts (over all ranks)."""
        cfg, state, ctx = self.cfg, self.state, self.ctx
        epoch = state.epoch
        horizon = cfg.curriculum.horizon(epoch, cfg.future)
        for group in self.optimiser.param_groups:  # a function of the epoch: resumes exactly
            group["lr"] = epoch_lr(cfg, epoch)
        windows = epoch_windows(self.train_windows, cfg.max_train_windows, self.seed, epoch)
        batches = epoch_batches(windows, cfg.batch_size, self.seed, epoch)
        augment_seed = derived_seed(self.seed, epoch, _AUGMENT)
        self.model.train()
        bar = tqdm(
            total=len(batches),
            initial=state.batch_index,
            desc=f"epoch {epoch}",
            leave=False,
            disable=None if self.main else True,
        )
        for i in range(state.batch_index, len(batches)):
            share, weight = shard_batch(batches[i], ctx)
            t0 = time.perf_counter()
            batch, noise_std = self.augment.apply(windows.gather(share), augment_seed)
            batch = truncate(batch, horizon)
            loss, parts = train_step(
                self.model,
                batch,
                self.optimiser,
                cfg,
                forward=self.forward,
                weight=weight,
                weights=self.step_weights,
                noisy=noise_std > 0,
            )
            self.average.update(self.model)
            state.step_time_s += time.perf_counter() - t0
            state.steps += 1
            state.seen += len(batches[i])
            state.batch_index = i + 1
            # this rank's part of the global batch's mean loss
            for key, value in {"loss": loss, **parts}.items():
                state.sums[key] = state.sums.get(key, 0.0) + value * weight / ctx.world_size
            if self.writer is not None:
                self.writer.add_scalar("loss/train_step", loss, state.steps)
            bar.update(1)
            bar.set_postfix(loss=f"{loss:.4f}", refresh=False)
            if (
                cfg.checkpoint_every
                and state.steps % cfg.checkpoint_every == 0
                and state.batch_index < len(batches)
            ):
                state.elapsed_s = self._elapsed()
                self.write_last()
        bar.close()
        keys = sorted(state.sums)
        sums = ctx.sum_([state.sums[k] for k in keys]) / max(1, len(batches))
        return dict(zip(keys, sums, strict=True))

    def end_epoch(self, means: dict[str, float]) -> None:
        """Validate, keep the best weights, log, decide whether to stop, write ``last.pt``.
        With ``train.weight_average`` the averaged weights are validated, kept and logged."""
        cfg, state = self.cfg, self.state
        epoch = state.epoch
        horizon = cfg.curriculum.horizon(epoch, cfg.future)
        with self.average.applied(self.model):
            acc = validate(
                self.model, self.val_windows, cfg.max_val_windows, self.ctx, self.val_shard
            )
            record = self._record(epoch, horizon, means, acc)
            state.history.append(record)
            self._keep_best(record, horizon)
            state.elapsed_s = self._elapsed()
            if self.writer is not None:
                self._log_epoch(record)
        state.epoch, state.batch_index, state.sums = epoch + 1, 0, {}
        state.stopped_by = self._stop_reason(epoch)
        state.finished = state.stopped_by is not None
        self.write_last()

    def _keep_best(self, record: dict[str, Any], horizon: int) -> None:
        """Log the epoch; save the model's weights as ``checkpoint.pt`` if they score best."""
        cfg, state, epoch = self.cfg, self.state, record["epoch"]
        improved = record["val_score"] < state.best
        best, best_epoch = (
            (record["val_score"], epoch) if improved else (state.best, state.best_epoch)
        )
        log.info(
            "epoch %d: train loss %.4f (h=%d), val score %.4f (%s: best %.4f at epoch %d; "
            "selects the checkpoint and stops early), val speed RMSE %.3f m/s, "
            "gap RMSE %.3f m (h=%d)",
            epoch,
            record["train_loss"],
            horizon,
            record["val_score"],
            self.step_weights.describe(),
            best,
            best_epoch,
            record["val_speed_rmse"],
            record["val_gap_rmse"],
            cfg.future,
        )
        if improved:
            state.best, state.best_epoch, state.stale = record["val_score"], epoch, 0
            if self.main:
                val = {"speed_rmse": record["val_speed_rmse"], "gap_rmse": record["val_gap_rmse"]}
                save_checkpoint(
                    self.best_path,
                    {
                        "model_state": self.model.state_dict(),
                        "epoch": epoch,
                        "val": val,
                        **self.checkpoint_extra,
                    },
                )
        elif horizon >= cfg.future:  # the curriculum's short horizons do not count
            state.stale += 1

    def _record(
        self, epoch: int, horizon: int, means: dict[str, float], acc: ErrorAccumulator
    ) -> dict[str, Any]:
        """The history entry of ``epoch``: training loss, validation RMSEs and score."""
        future = self.cfg.future
        summary = acc.summary(self.horizons)
        return {
            "epoch": epoch,
            "horizon": horizon,
            "train_loss": float(means.get("loss", math.nan)),
            "train_mse_speed": float(means.get("mse_speed", math.nan)),
            "train_mse_gap": float(means.get("mse_gap", math.nan)),
            "val_speed_rmse": summary["speed_rmse"][future],
            "val_gap_rmse": summary["gap_rmse"][future],
            "val_score": self.step_weights.score(acc, self.quantity_weights),
            "val_rmse_by_horizon": {
                q: {f"h{h}": summary[f"{q}_rmse"][h] for h in self.horizons}
                for q in ("speed", "gap")
            },
            "lr": float(self.optimiser.param_groups[0]["lr"]),
            "steps": self.state.steps,
        }

    def _log_epoch(self, record: dict[str, Any]) -> None:
        """The epoch's scalars (and histograms) in TensorBoard, at the current step."""
        writer, step = self.writer, self.state.steps
        writer.add_scalar("loss/train", record["train_loss"], step)
        writer.add_scalar("loss/train_mse_speed", record["train_mse_speed"], step)
        writer.add_scalar("loss/train_mse_gap", record["train_mse_gap"], step)
        writer.add_scalar("train/lr", record["lr"], step)
        writer.add_scalar("train/horizon", record["horizon"], step)
        writer.add_scalar("train/epoch", record["epoch"], step)
        for q, by_horizon in record["val_rmse_by_horizon"].items():
            for h in self.horizons:
                writer.add_scalar(f"val/{q}_rmse_h{h}", by_horizon[f"h{h}"], step)
        if self.cfg.histograms:
            _log_histograms(writer, self.model, self.val_windows, step)
        writer.flush()

    def _stop_reason(self, epoch: int) -> str | None:
        """``early_stopping``, ``time_budget``, ``epochs`` or None (go on) after ``epoch``."""
        cfg, state = self.cfg, self.state
        if state.stale >= cfg.patience:
            log.info("early stop: no validation improvement for %d epochs", state.stale)
            return "early_stopping"
        if cfg.time_budget_s and self.ctx.any_(state.elapsed_s > cfg.time_budget_s):
            log.info("time budget of %.0f s used up after epoch %d", cfg.time_budget_s, epoch)
            return "time_budget"
        if state.epoch >= cfg.epochs:
            return "epochs"
        return None

    # -- the end --------------------------------------------------------------------------
    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()

    def summary(self, extra: dict[str, Any] | None = None) -> dict[str, Any]:
        """What :func:`fit` returns, also written to ``train_summary.json`` (rank 0)."""
        state, cfg = self.state, self.cfg
        result = {
            "epochs_run": len(state.history),
            "best_epoch": state.best_epoch,
            "stopped_by": state.stopped_by,
            "history": state.history,
            "wall_time_s": state.elapsed_s,
            "train_windows_per_s": state.seen / max(state.elapsed_s, 1e-9),
            "step_windows_per_s": state.seen / max(state.step_time_s, 1e-9),
            "optimiser_steps": state.steps,
            "time_budget_s": cfg.time_budget_s,
            "objective": {
                "kind": cfg.objective.kind,
                "reference_rmse": self.step_weights.reference_rmse,
                "best_val_score": state.best,
            },
            "world_size": self.ctx.world_size,
            "seed": self.seed,
            "checkpoint": str(self.best_path),
            "last": str(self.last_path),
            **(extra or {}),
        }
        if self.main:
            atomic_write_text(self.run_dir / "train_summary.json", json.dumps(result, indent=1))
        return result


def fit(
    model: Predictor,
    data: PreparedData,
    cfg: TrainConfig,
    run_dir: Path,
    seed: int = 0,
    checkpoint_extra: dict[str, Any] | None = None,
    resume: bool = False,
    ctx: DistContext | None = None,
    summary_extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Train ``model`` on ``data``; keep the best validation checkpoint in ``run_dir``.

    Args:
        model: the predictor (set up, with its training statistics).
        data: the prepared dataset (training and validation splits are used).
        cfg: settings.
        run_dir: the run folder (``checkpoint.pt``, ``last.pt``, ``tensorboard/``,
            ``train_summary.json``); only rank 0 writes there.
        seed: drives the initial RNG state and every epoch's subsample and batch order.
        checkpoint_extra: stored with the best weights (model config, normaliser, ...).
        resume: continue from ``run_dir/last.pt`` (same settings and seed).
        ctx: the process group (one process by default).
        summary_extra: added to ``train_summary.json``.

    Returns:
        A summary: epochs run, best epoch, history, wall time, windows per second, what
        stopped training, checkpoint path.
    """
    run = TrainingRun(model, data, cfg, run_dir, seed, ctx or DistContext(), checkpoint_extra)
    run.start(resume)
    try:
        while not run.state.finished and run.state.epoch < cfg.epochs:
            run.end_epoch(run.train_epoch())
    finally:
        run.close()
    return run.summary(summary_extra)
