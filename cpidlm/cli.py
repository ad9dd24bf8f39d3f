"""What ``train.py`` and ``evaluate.py`` do, kept out of the thin entry points."""

from __future__ import annotations

import functools
import json
import logging
import sys
from pathlib import Path
from typing import Any

import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from cpidlm.data.datamodule import PreparedData, prepare_data
from cpidlm.data.errors import DataError
from cpidlm.data.splits import load_split, save_split
from cpidlm.evaluation.evaluate import evaluate_predictor
from cpidlm.evaluation.tables import (
    horizon_table,
    position_table,
    provenance,
    to_markdown,
    write_tables,
)
from cpidlm.models.reference import ConstantAcceleration, ConstantSpeed
from cpidlm.training.runs import build_model, find_run, load_run
from cpidlm.training.trainer import TrainConfig, fit, save_checkpoint

log = logging.getLogger("cpidlm")
CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"


def user_errors(func):
    """Print a :class:`DataError` as one line and exit with status 2, no traceback."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except DataError as err:
            print(f"error: {err}", file=sys.stderr)
            sys.exit(2)

    return wrapper


def _set_threads(cfg: DictConfig) -> None:
    threads = int(cfg.get("threads", 0) or 0)
    if threads > 0:
        torch.set_num_threads(threads)


def _container(cfg: Any) -> Any:
    return OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else cfg


@user_errors
def train_main(cfg: DictConfig) -> float | None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    _set_threads(cfg)
    torch.manual_seed(int(cfg.seed))
    data = prepare_data(cfg.data, cache_root=cfg.paths.cache)
    train_cfg = TrainConfig(**_container(cfg.train))
    save_split(data.splits, run_dir / "split.json")
    (run_dir / "data_report.txt").write_text("\n".join(data.report) + "\n")
    counts = data.counts(train_cfg.future, train_cfg.train_stride, train_cfg.eval_stride)
    log.info("data %s (fingerprint %s): %s", data.name, data.fingerprint, json.dumps(counts))
    dt = data.splits["train"][0].dt
    model_cfg = _container(cfg.model)
    model = build_model(model_cfg, dt, data.normalizer)
    extra = {
        "model_cfg": model_cfg,
        "dt": dt,
        "history": data.history,
        "normalizer": data.normalizer.to_dict() if data.normalizer else None,
        "data_cfg": _container(cfg.data),
        "data_fingerprint": data.fingerprint,
        "counts": counts,
    }
    model.setup(data, run_dir)
    if not model.needs_training:
        tuned = model.tune(data)
        save_checkpoint(
            run_dir / "checkpoint.pt", {"model_state": model.state_dict(), "tuned": tuned, **extra}
        )
        log.info(
            "%s needs no gradient training; checkpoint written to %s", model_cfg["name"], run_dir
        )
        return None
    result = fit(model, data, train_cfg, run_dir, seed=int(cfg.seed), checkpoint_extra=extra)
    # tune on validation from the best weights, and keep what it chose with them
    ckpt = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    model.load_state_dict(ckpt["model_state"])
    tuned = model.tune(data)
    if tuned:
        ckpt.update(model_state=model.state_dict(), tuned=tuned)
        save_checkpoint(run_dir / "checkpoint.pt", ckpt)
        log.info("tuned on validation: %s", tuned)
    best = result["history"][result["best_epoch"]]
    log.info(
        "trained %s in %.1f s (%d epochs, %.0f windows/s); best val speed RMSE %.3f m/s, "
        "gap RMSE %.3f m at h=%d; run folder %s",
        model_cfg["name"],
        result["wall_time_s"],
        result["epochs_run"],
        result["train_windows_per_s"],
        best["val_speed_rmse"],
        best["val_gap_rmse"],
        train_cfg.future,
        run_dir,
    )
    return best["val_speed_rmse"]


def _data_for_eval(
    cfg: DictConfig, ckpt: dict[str, Any], run_dir: Path
) -> tuple[PreparedData, str]:
    if cfg.data is None:
        data = prepare_data(ckpt["data_cfg"], cache_root=cfg.paths.cache)
        # the saved split, not a re-derived one: the test split is exactly the run's own
        data.splits = load_split(
            run_dir / "split.json", [p for s in data.splits.values() for p in s]
        )
        return data, ckpt["data_cfg"]["name"]
    data_file = CONFIG_DIR / "data" / f"{cfg.data}.yaml"
    if not data_file.exists():
        names = sorted(p.stem for p in (CONFIG_DIR / "data").glob("*.yaml"))
        raise DataError(data_file, f"no such data config; choose one of {names}")
    merged = OmegaConf.merge({"paths": cfg.paths}, {"data": OmegaConf.load(data_file)})
    return prepare_data(merged.data, cache_root=cfg.paths.cache), str(cfg.data)


@user_errors
def evaluate_main(cfg: DictConfig) -> dict[str, Any]:
    _set_threads(cfg)
    run_dir = find_run(cfg.run, cfg.paths.runs)
    model, ckpt = load_run(run_dir)
    data, data_name = _data_for_eval(cfg, ckpt, run_dir)
    ev = cfg.eval
    horizons = [int(h) for h in ev.horizons]
    windows = data.windows(ev.split, max(horizons), int(ev.stride), kind=ev.setting)
    models = {ckpt["model_cfg"]["name"]: model}
    if ev.reference_rows:
        models["constant_speed"] = ConstantSpeed(dt=ckpt["dt"])
        models["constant_acceleration"] = ConstantAcceleration(dt=ckpt["dt"])
    results = {
        name: evaluate_predictor(m, windows, batch_size=int(ev.batch_size))
        for name, m in models.items()
    }
    tables = {}
    for metric in ("speed_rmse", "gap_rmse", "speed_final", "gap_final", "speed_mape", "gap_mape"):
        tables[metric] = horizon_table(results, metric, horizons)
    main_name = next(iter(models))
    for metric in ("speed_rmse", "gap_rmse"):
        tables[f"{metric}_by_position"] = position_table(results[main_name], metric, max(horizons))
    out_dir = Path(ev.out_dir) if ev.out_dir else run_dir / "eval" / f"{ev.setting}-{ev.split}"
    title = f"{ev.setting} setting, {ev.split} split of {data_name}: {len(windows)} windows"
    prov = provenance(
        OmegaConf.to_yaml(cfg),
        data.fingerprint,
        {
            "run": str(run_dir),
            "protocol": "PROTOCOL.md",
            "setting": ev.setting,
            "windows": f"{len(windows)} (stride {ev.stride}, P = {data.history})",
        },
    )
    md = write_tables(out_dir, title, tables, prov)
    print(f"\n{title}\n")
    for metric, unit in (("speed_rmse", "m/s"), ("gap_rmse", "m")):
        print(f"{metric} ({unit}, pooled over steps 1..h)\n{to_markdown(tables[metric])}\n")
    print(f"tables written to {md}")
    return {name: acc.summary(horizons) for name, acc in results.items()}
