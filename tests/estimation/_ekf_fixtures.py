"""Synthetic IDM followers behind a wave leader, shared by the EKF tests."""

from __future__ import annotations

import numpy as np
import torch

from cpidlm.estimation.speed_observation import displacement_of
from cpidlm.physics.idm import equilibrium_gap
from cpidlm.physics.synthetic import idm_follower


def follower_behind_wave(true, steps=3000, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * 0.1
    v_lead = np.maximum(
        8 + 5 * np.sin(2 * np.pi * t / 40) + 2 * np.sin(2 * np.pi * t / 13 + rng.uniform(0, 6)), 0
    )
    x_lead = 300 + np.concatenate([[0.0], np.cumsum(0.5 * (v_lead[1:] + v_lead[:-1]) * 0.1)])
    g0 = equilibrium_gap(
        torch.tensor(v_lead[:1]), torch.tensor(v_lead[:1]), torch.tensor(true)
    ).numpy()
    _, v, _, gap = idm_follower(true, x_lead[None], v_lead[None], g0, v_lead[:1])
    return v, v_lead[None], gap


def interval_inputs(v, vl, gap, i, j):
    """Measured (v, v_lead, gap) at samples i and j, and the leader's recorded path."""
    inputs = [torch.tensor(a[:, k]) for k in (i, j) for a in (v, vl, gap)]
    speed = torch.tensor(vl[:, i + 1 : j + 1])
    return inputs, (speed, displacement_of(inputs[1], speed, 0.1))
