"""Tests of cpidlm.data.fetch against a local HTTP server on 127.0.0.1 (no internet)."""

from __future__ import annotations

import hashlib
import http.server
import io
import os
import socket
import subprocess
import sys
import tarfile
import threading
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from cpidlm.data.errors import DataError
from cpidlm.data.fetch import (
    CONFIG_DIR,
    MANY_FILES,
    expand_files,
    fetch_dataset,
    filename_from_url,
    read_checksums,
    run,
    sha256_of,
)
from tests.conftest import require_folder

REPO = Path(__file__).resolve().parents[2]
LANDING = "https://data.transportation.gov/Automobiles/Next-Generation-Simulation-NGSIM-Vehicle-Trajector/8ect-6jqj"
CSV_TEXT = "Vehicle_ID,Frame_ID,Local_Y,Location\n1,10,100.5,i-80\n2,10,80.25,i-80\n"


class _Server:
    """A ThreadingHTTPServer on 127.0.0.1 serving ``root``; counts GET requests per path."""

    def __init__(self, root: Path, ranges: bool = False) -> None:
        self.requests: list[tuple[str, str | None]] = []
        server = self

        class Handler(http.server.SimpleHTTPRequestHandler):
            def __init__(self, *args, **kwargs) -> None:
                super().__init__(*args, directory=str(root), **kwargs)

            def log_message(self, format: str, *args: object) -> None:  # noqa: A002
                pass

            def do_GET(self) -> None:  # noqa: N802 - http.server API
                server.requests.append((self.path, self.headers.get("Range")))
                if self.path == "/truncated.bin":  # promises 1000 bytes, sends 10, hangs up
                    self.send_response(200)
                    self.send_header("Content-Length", "1000")
                    self.end_headers()
                    self.wfile.write(b"0123456789")
                    self.wfile.flush()
                    self.close_connection = True
                    return
                rng = self.headers.get("Range")
                if ranges and rng:
                    data = (root / self.path.lstrip("/")).read_bytes()
                    start = int(rng.split("=")[1].rstrip("-"))
                    self.send_response(206)
                    self.send_header("Content-Range", f"bytes {start}-{len(data) - 1}/{len(data)}")
                    self.send_header("Content-Length", str(len(data) - start))
                    self.end_headers()
                    self.wfile.write(data[start:])
                    return
                super().do_GET()

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.port = self.httpd.server_address[1]
        self.thread = threading.Thread(
            target=self.httpd.serve_forever, kwargs={"poll_interval": 0.01}, daemon=True
        )

    def url(self, name: str) -> str:
        return f"http://127.0.0.1:{self.port}/{name}"

    def count(self, name: str) -> int:
        return sum(1 for path, _ in self.requests if path == f"/{name}")


def _make_archives(root: Path) -> dict[str, tuple[int, str]]:
    """Write sample.zip, sample.tar.gz, plain.csv and outer.zip (a zip in a zip) to ``root``."""
    root.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(root / "sample.zip", "w") as zf:
        zf.writestr("vehicle-trajectory-data/0400pm-0415pm/trajectories-0400-0415.csv", CSV_TEXT)
        zf.writestr("README.txt", "sample archive\n")
    with tarfile.open(root / "sample.tar.gz", "w:gz") as tf:
        data = CSV_TEXT.encode()
        info = tarfile.TarInfo("traj/trajectories-0500-0515.csv")
        info.size = len(data)
        tf.addfile(info, io.BytesIO(data))
    (root / "plain.csv").write_text(CSV_TEXT)
    inner = io.BytesIO()
    with zipfile.ZipFile(inner, "w") as zf:
        zf.writestr("vehicle-trajectory-data/0515pm-0530pm/trajectories-0515-0530.csv", CSV_TEXT)
    with zipfile.ZipFile(root / "outer.zip", "w") as zf:
        zf.writestr("i-80-vehicle-trajectory-data.zip", inner.getvalue())
    (root / "big.bin").write_bytes(bytes(range(256)) * 400)
    (root / "sample.7z").write_bytes(b"7z\xbc\xaf\x27\x1c" + b"\0" * 32)
    return {
        p.name: (p.stat().st_size, hashlib.sha256(p.read_bytes()).hexdigest())
        for p in root.iterdir()
    }


@pytest.fixture()
def served(tmp_path: Path) -> Iterator[tuple[_Server, dict[str, tuple[int, str]]]]:
    info = _make_archives(tmp_path / "www")
    server = _Server(tmp_path / "www")
    server.thread.start()
    yield server, info
    server.httpd.shutdown()
    server.httpd.server_close()


