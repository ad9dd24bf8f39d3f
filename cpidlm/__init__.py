"""cpidlm: causal physics-informed deep learning for multi-step platoon prediction.

The public API is small; implementation lives in the subpackages:

- :mod:`cpidlm.data`: the canonical :class:`~cpidlm.data.Platoon`, readers, windows, splits.
- :mod:`cpidlm.physics`: the Intelligent Driver Model and the closed-loop rollout.
- :mod:`cpidlm.models`: CPIDLM and its baselines, built from shared parts.
- :mod:`cpidlm.evaluation`: metrics and tables of ``docs/protocol.md``.
"""

from __future__ import annotations

from typing import Any

__all__ = ["FEATURES", "Platoon"]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    # Imported on first use: torch (behind Platoon) takes seconds to import, and commands
    # such as `python train.py --help` or the data fetcher should not wait for it.
    if name in __all__:
        from cpidlm.data import platoon

        return getattr(platoon, name)
    raise AttributeError(f"module 'cpidlm' has no attribute {name!r}")
