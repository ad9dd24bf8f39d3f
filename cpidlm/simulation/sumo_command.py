"""What ``python -m cpidlm.simulation.sumo_online`` does (``cpidlm/configs/sumo_online.yaml``):
trained runs driving SUMO vehicles online, in the scenario of ``scenario=``.

- ``scenario=recorded``: every run drives the followers of its data's test platoons (up
  to ``scenario.max_platoons``) behind the recorded leader in SUMO
  (:mod:`cpidlm.simulation.sumo_recorded`); the table gives SUMO's speed and position RMSE
  against the project's closed loop of the same platoons, in mm/s and mm.
- ``scenario=highway``: a 3-lane highway with an on-ramp
  (:mod:`cpidlm.simulation.sumo_highway`), SUMO changing lanes and every run following
  cars online, with ``idm_calibrated`` and ``krauss`` beside them; the table gives
  throughput, mean speed, lane changes, collisions and real-time factor, and the
  speed-density points of every car-step against those of the runs' recorded data (the
  microscopic fundamental diagram, binned medians and a figure).
- ``scenario=ring``: the ring road of Sugiyama et al. (2008)
  (:mod:`cpidlm.simulation.sumo_ring`) for every run and the references (``idm_calibrated``:
  the IDM calibrated on the runs' training split, driven online; ``exported``: the static
  IDM vTypes of ``python export.py`` for each run in ``exported``, driven by SUMO;
  ``krauss``: SUMO's default model), once per ``scenario.seeds``; the table gives each
  model's wave measures (:mod:`cpidlm.simulation.ring_waves`), collisions and real-time
  factor, mean +- std over runs and seeds, with a time-space diagram.

Outputs go to ``out_dir`` (default ``<runs folder>/sumo_online/<scenario>``): ``tables.md``
and CSV files with provenance, and the figures.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from cpidlm.data.errors import DataError
from cpidlm.entrypoints import hydra_command, set_threads
from cpidlm.evaluation.run_selection import LoadedRun, load_runs, resolve_runs, runs_folder
from cpidlm.reporting import Table, provenance_markdown, provenance_record, write_tables
from cpidlm.simulation.ring_waves import wave_summary
from cpidlm.simulation.stability_command import calibrated_idm, group_by_data, load_group
from cpidlm.simulation.sumo_recorded import drive_recorded
from cpidlm.simulation.sumo_ring import RingRun, RingSettings, ring_vtypes, run_ring

log = logging.getLogger("cpidlm")

SCENARIOS = ("recorded", "ring", "highway")
RING_REFERENCES = ("idm_calibrated", "exported", "krauss")


def default_out_dir(cfg: DictConfig, runs: list[LoadedRun]) -> Path:
    """``out_dir``, else ``<runs folder>/sumo_online/<scenario kind>``."""
    if cfg.out_dir:
        return Path(cfg.out_dir)
    return runs_folder(cfg, runs) / "sumo_online" / str(cfg.scenario.kind)


def _group_view(cfg: DictConfig, split: str) -> DictConfig:
    return OmegaConf.create(
        {"paths": OmegaConf.to_container(cfg.paths), "split": split, "warmup": None}
    )


def recorded_study(cfg: DictConfig, runs: list[LoadedRun], out_dir: Path) -> dict[str, Any]:
    """Every run on its test platoons behind the recorded leader: SUMO against the closed loop."""
    sc = cfg.scenario
    rows = []
    for group_runs in group_by_data(runs):
        group = load_group(_group_view(cfg, str(sc.split)), group_runs)
        platoons = group.platoons[: sc.max_platoons] if sc.max_platoons else group.platoons
        for r in group_runs:
            history = int(r.ckpt.get("history", group.history))
            for p in platoons:
                started = time.perf_counter()
                res = drive_recorded(
                    r.model, p, out_dir / "work" / f"{r.name}-{r.seed}-{p.platoon_id}",
                    warmup=max(int(sc.warmup or history), history), history=history,
                    replan=int(cfg.replan), backend=str(cfg.backend),
                )  # fmt: skip
                rows.append({
                    "data": group.name, "model": r.name, "run": str(r.path), "seed": r.seed,
                    "platoon": p.platoon_id, "vehicles": p.n_vehicles,
                    # mm/s and mm: the differences are float32 rounding where the guard rests
                    "speed_rmse_mm_s": 1e3 * res.speed_rmse,
                    "position_rmse_mm": 1e3 * res.position_rmse,
                    "collisions": res.collisions, "guard_acted": res.guarded,
                    "online_guard_acted": res.online_guarded,
                    "seconds": time.perf_counter() - started,
                })  # fmt: skip
                log.info("%s seed %s, platoon %s: SUMO vs closed loop %.3f mm/s", r.name,
                         r.seed, p.platoon_id, 1e3 * res.speed_rmse)  # fmt: skip
    table = pd.DataFrame(rows)
    summary = table.groupby("model").agg(
        runs=("run", "nunique"), platoons=("platoon", "nunique"),
        speed_rmse_max_mm_s=("speed_rmse_mm_s", "max"),
        speed_rmse_mean_mm_s=("speed_rmse_mm_s", "mean"),
        position_rmse_max_mm=("position_rmse_mm", "max"),
        collisions=("collisions", "sum"), guard_acted=("guard_acted", "sum"),
        online_guard_acted=("online_guard_acted", "sum"),
    )  # fmt: skip
    return {"summary": summary, "rows": table, "figures": []}


def ring_models(cfg: DictConfig, runs: list[LoadedRun], out_dir: Path) -> list[dict[str, Any]]:
    """What drives the ring: each run online, and the references of ``cfg.references``."""
    names = [str(n) for n in (cfg.references or [])]
    unknown = sorted(set(names) - set(RING_REFERENCES))
    if unknown:
        raise DataError("references", f"unknown {unknown}; choose from {list(RING_REFERENCES)}")
    models = [
        {"label": r.name, "seed": r.seed, "model": r.model, "run": str(r.path),
         "history": int(r.ckpt.get("history", 50))}
        for r in runs
    ]  # fmt: skip
    if "idm_calibrated" in names and not any(r.name == "idm" for r in runs):
        group = load_group(_group_view(cfg, "train"), group_by_data(runs)[0])
        idm = calibrated_idm(group, out_dir / "idm_calibrated")
        models.append({"label": "idm_calibrated", "seed": None, "model": idm, "run": "-",
                       "history": group.history})  # fmt: skip
    if "exported" in names:
        for i, source in enumerate(cfg.exported or []):
            models.append({"label": "exported static IDM", "seed": i, "exported": str(source),
                           "run": str(source)})  # fmt: skip
    if "krauss" in names:
        models.append({"label": "sumo_krauss", "seed": None, "krauss": True, "run": "-"})
    return models


def exported_vtypes(source: str, n_cars: int, seed: int) -> tuple[Path, list[str]]:
    """The drivers' vTypes of an export (its ``drivers.rou.xml``, or a run folder holding
    one export) and ``n_cars`` of them drawn without replacement where there are enough."""
    from cpidlm.export.sumo.route_file import DRIVER_DISTRIBUTION, read_route_file

    path = Path(source)
    if path.is_dir():
        found = sorted(path.glob("drivers.rou.xml")) or sorted(
            path.glob("export/*/drivers.rou.xml")
        )
        if not found:
            raise DataError(
                path, "no drivers.rou.xml here: write it with `python export.py run=...`"
            )
        path = found[0]
    _, dists = read_route_file(path)
    drivers = dists[DRIVER_DISTRIBUTION]
    rng = np.random.default_rng(seed)
    ids = rng.choice(drivers, size=n_cars, replace=len(drivers) < n_cars)
    return path, [str(v) for v in ids]


def ring_study(cfg: DictConfig, runs: list[LoadedRun], out_dir: Path) -> dict[str, Any]:
    """Every model of :func:`ring_models` on the ring, once per scenario seed."""
    from cpidlm.simulation.figures import ring_figure

    sc = cfg.scenario
    rows, shown = [], {}
    for spec in ring_models(cfg, runs, out_dir):
        for seed in sc.seeds:
            settings = RingSettings(
                vehicles=int(sc.vehicles), circumference=float(sc.circumference),
                length=float(sc.length), perturbation=float(sc.perturbation),
                initial_speed=float(sc.initial_speed), speed_limit=float(sc.speed_limit),
                duration=float(sc.duration), seed=int(seed),
            )  # fmt: skip
            work = out_dir / "work" / f"{spec['label'].replace(' ', '_')}-{spec['seed']}-{seed}"
            started = time.perf_counter()
            run = _ring_run(cfg, spec, settings, work)
            seconds = time.perf_counter() - started
            waves = wave_summary(run.time, run.position, run.v, run.gap, settings.circumference,
                                 threshold=float(sc.threshold))  # fmt: skip
            rows.append({
                "model": spec["label"], "run": spec["run"], "model_seed": spec["seed"],
                "ring_seed": int(seed), **waves.as_row(), "collisions": run.collisions,
                "guarded": run.guarded,
                "driven_share": float(run.driven.mean()),
                "real_time_factor": settings.duration / seconds,
            })  # fmt: skip
            log.info("ring, %s (seed %s), ring seed %s: wave %.1f km/h, speed std %.2f m/s, "
                     "%d collisions, guard held %d car-steps, %.1f s", spec["label"],
                     spec["seed"], seed, waves.wave_speed, waves.speed_std, run.collisions,
                     run.guarded, seconds)  # fmt: skip
            shown.setdefault(spec["label"], run)
    table = pd.DataFrame(rows)
    figure = out_dir / "ring_time_space.png"
    ring_figure(list(shown.values()), figure)
    return {"summary": ring_summary(table), "rows": table, "figures": [figure]}


def _ring_run(cfg: DictConfig, spec: dict[str, Any], settings: RingSettings, work: Path) -> RingRun:
    if "model" in spec:
        return run_ring(
            work, settings, model=spec["model"], label=spec["label"], history=spec["history"],
            replan=int(cfg.replan), speed_mode=int(cfg.speed_mode), backend=str(cfg.backend),
        )  # fmt: skip
    if spec.get("krauss"):
        work.mkdir(parents=True, exist_ok=True)
        vtypes = ring_vtypes(settings, work / "krauss.rou.xml", model="Krauss")
        ids = ["ring_Krauss"] * settings.vehicles
    else:
        vtypes, ids = exported_vtypes(spec["exported"], settings.vehicles, settings.seed)
    return run_ring(work, settings, label=spec["label"], vtype_file=vtypes, vtype_ids=ids,
                    backend=str(cfg.backend))  # fmt: skip


def ring_summary(rows: pd.DataFrame) -> Table:
    """Mean and std per model over its runs and ring seeds."""
    cols = ["onset_s", "wave_speed_kmh", "speed_std_ms", "speed_range_ms", "period_s",
            "mean_speed_ms", "stopped_share", "min_gap_m", "real_time_factor"]  # fmt: skip
    grouped = rows.groupby("model", sort=False)
    mean = grouped[cols].mean()
    mean.insert(0, "ring runs", grouped.size())
    mean["collisions"] = grouped["collisions"].sum()
    mean["guarded"] = grouped["guarded"].sum()
    mean["waves"] = grouped["wave_speed_kmh"].apply(lambda s: f"{s.notna().sum()}/{len(s)}")
    std = grouped[cols].std().reindex(columns=mean.columns)
    return Table(mean=mean, std=std)


DENSITY_BINS = np.arange(0.0, 170.0, 10.0)
"""veh/km per lane: the bins of the fundamental diagram's medians."""


