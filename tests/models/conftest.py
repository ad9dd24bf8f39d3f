"""Fixtures shared by the model tests."""

import numpy as np
import pytest

from cpidlm.data.synthetic import generate_platoons
from cpidlm.data.windows import Normalizer, make_windows


@pytest.fixture(scope="module")
def tiny():
    """Training statistics, 8 pair windows and 3 platoon windows (P = 50, F = 20) of four
    short synthetic platoons."""
    platoons = generate_platoons(n_platoons=4, duration=12.0, seed=3).platoons
    norm = Normalizer.fit(platoons)
    pair = make_windows(platoons, history=50, future=20, stride=10, kind="pair")
    platoon = make_windows(platoons, history=50, future=20, stride=10, kind="platoon")
    return norm, pair.gather(np.arange(8)), platoon.gather(np.arange(3))
