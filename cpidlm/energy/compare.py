"""Energy of recorded versus simulated speed profiles (Wilhelem et al. 2017, sec. V-VII).

    python -m cpidlm.energy.compare                          # NGSIM I-80 pairs, test split
    python -m cpidlm.energy.compare models.cpidlm.run=outputs/runs/<cpidlm run>
    python -m cpidlm.energy.compare vehicle.regenerative_braking=true sumo.enabled=false

Every driver model drives each test follower behind its recorded leader for the whole
recording after ``warmup`` recorded steps, through the one closed-loop simulation path
(:func:`cpidlm.simulation.closed_loop.simulate_closed_loop`). The energy of the simulated
profile is compared with the energy of the recorded profile over the same samples
(``warmup - 1 .. T - 1``), with the road-load model (:mod:`cpidlm.energy.road_load`) and
SUMO's emission models (:mod:`cpidlm.energy.sumo_cycle`):

    relative error = 100 (E_simulated - E_recorded) / E_recorded     (paper eq. 6)

reported as mean and standard deviation over the test pairs, per model. Models are
trained runs (``kind: run``), or identified here on the training split (``kind:
identify``, e.g. PrARX from ``cpidlm/configs/model/prarx.yaml``); ``personal_prarx`` adds PrARX
identified on each test driver's own recording and simulated on it (in-sample, as the
paper evaluates its personalised models). The driver comparison (paper Fig. 15, Tables
VI-VII) identifies PrARX on the training drivers of two threshold categories (soft and
aggressive) and lets both follow the same recorded test leaders.

Tables (Markdown + CSV with provenance), per-profile CSVs and figures go to the run folder
``outputs/energy/<time>_<data>/``. Configuration: ``cpidlm/configs/energy.yaml``.
"""

from __future__ import annotations

import json
import logging
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from omegaconf import DictConfig, OmegaConf

from cpidlm.config_dir import group_config, plain
from cpidlm.data.datamodule import PreparedData, prepare_data
from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.energy.driver_comparison import driver_comparison_tables
from cpidlm.energy.in_sample import paper_protocol, paper_protocol_table, whole_recording_prarx
from cpidlm.energy.metrics import divergent, energies, error_summary
from cpidlm.energy.ranking import ranking_table
from cpidlm.energy.road_load import VehicleParams, profile_energy
from cpidlm.energy.sumo_cycle import emissions_binary
from cpidlm.entrypoints import CONFIG_DIR, hydra_command, set_threads
from cpidlm.models.base import Predictor
from cpidlm.reporting import provenance, to_markdown, write_png, write_tables

log = logging.getLogger(__name__)


def find_model_run(runs_root: str | Path, model_name: str, data_name: str) -> Path | None:
    """The newest run folder under ``runs_root`` (or one level deeper, multirun) whose
    resolved config has ``model.name == model_name`` and ``data.name == data_name``."""
    root = Path(runs_root)
    found = []
    for cfg_file in [*root.glob("*/.hydra/config.yaml"), *root.glob("*/*/.hydra/config.yaml")]:
        run = cfg_file.parent.parent
        if not (run / "checkpoint.pt").exists():
            continue
        try:
            cfg = OmegaConf.load(cfg_file)
            names = (str(cfg.model.name), str(cfg.data.name))
        except Exception:  # noqa: BLE001 (a foreign or broken config is not our run)
            continue
        if names == (model_name, data_name):
            found.append(run)
    return max(found, key=lambda p: (p / "checkpoint.pt").stat().st_mtime) if found else None


