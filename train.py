"""Train a predictor: ``python train.py [data=...] [model=...] [train.epochs=...]``.

Writes a run folder (config, checkpoint, split, data report, TensorBoard logs); see
``cpidlm/training/runs.py``. Configuration lives in ``configs/``.
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from cpidlm.cli import train_main


@hydra.main(version_base="1.3", config_path="configs", config_name="config")
def main(cfg: DictConfig) -> float | None:
    return train_main(cfg)


if __name__ == "__main__":
    main()