def recorded_points(cfg: DictConfig, runs: list[LoadedRun]) -> tuple[np.ndarray, np.ndarray, str]:
    """Speed-density points of every follower sample of the runs' data (all splits):
    density ``1000 / (gap + leader length)`` veh/km, speed m/s; and the data's name."""
    group = load_group(_group_view(cfg, "train"), group_by_data(runs)[0])
    density, speed = [], []
    for platoons in group.data.splits.values():
        for p in platoons:
            density.append((1000.0 / (p.gap + p.length[:-1, None])).ravel())
            speed.append(p.v[1:].ravel())
    return np.concatenate(density), np.concatenate(speed), group.name


def highway_study(cfg: DictConfig, runs: list[LoadedRun], out_dir: Path) -> dict[str, Any]:
    """Every model of :func:`ring_models` (exported rows excluded) on the on-ramp highway."""
    from cpidlm.simulation.figures import fundamental_diagram_figure
    from cpidlm.simulation.sumo_highway import HighwaySettings, run_highway, speed_by_density

    sc = cfg.scenario
    rows, curves, points = [], {}, {}
    rec_k, rec_v, data_name = recorded_points(cfg, runs)
    curves[f"recorded ({data_name})"] = speed_by_density(rec_k, rec_v, DENSITY_BINS)
    points[f"recorded ({data_name})"] = (rec_k, rec_v)
    for spec in ring_models(cfg, runs, out_dir):
        if "exported" in spec:
            continue
        for seed in sc.seeds:
            settings = HighwaySettings(
                main_flow=float(sc.main_flow), ramp_flow=float(sc.ramp_flow),
                speed_limit=float(sc.speed_limit), duration=float(sc.duration),
                warmup=float(sc.warmup), seed=int(seed),
            )  # fmt: skip
            work = out_dir / "work" / f"{spec['label'].replace(' ', '_')}-{spec['seed']}-{seed}"
            started = time.perf_counter()
            if "model" in spec:
                run = run_highway(
                    work, settings, spec["model"], spec["label"], history=spec["history"],
                    replan=int(cfg.replan), speed_mode=int(cfg.speed_mode),
                    backend=str(cfg.backend),
                )  # fmt: skip
            else:
                run = run_highway(work, settings, None, spec["label"], vtype_model="Krauss",
                                  backend=str(cfg.backend))  # fmt: skip
            seconds = time.perf_counter() - started
            rows.append({
                "model": spec["label"], "run": spec["run"], "model_seed": spec["seed"],
                "traffic_seed": int(seed), "throughput_veh_h": run.throughput,
                "mean_speed_ms": run.mean_speed, "lane_changes": run.lane_changes,
                "collisions": run.collisions, "guarded": run.guarded,
                "driven_share": run.driven_share, "real_time_factor": settings.duration / seconds,
            })  # fmt: skip
            log.info("highway, %s (seed %s), traffic seed %s: %.0f veh/h, mean speed %.1f m/s, "
                     "%d collisions, %.1f s", spec["label"], spec["seed"], seed, run.throughput,
                     run.mean_speed, run.collisions, seconds)  # fmt: skip
            if spec["label"] not in curves:
                curves[spec["label"]] = speed_by_density(run.density, run.speed, DENSITY_BINS)
                points[spec["label"]] = (run.density, run.speed)
    table = pd.DataFrame(rows)
    grouped = table.groupby("model", sort=False)
    cols = ["throughput_veh_h", "mean_speed_ms", "lane_changes", "guarded", "driven_share",
            "real_time_factor"]  # fmt: skip
    mean = grouped[cols].mean()
    mean.insert(0, "runs", grouped.size())
    mean["collisions"] = grouped["collisions"].sum()
    std = grouped[cols].std().reindex(columns=mean.columns)
    labels = [f"{lo:g}-{hi:g}" for lo, hi in zip(DENSITY_BINS[:-1], DENSITY_BINS[1:], strict=True)]
    fd = pd.DataFrame(curves, index=labels).T
    fd.index.name = "median speed (m/s) by density (veh/km per lane)"
    figure = out_dir / "highway_fundamental_diagram.png"
    fundamental_diagram_figure(points, curves, DENSITY_BINS, figure)
    return {"summary": Table(mean=mean, std=std), "rows": table, "extra": {"highway_fd": fd},
            "figures": [figure]}  # fmt: skip


