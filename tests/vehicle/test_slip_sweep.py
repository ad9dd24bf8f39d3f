"""The slip-bound sweep: the paper tuning is Table 5 as printed, the sweep config composes
on vehicle.yaml, the best-matching setting is the closest, and a tiny sweep end to end."""

import numpy as np
import pandas as pd
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from cpidlm.config_dir import CONFIG_DIR
from cpidlm.data.errors import DataError
from cpidlm.vehicle.experiment import build_settings, filter_design
from cpidlm.vehicle.params import STATE
from cpidlm.vehicle.slip_sweep import (
    PAPER_TABLE7,
    best_match,
    direct_over_indirect,
    main,
    setting_config,
)
from tests.vehicle.settings import t64


def _vehicle_config(**filter_entries):
    cfg = OmegaConf.load(CONFIG_DIR / "vehicle.yaml")
    return OmegaConf.merge(cfg, {"filter": filter_entries}) if filter_entries else cfg


def test_paper_tuning_is_the_papers_table5_and_the_default_is_unchanged():
    _, paper = build_settings(_vehicle_config(tuning="paper"))
    # Table 5: disturbances vx, vy, yaw rate, front and rear spin; torque, steer
    torch.testing.assert_close(paper.process_var, t64(0.1, 0.1, 0.3162, 0.1, 0.1))
    torch.testing.assert_close(paper.input_var, t64(10.0, 1e-4, 0.0))
    # measurements vx, vy, yaw rate, front and rear spin, lateral acceleration
    torch.testing.assert_close(
        paper.measurement_var, t64(0.003162, 0.3162, 0.1, 3.162, 3.162, 1e-4)
    )
    _, project = build_settings(_vehicle_config())
    torch.testing.assert_close(project.process_var, t64(1e-4, 1e-4, 1e-4, 1e-4, 1e-4))
    torch.testing.assert_close(
        project.measurement_var, t64(0.0376, 0.0376, 3.76e-5, 3.76, 3.76, 1e-3)
    )
    torch.testing.assert_close(paper.initial_var, project.initial_var)  # not in the paper
    assert "tuning" not in filter_design(_vehicle_config())


def test_unknown_tuning_and_tuning_keys_are_errors():
    with pytest.raises(DataError, match="filter.tuning must be one of"):
        filter_design(_vehicle_config(tuning="hand"))
    cfg = OmegaConf.merge(
        _vehicle_config(tuning="paper"), {"filter_tunings": {"paper": {"process_noise": 1.0}}}
    )
    with pytest.raises(DataError, match="unknown filter entries"):
        filter_design(cfg)


def test_sweep_config_composes_on_the_experiment_and_settings_apply():
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(config_name="vehicle_sweep")
    assert list(cfg.sweep.slip_limits) == [0.3, 0.4, 0.5, 0.7, 1.0]
    assert list(cfg.sweep.tunings) == ["project", "paper"]
    assert cfg.manoeuvre.torque_max == 700.0 and cfg.manoeuvre.traction_control.enabled
    assert list(cfg.environments) == ["A", "B", "C", "D"] and list(cfg.subsets) == [1, 2, 3, 4]
    assert cfg.seeds == 3 and cfg.adaptive.enabled is False
    sub = setting_config(cfg, "paper", 0.7)
    assert sub.filter.tuning == "paper" and sub.manoeuvre.traction_control.slip_limit == 0.7
    assert cfg.filter.tuning == "project"  # the sweep's config is left as it was


def test_papers_direct_and_indirect_columns_agree_to_half_a_percent():
    """The equality the docs rest their argument on: Table 7's direct and indirect
    columns (A/B, C/D) agree in every state."""
    for direct, indirect in (("A", "B"), ("C", "D")):
        for s in STATE:
            ratio = PAPER_TABLE7[direct][s] / PAPER_TABLE7[indirect][s]
            assert abs(ratio - 1.0) < 0.005, (direct, s, ratio)


