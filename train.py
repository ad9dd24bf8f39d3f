"""Train a predictor: ``python train.py [data=...] [model=...] [train.epochs=...]``.

Writes a run folder (config, checkpoint, split, data report, TensorBoard logs); see
``cpidlm/training/runs.py``. Configuration lives in ``configs/``.
"""

from __future__ import annotations

from cpidlm.entrypoints import answer_help


def main() -> float | None:
    # hydra and the package are imported here, not at the top, so that --help is instant
    import hydra

    import cpidlm.training.runs  # noqa: F401  (registers the run-folder resolvers of the config)
    from cpidlm.cli import train_main

    @hydra.main(version_base="1.3", config_path="configs", config_name="config")
    def _main(cfg) -> float | None:
        return train_main(cfg)

    return _main()


if __name__ == "__main__":
    answer_help("config", __doc__)
    main()
