"""Evaluate a trained run: ``python evaluate.py [run=<folder>|latest] [eval.setting=pair|platoon]``.

Prints speed and gap RMSE by horizon (docs/protocol.md) and writes the tables as Markdown and
CSV into the run folder. Configuration: ``configs/evaluate.yaml``.
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from cpidlm.cli import evaluate_main


@hydra.main(version_base="1.3", config_path="configs", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    evaluate_main(cfg)


if __name__ == "__main__":
    main()
