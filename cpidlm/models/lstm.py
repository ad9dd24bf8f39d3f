"""The data-driven LSTM baseline (paper 002, section 5.1.1, after Zhang et al. 2019).

An LSTM encodes each follower's history of the five car-following variables; an LSTM cell
then produces the follower's acceleration at every future step from the current
(predicted) state, and the shared integrator turns it into speed and position.
"""

from __future__ import annotations

import torch
from torch import nn

from cpidlm.data.platoon import FEATURES
from cpidlm.data.windows import Normalizer, WindowBatch
from cpidlm.models.base import Predictor
from cpidlm.physics.rollout import AccelerationFn, PlatoonState


class LSTMPredictor(Predictor):
    """LSTM encoder over the history, LSTM-cell decoder of accelerations.

    Args:
        hidden: LSTM width.
        layers: encoder layers.
        max_accel: accelerations are ``max_accel * tanh(.)``, m/s^2.
        dt, normalizer: see :class:`~cpidlm.models.base.Predictor`.

    Shapes: history features (B, n - 1, P, 5) are folded to (B (n - 1), P, 5); the decoder
    outputs (B, n - 1) accelerations per step.
    """

    name = "lstm"

    def __init__(
        self,
        hidden: int = 64,
        layers: int = 1,
        max_accel: float = 5.0,
        dt: float = 0.1,
        normalizer: Normalizer | None = None,
    ) -> None:
        super().__init__(dt=dt, normalizer=normalizer)
        n_in = len(FEATURES)
        self.encoder = nn.LSTM(n_in, hidden, num_layers=layers, batch_first=True)
        self.decoder = nn.LSTMCell(n_in, hidden)
        self.head = nn.Linear(hidden, 1)
        self.max_accel = float(max_accel)

    def acceleration_fn(self, batch: WindowBatch) -> tuple[AccelerationFn, dict]:
        hist = self.normalise(batch.history_features())  # (B, n-1, P, 5)
        b, n_f, p, n_in = hist.shape
        _, (h, c) = self.encoder(hist.reshape(b * n_f, p, n_in))
        state_hc = [h[-1], c[-1]]  # (B (n-1), hidden)

        def accel(step: int, state: PlatoonState) -> torch.Tensor:
            x_in = self.normalise(state.features()).reshape(b * n_f, n_in)
            state_hc[0], state_hc[1] = self.decoder(x_in, (state_hc[0], state_hc[1]))
            return self.max_accel * torch.tanh(self.head(state_hc[0])).reshape(b, n_f)

        return accel, {}
