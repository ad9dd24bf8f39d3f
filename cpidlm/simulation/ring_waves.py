"""Stop-and-go waves on a ring road: onset, speed, amplitude and period, from trajectories.

Inputs are the cars' unwrapped positions along the ring and their speeds, car ``i + 1``
driving ahead of car ``i`` (and car 0 one lap ahead of the last). Over the analysis window
(the run's second half by default):

- **wave speed** (km/h, negative: against the traffic): a disturbance reaches a car
  ``tau`` after it reached the car ahead, ``tau`` the lag that maximises the correlation
  of their speed signals; it covered ``x_follower(t + tau) - x_leader(t)`` meanwhile. The
  median over the pairs of that distance over ``tau``. It is the ground-frame speed of the
  literature's -15 to -20 km/h (Sugiyama et al. 2008; Tadaki et al. 2013);
- **amplitude**: the speed's standard deviation over time, and its 5-95 % range,
  averaged over the cars; the share of time cars stand (v < 0.5 m/s);
- **period**: the dominant period of each car's speed signal (the peak of its
  periodogram), median over the cars;
- **onset**: the first time the speeds of the cars differ by more than ``threshold``
  (their standard deviation across cars, m/s).

Speeds that stay within ``threshold`` over the window carry no wave: speed and period are
NaN then.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STANDING = 0.5
"""m/s: a car slower than this stands (the stopped share)."""


@dataclass(frozen=True)
class WaveSummary:
    """The wave measures of the module docstring (NaN where there is no wave)."""

    onset: float
    wave_speed: float
    speed_std: float
    speed_range: float
    period: float
    mean_speed: float
    stopped_share: float
    min_gap: float

    def as_row(self) -> dict[str, float]:
        """Table columns, units in the names."""
        return {
            "onset_s": self.onset,
            "wave_speed_kmh": self.wave_speed,
            "speed_std_ms": self.speed_std,
            "speed_range_ms": self.speed_range,
            "period_s": self.period,
            "mean_speed_ms": self.mean_speed,
            "stopped_share": self.stopped_share,
            "min_gap_m": self.min_gap,
        }


def wave_lag(v_lead: np.ndarray, v_follow: np.ndarray, max_lag: int) -> int:
    """The lag (steps, 1..max_lag) that maximises the correlation coefficient of
    ``v_lead(t)`` and ``v_follow(t + lag)`` over their overlap, each (T,)."""
    n = len(v_lead)
    scores = []
    for lag in range(1, max_lag + 1):
        a, b = v_lead[: n - lag], v_follow[lag:]
        a, b = a - a.mean(), b - b.mean()
        scale = np.sqrt(np.dot(a, a) * np.dot(b, b))
        scores.append(np.dot(a, b) / scale if scale > 0 else -np.inf)
    return int(np.argmax(scores)) + 1


def wave_speed(
    position: np.ndarray, v: np.ndarray, dt: float, circumference: float, max_lag_s: float = 15.0
) -> float:
    """Ground-frame speed of the disturbances, km/h (module docstring), (N, T) inputs."""
    n, t = v.shape
    max_lag = min(int(round(max_lag_s / dt)), t // 2)
    speeds = []
    for i in range(n):
        lead = (i + 1) % n
        x_lead = position[lead] + (circumference if lead == 0 else 0.0)
        lag = wave_lag(v[lead], v[i], max_lag)
        covered = np.mean(position[i, lag:] - x_lead[: t - lag])
        speeds.append(covered / (lag * dt))
    return float(np.median(speeds) * 3.6)


def dominant_period(v: np.ndarray, dt: float, pad: int = 8) -> float:
    """The period (s) of the largest peak of the periodogram of each row of ``v`` (N, T),
    median over the rows; periods longer than half the window are not resolved."""
    t = v.shape[1]
    centred = v - v.mean(axis=1, keepdims=True)
    power = np.abs(np.fft.rfft(centred * np.hanning(t), n=pad * t, axis=1)) ** 2
    freq = np.fft.rfftfreq(pad * t, dt)
    usable = freq >= 2.0 / (t * dt)
    peaks = freq[usable][np.argmax(power[:, usable], axis=1)]
    return float(np.median(1.0 / peaks))


def wave_summary(
    time: np.ndarray,
    position: np.ndarray,
    v: np.ndarray,
    gap: np.ndarray,
    circumference: float,
    threshold: float = 1.0,
    window_start: float | None = None,
) -> WaveSummary:
    """The measures of the module docstring for one run.

    Args:
        time: s, (T,).
        position: unwrapped positions along the ring, m, (N, T), car i + 1 ahead of car i.
        v: speeds, m/s, (N, T).
        gap: net gaps, m, (N, T).
        circumference: of the ring, m.
        threshold: m/s: speeds this far apart (std across cars) make a wave.
        window_start: s, the analysis window's start (default the run's midpoint).
    """
    dt = float(np.median(np.diff(time)))
    spread = v.std(axis=0)
    over = np.flatnonzero(spread > threshold)
    onset = float(time[over[0]] - time[0]) if len(over) else float("nan")
    start = time[0] + 0.5 * (time[-1] - time[0]) if window_start is None else window_start
    cols = time >= start
    vw, xw = v[:, cols], position[:, cols]
    std = float(vw.std(axis=1).mean())
    wave = std > threshold / 2
    return WaveSummary(
        onset=onset,
        wave_speed=wave_speed(xw, vw, dt, circumference) if wave else float("nan"),
        speed_std=std,
        speed_range=float(np.mean(np.percentile(vw, 95, axis=1) - np.percentile(vw, 5, axis=1))),
        period=dominant_period(vw, dt) if wave else float("nan"),
        mean_speed=float(vw.mean()),
        stopped_share=float(np.mean(vw < STANDING)),
        min_gap=float(np.nanmin(gap)),
    )
