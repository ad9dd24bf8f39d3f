"""Fixtures shared by the fetch tests."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.data.fetch._fetch_fixtures import LocalServer, make_archives


@pytest.fixture()
def served(tmp_path: Path) -> Iterator[tuple[LocalServer, dict[str, tuple[int, str]]]]:
    """The sample archives of :func:`make_archives` under ``tmp_path/www``, served."""
    info = make_archives(tmp_path / "www")
    server = LocalServer(tmp_path / "www")
    server.thread.start()
    yield server, info
    server.httpd.shutdown()
    server.httpd.server_close()
