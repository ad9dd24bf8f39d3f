"""SUMO route files of driver parameters, and a check with the real simulator.

**Route file.** One ``vType`` per driver with ``carFollowModel="IDM"`` and the driver's
median parameters, a ``vTypeDistribution`` ``cpidlm_drivers`` over those types (equal
probability per driver), and a ``vTypeDistribution`` ``cpidlm_fitted`` of types sampled
from a multivariate normal fitted to the drivers' medians in the unconstrained space of the
model's bounded maps (``logit((p - lo) / (hi - lo))``, so every sample stays in the box
and correlations between parameters are kept). Mapping of SUMO's IDM (MSCFModel_IDM):

=================  =========================================================================
IDM (ours)         SUMO vType attribute
=================  =========================================================================
a_max              ``accel``
b                  ``decel`` (SUMO uses it as the IDM's comfortable deceleration)
T                  ``tau``
s0                 ``minGap`` (SUMO's IDM adds minGap back to the gap and to s*)
delta              ``delta``
v0                 ``desiredMaxSpeed`` with ``speedFactor="1"``, ``speedDev="0"``: the IDM's
                   desired speed is ``min(maxSpeed, desiredMaxSpeed * speedFactor, lane
                   speed * speedFactor)``, so the lane speed limit must exceed v0
length             ``length`` (the driver's vehicle)
=================  =========================================================================

plus ``maxSpeed`` (a physical cap above every v0), ``emergencyDecel`` (our IDM's braking
floor, 9 m/s^2), ``stepping`` (SUMO's IDM integrates ``round(step / stepping)`` internal
sub-steps with the leader speed frozen; ``stepping`` = 0.1 s gives one sub-step at the
0.1 s step of our rollout) and ``collisionMinGapFactor="0"`` (SUMO's IDM counts a gap
below half of minGap as a collision by default; ours only an overlap). The gate weight k
of CPIDLM has no SUMO counterpart: the vTypes are the physics branch alone.

**Driver response.** Our models pass the commanded acceleration through a first-order lag
``a_k = a_{k-1} + alpha (target_k - a_{k-1})``, ``alpha = 1 - exp(-dt / tau)``
(:mod:`cpidlm.physics.rollout`). SUMO's IDM has no lag; its vType attribute
``actionStepLength`` L is the interval between a driver's decisions, and with the
ballistic update SUMO holds the acceleration decided at an action point for the next L
(a zero-order hold; L is a multiple of the step, SUMO rounds other values *down* with a
warning, and L = step is SUMO's default and our instantaneous form). The export maps tau
to L by equal *mean delay*, counted in steps of dt beyond the instantaneous response:

- the lag's response to a change is geometric, weights ``alpha (1 - alpha)^j``: mean delay
  ``(1 - alpha) / alpha`` steps (about ``tau / dt - 1/2``);
- a hold of ``n`` steps reacts to a change at a uniformly random step after ``0 .. n-1``
  steps: mean delay ``(n - 1) / 2`` steps (the familiar ``L / 2`` of a sample-and-hold);
- equal means give ``n = 2 / alpha - 1`` (about ``2 tau / dt``), rounded to the nearest
  integer >= 1: ``actionStepLength = n dt`` (:func:`action_step_length`; tau = 0.5 s at
  dt = 0.1 s gives 1.0 s, tau = 0.1 s gives 0.2 s, tau -> 0 gives the step);
- capped at the driver's time headway T (rounded down to the step): SUMO warns that an
  action step longer than the headway may lead to collisions, and uncapped exports of
  NGSIM drivers (tau about 0.6 s, T 0.4-1.2 s) did collide in SUMO. A capped driver
  reacts sooner in SUMO than in our rollout.

This is an approximation: the lag responds smoothly and at once, partly; the hold not at
all for up to L, then fully. They agree in mean delay (so in the low-frequency phase lag
``exp(-i w tau)`` that drives platoon stability) but not in shape, and the rounding moves
the mean delay by up to dt / 2 (``tau_response_mapped`` in :func:`read_route_file`
gives the tau the rounded L stands for). The exact tau is always kept as a child
``<param key="cpidlm.tau_response" value="..."/>`` (s), so nothing is lost. A vType gets
``actionStepLength`` only when its driver has a tau (sources with a response lag) and
``SumoSettings.response`` is ``"action_step"``; ``"param"`` writes the param only (SUMO
then responds at once). The fitted distribution's vTypes get the median tau of the
drivers. SUMO's EIDM (``carFollowModel="EIDM"``, ``treaction``, ``taccmax``, ...) has
reaction-time parameters too, but it is a different model (estimation errors, drive-off
and jerk limits that must all be switched off, and a reaction time implemented through
its own action points), which our IDM rollout does not reproduce: the export stays with
``carFollowModel="IDM"``, the model the check verifies.

**Check.** :func:`simulate_in_sumo` builds a straight single-lane road with
``netconvert`` from plain node/edge files, drives the leader with its recorded speeds
through TraCI (speed mode 0: no safety or acceleration checks), inserts the followers at
their recorded positions and speeds with the exported vTypes, and records their
trajectories. :func:`sumo_check` compares them with the project's rollout
(:func:`cpidlm.physics.rollout.rollout` with the IDM of :mod:`cpidlm.physics.idm`) driven by
the same constant parameters behind the same leader, with each follower's acceleration
held over its ``actionStepLength`` as SUMO does (a check of the file, not of the lag
approximation); with a tau in the file it also reports SUMO against our first-order lag
(``speed_rmse_lag``), the size of the approximation. SUMO runs with
``--step-method.ballistic`` (position update ``x += (v + v') / 2 dt``, as our rollout);
SUMO's default Euler update ``x += v' dt`` is reported beside it to show the effect of the
integration scheme.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import count
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch

from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.export.parameters import RESPONSE_COLUMN
from cpidlm.physics.idm import DEFAULT_SAFETY, PARAM_NAMES, IDMBounds, IDMSafety
from cpidlm.physics.rollout import (
    AccelerationFn,
    PlatoonState,
    idm_accel_fn,
    response_alpha,
    simulate_followers,
    simulate_platoon,
)

INSTALL_HINT = (
    "install SUMO with `pip install eclipse-sumo traci` (or `pip install -e .[sumo]`), "
    "or set SUMO_HOME to a SUMO installation"
)
DRIVER_DISTRIBUTION = "cpidlm_drivers"
FITTED_DISTRIBUTION = "cpidlm_fitted"
VTYPE_OF_PARAM = {
    "a_max": "accel",
    "b": "decel",
    "T": "tau",
    "s0": "minGap",
    "v0": "desiredMaxSpeed",
}
"""SUMO vType attribute of each IDM parameter."""
TAU_PARAM = "cpidlm.tau_response"
"""Key of the vType ``param`` holding the exact driver response time, s."""
RESPONSE_MAPPINGS: tuple[str, ...] = ("action_step", "param")


@dataclass(frozen=True)
class SumoSettings:
    """How parameters become vTypes, and how SUMO runs.

    Attributes:
        step_length: simulation step, s (our rollout's dt); also the vTypes' ``stepping``.
        max_speed: vType ``maxSpeed`` (physical cap), m/s; above every v0.
        lane_speed: speed limit of the check's road, m/s; above every v0.
        emergency_decel: vType ``emergencyDecel``, m/s^2 (our IDM's braking floor).
        collision_min_gap_factor: vType ``collisionMinGapFactor``.
        vclass: vType ``vClass``.
        n_fitted: vTypes sampled into the fitted distribution.
        seed: of those samples.
        ballistic: position update of the check (``--step-method.ballistic``).
        response: how a driver's response time tau becomes SUMO: ``"action_step"``
            (``actionStepLength`` of equal mean delay, :func:`action_step_length`, plus
            the exact param) or ``"param"`` (the param only).
        verbose: show TraCI's connection messages ("Retrying in 1 seconds" while SUMO
            starts) and SUMO's standard output; hidden by default (SUMO's warnings are in
            its log file, which is read and reported either way).
    """

    step_length: float = 0.1
    max_speed: float = 55.0
    lane_speed: float = 60.0
    emergency_decel: float = -DEFAULT_SAFETY.min_accel
    collision_min_gap_factor: float = 0.0
    vclass: str = "passenger"
    n_fitted: int = 100
    seed: int = 0
    ballistic: bool = True
    response: str = "action_step"
    verbose: bool = False

    def __post_init__(self) -> None:
        if self.response not in RESPONSE_MAPPINGS:
            raise DataError(
                "export.sumo.settings.response",
                f"must be one of {RESPONSE_MAPPINGS}, got {self.response!r}",
            )


def action_step_steps(tau: float, step_length: float) -> int:
    """Steps n of the hold with the mean delay of a first-order lag with time constant tau:
    ``round(2 / alpha - 1)``, at least 1, ``alpha = 1 - exp(-step / tau)`` (module
    docstring)."""
    if not (np.isfinite(tau) and tau > 0):
        raise DataError("sumo", f"response time tau must be positive and finite, got {tau} s")
    alpha = float(response_alpha(torch.tensor(float(tau), dtype=torch.float64), step_length))
    return max(1, round(2.0 / alpha - 1.0))


def action_step_length(tau: float, step_length: float, headway: float | None = None) -> float:
    """SUMO ``actionStepLength`` (s) of a driver response time ``tau`` (s): a multiple of
    ``step_length`` with the lag's mean delay (:func:`action_step_steps`), at most the
    driver's time ``headway`` T (s) when given: SUMO warns that an action step longer than
    the headway may lead to collisions, and its drivers then do collide."""
    n = action_step_steps(tau, step_length)
    if headway is not None:
        n = max(1, min(n, int(np.floor(headway / step_length + 1e-9))))
    return round(n * step_length, 9)


def mapped_tau(action_step: float, step_length: float) -> float:
    """The tau (s) whose lag has the mean delay of a hold of ``action_step`` s: the inverse
    of :func:`action_step_length` before rounding (``alpha = 2 / (n + 1)``); 0 for n = 1."""
    n = round(action_step / step_length)
    if n <= 1:
        return 0.0
    return float(-step_length / np.log1p(-2.0 / (n + 1)))


def _num(value: float) -> str:
    """A float as SUMO reads it back exactly (shortest round-trip repr)."""
    return repr(float(value))


def sumo_ids(drivers: Sequence[str]) -> dict[str, str]:
    """A valid, unique SUMO id for each driver id (SUMO rejects spaces, quotes, ``|;,<>&``
    and friends); the exact driver id is kept in the vType's ``driver`` param."""
    out: dict[str, str] = {}
    used: set[str] = set()
    for d in drivers:
        base = "d_" + re.sub(r"[^A-Za-z0-9_.:#\-]", "_", str(d))
        sid = base
        for i in count(1):
            if sid not in used:
                break
            sid = f"{base}_{i}"
        used.add(sid)
        out[str(d)] = sid
    return out


