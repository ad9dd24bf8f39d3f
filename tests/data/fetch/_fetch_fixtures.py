"""Shared by the fetch tests: a local HTTP server on 127.0.0.1 (no internet), sample
archives to serve, dataset specs for them, and the composed ``fetch`` config."""

from __future__ import annotations

import hashlib
import http.server
import io
import socket
import tarfile
import threading
import zipfile
from pathlib import Path

from hydra import compose, initialize_config_dir

from cpidlm.data.fetch import CONFIG_DIR

LANDING = "https://data.transportation.gov/Automobiles/Next-Generation-Simulation-NGSIM-Vehicle-Trajector/8ect-6jqj"
CSV_TEXT = "Vehicle_ID,Frame_ID,Local_Y,Location\n1,10,100.5,i-80\n2,10,80.25,i-80\n"


class LocalServer:
    """A ThreadingHTTPServer on 127.0.0.1 serving ``root``; counts GET requests per path."""

    def __init__(self, root: Path, ranges: bool = False) -> None:
        self.requests: list[tuple[str, str | None]] = []
        server = self

        class Handler(http.server.SimpleHTTPRequestHandler):
            def __init__(self, *args, **kwargs) -> None:
                super().__init__(*args, directory=str(root), **kwargs)

            def log_message(self, format: str, *args: object) -> None:  # noqa: A002
                """Nothing on stderr: the tests read ``requests``, not the server's log."""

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


def make_archives(root: Path) -> dict[str, tuple[int, str]]:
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


def spec_for(server: LocalServer, info: dict, *names: str, **extra: object) -> dict:
    files = [{"url": server.url(n), "size": info[n][0], "sha256": info[n][1]} for n in names]
    return {
        "name": "test_ds",
        "landing_page": LANDING,
        "subdir": "test_ds",
        "files": files,
        **extra,
    }


def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def compose_fetch(*overrides: str):
    with initialize_config_dir(version_base="1.3", config_dir=str(CONFIG_DIR)):
        return compose("fetch", overrides=list(overrides))
