"""What ``train.py`` and ``evaluate.py`` do, kept out of the thin entry points."""

from __future__ import annotations

import logging
from typing import Any

from omegaconf import DictConfig

from cpidlm.entrypoints import set_threads, user_errors

# The training and evaluation packages (torch, pandas, matplotlib, ...) are imported when a
# command runs, not when the entry point starts, so that `--help` answers at once.

log = logging.getLogger("cpidlm")


@user_errors
def train_main(cfg: DictConfig) -> float | None:
    """``python train.py``: see :mod:`cpidlm.training.session` (resume, fine-tuning, torchrun)."""
    from cpidlm.training.session import train_session

    return train_session(cfg)


@user_errors
def evaluate_main(cfg: DictConfig) -> dict[str, Any]:
    """``python evaluate.py``: see :mod:`cpidlm.evaluation.command`."""
    from cpidlm.evaluation.command import run_evaluation

    set_threads(cfg)
    return run_evaluation(cfg)
