"""Liquid (continuous-time) recurrent cells (paper 002, eq. 10-12).

Each layer integrates ``dh/dt = -h + tanh(W_h h + W_u x + b)`` with one explicit Euler
step of size ``dt`` per input; layer ``i > 1`` takes layer ``i - 1``'s new state as input.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class LiquidCell(nn.Module):
    """One Euler step of ``h += dt (-h + tanh(W_h h + W_u x + b))``.

    Shapes: x (N, input_size), h (N, hidden_size) -> (N, hidden_size).
    """

    def __init__(self, input_size: int, hidden_size: int, dt: float = 0.1) -> None:
        super().__init__()
        self.input_map = nn.Linear(input_size, hidden_size)
        self.recurrent_map = nn.Linear(hidden_size, hidden_size, bias=False)
        self.hidden_size, self.dt = hidden_size, float(dt)

    def forward(self, x: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        # functional calls: this runs 100 times per prediction, module-call overhead adds up
        drive = F.linear(x, self.input_map.weight, self.input_map.bias)
        target = torch.tanh(torch.addmm(drive, h, self.recurrent_map.weight.T))
        return torch.lerp(h, target, self.dt)


class LiquidStack(nn.Module):
    """Stacked :class:`LiquidCell` layers (eq. 11): the state is one tensor per layer.

    ``dt`` is the cell's integration step: 1.0 makes each step a full relaxation, values
    below 1 give the smooth, slow dynamics the paper motivates (default 0.5; the data's
    0.1 s is a time unit, not this step).
    """

    def __init__(self, input_size: int, hidden_size: int, layers: int = 2, dt: float = 0.5) -> None:
        super().__init__()
        sizes = [input_size] + [hidden_size] * layers
        self.cells = nn.ModuleList(LiquidCell(sizes[i], hidden_size, dt) for i in range(layers))
        self.hidden_size = hidden_size

    def initial_state(self, n: int, like: torch.Tensor) -> list[torch.Tensor]:
        return [like.new_zeros(n, self.hidden_size) for _ in self.cells]

    def step(
        self, x: torch.Tensor, state: list[torch.Tensor]
    ) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """One input (N, input_size) -> top layer output (N, hidden) and the new state."""
        new_state = []
        for cell, h in zip(self.cells, state, strict=True):
            x = cell(x, h)
            new_state.append(x)
        return x, new_state
