"""Personalised driver models and the energy of their speed profiles (Wilhelem et al. 2017):

    python -m cpidlm.drivers.personal                              # NGSIM I-80 test pairs
    python -m cpidlm.drivers.personal split=all                    # every pair
    python -m cpidlm.drivers.personal data=openacc_human split=all # OpenACC, human drivers
    python -m cpidlm.drivers.personal smoothing.method=none        # the recorded profiles

Each pair's recording is cut in two: the first ``fit_fraction`` identifies the driver's
own models, the rest is what they must reproduce. There every model drives the follower
closed-loop behind the recorded leader from the recorded state at the cut
(:func:`cpidlm.simulation.closed_loop.simulate_closed_loop`), and the road-load energy of
the simulated rest is compared with that of the recorded rest (paper eq. 6):

- ``prarx_personal``: PrARX with input delay identified on the driver's first part, with
  the paper's learning-data decimation (:mod:`cpidlm.drivers.prarx`);
- ``idm_personal``: the IDM calibrated on the driver's first part (closed-loop speed
  RMSE; every driver at once, :mod:`cpidlm.physics.batch_calibration`);
- ``idm_ekf``: the constrained EKF's IDM estimate at the cut, the filter having run online
  over the recorded first part only, held constant (:mod:`cpidlm.drivers.personal_tracked`,
  with the reference ``idm_ekf_online``, which keeps observing the recorded follower);
- ``cpidlm_exported``: the IDM parameters a trained CPIDLM emits (``cpidlm_exported.run``,
  null leaves it out), at each step those of the window ending there;
- ``prarx_pooled``: one PrARX identified on the whole recordings of the training split
  (the same settings), for reference: what personalisation adds.

**Profiles are Kalman-smoothed** (``smoothing.method: kalman``, the RTS smoother of
:mod:`cpidlm.estimation.kalman_smoother` on each vehicle's positions, speed and
acceleration derived consistently) before identification, simulation and energy. Without
regenerative braking the road-load energy sums the positive traction power only, so
measurement noise in the speed adds energy that no driver spent: noise of +-a in the
acceleration adds traction in every rising sample and removes nothing in the falling
ones. The table ``smoothing_effect`` gives the recorded energy before and after
smoothing for every pair, so the size of this choice is visible.

Tables (Markdown + CSV with provenance), per-pair CSVs and figures go to the run folder.
Configuration: ``cpidlm/configs/personal.yaml``.
"""

from __future__ import annotations

import json
import logging
import sys
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from cpidlm.data.datamodule import PreparedData, prepare_data
from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.drivers.hierarchical import ShrinkageChoice
from cpidlm.drivers.pairs import (
    build_prarx,
    cut_index,
    drive,
    prarx_model_config,
    smooth_pair,
    split_pairs,
)
from cpidlm.drivers.personal_models import (
    hierarchical_idm,
    hierarchical_prarx,
    personal_idm,
    personal_prarx,
)
from cpidlm.drivers.personal_tracked import tracked_rows
from cpidlm.energy.metrics import divergent
from cpidlm.energy.ranking import ranking_table
from cpidlm.energy.road_load import VehicleParams, profile_energy, relative_error
from cpidlm.entrypoints import hydra_command, set_threads
from cpidlm.reporting import provenance, to_markdown, write_png, write_tables

log = logging.getLogger(__name__)


def rest_energy(v: np.ndarray, cut: int, dt: float, vehicle: VehicleParams, where: str) -> float:
    """Road-load energy (kJ) of a speed profile from the last recorded sample ``cut - 1``
    on (both profiles share it)."""
    return float(profile_energy(np.asarray(v[cut - 1 :], float), dt, vehicle, where=where)
                 .energy_j) / 1e3  # fmt: skip


def energy_table(
    profiles: Mapping[str, Mapping[str, np.ndarray]],
    cuts: Mapping[str, int],
    dt: float,
    vehicle: VehicleParams,
) -> pd.DataFrame:
    """Energy (kJ) of the rest of every profile, one row per pair, one column per model
    (``recorded`` first)."""
    rows: dict[str, dict[str, float]] = {}
    for name, prof in profiles.items():
        for pid, v in prof.items():
            rows.setdefault(pid, {})[name] = rest_energy(v, cuts[pid], dt, vehicle,
                                                         f"{name} profile of {pid}")  # fmt: skip
    return pd.DataFrame.from_dict(rows, orient="index")[list(profiles)]


