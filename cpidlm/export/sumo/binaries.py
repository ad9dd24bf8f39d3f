"""SUMO's executables and its TraCI client, with installation advice when absent."""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path
from types import ModuleType

from cpidlm.data.errors import DataError

INSTALL_HINT = (
    "install SUMO with `pip install eclipse-sumo traci` (or `pip install -e .[sumo]`), "
    "or set SUMO_HOME to a SUMO installation"
)


def find_sumo(binary: str = "sumo") -> str:
    """Path of a SUMO executable: ``$SUMO_HOME/bin``, then the ``eclipse-sumo`` package,
    then ``PATH``.

    Raises:
        DataError: with installation advice when there is none.
    """
    candidates = []
    if os.environ.get("SUMO_HOME"):
        candidates.append(Path(os.environ["SUMO_HOME"]) / "bin" / binary)
    with contextlib.suppress(ImportError):  # the eclipse-sumo wheel is optional
        import sumo

        candidates.append(Path(sumo.SUMO_HOME) / "bin" / binary)
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return str(c)
    found = shutil.which(binary)
    if found:
        return found
    raise DataError(binary, f"SUMO executable {binary!r} not found: {INSTALL_HINT}")


def import_traci() -> ModuleType:
    """The ``traci`` module.

    Raises:
        DataError: with installation advice when it is not installed.
    """
    try:
        import traci
    except ImportError as err:
        raise DataError("traci", f"the TraCI client is not installed: {INSTALL_HINT}") from err
    return traci
