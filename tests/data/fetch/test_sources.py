"""Sources of cpidlm.data.fetch: file names from URLs, the curated data sets' checksum
lists and base addresses, and mirrors."""

from __future__ import annotations

from pathlib import Path

import pytest
from omegaconf import OmegaConf

from cpidlm.data.errors import DataError
from cpidlm.data.fetch import (
    CONFIG_DIR,
    MANY_FILES,
    expand_files,
    fetch_dataset,
    filename_from_url,
    read_checksums,
    sha256_of,
)
from tests.conftest import require_folder
from tests.data.fetch._fetch_fixtures import CSV_TEXT, LANDING, LocalServer, compose_fetch


def test_filename_from_url() -> None:
    assert (
        filename_from_url(
            "https://x.org/api/views/8ect-6jqj/files/abc?download=true&filename=I-80-Emeryville-CA.zip"
        )
        == "I-80-Emeryville-CA.zip"
    )
    assert (
        filename_from_url("http://127.0.0.1:8000/a/b/trajectories%200400.csv")
        == "trajectories 0400.csv"
    )


CURATED = {  # fetch config -> the data configs that read its folder
    "ngsim_i80_platoons": ["ngsim_i80_platoons"],
    "ngsim_i80_pairs": ["ngsim_i80_pairs"],
    "ngsim_i80_pairs_lanes": ["ngsim_i80_pairs_lanes", "ngsim_pairs_lanes_chains"],
    "ngsim_coifman_li": ["ngsim_coifman_li"],
    "openacc_astazero": ["openacc_astazero", "openacc_human"],
}


def test_every_curated_dataset_has_a_source_and_a_checksum_per_file() -> None:
    cfg = compose_fetch()
    assert sorted(cfg.curated) == sorted(CURATED)
    for name, data_configs in CURATED.items():
        spec = OmegaConf.to_container(cfg.datasets[name], resolve=True)
        assert spec["source"] and spec["landing_page"].startswith("https://github.com/")
        for data_config in data_configs:  # the folder is the one the data configs read
            text = (CONFIG_DIR / "data" / f"{data_config}.yaml").read_text()
            assert "${paths.data_root}/" + spec["subdir"] in text, (name, data_config)
        files = expand_files(spec)
        assert files, name
        for entry in files:
            assert entry["url"].startswith("https://raw.githubusercontent.com/"), entry
            assert len(entry["sha256"]) == 64 and int(entry["sha256"], 16) >= 0
            assert entry["subdir"].split("/")[0] == spec["subdir"]
    assert len(expand_files(OmegaConf.to_container(cfg.datasets.ngsim_i80_pairs))) == 363


def test_checksum_lists_match_the_development_copies(data_root: Path) -> None:
    cfg = compose_fetch()
    for name in CURATED:
        spec = OmegaConf.to_container(cfg.datasets[name], resolve=True)
        folder = require_folder(data_root, spec["subdir"])
        listed = {
            f"{e['subdir']}/{e['filename']}".split("/", 1)[1]: e["sha256"]
            for e in expand_files(spec)
        }
        on_disk = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}
        assert set(listed) == on_disk, name
        for rel, digest in listed.items():
            assert sha256_of(folder / rel) == digest, (name, rel)


def _tiny_root(root: Path, n_files: int) -> Path:
    """A data root with one data set folder ``tiny-set`` of ``n_files`` small CSVs (some in
    a subfolder) and its checksum list; returns the list."""
    folder = root / "tiny-set"
    for i in range(n_files):
        path = folder / ("sub" if i % 2 else ".") / f"pair {i}.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(CSV_TEXT.replace("100.5", f"{100 + i}.5"))
    listing = root / "tiny.sha256"
    lines = [
        f"{sha256_of(p)}  {p.relative_to(folder).as_posix()}" for p in sorted(folder.rglob("*.csv"))
    ]
    listing.write_text("# tiny set\n" + "\n".join(lines) + "\n")
    return listing


@pytest.mark.parametrize("n_files", [3, MANY_FILES + 2])
def test_checksum_listed_dataset_from_a_local_http_source(tmp_path: Path, n_files: int) -> None:
    listing = _tiny_root(tmp_path / "www", n_files)
    server = LocalServer(tmp_path / "www")
    server.thread.start()
    try:
        spec = {
            "name": "tiny",
            "landing_page": LANDING,
            "base_url": server.url("tiny-set"),
            "subdir": "tiny-set",
            "checksums": str(listing),
        }
        lines: list[str] = []
        files = fetch_dataset(spec, tmp_path / "raw", progress=False, log=lines.append)
        assert len(files) == n_files == len(read_checksums(listing))
        for path in files:
            rel = path.relative_to(tmp_path / "raw")
            assert path.read_bytes() == (tmp_path / "www" / rel).read_bytes()
        assert (tmp_path / "raw/tiny-set/sub/pair 1.csv").exists()  # quoted space, subfolder
        if n_files > MANY_FILES:  # one summary, not a line per file
            assert (
                lines[-1] == f"tiny: {n_files} downloaded, 0 already present; all "
                f"{n_files} sha256 verified"
            )
            assert len(lines) == 2
        else:
            assert sum("sha256 verified" in line for line in lines) == n_files
        # a second run downloads nothing; a changed source file fails its checksum
        fetch_dataset(spec, tmp_path / "raw", progress=False, log=lambda _: None)
        assert len(server.requests) == n_files
        (tmp_path / "www/tiny-set/pair 0.csv").write_text(CSV_TEXT + "3,10,1.0,i-80\n")
        with pytest.raises(DataError, match="sha256 is [0-9a-f]{64}, expected"):
            fetch_dataset(spec, tmp_path / "raw2", progress=False, log=lambda _: None)
    finally:
        server.httpd.shutdown()
        server.httpd.server_close()


def test_mirror_replaces_every_source_by_the_copy(tmp_path: Path) -> None:
    listing = _tiny_root(tmp_path / "copy", 4)
    spec = {
        "name": "tiny",
        "base_url": "https://example.invalid/nowhere",  # never contacted
        "subdir": "tiny-set",
        "checksums": str(listing),
        "files": [{"url": "https://example.invalid/x/one.csv", "sha256": None}],
    }
    (tmp_path / "copy/tiny-set/one.csv").write_text(CSV_TEXT)
    for mirror in (str(tmp_path / "copy"), (tmp_path / "copy").as_uri()):
        dest = tmp_path / f"raw-{len(mirror)}"
        files = fetch_dataset(spec, dest, progress=False, log=lambda _: None, mirror=mirror)
        assert sorted(p.relative_to(dest).as_posix() for p in files) == sorted(
            p.relative_to(tmp_path / "copy").as_posix()
            for p in (tmp_path / "copy/tiny-set").rglob("*.csv")
        )
    with pytest.raises(DataError, match="cannot connect|HTTP"):
        fetch_dataset(
            spec,
            tmp_path / "raw-x",
            progress=False,
            log=lambda _: None,
            mirror=(tmp_path / "elsewhere").as_uri(),
        )
