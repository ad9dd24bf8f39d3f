"""The ring road in SUMO: its geometry, SUMO's own models on it, and a run driving it online."""

import re

import numpy as np
import pytest

from cpidlm.data.errors import DataError
from cpidlm.export.sumo.network import write_ring_network
from cpidlm.simulation.figures import ring_figure
from cpidlm.simulation.predictors import ConstantIDM
from cpidlm.simulation.sumo_ring import RingSettings, departure_positions, ring_vtypes, run_ring


def test_departure_positions_are_ordered_around_the_ring():
    s = RingSettings(perturbation=0.5, seed=3)
    pos = departure_positions(s)
    assert len(pos) == 22 and (np.diff(pos) > s.length).all()
    assert 0 < pos[0] and pos[-1] < s.circumference
    spacing = s.circumference / 22
    assert np.abs(pos - spacing * (np.arange(22) + 0.5)).max() <= 1.0  # offsets clipped at 2 sd
    np.testing.assert_array_equal(pos, departure_positions(RingSettings(seed=3)))
    with pytest.raises(DataError, match="do not fit"):
        RingSettings(vehicles=60)


@pytest.mark.slow
def test_ring_network_is_one_circumference_long(tmp_path):
    net = write_ring_network(tmp_path, 230.0).read_text()
    lengths = [float(m) for m in re.findall(r'<lane id="ring_\w+_0" [^>]*length="([\d.]+)"', net)]
    assert lengths == [115.0, 115.0] and 'function="internal"' not in net


@pytest.mark.slow
def test_sumo_models_and_an_online_idm_drive_the_ring(tmp_path):
    settings = RingSettings(duration=30.0, seed=1)
    vtypes = ring_vtypes(settings, tmp_path / "krauss.rou.xml", model="Krauss")
    krauss = run_ring(tmp_path / "k", settings, label="krauss", vtype_file=vtypes,
                      vtype_ids=["ring_Krauss"] * 22)  # fmt: skip
    assert krauss.v.shape == (22, 300) and not krauss.driven.any()
    assert krauss.collisions == 0 and np.nanmin(krauss.gap) > 0
    # positions are unwrapped and consistent with SUMO's gaps: car i + 1 ahead of car i
    ahead = np.roll(krauss.position, -1, axis=0)
    ahead[-1] += settings.circumference
    np.testing.assert_allclose(ahead - krauss.position - settings.length, krauss.gap, atol=1e-6)
    assert (np.diff(krauss.position, axis=1) >= -1e-9).all()

    idm = ConstantIDM(np.array([12.0, 1.2, 1.0, 1.5, 2.0]))
    online = run_ring(tmp_path / "o", settings, model=idm, label="idm online", replan=5)
    # after 50 steps of history every car is driven by the model, until the end
    assert not online.driven[:, :49].any() and online.driven[:, 50:].all()
    assert online.collisions == 0 and np.nanmin(online.gap) > 0
    # the IDM's equilibrium gap at the ring's spacing: s0 + v T (s*), about the same for all
    v_end = online.v[:, -1]
    assert v_end.std() < 0.3 and 1.0 < v_end.mean() < 6.0
    fig = ring_figure([krauss, online], tmp_path / "ring.png")
    assert (tmp_path / "ring.png").stat().st_size > 10_000 and len(fig.axes) == 3
