"""Online driving in SUMO behind a recorded leader, against the project's closed loop.

The scenario of the export's SUMO check, with the trained run itself at the wheel: a
straight single-lane road, the platoon inserted at its recorded departure state, the
leader on its recorded speeds (speed mode 0), the followers replaying their recorded
speeds for the first ``warmup`` samples (their history), then driven online by the run
(:class:`~cpidlm.simulation.sumo_online.SumoOnline`). The reference is
:func:`~cpidlm.simulation.closed_loop.closed_loop_states` on the same recording with
``horizon = replan`` (the driver's re-encoding interval).

SUMO moves a vehicle by its speeds (ballistic update), so both sides run on the
recording made step-consistent first (:func:`step_consistent`): recorded speeds,
positions integrated from them, accelerations the speed differences of each step, as
SUMO reports them. On a recording whose positions and speeds already agree this changes
nothing but rounding.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cpidlm.data.platoon import Platoon
from cpidlm.export.sumo.network import write_straight_network
from cpidlm.export.sumo.run import read_log, sumo_command
from cpidlm.export.sumo.scenario import vehicle_ids, write_scenario
from cpidlm.export.sumo.settings import SumoSettings
from cpidlm.simulation.closed_loop import closed_loop_states
from cpidlm.simulation.sumo_online import start_online, write_vtype

ONLINE_VTYPE = "cpidlm_online"
"""vType of the vehicles a run drives (SUMO's IDM until the run takes over)."""


def step_consistent(platoon: Platoon) -> Platoon:
    """The recording as a ballistic simulator moves it: speeds as recorded, positions
    ``x_k = x_{k-1} + (v_{k-1} + v_k) dt / 2`` from the recorded first position,
    accelerations ``(v_k - v_{k-1}) / dt`` (0 at the first sample)."""
    v = platoon.v.astype(np.float64)
    dt = platoon.dt
    step = 0.5 * (v[:, 1:] + v[:, :-1]) * dt
    x = platoon.x[:, :1] + np.concatenate([np.zeros_like(v[:, :1]), np.cumsum(step, 1)], 1)
    a = np.concatenate([np.zeros_like(v[:, :1]), np.diff(v, axis=1) / dt], axis=1)
    return Platoon(
        platoon_id=platoon.platoon_id, vehicle_ids=platoon.vehicle_ids, x=x, v=v.copy(), a=a,
        length=platoon.length.copy(), dt=dt,
    )  # fmt: skip


@dataclass
class RecordedOnline:
    """SUMO's online drive of one platoon and the project's closed loop beside it.

    Attributes:
        platoon: the step-consistent recording both sides ran on.
        warmup: samples replayed before the run drives.
        sumo_v, sumo_x: SUMO's speeds (m/s) and positions (m, from the recording's origin),
            (n, T).
        reference_v, reference_x: the closed loop's, (n, T).
        guarded: follower-steps the closed loop's collision guard held back.
        online_guarded: follower-steps the online guard held back.
        collisions: SUMO's collision count.
    """

    platoon: Platoon
    warmup: int
    sumo_v: np.ndarray
    sumo_x: np.ndarray
    reference_v: np.ndarray
    reference_x: np.ndarray
    guarded: int
    online_guarded: int
    collisions: int

    @property
    def speed_rmse(self) -> float:
        """Followers' speed RMSE of SUMO against the closed loop over the driven samples, m/s."""
        d = self.sumo_v[1:, self.warmup :] - self.reference_v[1:, self.warmup :]
        return float(np.sqrt(np.mean(d**2)))

    @property
    def position_rmse(self) -> float:
        """The same for positions, m."""
        d = self.sumo_x[1:, self.warmup :] - self.reference_x[1:, self.warmup :]
        return float(np.sqrt(np.mean(d**2)))


def drive_recorded(
    model: Any,
    platoon: Platoon,
    work_dir: str | Path,
    warmup: int = 50,
    history: int = 50,
    replan: int = 1,
    backend: str = "libsumo",
    settings: SumoSettings | None = None,
) -> RecordedOnline:
    """Drive a recorded platoon's followers online in SUMO with ``model``.

    Args:
        model: a trained predictor (dt = the platoon's).
        platoon: the recording, n >= 2 vehicles.
        work_dir: folder for the network, route files and SUMO's log.
        warmup: samples replayed from the recording, ``history <= warmup < T``.
        history, replan: see :class:`~cpidlm.simulation.online.OnlineDriver`.
        backend: ``libsumo`` or ``traci``.
        settings: SUMO's step (= dt), limits and seed.

    Returns:
        :class:`RecordedOnline`.
    """
    settings = settings or SumoSettings(step_length=platoon.dt)
    rec = step_consistent(platoon)
    if not history <= warmup < rec.n_steps:
        raise ValueError(f"warmup must satisfy {history} <= warmup < {rec.n_steps}, got {warmup}")
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    offset = 20.0 - float(rec.x[:, 0].min())
    net = write_straight_network(work_dir, float(rec.x[0].max()) + offset + 300.0)
    # wide limits: once the run drives (speed mode 0) only its speeds move the followers
    types = write_vtype(
        work_dir / "online_vtype.rou.xml", ONLINE_VTYPE, "IDM", 4.5, settings.max_speed,
        accel="20", decel="20", emergencyDecel="20", minGap="0",
    )  # fmt: skip
    ids = vehicle_ids(rec.n_vehicles)
    scenario = write_scenario(
        rec, [ONLINE_VTYPE] * (rec.n_vehicles - 1), rec.v[1:, 0], offset, settings,
        work_dir / "scenario.rou.xml",
    )  # fmt: skip
    log = work_dir / "sumo.log"
    end = (rec.n_steps + 1) * settings.step_length
    cmd = sumo_command(net, [types, scenario], log, settings, end)
    online = start_online(cmd, model, history, replan, backend=backend, record=False)
    online.controlled = lambda vid: vid != ids[0]
    conn = online.conn
    sumo_x, sumo_v = np.full((2, rec.n_vehicles, rec.n_steps), np.nan)
    try:
        conn.simulationStep()  # departure: sample 0
        for k in range(rec.n_steps):
            for i, vid in enumerate(ids):
                sumo_x[i, k] = conn.vehicle.getLanePosition(vid) - offset
                sumo_v[i, k] = conn.vehicle.getSpeed(vid)
            if k == rec.n_steps - 1:
                break
            # the leader always, the followers during warm-up: their recorded next speed
            replay = {ids[0]: rec.v[0, k + 1]}
            if k < warmup - 1:
                replay.update({vid: rec.v[i, k + 1] for i, vid in enumerate(ids) if i})
            online.step(override=replay)
    finally:
        conn.close()
    states = closed_loop_states(
        model, rec.x[None], rec.v[None], rec.a[None], rec.length[None], warmup,
        history=history, horizon=replan, replan=replan,
    )  # fmt: skip
    guarded = 0 if states.guarded is None else int(states.guarded.sum())
    if "Error" in read_log(log):
        raise RuntimeError(f"SUMO reported errors, see {log}")
    return RecordedOnline(
        platoon=rec, warmup=warmup, sumo_v=sumo_v, sumo_x=sumo_x, reference_v=states.v[0],
        reference_x=states.x[0], guarded=guarded, online_guarded=online.driver.guarded,
        collisions=online.collisions,
    )  # fmt: skip
