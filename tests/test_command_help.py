"""Every ``python -m cpidlm...`` command answers ``--help`` the same way: the module's
docstring, the usage of its config's header, the config file and its groups, exit 0."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _command_modules() -> list[str]:
    """The package's modules with a ``__main__`` block: its ``python -m`` commands."""
    found = []
    for path in sorted((REPO / "cpidlm").rglob("*.py")):
        tree = ast.parse(path.read_text())
        if any(
            isinstance(node, ast.If) and "__main__" in ast.unparse(node.test) for node in tree.body
        ):
            found.append(".".join(path.relative_to(REPO).with_suffix("").parts))
    return found


def test_the_commands_are_found():
    modules = _command_modules()
    assert {"cpidlm.calibrate", "cpidlm.data.check", "cpidlm.physics.calibration"} <= set(modules)
    assert len(modules) >= 12


@pytest.mark.slow  # one process per command, a few seconds each (torch imports)
@pytest.mark.parametrize("module", _command_modules())
def test_help_is_the_shared_answer(module):
    done = subprocess.run(
        [sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    text = done.stdout
    assert "Usage (from the config's header):" in text
    assert "Config: cpidlm/configs/" in text and "--cfg job" in text
    assert "usage:" not in text  # argparse's own help
