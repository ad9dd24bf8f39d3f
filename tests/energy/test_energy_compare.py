"""The energy comparison command end to end on a small synthetic data set."""

import json
from pathlib import Path

import pandas as pd
import pytest
from hydra import compose, initialize_config_dir

from cpidlm.energy.compare import compare_main, find_model_run

CONFIG_DIR = str(Path(__file__).resolve().parents[2] / "cpidlm" / "configs")


def _cfg(tmp_path, *extra):
    overrides = [
        "data=synthetic",
        "data.loader.n_platoons=5",
        "data.loader.n_vehicles=4",
        "data.loader.duration=25.0",
        f"paths.cache={tmp_path / 'cache'}",
        f"paths.runs={tmp_path / 'runs'}",
        "sumo.emission_classes=[Energy/unknown]",
        "models.idm.run=null",
        "models.cpidlm.run=auto",
        # the synthetic drivers creep below 5 m/s for much of their 25 s, too little of
        # the paper's identification data is left: a lower floor, the same protocol
        "personal_prarx.min_speed=1.0",
        "paper_protocol.min_speed=1.0",
        *extra,
    ]
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose(config_name="energy", overrides=overrides)


@pytest.mark.slow
def test_compare_reports_relative_errors_per_model(tmp_path):
    out = tmp_path / "energy"
    summary = compare_main(_cfg(tmp_path, "driver_comparison.enabled=false"), out)
    errors = summary["relative_error_road_load"]
    # idm and cpidlm have no run: skipped; the leader's profile is the baseline row
    assert set(errors) == {"prarx_se", "prarx_personal", "leader"}
    assert "no cpidlm run" in summary["notes"]["cpidlm"]
    table = pd.read_csv(out / "energy_relative_error_road_load.csv", index_col=0)
    assert table.loc["prarx_se", "mean_%"] == pytest.approx(errors["prarx_se"]["mean_%"])
    assert (table["divergent"] == 0).all()
    assert "at 1 m/s or faster, driven over all of it" in summary["notes"]["prarx_personal"]
    cross = pd.read_csv(out / "road_load_vs_sumo.csv", index_col=0)
    # SUMO's energy model with the same vehicle agrees with the road-load model closely
    rec = cross.loc["Energy/unknown, recorded profiles"]
    assert 0.9 < rec["mean_ratio_sumo/road_load"] < 1.05 and rec["spearman_r"] > 0.95
    profiles = pd.read_csv(out / "profile_energies.csv")
    assert set(profiles["model"]) == {"recorded", "prarx_se", "prarx_personal", "leader"}
    n_test = int((profiles["model"] == "recorded").sum())  # every test follower, as a pair
    assert n_test >= 2 and errors["prarx_se"]["n"] == errors["prarx_personal"]["n"] == n_test
    ranking = pd.read_csv(out / "energy_ranking.csv", index_col=0)
    # the leader baseline has one factor for every driver: nothing to rank
    assert "leader" not in ranking.index and "prarx_personal" in ranking.index
    row = ranking.loc["prarx_personal"]
    assert row["common leaders drivers"] == n_test and -1 <= row["own leader spearman_rho"] <= 1
    assert 0 < row["common leaders permutation_p"] <= 1
    assert (out / "speed_profiles.png").exists()
    # the paper's protocol: the model and the leader baseline, road load and SUMO's energy
    paper = pd.read_csv(out / "paper_protocol.csv", index_col=0)
    assert set(paper.index) == {"prarx_se [road load]", "leader [road load]",
                                "prarx_se [Energy/unknown]", "leader [Energy/unknown]"}  # fmt: skip
    assert (paper["n"] >= 1).all() and (paper["n"] <= n_test).all()
    per_driver = pd.read_csv(out / "paper_protocol_per_driver.csv", index_col=0)
    assert len(per_driver) == paper.loc["prarx_se [road load]", "n"]
    assert per_driver["error_%[prarx_se road load]"].mean() == pytest.approx(
        paper.loc["prarx_se [road load]", "mean_%"])
    assert "1 m/s or faster" in summary["notes"]["paper_protocol"]
    assert json.loads((out / "summary.json").read_text())["notes"]


def test_find_model_run_matches_model_and_data(tmp_path):
    for name, model, data in (("a", "idm", "x"), ("b", "cpidlm", "x"), ("c", "idm", "y")):
        run = tmp_path / name
        (run / ".hydra").mkdir(parents=True)
        (run / ".hydra" / "config.yaml").write_text(
            f"model: {{name: {model}}}\ndata: {{name: {data}}}\n"
        )
        (run / "checkpoint.pt").write_bytes(b"")
    assert find_model_run(tmp_path, "idm", "x") == tmp_path / "a"
    assert find_model_run(tmp_path, "idm", "z") is None
