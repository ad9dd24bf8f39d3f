"""Synthetic IDM followers behind stop-and-go leaders, shared by the calibration tests."""

from __future__ import annotations

import numpy as np

from cpidlm.data.platoon import Platoon
from cpidlm.physics.synthetic import idm_follower

DT = 0.1


def synthetic_pairs(leaders, true, ids=None):
    """Platoons of two: a given leader (x, v, a) and an IDM follower with params ``true``."""
    out = []
    for j, (lx, lv, la, gap0, v0) in enumerate(leaders):
        x, v, a, _ = idm_follower(true, lx[None], lv[None], np.array([gap0]), np.array([v0]))
        fid = ids[j] if ids else f"f{j}"
        out.append(
            Platoon(
                f"p{j}",
                (f"l{j}", fid),
                np.stack([lx, x[0]]),
                np.stack([lv, v[0]]),
                np.stack([la, a[0]]),
                np.array([4.5, 4.5]),
                dt=DT,
            )
        )
    return out


def stop_and_go_leaders(n=4, steps=400, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * DT
    leaders = []
    for _ in range(n):
        period, phase = rng.uniform(15, 30), rng.uniform(0, 6)
        v = np.maximum(7.0 + 6.0 * np.sin(2 * np.pi * t / period + phase), 0.0)
        x = 200.0 + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * DT)])
        leaders.append((x, v, np.gradient(v, DT), 15.0, v[0]))
    return leaders
