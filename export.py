"""Export learned driver parameters: ``python export.py run=<folder>|latest [export.source=...]``.

Writes the parameter sequences (CSV, parquet), per-driver summaries, JSON and a SUMO route
file; see ``cpidlm/export/command.py``. Configuration: ``configs/export.yaml``.
"""

from __future__ import annotations

from cpidlm.entrypoints import answer_help


def main() -> None:
    # hydra and the package are imported here, not at the top, so that --help is instant
    import hydra

    from cpidlm.export.command import export_main

    @hydra.main(version_base="1.3", config_path="configs", config_name="export")
    def _main(cfg) -> None:
        export_main(cfg)

    _main()


if __name__ == "__main__":
    answer_help("export", __doc__)
    main()
