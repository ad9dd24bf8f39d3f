"""The road-load energy model: analytic cases, properties, input errors."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cpidlm.data.errors import DataError
from cpidlm.energy.road_load import (
    VehicleParams,
    profile_energy,
    relative_error,
    validate_profile,
    wheel_power,
)

DT = 0.1


def test_constant_speed_is_rolling_plus_drag_over_efficiency():
    car = VehicleParams()
    v = np.full(101, 20.0)  # 10 s
    e = profile_energy(v, DT, car)
    force = car.mass_kg * car.gravity * car.rolling_resistance + 0.5 * car.air_density * (
        car.drag_coefficient * car.frontal_area_m2 * 400.0
    )
    assert float(e.distance_m) == pytest.approx(200.0)
    assert float(e.energy_j) == pytest.approx(force * 200.0 / car.drivetrain_efficiency)
    assert float(e.braking_j) == 0.0


def test_inertia_is_kinetic_energy_and_regen_recovers_it():
    ideal = dict(rolling_resistance=0.0, drag_coefficient=0.0, drivetrain_efficiency=1.0)
    v = np.concatenate([np.linspace(0, 15, 51), np.linspace(15, 0, 51)[1:]])
    friction = profile_energy(v, DT, VehicleParams(**ideal))
    m = 1500.0 + 40.0
    assert float(friction.traction_j) == pytest.approx(0.5 * m * 15.0**2)
    assert float(friction.braking_j) == pytest.approx(-0.5 * m * 15.0**2)
    assert float(friction.energy_j) == pytest.approx(0.5 * m * 15.0**2)
    regen = profile_energy(
        v, DT, VehicleParams(**ideal, regenerative_braking=True, regen_efficiency=1.0)
    )
    assert float(regen.energy_j) == pytest.approx(0.0, abs=1e-6)


def test_batched_profiles_and_per_distance():
    v = np.stack([np.full(11, 10.0), np.full(11, 20.0)])
    e = profile_energy(v, DT)
    assert e.energy_j.shape == (2,) and e.energy_j[1] > e.energy_j[0]
    kwh = e.kwh_per_100km
    assert np.all(np.isfinite(kwh)) and np.isnan(profile_energy(np.zeros(5), DT).kwh_per_100km)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.integers(2, 60), elements=st.floats(0, 40)))
def test_energy_is_nonnegative_and_regen_never_costs_more(v):
    plain = profile_energy(v, DT, VehicleParams())
    regen = profile_energy(v, DT, VehicleParams(regenerative_braking=True))
    assert float(plain.energy_j) >= -1e-9
    assert float(regen.energy_j) <= float(plain.energy_j) + 1e-9
    # without regen or auxiliaries the source energy is the traction work over efficiency
    half = profile_energy(v, DT, VehicleParams(drivetrain_efficiency=0.45))
    assert float(half.energy_j) == pytest.approx(2 * float(plain.energy_j), abs=1e-6)
    assert float(plain.traction_j) == pytest.approx(0.9 * float(plain.energy_j), abs=1e-6)
    # net wheel work = traction + braking
    p = wheel_power(v, DT, VehicleParams())
    net = float(plain.traction_j + plain.braking_j)
    assert net == pytest.approx(float(np.sum(p) * DT), abs=1e-6)


def test_bad_profiles_are_clear_errors():
    with pytest.raises(DataError, match="too short"):
        profile_energy(np.array([5.0]), DT)
    with pytest.raises(DataError, match="NaN"):
        profile_energy(np.array([5.0, np.nan, 5.0]), DT)
    with pytest.raises(DataError, match="negative speeds"):
        profile_energy(np.array([5.0, -0.1, 5.0]), DT)
    with pytest.raises(DataError, match="dt must be"):
        validate_profile(np.ones(5), 0.0)
    with pytest.raises(DataError, match="reference energy is 0"):
        relative_error([1.0], [0.0])
    with pytest.raises(ValueError, match="drivetrain_efficiency"):
        VehicleParams(drivetrain_efficiency=1.5)
    assert relative_error([110.0], [100.0])[0] == pytest.approx(10.0)
