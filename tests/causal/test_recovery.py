"""SAM recovers known non-linear DAGs (a smaller version of benchmarks/sam_recovery.py)."""

import argparse

import numpy as np
import pytest

from cpidlm.causal.recovery import (
    GRAPH_SETS,
    add_sam_settings_argument,
    default_sam_config,
    format_table,
    parse_overrides,
    run_recovery,
    summary,
)


@pytest.mark.slow
def test_sam_recovers_most_edges_of_three_nonlinear_dags_with_few_false_ones():
    # three of the dev graphs (5-7 variables, 6-8 edges), one run each with the defaults
    graphs = [GRAPH_SETS["dev"][k] for k in (2, 4, 5)]
    rows = run_recovery(graphs, default_sam_config({"nruns": 1, "n_samples": None}))
    means = summary(rows)
    table = format_table(rows, "slow test")
    # the benchmark target is 0.8 / 0.2; one run per graph is noisier, hence the margin.
    # A SAM with broken gates or a broken fit scores recall ~0.35 here.
    assert means["recall"] >= 0.7, table
    assert means["fdr"] <= 0.3, table
    assert all(r["shd"] <= 3 for r in rows), table


def test_graph_sets_are_fixed_and_disjoint():
    names = ("dev", "dev_extra", "test", "holdout")
    sets = [set(GRAPH_SETS[k]) for k in names]
    assert [len(g) for g in sets] == [6, 6, 6, 6]
    seeds = [s for k in names for _, s in GRAPH_SETS[k]]
    assert len(set(seeds)) == len(seeds)  # no graph is both tuned on and held out
    assert {d for d, _ in set().union(*sets)} == {5, 6, 7, 8}
    # the fresh held-out set has the shapes of the earlier one
    assert [d for d, _ in GRAPH_SETS["holdout"]] == [d for d, _ in GRAPH_SETS["test"]]


def test_table_reports_the_target_verdict():
    row = {
        "graph": "g",
        "d": 3,
        "true_edges": 2,
        "predicted_edges": 2,
        "shd": 0,
        "precision": 1.0,
        "recall": 1.0,
        "fdr": 0.0,
        "f1": 1.0,
        "reversed_edges": 0,
        "skeleton_f1": 1.0,
        "seconds": 1.0,
        "matrix": np.zeros((3, 3)),
    }
    assert "): met (recall 100.0%, FDR 0.0%)" in format_table([row], "t")
    bad = {**row, "recall": 0.5, "fdr": 0.5, "precision": 0.5}
    assert "NOT met" in format_table([row, bad], "t")


def test_dense_graph_sets_have_at_least_one_and_a_half_edges_per_variable():
    import math

    from cpidlm.causal.recovery import (
        DENSE_DEGREE,
        DENSE_EDGES_PER_VARIABLE,
        DENSE_GRAPH_SETS,
    )
    from cpidlm.causal.synthetic_dags import sample_nonlinear_dag

    seeds = [s for graphs in (*GRAPH_SETS.values(), *DENSE_GRAPH_SETS.values()) for _, s in graphs]
    assert len(set(seeds)) == len(seeds)
    assert len(DENSE_GRAPH_SETS["dense_holdout"]) == 6
    for d, seed in DENSE_GRAPH_SETS["dense_holdout"]:
        dag = sample_nonlinear_dag(d, 10, seed, DENSE_DEGREE, math.ceil(1.5 * d))
        assert dag.n_edges >= DENSE_EDGES_PER_VARIABLE * d


def test_dense_sets_share_no_graph_with_any_other_set():
    from cpidlm.causal.recovery import DENSE_GRAPH_SETS

    seeds = [s for sets in (GRAPH_SETS, DENSE_GRAPH_SETS) for g in sets.values() for _, s in g]
    assert len(set(seeds)) == len(seeds)
    # the fresh dense held-out set has the shapes of the earlier one
    fresh, earlier = DENSE_GRAPH_SETS["dense_fresh"], DENSE_GRAPH_SETS["dense_holdout"]
    assert [d for d, _ in fresh] == [d for d, _ in earlier]


def test_the_benchmarks_sam_settings_are_read_as_yaml():
    parser = argparse.ArgumentParser()
    add_sam_settings_argument(parser)
    args = parser.parse_args(["--set", "nruns=2", "--set", "reorient=none", "--set", "lr=0.001"])
    assert parse_overrides(args.set) == {"nruns": 2, "reorient": "none", "lr": 0.001}
    assert parse_overrides(parser.parse_args([]).set) == {}
    with pytest.raises(SystemExit, match="--set needs key=value, got 'nruns'"):
        parse_overrides(["nruns"])
