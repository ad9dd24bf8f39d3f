"""The data a trained run is evaluated on: its own data with its saved split, or another
dataset chosen on the command line (``data=<data config> data.<key>=<value>``, or the older
``dataset=<name>``).

Used by ``evaluate.py`` and, through :func:`cpidlm.export.command.load_dataset`, by
``export.py`` and ``simulate.py``: it lives here, below the packages of those commands.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from cpidlm.data.datamodule import PreparedData, prepare_data
from cpidlm.data.errors import DataError
from cpidlm.data.splits import load_split
from cpidlm.entrypoints import CONFIG_DIR

log = logging.getLogger("cpidlm")


def chosen_dataset(cfg: DictConfig) -> DictConfig | str | None:
    """The dataset to evaluate on: a composed data config (``data=<name>
    data.<key>=<value>``), a data config name (``dataset=<name>``), or None for the run's
    own data."""
    data = cfg.get("data")
    composed = data if isinstance(data, DictConfig) and "loader" in data else None
    name = cfg.get("dataset")
    if composed is not None and name is not None:
        raise DataError("dataset", f"give data=<name> or dataset={name}, not both")
    return composed if composed is not None else name


def saved_data_cfg(ckpt: dict[str, Any]) -> dict[str, Any]:
    """The data config a run was trained with. Runs saved before ``data.quality`` existed
    read their data under the quality rules of their data config as it is now
    (``configs/data/<name>.yaml``): without them a rule that config relaxes for its files
    (e.g. ids repeated across files) would refuse the very data the run was trained on."""
    data_cfg = dict(ckpt["data_cfg"])
    current = CONFIG_DIR / "data" / f"{data_cfg.get('name')}.yaml"
    if "quality" not in data_cfg and current.exists():
        quality = OmegaConf.load(current).get("quality")
        if quality is not None:
            data_cfg["quality"] = OmegaConf.to_container(quality, resolve=True)
            log.info("run saved without data.quality: the rules of %s apply", current.name)
    return data_cfg


def data_for_eval(cfg: DictConfig, ckpt: dict[str, Any], run_dir: Path) -> tuple[PreparedData, str]:
    """The run's own data with its saved split (no dataset chosen), or another dataset
    (:func:`chosen_dataset`).

    The run's own data is refused when its files changed since training (the data
    fingerprint differs from the checkpoint's) unless ``allow_changed_data`` is true.
    """
    dataset = chosen_dataset(cfg)
    if dataset is None:
        data = prepare_data(saved_data_cfg(ckpt), cache_root=cfg.paths.cache)
        trained_on = ckpt.get("data_fingerprint")
        if trained_on and data.fingerprint != trained_on and not cfg.get("allow_changed_data"):
            raise DataError(
                run_dir,
                f"the training data changed since this run was trained (data fingerprint "
                f"{trained_on} then, {data.fingerprint} now): restore the files, evaluate "
                "on them as another dataset with data=<data config>, or pass "
                "allow_changed_data=true (the tables record both fingerprints)",
            )
        # the saved split, not a re-derived one: the test split is exactly the run's own
        data.splits = load_split(
            run_dir / "split.json", [p for s in data.splits.values() for p in s]
        )
        return data, ckpt["data_cfg"]["name"]
    if isinstance(dataset, DictConfig):  # composed from configs/data/<name>.yaml
        return prepare_data(dataset, cache_root=cfg.paths.cache), str(dataset.get("name"))
    data_file = CONFIG_DIR / "data" / f"{dataset}.yaml"
    if not data_file.exists():
        names = sorted(p.stem for p in (CONFIG_DIR / "data").glob("*.yaml"))
        raise DataError(data_file, f"no such data config; choose one of {names}")
    merged = OmegaConf.merge({"paths": cfg.paths}, {"data": OmegaConf.load(data_file)})
    return prepare_data(merged.data, cache_root=cfg.paths.cache), str(dataset)


def changed_data_note(cfg: DictConfig, ckpt: dict[str, Any], data: PreparedData) -> dict[str, str]:
    """The training data fingerprint, for the provenance, when the run's own data changed
    since training (evaluated anyway with ``allow_changed_data=true``); else nothing."""
    trained_on = ckpt.get("data_fingerprint")
    if chosen_dataset(cfg) is not None or not trained_on or trained_on == data.fingerprint:
        return {}
    return {
        "training data fingerprint": f"{trained_on}: the files changed since training; "
        "evaluated anyway with allow_changed_data=true"
    }
