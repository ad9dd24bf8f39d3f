"""A multi-lane highway with an on-ramp in SUMO: SUMO changes lanes, the run follows cars.

The road: ``up`` (3 lanes) and the one-lane ``ramp`` join into ``merge`` (4 lanes, the
rightmost the ramp's acceleration lane, which ends), then ``down`` (3 lanes). Cars enter
the main road and the ramp as random flows (:class:`HighwaySettings`); every car drives on
SUMO's IDM until it has ``P`` steps of history behind a leader, then on the trained run
online (:mod:`cpidlm.simulation.sumo_online`), while SUMO's lane-change model (LC2013)
decides its lane changes. The measures: throughput at the end of the road, and the
speed-density points of every car-step (density ``1 / (gap + leader length)`` per lane,
the microscopic fundamental diagram), for comparison with the same points of a recording.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cpidlm.export.sumo.network import run_netconvert
from cpidlm.export.sumo.run import problem_lines, read_log, sumo_command
from cpidlm.export.sumo.settings import SumoSettings
from cpidlm.export.sumo.xml_files import float_attribute, write_xml
from cpidlm.simulation.sumo_online import SumoOnline, start_online, write_vtype


@dataclass(frozen=True)
class HighwaySettings:
    """The on-ramp scenario.

    Attributes:
        upstream, merge, downstream, ramp: edge lengths, m.
        main_flow, ramp_flow: demand, vehicles per hour (the main road's over its 3 lanes).
        speed_limit: of the main road, m/s (the ramp's is 2/3 of it).
        length: car length, m.
        duration: simulated time, s; ``warmup`` s of it are left out of the measures.
        seed: of the random flows (and of SUMO).
    """

    upstream: float = 800.0
    merge: float = 250.0
    downstream: float = 700.0
    ramp: float = 250.0
    main_flow: float = 4800.0
    ramp_flow: float = 900.0
    speed_limit: float = 25.0
    length: float = 4.5
    duration: float = 420.0
    warmup: float = 120.0
    seed: int = 0


@dataclass
class HighwayRun:
    """What one highway run measured.

    Attributes:
        label: the model.
        density: veh/km per lane of every measured car-step with a leader, (K,).
        speed: m/s of the same car-steps, (K,).
        throughput: cars per hour that left the road after the warm-up.
        mean_speed: m/s over the measured car-steps.
        lane_changes: lane changes counted after the warm-up.
        collisions, guarded: SUMO's collision count; car-steps the online guard held back.
        driven_share: of the measured car-steps, the share the run drove.
        settings: the scenario.
        warnings: SUMO's warning lines.
    """

    label: str
    density: np.ndarray
    speed: np.ndarray
    throughput: float
    mean_speed: float
    lane_changes: int
    collisions: int
    guarded: int
    driven_share: float
    settings: HighwaySettings
    warnings: list[str]


def write_highway_network(folder: Path, settings: HighwaySettings) -> Path:
    """The network of the module docstring through ``netconvert``; returns the ``.net.xml``."""
    folder.mkdir(parents=True, exist_ok=True)
    s = settings
    a, b, c = s.upstream, s.upstream + s.merge, s.upstream + s.merge + s.downstream
    nodes = {"west": (0.0, 0.0), "merge_start": (a, 0.0), "merge_end": (b, 0.0),
             "east": (c, 0.0), "ramp_start": (a - s.ramp * 0.97, -s.ramp * 0.25)}  # fmt: skip
    edges = [("up", "west", "merge_start", 3, s.speed_limit),
             ("ramp", "ramp_start", "merge_start", 1, s.speed_limit * 2 / 3),
             ("merge", "merge_start", "merge_end", 4, s.speed_limit),
             ("down", "merge_end", "east", 3, s.speed_limit)]  # fmt: skip
    connections = [("up", i, "merge", i + 1) for i in range(3)] + [("ramp", 0, "merge", 0)]
    connections += [("merge", i + 1, "down", i) for i in range(3)]  # lane 0 ends
    root = ET.Element("nodes")
    for nid, (x, y) in nodes.items():
        ET.SubElement(root, "node", {"id": nid, "x": float_attribute(x), "y": float_attribute(y)})
    write_xml(root, folder / "highway.nod.xml")
    root = ET.Element("edges")
    for eid, src, dst, lanes, speed in edges:
        ET.SubElement(root, "edge", {"id": eid, "from": src, "to": dst, "numLanes": str(lanes),
                                     "speed": float_attribute(speed)})  # fmt: skip
    write_xml(root, folder / "highway.edg.xml")
    root = ET.Element("connections")
    for src, sl, dst, dl in connections:
        ET.SubElement(root, "connection", {"from": src, "to": dst, "fromLane": str(sl),
                                           "toLane": str(dl)})  # fmt: skip
    write_xml(root, folder / "highway.con.xml")
    inputs = []
    for kind, suffix in (("node", "nod"), ("edge", "edg"), ("connection", "con")):
        inputs += [f"--{kind}-files", str(folder / f"highway.{suffix}.xml")]
    return run_netconvert(folder / "highway.net.xml", inputs, internal_links=False)


def write_highway_routes(settings: HighwaySettings, vtype: str, path: Path) -> Path:
    """The two random flows of cars of ``vtype`` (defined in another file)."""
    root = ET.Element("routes")
    ET.SubElement(root, "route", {"id": "main", "edges": "up merge down"})
    ET.SubElement(root, "route", {"id": "onramp", "edges": "ramp merge down"})
    for fid, route, flow, lane in (("main", "main", settings.main_flow, "random"),
                                   ("ramp", "onramp", settings.ramp_flow, "0")):  # fmt: skip
        ET.SubElement(root, "flow", {
            "id": fid, "type": vtype, "route": route, "begin": "0",
            "end": float_attribute(settings.duration), "period": f"exp({flow / 3600.0:.6f})",
            "departLane": lane, "departSpeed": "desired", "departPos": "base",
        })  # fmt: skip
    write_xml(root, path)
    return path


def highway_vtypes(settings: HighwaySettings, path: Path, model: str = "IDM") -> Path:
    """The cars' vType ``highway_<model>`` (:func:`write_vtype`), LC2013 lane changes."""
    return write_vtype(path, f"highway_{model}", model, settings.length, settings.speed_limit,
                       laneChangeModel="LC2013")  # fmt: skip


def run_highway(
    work_dir: str | Path,
    settings: HighwaySettings,
    model: Any | None = None,
    label: str = "model",
    vtype_model: str = "IDM",
    history: int = 50,
    replan: int = 10,
    speed_mode: int = 0,
    backend: str = "libsumo",
) -> HighwayRun:
    """One highway run: the trained ``model`` following cars online (None: SUMO's
    ``vtype_model`` drives alone)."""
    work_dir = Path(work_dir)
    net = write_highway_network(work_dir, settings)
    vtypes = highway_vtypes(settings, work_dir / "highway_vtypes.rou.xml", vtype_model)
    routes = write_highway_routes(settings, f"highway_{vtype_model}", work_dir / "flows.rou.xml")
    sumo = SumoSettings(seed=settings.seed)
    log = work_dir / "sumo.log"
    cmd = sumo_command(net, [vtypes, routes], log, sumo, settings.duration)
    online = start_online([*cmd, "--time-to-teleport", "-1"], model, history, replan,
                          speed_mode, backend)  # fmt: skip
    conn = online.conn
    n_steps = int(round(settings.duration / sumo.step_length))
    first = int(round(settings.warmup / sumo.step_length))
    arrived = 0
    try:
        for k in range(n_steps):
            online.step()
            if k >= first:
                arrived += conn.simulation.getArrivedNumber()
    finally:
        conn.close()
    return _measures(online, settings, label, arrived, first, problem_lines(read_log(log)))


def _measures(
    online: SumoOnline, s: HighwaySettings, label: str, arrived: int, first: int,
    warnings: list[str],
) -> HighwayRun:  # fmt: skip
    """The measures of the records from step ``first`` on (main road and merge only)."""
    density, speed, driven, lane_of = [], [], [], {}
    changes = 0
    for k, rec in enumerate(online.records):
        if k < first:
            lane_of.update(zip(rec.ids, rec.lane, strict=True))
            continue
        for vid, lane, road in zip(rec.ids, rec.lane, rec.road, strict=True):
            if road in ("up", "merge", "down") and lane_of.get(vid, lane) != lane:
                changes += 1
            lane_of[vid] = lane
        on_main = np.array([r in ("up", "merge", "down") for r in rec.road], dtype=bool)
        ok = on_main & np.isfinite(rec.gap)
        density.append(1000.0 / (rec.gap[ok] + s.length))
        speed.append(rec.v[ok])
        driven.append(rec.controlled[ok])
    density_all = np.concatenate(density) if density else np.zeros(0)
    speed_all = np.concatenate(speed) if speed else np.zeros(0)
    measured = (s.duration - s.warmup) / 3600.0
    return HighwayRun(
        label=label, density=density_all, speed=speed_all, throughput=arrived / measured,
        mean_speed=float(speed_all.mean()) if len(speed_all) else float("nan"),
        lane_changes=changes, collisions=online.collisions,
        guarded=online.driver.guarded if online.driver is not None else 0,
        driven_share=float(np.concatenate(driven).mean()) if driven else 0.0,
        settings=s, warnings=warnings,
    )  # fmt: skip


def speed_by_density(density: np.ndarray, speed: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Median speed (m/s) of the points in each density bin (NaN: fewer than 20 points)."""
    out = np.full(len(edges) - 1, np.nan)
    which = np.digitize(density, edges) - 1
    for i in range(len(edges) - 1):
        sel = speed[which == i]
        if len(sel) >= 20:
            out[i] = float(np.median(sel))
    return out
