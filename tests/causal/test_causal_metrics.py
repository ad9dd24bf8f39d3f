"""Scores of estimated graphs against hand-checked answers."""

import numpy as np
import pytest

from cpidlm.causal.metrics import score_graph

# true graph: 0 -> 1 -> 2, 0 -> 2
TRUE = np.array([[0, 1, 1], [0, 0, 1], [0, 0, 0]])


def test_perfect_estimate():
    s = score_graph(TRUE, TRUE)
    assert (s.shd, s.true_positives, s.reversed_edges) == (0, 3, 0)
    assert s.precision == s.recall == s.f1 == 1.0 and s.fdr == 0.0


def test_reversed_edge_costs_one_shd_and_one_false_and_one_missed_edge():
    est = TRUE.copy()
    est[1, 2], est[2, 1] = 0, 1
    s = score_graph(TRUE, est)
    assert (s.shd, s.true_positives, s.reversed_edges, s.predicted_edges) == (1, 2, 1, 3)
    assert s.recall == pytest.approx(2 / 3) and s.fdr == pytest.approx(1 / 3)
    assert s.skeleton_recall == s.skeleton_precision == 1.0


def test_missing_extra_and_two_way_edges():
    est = np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]])  # 0 <-> 1, nothing else
    s = score_graph(TRUE, est)
    # pair (0,1): two-way instead of one-way (1); (0,2) and (1,2) missing (2)
    assert s.shd == 3
    assert (s.true_positives, s.predicted_edges, s.true_edges) == (1, 2, 3)
    assert s.precision == 0.5 and s.recall == pytest.approx(1 / 3)
    assert s.f1 == pytest.approx(2 * 1 / (3 + 2))
    assert s.skeleton_precision == 1.0 and s.skeleton_recall == pytest.approx(1 / 3)


def test_empty_estimate_has_zero_recall_and_no_false_edges():
    s = score_graph(TRUE, np.zeros((3, 3)))
    assert s.recall == 0.0 and s.fdr == 0.0 and s.f1 == 0.0 and s.shd == 3
    assert np.isnan(s.precision)


def test_diagonal_is_ignored_and_shapes_are_checked():
    assert score_graph(TRUE, TRUE + np.eye(3, dtype=int)).shd == 0
    with pytest.raises(ValueError, match="square"):
        score_graph(TRUE, np.zeros((3, 2)))