def error_rows(
    energy: pd.DataFrame,
    profiles: Mapping[str, Mapping[str, np.ndarray]],
    cuts: Mapping[str, int],
    dt: float,
) -> pd.DataFrame:
    """Per model: relative energy error (%) mean, std (ddof 1), median, mean |.|, the
    speed RMSE (m/s) over the simulated rests and how many of them diverged
    (:func:`cpidlm.energy.metrics.divergent`)."""
    rows = {}
    for name in energy.columns.drop("recorded"):
        sel = energy[name].notna()
        err = relative_error(
            energy.loc[sel, name].to_numpy(), energy.loc[sel, "recorded"].to_numpy()
        )
        sq = np.concatenate([(profiles[name][k][cuts[k]:] - profiles["recorded"][k][cuts[k]:]) ** 2
                             for k in energy.index[sel]])  # fmt: skip
        rows[name] = {
            "n": int(sel.sum()),
            "mean_%": float(err.mean()),
            "std_%": float(err.std(ddof=1)) if len(err) > 1 else float("nan"),
            "median_%": float(np.median(err)),
            "mean_abs_%": float(np.abs(err).mean()),
            "speed_rmse_m/s": float(np.sqrt(sq.mean())),
            "divergent": int(sum(divergent(profiles["recorded"][k], profiles[name][k], cuts[k],
                                           dt) for k in energy.index[sel])),
        }  # fmt: skip
    out = pd.DataFrame.from_dict(rows, orient="index")
    out.index.name = "model"
    return out


