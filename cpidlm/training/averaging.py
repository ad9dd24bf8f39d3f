"""An exponential moving average of a model's trainable weights (``train.weight_average``).

The optimiser steps the model's own weights; after every step the average moves towards
them, ``average <- average + (1 - d) * (weights - average)``. Validation, the best
checkpoint and early stopping then use the averaged weights, which sit in the middle of
the last few hundred steps' noise instead of at the end of the latest step. The decay of
update n (0-based) is ``min(decay, n / (n + 1))``: the plain mean of the weights after
every step so far until there are 1 / (1 - decay) of them, then the moving average, so the
random initialisation is never kept. Buffers (normalisation statistics, fitted highway
weights) are not averaged: they are the model's own.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import torch


class WeightAverage:
    """The moving average of ``model``'s trainable parameters.

    Args:
        model: the model whose ``requires_grad`` parameters are averaged.
        decay: d in [0, 1); 0 switches averaging off (every method is then a no-op and
            :meth:`applied` leaves the model's weights in place).
    """

    def __init__(self, model: torch.nn.Module, decay: float) -> None:
        if not 0.0 <= decay < 1.0:
            raise ValueError(f"train.weight_average must be in [0, 1), got {decay}")
        self.decay = float(decay)
        self.updates = 0
        self.shadow: dict[str, torch.Tensor] = (
            {
                name: p.detach().clone()
                for name, p in model.named_parameters()
                if p.requires_grad and p.is_floating_point()
            }
            if self.enabled
            else {}
        )

    @property
    def enabled(self) -> bool:
        return self.decay > 0.0

    def step_decay(self) -> float:
        """The decay of the next update: the running mean's until it reaches ``decay``."""
        return min(self.decay, self.updates / (self.updates + 1.0))

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        """Move the average towards ``model``'s current weights (after an optimiser step)."""
        if not self.enabled:
            return
        weight = 1.0 - self.step_decay()
        for name, p in model.named_parameters():
            if name in self.shadow:
                self.shadow[name].lerp_(p.detach(), weight)
        self.updates += 1

    @contextmanager
    def applied(self, model: torch.nn.Module) -> Iterator[torch.nn.Module]:
        """``model`` with the averaged weights inside the block, its own weights after."""
        if not self.enabled:
            yield model
            return
        params = dict(model.named_parameters())
        own = {name: params[name].detach().clone() for name in self.shadow}
        with torch.no_grad():
            for name, value in self.shadow.items():
                params[name].copy_(value)
        try:
            yield model
        finally:
            with torch.no_grad():
                for name, value in own.items():
                    params[name].copy_(value)

    def state_dict(self) -> dict[str, Any]:
        return {"decay": self.decay, "updates": self.updates, "shadow": self.shadow}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not self.enabled:
            return
        missing = sorted(set(self.shadow) - set(state["shadow"]))
        if missing:
            raise KeyError(f"weight average state lacks {missing[:3]}")
        self.updates = int(state["updates"])
        for name in self.shadow:
            self.shadow[name].copy_(state["shadow"][name])
