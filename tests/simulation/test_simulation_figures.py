"""The closed-loop figure and the long trajectory table draw and hold what was simulated."""

import numpy as np
import pytest

from cpidlm.simulation.closed_loop import simulate_closed_loop
from cpidlm.simulation.figures import closed_loop_figure, trajectory_table
from cpidlm.simulation.predictors import ConstantIDM
from tests.conftest import make_platoon


@pytest.fixture(scope="module")
def results():
    platoon = make_platoon(n_vehicles=3, steps=120, speed=10.0, spacing=25.0)
    models = {
        "slow": ConstantIDM([12.0, 1.5, 1.0, 1.5, 2.0], name="slow"),
        "fast": ConstantIDM([30.0, 1.0, 1.5, 2.0, 2.0], name="fast"),
    }
    return [simulate_closed_loop(m, platoon, warmup=50) for m in models.values()]


def test_figure_has_one_row_per_model_and_every_vehicle(tmp_path, results):
    fig = closed_loop_figure(results, tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 0
    axes = fig.axes
    assert len(axes) == 4  # 2 models x (position, speed)
    labels = [line.get_label() for line in axes[3].lines]  # fast, speed
    assert labels.count("fast veh 1") == 1 and "fast veh 0" not in labels
    assert {"recorded veh 0", "recorded veh 1", "recorded veh 2"} <= set(labels)
    drawn = next(line for line in axes[3].lines if line.get_label() == "fast veh 2")
    np.testing.assert_array_equal(drawn.get_ydata(), results[1].simulated_v[2])
    assert "fast" in axes[2].get_title(loc="left")


def test_trajectory_table_long_format(results):
    df = trajectory_table(results)
    n, t = results[0].simulated_x.shape
    assert len(df) == 2 * n * t
    one = df[(df["model"] == "slow") & (df["position"] == 1)]
    np.testing.assert_array_equal(one["v_simulated"], results[0].simulated_v[1])
    np.testing.assert_array_equal(one["gap_recorded"], results[0].recorded_gap[0])
    assert df[df["position"] == 0]["gap_simulated"].isna().all()


def test_figure_refuses_mixed_platoons(tmp_path, results):
    other = make_platoon(n_vehicles=3, steps=120, pid="q")
    res = simulate_closed_loop(ConstantIDM([12.0, 1.5, 1.0, 1.5, 2.0]), other, warmup=50)
    with pytest.raises(ValueError, match="same platoon"):
        closed_loop_figure([results[0], res], tmp_path / "g.png")
