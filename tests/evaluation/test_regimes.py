"""The regime rule and the speed bins, on constructed leaders, and the grouped errors."""

import numpy as np
import pytest

from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.data.windows import make_windows
from cpidlm.evaluation.evaluate import evaluate_model, regime_grouping, speed_bin_grouping
from cpidlm.evaluation.regimes import (
    RegimeRule,
    SpeedBins,
    front_vehicle_series,
    select_regime,
    window_regimes,
)
from cpidlm.models.reference import ConstantSpeed

DT = 0.1


def _platoon(leader_v: np.ndarray, pid: str, n: int = 3, spacing: float = 25.0) -> Platoon:
    """Every vehicle drives the leader's speed profile, ``spacing`` m apart (front to front)."""
    a = np.gradient(leader_v, DT)
    x0 = np.concatenate([[0.0], np.cumsum(leader_v[:-1] * DT)])
    return Platoon(
        platoon_id=pid,
        vehicle_ids=tuple(f"{pid}:{i}" for i in range(n)),
        x=np.stack([x0 - spacing * i for i in range(n)]),
        v=np.tile(leader_v, (n, 1)),
        a=np.tile(a, (n, 1)),
        length=np.full(n, 4.5),
        dt=DT,
    )


STEPS = 100  # one window of P = 50 + F = 50
t = DT * np.arange(STEPS)
STEADY = 12.0 + 0.2 * np.sin(2 * np.pi * t / 10.0)  # range 0.4 m/s, |a| <= 0.13 m/s^2
WAVE = 10.0 + 3.0 * np.sin(2 * np.pi * t / 10.0)  # range 6 m/s, min a -1.9 m/s^2
BRAKE = np.where((t >= 3.0) & (t < 3.5), 12.0 - 3.0 * (t - 3.0), 12.0)  # -3 m/s^2, 1.5 m/s drop
BRAKE = np.where(t >= 3.5, 10.5, BRAKE)


def test_rule_labels_constructed_leaders():
    rule = RegimeRule(speed_range=4.0, min_accel=-2.0)
    ws = make_windows(
        [_platoon(STEADY, "steady"), _platoon(WAVE, "wave"), _platoon(BRAKE, "brake")],
        50,
        50,
        5,
        kind="platoon",
    )
    assert len(ws) == 3
    codes = window_regimes(ws, rule)
    by_id = dict(zip(ws.platoon_ids[ws.window_platoon], codes, strict=True))
    # the wave by its speed range (6 m/s), the brake by its deceleration (-3 m/s^2) alone
    assert by_id == {"steady": 0, "wave": 1, "brake": 1}
    v, a = front_vehicle_series(ws)
    assert np.ptp(v[1]) == pytest.approx(6.0, abs=0.05) and np.ptp(v[2]) < 4.0
    assert a[2].min() <= -2.0 and a[1].min() > -2.0
    # thresholds are inclusive, and loosening them turns the wave steady
    assert window_regimes(ws, RegimeRule(speed_range=np.ptp(v[1]), min_accel=-2.0))[1] == 1
    assert window_regimes(ws, RegimeRule(speed_range=6.5, min_accel=-2.0))[1] == 0
    assert window_regimes(ws, RegimeRule(speed_range=6.5, min_accel=-3.5))[2] == 0


def test_pair_windows_use_their_own_front_vehicle():
    # a follower of a steady leader inside an oscillating platoon: pair windows behind the
    # wave leader are oscillation, the rule reads the window's front vehicle
    p = _platoon(WAVE, "wave")
    v = p.v.copy()
    v[1:] = STEADY
    steady_followers = Platoon(p.platoon_id, p.vehicle_ids, p.x, v, p.a * 0, p.length, DT)
    ws = make_windows([steady_followers], 50, 50, 5, kind="pair")
    codes = window_regimes(ws, RegimeRule())
    assert list(ws.window_first) == [0, 1] and list(codes) == [1, 0]


def test_select_regime_and_errors():
    ws = make_windows([_platoon(STEADY, "s"), _platoon(WAVE, "w")], 50, 50, 5, kind="platoon")
    codes = window_regimes(ws, RegimeRule())
    osc, osc_codes = select_regime(ws, codes, "oscillation")
    assert len(osc) == 1 and list(osc.platoon_ids[osc.window_platoon]) == ["w"]
    assert list(osc_codes) == [1]
    assert select_regime(ws, codes, "all")[0] is ws
    only_steady = make_windows([_platoon(STEADY, "s")], 50, 50, 5, kind="platoon")
    with pytest.raises(DataError, match="no oscillation window"):
        select_regime(only_steady, window_regimes(only_steady, RegimeRule()), "oscillation")
    with pytest.raises(DataError, match="eval.regime"):
        select_regime(ws, codes, "jam")
    with pytest.raises(DataError, match="min_accel"):
        RegimeRule(min_accel=1.0)


def test_speed_bins():
    bins = SpeedBins.from_edges([0, 5, 10])
    assert bins.labels == ["[0, 5)", "[5, 10)", ">= 10"]
    np.testing.assert_array_equal(bins.codes([0.0, 4.99, 5.0, 9.9, 10.0, 30.0]), [0, 0, 1, 1, 2, 2])
    with pytest.raises(DataError, match="increasing"):
        SpeedBins.from_edges([0, 10, 5])


def test_groups_partition_the_overall_errors():
    platoons = [_platoon(STEADY, "s"), _platoon(WAVE, "w", n=4), _platoon(BRAKE, "b")]
    ws = make_windows(platoons, 50, 40, 10, kind="platoon")
    codes = window_regimes(ws, RegimeRule())
    bins = SpeedBins.from_edges([0, 9, 11.5])
    result = evaluate_model(
        ConstantSpeed(), ws, groupings=[regime_grouping(codes), speed_bin_grouping(bins)]
    )
    for grouping in ("regime", "speed_bin"):
        parts = result.groups[grouping].values()
        assert sum(acc.n_windows_followers for acc in parts) == result.overall.n_windows_followers
        np.testing.assert_allclose(
            sum(acc.sse["speed"] for acc in parts), result.overall.sse["speed"], rtol=1e-12
        )
    # the steady platoon's followers alone make up the steady group
    steady_only = make_windows([platoons[0]], 50, 40, 10, kind="platoon")
    alone = evaluate_model(ConstantSpeed(), steady_only).overall.summary([40])
    grouped = result.groups["regime"]["steady"].summary([40])
    assert grouped["speed_rmse"][40] == pytest.approx(alone["speed_rmse"][40], rel=1e-9)
    # speed bins: each follower by its own speed at the prediction time
    v_t = np.concatenate([ws.gather([i]).v[0, 1:, ws.history - 1].numpy() for i in range(len(ws))])
    counts = {lab: acc.n_windows_followers for lab, acc in result.groups["speed_bin"].items()}
    expected = np.bincount(bins.codes(v_t), minlength=3)
    assert [counts[lab] for lab in bins.labels] == list(expected)
