"""Run folders: what train.py writes and evaluate.py reads.

A run folder holds ``.hydra/config.yaml`` (the resolved config), ``checkpoint.pt`` (model
weights, the model config, the normaliser, the data fingerprint), ``split.json``,
``data_report.txt``, ``train_summary.json`` and ``tensorboard/``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from hydra.utils import instantiate

from cpidlm.data.errors import DataError
from cpidlm.data.windows import Normalizer
from cpidlm.models.base import Predictor


def build_model(model_cfg: dict[str, Any], dt: float, normalizer: Normalizer | None) -> Predictor:
    """Instantiate ``model.net`` with the dataset's step and the training statistics."""
    # partial, then call: Hydra would turn the Normalizer dataclass into a config node
    model = instantiate(model_cfg["net"], _partial_=True, _convert_="all")(
        dt=dt, normalizer=normalizer
    )
    if not isinstance(model, Predictor):
        raise TypeError(
            f"model.net._target_ must build a cpidlm Predictor, got {type(model).__name__}"
        )
    return model


def find_run(run: str | Path, runs_root: str | Path) -> Path:
    """``run`` itself if it is a folder with a checkpoint, or the newest run for ``latest``."""
    if str(run) != "latest":
        path = Path(run)
        if not (path / "checkpoint.pt").exists():
            raise DataError(path, "no checkpoint.pt here: pass run=<a folder written by train.py>")
        return path
    candidates = sorted(Path(runs_root).glob("*/checkpoint.pt"), key=lambda p: p.stat().st_mtime)
    if not candidates:
        raise DataError(
            runs_root, "no trained run found: run `python train.py` first, or pass run=<folder>"
        )
    return candidates[-1].parent


def load_run(run_dir: Path) -> tuple[Predictor, dict[str, Any]]:
    """Rebuild the model of a run and load its best weights; returns (model, checkpoint)."""
    ckpt = torch.load(run_dir / "checkpoint.pt", map_location="cpu", weights_only=False)
    normalizer = Normalizer.from_dict(ckpt["normalizer"]) if ckpt.get("normalizer") else None
    model = build_model(ckpt["model_cfg"], ckpt["dt"], normalizer)
    model.load_state_dict(ckpt["model_state"])
    model.eval()
    return model, ckpt
