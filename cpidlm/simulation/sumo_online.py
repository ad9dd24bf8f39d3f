"""A trained run driving SUMO vehicles online, one batched forward pass per step.

:class:`SumoOnline` wraps a running SUMO (through ``libsumo`` in the process, or a TraCI
connection) and an :class:`~cpidlm.simulation.online.OnlineDriver`. Each step it

1. subscribes every newly inserted vehicle to its speed, acceleration, odometer and
   leader (one subscription read per step, not one call per value);
2. hands the controlled vehicles' observations to the driver (the net gap is SUMO's
   leader distance plus the follower's ``minGap``, which SUMO's distance excludes);
3. sets the speed the model chose for every vehicle it drives (``setSpeed``) and hands a
   vehicle back to SUMO's own model (``setSpeed(-1)``) when the model stops driving it
   (no leader in sight, or history restarted);
4. advances SUMO one step.

**Speed mode.** ``speed_mode = 0`` (the default): SUMO applies the model's speed as is;
none of its own checks (safe speed, acceleration and deceleration bounds) act, so what the
learned driver does is what is measured, and collisions are SUMO's to count
(``--collision.action warn``). ``speed_mode = 31`` (SUMO's default) lets SUMO cap the
model's speed at its safe speed and its vType's acceleration bounds. Vehicles that are not
controlled, and controlled ones until they have ``P`` steps of history behind a leader,
drive on their vType's SUMO model. SUMO runs with ``--step-method.ballistic``
(``x += (v + v') dt / 2``), the integration of the project's rollout.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import count
from pathlib import Path
from typing import Any

import numpy as np

from cpidlm.data.errors import DataError
from cpidlm.export.sumo.xml_files import float_attribute, write_xml
from cpidlm.simulation.online import Observations, OnlineDriver
from cpidlm.sumo_binaries import import_traci

BACKENDS = ("libsumo", "traci")
"""How SUMO is driven: in the process (``libsumo``, fast) or over a socket (``traci``)."""

# TraCI variable ids (traci.constants; the same in libsumo)
_SPEED, _ACCEL, _DISTANCE, _LEADER = 0x40, 0x72, 0x84, 0x68
_LANE_POS, _ROAD, _LANE_INDEX = 0x56, 0x50, 0x52
_labels = count()
# the guard may brake a driven car beyond its vType's emergency deceleration: not SUMO's
# to warn about at every step (collisions are counted, and the guard's actions)
QUIET = ("--emergencydecel.warning-threshold", "1e9")
SUMO_SPEED_MODE = 31
"""SUMO's default speed mode: all its own checks on."""


def import_libsumo() -> Any:
    """The ``libsumo`` module (its import message about pyarrow versions silenced).

    Raises:
        DataError: with installation advice when it is not installed.
    """
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            import libsumo
    except ImportError as err:
        raise DataError(
            "libsumo", "libsumo is not installed: `pip install libsumo` or use backend traci"
        ) from err
    return libsumo


def start_sumo(cmd: Sequence[str], backend: str = "libsumo", verbose: bool = False) -> Any:
    """Start SUMO with the command line ``cmd``; returns the connection (``libsumo`` itself,
    or a TraCI connection), whose ``close()`` ends the run."""
    if backend not in BACKENDS:
        raise DataError("backend", f"must be one of {BACKENDS}, got {backend!r}")
    cmd = [*cmd, *QUIET]
    if backend == "libsumo":
        libsumo = import_libsumo()
        libsumo.start(list(cmd))
        return libsumo
    traci = import_traci()
    label = f"cpidlm-online-{os.getpid()}-{next(_labels)}"
    quiet = contextlib.nullcontext() if verbose else contextlib.redirect_stdout(None)
    with quiet:
        traci.start(list(cmd), label=label, stdout=None if verbose else subprocess.DEVNULL)
    return traci.getConnection(label)


