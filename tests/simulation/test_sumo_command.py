"""``python -m cpidlm.simulation.sumo_online`` end to end on tiny trained runs (slow)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[2]
MODULE = ["-m", "cpidlm.simulation.sumo_online"]


def _run(args):
    return subprocess.run([sys.executable, *args], cwd=REPO, capture_output=True, text=True)


@pytest.mark.slow
def test_sumo_online_command_recorded_and_ring(tmp_path):
    cache = f"paths.cache={tmp_path / 'cache'}"
    runs = tmp_path / "runs"
    for model in ("lstm", "idm"):
        args = ["experiment=smoke", f"model={model}", f"hydra.run.dir={runs / model}", cache]
        done = _run(["train.py", *args])
        assert done.returncode == 0, done.stderr[-2000:]
    done = _run(["export.py", f"run={runs / 'idm'}", cache])
    assert done.returncode == 0, done.stderr[-2000:]

    done = _run([*MODULE, "scenario=recorded", f"runs_dir={runs}", "scenario.max_platoons=1",
                 "replan=5", cache])  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    out = runs / "sumo_online" / "recorded"
    table = pd.read_csv(out / "recorded.csv", index_col=0)
    assert sorted(table.index) == ["idm", "lstm"] and (table["platoons"] == 1).all()
    # where the closed loop's collision guard did not act, SUMO gives its numbers; where it
    # did (the tiny LSTM runs into its leader), online driving cannot know the leader's next
    # position and the two differ: counted, not hidden
    rows = pd.read_csv(out / "recorded_rows.csv", index_col=0)
    calm = rows["guard_acted"] == 0
    assert calm.any() and (rows.loc[calm, "speed_rmse_mm_s"] < 1.0).all()
    assert table.loc["idm", "speed_rmse_max_mm_s"] < 1.0 and table.loc["idm", "collisions"] == 0

    ring = tmp_path / "ring"
    done = _run([*MODULE, f"runs_dir={runs}", "scenario.duration=20", "scenario.seeds=[0,1]",
                 "references=[krauss,exported]", f"exported=[{runs / 'idm'}]",
                 f"out_dir={ring}", "backend=traci", cache])  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    table = pd.read_csv(ring / "ring.csv", index_col=0)
    assert list(table.index) == ["idm", "lstm", "exported static IDM", "sumo_krauss"]
    assert (table["ring runs"] == 2).all()
    rows = pd.read_csv(ring / "ring_rows.csv", index_col=0)
    assert len(rows) == 8 and np.isfinite(rows["real_time_factor"]).all()
    # the runs drive once they have their history; SUMO's models drive the references
    driven = rows.set_index("model")["driven_share"]
    assert (driven[["lstm", "idm"]] > 0.5).all() and (driven[["sumo_krauss"]] == 0).all()
    assert (ring / "ring_time_space.png").stat().st_size > 10_000
    assert "online driving in SUMO" in (ring / "tables.md").read_text()

    bad = _run([*MODULE, f"runs_dir={runs}", "replan=0", cache])
    assert bad.returncode == 2 and bad.stderr.startswith("error: replan")
    assert len(bad.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_the_readme_sumo_example_drives_your_own_network(tmp_path):
    """The README's "driving your own SUMO network" block, on a straight road of this test
    where cars named cav* and hdv* depart one after another and leave at its end."""
    import re

    from cpidlm.export.sumo.network import write_straight_network
    from cpidlm.sumo_binaries import find_sumo

    cache = f"paths.cache={tmp_path / 'cache'}"
    run = tmp_path / "idm"
    done = _run(["train.py", "experiment=smoke", "model=idm", f"hydra.run.dir={run}", cache])
    assert done.returncode == 0, done.stderr[-2000:]
    net = write_straight_network(tmp_path, 1500.0)
    cars = "\n".join(
        f'  <vehicle id="{"cav" if i % 2 else "hdv"}{i}" depart="{2.5 * i}" route="r" '
        'departSpeed="max"/>'
        for i in range(12)
    )
    (tmp_path / "cars.rou.xml").write_text(
        f'<routes>\n  <route id="r" edges="road"/>\n{cars}\n</routes>\n'
    )
    (tmp_path / "my.sumocfg").write_text(
        f'<configuration><input><net-file value="{net}"/>'
        f'<route-files value="{tmp_path / "cars.rou.xml"}"/></input></configuration>\n'
    )
    readme = (REPO / "README.md").read_text()
    section = readme[readme.index("Driving your own SUMO network") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    code = code.replace("outputs/runs/<run>", str(run))
    code = code.replace('"my.sumocfg"', repr(str(tmp_path / "my.sumocfg")))
    code = code.replace('["sumo",', f"[{find_sumo('sumo')!r},")
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 - the README's own code
    online = namespace["online"]
    driven = {
        vid for rec in online.records for vid, c in zip(rec.ids, rec.controlled, strict=True) if c
    }
    assert driven and all(vid.startswith("cav") for vid in driven)  # only the cav* cars
    assert online.collisions == 0 and len(online.records) > 300
