"""Archives of cpidlm.data.fetch: zip and tar unpacked beside themselves, nested archives,
the names the readers expect, and archive types that cannot be unpacked."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from cpidlm.data.errors import DataError
from cpidlm.data.fetch import fetch_dataset
from tests.data.fetch._fetch_fixtures import CSV_TEXT, spec_for


def test_zip_and_tar_downloaded_verified_and_unpacked(served, tmp_path: Path) -> None:
    server, info = served
    dest = tmp_path / "raw"
    lines: list[str] = []
    files = fetch_dataset(
        spec_for(server, info, "sample.zip", "sample.tar.gz"),
        dest,
        progress=False,
        log=lines.append,
    )
    folder = dest / "test_ds"
    assert (folder / "sample.zip").stat().st_size == info["sample.zip"][0]
    assert (
        hashlib.sha256((folder / "sample.tar.gz").read_bytes()).hexdigest()
        == info["sample.tar.gz"][1]
    )
    csv_zip = folder / "vehicle-trajectory-data/0400pm-0415pm/trajectories-0400-0415.csv"
    csv_tar = folder / "traj/trajectories-0500-0515.csv"
    assert csv_zip.read_text() == CSV_TEXT
    assert csv_tar.read_text() == CSV_TEXT
    assert sorted(files) == sorted([csv_zip, folder / "README.txt", csv_tar])
    assert not list(folder.glob("*.part"))
    assert sum("sha256 verified" in line for line in lines) == 2


def test_nested_archive_and_expected_names(served, tmp_path: Path) -> None:
    server, info = served
    spec = spec_for(
        server,
        info,
        "outer.zip",
        expect_in_archives=["trajectories-0515-0530.csv", "trajectories-0400-0415.csv"],
    )
    spec["files"][0]["unpack_nested"] = True
    lines: list[str] = []
    files = fetch_dataset(spec, tmp_path / "raw", progress=False, log=lines.append)
    inner_csv = (
        tmp_path / "raw/test_ds/vehicle-trajectory-data/0515pm-0530pm/trajectories-0515-0530.csv"
    )
    assert inner_csv.read_text() == CSV_TEXT
    assert inner_csv in files
    warnings = [line for line in lines if line.startswith("warning:")]
    assert len(warnings) == 1 and "trajectories-0400-0415.csv" in warnings[0]
    assert "0515-0530" not in warnings[0]


def test_unsupported_archive_type_says_what_to_do(served, tmp_path: Path) -> None:
    server, info = served
    spec = spec_for(server, info, "sample.7z")
    with pytest.raises(DataError, match=r"cannot unpack archive type \.7z .*7z x .*unpack: false"):
        fetch_dataset(spec, tmp_path / "raw", progress=False, log=lambda _: None)
    spec["files"][0]["unpack"] = False
    assert fetch_dataset(spec, tmp_path / "raw", progress=False, log=lambda _: None) == [
        tmp_path / "raw/test_ds/sample.7z"
    ]
