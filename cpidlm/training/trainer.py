"""The training loop shared by every trainable predictor.

Loss: ``speed_weight`` times the speed term plus ``gap_weight`` times the gap term, each
a weighted sum of per-step mean squared errors over all followers and the first h future
steps (h = the training horizon, ``future``, or the curriculum's horizon of the epoch),
from the closed-loop rollout (the model never sees the follower's true future). The
per-step weights are those of ``train.objective`` (:mod:`cpidlm.training.objective`; by
default every protocol horizon weighs the same, relative to constant acceleration).
Fused models add their branch-alone rollouts, scored the same way, with the weights of
``model.net.branch_loss``. Early stopping and the best checkpoint use the same weighted
score on the validation split only.

Two checkpoints live in the run folder, both written atomically:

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
import os
import random
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.nn.parallel import DistributedDataParallel
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from cpidlm.data.cache import atomic_write, atomic_write_text
from cpidlm.data.datamodule import PreparedData
from cpidlm.data.errors import DataError
from cpidlm.data.windows import WindowBatch, WindowSet
from cpidlm.evaluation.evaluate import evaluate_predictor
from cpidlm.evaluation.metrics import ErrorAccumulator
from cpidlm.models.base import Prediction, Predictor
from cpidlm.physics.idm import PARAM_NAMES
from cpidlm.training.distributed import DistContext, all_reduce_errors, shard_batch
from cpidlm.training.objective import Objective, StepWeights
from cpidlm.training.runs import load_checkpoint, write_error

log = logging.getLogger(__name__)

BEST = "checkpoint.pt"
LAST = "last.pt"
LAST_FORMAT = 1
# validation horizons logged to TensorBoard (those <= train.future), steps
LOGGED_HORIZONS: tuple[int, ...] = (1, 5, 10, 20, 30, 50)
HISTOGRAM_WINDOWS = 256  # validation windows whose IDM parameters and k are histogrammed
_SUBSAMPLE, _SHUFFLE = 0, 1  # purposes of the per-epoch seeds


@dataclass
class Curriculum:
    """Horizon curriculum (``train.curriculum``): train on the first h future steps, h
    growing linearly from ``start`` at epoch 0 to ``train.future`` at epoch ``epochs``.

    Attributes:
        enabled: off by default (h = ``train.future`` throughout).
        start: h at epoch 0, steps.
        epochs: epochs until h reaches ``train.future``.
    """

    enabled: bool = False
    start: int = 10
    epochs: int = 5

    def horizon(self, epoch: int, future: int) -> int:
        """Training horizon of ``epoch`` (0-based), steps, in [1, future]."""
        if not self.enabled or self.epochs <= 0:
            return future
        start = min(max(1, int(self.start)), future)
        frac = min(epoch, self.epochs) / self.epochs
        return int(round(start + (future - start) * frac))


@dataclass
class TrainConfig:
    """Settings of :func:`fit` (``configs/train/*.yaml``).

    Attributes:
        epochs: passes over the (possibly subsampled) training windows.
        batch_size: windows per optimiser step (the global batch under ``torchrun``).
        lr: Adam learning rate (of the first epoch with ``lr_decay``).
        lr_decay: ``none`` or ``cosine`` (see :func:`epoch_lr`).
        lr_min_fraction: the last epoch's learning rate over ``lr`` with ``cosine``.
        weight_decay: Adam weight decay.
        future: F, training horizon, steps (validation is always at F).
        train_stride, eval_stride: steps between window starts in training and validation.
        speed_weight, gap_weight: weights of the speed (m/s)^2 and gap m^2 terms of the
            loss; the validation score uses the same weights on the squared RMSEs.
        grad_clip: maximum gradient norm (0: off).
        patience: epochs at the full horizon without validation improvement before
            stopping.
        max_train_windows: windows drawn per epoch at most (0: all).
        max_val_windows: validation windows used at most (0: all).
        checkpoint_every: optimiser steps between ``last.pt`` writes (0: at epoch ends
            only).
        time_budget_s: stop after the epoch in which this much wall time (s) has passed
            (0: no budget).
        deterministic: ``torch.use_deterministic_algorithms`` (set by ``train.py``).
        histograms: log histograms of the IDM parameters and gate k on validation.
        curriculum: see :class:`Curriculum`.
        objective: per-step weights of loss and validation score, see
            :class:`~cpidlm.training.objective.Objective`.
        init_from: a run folder whose best weights start this run (fine-tuning; read by
            ``train.py``).
    """

    epochs: int = 10
    batch_size: int = 256
    lr: float = 1e-3
    lr_decay: str = "none"
    lr_min_fraction: float = 0.05
    weight_decay: float = 0.0
    future: int = 50
    train_stride: int = 5
    eval_stride: int = 5
    speed_weight: float = 1.0
    gap_weight: float = 0.1
    grad_clip: float = 1.0
    patience: int = 3
    max_train_windows: int = 0
    max_val_windows: int = 0
    checkpoint_every: int = 50
    time_budget_s: float = 0.0
    deterministic: bool = True
    histograms: bool = True
    curriculum: Curriculum = field(default_factory=Curriculum)
    objective: Objective = field(default_factory=Objective)
    init_from: str | None = None

    def __post_init__(self) -> None:
        if isinstance(self.curriculum, dict):
            self.curriculum = Curriculum(**self.curriculum)
        if isinstance(self.objective, dict):
            self.objective = Objective(**self.objective)
        for key in ("epochs", "batch_size", "future"):
            if int(getattr(self, key)) < 1:
                raise DataError(f"train.{key}", f"must be >= 1, got {getattr(self, key)}")
        if self.lr_decay not in ("none", "cosine"):
            raise DataError("train.lr_decay", f"must be none or cosine, got {self.lr_decay!r}")
        if self.checkpoint_every < 0 or self.time_budget_s < 0:
            raise DataError("train", "checkpoint_every and time_budget_s must be >= 0 (0: off)")


@dataclass
class TrainState:
    """Where training is; saved in ``last.pt``.

    Attributes:
        epoch: the epoch in progress (or the next one, between epochs).
        batch_index: batches of ``epoch`` already done.
        steps: optimiser steps so far (the TensorBoard step).
        seen: training windows used so far.
        best, best_epoch, stale: early stopping (best validation score, its epoch, epochs
            at the full horizon without improvement).
        history: one record per finished epoch.
        sums: running sums of the epoch's per-step losses (global, on rank 0).
        step_time_s: wall time inside optimiser steps, s.
        elapsed_s: wall time of training so far (all sessions), s.
        finished: training ended (epochs done, early stopping or time budget).
        stopped_by: ``epochs``, ``early_stopping`` or ``time_budget``.
    """

    epoch: int = 0
    batch_index: int = 0
    steps: int = 0
    seen: int = 0
    best: float = math.inf
    best_epoch: int = -1
    stale: int = 0
    history: list[dict[str, Any]] = field(default_factory=list)
    sums: dict[str, float] = field(default_factory=dict)
    step_time_s: float = 0.0
    elapsed_s: float = 0.0
    finished: bool = False
    stopped_by: str | None = None


def save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    """Write atomically: a killed run never leaves a half-written checkpoint.

    The payload goes to a temporary file of its own in the same folder, is flushed to disk,
    and replaces ``path`` in one rename; a reader sees the old file or the new one, never
    a part. A full disk raises ``OSError(ENOSPC)`` naming the file.
    """
    path = Path(path)

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            try:
                torch.save(payload, f)
            except RuntimeError as err:  # torch reports a full disk as a writer error
                raise write_error(tmp, err) from None
            f.flush()
            os.fsync(f.fileno())

    atomic_write(path, write)  # a temporary name of its own: concurrent writers never mix
    try:  # make the rename itself durable
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass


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


def truncate(batch: WindowBatch, future: int) -> WindowBatch:
    """The batch with only its first ``future`` future steps (curriculum)."""
    if future >= batch.future:
        return batch
    end = batch.history + future
    return replace(batch, x=batch.x[..., :end], v=batch.v[..., :end], a=batch.a[..., :end])


def loss_fn(
    model: Predictor,
    batch: WindowBatch,
    gap_weight: float,
    speed_weight: float = 1.0,
    forward: torch.nn.Module | None = None,
    weights: StepWeights | None = None,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Training loss of a batch and its parts (floats).

    Args:
        model: the predictor (its ``extra_loss`` is added, and its branch-alone rollouts
            when it has ``branch_loss`` weights).
        batch: windows; the loss covers all of its future steps.
        gap_weight, speed_weight: weights of the gap (m^2) and speed ((m/s)^2) terms.
        forward: the module to call for the prediction (the DDP wrapper of ``model``
            under ``torchrun``); ``model`` itself by default.
        weights: per-step weights (:mod:`cpidlm.training.objective`); None: the plain mean
            over steps.
    """
    if weights is None:
        flat = np.full(batch.future, 1.0 / batch.future)
        weights = StepWeights({"speed": flat, "gap": flat}, {})
    call = forward if forward is not None else model
    # the model sees histories and the front vehicle's future only (followers' futures NaN)
    model_in = batch.model_input()
    branch_loss: dict[str, float] = getattr(model, "branch_loss", {})
    if branch_loss:
        preds = call(model_in, branches=("fused", *branch_loss))
        pred = preds["fused"]
    else:
        pred = call(model_in)
    true_v, true_gap = batch.future_truth()
    true = {"speed": true_v, "gap": true_gap}
    q_weights = {"speed": speed_weight, "gap": gap_weight}

    def score(p: Prediction) -> tuple[torch.Tensor, dict[str, float]]:
        return weights.loss({"speed": p.speed, "gap": p.gap}, true, q_weights)

    loss, parts = score(pred)
    for branch, w in branch_loss.items():
        branch_term, branch_parts = score(preds[branch])
        loss = loss + w * branch_term
        parts[f"branch_{branch}"] = branch_term.item()
    extra = model.extra_loss(batch, pred)
    if extra is not None:
        loss = loss + extra
        parts["extra"] = extra.item()
    return loss, parts


def train_step(
    model: Predictor,
    batch: WindowBatch,
    optimiser: torch.optim.Optimizer,
    cfg: TrainConfig,
    forward: torch.nn.Module | None = None,
    weight: float = 1.0,
    weights: StepWeights | None = None,
) -> tuple[float, dict[str, float]]:
    """One optimiser step on ``batch``; ``weight`` scales the loss (a rank's share of the
    global batch under DDP); ``weights`` are the objective's per-step weights. Returns the
    unscaled loss and its parts."""
    loss, parts = loss_fn(
        model, batch, cfg.gap_weight, cfg.speed_weight, forward=forward, weights=weights
    )
    optimiser.zero_grad(set_to_none=True)
    (loss * weight if weight != 1.0 else loss).backward()
    if cfg.grad_clip:
        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
    optimiser.step()
    return loss.item(), parts


def _rng_states() -> dict[str, Any]:
    return {
        "torch": torch.get_rng_state(),
        # the legacy global generator: library code may draw from it
        "numpy": np.random.get_state(),  # noqa: NPY002
        "python": random.getstate(),
    }


def _set_rng_states(states: dict[str, Any]) -> None:
    torch.set_rng_state(states["torch"])
    np.random.set_state(states["numpy"])  # noqa: NPY002
    random.setstate(states["python"])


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


def _load_last(path: Path) -> dict[str, Any]:
    if not path.exists():
        raise DataError(path, "no last.pt to resume from: was this run folder written by train.py?")
    payload = load_checkpoint(path)
    if payload.get("format") != LAST_FORMAT:
        raise DataError(path, f"last.pt format {payload.get('format')}, expected {LAST_FORMAT}")
    return payload


def _check_same_settings(saved: dict[str, Any], cfg: TrainConfig, seed: int, path: Path):
    now = asdict(cfg)
    differ = {
        k: (saved["train_cfg"].get(k), now.get(k))
        for k in sorted(set(saved["train_cfg"]) | set(now))
        if saved["train_cfg"].get(k) != now.get(k)
    }
    if saved["seed"] != seed:
        differ["seed"] = (saved["seed"], seed)
    if differ:
        raise DataError(
            path,
            "resume with the interrupted run's settings; these differ (saved, now): "
            + ", ".join(f"{k}={a!r} vs {b!r}" for k, (a, b) in differ.items()),
        )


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
    ctx = ctx or DistContext()
    main = ctx.is_main
    run_dir = Path(run_dir)
    if main:
        run_dir.mkdir(parents=True, exist_ok=True)
    train_windows = data.windows("train", cfg.future, cfg.train_stride)
    val_windows = data.windows("val", cfg.future, cfg.eval_stride)
    step_weights = cfg.objective.step_weights(train_windows, cfg.future)
    quantity_weights = {"speed": cfg.speed_weight, "gap": cfg.gap_weight}
    val_shard = _validation_shard(val_windows, cfg.max_val_windows, ctx) if ctx.enabled else None
    optimiser = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    best_path, last_path = run_dir / BEST, run_dir / LAST
    state, rng = TrainState(), None
    if resume:
        payload = _load_last(last_path)
        _check_same_settings(payload, cfg, seed, last_path)
        if payload["world_size"] != ctx.world_size:
            log.warning(
                "resuming a %d-process run on %d processes: the global batches are the same, "
                "the floating-point sums are not",
                payload["world_size"],
                ctx.world_size,
            )
        model.load_state_dict(payload["model_state"])
        optimiser.load_state_dict(payload["optimiser_state"])
        state, rng = TrainState(**payload["state"]), payload["rng"]
        if not main:  # rank 0 carries the epoch's running loss sums
            state.sums = {k: 0.0 for k in state.sums}
        log.info(
            "resuming %s at epoch %d, batch %d (step %d)",
            run_dir,
            state.epoch,
            state.batch_index,
            state.steps,
        )
    else:
        torch.manual_seed(seed)
    forward: torch.nn.Module = DistributedDataParallel(model) if ctx.enabled else model
    writer = None
    if main:
        # purge_step hides events a killed session logged after its last checkpoint
        writer = SummaryWriter(
            log_dir=str(run_dir / "tensorboard"), purge_step=state.steps + 1 if resume else None
        )
    horizons = sorted({h for h in LOGGED_HORIZONS if h <= cfg.future} | {cfg.future})

    def write_last() -> None:
        keys = sorted(state.sums)
        if keys and ctx.enabled:  # pool the ranks' partial sums on rank 0
            total = ctx.sum_([state.sums[k] for k in keys])
            state.sums = {k: float(v) if main else 0.0 for k, v in zip(keys, total, strict=True)}
        if main:
            writer.flush()  # TensorBoard holds every step up to this state (see purge_step)
            save_checkpoint(
                last_path,
                {
                    "format": LAST_FORMAT,
                    "model_state": model.state_dict(),
                    "optimiser_state": optimiser.state_dict(),
                    "state": asdict(state),
                    "rng": _rng_states(),
                    "seed": seed,
                    "train_cfg": asdict(cfg),
                    "world_size": ctx.world_size,
                },
            )

    if rng is not None:  # last: nothing after this may draw from the global generators
        _set_rng_states(rng)
    else:  # a run killed before its first step can be resumed too
        write_last()
    session_start = time.perf_counter()
    elapsed_before = state.elapsed_s
    try:
        while not state.finished and state.epoch < cfg.epochs:
            epoch = state.epoch
            horizon = cfg.curriculum.horizon(epoch, cfg.future)
            for group in optimiser.param_groups:  # a function of the epoch: resumes exactly
                group["lr"] = epoch_lr(cfg, epoch)
            windows = epoch_windows(train_windows, cfg.max_train_windows, seed, epoch)
            batches = epoch_batches(windows, cfg.batch_size, seed, epoch)
            model.train()
            bar = tqdm(
                total=len(batches),
                initial=state.batch_index,
                desc=f"epoch {epoch}",
                leave=False,
                disable=None if main else True,
            )
            for i in range(state.batch_index, len(batches)):
                share, weight = shard_batch(batches[i], ctx)
                t0 = time.perf_counter()
                batch = truncate(windows.gather(share), horizon)
                loss, parts = train_step(
                    model,
                    batch,
                    optimiser,
                    cfg,
                    forward=forward,
                    weight=weight,
                    weights=step_weights,
                )
                state.step_time_s += time.perf_counter() - t0
                state.steps += 1
                state.seen += len(batches[i])
                state.batch_index = i + 1
                # this rank's part of the global batch's mean loss
                for key, value in {"loss": loss, **parts}.items():
                    state.sums[key] = state.sums.get(key, 0.0) + value * weight / ctx.world_size
                if writer is not None:
                    writer.add_scalar("loss/train_step", loss, state.steps)
                bar.update(1)
                bar.set_postfix(loss=f"{loss:.4f}", refresh=False)
                if (
                    cfg.checkpoint_every
                    and state.steps % cfg.checkpoint_every == 0
                    and state.batch_index < len(batches)
                ):
                    state.elapsed_s = elapsed_before + time.perf_counter() - session_start
                    write_last()
            bar.close()
            keys = sorted(state.sums)
            means = dict(
                zip(
                    keys,
                    ctx.sum_([state.sums[k] for k in keys]) / max(1, len(batches)),
                    strict=True,
                )
            )
            acc = validate(model, val_windows, cfg.max_val_windows, ctx, val_shard)
            summary = acc.summary(horizons)
            val_v, val_gap = summary["speed_rmse"][cfg.future], summary["gap_rmse"][cfg.future]
            score = step_weights.score(acc, quantity_weights)
            lr = float(optimiser.param_groups[0]["lr"])
            record = {
                "epoch": epoch,
                "horizon": horizon,
                "train_loss": float(means.get("loss", math.nan)),
                "train_mse_speed": float(means.get("mse_speed", math.nan)),
                "train_mse_gap": float(means.get("mse_gap", math.nan)),
                "val_speed_rmse": val_v,
                "val_gap_rmse": val_gap,
                "val_score": score,
                "val_rmse_by_horizon": {
                    q: {f"h{h}": summary[f"{q}_rmse"][h] for h in horizons}
                    for q in ("speed", "gap")
                },
                "lr": lr,
                "steps": state.steps,
            }
            state.history.append(record)
            log.info(
                "epoch %d: train loss %.4f (h=%d), val speed RMSE %.3f m/s, gap RMSE %.3f m (h=%d)",
                epoch,
                record["train_loss"],
                horizon,
                val_v,
                val_gap,
                cfg.future,
            )
            if score < state.best:
                state.best, state.best_epoch, state.stale = score, epoch, 0
                if main:
                    save_checkpoint(
                        best_path,
                        {
                            "model_state": model.state_dict(),
                            "epoch": epoch,
                            "val": {"speed_rmse": val_v, "gap_rmse": val_gap},
                            **(checkpoint_extra or {}),
                        },
                    )
            elif horizon >= cfg.future:  # the curriculum's short horizons do not count
                state.stale += 1
            state.elapsed_s = elapsed_before + time.perf_counter() - session_start
            if writer is not None:
                step = state.steps
                writer.add_scalar("loss/train", record["train_loss"], step)
                writer.add_scalar("loss/train_mse_speed", record["train_mse_speed"], step)
                writer.add_scalar("loss/train_mse_gap", record["train_mse_gap"], step)
                writer.add_scalar("train/lr", lr, step)
                writer.add_scalar("train/horizon", horizon, step)
                writer.add_scalar("train/epoch", epoch, step)
                for q in ("speed", "gap"):
                    for h in horizons:
                        writer.add_scalar(f"val/{q}_rmse_h{h}", summary[f"{q}_rmse"][h], step)
                if cfg.histograms:
                    _log_histograms(writer, model, val_windows, step)
                writer.flush()
            state.epoch, state.batch_index, state.sums = epoch + 1, 0, {}
            if state.stale >= cfg.patience:
                log.info("early stop: no validation improvement for %d epochs", state.stale)
                state.stopped_by = "early_stopping"
            elif cfg.time_budget_s and ctx.any_(state.elapsed_s > cfg.time_budget_s):
                log.info("time budget of %.0f s used up after epoch %d", cfg.time_budget_s, epoch)
                state.stopped_by = "time_budget"
            elif state.epoch >= cfg.epochs:
                state.stopped_by = "epochs"
            state.finished = state.stopped_by is not None
            write_last()
    finally:
        if writer is not None:
            writer.close()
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
            "reference_rmse": step_weights.reference_rmse,
            "best_val_score": state.best,
        },
        "world_size": ctx.world_size,
        "seed": seed,
        "checkpoint": str(best_path),
        "last": str(last_path),
        **(summary_extra or {}),
    }
    if main:
        atomic_write_text(run_dir / "train_summary.json", json.dumps(result, indent=1))
    return result