def vtype_attributes(
    params: np.ndarray,
    delta: float,
    length: float,
    settings: SumoSettings,
    tau_response: float | None = None,
) -> dict[str, str]:
    """vType attributes of one IDM parameter set (5,) (see the module table), and of the
    driver's response time ``tau_response`` (s; None: no lag) as ``actionStepLength``."""
    p = dict(zip(PARAM_NAMES, np.asarray(params, dtype=float), strict=True))
    if p["v0"] > settings.max_speed:
        raise DataError("sumo", f"v0 {p['v0']} m/s exceeds export.sumo.max_speed")
    response: dict[str, str] = {}
    if tau_response is not None and settings.response == "action_step":
        response["actionStepLength"] = _num(
            action_step_length(tau_response, settings.step_length, headway=p["T"])
        )
    return {
        "carFollowModel": "IDM",
        "vClass": settings.vclass,
        **{VTYPE_OF_PARAM[n]: _num(p[n]) for n in ("a_max", "b", "T", "s0", "v0")},
        "delta": _num(delta),
        "maxSpeed": _num(settings.max_speed),
        "speedFactor": "1",
        "speedDev": "0",
        "length": _num(length),
        "stepping": _num(settings.step_length),
        "emergencyDecel": _num(max(settings.emergency_decel, p["b"])),
        "collisionMinGapFactor": _num(settings.collision_min_gap_factor),
        **response,
    }


