"""Rate plans: smooth rest-to-rest ramps, input shapers, and the time-optimal lower bound (used by the
baselines, the manoeuvre family and the optimal-control reference).

A *plan* moves one drive by a distance D from rest to rest. Its rate follows the paper's smooth
ramp (:class:`crane_env.physics.profiles.SmoothRamp`: half-cosine start, cruise, mirrored stop),
optionally convolved with an input shaper. The environment integrates the rate exactly as linear
within each control period (constant acceleration), so the plan is the ramp's rate sampled at the
period boundaries, scaled so that those trapezoids add up to D exactly; its rate changes stay within
the drive's acceleration limit when the ramp's peak acceleration does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from crane_env.physics.profiles import SmoothRamp

#: ramps are lengthened by this factor over the acceleration limit (round-off headroom)
ACCEL_MARGIN = 1.001
#: proportional correction after a plan: time constant [s] and rate cap (fraction of the limit)
CORRECTION_TIME = 1.0
CORRECTION_RATE = 0.05


@dataclass(frozen=True)
class Shaper:
    """Impulse sequence (amplitudes summing to one, times [s])."""

    amplitudes: tuple[float, ...] = (1.0,)
    times: tuple[float, ...] = (0.0,)

    @property
    def duration(self) -> float:
        return self.times[-1]


UNSHAPED = Shaper()


def zv_shaper(frequency_hz: float, damping_ratio: float = 0.0) -> Shaper:
    """Zero-vibration shaper for a mode (two impulses, half a damped period apart)."""
    wd, K = _mode(frequency_hz, damping_ratio)
    A = np.array([1.0, K]) / (1.0 + K)
    return Shaper(tuple(A), (0.0, math.pi / wd))


def zvd_shaper(frequency_hz: float, damping_ratio: float = 0.0) -> Shaper:
    """Zero-vibration-and-derivative shaper (three impulses over one damped period): robust to
    frequency errors of about +-20 %, for the randomised bearing and ground the policy cannot see."""
    wd, K = _mode(frequency_hz, damping_ratio)
    A = np.array([1.0, 2.0 * K, K * K]) / (1.0 + K) ** 2
    return Shaper(tuple(A), (0.0, math.pi / wd, 2.0 * math.pi / wd))


def _mode(frequency_hz, zeta):
    if not (math.isfinite(frequency_hz) and frequency_hz > 0 and 0 <= zeta < 1):
        raise ValueError(f"shaper needs frequency > 0 and 0 <= damping < 1, got {frequency_hz}, {zeta}")
    w = 2.0 * math.pi * frequency_hz
    wd = w * math.sqrt(1.0 - zeta * zeta)
    K = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))
    return wd, K


def ramp_time(rate: float, accel: float, t_ramp: float | None = None) -> float:
    """Ramp duration of a smooth ramp to ``rate`` whose peak acceleration ``pi rate / (2 T)`` stays
    within ``accel`` (at least ``t_ramp`` when given)."""
    t_min = math.pi * rate / (2.0 * accel) * ACCEL_MARGIN
    return t_min if t_ramp is None else max(t_ramp, t_min)


@lru_cache(maxsize=4096)
def plan_rates(distance: float, rate: float, t_ramp: float, dt: float, shaper: Shaper = UNSHAPED) -> np.ndarray:
    """Rates at the period boundaries k dt (k = 0..N, first and last zero) of a rest-to-rest move."""
    if distance == 0.0:
        return np.zeros(1)
    ramp = SmoothRamp(0.0, abs(distance), rate, t_ramp=t_ramp)
    n = int(math.ceil((ramp.t_end + shaper.duration) / dt)) + 1
    t = dt * np.arange(n + 1)
    v = np.zeros(n + 1)
    for a, ti in zip(shaper.amplitudes, shaper.times, strict=True):
        v += a * ramp(t - ti)[1]
    covered = dt * np.sum(0.5 * (v[1:] + v[:-1]))
    v *= distance / covered
    v.flags.writeable = False
    return v


def min_move_time(distance, rate_limit: float, accel_limit: float):
    """Time-optimal rest-to-rest move of a rate- and acceleration-limited drive [s] (bang-coast-bang:
    full acceleration, cruise at the rate limit, full deceleration; bang-bang when too short to
    reach the rate limit). Ignores stability: the actuator-limited lower bound on task time."""
    d = np.abs(np.asarray(distance, dtype=float))
    v, a = float(rate_limit), float(accel_limit)
    t = np.where(d >= v * v / a, d / v + v / a, 2.0 * np.sqrt(d / a))
    return float(t) if t.ndim == 0 else t
