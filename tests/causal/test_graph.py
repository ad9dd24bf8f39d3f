"""CausalGraph storage (JSON, CSV) keeps the orientation; the figure is written."""

import json

import numpy as np
import pandas as pd
import pytest

from cpidlm.causal.graph import CausalGraph, draw_causal_graph
from cpidlm.data.errors import DataError

NAMES = ("v_lead", "v", "a", "gap", "dv")


def _graph() -> CausalGraph:
    m = np.zeros((5, 5))
    m[3, 2] = 0.9  # gap -> a
    m[4, 2] = 0.7  # dv -> a
    m[0, 4] = 0.55  # v_lead -> dv
    m[4, 0] = 0.2  # weak reverse, below the threshold
    return CausalGraph(
        names=NAMES,
        matrix=m,
        threshold=0.5,
        config={"nruns": 2},
        provenance={"data": "toy", "data_fingerprint": "abcdef0123456789"},
        runs=np.stack([m, m]),
        notes=["a note"],
    )


def test_edges_are_thresholded_and_sorted_cause_first():
    g = _graph()
    assert g.edges() == [("gap", "a", 0.9), ("dv", "a", 0.7), ("v_lead", "dv", 0.55)]
    assert g.adjacency().sum() == 3 and g.adjacency(0.1).sum() == 4


def test_json_round_trip(tmp_path):
    g = _graph()
    paths = g.save(tmp_path)
    assert set(paths) == {"json", "csv", "png"}
    back = CausalGraph.load(tmp_path)
    assert back.names == NAMES and np.array_equal(back.matrix, g.matrix)
    assert np.array_equal(back.runs, g.runs)
    assert back.config == {"nruns": 2} and back.notes == ["a note"]
    payload = json.loads(paths["json"].read_text())
    assert payload["orientation"].startswith("matrix[i][j] = strength of the edge names[i] -> ")
    assert payload["matrix"][3][2] == 0.9 and payload["edges"][0] == ["gap", "a", 0.9]


def test_csv_rows_are_causes_and_columns_effects(tmp_path):
    g = _graph()
    g.save(tmp_path, figure=False)
    frame = pd.read_csv(tmp_path / "causal_graph.csv", index_col=0)
    assert frame.index.name == "cause\\effect"
    assert frame.loc["gap", "a"] == pytest.approx(0.9) and frame.loc["a", "gap"] == 0.0
    back = CausalGraph.read_csv(tmp_path / "causal_graph.csv")
    assert np.allclose(back.matrix, g.matrix)


def test_reorder_permutes_rows_and_columns_together():
    g = _graph().reorder(("a", "gap", "dv", "v", "v_lead"))
    assert g.matrix[1, 0] == 0.9  # gap -> a
    assert g.runs[0, 1, 0] == 0.9
    with pytest.raises(DataError, match="reorder"):
        _graph().reorder(("a", "b"))


def test_figure_is_a_png_image(tmp_path):
    path = draw_causal_graph(_graph(), tmp_path / "fig" / "graph.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    import matplotlib.image as mpimg

    image = mpimg.imread(path)
    assert image.shape[0] > 400 and image.shape[1] > 400
    # red labels are drawn: some pixels are strongly red
    red = (image[..., 0] > 0.8) & (image[..., 1] < 0.3) & (image[..., 2] < 0.3)
    assert red.sum() > 20


def test_bad_files_give_data_errors(tmp_path):
    with pytest.raises(DataError, match="not found"):
        CausalGraph.load(tmp_path / "missing.json")
    (tmp_path / "causal_graph.json").write_text("{not json")
    with pytest.raises(DataError, match="delete it to recompute"):
        CausalGraph.load(tmp_path)
    with pytest.raises(DataError, match="shape"):
        CausalGraph(names=NAMES, matrix=np.zeros((4, 4)))
