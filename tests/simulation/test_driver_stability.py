"""String stability of exported drivers: margins, shares over exports, the command's files."""

import numpy as np
import pandas as pd
import pytest
import torch
from omegaconf import OmegaConf

from cpidlm.data.errors import DataError
from cpidlm.export import formats
from cpidlm.physics.string_stability import idm_string_stability
from cpidlm.simulation.driver_stability import find_summary, run_driver_stability

STABLE = {"v0": 30.0, "T": 1.6, "a_max": 2.5, "b": 1.5, "s0": 2.0}
UNSTABLE = {"v0": 30.0, "T": 1.6, "a_max": 0.5, "b": 3.0, "s0": 2.0}


def _export(folder, drivers):
    """An export folder whose summary holds ``drivers`` ({id: params}), constant over rows."""
    rows = [
        {"driver": d, "platoon": "p", "t": 5.0 + r, **p, "delta": 4.0, "k": 0.0}
        for d, p in drivers.items() for r in range(3)
    ]  # fmt: skip
    folder.mkdir(parents=True)
    formats.write_summary(formats.summarize(pd.DataFrame(rows)), folder / "summary.csv")
    return folder


def test_shares_over_exports_and_the_figure(tmp_path):
    _export(tmp_path / "run_a" / "export" / "x", {"d1": STABLE, "d2": UNSTABLE})
    b = _export(tmp_path / "run_b" / "export" / "x", {"d1": UNSTABLE, "d2": UNSTABLE})
    slow = _export(tmp_path / "slow", {"d1": {**STABLE, "v0": 5.0}})
    cfg = OmegaConf.create({
        "exports": {"model": [str(tmp_path / "run_a"), str(b)], "slow": str(slow / "summary.csv")},
        "speeds": [10.0, 20.0], "out_dir": str(tmp_path / "out"),
    })  # fmt: skip
    out = run_driver_stability(cfg)
    shares = out["shares"]
    # the truth from the criterion itself, driver by driver
    expect = [bool(idm_string_stability(torch.tensor(list(p.values())), 10.0).stable)
              for p in (STABLE, UNSTABLE)]  # fmt: skip
    assert expect == [True, False]
    assert shares.mean.loc["model", "10 m/s"] == pytest.approx(0.75)  # (1/2 + 2/2) / 2
    assert shares.std.loc["model", "10 m/s"] == pytest.approx(np.std([0.5, 1.0], ddof=1))
    # v0 = 5 m/s: no equilibrium at 10 or 20 m/s, so no share
    assert np.isnan(shares.mean.loc["slow"]).all()
    files = {p.name for p in (tmp_path / "out").iterdir()}
    assert {"string_stability.csv", "drivers.csv", "string_stability.png", "tables.md"} <= files
    rows = pd.read_csv(tmp_path / "out" / "drivers.csv", index_col=0)
    assert len(rows) == 8 and set(rows["label"]) == {"model"}


def test_missing_exports_are_one_line_errors(tmp_path):
    with pytest.raises(DataError, match="python export.py"):
        find_summary(tmp_path)
    _export(tmp_path / "export" / "a", {"d": STABLE})
    _export(tmp_path / "export" / "b", {"d": STABLE})
    with pytest.raises(DataError, match="several exports"):
        find_summary(tmp_path)
    cfg = OmegaConf.create({"exports": None, "speeds": [5.0], "out_dir": str(tmp_path)})
    with pytest.raises(DataError, match="exports"):
        run_driver_stability(cfg)


def test_a_run_with_several_exports_gives_its_own(tmp_path):
    import torch

    run = tmp_path / "run"
    _export(run / "export" / "mydata-model-test", {"d": STABLE})
    _export(run / "export" / "other-model-test", {"d": UNSTABLE})
    torch.save({"data_cfg": {"name": "mydata"}}, run / "checkpoint.pt")
    assert find_summary(run) == run / "export" / "mydata-model-test" / "summary.csv"