def load_predictor(
    name: str,
    spec: Mapping[str, Any],
    data: PreparedData,
    dt: float,
    runs_root: str,
    work_dir: Path,
) -> tuple[Predictor | None, str]:
    """A model from its spec; returns ``(predictor or None, note)``.

    ``{kind: run, run: <folder> | auto | null}``: a trained run (``auto``: the newest run
    of model ``name`` on this data under ``paths.runs``; null: skipped). ``{kind: identify,
    model: <cpidlm/configs/model name>}``: built and set up on the training split here.
    """
    from cpidlm.training.runs import build_model, load_run

    kind = spec.get("kind", "run")
    if kind == "run":
        run = spec.get("run")
        if run == "auto":
            run = find_model_run(runs_root, spec.get("model", name), data.name)
            if run is None:
                return None, f"no {name} run on {data.name} under {runs_root}"
        if run is None:
            return None, "no run folder given (models.<name>.run)"
        model, ckpt = load_run(Path(run))
        trained_on = ckpt.get("data_cfg", {}).get("name")
        if trained_on != data.name:
            raise DataError(run, f"the run was trained on {trained_on!r}, not on {data.name!r}")
        return model, f"run {run}"
    if kind == "identify":
        cfg_file = CONFIG_DIR / "model" / f"{spec.get('model', name)}.yaml"
        if not cfg_file.exists():
            raise DataError(cfg_file, "no such model config")
        model_cfg = group_config("model", cfg_file.stem)
        model = build_model(model_cfg, dt, data.normalizer)
        if model.needs_training:
            raise DataError(cfg_file, "kind=identify is for models without gradient training")
        model.setup(data, work_dir / name)
        model.tune(data)
        model.eval()
        return model, f"identified on the training split ({cfg_file.name})"
    raise DataError(f"models.{name}.kind", f"must be 'run' or 'identify', got {kind!r}")


def _pairs(platoons: Sequence[Platoon]) -> list[Platoon]:
    return [p.pair(i) if p.n_vehicles > 2 else p for p in platoons for i in range(1, p.n_vehicles)]


def simulate(
    model: Predictor, pairs: Sequence[Platoon], warmup: int, history: int, horizon: int, label: str
) -> dict[str, np.ndarray]:
    """Simulated follower speed (T,) of every pair, by platoon id."""
    from cpidlm.simulation.closed_loop import simulate_closed_loop

    out = {}
    with torch.inference_mode():
        for p in pairs:
            res = simulate_closed_loop(
                model, p, warmup=warmup, history=history, horizon=horizon, label=label
            )
            out[p.platoon_id] = res.simulated_v[1]
    return out


def _speed_rmse(rec: Mapping[str, np.ndarray], sim: Mapping[str, np.ndarray], start: int) -> float:
    err = np.concatenate([sim[k][start:] - rec[k][start:] for k in sim])
    return float(np.sqrt(np.mean(err**2)))


def _figures(
    out_dir: Path,
    pair: Platoon,
    profiles: Mapping[str, Mapping[str, np.ndarray]],
    comparison: Mapping[str, Mapping[str, np.ndarray]] | None,
    comp_pair: Platoon | None,
) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    fig, ax = plt.subplots(figsize=(8, 4))
    t = pair.time - pair.t0
    ax.plot(t, pair.v[0], color="k", lw=1.2, label="recorded leader")
    for name, prof in profiles.items():
        if pair.platoon_id in prof:
            style = {"lw": 1.6, "color": "tab:blue"} if name == "recorded" else {"lw": 1.0}
            ax.plot(t, prof[pair.platoon_id], label=name, **style)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("speed (m/s)")
    ax.set_title(f"Follower {pair.vehicle_ids[1].split(':')[-1]} behind its recorded leader")
    ax.legend(fontsize=8)
    paths.append(write_png(fig, out_dir / "speed_profiles.png"))
    if comparison and comp_pair is not None:
        fig, ax = plt.subplots(figsize=(8, 4))
        t = comp_pair.time - comp_pair.t0
        ax.plot(t, comp_pair.v[0], color="k", lw=1.2, label="recorded leader")
        for name, prof in comparison.items():
            ax.plot(t, prof[comp_pair.platoon_id], lw=1.0, label=f"{name} PrARX")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("speed (m/s)")
        ax.set_title("Soft and aggressive driver models behind the same leader")
        ax.legend(fontsize=8)
        paths.append(write_png(fig, out_dir / "driver_comparison.png"))
    return paths


