"""``python -m cpidlm.calibrate``: calibrate the IDM on one split of a data config and save
a JSON parameter file (the library is :mod:`cpidlm.physics.calibration`; this command
reads the data through the application config, which physics does not)::

    python -m cpidlm.calibrate split=train out=outputs/calibration/idm.json
    python -m cpidlm.calibrate data=ngsim_i80_pairs split=all per_driver=true \\
        out=outputs/calibration/idm_per_driver.json          # batched over drivers

Config ``cpidlm/configs/calibrate.yaml``; ``python -m cpidlm.physics.calibration`` runs the
same command.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.entrypoints import hydra_command, os_error_line

if TYPE_CHECKING:
    from omegaconf import DictConfig

SPLITS = ("train", "val", "test", "all")
SEARCHES = ("batched", "sequential")


def load_split(
    data_cfg: DictConfig, split: str, cache_root: str | None
) -> tuple[list[Platoon], str]:
    """Platoons of one split of a data config, split exactly as ``train.py`` splits it
    (same reader settings, seed and weighting), and a line naming them."""
    from cpidlm.data.datamodule import prepare_data

    if split not in SPLITS:
        raise DataError("split", f"must be one of {', '.join(SPLITS)}, got {split!r}")
    data = prepare_data(data_cfg, cache_root=cache_root)
    for line in data.report:
        print(f"reader: {line}")
    if split == "all":
        chosen = [p for part in data.splits.values() for p in part]
    else:
        chosen = list(data.splits[split])
    if not chosen:
        raise DataError(data.name, f"split {split!r} has no platoons")
    return chosen, f"{data.name} ({split} split, {len(chosen)} platoons, data {data.fingerprint})"


def load_named_split(
    data_name: str, split: str, overrides: Sequence[str] = ()
) -> tuple[list[Platoon], str]:
    """:func:`load_split` of the data config ``data_name`` (``cpidlm/configs/data/``), with
    the paths and ``overrides`` of this command's config (for scripts and benchmarks)."""
    from hydra import compose, initialize_config_dir

    from cpidlm.config_dir import CONFIG_DIR

    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(config_name="calibrate", overrides=[f"data={data_name}", *overrides])
    return load_split(cfg.data, split, cfg.paths.cache)


def check_out_file(out: Path) -> None:
    """``out`` names a file the command can write: not a folder, in a folder it can make
    and write (:func:`cpidlm.output_folders.check_output_folder`).

    Raises:
        DataError: naming ``out`` and what to do.
    """
    from cpidlm.output_folders import check_output_folder

    if out.is_dir():
        raise DataError("out", f"{out} is a folder: give a file name, e.g. {out / 'idm.json'}")
    check_output_folder(out.parent, "out", "set out= to a file in a writable folder")


def check_search_options(cfg: DictConfig) -> None:
    """No option the chosen search would ignore: the batched per-driver search is a Sobol
    design refined by Levenberg-Marquardt and has no DIRECT or SLSQP caps."""
    if cfg.search not in SEARCHES:
        raise DataError("search", f"must be one of {', '.join(SEARCHES)}, got {cfg.search!r}")
    ignored = [k for k in ("direct_maxfun", "slsqp_maxiter") if cfg.get(k) is not None]
    if cfg.per_driver and cfg.search == "batched" and ignored:
        raise DataError(
            " and ".join(ignored),
            "the DIRECT + SLSQP settings, which the batched per-driver search does not use "
            "(it is a Sobol design refined by Levenberg-Marquardt); add search=sequential, "
            "or drop them",
        )


def calibrate_task(cfg: DictConfig) -> Any:
    """Calibrate as ``cfg`` says, write the parameter file, print a summary; returns the
    result (one :class:`~cpidlm.physics.calibration_problem.CalibrationResult` or a
    per-driver mapping)."""
    from cpidlm.physics.calibration import (
        calibrate_idm,
        calibrate_per_driver,
        save_parameter_file,
    )
    from cpidlm.physics.calibration_data import prepare_calibration_data
    from cpidlm.physics.idm import PARAM_NAMES, PARAM_UNITS

    check_search_options(cfg)
    out = Path(str(cfg.out))
    check_out_file(out)  # before the calibration, which can take many minutes
    platoons, source = load_split(cfg.data, str(cfg.split), cfg.paths.cache)
    data = prepare_calibration_data(
        platoons, mode=cfg.mode, window=cfg.window, max_units=cfg.max_units, source=source
    )
    kwargs = {
        "objective": cfg.objective,
        "direct_maxfun": 1500 if cfg.direct_maxfun is None else int(cfg.direct_maxfun),
        "slsqp_maxiter": 200 if cfg.slsqp_maxiter is None else int(cfg.slsqp_maxiter),
    }
    if cfg.per_driver and cfg.search == "batched":
        from cpidlm.physics.batch_calibration import calibrate_drivers_batched

        results: Any = calibrate_drivers_batched(data, objective=cfg.objective)
        summary = f"{len(results)} drivers calibrated (batched search)"
    elif cfg.per_driver:
        results = calibrate_per_driver(data, **kwargs)
        summary = f"{len(results)} drivers calibrated"
    else:
        results = calibrate_idm(data, progress=True, **kwargs)
        summary = (
            ", ".join(f"{n}={results.params[n]:.3f} {PARAM_UNITS[n]}" for n in PARAM_NAMES)
            + f"; speed RMSE {results.rmse_speed:.3f} m/s, gap RMSE {results.rmse_gap:.3f} m"
            + f" ({results.n_evaluations} simulations, {results.elapsed_s:.1f} s)"
        )
    print(summary)
    try:
        path = save_parameter_file(results, out)
    except OSError as err:  # e.g. the disk filled up during the calibration
        raise DataError("out", os_error_line(err)) from err
    print(f"wrote {path}")
    return results


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m cpidlm.calibrate key=value ...``: see the module docstring."""
    return hydra_command("calibrate", calibrate_task, None if argv is None else list(argv))


if __name__ == "__main__":
    sys.exit(main())