def run_sumo_online(cfg: DictConfig) -> dict[str, Any]:
    """``python -m cpidlm.simulation.sumo_online``: see the module docstring."""
    set_threads(cfg)
    kind = str(cfg.scenario.kind)
    if kind not in SCENARIOS:
        raise DataError("scenario.kind", f"must be one of {SCENARIOS}, got {kind!r}")
    if int(cfg.replan) < 1:
        raise DataError("replan", f"must be at least 1 step, got {cfg.replan}")
    runs = load_runs(resolve_runs(cfg))
    out_dir = default_out_dir(cfg, runs)
    study = {"recorded": recorded_study, "ring": ring_study, "highway": highway_study}[kind]
    result = study(cfg, runs, out_dir)
    title = f"online driving in SUMO, scenario {kind}"
    fingerprints = ", ".join(sorted({str(r.ckpt.get("data_fingerprint")) for r in runs}))
    record = provenance_record(
        OmegaConf.to_yaml(cfg), fingerprints,
        {"runs": [str(r.path) for r in runs], "replan": int(cfg.replan),
         "speed mode": int(cfg.speed_mode), "backend": str(cfg.backend)},
    )  # fmt: skip
    tables = {kind: result["summary"], **result.get("extra", {}),
              f"{kind}_rows": Table(mean=result["rows"], markdown=False)}  # fmt: skip
    md = write_tables(out_dir, title, tables, provenance_markdown(record), record)
    summary = result["summary"]
    frame = summary.mean if isinstance(summary, Table) else summary
    print(f"\n{title}\n\n{frame.to_string(float_format='%.4g')}\n\ntables {md}")
    return {"out_dir": str(out_dir), **result}


def sumo_online_command(argv: list[str] | None = None) -> int:
    """Hydra entry point; a :class:`DataError` is printed as one line (exit status 2)."""
    return hydra_command("sumo_online", run_sumo_online, argv)
