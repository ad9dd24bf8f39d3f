"""What every command line of the package shares: the config folder, one-line user errors,
the torch thread setting, and the Hydra wrapper of the ``python -m cpidlm...`` commands."""

from __future__ import annotations

import errno
import functools
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from cpidlm.data.errors import DataError

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"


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
            line = os_error_line(err) if isinstance(err, OSError) else str(err)
            print(f"error: {line}", file=sys.stderr)
            sys.exit(2)
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            sys.exit(130)

    return wrapper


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
    """Run ``task(cfg)`` (or ``task(cfg, output_dir)``) on ``configs/<config_name>.yaml``
    composed with the command-line overrides (``argv``, default ``sys.argv[1:]``); a
    :class:`DataError` is printed as one line with exit status 2."""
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
