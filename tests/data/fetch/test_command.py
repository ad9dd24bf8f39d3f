"""The fetch command (cpidlm.data.fetch): a second run, the composed Hydra config, the
command line entry point and the curated data sets from the development copy."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from cpidlm.data.errors import DataError
from cpidlm.data.fetch import CONFIG_DIR, fetch_dataset, run
from tests.conftest import require_folder
from tests.data.fetch._fetch_fixtures import LANDING, compose_fetch, spec_for

REPO = Path(__file__).resolve().parents[3]


def test_second_call_skips_download_and_unpack(served, tmp_path: Path) -> None:
    server, info = served
    spec = spec_for(server, info, "sample.zip", "plain.csv")
    first = fetch_dataset(spec, tmp_path / "raw", progress=False, log=lambda _: None)
    assert server.count("sample.zip") == 1 and server.count("plain.csv") == 1
    lines: list[str] = []
    second = fetch_dataset(spec, tmp_path / "raw", progress=False, log=lines.append)
    assert server.count("sample.zip") == 1 and server.count("plain.csv") == 1
    assert sorted(first) == sorted(second)
    assert any("already present (verified)" in line for line in lines)
    assert any("already unpacked (2 files)" in line for line in lines)
    # force downloads again
    fetch_dataset(spec, tmp_path / "raw", force=True, progress=False, log=lambda _: None)
    assert server.count("sample.zip") == 2


def test_hydra_config_composes_with_dataset_and_dest(served, tmp_path: Path) -> None:
    server, info = served
    with initialize_config_dir(version_base="1.3", config_dir=str(CONFIG_DIR)):
        cfg = compose("fetch", overrides=["dataset=ngsim_us101", f"dest={tmp_path / 'raw'}"])
        default = compose("fetch")
    assert default.dataset == "ngsim_i80" and default.dest == "data/raw"
    for name, location in (("ngsim_i80", "i-80"), ("ngsim_us101", "us-101")):
        spec = default.datasets[name]
        assert spec.location == location
        assert spec.landing_page == LANDING
        assert spec.files[0].url == (
            "https://data.transportation.gov/api/views/8ect-6jqj/rows.csv?accessType=DOWNLOAD"
        )
        assert spec.files[0].sha256 is None and spec.files[0].size is None
    assert cfg.dataset == "ngsim_us101" and cfg.dest == str(tmp_path / "raw")
    # run() on the composed config with the URL list pointed at the local server
    cfg.datasets.ngsim_us101.files = [
        {"url": server.url("sample.tar.gz"), "sha256": info["sample.tar.gz"][1]}
    ]
    files = run(cfg)
    assert files == [tmp_path / "raw/ngsim_us101/traj/trajectories-0500-0515.csv"]
    cfg.dataset = "nope"
    with pytest.raises(DataError, match="unknown dataset 'nope'; choose one of .* or curated"):
        run(cfg)


def test_command_line_entry_point(served, tmp_path: Path) -> None:
    server, info = served
    work = tmp_path / "cwd"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    url = server.url("sample.zip")
    ok = subprocess.run(
        [
            sys.executable,
            "-m",
            "cpidlm.data.fetch",
            "dataset=ngsim_i80",
            "dest=raw",
            f'datasets.ngsim_i80.files=[{{url:"{url}",sha256:"{info["sample.zip"][1]}"}}]',
        ],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
    )
    assert ok.returncode == 0, ok.stderr
    assert (work / "raw/ngsim_i80/README.txt").read_text() == "sample archive\n"
    assert "files ready under" in ok.stdout
    # Hydra neither changed directory nor wrote outputs/, .hydra/ or a log file
    assert sorted(p.name for p in work.iterdir()) == ["raw"]
    bad = server.url("missing.zip")
    err = subprocess.run(
        [
            sys.executable,
            "-m",
            "cpidlm.data.fetch",
            "dest=raw",
            f'datasets.ngsim_i80.files=[{{url:"{bad}"}}]',
        ],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
    )
    assert err.returncode == 2
    assert err.stderr.startswith(f"error: {bad}: HTTP 404")
    assert err.stderr.count("\n") == 1 and LANDING in err.stderr


def test_fetch_command_curated_dataset_from_the_development_copy(
    data_root: Path, tmp_path: Path
) -> None:
    require_folder(data_root, "ngsim-i80-platoons")
    cfg = compose_fetch(
        "dataset=ngsim_i80_platoons", f"dest={tmp_path}", f"mirror={data_root}", "progress=false"
    )
    files = run(cfg)
    assert len(files) == 75
    assert {p.name for p in files} == {p.name for p in (data_root / "ngsim-i80-platoons").iterdir()}
    cfg.dataset = "curated"
    cfg.curated = ["ngsim_i80_platoons", "nope"]
    with pytest.raises(DataError, match="unknown dataset 'nope'"):
        run(cfg)
