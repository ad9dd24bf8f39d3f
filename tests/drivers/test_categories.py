"""Threshold categories: speeding, abrupt motions, unique versus mutual places."""

import numpy as np
import pytest

from cpidlm.data.platoon import Platoon
from cpidlm.drivers.categories import (
    CategoryThresholds,
    assign_category,
    categorize_drivers,
    vehicle_tracks,
)

DT = 0.1


def _pair(pid, leader, follower, v_f, a_f, v_l=None, a_l=None, x0=0.0, period="P1", t0=0.0):
    n = len(v_f)
    v_l = np.full(n, 10.0) if v_l is None else v_l
    a_l = np.zeros(n) if a_l is None else a_l
    x_f = x0 + np.concatenate([[0.0], np.cumsum(v_f[:-1] * DT)])
    x_l = x_f + 30.0
    return Platoon(
        platoon_id=pid,
        vehicle_ids=(leader, follower),
        x=np.stack([x_l, x_f]),
        v=np.stack([v_l, v_f]),
        a=np.stack([a_l, a_f]),
        length=np.array([4.5, 4.5]),
        dt=DT,
        t0=t0,
        meta={"src": period},
    )


def _brake(n, at, peak=-3.0, width=5):
    a = np.zeros(n)
    a[at : at + width] = peak
    return a


POSTED = CategoryThresholds(
    speed_reference="posted", speed_limit=10.0, min_speed_excess=0.5, min_speeding_fraction=0.05
)


def test_the_four_categories():
    n = 300
    calm = _pair("calm", "L1", "D", np.full(n, 9.0), np.zeros(n))
    # a unique hard brake at 100 steps (station ~ 90 m)
    rookie = _pair("rookie", "L2", "B", np.full(n, 9.0), _brake(n, 100), period="P2")
    # brakes where its leader braked 3.3 s earlier (the leader is 30 m ahead): mutual
    lead_a = _brake(n, 67)
    follower = _pair("follow", "L3", "N", np.full(n, 9.0), _brake(n, 100), a_l=lead_a, period="P3")
    fast = _pair("fast", "L4", "A", np.full(n, 13.0), np.zeros(n), period="P4")
    cats, events = categorize_drivers([calm, rookie, follower, fast], POSTED)
    assert cats.loc["D", "category"] == "defensive"
    assert cats.loc["B", "category"] == "beginner" and cats.loc["B", "n_unique"] == 1
    assert cats.loc["N", "category"] == "normal" and cats.loc["N", "n_mutual"] == 1
    assert cats.loc["A", "category"] == "aggressive"
    assert cats.loc["A", "speeding_s"] == pytest.approx(n * DT)
    assert set(events["vehicle_id"]) == {"B", "N", "L3"}


def test_mutual_needs_the_same_period_and_time():
    n = 300
    a = _brake(n, 100)
    one = _pair("one", "L1", "X", np.full(n, 9.0), a, period="P1")
    other = _pair("two", "L2", "Y", np.full(n, 9.0), a, period="P2")
    cats, _ = categorize_drivers([one, other], POSTED)
    assert (cats["category"] == "beginner").all()  # same place, other period: unique
    any_period = CategoryThresholds(**{**POSTED.to_dict(), "same_period": False})
    cats, _ = categorize_drivers([one, other], any_period)
    assert (cats["category"] == "normal").all()
    late = _pair("late", "L3", "Z", np.full(n, 9.0), a, period="P1", t0=100.0)  # 100 s later
    cats, _ = categorize_drivers([one, late], POSTED)
    assert (cats["category"] == "beginner").all()


def test_short_violations_are_not_abrupt_motions():
    n = 200
    blip = _pair("blip", "L", "D", np.full(n, 9.0), _brake(n, 50, width=2))  # 0.2 s < 0.3 s
    cats, events = categorize_drivers([blip], POSTED)
    assert cats.loc["D", "category"] == "defensive" and events.empty


def test_traffic_reference_flags_the_driver_faster_than_traffic():
    n = 400
    slow = [
        _pair(
            f"s{i}", f"L{i}", f"S{i}", np.full(n, 8.0), np.zeros(n), np.full(n, 8.0), x0=-40.0 * i
        )
        for i in range(10)
    ]  # a stream of traffic at 8 m/s; the fast driver passes through it at 12 m/s
    fast = _pair("f", "LF", "F", np.full(n, 12.0), np.zeros(n), np.full(n, 12.0), x0=-200.0)
    th = CategoryThresholds(speed_reference="traffic", min_traffic_samples=5)
    cats, _ = categorize_drivers([*slow, fast], th)
    assert cats.loc["F", "speeding"] and cats.loc["F", "category"] == "aggressive"
    assert cats.loc["F", "reference_coverage"] > 0.5
    assert not cats.loc[[f"S{i}" for i in range(10)], "speeding"].any()


def test_a_vehicle_in_two_pairs_is_one_track():
    n = 50
    p1 = _pair("p1", "A", "B", np.full(n, 9.0), np.zeros(n))
    p2 = _pair("p2", "B", "C", np.full(n, 9.0), np.zeros(n))  # B leads here, same clock
    tracks = vehicle_tracks([p1, p2])
    assert set(tracks) == {"A", "B", "C"} and len(tracks["B"].t) == n


def test_rule_table():
    assert assign_category(True, 0, 0) == "aggressive"
    assert assign_category(True, 2, 3) == "aggressive"
    assert assign_category(False, 1, 1) == "beginner"
    assert assign_category(False, 0, 2) == "normal"
    assert assign_category(False, 0, 0) == "defensive"
    with pytest.raises(ValueError, match="speed_reference"):
        CategoryThresholds(speed_reference="limit")
