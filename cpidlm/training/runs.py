"""Run folders: what train.py writes and evaluate.py reads.

A run folder holds ``.hydra/config.yaml`` (the resolved config), ``checkpoint.pt`` (model
weights, the model config, the normaliser, the data fingerprint), ``last.pt`` (the state to
resume from), ``split.json``, ``data_report.txt``, ``train_summary.json`` and
``tensorboard/``.

``python train.py resume=<run folder>`` continues a run in its own folder with its own
config; the Hydra resolvers below point Hydra's output folder there (and keep the run's
``.hydra/config.yaml``: the resume command's composition goes to
``.hydra/resumed-<time>/``). Under ``torchrun`` the processes of rank > 0 get a throwaway
Hydra folder: only rank 0 writes the run folder.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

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


def _trained_on(run_dir: Path) -> str | None:
    """``data.name`` of a run's saved config (None when it has none)."""
    saved = run_dir / ".hydra" / "config.yaml"
    try:
        return str(OmegaConf.load(saved).data.name)
    except Exception:  # noqa: BLE001 - a run without a readable config matches no filter
        return None


def find_run(run: str | Path, runs_root: str | Path, data_name: str | None = None) -> Path:
    """``run`` itself if it is a folder with a checkpoint, or the newest run for ``latest``
    (with ``data_name``: the newest run trained on that dataset)."""
    if str(run) != "latest":
        path = Path(run)
        if not (path / "checkpoint.pt").exists():
            raise DataError(path, "no checkpoint.pt here: pass run=<a folder written by train.py>")
        return path
    candidates = sorted(Path(runs_root).glob("*/checkpoint.pt"), key=lambda p: p.stat().st_mtime)
    if data_name is not None:
        candidates = [c for c in candidates if _trained_on(c.parent) == data_name]
    if not candidates:
        what = f"trained on {data_name} " if data_name is not None else ""
        raise DataError(
            runs_root,
            f"no run {what}found: run `python train.py` first, or pass run=<folder>",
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


def _rank() -> int:
    return int(os.environ.get("RANK", "0"))


def hydra_run_dir(resume: str | None, fresh: str) -> str:
    """Hydra's output folder (``hydra.run.dir``): the run being resumed, else ``fresh``;
    a temporary folder for processes of rank > 0 under ``torchrun``."""
    if _rank() > 0:
        return os.path.join(tempfile.gettempdir(), f"cpidlm-rank{_rank()}-{os.getpid()}")
    return str(resume) if resume else fresh


def hydra_output_subdir(resume: str | None, stamp: str) -> str | None:
    """Where Hydra saves the composed config (``hydra.output_subdir``): ``.hydra`` for a
    new run; for a resumed one a subfolder, so the run's own config stays; none on
    rank > 0."""
    if _rank() > 0:
        return None
    return f".hydra/resumed-{stamp}" if resume else ".hydra"


OmegaConf.register_new_resolver("cpidlm_run_dir", hydra_run_dir, replace=True)
OmegaConf.register_new_resolver("cpidlm_output_subdir", hydra_output_subdir, replace=True)


def resumed_config(run_dir: str | Path, overrides: Sequence[str]) -> DictConfig:
    """The config of the run in ``run_dir`` (its ``.hydra/config.yaml``), for ``resume``.

    Raises:
        DataError: no ``last.pt`` or saved config there, or other overrides were given
            (a resumed run continues with exactly its own settings).
    """
    run_dir = Path(run_dir)
    if not (run_dir / "last.pt").exists():
        raise DataError(
            run_dir, "no last.pt here: resume=<a run folder written by train.py> (mid-run state)"
        )
    saved = run_dir / ".hydra" / "config.yaml"
    if not saved.exists():
        raise DataError(saved, "the run's saved config is missing; cannot resume it")
    others = [o for o in overrides if o.lstrip("+~").split("=", 1)[0] != "resume"]
    if others:
        raise DataError(
            "resume",
            f"a resumed run keeps its own config ({saved}); drop the other overrides {others}",
        )
    cfg = OmegaConf.load(saved)
    cfg.resume = str(run_dir)
    return cfg
