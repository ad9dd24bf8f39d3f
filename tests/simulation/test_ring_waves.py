"""Wave measures on a ring, against a travelling wave of known speed and period."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpidlm.simulation.ring_waves import dominant_period, wave_lag, wave_summary

C, N, DT = 230.0, 22, 0.1


def travelling_wave(mean_speed, amplitude, wave_speed, duration=300.0, onset=0.0):
    """Cars driven by v = V + A sin(2 pi (x - c t) / C) (one wave around the ring, moving at
    c m/s in the ground frame), the wave switched on at ``onset`` s."""
    t = np.arange(0.0, duration, DT)
    x = np.zeros((N, len(t)))
    x[:, 0] = C / N * (np.arange(N) + 0.5)
    for k in range(1, len(t)):
        on = amplitude if t[k - 1] >= onset else 0.0
        x[:, k] = x[:, k - 1] + DT * (
            mean_speed + on * np.sin(2 * np.pi * (x[:, k - 1] - wave_speed * t[k - 1]) / C)
        )
    v = np.gradient(x, DT, axis=1)
    ahead = np.roll(x, -1, axis=0)
    ahead[-1] += C
    return t, x, v, ahead - x - 4.5


@settings(max_examples=6, deadline=None)
@given(wave=st.floats(-6.0, -3.0), mean=st.floats(3.0, 6.0))
def test_wave_speed_and_period_of_a_travelling_wave(wave, mean):
    t, x, v, gap = travelling_wave(mean, 1.5, wave)
    s = wave_summary(t, x, v, gap, C)
    assert s.wave_speed == pytest.approx(wave * 3.6, rel=0.05)
    # a car meets the wave every C / (its speed relative to the wave)
    assert s.period == pytest.approx(C / (mean - wave), rel=0.1)
    assert s.onset == 0.0 and s.stopped_share == 0.0
    assert s.min_gap == pytest.approx(gap.min())


def test_onset_amplitude_and_no_wave():
    t, x, v, gap = travelling_wave(5.0, 2.0, -5.0, onset=60.0)
    s = wave_summary(t, x, v, gap, C)
    assert 60.0 < s.onset < 90.0  # the spread grows past 1 m/s after the switch
    # a sine of amplitude A: std A / sqrt(2) in time, 5-95 % range about 2 A sin(0.45 pi)
    assert s.speed_std == pytest.approx(2.0 / np.sqrt(2), rel=0.15)
    assert s.speed_range == pytest.approx(2 * 2.0 * np.sin(0.45 * np.pi), rel=0.15)
    t, x, v, gap = travelling_wave(5.0, 0.1, -5.0)
    calm = wave_summary(t, x, v, gap, C)
    assert np.isnan(calm.onset) and np.isnan(calm.wave_speed) and np.isnan(calm.period)
    assert calm.mean_speed == pytest.approx(5.0, abs=0.05)


def test_lag_and_period_helpers():
    t = np.arange(0, 100, DT)
    lead = np.sin(2 * np.pi * t / 20.0)
    follow = np.roll(lead, 23)  # 2.3 s later
    assert wave_lag(lead, follow, 100) == 23
    assert dominant_period(np.stack([lead, follow]), DT) == pytest.approx(20.0, rel=0.03)
