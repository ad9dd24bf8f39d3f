"""Export learned driver parameters: ``python export.py run=<folder>|latest [export.source=...]``.

Writes the parameter sequences (CSV, parquet), per-driver summaries, JSON and a SUMO route
file; see ``cpidlm/export/command.py``. Configuration: ``configs/export.yaml``.
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from cpidlm.export.command import export_main


@hydra.main(version_base="1.3", config_path="configs", config_name="export")
def main(cfg: DictConfig) -> None:
    export_main(cfg)


if __name__ == "__main__":
    main()