def write_vtype(
    path: Path, vtype_id: str, model: str, length: float, max_speed: float, **attributes: str
) -> Path:
    """A route file with one vType for vehicles a run may drive: SUMO's car-following
    ``model`` (its defaults, no speed deviation; the vehicles' model until the run drives
    them), ``length`` m, ``maxSpeed``, collisions counted as overlaps only (SUMO's default
    also counts gaps below a tenth of minGap), and any further vType ``attributes``."""
    root = ET.Element("routes")
    ET.SubElement(root, "vType", {
        "id": vtype_id, "carFollowModel": model, "length": float_attribute(length),
        "maxSpeed": float_attribute(max_speed), "speedDev": "0", "collisionMinGapFactor": "0",
        **attributes,
    })  # fmt: skip
    write_xml(root, path)
    return path


def start_online(
    cmd: Sequence[str],
    model: Any | None,
    history: int = 50,
    replan: int = 10,
    speed_mode: int = 0,
    backend: str = "libsumo",
    record: bool = True,
) -> SumoOnline:
    """SUMO started with ``cmd`` (:func:`start_sumo`) and the controller of ``model``
    (None: SUMO's models drive, the controller only records); ``.conn.close()`` ends it."""
    conn = start_sumo(cmd, backend)
    driver = OnlineDriver(model, history=history, replan=replan) if model is not None else None
    return SumoOnline(conn, driver, speed_mode=speed_mode, record=record)


@dataclass
class StepRecord:
    """What SUMO did in one step, every vehicle in the network.

    Attributes:
        time: simulation time after the step, s.
        ids: vehicle ids (N,).
        distance, v, a: odometer (m), speed (m/s), acceleration (m/s^2), (N,).
        road, lane_pos, lane: edge id, position on the lane (m) and lane index, (N,).
        gap: net gap to the vehicle ahead (m; NaN: none within the look-ahead), (N,).
        controlled: bool (N,): the model set this vehicle's speed for this step.
    """

    time: float
    ids: list[str]
    distance: np.ndarray
    v: np.ndarray
    a: np.ndarray
    road: list[str]
    lane_pos: np.ndarray
    lane: np.ndarray
    gap: np.ndarray
    controlled: np.ndarray