@dataclass(frozen=True)
class CompareSettings:
    """How the profiles are simulated and their energy computed.

    Attributes:
        dt: step, s.
        warmup: recorded steps before a model drives; history, horizon: the models'
            input and prediction lengths, steps.
        vehicle: the road-load model's vehicle.
        sumo_classes: SUMO emission classes to cross-check with (none when SUMO is off).
        lhv: fuel lower heating value, J/kg (SUMO's fuel classes).
    """

    dt: float
    warmup: int
    history: int
    horizon: int
    vehicle: VehicleParams
    sumo_classes: list[str]
    lhv: float

    @property
    def start(self) -> int:
        """First sample of the energy: the last recorded one, which both profiles share."""
        return self.warmup - 1

    @classmethod
    def from_config(cls, cfg: DictConfig, dt: float) -> CompareSettings:
        """From the ``energy`` config."""
        return cls(
            dt=dt,
            warmup=int(cfg.warmup),
            history=int(cfg.history),
            horizon=int(cfg.horizon),
            vehicle=VehicleParams(**plain(cfg.vehicle)),
            sumo_classes=list(cfg.sumo.emission_classes) if cfg.sumo.enabled else [],
            lhv=float(cfg.sumo.fuel_lhv_j_per_kg),
        )


def simulated_profiles(
    cfg: DictConfig,
    data: PreparedData,
    pairs: Sequence[Platoon],
    s: CompareSettings,
    out_dir: Path,
) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, str], dict[str, dict[str, Predictor]]]:
    """The recorded follower speeds and those of every model of ``cfg.models`` (and
    ``personal_prarx``, and the leader baseline) behind the recorded leaders: ``(model ->
    platoon id -> speed (T,), m/s, model -> where it came from, personal model -> platoon
    id -> that driver's model)``; a model without a run is skipped (its note says why)."""
    profiles: dict[str, dict[str, np.ndarray]] = {"recorded": {p.platoon_id: p.v[1] for p in pairs}}
    notes: dict[str, str] = {}
    for name, spec in plain(cfg.models).items():
        model, note = load_predictor(name, spec, data, s.dt, cfg.paths.runs, out_dir / "models")
        notes[name] = note
        if model is None:
            log.warning("model %s skipped: %s", name, note)
            continue
        profiles[name] = simulate(model, pairs, s.warmup, s.history, s.horizon, name)
    personal_models: dict[str, dict[str, Predictor]] = {}
    if cfg.personal_prarx.enabled:
        pp = cfg.personal_prarx
        drive = lambda model, p: simulate(model, [p], s.warmup, s.history, s.horizon,  # noqa: E731
                                          "prarx_personal")[p.platoon_id]  # fmt: skip
        personal = whole_recording_prarx(
            pairs, pp.model, drive, float(pp.min_speed), int(pp.min_segment)
        )
        skipped = personal.notes
        if personal.profiles:
            profiles["prarx_personal"] = personal.profiles
            personal_models["prarx_personal"] = personal.models
        else:
            log.warning("prarx_personal skipped: no driver could be identified")
        on = (f"own recording at {float(pp.min_speed):g} m/s or faster" if pp.min_speed > 0
              else "own whole recording")  # fmt: skip
        notes["prarx_personal"] = (
            f"{pp.model} identified on each {cfg.split} driver's {on}, driven over all of it "
            "(in sample)"
            + (f"; {len(skipped)} not identified: {'; '.join(skipped)}" if skipped else "")
        )
    if cfg.baseline_leader:
        profiles["leader"] = {p.platoon_id: p.v[0] for p in pairs}
        notes["leader"] = "baseline: the leader's own recorded profile as the follower's"
    return profiles, notes, personal_models


def relative_error_rows(
    table_e: Mapping[str, pd.DataFrame],
    profiles: Mapping[str, Mapping[str, np.ndarray]],
    notes: Mapping[str, str],
    s: CompareSettings,
) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, float]]]:
    """Per simulated model, the relative energy error (%) against the recorded profiles:
    ``(road-load rows by model, SUMO rows by "<model> [<class>]")``."""
    rec = table_e["recorded"]
    rows, rows_sumo = {}, {}
    for name, tab in table_e.items():
        if name == "recorded":
            continue
        recorded = profiles["recorded"]
        n_divergent = sum(
            divergent(recorded[k], v, s.warmup, s.dt) for k, v in profiles[name].items()
        )
        rows[name] = {
            **error_summary(rec, tab, "energy_kj"),
            "per_km_mean_%": error_summary(rec, tab, "kwh_per_100km")["mean_%"],
            "per_km_std_%": error_summary(rec, tab, "kwh_per_100km")["std_%"],
            "speed_rmse_m/s": _speed_rmse(profiles["recorded"], profiles[name], s.warmup),
            "divergent": n_divergent,
            "source": notes[name],
        }
        for cls in s.sumo_classes:
            summary = error_summary(rec, tab, f"sumo_kj[{cls}]")
            keys = ("n", "mean_%", "std_%", "median_%", "mean_abs_%")
            rows_sumo[f"{name} [{cls}]"] = {**{k: summary[k] for k in keys},
                                             "divergent": n_divergent}  # fmt: skip
    return rows, rows_sumo


