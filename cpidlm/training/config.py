"""The settings of a training run (``cpidlm/configs/train/*.yaml``) and where a run is."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from cpidlm.data.errors import DataError
from cpidlm.training.objective import Objective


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
class Augment:
    """Measurement-noise augmentation (``train.augment``,
    :class:`cpidlm.data.history_inputs.NoiseAugmentation`): each training window, with
    probability ``probability``, gets white noise of a std drawn uniformly from
    ``[0, position_noise]`` m on its history positions, and the noise of their differences
    on speed and acceleration. Validation windows never get noise.

    Attributes:
        position_noise: the largest std, m (0: off).
        probability: share of the windows that get noise.
        levels: stds to draw from, m (None: uniform up to ``position_noise``).
        smoother: the noisy windows smoothed as ``eval.inputs.smoother`` smooths them.
    """

    position_noise: float = 0.0
    probability: float = 0.5
    levels: list[float] | None = None
    smoother: dict | None = None


@dataclass
class TrainConfig:
    """Settings of :func:`fit` (``cpidlm/configs/train/*.yaml``).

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
        augment: see :class:`Augment`.
        objective: per-step weights of loss and validation score, see
            :class:`~cpidlm.training.objective.Objective`.
        init_from: a run folder whose best weights start this run (fine-tuning; read by
            ``train.py``).
        weight_average: decay of the moving average of the weights that validation, the
            best checkpoint and early stopping use (0: the optimiser's own weights;
            :mod:`cpidlm.training.averaging`).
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
    augment: Augment = field(default_factory=Augment)
    objective: Objective = field(default_factory=Objective)
    init_from: str | None = None
    weight_average: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.curriculum, dict):
            self.curriculum = Curriculum(**self.curriculum)
        if isinstance(self.augment, dict):
            unknown = sorted(
                set(self.augment) - {"position_noise", "probability", "levels", "smoother"}
            )
            if unknown:
                raise DataError("train.augment", f"unknown keys {unknown}")
            self.augment = Augment(**self.augment)
        if isinstance(self.objective, dict):
            self.objective = Objective(**self.objective)
        for key in ("epochs", "batch_size", "future"):
            if int(getattr(self, key)) < 1:
                raise DataError(f"train.{key}", f"must be >= 1, got {getattr(self, key)}")
        if self.lr_decay not in ("none", "cosine"):
            raise DataError("train.lr_decay", f"must be none or cosine, got {self.lr_decay!r}")
        if not 0.0 <= float(self.weight_average) < 1.0:
            raise DataError(
                "train.weight_average", f"must be in [0, 1) (0: off), got {self.weight_average}"
            )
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
