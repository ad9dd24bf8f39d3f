"""Unit conversions. Everything inside cpidlm is SI (m, s, m/s, m/s^2); readers convert at
the edge with these constants and nowhere else."""

from __future__ import annotations

FOOT = 0.3048
"""Metres per international foot (NGSIM positions, speeds and accelerations are in feet)."""

DEFAULT_DT = 0.1
"""Sampling interval of every dataset shipped or read here, in seconds."""

DEFAULT_VEHICLE_LENGTH = 4.5
"""Length in metres used when a dataset gives none (a typical passenger car). A constant
length shifts every net gap of a follower by the same amount, so it changes the IDM's
fitted s0 but not gap errors."""


def feet_to_metres(value):
    """Convert feet (or ft/s, ft/s^2) to metres (m/s, m/s^2); works on scalars and arrays."""
    return value * FOOT
