"""What ``train.py`` and ``evaluate.py`` do, kept out of the thin entry points."""

from __future__ import annotations

import functools
import logging
import sys
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig

from cpidlm.data.errors import DataError
from cpidlm.evaluation.command import run_evaluation
from cpidlm.training.session import train_session

log = logging.getLogger("cpidlm")
CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"


def user_errors(func):
    """Print a :class:`DataError` as one line and exit with status 2, no traceback."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except DataError as err:
            print(f"error: {err}", file=sys.stderr)
            sys.exit(2)

    return wrapper


def _set_threads(cfg: DictConfig) -> None:
    threads = int(cfg.get("threads", 0) or 0)
    if threads > 0:
        torch.set_num_threads(threads)


@user_errors
def train_main(cfg: DictConfig) -> float | None:
    """``python train.py``: see :mod:`cpidlm.training.session` (resume, fine-tuning, torchrun)."""
    return train_session(cfg)


@user_errors
def evaluate_main(cfg: DictConfig) -> dict[str, Any]:
    """``python evaluate.py``: see :mod:`cpidlm.evaluation.command`."""
    _set_threads(cfg)
    return run_evaluation(cfg)
