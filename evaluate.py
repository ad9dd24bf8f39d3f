"""Evaluate a trained run: ``python evaluate.py [run=<folder>|latest] [eval.setting=pair|platoon]``.

Prints speed and gap RMSE by horizon (docs/protocol.md) and writes the tables as Markdown and
CSV into the run folder. Configuration: ``configs/evaluate.yaml``.
"""

from __future__ import annotations

from cpidlm.entrypoints import answer_help


def main() -> None:
    # hydra and the package are imported here, not at the top, so that --help is instant
    import hydra

    from cpidlm.cli import evaluate_main

    @hydra.main(version_base="1.3", config_path="configs", config_name="evaluate")
    def _main(cfg) -> None:
        return evaluate_main(cfg)

    return _main()


if __name__ == "__main__":
    answer_help("evaluate", __doc__)
    main()
