"""scripts/make_results.py: RESULTS.md holds exactly the numbers of the evaluation folders."""

import json
import shutil

import pandas as pd
import pytest
import yaml

from scripts.make_results import main


def _log_of(out):
    """The experiment log main() writes beside ``out`` (every section in full)."""
    return (out.parent / "docs" / "experiment_log.md").read_text()


def _eval_dir(root, name, speed):
    d = root / name
    d.mkdir(parents=True)
    (root / "run_a").mkdir(exist_ok=True)
    (root / "run_a" / "train_summary.json").write_text(
        json.dumps(
            {
                "wall_time_s": 301.0,
                "epochs_run": 8,
                "best_epoch": 0,
                "train_windows_per_s": 512.0,
                "history": [{"val_speed_rmse": 0.5, "val_gap_rmse": 1.0}],
                "setup": {"wall_s": 12.0, "sam_computed_s": 201.3, "calibration_computed_s": 95},
            }
        )
    )
    pd.DataFrame(
        {
            "h=1": [speed, 0.5, 0.3],
            "h=50": [1.25, 2.0, 1.0],
            "h=1 std": [0.01, None, None],
            "h=50 std": [0.2, None, None],
        },
        index=pd.Index(["cpidlm", "constant_speed", "lstm"], name="model"),
    ).to_csv(d / "speed_rmse.csv")
    pd.DataFrame({"run": [str(root / "run_a")], "model": ["cpidlm"], "seed": [0]}).to_csv(
        d / "runs.csv", index=False
    )
    (d / "provenance.json").write_text(
        json.dumps(
            {"command": "evaluate.py x", "git_revision": "abc123", "data_fingerprint": "f00"}
        )
    )
    return d


def test_results_carry_the_table_values_and_provenance(tmp_path):
    _eval_dir(tmp_path, "pair", 0.1234)
    cfg = {
        "title": "T",
        "intro": "I",
        "sections": [
            {
                "id": "t1",
                "status": "final",
                "title": "Table one",
                "evaluate": "python evaluate.py",
                "eval_dir": str(tmp_path / "pair"),
                "tables": ["speed_rmse"],
                "columns": ["h=1", "h=50"],
                "digits": 4,
                "training_times": True,
                "compare": {"model": "cpidlm", "metric": "speed_rmse", "columns": ["h=1", "h=50"]},
            },
            {
                "id": "v",
                "status": "final",
                "title": "Variants",
                "validation_runs": {"base": str(tmp_path / "run_a"), "other": "nowhere"},
            },
            {
                "id": "t2",
                "status": "final",
                "title": "Table two",
                "evaluate": "python evaluate.py eval.setting=platoon",
                "eval_dir": str(tmp_path / "missing"),
                "tables": ["speed_rmse"],
                "columns": ["h=1"],
            },
        ],
    }
    (tmp_path / "results.yaml").write_text(yaml.safe_dump(cfg))
    out = main(["--config", str(tmp_path / "results.yaml"), "--out", str(tmp_path / "R.md")])
    text = _log_of(out)
    assert "| cpidlm | 1 | 0.1234 ± 0.0100 | 1.2500 ± 0.2000 |" in text
    assert "| constant_speed | ref | 0.5000 | 2.0000 |" in text
    assert "git revision: `abc123`" in text and "data fingerprint: `f00`" in text
    # setup and training time from train_summary.json
    assert "| cpidlm | 1 | 12 | SAM 201, calibration 95 | 301 | 8 | 512 |" in text
    # the generated comparison sentences, with the section's digits
    assert "- h=1: cpidlm 0.1234 is the lowest of all rows." in text
    assert "- h=50: cpidlm 1.2500; lower: lstm 1.0000." in text
    # the margin to the next-best other model against the seed spread (constant_speed has
    # no seeds; lstm has no runs listed here, so it counts as a fixed row too)
    assert (
        "Next-best other model: lstm 0.3000 (+0.1766, pooled seed spread 0.0071): "
        "cpidlm lower beyond the seed spread." in text
    )
    assert "cpidlm is below every other model beyond the seed spread at: h=1; not at: h=50." in text
    # validation of single runs: 0.5^2 + 0.1 * 1.0^2 = 0.35
    assert f"| base | `{tmp_path / 'run_a'}` | 0.500 | 1.000 | 0.3500 | 8 (301 s) |" in text
    assert "| other | `nowhere` | not run yet |" in text
    # a section whose folder does not exist says so and gives its command
    assert (
        "## Table two\n\n*Status: final.*\n\nNot run yet. Command:\n\n"
        "    python evaluate.py eval.setting=platoon" in text
    )