def _spec(server: _Server, info: dict, *names: str, **extra: object) -> dict:
    files = [{"url": server.url(n), "size": info[n][0], "sha256": info[n][1]} for n in names]
    return {
        "name": "test_ds",
        "landing_page": LANDING,
        "subdir": "test_ds",
        "files": files,
        **extra,
    }


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_zip_and_tar_downloaded_verified_and_unpacked(served, tmp_path: Path) -> None:
    server, info = served
    dest = tmp_path / "raw"
    lines: list[str] = []
    files = fetch_dataset(
        _spec(server, info, "sample.zip", "sample.tar.gz"), dest, progress=False, log=lines.append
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


def test_second_call_skips_download_and_unpack(served, tmp_path: Path) -> None:
    server, info = served
    spec = _spec(server, info, "sample.zip", "plain.csv")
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


def test_corrupted_local_file_is_downloaded_again(served, tmp_path: Path) -> None:
    server, info = served
    spec = _spec(server, info, "plain.csv")
    target = tmp_path / "raw/test_ds/plain.csv"
    target.parent.mkdir(parents=True)
    target.write_text(CSV_TEXT.replace("100.5", "999.9"))  # same size, other bytes
    lines: list[str] = []
    fetch_dataset(spec, tmp_path / "raw", progress=False, log=lines.append)
    assert target.read_text() == CSV_TEXT
    assert server.count("plain.csv") == 1
    assert any("present but sha256 is" in line for line in lines)


def test_checksum_mismatch_raises_and_leaves_no_file(served, tmp_path: Path) -> None:
    server, info = served
    spec = _spec(server, info, "sample.zip")
    spec["files"][0]["sha256"] = "0" * 64
    with pytest.raises(DataError, match="sha256 is [0-9a-f]{64}, expected 0{64}; deleted"):
        fetch_dataset(spec, tmp_path / "raw", progress=False, log=lambda _: None)
    folder = tmp_path / "raw/test_ds"
    assert list(folder.iterdir()) == []


def test_size_mismatch_raises_and_leaves_no_file(served, tmp_path: Path) -> None:
    server, info = served
    spec = _spec(server, info, "plain.csv")
    spec["files"][0]["size"] = info["plain.csv"][0] + 1
    spec["files"][0]["sha256"] = None
    with pytest.raises(DataError, match=r"size is \d+ bytes, expected \d+"):
        fetch_dataset(spec, tmp_path / "raw", progress=False, log=lambda _: None)
    assert list((tmp_path / "raw/test_ds").iterdir()) == []


def test_http_404_names_status_landing_page_and_folder(served, tmp_path: Path) -> None:
    server, info = served
    spec = {
        "name": "test_ds",
        "landing_page": LANDING,
        "files": [{"url": server.url("missing.zip")}],
    }
    with pytest.raises(DataError) as err:
        fetch_dataset(spec, tmp_path / "raw", progress=False, log=lambda _: None)
    msg = str(err.value)
    assert "HTTP 404" in msg and server.url("missing.zip") in msg
    assert f"download it by hand from {LANDING} into {tmp_path / 'raw' / 'test_ds'}" in msg
    assert "\n" not in msg


def test_unreachable_host_says_offline_and_how_to_place_files(tmp_path: Path) -> None:
    url = f"http://127.0.0.1:{_closed_port()}/trajectories.csv"
    spec = {"name": "test_ds", "landing_page": LANDING, "files": [{"url": url}]}
    with pytest.raises(DataError) as err:
        fetch_dataset(spec, tmp_path / "raw", progress=False, log=lambda _: None)
    msg = str(err.value)
    assert msg.startswith(url + ": cannot connect")
    assert "offline" in msg and f"by hand from {LANDING}" in msg
    assert str(tmp_path / "raw" / "test_ds") in msg and "trajectories.csv" in msg


def test_no_checksum_prints_sha256_and_how_to_pin(served, tmp_path: Path) -> None:
    server, info = served
    spec = {"name": "test_ds", "files": [{"url": server.url("plain.csv")}]}
    lines: list[str] = []
    files = fetch_dataset(spec, tmp_path / "raw", progress=False, log=lines.append)
    assert files == [tmp_path / "raw/test_ds/plain.csv"]
    text = "\n".join(lines)
    assert info["plain.csv"][1] in text
    assert f"datasets.test_ds.files.0.sha256={info['plain.csv'][1]}" in text
    assert f"size: {info['plain.csv'][0]}" in text
    lines.clear()
    fetch_dataset(spec, tmp_path / "raw", progress=False, log=lines.append)
    assert server.count("plain.csv") == 1
    assert any("not verified: no size or sha256" in line for line in lines)


def test_partial_download_is_resumed_with_range(tmp_path: Path) -> None:
    info = _make_archives(tmp_path / "www")
    server = _Server(tmp_path / "www", ranges=True)
    server.thread.start()
    try:
        data = (tmp_path / "www/big.bin").read_bytes()
        part = tmp_path / "raw/test_ds/big.bin.part"
        part.parent.mkdir(parents=True)
        part.write_bytes(data[:40000])
        spec = _spec(server, info, "big.bin")
        fetch_dataset(spec, tmp_path / "raw", progress=False, log=lambda _: None, chunk_size=4096)
        assert (tmp_path / "raw/test_ds/big.bin").read_bytes() == data
        assert server.requests == [("/big.bin", "bytes=40000-")]
        assert not part.exists()
    finally:
        server.httpd.shutdown()
        server.httpd.server_close()


def test_partial_file_restarts_when_server_ignores_range(served, tmp_path: Path) -> None:
    server, info = served  # SimpleHTTPRequestHandler answers a Range request with 200
    data = (tmp_path / "www/big.bin").read_bytes()
    part = tmp_path / "raw/test_ds/big.bin.part"
    part.parent.mkdir(parents=True)
    part.write_bytes(b"garbage" * 100)
    fetch_dataset(
        _spec(server, info, "big.bin"), tmp_path / "raw", progress=False, log=lambda _: None
    )
    assert (tmp_path / "raw/test_ds/big.bin").read_bytes() == data
    assert server.requests == [("/big.bin", "bytes=700-")]


def test_complete_partial_file_is_checked_without_network(served, tmp_path: Path) -> None:
    server, info = served
    part = tmp_path / "raw/test_ds/plain.csv.part"
    part.parent.mkdir(parents=True)
    part.write_text(CSV_TEXT)
    files = fetch_dataset(
        _spec(server, info, "plain.csv"), tmp_path / "raw", progress=False, log=lambda _: None
    )
    assert files == [tmp_path / "raw/test_ds/plain.csv"]
    assert files[0].read_text() == CSV_TEXT and not part.exists()
    assert server.requests == []


def test_truncated_download_keeps_partial_file_for_resume(served, tmp_path: Path) -> None:
    server, _ = served
    spec = {
        "name": "test_ds",
        "landing_page": LANDING,
        "files": [{"url": server.url("truncated.bin")}],
    }
    with pytest.raises(DataError, match="rerun the command to resume"):
        fetch_dataset(spec, tmp_path / "raw", progress=False, log=lambda _: None)
    assert (tmp_path / "raw/test_ds/truncated.bin.part").read_bytes() == b"0123456789"
    assert not (tmp_path / "raw/test_ds/truncated.bin").exists()


def test_nested_archive_and_expected_names(served, tmp_path: Path) -> None:
    server, info = served
    spec = _spec(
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
    spec = _spec(server, info, "sample.7z")
    with pytest.raises(DataError, match=r"cannot unpack archive type \.7z .*7z x .*unpack: false"):
        fetch_dataset(spec, tmp_path / "raw", progress=False, log=lambda _: None)
    spec["files"][0]["unpack"] = False
    assert fetch_dataset(spec, tmp_path / "raw", progress=False, log=lambda _: None) == [
        tmp_path / "raw/test_ds/sample.7z"
    ]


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


# -- the curated data sets: checksum lists, base addresses and mirrors -----------------------

CURATED = {  # fetch config -> the data configs that read its folder
    "ngsim_i80_platoons": ["ngsim_i80_platoons"],
    "ngsim_i80_pairs": ["ngsim_i80_pairs"],
    "ngsim_i80_pairs_lanes": ["ngsim_i80_pairs_lanes", "ngsim_pairs_lanes_chains"],
    "ngsim_coifman_li": ["ngsim_coifman_li"],
    "openacc_astazero": ["openacc_astazero", "openacc_human"],
}


def _compose_fetch(*overrides: str):
    with initialize_config_dir(version_base="1.3", config_dir=str(CONFIG_DIR)):
        return compose("fetch", overrides=list(overrides))


def test_every_curated_dataset_has_a_source_and_a_checksum_per_file() -> None:
    cfg = _compose_fetch()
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
    cfg = _compose_fetch()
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
    server = _Server(tmp_path / "www")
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


def test_fetch_command_curated_dataset_from_the_development_copy(
    data_root: Path, tmp_path: Path
) -> None:
    require_folder(data_root, "ngsim-i80-platoons")
    cfg = _compose_fetch(
        "dataset=ngsim_i80_platoons", f"dest={tmp_path}", f"mirror={data_root}", "progress=false"
    )
    files = run(cfg)
    assert len(files) == 75
    assert {p.name for p in files} == {p.name for p in (data_root / "ngsim-i80-platoons").iterdir()}
    cfg.dataset = "curated"
    cfg.curated = ["ngsim_i80_platoons", "nope"]
    with pytest.raises(DataError, match="unknown dataset 'nope'"):
        run(cfg)
