"""Do driver models keep the drivers' energy ranking? (Wilhelem et al. 2017, sec. VII-B:
the comparison of drivers behind the same leader, Tables VI-VII.)

A driver's *energy factor* is the energy of its speed profile over that of the leader it
follows (road load, the same samples): 1.2 means 20 % more than its leader spent. The
recorded factors rank the drivers; a model of each driver ranks them again,

- **behind its own leader**: the factor of the model's profile behind the driver's
  recorded leader (what the energy tables compare, as a ranking);
- **behind common leaders** (the use case): every driver's model behind every leader of
  the set in turn, its factor averaged over the leaders, so that all drivers meet the
  same traffic.

The agreement is Spearman's rank correlation with a two-sided permutation p-value.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pandas as pd
from scipy import stats

from cpidlm.data.platoon import Platoon


def _pearson_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pearson correlation of ``a`` (n,) with every row of ``b`` (k, n)."""
    a = a - a.mean()
    b = b - b.mean(axis=-1, keepdims=True)
    den = np.sqrt((a**2).sum() * (b**2).sum(axis=-1))
    return np.where(den > 0, (b @ a) / np.where(den > 0, den, 1.0), 0.0)


def spearman_permutation(
    x: Sequence[float], y: Sequence[float], n_permutations: int = 10_000, seed: int = 0
) -> tuple[float, float]:
    """Spearman's rho of ``x`` and ``y`` and its two-sided permutation p-value.

    Args:
        x, y: paired values (n,), n >= 3, finite.
        n_permutations: random reorderings of ``y`` the null distribution is drawn from.
        seed: of the permutations.

    Returns:
        ``(rho, p)`` with ``p = (1 + #{|rho_perm| >= |rho|}) / (1 + n_permutations)``.

    Raises:
        ValueError: for fewer than 3 pairs, unequal lengths or non-finite values.
    """
    xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if xa.shape != ya.shape or xa.ndim != 1:
        raise ValueError(f"x and y must be paired 1-D sequences, got {xa.shape} and {ya.shape}")
    if len(xa) < 3 or not (np.isfinite(xa).all() and np.isfinite(ya).all()):
        raise ValueError("a rank correlation needs at least 3 finite pairs")
    rx, ry = stats.rankdata(xa), stats.rankdata(ya)  # ties share their mean rank
    rho = float(_pearson_rows(rx, ry[None])[0])
    rng = np.random.default_rng(seed)
    shuffled = rng.permuted(np.broadcast_to(ry, (n_permutations, len(ry))), axis=1)
    null = _pearson_rows(rx, shuffled)
    p = (1 + int(np.sum(np.abs(null) >= abs(rho) - 1e-12))) / (1 + n_permutations)
    return rho, float(p)


EnergyFn = Callable[[np.ndarray, Platoon], float]
"""Energy (any unit) of a follower speed profile (T,) driven in a pair's recording."""

DriveFn = Callable[[object, Platoon], np.ndarray]
"""Follower speed (T,) of a model driving behind a pair's recorded leader."""


def energy_factors(
    profiles: Mapping[str, np.ndarray], pairs: Sequence[Platoon], energy: EnergyFn
) -> pd.Series:
    """Per pair (platoon id): the energy of its follower profile over its leader's."""
    by_id = {p.platoon_id: p for p in pairs}
    return pd.Series(
        {pid: energy(v, by_id[pid]) / energy(by_id[pid].v[0], by_id[pid]) for pid, v in
         profiles.items()}  # fmt: skip
    )


def common_leader_factors(
    models: Mapping[str, object], pairs: Sequence[Platoon], drive: DriveFn, energy: EnergyFn
) -> pd.Series:
    """Per driver (the platoon id its model came from): the mean over every pair's leader
    of the energy factor of that driver's model driving behind it."""
    leader_energy = {p.platoon_id: energy(p.v[0], p) for p in pairs}
    return pd.Series(
        {pid: float(np.mean([energy(drive(model, p), p) / leader_energy[p.platoon_id]
                             for p in pairs])) for pid, model in models.items()}  # fmt: skip
    )


def ranking_row(
    recorded: pd.Series, simulated: pd.Series, n_permutations: int = 10_000
) -> dict[str, float]:
    """Spearman rho and permutation p over the drivers both series hold with finite values,
    and their count (rho and p NaN below 3 drivers)."""
    both = pd.concat([recorded, simulated], axis=1, join="inner")
    both = both[np.isfinite(both.to_numpy()).all(axis=1)]
    if len(both) < 3:
        return {"drivers": int(len(both)), "spearman_rho": np.nan, "permutation_p": np.nan}
    rho, p = spearman_permutation(both.iloc[:, 0].to_numpy(), both.iloc[:, 1].to_numpy(),
                                  n_permutations)  # fmt: skip
    return {"drivers": int(len(both)), "spearman_rho": rho, "permutation_p": p}


def ranking_table(
    profiles: Mapping[str, Mapping[str, np.ndarray]],
    personal_models: Mapping[str, Mapping[str, object]],
    pairs: Sequence[Platoon],
    drive: DriveFn,
    energy: EnergyFn,
    n_permutations: int = 10_000,
) -> pd.DataFrame:
    """Per model of ``profiles`` (``recorded`` and constant-factor baselines aside): how
    its energy factors rank the drivers against the recorded ones, behind their own
    leaders and, for the personal models (``personal_models``: model -> platoon id ->
    that driver's model), behind every leader in turn (module docstring)."""
    recorded = energy_factors(profiles["recorded"], pairs, energy)
    rows: dict[str, dict[str, float]] = {}
    for name, prof in profiles.items():
        factors = energy_factors(prof, pairs, energy)
        finite = factors[np.isfinite(factors.to_numpy())]
        if name == "recorded" or len(finite) < 3 or np.ptp(finite.to_numpy()) < 1e-9:
            continue
        row = {f"own leader {k}": v for k, v in
               ranking_row(recorded, factors, n_permutations).items()}  # fmt: skip
        if name in personal_models:
            common = common_leader_factors(personal_models[name], pairs, drive, energy)
            row |= {f"common leaders {k}": v for k, v in
                    ranking_row(recorded, common, n_permutations).items()}  # fmt: skip
        rows[name] = row
    out = pd.DataFrame.from_dict(rows, orient="index")
    out.index.name = "model"
    return out
