"""The on-ramp highway in SUMO: SUMO's model alone, and an online IDM following cars."""

import numpy as np
import pytest

from cpidlm.simulation.predictors import ConstantIDM
from cpidlm.simulation.sumo_highway import HighwaySettings, run_highway, speed_by_density


def test_speed_by_density_takes_medians_of_full_bins():
    density = np.array([5.0] * 30 + [15.0] * 10)
    speed = np.concatenate([np.arange(30.0), np.ones(10)])
    out = speed_by_density(density, speed, np.array([0.0, 10.0, 20.0]))
    assert out[0] == pytest.approx(14.5) and np.isnan(out[1])  # 10 points: too few


@pytest.mark.slow
def test_highway_runs_with_sumo_alone_and_online(tmp_path):
    settings = HighwaySettings(duration=160.0, warmup=100.0, main_flow=3600.0, ramp_flow=600.0)
    alone = run_highway(tmp_path / "a", settings, None, "krauss", vtype_model="Krauss")
    assert alone.driven_share == 0 and alone.collisions == 0
    # about the demand leaves the road once it is full (a minute is short: wide margin)
    assert 0.5 * 4200 < alone.throughput < 1.5 * 4200
    assert alone.lane_changes > 0 and len(alone.speed) == len(alone.density) > 1000
    assert (alone.density > 0).all() and (alone.speed >= 0).all()
    idm = ConstantIDM(np.array([25.0, 1.2, 1.5, 2.0, 2.0]))
    online = run_highway(tmp_path / "o", settings, idm, "idm online", replan=5)
    assert online.driven_share > 0.8 and online.collisions == 0
    assert online.lane_changes > 0 and 10.0 < online.mean_speed < 25.0
