"""Energy rankings: Spearman's rho with a permutation p, energy factors of drivers."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from cpidlm.data.platoon import Platoon
from cpidlm.energy.ranking import (
    common_leader_factors,
    energy_factors,
    ranking_table,
    spearman_permutation,
)


def test_spearman_matches_scipy_and_its_p_is_calibrated():
    rng = np.random.default_rng(3)
    x = rng.normal(size=15)
    y = x + rng.normal(scale=0.5, size=15)
    rho, p = spearman_permutation(x, y, n_permutations=4000)
    assert rho == pytest.approx(stats.spearmanr(x, y).statistic)
    assert p < 0.01  # strongly related
    # under the null the p-values are about uniform: a tenth of them below 0.1
    ps = [spearman_permutation(rng.normal(size=12), rng.normal(size=12), 500, seed=i)[1]
          for i in range(200)]  # fmt: skip
    assert 0.04 < np.mean(np.array(ps) < 0.1) < 0.17
    # a monotone transform keeps the ranking exactly
    assert spearman_permutation(x, np.exp(x))[0] == pytest.approx(1.0)
    assert spearman_permutation(x, -x**3)[0] == pytest.approx(-1.0)


def test_spearman_refuses_what_it_cannot_rank():
    with pytest.raises(ValueError, match="at least 3"):
        spearman_permutation([1.0, 2.0], [2.0, 1.0])
    with pytest.raises(ValueError, match="paired"):
        spearman_permutation([1.0, 2.0, 3.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="finite"):
        spearman_permutation([1.0, 2.0, np.nan], [1.0, 2.0, 3.0])


def _pair(pid: str, leader_speed: np.ndarray, follower_speed: np.ndarray) -> Platoon:
    v = np.stack([leader_speed, follower_speed])
    x = np.cumsum(v, axis=1) * 0.1 + np.array([[30.0], [0.0]])
    return Platoon(pid, ("l", pid), x, v, np.zeros_like(v), np.array([4.5, 4.5]), 0.1)


def test_energy_factors_and_common_leaders():
    t = np.arange(100) * 0.1
    pairs = [_pair(f"p{i}", 10 + np.sin(t * (i + 1)), 10 + 1.5 * np.sin(t * (i + 1)))
             for i in range(4)]  # fmt: skip
    energy = lambda v, p: float(np.sum(np.maximum(np.diff(v), 0.0)))  # noqa: E731
    f = energy_factors({p.platoon_id: p.v[1] for p in pairs}, pairs, energy)
    np.testing.assert_allclose(f.to_numpy(), 1.5)  # the follower swings 1.5 times as much
    # a "model" that scales its leader's speed swings by a driver's own gain
    gains = {"p0": 1.2, "p1": 2.0, "p2": 0.8, "p3": 1.5}
    models = {pid: g for pid, g in gains.items()}
    drive = lambda g, p: 10 + g * (p.v[0] - 10)  # noqa: E731
    common = common_leader_factors(models, pairs, drive, energy)
    np.testing.assert_allclose(common[list(gains)].to_numpy(), list(gains.values()))
    profiles = {
        "recorded": {p.platoon_id: 10 + gains[p.platoon_id] * (p.v[0] - 10) for p in pairs},
        "personal": {p.platoon_id: drive(gains[p.platoon_id], p) for p in pairs},
        "pooled": {p.platoon_id: drive(1.3, p) for p in pairs},  # one factor: not ranked
    }
    table = ranking_table(profiles, {"personal": models}, pairs, drive, energy, 200)
    assert list(table.index) == ["personal"]
    assert table.loc["personal", "own leader spearman_rho"] == pytest.approx(1.0)
    assert table.loc["personal", "common leaders spearman_rho"] == pytest.approx(1.0)
    assert isinstance(table, pd.DataFrame)