def test_benchmark_markdown_is_included_with_its_headings_nested(tmp_path):
    bench = tmp_path / "sam_recovery.md"
    bench.write_text("Command: `python benchmarks/sam_recovery.py` (git abc)\n\n### dev\n\n| a |\n")
    cfg = {
        "title": "T",
        "intro": "I",
        "sections": [
            {
                "id": "s",
                "status": "final",
                "title": "SAM",
                "include": str(bench),
                "command": "c",
                "about": "why",
            },
            {
                "id": "m",
                "status": "final",
                "title": "Missing",
                "include": str(tmp_path / "no.md"),
                "command": "c2",
            },
        ],
    }
    (tmp_path / "results.yaml").write_text(yaml.safe_dump(cfg))
    text = main(["--config", str(tmp_path / "results.yaml"), "--out", str(tmp_path / "R.md")])
    text = _log_of(text)
    assert (
        "## SAM\n\n*Status: final.*\n\nwhy\n\n"
        "Command: `python benchmarks/sam_recovery.py` (git abc)" in text
    )
    assert "#### dev\n\n| a |" in text
    assert "## Missing\n\n*Status: final.*\n\nNot run yet. Command:\n\n    c2" in text


def test_figures_of_the_same_name_are_kept_apart(tmp_path, monkeypatch):
    from scripts import make_results

    monkeypatch.setattr(make_results, "ROOT", tmp_path)
    monkeypatch.setattr(make_results, "FIGURES", tmp_path / "results")
    for run, content in (("run_a", b"a"), ("run_b", b"b")):
        (tmp_path / run).mkdir()
        (tmp_path / run / "graph.png").write_bytes(content)
        (tmp_path / run / "graph.md").write_text(f"### {run}\n")
    sec = {
        "id": "g",
        "status": "final",
        "include": ["run_a/graph.md", "run_b/graph.md"],
        "figures": ["run_a/graph.png", "run_b/graph.png"],
        "command": "c",
    }
    text = make_results.included_section(sec, ["## G", ""])
    assert "![g run_a_graph.png](results/g_run_a_graph.png)" in text
    assert "![g run_b_graph.png](results/g_run_b_graph.png)" in text
    assert (tmp_path / "results" / "g_run_a_graph.png").read_bytes() == b"a"
    assert (tmp_path / "results" / "g_run_b_graph.png").read_bytes() == b"b"


def test_validation_rows_of_the_horizon_balanced_objective(tmp_path):
    run = tmp_path / "run_h"
    run.mkdir()
    record = {
        "val_speed_rmse": 0.4,
        "val_gap_rmse": 0.7,
        "val_score": 0.7133,
        "val_rmse_by_horizon": {"speed": {"h10": 0.0758, "h20": 0.1805, "h50": 0.4}},
    }
    (run / "train_summary.json").write_text(
        json.dumps(
            {"wall_time_s": 358.0, "epochs_run": 13, "best_epoch": 1, "history": [{}, record]}
        )
    )
    cfg = {
        "title": "T",
        "intro": "i",
        "sections": [
            {
                "id": "v",
                "status": "final",
                "title": "Variants",
                "horizons": [10, 20, 50],
                "validation_runs": {"constant lr": str(run)},
            }
        ],
    }
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(cfg))
    out = main(["--config", str(tmp_path / "r.yaml"), "--out", str(tmp_path / "R.md")])
    text = _log_of(out)
    assert "| val speed RMSE h=10 | val speed RMSE h=20 | val speed RMSE h=50 |" in text
    assert f"| constant lr | `{run}` | 0.076 | 0.180 | 0.400 | 0.700 | 0.713 | 13 (358 s) |" in text