def _table(values: dict[tuple[str, float, str], tuple[float, float, float]]) -> pd.DataFrame:
    """A table7-like frame from (tuning, slip, environment) -> ratios of vx, omega_f, omega_r."""
    index = pd.MultiIndex.from_tuples(list(values), names=["tuning", "slip_limit", "environment"])
    rows = []
    for (_, _, env), (r_vx, r_f, r_r) in values.items():
        paper = PAPER_TABLE7[env]
        rows.append(
            {
                "vx": r_vx * paper["vx"],
                "vx / paper": r_vx,
                "omega_f": r_f * paper["omega_f"],
                "omega_f / paper": r_f,
                "omega_r / paper": r_r,
            }
        )
    return pd.DataFrame(rows, index=index)


def test_best_match_takes_the_smallest_largest_factor_per_column_and_tuning():
    table = _table(
        {
            ("project", 0.5, "B"): (0.5, 0.2, 0.5),  # factor 5
            ("project", 1.0, "B"): (4.0, 0.5, 4.0),  # factor 4: best of the project's
            ("paper", 0.5, "B"): (1.0, 0.1, 1.0),  # factor 10
            ("paper", 1.0, "B"): (2.0, 0.4, 2.0),  # factor 2.5: best of B
        }
    )
    best = best_match(table)
    assert list(best.index) == [("B", "paper"), ("B", "project")]
    assert list(best["slip_limit"]) == [1.0, 1.0]
    np.testing.assert_allclose(best["factor"], [2.5, 4.0])
    assert list(best["best"]) == [True, False]


def test_direct_over_indirect_per_setting_and_the_papers_row():
    vx_ratio = {"A": 0.1, "B": 1.0, "C": 0.3, "D": 2.0}
    table = _table({("paper", 0.5, e): (r, 2.0 * r, r) for e, r in vx_ratio.items()})
    ratios = direct_over_indirect(table)
    assert list(ratios.index) == [("paper", 0.5), ("paper Table 7", "-")]
    row = ratios.loc[("paper", 0.5)]
    assert row["A/B vx"] == pytest.approx(0.1 * 8.402 / 8.4351)
    assert row["C/D omega_f"] == pytest.approx(0.3 / 2.0)
    assert ratios.loc[("paper Table 7", "-"), "C/D vx"] == pytest.approx(11.93 / 11.97)


@pytest.mark.slow
def test_tiny_sweep_writes_tables_and_the_larger_bound_spins_more(tmp_path):
    out, results = tmp_path / "run", tmp_path / "results"
    argv = [
        "environments=[B,D]",
        "subsets=[1,3]",
        "seeds=1",
        "manoeuvre.duration=1.5",
        "sweep.slip_limits=[0.6,0.3]",
        "sweep.tunings=[project]",
        f"hydra.run.dir={out}",
        f"results_dir={results}",
    ]
    assert main(argv) == 0
    for name in ("tables.md", "table7.csv", "best_match.csv", "provenance.json"):
        assert (out / name).is_file() and (results / name).is_file()
    assert (out / "cells.csv").is_file() and not (results / "cells.csv").exists()
    assert (out / "slip_sweep.png").stat().st_size > 10_000
    table = pd.read_csv(out / "table7.csv", index_col=[0, 1, 2])
    expected = [("project", s, e) for s in (0.3, 0.6) for e in ("B", "D")]
    assert list(table.index) == expected
    for env in ("B", "D"):
        low, high = table.loc[("project", 0.3, env)], table.loc[("project", 0.6, env)]
        assert high["omega_f"] > 2.0 * low["omega_f"]  # a larger bound, a larger spin error
        assert 0.2 < low["front slip"] < 0.3 < 0.45 < high["front slip"] < 0.6
        paper = PAPER_TABLE7[env]["omega_f"]
        assert high["omega_f / paper"] == pytest.approx(high["omega_f"] / paper, rel=0.01)
    cells = pd.read_csv(out / "cells.csv")
    assert len(cells) == 2 * 2 * 2  # slip bounds x environments x subsets
    linear = cells[cells.subset == 1]
    # a linear tyre cannot spin: its force grows with the slip, the bound never acts
    assert (linear["front_slip"].abs() < 0.05).all()
    assert linear.groupby("environment")["estimate_omega_f"].nunique().eq(1).all()
    text = (out / "tables.md").read_text()
    assert "## best_match" in text and "- command: `" in text and "- wall time: " in text