def paper_protocol_rows(
    cfg: DictConfig, pairs: Sequence[Platoon], s: CompareSettings, out_dir: Path
) -> tuple[pd.DataFrame, str]:
    """The PrARX paper's protocol (:func:`cpidlm.energy.in_sample.paper_protocol`): its
    summary rows and a note; the per-driver table goes to ``paper_protocol_per_driver.csv``."""
    pp = cfg.paper_protocol
    sp = paper_protocol(
        pairs, pp.model,
        lambda model, seg: simulate(model, [seg], s.warmup, s.history, s.horizon,
                                    "paper protocol")[seg.platoon_id],
        float(pp.min_speed), int(pp.min_segment),
    )  # fmt: skip
    rows, per_driver = paper_protocol_table(
        sp, pp.model,
        lambda prof, label: energies(prof, s.dt, s.start, s.vehicle, s.sumo_classes, s.lhv, label),
        s.dt, s.start,
    )  # fmt: skip
    per_driver.to_csv(out_dir / "paper_protocol_per_driver.csv")
    left_out = f"; {len(sp.notes)} left out: {'; '.join(sp.notes)}" if sp.notes else ""
    note = (f"{pp.model} identified on each {cfg.split} driver's stretches at "
            f"{float(pp.min_speed):g} m/s or faster (at least {int(pp.min_segment)} samples; "
            f"{len(sp.simulated)} stretches of {len(set(sp.driver.values()))} drivers) and driven "
            f"over them, each from its first {s.warmup} recorded samples (in sample){left_out}")
    return rows, note


def road_load_vs_sumo(all_profiles: pd.DataFrame, sumo_classes: Sequence[str]) -> pd.DataFrame:
    """SUMO's energy over the road-load model's, recorded and simulated profiles apart:
    the ratio's mean, std (ddof 1), min and max, and the Spearman rank correlation."""
    cross = {}
    for cls in sumo_classes:
        for subset, sel in (
            ("recorded", all_profiles["model"] == "recorded"),
            ("simulated", all_profiles["model"] != "recorded"),
        ):
            part = all_profiles[sel]
            ratio = part[f"sumo_kj[{cls}]"] / part["energy_kj"]
            cross[f"{cls}, {subset} profiles"] = {
                "profiles": int(len(ratio)),
                "mean_ratio_sumo/road_load": float(ratio.mean()),
                "std_ratio": float(ratio.std(ddof=1)),
                "min_ratio": float(ratio.min()),
                "max_ratio": float(ratio.max()),
                # ranks: one runaway simulated profile would dominate a Pearson r
                "spearman_r": float(
                    part[f"sumo_kj[{cls}]"].corr(part["energy_kj"], method="spearman")
                ),
            }
    return pd.DataFrame.from_dict(cross, orient="index")


def _print_summary(
    head: str, tables: Mapping[str, pd.DataFrame], md: Path, figs: list[Path]
) -> None:
    print(f"\n{head}\n")
    for name, t in tables.items():
        if name != "driver_comparison_models":
            shown = t.drop(columns=["source"], errors="ignore")
            print(f"{name}\n{to_markdown(shown)}\n")
    print(f"tables written to {md}; figures: {', '.join(p.name for p in figs)}")