def _combined_section(root, **extra):
    """A section combining the evaluation folders ``root/true`` and ``root/learned``."""
    return {
        "id": "peer",
        "status": "final",
        "title": "Peer",
        "combine": {
            label: {"evaluate": f"python evaluate.py {label}", "eval_dir": str(root / label)}
            for label in ("true", "learned")
        },
        "tables": ["speed_rmse"],
        "columns": ["h=1"],
        **extra,
    }


def test_a_combined_section_lists_its_runs_training_times_once(tmp_path):
    _eval_dir(tmp_path, "true", 0.1)
    _eval_dir(tmp_path, "learned", 0.2)
    section = _combined_section(tmp_path)
    for flag in (True, False):
        cfg = {"title": "T", "intro": "I", "sections": [{**section, "training_times": flag}]}
        (tmp_path / "results.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
        text = _log_of(
            main(["--config", str(tmp_path / "results.yaml"), "--out", str(tmp_path / "R.md")])
        )
        assert "| cpidlm | 0.100 ± 0.010 | 0.200 ± 0.010 |" in text
        row = "| cpidlm | 1 | 12 | SAM 201, calibration 95 | 301 | 8 | 512 |"
        assert text.count(row) == int(flag)


def test_the_horizon_figure_of_an_evaluation_folder_is_shown(tmp_path, monkeypatch):
    """The figure path of a table section: the evaluation's rmse_vs_horizon.png (drawn by
    the per-family figure from the folder's own tables) copied into results/ and shown."""
    from cpidlm.evaluation.horizon_figure import rmse_horizon_figure
    from cpidlm.reporting import Table
    from scripts import make_results

    monkeypatch.setattr(make_results, "ROOT", tmp_path)
    monkeypatch.setattr(make_results, "RUNS", tmp_path)  # the copies: the folder itself
    monkeypatch.setattr(make_results, "FIGURES", tmp_path / "results")
    d = _eval_dir(tmp_path, "platoon", 0.1234)
    means = pd.read_csv(d / "speed_rmse.csv", index_col=0)[["h=1", "h=50"]]
    rmse_horizon_figure(Table(means), Table(means * 2), d / "rmse_vs_horizon.png")
    sec = {
        "id": "table2",
        "status": "final",
        "title": "Table 2",
        "evaluate": "python evaluate.py",
        "eval_dir": "platoon",
        "tables": ["speed_rmse"],
        "columns": ["h=1", "h=50"],
        "figures": ["rmse_vs_horizon.png"],
    }
    text = make_results.section(sec)
    assert "![table2 rmse_vs_horizon.png](results/table2_rmse_vs_horizon.png)" in text
    copy = tmp_path / "results" / "table2_rmse_vs_horizon.png"
    assert copy.read_bytes() == (d / "rmse_vs_horizon.png").read_bytes()
    assert copy.read_bytes()[:4] == b"\x89PNG"


def test_included_headings_are_moved_below_the_section_heading():
    from scripts.make_results import nested_headings

    text = "# Title\n\nintro\n\n## part\n\n```\n# a shell comment\n```\n"
    assert nested_headings(text) == (
        "#### Title\n\nintro\n\n##### part\n\n```\n# a shell comment\n```"
    )
    assert nested_headings("no heading") == "no heading"


def test_collected_copies_rebuild_the_same_results_without_the_run_folders(tmp_path, monkeypatch):
    """--collect copies exactly what the sections read; a build from those copies alone
    (as in a fresh clone, which has no multirun/ or outputs/) gives the same RESULTS.md."""
    from scripts import make_results

    source, mirror = tmp_path / "work", tmp_path / "repo" / "results" / "runs"
    _eval_dir(source / "multirun", "pair", 0.1234)
    (source / "multirun" / "pair" / "trajectories.csv").write_text("not read\n")
    (source / "multirun" / "pair" / "rmse_vs_horizon.png").write_bytes(b"png")
    # runs.csv names its runs relative to the repository, as evaluate.py writes them
    pd.DataFrame({"run": ["run_a"], "model": ["cpidlm"], "seed": [0]}).to_csv(
        source / "multirun" / "pair" / "runs.csv", index=False
    )
    (source / "run_a").mkdir()
    summary = json.loads((source / "multirun" / "run_a" / "train_summary.json").read_text())
    summary["checkpoint"] = str(source.resolve() / "run_a" / "checkpoint.pt")
    summary["last"] = "/another/checkout/run_a/last.pt"  # trained in another worktree
    summary["best"] = "/elsewhere/old_name/checkpoint.pt"  # trained elsewhere, then copied
    (source / "run_a" / "train_summary.json").write_text(json.dumps(summary))
    cfg = {
        "title": "T",
        "intro": "I",
        "sections": [
            {
                "id": "t1",
                "status": "final",
                "title": "Table one",
                "evaluate": "python evaluate.py",
                "eval_dir": "multirun/pair",
                "tables": ["speed_rmse"],
                "columns": ["h=1"],
                "figures": ["rmse_vs_horizon.png"],
                "training_times": True,
            },
            {
                "id": "v",
                "status": "final",
                "title": "Validation",
                "horizons": [50],
                "validation_runs": {"a": "run_a", "missing": "run_missing"},
            },
        ],
    }
    config = tmp_path / "results.yaml"
    config.write_text(yaml.safe_dump(cfg))
    monkeypatch.setattr(make_results, "ROOT", tmp_path / "repo")
    monkeypatch.setattr(make_results, "RUNS", mirror)
    monkeypatch.setattr(make_results, "FIGURES", tmp_path / "repo" / "results")
    assert make_results.collect(cfg, source_root=source) == 6  # run_a's summary twice
    copied = sorted(str(p.relative_to(mirror)) for p in mirror.rglob("*") if p.is_file())
    assert copied == [
        "multirun/pair/provenance.json",
        "multirun/pair/rmse_vs_horizon.png",
        "multirun/pair/runs.csv",
        "multirun/pair/speed_rmse.csv",
        "run_a/train_summary.json",
    ]
    # the copies name no folder of the machine the run was trained on
    summary = json.loads((mirror / "run_a" / "train_summary.json").read_text())
    assert summary["checkpoint"] == "run_a/checkpoint.pt" and summary["wall_time_s"] == 301.0
    assert summary["last"] == "run_a/last.pt" and summary["best"] == "run_a/checkpoint.pt"
    first = make_results.main(["--config", str(config), "--out", str(tmp_path / "R1.md")])
    text = _log_of(first)
    assert "0.123" in text and "301" in text and "Not run yet" not in text
    assert "![t1 rmse_vs_horizon.png](../results/t1_rmse_vs_horizon.png)" in text
    assert "![t1 rmse_vs_horizon.png](results/t1_rmse_vs_horizon.png)" in first.read_text()
    first_log = _log_of(first)
    for folder in ("multirun", "run_a"):  # the run folders are gone: the copies remain
        shutil.rmtree(source / folder)
    again = make_results.main(["--config", str(config), "--out", str(tmp_path / "R2.md")])
    assert again.read_bytes() == first.read_bytes() and _log_of(again) == first_log
    # collecting again without the folders keeps the copies (and copies nothing)
    assert make_results.collect(cfg, source_root=source) == 0
    assert (mirror / "multirun" / "pair" / "speed_rmse.csv").exists()


def test_the_committed_results_rebuild_byte_for_byte(tmp_path, monkeypatch):
    """RESULTS.md in the repository is what `python scripts/make_results.py` makes from the
    committed copies under results/runs/ (and so from a fresh clone), figures included."""
    from scripts import make_results

    monkeypatch.setattr(make_results, "FIGURES", tmp_path / "results")
    out = make_results.main(["--out", str(tmp_path / "RESULTS.md")])
    committed = make_results.ROOT / "RESULTS.md"
    assert out.read_text() == committed.read_text(), (
        "RESULTS.md is stale: run `python scripts/make_results.py` and commit it"
    )
    assert _log_of(out) == (make_results.ROOT / make_results.LOG).read_text(), (
        "docs/experiment_log.md is stale: run `python scripts/make_results.py` and commit it"
    )
    # a reader's document: the headline first, under 600 lines
    lines = committed.read_text().splitlines()
    assert len(lines) < 600
    assert [line for line in lines if line.startswith("## ")][0] == "## Headline"
    for copy in (tmp_path / "results").iterdir():
        assert copy.read_bytes() == (make_results.ROOT / "results" / copy.name).read_bytes()
    assert "-dirty" not in committed.read_text()


def test_the_ablation_statement_judges_each_margin_against_the_seed_spread(tmp_path):
    from scripts.results_tables import ablation_statement, margin_verdict

    table = pd.DataFrame(
        {"h=20": [1.00, 1.20, 1.02, 0.80], "h=20 std": [0.05, 0.05, 0.05, float("nan")]},
        index=pd.Index(["full", "no_part", "same", "one_seed"], name="model"),
    )
    table.to_csv(tmp_path / "gap_rmse.csv")
    runs = [("full", "a"), ("full", "b"), ("no_part", "c"), ("no_part", "d"), ("same", "e")]
    pd.DataFrame(runs, columns=["model", "run"]).to_csv(tmp_path / "runs.csv", index=False)
    spec = {
        "metric": "gap_rmse",
        "columns": ["h=20"],
        "pairs": [
            ["full", "no_part", "the part"],
            ["full", "same", "a useless part"],
            ["no_part", "full", "reversed"],
            ["full", "one_seed", "a one-seed part"],
            ["full", "missing", "never run"],
        ],
    }
    text = ablation_statement(tmp_path, spec)
    assert "- the part (full against no_part): helps at h=20." in text
    assert "- a useless part (full against same): within seed spread at h=20." in text
    assert "- reversed (no_part against full): hurts at h=20." in text
    assert "+0.200 (0.050): helps" in text and "(2 / 2 seeds)" in text
    assert "- a one-seed part (full against one_seed): one seed: not judged at h=20." in text
    assert "| never run | missing vs full | not run |" in text
    assert margin_verdict(0.04, 0.05) == "within seed spread"
    assert margin_verdict(-0.06, 0.05) == "hurts"


def test_the_comparison_leaves_single_seed_rivals_unjudged(tmp_path):
    from scripts.results_tables import comparison

    table = pd.DataFrame(
        {
            "h=20": [1.00, 0.90, 1.30, 1.05],
            "h=20 std": [0.02, float("nan"), float("nan"), float("nan")],
        },
        index=pd.Index(["full", "full (data branch)", "idm", "single"], name="model"),
    )
    table.to_csv(tmp_path / "gap_rmse.csv")
    runs = [("full", "a"), ("full", "b"), ("idm", "c"), ("single", "d")]
    pd.DataFrame(runs, columns=["model", "run"]).to_csv(tmp_path / "runs.csv", index=False)
    spec = {"model": "full", "metric": "gap_rmse", "columns": ["h=20"]}
    text = comparison(tmp_path, spec)
    # its own branch row is lower but is not another model; the nearest other has one seed
    assert "- h=20: full 1.000; lower: full (data branch) 0.900." in text
    assert "Next-best other model: single 1.050 (+0.050, pooled seed spread nan)" in text
    assert "one seed: not judged" in text and "not at: h=20." in text
    # a deterministic row (the calibrated IDM) has no spread of its own
    table.loc["single", "h=20"] = 1.5
    table.to_csv(tmp_path / "gap_rmse.csv")
    text = comparison(tmp_path, {**spec, "deterministic": ["idm"]})
    assert "idm 1.300 (+0.300, pooled seed spread 0.014): full lower beyond" in text
    assert "beyond the seed spread at: h=20." in text


def test_the_comparison_skips_rows_of_the_same_configuration_and_keeps_the_digits(tmp_path):
    from scripts.results_tables import comparison

    table = pd.DataFrame(
        {"h=10": [0.0681, 0.0681, 0.0686], "h=10 std": [0.0003, 0.0003, 0.0001]},
        index=pd.Index(["full", "full_renamed", "rival"], name="model"),
    )
    table.to_csv(tmp_path / "speed_rmse.csv")
    runs = [("full", "a"), ("full_renamed", "b"), ("rival", "c")]
    pd.DataFrame(runs, columns=["model", "run"]).to_csv(tmp_path / "runs.csv", index=False)
    spec = {"model": "full", "metric": "speed_rmse", "columns": ["h=10"]}
    # the renamed copy is the nearest row: no margin at all
    assert "full_renamed 0.068 (+0.000, pooled seed spread 0.000): within" in comparison(
        tmp_path, spec
    )
    text = comparison(tmp_path, {**spec, "same_as": ["full_renamed"]}, digits=4)
    assert "Next-best other model: rival 0.0686 (+0.0005, pooled seed spread 0.0002)" in text
    assert "beyond the seed spread at: h=10." in text


def test_a_combined_section_judges_each_label_on_its_own_table(tmp_path):
    for label, lstm in (("true", 0.05), ("learned", 0.5)):
        d = _eval_dir(tmp_path, label, 0.1)
        table = pd.read_csv(d / "speed_rmse.csv", index_col="model")
        table.loc["lstm", ["h=1", "h=1 std"]] = [lstm, 0.01]
        table.to_csv(d / "speed_rmse.csv")
        pd.DataFrame({"model": ["cpidlm", "cpidlm", "lstm", "lstm"], "run": list("abcd")}).to_csv(
            d / "runs.csv", index=False
        )
    section = _combined_section(
        tmp_path,
        compare={"model": "cpidlm", "metric": "speed_rmse", "columns": ["h=1"]},
        ablations={
            "metric": "speed_rmse",
            "columns": ["h=1"],
            "pairs": [["cpidlm", "lstm", "the physics"]],
        },
    )
    cfg = {"title": "T", "intro": "I", "sections": [section]}
    (tmp_path / "results.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    text = main(["--config", str(tmp_path / "results.yaml"), "--out", str(tmp_path / "R.md")])
    text = _log_of(text)
    assert "*true.* Where cpidlm stands" in text and "*learned.* Where cpidlm stands" in text
    assert "- the physics (cpidlm against lstm): hurts at h=1." in text  # true: lstm 0.05
    assert "- the physics (cpidlm against lstm): helps at h=1." in text  # learned: lstm 0.5


def _repo_at(monkeypatch, make_results, repo):
    """make_results writing into the repository ``repo`` (its copies and figures there)."""
    monkeypatch.setattr(make_results, "ROOT", repo)
    monkeypatch.setattr(make_results, "RUNS", repo / "results" / "runs")
    monkeypatch.setattr(make_results, "FIGURES", repo / "results")


def test_a_commands_markdown_is_collected_as_the_sections_include(tmp_path, monkeypatch):
    """include_source: the Markdown a command wrote (e.g. the stability check's tables.md)
    is copied to the committed include path, which RESULTS.md then shows."""
    from scripts import make_results

    source, repo = tmp_path / "work", tmp_path / "repo"
    written = source / "multirun" / "peer" / "stability" / "tables.md"
    written.parent.mkdir(parents=True)
    written.write_text("# Stability\n\n| model | collisions |\n|---|---|\n| cpidlm | 0 |\n")
    sec = {
        "id": "stab",
        "status": "final",
        "title": "Stability",
        "command": "python -m cpidlm.simulation.stability runs_dir=multirun/peer",
        "include": "results/stability/peer.md",
        "include_source": "multirun/peer/stability/tables.md",
    }
    cfg = {"title": "T", "intro": "I", "sections": [sec]}
    config = tmp_path / "results.yaml"
    config.write_text(yaml.safe_dump(cfg))
    _repo_at(monkeypatch, make_results, repo)
    before = make_results.main(["--config", str(config), "--out", str(tmp_path / "R0.md")])
    assert "Not run yet" in before.read_text()
    assert make_results.collect(cfg, source_root=source) == 1
    assert (repo / "results" / "stability" / "peer.md").read_text() == written.read_text()
    text = _log_of(make_results.main(["--config", str(config), "--out", str(tmp_path / "R1.md")]))
    assert "| cpidlm | 0 |" in text and "### Stability" in text


def test_a_list_of_command_markdowns_is_collected_in_order(tmp_path, monkeypatch):
    """include_source may list several files, each copied to the include at its place."""
    from scripts import make_results

    source, repo = tmp_path / "work", tmp_path / "repo"
    for name, rows in (("on", "| cv | 0 |"), ("off", "| cv | 10 |")):
        written = source / "stab" / name / "tables.md"
        written.parent.mkdir(parents=True)
        written.write_text(f"# Stability {name}\n\n| model | collisions |\n|---|---|\n{rows}\n")
    sec = {
        "id": "stab",
        "status": "final",
        "title": "Stability",
        "command": "python -m cpidlm.simulation.stability runs_dir=stab",
        "include": ["results/stability/on.md", "results/stability/off.md"],
        "include_source": ["stab/on/tables.md", "stab/off/tables.md"],
    }
    cfg = {"title": "T", "intro": "I", "sections": [sec]}
    config = tmp_path / "results.yaml"
    config.write_text(yaml.safe_dump(cfg))
    _repo_at(monkeypatch, make_results, repo)
    assert make_results.collect(cfg, source_root=source) == 2
    assert "| cv | 10 |" in (repo / "results" / "stability" / "off.md").read_text()
    text = _log_of(make_results.main(["--config", str(config), "--out", str(tmp_path / "R.md")]))
    assert text.index("| cv | 0 |") < text.index("| cv | 10 |")


def _reader_config(root):
    """Two evaluation folders; a final, a validation and a superseded section; a headline."""
    _eval_dir(root, "peer", 0.1234)
    _eval_dir(root, "zeroshot", 0.6)
    # a branch-alone row and a second trained model in the zero-shot folder
    table = pd.read_csv(root / "zeroshot" / "speed_rmse.csv", index_col=0)
    table.loc["cpidlm (physics branch)"] = [0.01, 0.2, None, None]
    table.loc["transformer"] = [0.4, 0.9, 0.05, 0.1]
    table.to_csv(root / "zeroshot" / "speed_rmse.csv")
    runs = pd.read_csv(root / "zeroshot" / "runs.csv")
    runs.loc[1] = [str(root / "run_a"), "transformer", 0]
    runs.to_csv(root / "zeroshot" / "runs.csv", index=False)
    table_section = {
        "evaluate": "python evaluate.py",
        "tables": ["speed_rmse"],
        "columns": ["h=1", "h=50"],
        "training_times": True,
    }
    return {
        "title": "T",
        "intro": "I",
        "summary_lines": ["Data: one line."],
        "headline": {
            "about": "Speed RMSE.",
            "columns": ["h=1", "h=50"],
            "digits": 2,
            "model": "cpidlm",
            "references": ["idm", "constant_speed"],
            "sets": [
                {"label": "peer", "eval_dir": str(root / "peer")},
                {"label": "zero-shot", "eval_dir": str(root / "zeroshot")},
                {"label": "missing set", "eval_dir": str(root / "nowhere")},
            ],
            "claim": {
                "eval_dir": str(root / "peer"),
                "text": "Against the paper's code, the default",
                "reference": {"h=1": 0.2, "h=50": 1.0},
            },
            "notes": ["Test reads: once."],
        },
        "sections": [
            {
                "id": "fin",
                "status": "final",
                "title": "Final table",
                **table_section,
                "eval_dir": str(root / "zeroshot"),
            },
            {
                "id": "val",
                "status": "validation",
                "title": "A choice",
                **table_section,
                "eval_dir": str(root / "peer"),
            },
            {
                "id": "old",
                "status": "superseded",
                "title": "An old one",
                **table_section,
                "eval_dir": str(root / "peer"),
            },
        ],
    }


def test_results_for_a_reader_open_with_the_headline_and_show_final_sections(tmp_path):
    cfg = _reader_config(tmp_path)
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    out = main(["--config", str(tmp_path / "r.yaml"), "--out", str(tmp_path / "R.md")])
    text, log = out.read_text(), _log_of(out)
    headings = [line for line in text.splitlines() if line.startswith("## ")]
    assert headings == [
        "## Headline",
        "## Final table",
        "## Validation choices and superseded configurations",
    ]
    assert "- Data: one line." in text
    assert (
        "- Revisions of the headline's evaluations: `abc123` (data `f00`): peer, zero-shot." in text
    )
    # the model, the best other trained model per column (named), then the references
    assert "| peer | cpidlm | 1 | 0.12 ± 0.01 | 1.25 ± 0.20 |" in text
    assert "| peer | best other model | ref | 0.30 (lstm) | 1.00 (lstm) |" in text
    assert "| peer | constant_speed | ref | 0.50 | 2.00 |" in text
    # branch rows are not other models; the transformer is the best at h=50 here
    assert "| zero-shot | best other model | ref/1 | 0.30 (lstm) | 0.90 ± 0.10 (transformer) |" in (
        text
    )
    assert "| missing set | not run yet |" in text
    assert (
        "Against the paper's code, the default cpidlm: h=1: 0.1234 ± 0.0100, at or below 0.2; "
        "h=50: 1.2500 ± 0.2000, above 1.0." in text
    )
    assert "Test reads: once." in text
    # a final section: its table without branch rows, provenance or training times
    final = text.split("## Final table")[1].split("## Validation")[0]
    assert "| transformer | 1 |" in final and "(physics branch)" not in final
    assert "Provenance" not in final and "Training time" not in final
    assert "[experiment log](docs/experiment_log.md#fin)" in final
    # the others are listed with their status and a link, not shown
    assert (
        "- validation choice (validation platoons only): [A choice](docs/experiment_log.md#val)"
        in (text)
    )
    assert (
        "- superseded (an earlier configuration): [An old one](docs/experiment_log.md#old)" in text
    )
    # the log has every section in full, each with its anchor and status
    for sid, title, status in (
        ("fin", "Final table", "final"),
        ("val", "A choice", "validation choice (validation platoons only)"),
        ("old", "An old one", "superseded (an earlier configuration)"),
    ):
        assert f'<a id="{sid}"></a>\n\n## {title}\n\n*Status: {status}.*' in log
    assert "| cpidlm (physics branch) | 1 |" in log and log.count("Provenance:") == 3


def test_a_section_without_a_status_is_refused(tmp_path):
    cfg = _reader_config(tmp_path)
    del cfg["sections"][1]["status"]
    cfg["sections"][2]["status"] = "old"
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(cfg))
    with pytest.raises(SystemExit, match=r"sections \['val', 'old'\] need status"):
        main(["--config", str(tmp_path / "r.yaml"), "--out", str(tmp_path / "R.md")])
