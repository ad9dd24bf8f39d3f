"""Run predictors over windows and reduce the errors with the metrics of PROTOCOL.md."""

from __future__ import annotations

import numpy as np
import torch

from cpidlm.data.windows import WindowSet
from cpidlm.evaluation.metrics import ErrorAccumulator
from cpidlm.models.base import Predictor


def follower_positions(windows: WindowSet, index: np.ndarray, n_followers: int) -> np.ndarray:
    """Platoon position (1 = first follower) of each predicted follower, (B, n_followers)."""
    first = windows.window_first[index]
    return first[:, None] + 1 + np.arange(n_followers)


@torch.inference_mode()
def evaluate_predictor(
    model: Predictor, windows: WindowSet, batch_size: int = 1024, max_windows: int | None = None
) -> ErrorAccumulator:
    """Errors of ``model`` on every window of ``windows`` (optionally the first ``max_windows``).

    The model sees each window's history and the front vehicle's true future only.
    """
    model.eval()
    acc = ErrorAccumulator(windows.future, max_position=int(windows.window_n.max()) - 1)
    seen = 0
    for index in windows.batches(batch_size):
        if max_windows is not None:
            if seen >= max_windows:
                break
            index = index[: max_windows - seen]
        seen += len(index)
        batch = windows.gather(index)
        pred = model(batch)
        true_v, true_gap = batch.future_truth()
        acc.update(
            pred.speed,
            true_v,
            pred.gap,
            true_gap,
            follower_positions(windows, index, true_v.shape[1]),
        )
    return acc