def compare_main(cfg: DictConfig, out_dir: Path) -> dict[str, Any]:
    """Run the comparison of the module docstring; returns the headline figures."""
    set_threads(cfg)
    data = prepare_data(cfg.data, cache_root=cfg.paths.cache)
    if not data.splits.get(cfg.split):
        raise DataError(data.name, f"split {cfg.split!r} is empty")
    pairs = _pairs(data.splits[cfg.split])
    s = CompareSettings.from_config(cfg, pairs[0].dt)
    if s.sumo_classes:
        emissions_binary()  # a clear error now rather than after the simulations
    out_dir.mkdir(parents=True, exist_ok=True)
    profiles, notes, personal_models = simulated_profiles(cfg, data, pairs, s, out_dir)

    table_e = {
        name: energies(prof, s.dt, s.start, s.vehicle, s.sumo_classes, s.lhv, name)
        for name, prof in profiles.items()
    }
    rows, rows_sumo = relative_error_rows(table_e, profiles, notes, s)
    err_table = pd.DataFrame.from_dict(rows, orient="index")
    err_table.index.name = "model"
    all_profiles = pd.concat(
        [tab.assign(model=name) for name, tab in table_e.items()]
    ).reset_index()
    all_profiles.to_csv(out_dir / "profile_energies.csv", index=False)
    tables: dict[str, pd.DataFrame] = {"energy_relative_error_road_load": err_table}
    if s.sumo_classes:
        tables["energy_relative_error_sumo"] = pd.DataFrame.from_dict(rows_sumo, orient="index")
        tables["road_load_vs_sumo"] = road_load_vs_sumo(all_profiles, s.sumo_classes)

    if cfg.paper_protocol.enabled:
        pp_rows, notes["paper_protocol"] = paper_protocol_rows(cfg, pairs, s, out_dir)
        tables["paper_protocol"] = pp_rows
    if cfg.ranking.enabled:
        tables["energy_ranking"] = ranking_table(
            profiles, personal_models, pairs,
            lambda model, p: simulate(model, [p], s.warmup, s.history, s.horizon,
                                      "common leader")[p.platoon_id],
            lambda v, p: float(profile_energy(np.asarray(v[s.start:], float), s.dt, s.vehicle,
                                              where=f"profile of {p.platoon_id}").energy_j),
            int(cfg.ranking.permutations),
        )  # fmt: skip

    comparison = None
    if cfg.driver_comparison.enabled:
        comparison, comp_tables, notes["driver_comparison"] = driver_comparison_tables(
            cfg, data, pairs,
            lambda model, ps, label: simulate(model, ps, s.warmup, s.history, s.horizon, label),
            lambda prof, label: energies(prof, s.dt, s.start, s.vehicle, [], s.lhv, label)[
                "energy_kj"],
        )  # fmt: skip
        tables |= comp_tables

    prov = provenance(
        OmegaConf.to_yaml(cfg),
        data.fingerprint,
        {
            "data": f"{data.name}, {cfg.split} split, {len(pairs)} pairs",
            "simulation": f"simulate_closed_loop, warmup {s.warmup} steps, history {s.history}, "
            f"horizon {s.horizon}; energy over samples {s.start}..T-1",
            "vehicle": json.dumps(s.vehicle.to_dict()),
            "relative error": "100 (E_sim - E_rec) / E_rec; std with ddof = 1",
            **{f"model {k}": v for k, v in notes.items()},
        },
    )
    md = write_tables(
        out_dir, f"Energy of recorded and simulated profiles, {data.name}", tables, prov
    )
    comp_pair = pairs[0] if comparison else None
    figs = _figures(out_dir, pairs[0], profiles, comparison, comp_pair)
    head = (
        f"Energy of recorded and simulated profiles ({data.name}, {cfg.split}, {len(pairs)} pairs)"
    )
    _print_summary(head, tables, md, figs)
    summary = {
        "relative_error_road_load": {
            k: {m: r[m] for m in ("n", "mean_%", "std_%")} for k, r in rows.items()
        },
        "notes": notes,
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    return summary


def main(argv: list[str] | None = None) -> int:
    """Hydra entry point; a :class:`DataError` is printed as one line (exit status 2)."""
    return hydra_command("energy", compare_main, argv, pass_output_dir=True)


if __name__ == "__main__":
    sys.exit(main())