def smoothing_effect(
    raw: Sequence[Platoon], used: Sequence[Platoon], cuts: Mapping[str, int], vehicle: VehicleParams
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Recorded energy of the rests before and after smoothing: per pair and summarised."""
    rows = {}
    for r, u in zip(raw, used, strict=True):
        cut = cuts[r.platoon_id]
        e_raw = rest_energy(r.v[1], cut, r.dt, vehicle, f"recorded profile of {r.platoon_id}")
        e_used = rest_energy(u.v[1], cut, u.dt, vehicle, f"smoothed profile of {u.platoon_id}")
        rows[r.platoon_id] = {"recorded_kj": e_raw, "smoothed_kj": e_used,
                              "speed_change_rms_m/s": float(np.sqrt(np.mean(
                                  (r.v[1, cut:] - u.v[1, cut:]) ** 2)))}  # fmt: skip
    per_pair = pd.DataFrame.from_dict(rows, orient="index")
    diff = relative_error(per_pair["smoothed_kj"].to_numpy(), per_pair["recorded_kj"].to_numpy())
    summary = pd.DataFrame(
        {
            "pairs": [len(per_pair)],
            "mean_recorded_kj": [per_pair["recorded_kj"].mean()],
            "mean_smoothed_kj": [per_pair["smoothed_kj"].mean()],
            "change_mean_%": [diff.mean()],
            "change_std_%": [diff.std(ddof=1) if len(diff) > 1 else np.nan],
            "change_min_%": [diff.min()],
            "change_max_%": [diff.max()],
            "speed_change_rms_m/s": [per_pair["speed_change_rms_m/s"].mean()],
        },
        index=["smoothed vs recorded rest"],
    )
    return per_pair, summary


def _figure(out_dir: Path, errors: pd.DataFrame, per_pair: pd.DataFrame, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    names = list(errors.index)
    pos = np.arange(len(names))
    ax.errorbar(pos, errors["mean_%"], yerr=errors["std_%"], fmt="o", capsize=6, color="k",
                label="mean +- std")  # fmt: skip
    jitter = np.random.default_rng(0).uniform(-0.12, 0.12, len(per_pair))
    for i, name in enumerate(names):
        col = per_pair[f"error_%[{name}]"]
        ax.scatter(i + jitter, col, s=10, alpha=0.5)
    ax.axhspan(-3, 3, color="tab:green", alpha=0.1, label="+-3 %")
    ax.axhline(0, color="grey", lw=0.8)
    ax.set_xticks(pos, names, rotation=25, ha="right", fontsize=8)
    ax.set_yscale("symlog", linthresh=50.0)  # linear within +-50 %, a runaway model still shows
    ax.set_ylabel("energy error of the simulated rest (%)")
    ax.set_title("\n".join(textwrap.wrap(title, 80)), fontsize=8)
    ax.legend(fontsize=8)
    return write_png(fig, out_dir / "energy_errors.png")


@dataclass
class PreparedPairs:
    """The leader-follower pairs of the chosen split, cut in two.

    Attributes:
        raw: the recorded pairs; pairs: the same smoothed (``method``), what the models
            identify on and drive, in the same order.
        cuts: platoon id -> first simulated sample.
        method, options: the smoothing (``smoothing.method``, its other keys).
    """

    raw: list[Platoon]
    pairs: list[Platoon]
    cuts: dict[str, int]
    method: str
    options: dict[str, Any]

    def smooth(self, platoons: Sequence[Platoon]) -> list[Platoon]:
        """Every follower of ``platoons`` as a pair, smoothed the same way."""
        return [smooth_pair(p, self.method, **self.options) for p in split_pairs(platoons)]


@dataclass
class ModelProfiles:
    """What every model drove on the pairs' rests.

    Attributes:
        profiles: model (``recorded`` first) -> platoon id -> follower speed (T,), m/s.
        identification: the personal PrARX identification per pair.
        idm_parameters: the personal IDM's parameters per pair.
        tracked_tables: the EKF tracking's tables by file name.
        notes: model -> how it was made (for the provenance).
        choices: the hierarchical models' prior strengths chosen on validation.
    """

    profiles: dict[str, dict[str, np.ndarray]]
    identification: pd.DataFrame
    idm_parameters: pd.DataFrame
    tracked_tables: dict[str, pd.DataFrame]
    notes: dict[str, str]
    choices: list[ShrinkageChoice] = field(default_factory=list)


def chosen_platoons(data: PreparedData, split: str) -> list[Platoon]:
    """The platoons of ``split`` (``all``: of every split).

    Raises:
        DataError: when there are none.
    """
    chosen = (
        [p for s in data.splits.values() for p in s] if split == "all" else data.splits.get(split)
    )
    if not chosen:
        raise DataError(data.name, f"split {split!r} is empty (use train, val, test or all)")
    return chosen


def prepare_pairs(cfg: DictConfig, chosen: Sequence[Platoon]) -> PreparedPairs:
    """Every follower of ``chosen`` as a pair, smoothed (``cfg.smoothing``), and where each
    pair's recording is cut (``cfg.fit_fraction``, at least ``cfg.history`` samples)."""
    sm = OmegaConf.to_container(cfg.smoothing, resolve=True)
    method = sm.pop("method")
    raw = split_pairs(chosen)
    pairs = [smooth_pair(p, method, **sm) for p in raw]
    history = int(cfg.history)
    cuts = {p.platoon_id: cut_index(p.n_steps, float(cfg.fit_fraction), history) for p in pairs}
    return PreparedPairs(raw, pairs, cuts, method, sm)


def pooled_prarx(
    cfg: DictConfig,
    data: PreparedData,
    prepared: PreparedPairs,
    model_cfg: Mapping[str, Any],
) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, str]]:
    """``prarx_pooled`` (one PrARX of the whole training split) and, with
    ``pooled_prarx.prior_samples > 0``, ``prarx_shrunk`` (each driver's own PrARX shrunk
    towards it): ``(profiles by model, notes by model)``."""
    history, horizon = int(cfg.history), int(cfg.horizon)
    pairs, cuts = prepared.pairs, prepared.cuts
    train = prepared.smooth(data.splits["train"])
    model = build_prarx(model_cfg, pairs[0].dt)
    pooled = model.identify(train)
    profiles, notes = {}, {}
    profiles["prarx_pooled"] = {
        p.platoon_id: drive(model, p, cuts[p.platoon_id], history, horizon, "prarx_pooled")
        for p in pairs
    }
    notes["prarx_pooled"] = (
        f"identified on {len(train)} training pairs ({pooled.info['n_samples']} samples)"
    )
    strength = float(cfg.pooled_prarx.prior_samples)
    if strength > 0:
        profiles["prarx_shrunk"], _ = personal_prarx(
            pairs, cuts, model_cfg, history, horizon, pooled, strength, "prarx_shrunk"
        )
        notes["prarx_shrunk"] = (
            f"each driver's first part, shrunk towards prarx_pooled ({strength:g} samples)"
        )
    return profiles, notes, pooled


