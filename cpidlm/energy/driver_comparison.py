"""The soft and aggressive drivers behind the same leaders (Wilhelem et al. 2017, Fig. 15,
Tables VI-VII): PrARX identified on the training drivers of two threshold categories
(:mod:`cpidlm.drivers.categories`), both driving behind every recorded leader of the
evaluated split, and how far apart their energies are.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from cpidlm.config_dir import group_config
from cpidlm.data.datamodule import PreparedData
from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.energy.road_load import relative_error

DriveAll = Callable[[object, Sequence[Platoon], str], dict[str, np.ndarray]]
"""A model driving every pair's follower behind its recorded leader: platoon id -> speed."""


def driver_comparison(
    cfg: DictConfig,
    data: PreparedData,
    pairs: Sequence[Platoon],
    drive: DriveAll,
) -> tuple[dict[str, dict[str, np.ndarray]] | None, pd.DataFrame | None, str]:
    """PrARX of the training drivers of two categories, both behind every test leader
    (``drive(model, pairs, label)``: the follower speed of every pair by platoon id)."""
    from cpidlm.drivers.categories import CategoryThresholds, categorize_drivers
    from cpidlm.training.runs import build_model

    dc = cfg.driver_comparison
    all_platoons = [p for s in data.splits.values() for p in s]
    train_drivers = [p.vehicle_ids[i] for p in data.splits["train"] for i in range(1, p.n_vehicles)]
    cats, _ = categorize_drivers(
        all_platoons, CategoryThresholds.from_config(cfg.categories), drivers=train_drivers
    )
    model_cfg = group_config("model", dc.model)
    out, rows = {}, {}
    for cat in (dc.soft, dc.aggressive):
        members = set(cats.index[cats["category"] == cat])
        train = [p for p in data.splits["train"] if p.vehicle_ids[1] in members]
        if not train:
            return None, None, f"no training driver is {cat!r}: comparison skipped"
        model = build_model(model_cfg, pairs[0].dt, None)
        try:
            ident = model.identify(train)
        except DataError as err:
            return None, None, f"PrARX of the {cat} drivers not identified: {err.problem}"
        rows[cat] = {
            "training_drivers": len(train),
            **{k: ident.info[k] for k in ("n_samples", "one_step_rmse")},
        }
        out[cat] = drive(model, pairs, cat)
    note = (
        f"PrARX ({dc.model}) of the {dc.soft} and {dc.aggressive} training drivers, both behind "
        f"each of the {len(pairs)} recorded {cfg.split} leaders"
    )
    return out, pd.DataFrame.from_dict(rows, orient="index"), note


def driver_comparison_tables(
    cfg: DictConfig,
    data: PreparedData,
    pairs: Sequence[Platoon],
    drive: DriveAll,
    energy_kj: Callable[[Mapping[str, np.ndarray], str], pd.Series],
) -> tuple[dict[str, dict[str, np.ndarray]] | None, dict[str, pd.DataFrame], str]:
    """The soft and aggressive drivers' PrARX behind the same leaders
    (:func:`driver_comparison`) and how far apart their energies are: ``(profiles by
    category or None, tables by name, note)``; no tables when the comparison is skipped."""
    dc = cfg.driver_comparison
    comparison, comp_table, comp_note = driver_comparison(
        cfg, data, pairs, drive
    )
    if comparison is None:
        return None, {}, comp_note
    soft, aggr = dc.soft, dc.aggressive
    e_s, e_a = energy_kj(comparison[soft], soft), energy_kj(comparison[aggr], aggr)
    d_as, d_sa = relative_error(e_a, e_s), relative_error(e_s, e_a)
    comp_rows = pd.DataFrame(
        {
            f"reference {aggr}": [np.nan, f"{d_sa.mean():.1f} +- {d_sa.std(ddof=1):.1f}"],
            f"reference {soft}": [f"{d_as.mean():.1f} +- {d_as.std(ddof=1):.1f}", np.nan],
        },
        index=[f"evaluated {aggr}", f"evaluated {soft}"],
    )
    tables = {"driver_comparison_%": comp_rows, "driver_comparison_models": comp_table}
    return comparison, tables, comp_note
