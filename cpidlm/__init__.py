"""cpidlm: causal physics-informed deep learning for multi-step platoon prediction.

The public API is small; implementation lives in the subpackages:

- :mod:`cpidlm.data`: the canonical :class:`~cpidlm.data.Platoon`, readers, windows, splits.
- :mod:`cpidlm.physics`: the Intelligent Driver Model and the closed-loop rollout.
- :mod:`cpidlm.models`: CPIDLM and its baselines, built from shared parts.
- :mod:`cpidlm.evaluation`: metrics and tables of ``docs/protocol.md``.
"""

from cpidlm.data.platoon import FEATURES, Platoon

__all__ = ["FEATURES", "Platoon"]
__version__ = "0.1.0"
