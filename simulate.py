"""Closed-loop platoon simulation: ``python simulate.py [runs={label: run}] [platoon=<id>]``.

The leader follows its recording; each follower starts from its recorded history and is
then driven by each model. Writes a figure and an error table; see
``cpidlm/simulation/command.py``. Configuration: ``configs/simulate.yaml``.
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from cpidlm.simulation.command import simulate_main


@hydra.main(version_base="1.3", config_path="configs", config_name="simulate")
def main(cfg: DictConfig) -> None:
    simulate_main(cfg)


if __name__ == "__main__":
    main()