def hierarchical_profiles(
    cfg: DictConfig,
    data: PreparedData,
    prepared: PreparedPairs,
    idm_fitted: Mapping[str, Any],
    pooled: Any,
) -> tuple[dict[str, dict[str, np.ndarray]], list[ShrinkageChoice]]:
    """``idm_hierarchical`` and ``prarx_hierarchical`` (:mod:`cpidlm.drivers.hierarchical`),
    their prior strengths chosen on the validation split's pairs, cut as the evaluated
    ones: ``(profiles by model, the choices)``."""
    h = cfg.hierarchical
    history, horizon = int(cfg.history), int(cfg.horizon)
    val_pairs = prepared.smooth(data.splits.get("val") or [])
    if not val_pairs:
        raise DataError(data.name, "hierarchical models choose their prior on the validation "
                        "split, which is empty: set hierarchical.enabled=false")  # fmt: skip
    val = (val_pairs, {p.platoon_id: cut_index(p.n_steps, float(cfg.fit_fraction), history)
                       for p in val_pairs})  # fmt: skip
    pairs, cuts = prepared.pairs, prepared.cuts
    log.info("hierarchical IDM: prior strength chosen on %d validation pairs", len(val_pairs))
    idm_prof, idm_choice = hierarchical_idm(
        pairs, cuts, idm_fitted, val, prepared.smooth(data.splits["train"]),
        OmegaConf.to_container(cfg.idm, resolve=True), list(h.idm_grid), history, horizon,
    )  # fmt: skip
    log.info("hierarchical PrARX: prior strength chosen on %d validation pairs", len(val_pairs))
    # the drivers' own fits shrunk by least squares (model h.prarx_model), the prior the
    # pooled model of the training split (identified as prarx.model says)
    net = OmegaConf.to_container(cfg.prarx.net, resolve=True)
    hier_cfg = prarx_model_config({"model": h.prarx_model, "net": net},
                                  key="hierarchical.prarx_model")  # fmt: skip
    prarx_prof, prarx_choice = hierarchical_prarx(
        pairs, cuts, pooled, val, hier_cfg, list(h.prarx_grid), history, horizon
    )
    profiles = {"idm_hierarchical": idm_prof, "prarx_hierarchical": prarx_prof}
    return profiles, [idm_choice, prarx_choice]


def model_profiles(
    cfg: DictConfig,
    data: PreparedData,
    chosen: Sequence[Platoon],
    prepared: PreparedPairs,
    model_cfg: Mapping[str, Any],
) -> ModelProfiles:
    """Every model of the module docstring identified on each pair's first part (or the
    training split) and driving its rest."""
    split = str(cfg.split)
    history, horizon = int(cfg.history), int(cfg.horizon)
    raw, pairs, cuts = prepared.raw, prepared.pairs, prepared.cuts
    names = list(data.splits) if split == "all" else [split]  # first: a wrong run fails at once
    tracked, tracked_tables, notes = tracked_rows(cfg, data, chosen, names, raw, pairs, cuts)
    profiles: dict[str, dict[str, np.ndarray]] = {"recorded": {p.platoon_id: p.v[1] for p in pairs}}
    log.info("personal PrARX on %d pairs", len(pairs))
    profiles["prarx_personal"], ident = personal_prarx(pairs, cuts, model_cfg, history, horizon)
    log.info("personal IDM on %d pairs (batched calibration)", len(pairs))
    profiles["idm_personal"], idm_table, idm_fitted = personal_idm(
        pairs, cuts, OmegaConf.to_container(cfg.idm, resolve=True), history, horizon
    )
    profiles |= tracked
    choices: list[ShrinkageChoice] = []
    if cfg.pooled_prarx.enabled or cfg.hierarchical.enabled:
        pooled_prof, pooled_notes, pooled = pooled_prarx(cfg, data, prepared, model_cfg)
        profiles |= pooled_prof
        notes |= pooled_notes
        if cfg.hierarchical.enabled:
            hier, choices = hierarchical_profiles(cfg, data, prepared, idm_fitted, pooled)
            profiles |= hier
            for c in choices:
                notes[f"{c.model}_hierarchical"] = (
                    f"prior strength {c.chosen:g} samples, chosen on the validation pairs' "
                    f"held-out rests from {list(c.grid)}"
                )
    return ModelProfiles(profiles, ident, idm_table, tracked_tables, notes, choices)


def energy_per_pair(
    energy: pd.DataFrame, errors: pd.DataFrame, prepared: PreparedPairs, dt: float
) -> pd.DataFrame:
    """Per pair: the driver, the fit and rest durations (s), every model's rest energy (kJ)
    and its relative error (%, columns ``error_%[<model>]``)."""
    pairs, cuts = prepared.pairs, prepared.cuts
    per_pair = energy.copy()
    for name in errors.index:
        per_pair[f"error_%[{name}]"] = relative_error(per_pair[name], per_pair["recorded"])
    per_pair.insert(0, "driver", [p.vehicle_ids[1] for p in pairs])
    per_pair.insert(1, "fit_s", [cuts[p.platoon_id] * dt for p in pairs])
    per_pair.insert(2, "rest_s", [(p.n_steps - cuts[p.platoon_id]) * dt for p in pairs])
    return per_pair


