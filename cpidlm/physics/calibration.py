"""IDM calibration (the paper's IDM baseline): DIRECT global search, then SLSQP refinement.

The objective is the error of a *closed-loop* simulation: every follower of the data set
is driven by the IDM from its recorded initial state behind the recorded trajectory of
the vehicle ahead (``pairs``), or the whole platoon is rolled out behind its recorded
leader with follower ``i`` reading the *simulated* follower ``i - 1`` (``platoon``). One
parameter set is fitted to the whole set (:func:`calibrate_idm`) or one per driver
(:func:`calibrate_per_driver`). Each objective evaluation simulates every trajectory of
the set as one NumPy batch (float64, no autograd: the optimisers need values only).

Objectives (errors pooled over all followers and all valid samples):

- ``speed``: RMSE of speed, m/s (the paper's choice);
- ``gap``: RMSE of net gap, m;
- ``mixed``: ``RMSE_v / RMS(v_true) + RMSE_gap / RMS(gap_true)``, dimensionless, so
  neither term dominates by its units.

Both optimisers work in the unit box (parameters scaled to ``[0, 1]`` by the bounds), and
SLSQP minimises the mean squared error (smooth, unlike its square root at a perfect fit).

Command line (writes a parameter file)::

    python -m cpidlm.physics.calibration --out outputs/calibration/idm_ngsim_train.json
    python -m cpidlm.physics.calibration --data ngsim_i80_pairs --split all --per-driver \
        --out outputs/calibration/idm_per_driver.json     # batched over drivers

Per-driver calibration of many drivers is faster batched
(:mod:`cpidlm.physics.batch_calibration`); :func:`calibrate_per_driver` is the sequential
reference.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from scipy import optimize

from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.physics.idm import (
    DEFAULT_SAFETY,
    PARAM_NAMES,
    PARAM_UNITS,
    IDMBounds,
    IDMSafety,
)
from cpidlm.physics.rollout import simulate_followers

Objective = Literal["speed", "gap", "mixed"]
Mode = Literal["pairs", "platoon"]
OBJECTIVES: tuple[str, ...] = ("speed", "gap", "mixed")


@dataclass
class CalibrationData:
    """Recorded trajectories prepared for batched closed-loop simulation.

    Row ``j`` is one simulated unit: a leader (boundary) and ``n_followers`` followers
    behind it (1 for pairs). Trajectories of different lengths are padded at the end by
    repeating the last sample and masked out of the objective.

    Attributes:
        leader_x, leader_v: boundary position (m) and speed (m/s), (B, T).
        follower_x, follower_v: recorded followers, (B, n_followers, T).
        length: vehicle lengths, m, (B, n_followers + 1), boundary vehicle first.
        mask: True where a sample is real (not padding), (B, T).
        dt: step, s.
        follower_ids: vehicle id of each follower, (B, n_followers) nested tuples.
        description: what the data is (source, counts, subsampling), saved with results.
    """

    leader_x: np.ndarray
    leader_v: np.ndarray
    follower_x: np.ndarray
    follower_v: np.ndarray
    length: np.ndarray
    mask: np.ndarray
    dt: float
    follower_ids: tuple[tuple[str, ...], ...]
    description: dict[str, Any] = field(default_factory=dict)

    @property
    def n_units(self) -> int:
        return int(self.leader_x.shape[0])

    @property
    def n_samples(self) -> int:
        """Number of valid (follower, time) samples the objective pools."""
        return int(self.mask.sum()) * int(self.follower_x.shape[1])

    def true_gap(self) -> np.ndarray:
        """Recorded net gaps of the followers, m, (B, n_followers, T)."""
        x_ahead = np.concatenate([self.leader_x[:, None], self.follower_x[:, :-1]], axis=1)
        return x_ahead - self.follower_x - self.length[:, :-1, None]

    def select(self, rows: np.ndarray | Sequence[int], note: str | None = None) -> CalibrationData:
        """The sub-batch of the given rows (e.g. one driver's pairs)."""
        rows = np.asarray(rows, dtype=int)
        desc = dict(self.description)
        desc["n_units"] = int(rows.size)
        if note:
            desc["selection"] = note
        return CalibrationData(
            leader_x=self.leader_x[rows],
            leader_v=self.leader_v[rows],
            follower_x=self.follower_x[rows],
            follower_v=self.follower_v[rows],
            length=self.length[rows],
            mask=self.mask[rows],
            dt=self.dt,
            follower_ids=tuple(self.follower_ids[i] for i in rows),
            description=desc,
        )


def _pad_last(arrays: list[np.ndarray], n_steps: int) -> np.ndarray:
    """Stack arrays (..., T_i) into (N, ..., n_steps), padding by the last sample."""
    out = []
    for arr in arrays:
        pad = n_steps - arr.shape[-1]
        if pad:
            arr = np.concatenate([arr, np.repeat(arr[..., -1:], pad, axis=-1)], axis=-1)
        out.append(arr)
    return np.stack(out)


def prepare_calibration_data(
    platoons: Sequence[Platoon],
    mode: Mode = "pairs",
    window: int | None = None,
    stride: int | None = None,
    max_units: int | None = None,
    seed: int = 0,
    source: str = "",
) -> CalibrationData:
    """Turn platoons into the batch the calibration simulates.

    Args:
        platoons: recorded platoons (SI units, a common ``dt``).
        mode: ``pairs``: every follower of every platoon becomes a unit of its own behind
            the recorded vehicle ahead; ``platoon``: one unit per platoon, leader = vehicle
            0, all followers simulated together (follower i reads simulated i - 1).
        window: if given, cut each unit into windows of this many steps (each simulated
            from its recorded initial state); ``None`` simulates whole trajectories.
        stride: steps between window starts (default ``window``: no overlap).
        max_units: if given and exceeded, a seeded random subset of this many units is
            kept (recorded in the description).
        seed: seed of that subset.
        source: name of the data set, saved in the description.

    Returns:
        :class:`CalibrationData`.
    """
    if not platoons:
        raise DataError(source or "calibration data", "no platoons given: nothing to fit")
    dts = {round(p.dt, 9) for p in platoons}
    if len(dts) != 1:
        raise DataError(source or "calibration data", f"platoons have different dt {dts}; resample")
    dt = platoons[0].dt
    units: list[tuple[np.ndarray, np.ndarray, np.ndarray, tuple[str, ...]]] = []
    for p in platoons:
        if p.n_vehicles < 2:
            continue
        if mode == "pairs":
            for i in range(1, p.n_vehicles):
                sel = [i - 1, i]
                units.append((p.x[sel], p.v[sel], p.length[sel], (p.vehicle_ids[i],)))
        elif mode == "platoon":
            units.append((p.x, p.v, p.length, tuple(p.vehicle_ids[1:])))
        else:
            raise ValueError(f"mode must be 'pairs' or 'platoon', got {mode!r}")
    if not units:
        raise DataError(source or "calibration data", "no platoon has a follower (>= 2 vehicles)")
    n_raw_units = len(units)
    if window is not None:
        if window < 2:
            raise ValueError(f"window must be at least 2 steps, got {window}")
        step = stride or window
        cut = []
        for x, v, length, ids in units:
            for start in range(0, x.shape[1] - window + 1, step):
                cut.append(
                    (x[:, start : start + window], v[:, start : start + window], length, ids)
                )
        units = cut
        if not units:
            raise DataError(source, f"no trajectory is {window} steps long; use a shorter window")
    desc: dict[str, Any] = {
        "source": source,
        "mode": mode,
        "n_platoons": len(platoons),
        "n_trajectories": n_raw_units,
        "window_steps": window,
        "window_stride_steps": (stride or window) if window else None,
        "dt_s": dt,
    }
    if max_units is not None and len(units) > max_units:
        rng = np.random.default_rng(seed)
        keep = np.sort(rng.choice(len(units), size=max_units, replace=False))
        desc["subsampled"] = f"{max_units} of {len(units)} units chosen at random (seed {seed})"
        units = [units[i] for i in keep]
    n_steps = max(u[0].shape[1] for u in units)
    x = _pad_last([u[0] for u in units], n_steps)
    v = _pad_last([u[1] for u in units], n_steps)
    mask = _pad_last([np.ones(u[0].shape[1], dtype=bool) for u in units], n_steps)
    mask[:, 1:] &= np.stack([np.arange(1, n_steps) < u[0].shape[1] for u in units])
    mask[:, 0] = False  # the initial state is given, not predicted
    desc["n_units"] = len(units)
    desc["n_followers_per_unit"] = int(x.shape[1] - 1)
    desc["n_steps_max"] = int(n_steps)
    return CalibrationData(
        leader_x=x[:, 0],
        leader_v=v[:, 0],
        follower_x=x[:, 1:],
        follower_v=v[:, 1:],
        length=np.stack([u[2] for u in units]),
        mask=mask,
        dt=dt,
        follower_ids=tuple(u[3] for u in units),
        description=desc,
    )


def simulation_errors(
    params: np.ndarray,
    data: CalibrationData,
    delta: float = 4.0,
    safety: IDMSafety = DEFAULT_SAFETY,
) -> dict[str, float]:
    """Closed-loop simulation errors of one parameter set (5,) over the whole batch.

    Returns:
        ``{"rmse_speed": m/s, "rmse_gap": m, "mixed": -, "mse_speed", "mse_gap"}`` pooled
        over all followers and valid samples.
    """
    x_sim, v_sim = simulate_followers(
        np.asarray(params, dtype=np.float64),
        data.leader_x,
        data.leader_v,
        data.follower_x[..., 0],
        data.follower_v[..., 0],
        data.length,
        data.dt,
        delta,
        safety,
    )
    mask = np.broadcast_to(data.mask[:, None], v_sim.shape)
    n = mask.sum()
    mse_v = float((((v_sim - data.follower_v) ** 2) * mask).sum() / n)
    # gap error of follower i: (x_ahead_sim - x_ahead_true) - (x_i_sim - x_i_true)
    err_x = x_sim - data.follower_x
    err_ahead = np.concatenate([np.zeros_like(err_x[:, :1]), err_x[:, :-1]], axis=1)
    mse_gap = float((((err_ahead - err_x) ** 2) * mask).sum() / n)
    rms_v = np.sqrt((data.follower_v**2 * mask).sum() / n)
    rms_gap = np.sqrt((data.true_gap() ** 2 * mask).sum() / n)
    return {
        "rmse_speed": float(np.sqrt(mse_v)),
        "rmse_gap": float(np.sqrt(mse_gap)),
        "mixed": float(np.sqrt(mse_v) / rms_v + np.sqrt(mse_gap) / rms_gap),
        "mse_speed": mse_v,
        "mse_gap": mse_gap,
        "_rms_v": float(rms_v),
        "_rms_gap": float(rms_gap),
    }


def _smooth_objective(errors: dict[str, float], objective: str) -> float:
    """Monotone, smooth version of the objective for the optimisers."""
    if objective == "speed":
        return errors["mse_speed"]
    if objective == "gap":
        return errors["mse_gap"]
    # a sum of normalised MSEs: smooth at a perfect fit, same minimiser family as "mixed"
    return errors["mse_speed"] / errors["_rms_v"] ** 2 + errors["mse_gap"] / errors["_rms_gap"] ** 2


@dataclass
class CalibrationResult:
    """A calibrated IDM parameter set and how it was obtained.

    Attributes:
        params: calibrated values by name (SI units, see ``units``).
        units: unit of each parameter.
        objective: ``speed``, ``gap`` or ``mixed``.
        objective_value: final objective (RMSE in m/s or m, or the mixed score).
        rmse_speed, rmse_gap: closed-loop errors of the final parameters, m/s and m.
        direct_params, direct_objective_value: the DIRECT stage's best point and value.
        n_evaluations: simulations run (DIRECT + SLSQP).
        elapsed_s: wall time, s.
        delta: IDM exponent used (fixed).
        fixed: parameters held fixed (not calibrated), by name.
        bounds: search box by name.
        data: description of the data (source, counts, windows, subsampling).
        driver: the follower id for per-driver results, else None.
    """

    params: dict[str, float]
    units: dict[str, str]
    objective: str
    objective_value: float
    rmse_speed: float
    rmse_gap: float
    direct_params: dict[str, float]
    direct_objective_value: float
    n_evaluations: int
    elapsed_s: float
    delta: float
    fixed: dict[str, float]
    bounds: dict[str, tuple[float, float]]
    data: dict[str, Any]
    driver: str | None = None

    def vector(self) -> np.ndarray:
        """Parameters as an array (5,) in :data:`PARAM_NAMES` order."""
        return np.array([self.params[n] for n in PARAM_NAMES])

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _evaluation_bar(direct_maxfun: int, enabled: bool):
    """A tqdm bar over objective evaluations (DIRECT's budget as the first total), shown on
    a terminal only; None when disabled."""
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=direct_maxfun,
        desc="IDM calibration (DIRECT)",
        unit="eval",
        disable=None,
        leave=False,
        mininterval=1.0,
    )