def _add_response_param(vtype: ET.Element, tau_response: float | None) -> None:
    if tau_response is not None:
        ET.SubElement(vtype, "param", {"key": TAU_PARAM, "value": _num(tau_response)})


def fit_distribution(medians: np.ndarray, bounds: IDMBounds | None = None) -> dict[str, Any]:
    """Multivariate normal of driver parameters (N, 5) in the bounded maps' logit space.

    Returns ``{"space", "mean", "cov", "n_drivers"}`` (lists); one driver gives a zero
    covariance (every sample equals it).
    """
    bounds = bounds or IDMBounds()
    raw = bounds.to_raw(torch.as_tensor(np.asarray(medians, float))).numpy()
    cov = np.cov(raw, rowvar=False) if len(raw) > 1 else np.zeros((5, 5))
    return {
        "space": "logit((p - low) / (high - low)), bounds of cpidlm.physics.idm.IDMBounds",
        "parameter_names": list(PARAM_NAMES),
        "mean": raw.mean(axis=0).tolist(),
        "cov": np.atleast_2d(cov).tolist(),
        "n_drivers": int(len(raw)),
        "bounds": {n: list(getattr(bounds, n)) for n in PARAM_NAMES},
    }


def sample_distribution(
    fit: Mapping[str, Any], n: int, seed: int = 0, bounds: IDMBounds | None = None
) -> np.ndarray:
    """``n`` parameter sets (n, 5) drawn from :func:`fit_distribution`'s result."""
    bounds = bounds or IDMBounds()
    rng = np.random.default_rng(seed)
    mean, cov = np.asarray(fit["mean"]), np.asarray(fit["cov"])
    if not cov.any():  # one driver (or identical drivers): every sample is that driver
        raw = np.tile(mean, (n, 1))
    else:
        raw = rng.multivariate_normal(mean, cov + 1e-12 * np.eye(len(mean)), size=n)
    return bounds.to_params(torch.as_tensor(raw)).numpy()


