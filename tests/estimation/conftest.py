"""Shared fixtures of the physics tests: the real NGSIM I-80 platoons, when present."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from cpidlm.physics.synthetic import default_data_root


def platoon_folder() -> Path:
    return default_data_root() / "ngsim-i80-platoons"


@pytest.fixture(scope="session")
def ngsim_platoons():
    """Every wide NGSIM platoon (whole files, negative gaps kept), or skip."""
    folder = platoon_folder()
    if not folder.is_dir():
        pytest.skip(f"real data not found at {folder}: set $CPIDLM_DATA to the shared data root")
    from cpidlm.data.readers import read_wide_platoon_file

    return [read_wide_platoon_file(f) for f in sorted(folder.glob("*.csv"))]


@pytest.fixture(scope="session")
def ngsim_speed_profiles(ngsim_platoons):
    """Recorded speed profiles (m/s) of every vehicle of every platoon."""
    return [np.asarray(row) for p in ngsim_platoons for row in p.v]


@pytest.fixture(autouse=True)
def _single_thread():
    """The filters here are small batches: one thread is fastest and does not contend with
    other jobs on a shared CPU (intra-op threads spin on tiny tensors)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
