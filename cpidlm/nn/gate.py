"""The adaptive fusion gate (paper 002, eq. 13).

An LSTM reads the follower's recent state and gives ``k = k_max sigmoid(.)`` in
``[0, k_max]`` at every future step; the fused acceleration is
``k a_data + (1 - k) a_phys`` (k_max = 0.4 keeps the physics branch dominant).
"""

from __future__ import annotations

import torch
from torch import nn

from cpidlm.nn.sequence import LSTMSequence


class AdaptiveGate(nn.Module):
    """Shapes: history (N, P, d) -> state; :meth:`step` (N, d) -> k (N,) and state."""

    def __init__(self, input_size: int, hidden_size: int = 16, k_max: float = 0.4) -> None:
        super().__init__()
        if not 0 < k_max <= 1:
            raise ValueError(f"k_max must be in (0, 1], got {k_max}")
        self.lstm = LSTMSequence(input_size, hidden_size)
        self.head = nn.Linear(hidden_size, 1)
        self.k_max = float(k_max)

    def encode(self, history: torch.Tensor):
        return self.lstm.encode(history)

    def step(self, x: torch.Tensor, state):
        out, state = self.lstm.step(x, state)
        return self.k_max * torch.sigmoid(self.head(out))[:, 0], state


def fuse(a_data: torch.Tensor, a_phys: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """Eq. 13: ``k a_data + (1 - k) a_phys`` (all broadcastable)."""
    return k * a_data + (1.0 - k) * a_phys
