"""The pair manifest reader (cpidlm.data.readers.pair_manifest, pair_files, pair_chains)."""

import numpy as np
import pandas as pd
import pytest

from cpidlm.data.errors import DataError
from cpidlm.data.readers import MAKE_LENGTHS_M, read_pair_manifest
from cpidlm.data.units import FOOT
from tests.conftest import require_folder


def _pair_folder(tmp_path, units="ft", scale=1 / FOOT, leader_length=14.0, spacing="net"):
    t = np.round(0.1 * np.arange(80) + 10, 1)
    v = np.full_like(t, 10.0) * scale
    x_l = 200 * scale + v * (t - 10)
    x_f = x_l - 25 * scale
    spacing_col = x_l - x_f - (leader_length if spacing == "net" else 0.0)
    df = pd.DataFrame(
        {
            "t": t,
            "x_follower": x_f,
            "v_follower": v,
            "a_follower": 0.0,
            "x_leader": x_l,
            "v_leader": v,
            "a_leader": 0.0,
            "leader_length": leader_length,
            "spacing": spacing_col,
            "dv": 0.0,
        }
    )
    df.to_csv(tmp_path / "pair1.csv", index=False)
    pd.DataFrame(
        {
            "src": ["per"],
            "follower": [2],
            "leader": [1],
            "units": [units],
            "path": ["sub/pair1.csv"],
            "lane": [3],
        }
    ).to_csv(tmp_path / "manifest.csv", index=False)
    return tmp_path


def test_pair_manifest_converts_feet_and_reads_spacing(tmp_path):
    result = read_pair_manifest(_pair_folder(tmp_path))
    (p,) = result.platoons
    np.testing.assert_allclose(p.v, 10.0)  # ft/s converted
    assert p.length[0] == pytest.approx(14.0 * FOOT)
    np.testing.assert_allclose(p.gap, 25 - 14 * FOOT, atol=1e-9)
    assert p.vehicle_ids == (f"{tmp_path.name}:per:1", f"{tmp_path.name}:per:2")
    assert p.lane == 3


def test_pair_manifest_missing_file_and_bad_units(tmp_path):
    folder = _pair_folder(tmp_path)
    (folder / "pair1.csv").rename(folder / "other.csv")
    with pytest.raises(DataError, match="pair1.csv, which is not in"):
        read_pair_manifest(folder)
    (folder / "other.csv").rename(folder / "pair1.csv")
    m = pd.read_csv(folder / "manifest.csv").assign(units="furlong")
    m.to_csv(folder / "manifest.csv", index=False)
    with pytest.raises(DataError, match="unknown units"):
        read_pair_manifest(folder)


def test_pair_manifest_feet_declared_as_metres_is_caught(tmp_path):
    folder = _pair_folder(tmp_path, units="m", scale=5 / FOOT)
    with pytest.raises(DataError, match="feet versus metres"):
        read_pair_manifest(folder)


# -- the real folders ---------------------------------------------------------------------
@pytest.mark.realdata
def test_ngsim_i80_pairs_folder(data_root):
    result = read_pair_manifest(require_folder(data_root, "ngsim-i80-pairs"))
    assert len(result.platoons) == 120
    speeds = np.concatenate([p.v.ravel() for p in result.platoons])
    assert 3 < np.median(speeds) < 20  # m/s: feet were converted
    assert result.report.dropped[0]["count"] == 242  # unlisted files are reported, not read
    assert all(p.meta["split"] in ("train", "test") for p in result.platoons)


@pytest.mark.realdata
def test_openacc_folder_pairs_and_platoons(data_root):
    folder = require_folder(data_root, "openacc-astazero")
    with pytest.raises(DataError, match="spacing="):
        read_pair_manifest(folder)  # leader_length 0: the reader refuses to guess
    pairs = read_pair_manifest(folder, spacing="net")
    assert len(pairs.platoons) == 40
    platoons = read_pair_manifest(folder, spacing="net", assemble_platoons=True)
    assert len(platoons.platoons) == 10
    for p in platoons.platoons:
        assert p.n_vehicles == 5 and (p.gap > 0).all()
        assert set(p.length) <= set(MAKE_LENGTHS_M.values())
    # chained gaps equal the pair files' spacings
    first = platoons.platoons[0]
    pair = next(
        q
        for q in pairs.platoons
        if q.meta["run"] == first.meta["run"] and q.meta["follower_position"] == 2
    )
    np.testing.assert_allclose(first.gap[0], pair.gap[0], atol=1e-9)


def test_pair_manifest_select_keeps_matching_rows_and_reports_the_rest(tmp_path):
    folder = _pair_folder(tmp_path)
    m = pd.read_csv(folder / "manifest.csv")
    pd.concat([m.assign(acc_engaged=False), m.assign(acc_engaged=True, follower=3)]).to_csv(
        folder / "manifest.csv", index=False
    )
    both = read_pair_manifest(folder)
    assert len(both.platoons) == 2
    human = read_pair_manifest(folder, select={"acc_engaged": "false"})
    (p,) = human.platoons
    assert p.vehicle_ids[1].endswith(":2")
    assert {
        "what": "pair files",
        "count": 1,
        "reason": "not selected by {'acc_engaged': 'false'}",
    } in human.report.dropped
    with pytest.raises(DataError, match="lacks"):
        read_pair_manifest(folder, select={"driver": "human"})
    with pytest.raises(DataError, match="no manifest row matches"):
        read_pair_manifest(folder, select={"acc_engaged": "maybe"})
