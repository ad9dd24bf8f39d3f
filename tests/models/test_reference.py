import numpy as np
import pytest

from cpidlm.data.windows import make_windows
from cpidlm.evaluation.evaluate import evaluate_predictor
from cpidlm.models.reference import ConstantAcceleration, ConstantSpeed
from tests.conftest import make_platoon


def test_constant_speed_is_exact_on_constant_speed_platoons():
    ws = make_windows([make_platoon(4, steps=150)], 50, 50, 5, kind="platoon")
    s = evaluate_predictor(ConstantSpeed(), ws).summary([1, 50])
    assert s["speed_rmse"][50] == pytest.approx(0.0, abs=1e-5)
    assert s["gap_rmse"][50] == pytest.approx(0.0, abs=1e-3)


def test_constant_acceleration_is_exact_on_constant_acceleration_and_floors_speed():
    ws = make_windows([make_platoon(3, steps=150, speed=10.0, accel=0.5)], 50, 50, 5)
    s = evaluate_predictor(ConstantAcceleration(), ws).summary([50])
    assert s["speed_rmse"][50] == pytest.approx(0.0, abs=1e-4)
    assert evaluate_predictor(ConstantSpeed(), ws).summary([50])["speed_rmse"][50] > 0.5
    # braking at -2 m/s^2 from 3 m/s stops after 1.5 s: the reference holds 0, never reverses
    braking = make_windows([make_platoon(2, steps=110, speed=13.0, accel=-2.0)], 50, 50, 10)
    pred = ConstantAcceleration()(braking.gather(np.arange(len(braking))))
    assert (pred.speed >= 0).all()
