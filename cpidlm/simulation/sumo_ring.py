"""The ring road of Sugiyama et al. (2008) in SUMO, driven online by a trained run.

Sugiyama, Fukui, Kikuchi, Hasebe, Nakayama, Nishinari, Tadaki and Yukawa, "Traffic jams
without bottlenecks: experimental evidence for the physical mechanism of the formation
of a jam", New Journal of Physics 10 (2008) 033001: 22 cars on a 230 m circuit, asked to
cruise at 30 km/h, formed a stop-and-go wave without any bottleneck, moving against the
traffic at about 20 km/h.

Here the vehicles start at rest, spaced uniformly around the ring with small random
offsets (:attr:`RingSettings.perturbation`), each on its vType's SUMO model until it has
``P`` steps of history, then (for a run) on the trained run online
(:mod:`cpidlm.simulation.sumo_online`). Without a run, SUMO's own models drive: its
default Krauss, or the exported static IDM parameters as vTypes. The recorded
trajectories go to :mod:`cpidlm.simulation.ring_waves` for the wave's speed, amplitude,
period and onset.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cpidlm.data.errors import DataError
from cpidlm.export.sumo.network import RING_EDGES, write_ring_network
from cpidlm.export.sumo.run import problem_lines, read_log, sumo_command
from cpidlm.export.sumo.settings import SumoSettings
from cpidlm.export.sumo.xml_files import float_attribute, write_xml
from cpidlm.simulation.sumo_online import SumoOnline, start_online, write_vtype


@dataclass(frozen=True)
class RingSettings:
    """The ring experiment.

    Attributes:
        vehicles: cars on the ring (22 in the experiment).
        circumference: m (230).
        length: vehicle length, m.
        perturbation: standard deviation of each car's offset from uniform spacing, m.
        initial_speed: m/s at departure (0: from rest).
        speed_limit: the road's, m/s (the cars' desired speed is their model's).
        duration: simulated time, s.
        seed: of the offsets (and of SUMO).
    """

    vehicles: int = 22
    circumference: float = 230.0
    length: float = 4.5
    perturbation: float = 0.5
    initial_speed: float = 0.0
    speed_limit: float = 30.0
    duration: float = 300.0
    seed: int = 0

    def __post_init__(self) -> None:
        spacing = self.circumference / self.vehicles
        if spacing <= self.length + 4 * self.perturbation:
            raise DataError(
                "scenario", f"{self.vehicles} cars of {self.length} m do not fit on a "
                f"{self.circumference} m ring with offsets of {self.perturbation} m",
            )  # fmt: skip


@dataclass
class RingRun:
    """Trajectories of one ring run, cars indexed by their order at departure (car i + 1
    drives ahead of car i; the last car's leader is car 0).

    Attributes:
        label: the model.
        time: s, (T,), the state at each step.
        position: distance along the ring from a fixed origin, unwrapped (it grows by
            the circumference every lap), m, (N, T).
        v: speed, m/s, (N, T).
        gap: net gap to the car ahead, m, (N, T).
        driven: bool (N, T): the run chose the car's speed at that step.
        collisions: SUMO's collision count (vehicles in a collision, summed over steps).
        guarded: car-steps the online collision guard held back (what the run, left
            alone, would have driven within ``min_gap`` of the car ahead).
        settings: the experiment.
        warnings: SUMO's warning lines.
    """

    label: str
    time: np.ndarray
    position: np.ndarray
    v: np.ndarray
    gap: np.ndarray
    driven: np.ndarray
    collisions: int
    guarded: int
    settings: RingSettings
    warnings: list[str]


def departure_positions(settings: RingSettings) -> np.ndarray:
    """Cars' positions along the ring at departure (front bumper), m, (N,), increasing."""
    rng = np.random.default_rng(settings.seed)
    spacing = settings.circumference / settings.vehicles
    offsets = rng.normal(0.0, settings.perturbation, settings.vehicles)
    offsets = np.clip(offsets, -2 * settings.perturbation, 2 * settings.perturbation)
    return spacing * (np.arange(settings.vehicles) + 0.5) + offsets


def write_ring_routes(settings: RingSettings, vtypes: list[str], path: Path) -> Path:
    """The cars of the ring, car i of vType ``vtypes[i]``, on routes that loop for ever."""
    root = ET.Element("routes")
    laps = int(np.ceil(settings.duration * settings.speed_limit / settings.circumference)) + 2
    north, south = RING_EDGES
    ET.SubElement(root, "route", {"id": "from_north", "edges": f"{north} {south}",
                                  "repeat": str(laps)})  # fmt: skip
    ET.SubElement(root, "route", {"id": "from_south", "edges": f"{south} {north}",
                                  "repeat": str(laps)})  # fmt: skip
    half = settings.circumference / 2
    for i, pos in enumerate(departure_positions(settings)):
        on_north = pos < half
        ET.SubElement(root, "vehicle", {
            "id": f"car{i:03d}", "type": vtypes[i], "depart": "0", "departLane": "0",
            "route": "from_north" if on_north else "from_south",
            "departPos": float_attribute(pos if on_north else pos - half),
            "departSpeed": float_attribute(settings.initial_speed),
            "insertionChecks": "none",
        })  # fmt: skip
    write_xml(root, path)
    return path


def ring_vtypes(settings: RingSettings, path: Path, model: str = "IDM") -> Path:
    """A route file with the vType ``ring_<model>`` (:func:`write_vtype`) with the ring's
    car length; SUMO's IDM is the warm-up model of driven cars."""
    return write_vtype(path, f"ring_{model}", model, settings.length, settings.speed_limit)


def run_ring(
    work_dir: str | Path,
    settings: RingSettings,
    model: Any | None = None,
    label: str = "model",
    vtype_file: Path | None = None,
    vtype_ids: list[str] | None = None,
    history: int = 50,
    replan: int = 10,
    speed_mode: int = 0,
    backend: str = "libsumo",
    sumo: SumoSettings | None = None,
) -> RingRun:
    """One ring run.

    Args:
        work_dir: folder for the network, route files and SUMO's log.
        settings: the experiment.
        model: a trained predictor driving every car online; None: SUMO's models drive.
        label: the row of the tables.
        vtype_file, vtype_ids: the cars' vTypes (a file holding them, and one id per car);
            default SUMO's IDM (with a model: its warm-up) or, for ``vtype_ids`` alone,
            types already in the file.
        history, replan: see :class:`~cpidlm.simulation.online.OnlineDriver`.
        speed_mode: of driven cars (:mod:`cpidlm.simulation.sumo_online`).
        backend: ``libsumo`` or ``traci``.
        sumo: SUMO's step (the model's dt) and seed.

    Returns:
        :class:`RingRun`.
    """
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    sumo = sumo or SumoSettings(seed=settings.seed)
    net = write_ring_network(work_dir, settings.circumference, settings.speed_limit)
    if vtype_file is None:
        vtype_file = ring_vtypes(settings, work_dir / "ring_vtypes.rou.xml")
        vtype_ids = ["ring_IDM"] * settings.vehicles
    if vtype_ids is None or len(vtype_ids) != settings.vehicles:
        raise ValueError(f"need one vType id per car ({settings.vehicles})")
    routes = write_ring_routes(settings, vtype_ids, work_dir / "ring.rou.xml")
    log = work_dir / "sumo.log"
    cmd = sumo_command(net, [vtype_file, routes], log, sumo, settings.duration + sumo.step_length)
    cmd += ["--time-to-teleport", "-1"]  # a car stopped in a jam stays in it
    online = start_online(cmd, model, history, replan, speed_mode, backend)
    conn = online.conn
    n_steps = int(round(settings.duration / sumo.step_length))
    try:
        conn.simulationStep()  # departure
        for _ in range(n_steps):
            online.step()
    finally:
        conn.close()
    return _ring_run(online, settings, label, problem_lines(read_log(log)))


def _ring_run(
    online: SumoOnline, settings: RingSettings, label: str, warnings: list[str]
) -> RingRun:
    """The records of a ring run as (N, T) arrays, cars in departure order."""
    ids = [f"car{i:03d}" for i in range(settings.vehicles)]
    index = {vid: i for i, vid in enumerate(ids)}
    n, t = len(ids), len(online.records)
    distance, v, gap = np.full((3, n, t), np.nan)
    driven = np.zeros((n, t), dtype=bool)
    for k, rec in enumerate(online.records):
        rows = np.array([index[vid] for vid in rec.ids])
        distance[rows, k], v[rows, k], gap[rows, k] = rec.distance, rec.v, rec.gap
        driven[rows, k] = rec.controlled
    if np.isnan(distance).any():
        raise DataError("scenario", f"{label}: a car left the ring (SUMO's log: {warnings[:3]})")
    # SUMO's odometer starts at 0 at departure: add the departure position
    position = distance + departure_positions(settings)[:, None]
    return RingRun(
        label=label, time=np.array([rec.time for rec in online.records]), position=position,
        v=v, gap=gap, driven=driven, collisions=online.collisions,
        guarded=online.driver.guarded if online.driver is not None else 0, settings=settings,
        warnings=warnings,
    )  # fmt: skip
