"""SUMO's emissionsDrivingCycle on our profiles, against the road-load model."""

import sys

import numpy as np
import pytest

from cpidlm.data.errors import DataError
from cpidlm.energy.road_load import VehicleParams, profile_energy
from cpidlm.energy.sumo_cycle import emissions_binary, energy_vtype_xml, sumo_profile_energy

DT = 0.1


@pytest.fixture(scope="module")
def binary():
    try:
        return emissions_binary()
    except DataError as err:
        pytest.skip(f"SUMO is not installed ({err}); pip install -e '.[sumo]'")


def test_constant_speed_matches_the_road_load_model(binary):
    car = VehicleParams(auxiliary_power_w=200.0)
    v = np.full(51, 15.0)
    sumo = sumo_profile_energy(v, DT, "Energy/unknown", car, binary=binary)
    assert sumo.energy_j == pytest.approx(float(profile_energy(v, DT, car).energy_j), rel=1e-4)
    assert sumo.rates.shape == (50, 11) and sumo.fuel_mg == 0.0


def test_dynamic_profile_agrees_within_a_few_percent(binary):
    t = np.arange(0, 30, DT)
    v = 10 + 3 * np.sin(t / 4)
    for regen in (False, True):
        car = VehicleParams(regenerative_braking=regen)
        ours = float(profile_energy(v, DT, car).energy_j)
        sumo = sumo_profile_energy(v, DT, "Energy/unknown", car, binary=binary).energy_j
        # SUMO integrates kinetic energy over 1 s steps, a small difference at 0.1 s
        assert sumo == pytest.approx(ours, rel=0.05)


def test_fuel_class_and_errors(binary, tmp_path):
    v = np.full(21, 12.0)
    fuel = sumo_profile_energy(v, DT, "HBEFA4/PC_petrol_Euro-6d", binary=binary)
    assert fuel.fuel_mg > 0 and fuel.energy_j == pytest.approx(fuel.fuel_mg * 1e-6 * 43.4e6)
    with pytest.raises(DataError, match="negative speeds"):
        sumo_profile_energy(np.array([1.0, -1.0]), DT, binary=binary)
    with pytest.raises(DataError, match="failed"):
        sumo_profile_energy(v, DT, "NoSuchModel/none", binary=binary)
    with pytest.raises(DataError, match="no emissionsDrivingCycle binary"):
        emissions_binary(sumo_home=tmp_path)


def test_vtype_carries_the_vehicle():
    xml = energy_vtype_xml(VehicleParams(mass_kg=1234.0, drag_coefficient=0.27))
    assert 'mass="1234.0"' in xml and 'key="airDragCoefficient" value="0.27"' in xml
    assert 'key="recuperationEfficiency" value="0.0"' in xml  # no regen by default


def test_missing_sumo_says_how_to_install(monkeypatch, tmp_path):
    """The binary is found like every SUMO executable (cpidlm.sumo_binaries.find_sumo)."""
    monkeypatch.setenv("SUMO_HOME", str(tmp_path / "nowhere"))
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setitem(sys.modules, "sumo", None)  # the eclipse-sumo wheel is absent
    with pytest.raises(DataError, match="pip install eclipse-sumo") as err:
        emissions_binary()
    assert "emissionsDrivingCycle" in str(err.value) and "SUMO_HOME" in str(err.value)