def calibrate_idm(
    data: CalibrationData,
    objective: Objective = "speed",
    bounds: IDMBounds | None = None,
    delta: float = 4.0,
    safety: IDMSafety = DEFAULT_SAFETY,
    fixed: dict[str, float] | None = None,
    direct_maxfun: int = 1500,
    slsqp_maxiter: int = 200,
    driver: str | None = None,
    progress: bool = False,
) -> CalibrationResult:
    """Fit one IDM parameter set to every trajectory of ``data``: DIRECT, then SLSQP.

    Args:
        data: trajectories from :func:`prepare_calibration_data`.
        objective: ``speed`` (default, paper), ``gap`` or ``mixed``; see the module doc.
        bounds: search box (default: :func:`cpidlm.physics.idm` bounds).
        delta: IDM exponent (not calibrated).
        safety: IDM numerical-safety settings (as used by every model).
        fixed: parameters to hold at given values, e.g. ``{"b": 1.67}``.
        direct_maxfun: evaluation budget of the DIRECT stage.
        slsqp_maxiter: iteration cap of the SLSQP refinement.
        driver: id recorded in the result (per-driver calibration).
        progress: a tqdm bar over the objective evaluations (on a terminal), for the
            calibrations that take minutes (one global IDM on a whole training split).

    Returns:
        :class:`CalibrationResult`.
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    bounds = bounds or IDMBounds()
    fixed = dict(fixed or {})
    unknown = set(fixed) - set(PARAM_NAMES)
    if unknown:
        raise ValueError(f"fixed names {sorted(unknown)} are not IDM parameters {PARAM_NAMES}")
    lo, hi = bounds.low_numpy(), bounds.high_numpy()
    free = np.array([n not in fixed for n in PARAM_NAMES])
    if not free.any():
        raise ValueError("every parameter is fixed: nothing to calibrate")
    base = np.array([fixed.get(n, np.nan) for n in PARAM_NAMES], dtype=np.float64)
    n_evals = 0
    start = time.perf_counter()
    bar = _evaluation_bar(direct_maxfun, progress)

    def to_params(u: np.ndarray) -> np.ndarray:
        p = base.copy()
        p[free] = lo[free] + (hi[free] - lo[free]) * np.clip(u, 0.0, 1.0)
        return p

    def loss(u: np.ndarray) -> float:
        nonlocal n_evals
        n_evals += 1
        value = _smooth_objective(simulation_errors(to_params(u), data, delta, safety), objective)
        if bar is not None:
            bar.update(1)
        return value if np.isfinite(value) else 1e12

    n_free = int(free.sum())
    direct = optimize.direct(
        loss, [(0.0, 1.0)] * n_free, maxfun=direct_maxfun, locally_biased=True, eps=1e-4
    )
    u_direct = np.asarray(direct.x)
    if bar is not None:
        bar.set_description("IDM calibration (SLSQP)")
    refined = optimize.minimize(
        loss,
        u_direct,
        method="SLSQP",
        bounds=[(0.0, 1.0)] * n_free,
        options={"maxiter": slsqp_maxiter, "ftol": 1e-14},
    )
    if bar is not None:
        bar.close()
    u_best = refined.x if refined.fun <= direct.fun else u_direct
    best = to_params(u_best)
    errors = simulation_errors(best, data, delta, safety)
    direct_errors = simulation_errors(to_params(u_direct), data, delta, safety)
    key = {"speed": "rmse_speed", "gap": "rmse_gap", "mixed": "mixed"}[objective]
    return CalibrationResult(
        params={n: float(best[i]) for i, n in enumerate(PARAM_NAMES)},
        units=dict(PARAM_UNITS),
        objective=objective,
        objective_value=errors[key],
        rmse_speed=errors["rmse_speed"],
        rmse_gap=errors["rmse_gap"],
        direct_params={n: float(to_params(u_direct)[i]) for i, n in enumerate(PARAM_NAMES)},
        direct_objective_value=direct_errors[key],
        n_evaluations=n_evals,
        elapsed_s=time.perf_counter() - start,
        delta=float(delta),
        fixed=fixed,
        bounds={n: tuple(getattr(bounds, n)) for n in PARAM_NAMES},
        data=dict(data.description, n_samples=data.n_samples),
        driver=driver,
    )


def calibrate_per_driver(
    data: CalibrationData, min_samples: int = 50, progress: bool = False, **kwargs: Any
) -> dict[str, CalibrationResult]:
    """One parameter set per follower id, fitted on all of that driver's pair units.

    Only ``pairs`` data qualifies (in ``platoon`` mode a unit mixes several drivers).

    Args:
        data: ``pairs``-mode :class:`CalibrationData`.
        min_samples: drivers with fewer valid samples are skipped (too little to fit).
        progress: a tqdm bar over the drivers (on a terminal).
        **kwargs: passed to :func:`calibrate_idm` (objective, bounds, budgets, ...).

    Returns:
        ``{driver_id: CalibrationResult}``.
    """
    if data.follower_x.shape[1] != 1:
        raise ValueError("per-driver calibration needs pairs data (mode='pairs')")
    rows_by_driver: dict[str, list[int]] = {}
    for row, ids in enumerate(data.follower_ids):
        rows_by_driver.setdefault(ids[0], []).append(row)
    from tqdm import tqdm

    results = {}
    drivers = tqdm(rows_by_driver.items(), total=len(rows_by_driver), desc="IDM per driver",
                   unit="driver", disable=None if progress else True, leave=False)  # fmt: skip
    for driver, rows in drivers:
        sub = data.select(rows, note=f"driver {driver}")
        if sub.n_samples < min_samples:
            continue
        results[driver] = calibrate_idm(sub, driver=driver, **kwargs)
    return results


def save_parameter_file(
    results: CalibrationResult | dict[str, CalibrationResult],
    path: str | Path,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write calibrated parameters as JSON (names, units, objective, data description).

    One result is written as ``{"kind": "idm_parameters", "global": {...}}``; a dict of
    per-driver results as ``{"kind": "idm_parameters", "drivers": {id: {...}}}``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload: dict[str, Any] = {"kind": "idm_parameters", "parameter_names": list(PARAM_NAMES)}
    if isinstance(results, CalibrationResult):
        payload["global"] = results.to_dict()
    else:
        payload["drivers"] = {k: r.to_dict() for k, r in results.items()}
    if extra:
        payload.update(extra)
    path.write_text(json.dumps(payload, indent=2, default=float) + "\n")
    return path


def load_parameter_file(path: str | Path) -> dict[str, Any]:
    """Read a file written by :func:`save_parameter_file` (plain dicts)."""
    path = Path(path)
    try:
        payload = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise DataError(path, f"cannot read IDM parameter file ({err})") from err
    if payload.get("kind") != "idm_parameters":
        raise DataError(path, "not an IDM parameter file (missing kind: idm_parameters)")
    return payload


def _load_split(
    data_name: str, split: str, overrides: Sequence[str] = ()
) -> tuple[list[Platoon], str]:
    """Platoons of one split of a data config (``configs/data/<data_name>.yaml``), split
    exactly as ``train.py`` splits it (same reader settings, seed and weighting)."""
    from hydra import compose, initialize_config_dir

    from cpidlm.data.datamodule import prepare_data

    config_dir = Path(__file__).resolve().parents[2] / "configs"
    with initialize_config_dir(config_dir=str(config_dir), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"data={data_name}", *overrides])
    data = prepare_data(cfg.data, cache_root=cfg.paths.cache)
    for line in data.report:
        print(f"reader: {line}")
    if split == "all":
        chosen = [p for part in data.splits.values() for p in part]
    else:
        chosen = list(data.splits[split])
    if not chosen:
        raise DataError(data_name, f"split {split!r} has no platoons")
    return chosen, f"{data.name} ({split} split, {len(chosen)} platoons, data {data.fingerprint})"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Calibrate the IDM (DIRECT + SLSQP) on one split of a data config and save "
        "a JSON parameter file."
    )
    parser.add_argument("--data", default="ngsim_i80_platoons", help="data config name")
    parser.add_argument("--split", default="train", choices=["train", "val", "test", "all"])
    parser.add_argument(
        "--override", action="append", default=[], help="Hydra override, e.g. paths.data_root=..."
    )
    parser.add_argument("--mode", default="pairs", choices=["pairs", "platoon"])
    parser.add_argument("--objective", default="speed", choices=list(OBJECTIVES))
    parser.add_argument("--window", type=int, default=None, help="window length, steps")
    parser.add_argument("--max-units", type=int, default=None, help="random subset size")
    parser.add_argument("--direct-maxfun", type=int, default=1500)
    parser.add_argument("--slsqp-maxiter", type=int, default=200, help="SLSQP iteration cap")
    parser.add_argument("--per-driver", action="store_true")
    parser.add_argument(
        "--search",
        default="batched",
        choices=["batched", "sequential"],
        help="per driver: every driver's search in one batch (cpidlm.physics.batch_calibration)"
        " or DIRECT + SLSQP one driver after the other",
    )
    parser.add_argument(
        "--out", type=Path, default=Path("outputs/calibration/idm_ngsim_train.json")
    )
    args = parser.parse_args(argv)
    try:
        platoons, source = _load_split(args.data, args.split, args.override)
        data = prepare_calibration_data(
            platoons,
            mode=args.mode,
            window=args.window,
            max_units=args.max_units,
            source=source,
        )
    except DataError as err:
        print(f"error: {err}")
        return 2
    kwargs = {
        "objective": args.objective,
        "direct_maxfun": args.direct_maxfun,
        "slsqp_maxiter": args.slsqp_maxiter,
    }
    if not args.per_driver:
        kwargs["progress"] = True
    if args.per_driver and args.search == "batched":
        from cpidlm.physics.batch_calibration import calibrate_drivers_batched

        results: Any = calibrate_drivers_batched(data, objective=args.objective)
        summary = f"{len(results)} drivers calibrated (batched search)"
    elif args.per_driver:
        results = calibrate_per_driver(data, **kwargs)
        summary = f"{len(results)} drivers calibrated"
    else:
        results = calibrate_idm(data, **kwargs)
        summary = (
            ", ".join(f"{n}={results.params[n]:.3f} {PARAM_UNITS[n]}" for n in PARAM_NAMES)
            + f"; speed RMSE {results.rmse_speed:.3f} m/s, gap RMSE {results.rmse_gap:.3f} m"
            + f" ({results.n_evaluations} simulations, {results.elapsed_s:.1f} s)"
        )
    path = save_parameter_file(results, args.out)
    print(summary)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
