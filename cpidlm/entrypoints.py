"""What every command line of the package shares: the config folder, one-line user errors,
the torch thread setting, and the Hydra wrapper of the ``python -m cpidlm...`` commands."""

from __future__ import annotations

import errno
import functools
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from cpidlm.config_dir import CONFIG_DIR
from cpidlm.data.errors import DataError

if TYPE_CHECKING:  # omegaconf and hydra are imported when a command runs (fast --help)
    from omegaconf import DictConfig


def os_error_line(err: OSError) -> str:
    """One line for a failed file operation: the path, the cause, what to do."""
    where = err.filename or "file"
    if err.errno == errno.ENOSPC:
        return (
            f"{where}: no space left on device: free space, or write elsewhere "
            "(paths.runs, paths.cache, eval.out_dir)"
        )
    if err.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return (
            f"{where}: {err.strerror.lower()}: choose a writable folder (paths.runs, "
            "paths.cache, eval.out_dir) or fix its permissions"
        )
    return f"{where}: {(err.strerror or str(err)).lower()}"


def exit_with_error(line: str) -> NoReturn:
    """Print ``error: <line>`` on stderr and exit with status 2: how every command ends on a
    mistake a user can fix."""
    print(f"error: {line}", file=sys.stderr)
    sys.exit(2)


def user_errors(func):
    """Print a :class:`DataError` or an ``OSError`` as one line and exit with status 2, no
    traceback (``CPIDLM_TRACEBACK=1`` shows it); Ctrl-C exits with status 130."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except (DataError, OSError) as err:
            if os.environ.get("CPIDLM_TRACEBACK"):
                raise
            exit_with_error(os_error_line(err) if isinstance(err, OSError) else str(err))
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            sys.exit(130)

    return wrapper


def answer_help(config_name: str, doc: str | None, argv: list[str] | None = None) -> None:
    """Print the command's help and exit (status 0) if ``--help`` or ``-h`` is in ``argv``
    (default ``sys.argv[1:]``); otherwise return at once.

    Hydra's own ``--help`` composes the config once per option of every config group (a few
    seconds here); this reads the primary config's defaults list and the group folders
    instead, and names the Hydra flags that show the composed config.
    """
    args = sys.argv[1:] if argv is None else argv
    if not any(a in ("--help", "-h") for a in args):
        return
    import yaml  # PyYAML, which omegaconf uses; omegaconf itself takes a second to import

    primary = CONFIG_DIR / f"{config_name}.yaml"
    text = primary.read_text()
    defaults = (yaml.safe_load(text) or {}).get("defaults") or []
    usage = []
    for line in text.splitlines():  # the config's leading comment block
        if not line.startswith("#"):
            break
        usage.append(line)
    lines = [(doc or "").strip(), ""]
    if usage:
        lines += ["Usage (from the config's header):", *(f"  {u[2:]}" for u in usage), ""]
    lines.append(f"Config: {primary.relative_to(CONFIG_DIR.parent.parent)}")
    lines.append("Config groups (group=option; the default first):")
    for entry in defaults:
        if not isinstance(entry, dict):
            continue
        for key, default in entry.items():
            group = key.split("@")[0].removeprefix("override ").strip()
            folder = CONFIG_DIR / group
            if not folder.is_dir():
                continue
            # a leading underscore marks a file the options include (tune/_shared.yaml)
            options = sorted(
                p.stem
                for p in folder.glob("*.yaml")
                if p.stem != default and not p.stem.startswith("_")
            )
            first = [str(default)] if default is not None else ["(none)"]
            lines.append(f"  {group}: {', '.join(first + options)}")
    lines += [
        "",
        "Override any key with key=value (e.g. seed=1); -m runs a sweep over a,b,c values.",
        "  --cfg job     print the composed config and exit",
        "  --info        Hydra's view of the config search path and defaults",
        "  --hydra-help  Hydra's own options",
    ]
    print("\n".join(lines))
    sys.exit(0)


def set_threads(cfg: DictConfig) -> None:
    """``threads`` of the config (0 or absent: torch's default)."""
    import torch

    threads = int(cfg.get("threads", 0) or 0)
    if threads > 0:
        torch.set_num_threads(threads)


def hydra_command(
    config_name: str,
    task: Callable[..., Any],
    argv: list[str] | None = None,
    pass_output_dir: bool = False,
) -> int:
    """Run ``task(cfg)`` (or ``task(cfg, output_dir)``) on ``cpidlm/configs/<config_name>.yaml``
    composed with the command-line overrides (``argv``, default ``sys.argv[1:]``); a
    :class:`DataError` is printed as one line with exit status 2. ``--help`` answers as
    every command does (:func:`answer_help`, with the task's module docstring)."""
    answer_help(config_name, sys.modules[task.__module__].__doc__, argv)
    import hydra
    from hydra.core.hydra_config import HydraConfig

    @hydra.main(version_base="1.3", config_path=str(CONFIG_DIR), config_name=config_name)
    @user_errors
    def _run(cfg: DictConfig) -> None:
        if pass_output_dir:
            task(cfg, Path(HydraConfig.get().runtime.output_dir))
        else:
            task(cfg)

    if argv is not None:
        sys.argv = [sys.argv[0], *argv]
    _run()
    return 0