def write_route_file(
    summary: pd.DataFrame,
    path: str | Path,
    lengths: Mapping[str, float] | float = 4.5,
    settings: SumoSettings | None = None,
    source: Mapping[str, Any] | None = None,
) -> tuple[Path, dict[str, Any]]:
    """Write the SUMO route file of a driver summary (:func:`cpidlm.export.formats.summarize`).

    Args:
        summary: one row per driver with ``<param>_median`` columns and ``delta``, and
            ``tau_response_median`` (s) for a source with a driver response lag.
        path: the ``.rou.xml`` file.
        lengths: vehicle length (m) per driver, or one for all.
        settings: see :class:`SumoSettings`.
        source: provenance, written as ``param`` elements of each vType.

    Returns:
        ``(path, fit)``: the file and the fitted distribution (mean and covariance).
    """
    settings = settings or SumoSettings()
    path = Path(path)
    drivers = [str(d) for d in summary.index]
    ids = sumo_ids(drivers)
    medians = summary[[f"{n}_median" for n in PARAM_NAMES]].to_numpy(dtype=float)
    deltas = summary["delta"].to_numpy(dtype=float)
    tau_col = f"{RESPONSE_COLUMN}_median"
    taus: list[float | None] = (
        [float(t) for t in summary[tau_col]] if tau_col in summary else [None] * len(drivers)
    )

    def length_of(d: str) -> float:
        if isinstance(lengths, Mapping):
            if d not in lengths:
                raise DataError("sumo", f"no vehicle length for driver {d!r}")
            return float(lengths[d])
        return float(lengths)

    root = ET.Element(
        "routes",
        {
            "xmlns:xsi": "http://www.w3.org/2001/XMLSchema-instance",
            "xsi:noNamespaceSchemaLocation": "http://sumo.dlr.de/xsd/routes_file.xsd",
        },
    )
    root.append(
        ET.Comment(
            " cpidlm driver parameters as SUMO IDM vTypes: one per driver (median over time), "
            f"distributions {DRIVER_DISTRIBUTION} (the drivers) and {FITTED_DISTRIBUTION} "
            "(sampled from a normal fitted in logit space). "
        )
    )
    for i, d in enumerate(drivers):
        vt = ET.SubElement(
            root,
            "vType",
            {
                "id": ids[d],
                **vtype_attributes(medians[i], deltas[i], length_of(d), settings, taus[i]),
            },
        )
        ET.SubElement(vt, "param", {"key": "driver", "value": d})
        _add_response_param(vt, taus[i])
        for key, value in (source or {}).items():
            ET.SubElement(vt, "param", {"key": f"source.{key}", "value": str(value)})
    ET.SubElement(
        root,
        "vTypeDistribution",
        {"id": DRIVER_DISTRIBUTION, "vTypes": " ".join(ids[d] for d in drivers)},
    )
    fit = fit_distribution(medians)
    fit.update(n_samples=int(settings.n_fitted), seed=int(settings.seed))
    samples = sample_distribution(fit, int(settings.n_fitted), settings.seed)
    typical_length = float(np.median([length_of(d) for d in drivers]))
    dist = ET.SubElement(root, "vTypeDistribution", {"id": FITTED_DISTRIBUTION})
    delta = float(np.median(deltas))
    typical_tau = float(np.median(taus)) if taus and taus[0] is not None else None
    if typical_tau is not None:
        fit.update(tau_response_median=typical_tau)
    for j, params in enumerate(samples):
        vt = ET.SubElement(
            dist,
            "vType",
            {
                "id": f"{FITTED_DISTRIBUTION}_{j:03d}",
                "probability": "1",
                **vtype_attributes(params, delta, typical_length, settings, typical_tau),
            },
        )
        _add_response_param(vt, typical_tau)
    ET.indent(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(path, encoding="UTF-8", xml_declaration=True)
    return path, fit


def _vtype_row(el: ET.Element, where: Path) -> dict[str, Any]:
    attrs = el.attrib
    if attrs.get("carFollowModel") != "IDM":
        raise DataError(where, f"vType {attrs.get('id')!r} is not carFollowModel='IDM'")
    row: dict[str, Any] = {"id": attrs["id"]}
    params = {p.get("key"): p.get("value") for p in el.findall("param")}
    row["driver"] = params.get("driver", attrs["id"])
    try:
        for name, attr in VTYPE_OF_PARAM.items():
            row[name] = float(attrs[attr])
        row["delta"] = float(attrs.get("delta", 4.0))
        row["length"] = float(attrs.get("length", 5.0))
        step = attrs.get("actionStepLength")
        row["action_step_length"] = float(step) if step is not None else np.nan
        tau = params.get(TAU_PARAM)
        row["tau_response"] = float(tau) if tau is not None else np.nan
    except (KeyError, ValueError) as err:
        raise DataError(where, f"vType {attrs['id']!r}: missing or bad attribute ({err})") from err
    return row


def read_route_file(path: str | Path) -> tuple[pd.DataFrame, dict[str, list[str]]]:
    """Read a route file written by :func:`write_route_file`.

    Returns:
        ``(vtypes, distributions)``: a table with one row per vType (``id, driver, v0, T,
        a_max, b, s0, delta, length, action_step_length`` (s, NaN: SUMO's default, the
        step), ``tau_response`` (s, the exact param, NaN: none); the driver types first,
        then the fitted ones with ``driver`` = their id) and ``{distribution id: [vType
        ids]}``.
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError as err:
        raise DataError(path, "no such route file: run `python export.py` first") from err
    except ET.ParseError as err:
        raise DataError(path, f"not a readable XML route file ({err})") from err
    rows, dists = [], {}
    for el in root.findall("vType"):
        rows.append(_vtype_row(el, path))
    for dist in root.findall("vTypeDistribution"):
        members = dist.get("vTypes", "").split()
        for el in dist.findall("vType"):
            rows.append(_vtype_row(el, path))
            members.append(el.get("id"))
        dists[dist.get("id")] = members
    if not rows:
        raise DataError(path, "the route file has no vType")
    return pd.DataFrame(rows), dists


# -- running SUMO -------------------------------------------------------------------------
def find_sumo(binary: str = "sumo") -> str:
    """Path of a SUMO executable: ``$SUMO_HOME/bin``, then the ``eclipse-sumo`` package,
    then ``PATH``.

    Raises:
        DataError: with installation advice when there is none.
    """
    candidates = []
    if os.environ.get("SUMO_HOME"):
        candidates.append(Path(os.environ["SUMO_HOME"]) / "bin" / binary)
    with contextlib.suppress(ImportError):  # the eclipse-sumo wheel is optional
        import sumo

        candidates.append(Path(sumo.SUMO_HOME) / "bin" / binary)
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return str(c)
    found = shutil.which(binary)
    if found:
        return found
    raise DataError(binary, f"SUMO executable {binary!r} not found: {INSTALL_HINT}")


def _traci():
    try:
        import traci
    except ImportError as err:
        raise DataError("traci", f"the TraCI client is not installed: {INSTALL_HINT}") from err
    return traci


def write_straight_network(
    folder: str | Path, length: float, speed: float = 60.0, netconvert: str | None = None
) -> Path:
    """A straight single-lane road ``road`` of ``length`` m and speed limit ``speed`` m/s,
    from plain node and edge files through ``netconvert``; returns the ``.net.xml``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    nodes, edges, net = folder / "road.nod.xml", folder / "road.edg.xml", folder / "road.net.xml"
    nodes.write_text(
        "<nodes>\n"
        '  <node id="start" x="0" y="0"/>\n'
        f'  <node id="end" x="{_num(length)}" y="0"/>\n'
        "</nodes>\n"
    )
    edges.write_text(
        "<edges>\n"
        f'  <edge id="road" from="start" to="end" numLanes="1" speed="{_num(speed)}"/>\n'
        "</edges>\n"
    )
    cmd = [
        netconvert or find_sumo("netconvert"),
        "--node-files", str(nodes), "--edge-files", str(edges), "--output-file", str(net),
        "--no-turnarounds", "true",
    ]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0 or not net.exists():
        raise DataError(net, f"netconvert failed: {done.stderr.strip()[-500:]}")
    return net


@dataclass
class SumoRun:
    """Trajectories SUMO produced for one platoon.

    Attributes:
        x: front-bumper position along the road (m), (n, T), on the road's frame
            (recorded position + ``offset``).
        v: speeds, m/s, (n, T).
        offset: added to recorded positions to place the platoon on the road, m.
        follower_v0: the followers' departure speeds, m/s (n-1,).
        warnings: warning lines of SUMO's message log.
        log: SUMO's whole message log.
    """

    x: np.ndarray
    v: np.ndarray
    offset: float
    follower_v0: np.ndarray
    warnings: list[str]
    log: str


_labels = count()


def _sumo_command(net: Path, routes: Sequence[Path], log: Path, settings: SumoSettings, end: float):
    return [
        find_sumo("sumo"),
        "--net-file", str(net),
        "--route-files", ",".join(str(r) for r in routes),
        "--step-length", _num(settings.step_length),
        "--step-method.ballistic", "true" if settings.ballistic else "false",
        "--begin", "0", "--end", _num(end),
        "--collision.action", "warn",
        "--no-step-log", "true",
        "--message-log", str(log),
        "--seed", str(settings.seed),
    ]  # fmt: skip


def _warnings(log_text: str) -> list[str]:
    return [line for line in log_text.splitlines() if line.startswith(("Warning", "Error"))]


def load_check(route_file: str | Path, work_dir: str | Path) -> list[str]:
    """Let SUMO load a route file (with its XML schema check) on a straight road and run
    one step; returns the warning and error lines of its log (empty: loaded cleanly)."""
    work_dir = Path(work_dir)
    settings = SumoSettings()
    net = write_straight_network(work_dir, 1000.0, settings.lane_speed)
    log = work_dir / "load_check.log"
    cmd = _sumo_command(net, [Path(route_file)], log, settings, end=settings.step_length)
    done = subprocess.run(cmd, capture_output=True, text=True)
    text = log.read_text() if log.exists() else ""
    problems = _warnings(text) + _warnings(done.stderr)
    if done.returncode != 0 and not problems:
        problems = [f"Error: sumo exited with status {done.returncode}: {done.stderr[-300:]}"]
    return problems


def simulate_in_sumo(
    platoon: Platoon,
    route_file: str | Path,
    vtype_ids: Sequence[str],
    work_dir: str | Path,
    settings: SumoSettings | None = None,
    follower_v0: np.ndarray | None = None,
    margin: float = 300.0,
) -> SumoRun:
    """Run a recorded platoon in SUMO: the leader on its recorded speeds, the followers
    driven by SUMO with the given vTypes of ``route_file``.

    Args:
        platoon: the recording (n vehicles, T steps of ``settings.step_length``).
        route_file: route file holding the followers' vTypes (an export).
        vtype_ids: vType id of each follower, front to back (n-1,).
        work_dir: folder for the network, the scenario file and SUMO's log.
        settings: see :class:`SumoSettings`.
        follower_v0: departure speeds (n-1,), default the recorded ones.
        margin: road beyond the leader's last position, m (no vehicle reaches the end).

    Returns:
        :class:`SumoRun`; sample 0 is the departure state, sample k the state after k steps.
    """
    settings = settings or SumoSettings()
    traci = _traci()
    if abs(platoon.dt - settings.step_length) > 1e-9:
        raise DataError(platoon.where, f"dt {platoon.dt} s differs from the SUMO step length")
    n, n_steps = platoon.n_vehicles, platoon.n_steps
    if len(vtype_ids) != n - 1:
        raise ValueError(f"need {n - 1} follower vType ids, got {len(vtype_ids)}")
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    offset = 20.0 - float(platoon.x[:, 0].min())
    net = write_straight_network(
        work_dir, float(platoon.x[0].max()) + offset + margin, settings.lane_speed
    )
    v_start = platoon.v[1:, 0] if follower_v0 is None else np.asarray(follower_v0, float)
    ids = [f"veh{i}" for i in range(n)]
    scenario = ET.Element("routes")
    ET.SubElement(
        scenario,
        "vType",
        {
            "id": "cpidlm_leader",
            "length": _num(platoon.length[0]),
            "maxSpeed": _num(settings.max_speed),
            "desiredMaxSpeed": _num(settings.max_speed),
            "speedFactor": "1",
            "speedDev": "0",
            "accel": "20",
            "decel": "20",
            "emergencyDecel": "20",
            "minGap": "0",
        },
    )
    ET.SubElement(scenario, "route", {"id": "straight", "edges": "road"})
    types = ["cpidlm_leader", *vtype_ids]
    speeds = [platoon.v[0, 0], *v_start]
    for i in range(n):
        ET.SubElement(
            scenario,
            "vehicle",
            {
                "id": ids[i],
                "type": types[i],
                "route": "straight",
                "depart": "0",
                "departLane": "0",
                "departPos": _num(platoon.x[i, 0] + offset),
                "departSpeed": _num(speeds[i]),
                "insertionChecks": "none",  # the recorded state is the initial state as is
            },
        )
    ET.indent(scenario)
    scenario_file = work_dir / "scenario.rou.xml"
    ET.ElementTree(scenario).write(scenario_file, encoding="UTF-8", xml_declaration=True)
    log = work_dir / "sumo.log"
    end = (n_steps + 1) * settings.step_length
    label = f"cpidlm-{os.getpid()}-{next(_labels)}"
    cmd = _sumo_command(net, [Path(route_file), scenario_file], log, settings, end)
    try:
        # TraCI prints "Retrying in 1 seconds" while SUMO starts: noise unless asked for
        quiet = contextlib.nullcontext() if settings.verbose else contextlib.redirect_stdout(None)
        with quiet:
            traci.start(cmd, label=label, stdout=None if settings.verbose else subprocess.DEVNULL)
    except Exception as err:  # SUMO refused the input: its log says why
        text = log.read_text() if log.exists() else ""
        raise DataError(route_file, f"SUMO did not start: {_warnings(text) or err}") from err
    conn = traci.getConnection(label)
    x, v = np.full((n, n_steps), np.nan), np.full((n, n_steps), np.nan)
    try:
        for k in range(n_steps):
            if k > 0:  # the leader's recorded speed at sample k, reached in this step
                conn.vehicle.setSpeed(ids[0], float(platoon.v[0, k]))
            conn.simulationStep()
            present = set(conn.vehicle.getIDList())
            if k == 0:
                if present != set(ids):
                    raise DataError(
                        route_file, f"SUMO inserted {sorted(present)} of {ids} at departure"
                    )
                conn.vehicle.setSpeedMode(ids[0], 0)  # the leader ignores every safety check
            for i, vid in enumerate(ids):
                if vid in present:
                    x[i, k] = conn.vehicle.getLanePosition(vid)
                    v[i, k] = conn.vehicle.getSpeed(vid)
    finally:
        conn.close()
    text = log.read_text() if log.exists() else ""
    return SumoRun(x=x, v=v, offset=offset, follower_v0=v_start, warnings=_warnings(text), log=text)


def _held(accel_fn: AccelerationFn, hold_steps: torch.Tensor) -> AccelerationFn:
    """``accel_fn`` decided only every ``hold_steps`` (n-1,) steps per follower (steps 0, n,
    2n, ... of the rollout) and held in between: SUMO's action points."""
    held: list[torch.Tensor] = []

    def accel(step: int, state: PlatoonState) -> torch.Tensor:
        target = accel_fn(step, state)
        if held:
            target = torch.where(step % hold_steps == 0, target, held[0])
        held[:] = [target]
        return target

    return accel


def reference_followers(
    params: np.ndarray,
    leader_x: np.ndarray,
    leader_v: np.ndarray,
    follower_x0: np.ndarray,
    follower_v0: np.ndarray,
    length: np.ndarray,
    dt: float,
    delta: float = 4.0,
    safety: IDMSafety = DEFAULT_SAFETY,
    hold_steps: np.ndarray | None = None,
    tau_response: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The project's IDM followers behind a leader (:func:`simulate_followers`), with a
    driver response: the IDM acceleration held over ``hold_steps`` (n-1,) steps (SUMO's
    ``actionStepLength``) or passed through the first-order lag of ``tau_response`` (n-1,)
    s (the models' response, from zero acceleration at departure), not both.

    Shapes as :func:`simulate_followers`, one platoon: params (n-1, 5), leader (T,),
    follower state (n-1,), length (n,); returns ``(x, v)`` of the followers, (n-1, T).
    """
    if hold_steps is None and tau_response is None:
        x, v = simulate_followers(
            params[None], leader_x[None], leader_v[None], follower_x0[None],
            follower_v0[None], length, dt, delta, safety,
        )  # fmt: skip
        return x[0], v[0]
    if hold_steps is not None and tau_response is not None:
        raise ValueError("pass hold_steps or tau_response, not both")
    f64 = lambda a: torch.tensor(np.asarray(a, dtype=np.float64))  # noqa: E731 (a copy)
    lx, lv = f64(leader_x)[None], f64(leader_v)[None]
    p = f64(params)[None]
    accel = idm_accel_fn(p, delta=delta, safety=safety)
    alpha = None
    if hold_steps is not None:
        accel = _held(accel, torch.as_tensor(np.asarray(hold_steps, dtype=np.int64)))
    else:
        alpha = response_alpha(f64(tau_response)[None], dt)
    n = len(np.asarray(follower_x0)) + 1
    with torch.inference_mode():
        traj = simulate_platoon(
            p, lx, lv, torch.zeros_like(lx), f64(follower_x0)[None], f64(follower_v0)[None],
            f64(length).broadcast_to((1, n)), dt, delta, safety, response=alpha, accel_fn=accel,
        )  # fmt: skip
    return traj.x[0, 1:].numpy(), traj.v[0, 1:].numpy()


def sumo_check(
    platoons: Sequence[Platoon],
    route_file: str | Path,
    work_dir: str | Path,
    settings: SumoSettings | None = None,
    safety: IDMSafety = DEFAULT_SAFETY,
    compare_euler: bool = True,
) -> pd.DataFrame:
    """SUMO versus the project's rollout, same vTypes, same leader, for each platoon.

    Each follower uses the vType of its driver in ``route_file``; the project's rollout
    (:func:`reference_followers`) gets the same parameters and action step lengths, read
    back from the file, and SUMO's leader trajectory as the boundary. A follower whose
    recorded speed at departure exceeds its v0 departs at v0 in both (SUMO refuses a
    departure above the desired speed).

    Returns:
        One row per platoon: ``speed_rmse`` (m/s, SUMO vs ours, all followers and steps),
        ``speed_max_abs`` (m/s), ``gap_rmse`` (m), ``leader_speed_max_abs`` (m/s, SUMO's
        leader vs its recording), ``leader_position_rmse`` (m, SUMO's leader, integrated
        from the recorded speeds, vs its recorded positions), ``clipped_departures``,
        ``warnings`` and, with ``compare_euler``, ``speed_rmse_euler`` (SUMO's default
        Euler position update against our ballistic rollout) and, when the file has the
        drivers' response times, ``speed_rmse_lag`` (m/s, SUMO with the action steps
        against our rollout with the first-order lag of those tau: the approximation).
    """
    settings = settings or SumoSettings()
    vtypes, _ = read_route_file(route_file)
    by_driver = vtypes.drop_duplicates("driver").set_index("driver")
    rows = {}
    for j, p in enumerate(platoons):
        missing = [d for d in p.vehicle_ids[1:] if d not in by_driver.index]
        if missing:
            raise DataError(route_file, f"no vType for driver(s) {missing} of {p.platoon_id}")
        vt = by_driver.loc[list(p.vehicle_ids[1:])]
        params = vt[list(PARAM_NAMES)].to_numpy(dtype=float)
        delta = float(vt["delta"].iloc[0])
        if not np.allclose(vt["delta"], delta):
            raise DataError(route_file, "followers of one platoon with different delta")
        v_start = np.minimum(p.v[1:, 0], params[:, PARAM_NAMES.index("v0")])
        step = vt["action_step_length"].fillna(settings.step_length).to_numpy(dtype=float)
        hold = np.rint(step / settings.step_length).astype(int)
        hold_steps = hold if (hold > 1).any() else None
        taus = vt["tau_response"].to_numpy(dtype=float)
        runs = {}
        schemes = [settings.ballistic] + ([False] if compare_euler and settings.ballistic else [])
        for ballistic in schemes:
            s = SumoSettings(**{**settings.__dict__, "ballistic": ballistic})
            runs[ballistic] = simulate_in_sumo(
                p, route_file, vt["id"].tolist(), Path(work_dir) / f"{j:03d}", s, v_start
            )
        row: dict[str, Any] = {"followers": p.n_vehicles - 1, "steps": p.n_steps}
        for ballistic, run in runs.items():
            followers = (params, run.x[0], run.v[0], run.x[1:, 0], run.v[1:, 0], p.length, p.dt)
            ours_x, ours_v = reference_followers(*followers, delta, safety, hold_steps=hold_steps)
            e_v = run.v[1:] - ours_v
            if ballistic == settings.ballistic:
                gap_sumo = run.x[:-1] - run.x[1:] - p.length[:-1, None]
                x_all = np.concatenate([run.x[:1], ours_x])
                gap_ours = x_all[:-1] - x_all[1:] - p.length[:-1, None]
                row.update(
                    speed_rmse=float(np.sqrt(np.mean(e_v**2))),
                    speed_max_abs=float(np.abs(e_v).max()),
                    gap_rmse=float(np.sqrt(np.mean((gap_sumo - gap_ours) ** 2))),
                    leader_speed_max_abs=float(np.abs(run.v[0] - p.v[0]).max()),
                    leader_position_rmse=float(
                        np.sqrt(np.mean((run.x[0] - run.offset - p.x[0]) ** 2))
                    ),
                    clipped_departures=int((v_start < p.v[1:, 0]).sum()),
                    warnings=len(run.warnings),
                )
                if np.isfinite(taus).all():
                    _, lag_v = reference_followers(*followers, delta, safety, tau_response=taus)
                    row["speed_rmse_lag"] = float(np.sqrt(np.mean((run.v[1:] - lag_v) ** 2)))
            else:
                row["speed_rmse_euler"] = float(np.sqrt(np.mean(e_v**2)))
        rows[p.platoon_id] = row
    out = pd.DataFrame.from_dict(rows, orient="index")
    out.index.name = "platoon"
    return out
