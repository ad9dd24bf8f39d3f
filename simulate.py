"""Closed-loop platoon simulation: ``python simulate.py [runs={label: run}] [platoon=<id>]``.

The leader follows its recording; each follower starts from its recorded history and is
then driven by each model. Writes a figure and an error table; see
``cpidlm/simulation/command.py``. Configuration: ``configs/simulate.yaml``.
"""

from __future__ import annotations

from cpidlm.entrypoints import answer_help


def main() -> None:
    # hydra and the package are imported here, not at the top, so that --help is instant
    import hydra

    from cpidlm.simulation.command import simulate_main

    @hydra.main(version_base="1.3", config_path="configs", config_name="simulate")
    def _main(cfg) -> None:
        simulate_main(cfg)

    _main()


if __name__ == "__main__":
    answer_help("simulate", __doc__)
    main()