def personal_ranking(
    cfg: DictConfig, models: ModelProfiles, prepared: PreparedPairs, vehicle: VehicleParams
) -> pd.DataFrame:
    """How every model ranks the drivers' energy factors on the rests against the recorded
    ranking (:mod:`cpidlm.energy.ranking`; behind their own leaders: the personal models
    are not rebuilt here to drive behind common leaders)."""
    cuts = prepared.cuts
    energy = lambda v, p: rest_energy(v, cuts[p.platoon_id], p.dt, vehicle,  # noqa: E731
                                      f"profile of {p.platoon_id}")  # fmt: skip
    return ranking_table(models.profiles, {}, prepared.pairs, drive=None, energy=energy,
                         n_permutations=int(cfg.ranking.permutations))  # fmt: skip


def write_run_folder(
    out_dir: Path,
    per_pair: pd.DataFrame,
    smooth_pp: pd.DataFrame,
    models: ModelProfiles,
    tables: dict[str, pd.DataFrame],
    prov: str,
) -> Path:
    """The per-pair CSVs and the tables (CSV + ``tables.md`` with ``prov``); returns the
    path of ``tables.md``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    per_pair.to_csv(out_dir / "energy_per_pair.csv")
    smooth_pp.to_csv(out_dir / "smoothing_per_pair.csv")
    models.identification.to_csv(out_dir / "prarx_identification.csv")
    models.idm_parameters.to_csv(out_dir / "idm_parameters.csv")
    for name, table in models.tracked_tables.items():
        table.to_csv(out_dir / f"{name}.csv")
    return write_tables(out_dir, "Energy of personalised driver models", tables, prov)


def personal_main(cfg: DictConfig, out_dir: Path) -> dict[str, Any]:
    """Run the comparison of the module docstring; returns the headline figures."""
    set_threads(cfg)
    data = prepare_data(cfg.data, cache_root=cfg.paths.cache)
    split = str(cfg.split)
    chosen = chosen_platoons(data, split)
    prepared = prepare_pairs(cfg, chosen)
    pairs, cuts = prepared.pairs, prepared.cuts
    vehicle = VehicleParams(**OmegaConf.to_container(cfg.vehicle, resolve=True))
    model_cfg = prarx_model_config(OmegaConf.to_container(cfg.prarx, resolve=True))
    dt = pairs[0].dt
    models = model_profiles(cfg, data, chosen, prepared, model_cfg)

    energy = energy_table(models.profiles, cuts, dt, vehicle)
    errors = error_rows(energy, models.profiles, cuts, dt)
    per_pair = energy_per_pair(energy, errors, prepared, dt)
    smooth_pp, smooth_summary = smoothing_effect(prepared.raw, pairs, cuts, vehicle)
    tables = {"energy_relative_error": errors, "smoothing_effect": smooth_summary}
    if models.choices:
        tables["hierarchical_prior_choice"] = pd.concat(
            [c.table() for c in models.choices], ignore_index=True
        ).set_index("model")
    if cfg.ranking.enabled:
        tables["energy_ranking"] = personal_ranking(cfg, models, prepared, vehicle)
    method = prepared.method
    head = (f"{data.name}, {split} split, {len(pairs)} pairs: first {cfg.fit_fraction:.0%} of "
            f"each recording identifies, the rest is simulated; smoothing {method}")  # fmt: skip
    ident = models.identification
    prov = provenance(
        OmegaConf.to_yaml(cfg),
        data.fingerprint,
        {
            "data": head,
            "energy": "road load over samples cut-1..T-1; 100 (E_sim - E_rec) / E_rec, std ddof 1",
            "vehicle": json.dumps(vehicle.to_dict()),
            "prarx identified": f"{int(ident['identified'].sum())} of {len(ident)} pairs",
            **{f"model {k}": v for k, v in models.notes.items()},
        },
    )
    # the provenance (git revision) first: the files written below may be tracked ones
    md = write_run_folder(out_dir, per_pair, smooth_pp, models, tables, prov)
    fig = _figure(out_dir, errors, per_pair, head)
    print(f"\n{head}\n")
    for name, t in tables.items():
        print(f"{name}\n{to_markdown(t)}\n")
    print(f"tables written to {md}; figure {fig.name}")
    summary = {"data": head, "energy_relative_error": errors.to_dict(orient="index"),
               "smoothing_effect": smooth_summary.to_dict(orient="records")[0]}  # fmt: skip
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    return summary


def main(argv: list[str] | None = None) -> int:
    """Hydra entry point; a :class:`DataError` is printed as one line (exit status 2)."""
    return hydra_command("personal", personal_main, argv, pass_output_dir=True)


if __name__ == "__main__":
    sys.exit(main())
