"""Prescribed operating values theta1, theta2, eta1, eta2, eta3, eta4 as functions of time.

The paper prescribes its operations as "known functions ... which correspond to real exploitation
conditions" without printing them. Here every operation is a *smooth ramp*: the rate rises from zero
to its peak along a half cosine (acceleration zero at both ends of the ramp, so the drive never
jumps), holds, and falls back the same way so that the value stops exactly at its end value. These
are *the paper's fixed profiles* (``paper_profile``), documented in ``docs/model.md``.

Units: theta [rad], eta [m], rates per second, accelerations per second squared. Sign conventions
follow :mod:`crane_env.physics.params`: theta1 anticlockwise seen from above from the rear, theta2
the boom angle to the upper assembly (up positive), eta1 boom length, eta2 boom tip to load centre,
eta3/eta4 travel along x/y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .validation import InputTypeError, number, show

OPERATING_NAMES = ("theta1", "theta2", "eta1", "eta2", "eta3", "eta4")
#: largest operating value or rate [rad, m, per s] and time [s] a profile may hold
VALUE_BOUND = 1.0e6
TIME_BOUND = 1.0e6


@dataclass(frozen=True)
class SmoothRamp:
    """Move one operating value from ``start`` to ``end`` beginning at ``t_start`` [s].

    The rate follows ``v(t) = v_peak (1 - cos(pi t / t_ramp)) / 2`` up to ``v_peak`` (at most
    ``max_rate``), holds, and mirrors down. If the distance is too short for two full ramps at
    ``max_rate``, the peak rate is lowered so that the ramps meet.
    """

    start: float
    end: float
    max_rate: float
    t_ramp: float = 2.0
    t_start: float = 0.0

    def __post_init__(self) -> None:
        # (lo, hi, lo excluded, unit): values and times bounded so that distance / rate stays finite
        bounds = {"start": (-VALUE_BOUND, VALUE_BOUND, False, ""), "end": (-VALUE_BOUND, VALUE_BOUND, False, ""),
                  "max_rate": (0.0, VALUE_BOUND, True, "/s"), "t_ramp": (0.0, TIME_BOUND, True, "s"),
                  "t_start": (0.0, TIME_BOUND, False, "s")}
        for name, (lo, hi, lo_open, unit) in bounds.items():
            v = number(f"SmoothRamp.{name}", getattr(self, name), lo, hi, lo_open=lo_open, unit=unit)
            object.__setattr__(self, name, v)

    @property
    def distance(self) -> float:
        return abs(self.end - self.start)

    @property
    def peak_rate(self) -> float:
        """Peak rate reached [unit/s] (>= 0)."""
        return min(self.max_rate, self.distance / self.t_ramp)

    @property
    def t_cruise(self) -> float:
        v = self.peak_rate
        return 0.0 if v == 0.0 else max(self.distance / v - self.t_ramp, 0.0)

    @property
    def t_end(self) -> float:
        """Time at which the value has stopped at ``end`` [s]."""
        if self.distance == 0.0:
            return self.t_start
        return self.t_start + 2.0 * self.t_ramp + self.t_cruise

    def __call__(self, t):
        """(value, rate, acceleration) at time(s) ``t``."""
        if np.ndim(t) == 0:
            return self._at(float(t))
        t = np.asarray(t, dtype=float)
        sgn = 1.0 if self.end >= self.start else -1.0
        V, T, tc = self.peak_rate, self.t_ramp, self.t_cruise
        tau = t - self.t_start
        w = math.pi / T
        x = np.zeros_like(tau)
        v = np.zeros_like(tau)
        a = np.zeros_like(tau)
        if V > 0.0:
            up = (tau > 0) & (tau <= T)
            x[up] = 0.5 * V * (tau[up] - np.sin(w * tau[up]) / w)
            v[up] = 0.5 * V * (1.0 - np.cos(w * tau[up]))
            a[up] = 0.5 * V * w * np.sin(w * tau[up])
            cr = (tau > T) & (tau <= T + tc)
            x[cr] = 0.5 * V * T + V * (tau[cr] - T)
            v[cr] = V
            down = (tau > T + tc) & (tau < 2 * T + tc)
            s = tau[down] - T - tc
            x[down] = 0.5 * V * T + V * tc + V * s - 0.5 * V * (s - np.sin(w * s) / w)
            v[down] = V - 0.5 * V * (1.0 - np.cos(w * s))
            a[down] = -0.5 * V * w * np.sin(w * s)
            after = tau >= 2 * T + tc
            x[after] = self.distance
        return self.start + sgn * x, sgn * v, sgn * a

    def _at(self, t: float):
        """:meth:`__call__` at one time, without the arrays (the reference solver asks for one time
        per right-hand side): the same operations in the same order, so the same values."""
        sgn = 1.0 if self.end >= self.start else -1.0
        V, T, tc = self.peak_rate, self.t_ramp, self.t_cruise
        tau = t - self.t_start
        w = math.pi / T
        x = v = a = 0.0
        if V > 0.0:
            if 0 < tau <= T:
                x = 0.5 * V * (tau - np.sin(w * tau) / w)
                v = 0.5 * V * (1.0 - np.cos(w * tau))
                a = 0.5 * V * w * np.sin(w * tau)
            elif T < tau <= T + tc:
                x = 0.5 * V * T + V * (tau - T)
                v = V
            elif T + tc < tau < 2 * T + tc:
                s = tau - T - tc
                x = 0.5 * V * T + V * tc + V * s - 0.5 * V * (s - np.sin(w * s) / w)
                v = V - 0.5 * V * (1.0 - np.cos(w * s))
                a = -0.5 * V * w * np.sin(w * s)
            elif tau >= 2 * T + tc:
                x = self.distance
        return np.float64(self.start + sgn * x), np.float64(sgn * v), np.float64(sgn * a)


@dataclass(frozen=True)
class ShapedRamp:
    """A :class:`SmoothRamp` through an input shaper: the ramp's move split into impulses' shares,
    ``amplitudes[i]`` of it started ``times[i]`` seconds late (ZV, ZVD: the amplitudes sum to 1, so
    the value still ends at ``ramp.end``; :func:`crane_env.control.planning.zv_shaper`). A mode of
    the frequency the shaper is tuned to is left at rest after the move."""

    ramp: SmoothRamp
    amplitudes: tuple[float, ...]
    times: tuple[float, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.ramp, SmoothRamp):
            raise InputTypeError(f"ShapedRamp.ramp must be a SmoothRamp, got {show(self.ramp)}")
        for name in ("amplitudes", "times"):
            v = getattr(self, name)
            if isinstance(v, (str, bytes)) or not hasattr(v, "__len__"):
                raise InputTypeError(f"ShapedRamp.{name} must be a sequence of numbers, got {show(v)}")
        amps = tuple(number(f"ShapedRamp.amplitudes[{i}]", a, 0.0, 1.0, lo_open=True)
                     for i, a in enumerate(self.amplitudes))
        times = tuple(number(f"ShapedRamp.times[{i}]", t, 0.0, TIME_BOUND, unit="s") for i, t in enumerate(self.times))
        if not amps or len(amps) != len(times) or len(amps) > 16:
            raise ValueError(f"ShapedRamp needs 1-16 impulses with as many times as amplitudes, got "
                             f"{len(amps)} amplitudes and {len(times)} times")
        if abs(sum(amps) - 1.0) > 1e-9:
            raise ValueError(f"ShapedRamp.amplitudes must sum to 1 (the move's shares), got {sum(amps):.12g}")
        if any(b < a for a, b in zip(times, times[1:], strict=False)) or times[0] != 0.0:
            raise ValueError(f"ShapedRamp.times must start at 0 and not decrease, got {times}")
        object.__setattr__(self, "amplitudes", amps)
        object.__setattr__(self, "times", times)

    @property
    def start(self) -> float:
        return self.ramp.start

    @property
    def end(self) -> float:
        return self.ramp.end

    @property
    def t_end(self) -> float:
        """Time at which the value has stopped at ``end`` [s]."""
        return self.ramp.t_end + self.times[-1]

    def _delayed(self, ti: float) -> SmoothRamp:
        r = self.ramp
        return SmoothRamp(r.start, r.end, r.max_rate, r.t_ramp, r.t_start + ti)

    def __call__(self, t):
        """(value, rate, acceleration) at time(s) ``t``."""
        if np.ndim(t) == 0:
            return self._at(float(t))
        t = np.asarray(t, dtype=float)
        x = np.full_like(t, self.start)
        v = np.zeros_like(t)
        a = np.zeros_like(t)
        for amp, ti in zip(self.amplitudes, self.times, strict=True):
            xi, vi, ai = self._delayed(ti)(t)
            x += amp * (xi - self.start)
            v += amp * vi
            a += amp * ai
        return x, v, a

    def _at(self, t: float):
        x, v, a = self.start, 0.0, 0.0
        for amp, ti in zip(self.amplitudes, self.times, strict=True):
            xi, vi, ai = self._delayed(ti)._at(t)
            x += amp * (float(xi) - self.start)
            v += amp * float(vi)
            a += amp * float(ai)
        return np.float64(x), np.float64(v), np.float64(a)


@dataclass(frozen=True)
class Hold:
    """An operating value held constant."""

    value: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", number("Hold.value", self.value, -VALUE_BOUND, VALUE_BOUND))

    t_end = 0.0

    def __call__(self, t):
        if np.ndim(t) == 0:
            return self._at(float(t))
        t = np.asarray(t, dtype=float)
        return np.full_like(t, self.value), np.zeros_like(t), np.zeros_like(t)

    def _at(self, t: float):
        return np.float64(self.value), np.float64(0.0), np.float64(0.0)


@dataclass(frozen=True)
class OperatingProfile:
    """The six prescribed operating values as functions of time.

    ``evaluate(t)`` returns ``(u, u', u'')``, each of shape ``t.shape + (6,)`` in the order
    theta1, theta2, eta1, eta2, eta3, eta4.
    """

    theta1: SmoothRamp | ShapedRamp | Hold = field(default_factory=lambda: Hold(0.0))
    theta2: SmoothRamp | ShapedRamp | Hold = field(default_factory=lambda: Hold(math.radians(45.0)))
    eta1: SmoothRamp | ShapedRamp | Hold = field(default_factory=lambda: Hold(12.342))
    eta2: SmoothRamp | ShapedRamp | Hold = field(default_factory=lambda: Hold(3.0))
    eta3: SmoothRamp | ShapedRamp | Hold = field(default_factory=lambda: Hold(0.0))
    eta4: SmoothRamp | ShapedRamp | Hold = field(default_factory=lambda: Hold(0.0))

    def __post_init__(self) -> None:
        for name in OPERATING_NAMES:
            v = getattr(self, name)
            if not isinstance(v, (SmoothRamp, ShapedRamp, Hold)):
                raise InputTypeError(f"OperatingProfile.{name} must be a SmoothRamp, a ShapedRamp or a Hold, got "
                                     f"{show(v)} ({type(v).__name__})")

    def components(self):
        return [getattr(self, n) for n in OPERATING_NAMES]

    @property
    def t_end(self) -> float:
        """Time at which every operation has stopped [s]."""
        return max(float(c.t_end) for c in self.components())

    def evaluate(self, t):
        if np.ndim(t) == 0:  # one time: three vectors of six, built without stacking
            tt = float(t)
            parts = [c._at(tt) for c in self.components()]
            return (np.array([p[0] for p in parts]), np.array([p[1] for p in parts]),
                    np.array([p[2] for p in parts]))
        t = np.asarray(t, dtype=float)
        parts = [c(t) for c in self.components()]
        u = np.stack([p[0] for p in parts], axis=-1)
        ud = np.stack([p[1] for p in parts], axis=-1)
        udd = np.stack([p[2] for p in parts], axis=-1)
        return u, ud, udd

    def extremes(self) -> dict[str, tuple[float, float]]:
        """(min, max) of each operating value over the whole profile."""
        out = {}
        for name, c in zip(OPERATING_NAMES, self.components(), strict=True):
            if isinstance(c, Hold):
                out[name] = (c.value, c.value)
            else:
                out[name] = (min(c.start, c.end), max(c.start, c.end))
        return out


def validate_operating_values(params, u, where: str = "operating value") -> None:
    """Raise ValueError when theta2, eta1 or eta2 leave the crane's limits (names the field)."""
    u = np.atleast_2d(np.asarray(u, dtype=float))
    if not np.all(np.isfinite(u)):
        bad = int(np.argwhere(~np.isfinite(u))[0][-1])
        raise ValueError(f"{where} {OPERATING_NAMES[bad]} is not finite (NaN or inf)")
    checks = (
        (1, "theta2 (boom angle)", params.boom_angle_min, params.boom_angle_max, "rad"),
        (2, "eta1 (boom length)", params.boom_base_length, params.boom_length_max, "m"),
        (3, "eta2 (rope length)", params.rope_length_min, params.rope_length_max, "m"),
    )
    tol = 1e-9
    for idx, name, lo, hi, unit in checks:
        vmin, vmax = float(u[:, idx].min()), float(u[:, idx].max())
        if vmin < lo - tol or vmax > hi + tol:
            bad = vmin if vmin < lo - tol else vmax
            raise ValueError(
                f"{where} {name} = {bad:.6g} {unit} is outside the crane's range [{lo:.6g}, {hi:.6g}] {unit}"
            )
