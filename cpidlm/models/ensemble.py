"""A seed ensemble: the mean of several trained predictors' trajectories.

Runs of one model trained with different seeds make different errors beyond a few steps;
their mean trajectory is a prediction of its own, usually better than each run, at the
price of one forward pass (and one training) per member. The mean of the members'
positions, speeds and applied accelerations is again a consistent trajectory: every
member starts from the same measured state and integrates with the same explicit Euler
step, which is linear in the accelerations (``evaluate.py`` ``eval.ensemble=true``).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from cpidlm.data.windows import WindowBatch
from cpidlm.models.base import Prediction, Predictor
from cpidlm.physics.rollout import Trajectory


class SeedEnsemble(nn.Module):
    """Shapes: a batch of windows -> :class:`Prediction` with trajectory (B, n, F).

    Args:
        members: trained predictors of the same windows (two or more), e.g. the seeds of
            one model; each is called on the same batch.
        name: the row label of the ensemble in evaluation tables.
    """

    def __init__(self, members: Sequence[Predictor], name: str | None = None) -> None:
        super().__init__()
        if len(members) < 2:
            raise ValueError(f"an ensemble needs two or more members, got {len(members)}")
        dts = {float(m.dt) for m in members}
        if len(dts) > 1:
            raise ValueError(f"ensemble members have different steps dt: {sorted(dts)}")
        self.members = nn.ModuleList(members)
        self.dt = dts.pop()
        self.name = name or f"ensemble of {len(members)}"

    @property
    def min_gap(self) -> float | None:
        """The members' collision-guard gap, m (None when a member has no guard): the
        mean of guarded members keeps it, so the ensemble is guarded the same way."""
        gaps = [getattr(m, "min_gap", None) for m in self.members]
        return None if any(g is None for g in gaps) else min(gaps)

    def forward(self, batch: WindowBatch) -> Prediction:
        trajectories = [member(batch).trajectory for member in self.members]
        first = trajectories[0]
        mean = {
            key: torch.stack([getattr(t, key) for t in trajectories]).mean(0)
            for key in ("x", "v", "a")
        }
        # the mean of guarded members keeps their gaps (gaps are linear in positions)
        held = [t.guarded for t in trajectories]
        guarded = None if any(h is None for h in held) else torch.stack(held).any(0)
        return Prediction(trajectory=Trajectory(length=first.length, guarded=guarded, **mean))