@dataclass
class SumoOnline:
    """The online controller of the module docstring.

    Args:
        conn: a started SUMO (:func:`start_sumo`).
        driver: the :class:`OnlineDriver` of a trained run (its dt SUMO's step); None:
            SUMO's models drive every vehicle (the controller only records).
        controlled: which vehicle ids the model drives (default: all).
        speed_mode: SUMO speed mode of driven vehicles (0: the model's speed as is).
        look_ahead: how far ahead a leader is looked for, m.
        record: keep a :class:`StepRecord` of every step in :attr:`records`.
    """

    conn: Any
    driver: OnlineDriver | None
    controlled: Callable[[str], bool] = lambda vid: True  # noqa: E731
    speed_mode: int = 0
    look_ahead: float = 250.0
    record: bool = True
    records: list[StepRecord] = field(default_factory=list)
    collisions: int = 0
    _static: dict[str, tuple[float, float]] = field(default_factory=dict)
    _mode: dict[str, int] = field(default_factory=dict)  # speed mode of vehicles set

    def _subscribe(self) -> None:
        vehicle = self.conn.vehicle
        for vid in self.conn.simulation.getDepartedIDList():
            vehicle.subscribe(vid, [_SPEED, _ACCEL, _DISTANCE, _LANE_POS, _ROAD, _LANE_INDEX])
            # added to the same subscription, in libsumo and TraCI alike
            vehicle.subscribeLeader(vid, float(self.look_ahead))
            self._static[vid] = (vehicle.getLength(vid), vehicle.getMinGap(vid))
        gone = list(self.conn.simulation.getArrivedIDList())
        if gone:
            if self.driver is not None:
                self.driver.forget(gone)
            for vid in gone:
                self._static.pop(vid, None)
                self._mode.pop(vid, None)

    def observe(self) -> tuple[dict[str, dict], Observations]:
        """The subscription results of every vehicle and the controlled ones' observations."""
        self._subscribe()
        present = set(self.conn.vehicle.getIDList())
        # libsumo keeps the results of a closed run's vehicles: only those present count
        results = {
            vid: res
            for vid, res in self.conn.vehicle.getAllSubscriptionResults().items()
            if vid in present and vid in self._static
        }
        ids = [vid for vid in results if self.controlled(vid)]
        n = len(ids)
        cols = {k: np.full(n, np.nan) for k in ("x", "v", "a", "length", "gap", "vl", "al", "ll")}
        leaders: list[str | None] = [None] * n
        for i, vid in enumerate(ids):
            res = results[vid]
            length, min_gap = self._static[vid]
            cols["x"][i], cols["v"][i], cols["a"][i] = res[_DISTANCE], res[_SPEED], res[_ACCEL]
            cols["length"][i] = length
            leader = res[_LEADER]
            if leader and leader[0] and leader[0] in results:
                ahead = results[leader[0]]
                cols["gap"][i] = leader[1] + min_gap
                cols["vl"][i], cols["al"][i] = ahead[_SPEED], ahead[_ACCEL]
                cols["ll"][i] = self._static[leader[0]][0]
                leaders[i] = leader[0]
        obs = Observations(
            ids, cols["x"], cols["v"], cols["a"], cols["length"], cols["gap"], cols["vl"],
            cols["al"], cols["ll"], leader=leaders,
        )  # fmt: skip
        return results, obs

    def step(self, override: dict[str, float] | None = None) -> dict[str, float]:
        """One step: observe, decide, set speeds, advance SUMO; returns the model's speeds.

        Args:
            override: speeds (m/s) set for these vehicles instead (speed mode 0), e.g. a
                recorded leader or a replayed warm-up; the driver still observes them.
        """
        results, obs = self.observe()
        override = override or {}
        speeds = self.driver.step(obs, known=override) if self.driver is not None else {}
        for vid, speed in override.items():
            self._set(vid, float(speed), 0)
        driven = {vid: s for vid, s in speeds.items() if vid not in override}
        for vid, speed in driven.items():
            self._set(vid, speed, self.speed_mode)
        for vid in set(self._mode) - driven.keys() - override.keys():
            if vid in results:  # back to SUMO's own model
                self.conn.vehicle.setSpeed(vid, -1.0)
                self.conn.vehicle.setSpeedMode(vid, SUMO_SPEED_MODE)
            del self._mode[vid]
        if self.record:
            self.records.append(_record(self.conn, results, self._static, driven))
        self.conn.simulationStep()
        self.collisions += int(self.conn.simulation.getCollidingVehiclesNumber())
        return speeds

    def _set(self, vid: str, speed: float, mode: int) -> None:
        if self._mode.get(vid) != mode:
            self.conn.vehicle.setSpeedMode(vid, mode)
            self._mode[vid] = mode
        self.conn.vehicle.setSpeed(vid, speed)


def _record(conn: Any, results: dict, static: dict, speeds: dict) -> StepRecord:
    """The state SUMO was in when the step's speeds were decided."""
    ids = list(results)
    gap = np.full(len(ids), np.nan)
    for i, vid in enumerate(ids):
        leader = results[vid][_LEADER]
        if leader and leader[0]:
            gap[i] = leader[1] + static[vid][1]
    take = lambda var: np.array([results[vid][var] for vid in ids], dtype=np.float64)  # noqa: E731
    return StepRecord(
        time=float(conn.simulation.getTime()), ids=ids, distance=take(_DISTANCE),
        v=take(_SPEED), a=take(_ACCEL), road=[results[vid][_ROAD] for vid in ids],
        lane_pos=take(_LANE_POS), lane=take(_LANE_INDEX).astype(int), gap=gap,
        controlled=np.array([vid in speeds for vid in ids], dtype=bool),
    )  # fmt: skip


if __name__ == "__main__":  # python -m cpidlm.simulation.sumo_online: the command's module runs it
    import sys

    from cpidlm.entrypoints import answer_help

    answer_help("sumo_online", __doc__)
    from cpidlm.simulation.sumo_command import sumo_online_command

    sys.exit(sumo_online_command())
