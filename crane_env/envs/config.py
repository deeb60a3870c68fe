"""Documented constants of the crane environments: actuator limits, rewards, tolerances, the episode
distribution.

Actuator limits (:class:`ActuatorLimits`) are chosen for a 16 t class truck crane (AD-16-like):

=============  ==============  ====================  ==============================================
drive          rate limit      acceleration limit    note
=============  ==============  ====================  ==============================================
slew theta1    0.25 rad/s      0.10 rad/s^2          2.4 rpm, 3.7 x the paper's 0.0675 rad/s
luff theta2    0.06 rad/s      0.03 rad/s^2          0 -> 80 deg in about 25 s
telescope eta1 0.25 m/s        0.125 m/s^2           8.5 -> 20 m in about 48 s (paper: 0.25 m/s)
hoist eta2     0.40 m/s        0.30 m/s^2            the paper's load-lifting rate
=============  ==============  ====================  ==============================================

The command sets a target rate; the actual rate follows at most at the acceleration limit, with
constant acceleration over each 0.1 s control period (hydraulic drives do not jump). Like a crane's
joystick, a command within the deadband (default |c| <= 0.1) gives no motion, and beyond it the
target rate grows linearly to the limit at full stick.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from crane_env.physics.params import CraneParams
from crane_env.physics.validation import InputTypeError, instance, number, number_pair, show

from . import core as C

#: control period [s]: the policy acts every 0.1 s; the physics integrates it in automatic substeps
#: (:mod:`crane_env.physics.substeps`)
CONTROL_PERIOD = 0.1
ACTUATOR_NAMES = ("theta1", "theta2", "eta1", "eta2")
#: allowed rate and acceleration limits of every drive [rad/s, m/s, rad/s^2, m/s^2] (wide: a limit
#: below 1e-6 makes the potential and the observed rates overflow)
DRIVE_LIMIT_RANGE = (1e-6, 1e3)
#: allowed reward weights (finite and small enough that no reward overflows)
REWARD_WEIGHT_RANGE = (0.0, 1e6)
#: allowed goal tolerances (lo, hi, unit): tiny ones would make the fine observations 0/0
TOLERANCE_RANGES = {
    "slew_angle": (1e-6, math.pi, "rad"),
    "radius": (1e-6, 100.0, "m"),
    "hook_height": (1e-6, 100.0, "m"),
    "rate_fraction": (1e-6, 1.0, "-"),
}
#: allowed slew angles (start, goal, slew ranges) [rad]: about 160 turns either way; far beyond, a
#: float no longer resolves the goal tolerance (at 1e17 rad the goal collapses onto the start)
ANGLE_RANGE = (-1000.0, 1000.0)
#: allowed time limits [s]: at least one control period
TIME_LIMIT_RANGE = (0.1, 1e6)


@dataclass(frozen=True)
class ActuatorLimits:
    """Rate and acceleration limits of the four working drives (SI units)."""

    slew_rate: float = 0.25  # rad/s
    slew_accel: float = 0.10  # rad/s^2
    luff_rate: float = 0.06  # rad/s
    luff_accel: float = 0.03  # rad/s^2
    telescope_rate: float = 0.25  # m/s
    telescope_accel: float = 0.125  # m/s^2
    hoist_rate: float = 0.40  # m/s
    hoist_accel: float = 0.30  # m/s^2
    #: joystick deadband: commands with |c| <= deadband give no motion (hydraulic valve overlap);
    #: beyond it the target rate grows linearly to the limit at |c| = 1
    command_deadband: float = 0.1

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "command_deadband":
                v = number("ActuatorLimits.command_deadband", self.command_deadband, 0.0, 1.0, hi_open=True)
            else:
                unit = ("rad" if f.name.startswith(("slew", "luff")) else "m") + (
                    "/s^2" if f.name.endswith("accel") else "/s")
                v = number(f"ActuatorLimits.{f.name}", getattr(self, f.name), *DRIVE_LIMIT_RANGE, unit=unit)
            object.__setattr__(self, f.name, v)

    def command_for(self, rate_fraction):
        """The command in [-1, 1] that asks for ``rate_fraction`` of the rate limit (inverse of the
        joystick law; 0 for 0)."""
        f = np.clip(np.asarray(rate_fraction, dtype=float), -1.0, 1.0)
        db = self.command_deadband
        return np.where(f == 0.0, 0.0, np.sign(f) * (db + np.abs(f) * (1.0 - db)))

    @property
    def rates(self) -> np.ndarray:
        """(4,) rate limits of theta1, theta2 [rad/s], eta1, eta2 [m/s]."""
        return np.array([self.slew_rate, self.luff_rate, self.telescope_rate, self.hoist_rate])

    @property
    def accels(self) -> np.ndarray:
        """(4,) acceleration limits [rad/s^2, m/s^2]."""
        return np.array([self.slew_accel, self.luff_accel, self.telescope_accel, self.hoist_accel])


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the four reward terms (see ``TruckCraneEnv``'s docstring)."""

    time_cost: float = 1.0  # per second of episode
    progress: float = 1.0  # per second of potential (goal distance in seconds at full rate)
    conditional_stability_cost: float = 10.0  # per second with exactly one support lifted
    tip_over_cost: float = 200.0  # once, when two or more supports lift
    success_bonus: float = 50.0  # once, goal reached and stopped

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, number(f"reward weight {f.name}", getattr(self, f.name),
                                                    *REWARD_WEIGHT_RANGE))


@dataclass(frozen=True)
class GoalTolerance:
    """When the goal counts as reached: errors within these and every drive (nearly) stopped."""

    slew_angle: float = math.radians(0.5)  # rad
    radius: float = 0.10  # m
    hook_height: float = 0.10  # m
    rate_fraction: float = 0.01  # |rate| <= rate_fraction * rate limit for every drive

    def __post_init__(self) -> None:
        for f in fields(self):
            lo, hi, unit = TOLERANCE_RANGES[f.name]
            object.__setattr__(self, f.name, number(f"GoalTolerance.{f.name}", getattr(self, f.name), lo, hi,
                                                    unit=unit))


def _deg(lo: float, hi: float) -> tuple[float, float]:
    return (math.radians(lo), math.radians(hi))


@dataclass(frozen=True)
class TaskDistribution:
    """How reset() draws an episode. Angles in rad, lengths in m, stiffness in SI. Each task has its
    own defaults (``Task.distribution``, ``Task.default_distribution()``); the task itself is the
    environment's, not the distribution's.

    ``boom_length_fraction`` and the other fractions are of the crane's own range (CraneParams), so
    the distribution follows the crane data. ``utilisation`` is the load as a fraction of the
    nominal crane's 360 deg lift-off load at the start boom pose (the capacity table,
    :class:`crane_env.physics.capacity.CapacityTable`); ``load_mass`` (kg), when given, replaces it by a
    uniform draw. Log-uniform: ``bearing_rigidity`` and ``ground_stiffness``.

    Every field is checked on construction (a range is a pair low <= high inside the bounds of
    ``_distribution_range``). The crane's own limits come first: ``boom_angle`` and ``rope_length``
    are intersected with the crane's range (less the draw margin, 1 deg and 0.1 m) when drawing, and a
    range lying wholly outside it collapses onto its nearest end, so the default distribution also
    draws for a crane whose boom cannot reach 30 deg.
    """

    utilisation: tuple[float, float] = (0.7, 1.3)
    load_mass: tuple[float, float] | None = None
    load_mass_limits: tuple[float, float] = (200.0, 16000.0)  # kg, clip of the utilisation draw
    bearing_rigidity: tuple[float, float] = (0.5e7, 5.0e7)  # N m/rad, the paper's range
    ground_stiffness: tuple[float, float] = (5.0e6, 40.0e6)  # N/m, medium to dense soil
    start_angle: tuple[float, float] = field(default_factory=lambda: _deg(-20.0, 20.0))
    slew_angle: tuple[float, float] = field(default_factory=lambda: _deg(150.0, 210.0))
    boom_angle: tuple[float, float] = field(default_factory=lambda: _deg(30.0, 60.0))
    boom_length_fraction: tuple[float, float] = (0.0, 0.6)
    rope_length: tuple[float, float] = (2.0, 6.0)
    # changes of the single operations and pick-and-place (goal minus start)
    luff_change: tuple[float, float] = field(default_factory=lambda: _deg(10.0, 25.0))
    telescope_change: tuple[float, float] = (2.0, 6.0)
    hoist_change: tuple[float, float] = (1.0, 4.0)
    #: a start or goal pose needs every support to carry at least this share of a quarter of the
    #: total weight at rest (the operator's margin: no pose at the edge of lifting a support)
    min_support_share: float = 0.15

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "load_mass" and self.load_mass is None:
                continue
            lo, hi, unit, lo_open = _distribution_range(f.name)
            name = f"TaskDistribution.{f.name}"
            if f.name == "min_support_share":
                v = number(name, self.min_support_share, lo, hi, unit=unit)
            else:
                v = number_pair(name, getattr(self, f.name), lo, hi, unit=unit, lo_open=lo_open)
            object.__setattr__(self, f.name, v)

    def replace(self, **changes) -> TaskDistribution:
        """A copy with some fields changed (checked again); an unknown field is refused."""
        d = asdict(self)
        unknown = sorted(set(map(str, changes)) - set(d))
        if unknown:
            raise ValueError(f"unknown task distribution field(s) {unknown}; allowed: {', '.join(d)}")
        d.update(changes)
        return TaskDistribution(**d)


@dataclass(frozen=True)
class SoilYield:
    """Soil that yields under one outrigger during an episode (the environments' ``soil_yield``): the way
    an outrigger pad sinks into ground that does not bear its pressure. In an episode it happens in
    (probability ``probability``), the ground stiffness under one support (drawn uniformly from the
    four) falls linearly from the episode's c_T to ``fraction`` of it over ``duration`` seconds,
    starting ``onset`` seconds after the episode's start; fraction, onset and duration are drawn
    uniformly in their ranges from ``np_random`` (after everything else, so the cranes, loads and poses
    drawn are those of the same seed without it). Nothing observes the yield but its effects: the
    ground deflection and the support forces. Off by default (``soil_yield=None``); ``True`` gives these
    defaults."""

    probability: float = 1.0
    fraction: tuple[float, float] = (0.2, 0.5)  # the ground stiffness left, a share of c_T
    onset: tuple[float, float] = (1.0, 12.0)  # [s] after the episode's start
    duration: tuple[float, float] = (0.5, 3.0)  # [s]

    def __post_init__(self) -> None:
        longest = TIME_LIMIT_RANGE[1]
        checked = {"probability": number("SoilYield.probability", self.probability, 0.0, 1.0),
                   "fraction": number_pair("SoilYield.fraction", self.fraction, 0.0, 1.0, lo_open=True),
                   "onset": number_pair("SoilYield.onset", self.onset, 0.0, longest, unit="s"),
                   "duration": number_pair("SoilYield.duration", self.duration, 0.0, longest, unit="s", lo_open=True)}
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    @classmethod
    def of(cls, value) -> SoilYield | None:
        """The ``soil_yield`` argument: None or False (off), True (the defaults), a SoilYield or a dict of
        its fields."""
        if value is None or value is False:
            return None
        if value is True:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, dict):
            unknown = sorted(set(map(str, value)) - {f.name for f in fields(cls)})
            if unknown:
                raise ValueError(f"soil_yield: unknown field(s) {unknown}; allowed: "
                                 f"{', '.join(f.name for f in fields(cls))}")
            return cls(**value)
        raise InputTypeError(f"soil_yield must be None, True, a SoilYield or a dict of its fields, got "
                             f"{show(value)} ({type(value).__name__})")


def ground_stiffness_at(t, ground_stiffness: float, yield_support: int, yield_onset: float, yield_duration: float,
                        yield_fraction: float) -> np.ndarray:
    """(4,) the ground stiffness under each support [N/m] at time t [s] of an episode with the drawn
    ``ground_stiffness`` and yielding soil (``episode_parameters``' ``yield_*``; support -1: none), as the
    compiled step applies it (at the middle of each control period)."""
    c = np.full(4, float(ground_stiffness))
    if yield_support >= 0:
        s = min(max((t - yield_onset) / yield_duration, 0.0), 1.0)
        c[int(yield_support)] *= 1.0 - (1.0 - yield_fraction) * s
    return c


def _param_range(name: str) -> tuple[float, float]:
    return next(f.metadata["range"] for f in fields(CraneParams) if f.name == name)


def _distribution_range(name: str) -> tuple[float, float, str, bool]:
    """(lo, hi, unit, lo excluded) allowed for a TaskDistribution field (both ends of a range)."""
    if name in ("utilisation",):
        return 0.0, 100.0, "-", True
    if name in ("load_mass", "load_mass_limits"):
        return (*_param_range("load_mass"), "kg", False)
    if name == "bearing_rigidity":
        return (*_param_range("bearing_rigidity"), "N m/rad", False)
    if name == "ground_stiffness":
        return (*_param_range("ground_stiffness"), "N/m", False)
    if name in ("start_angle", "slew_angle"):
        return (*ANGLE_RANGE, "rad", False)
    if name == "boom_angle":
        return _param_range("boom_angle_min")[0], _param_range("boom_angle_max")[1], "rad", False
    if name == "rope_length":
        return _param_range("rope_length_min")[0], _param_range("rope_length_max")[1], "m", False
    if name == "luff_change":
        span = _param_range("boom_angle_max")[1] - _param_range("boom_angle_min")[0]
        return -span, span, "rad", False
    if name == "telescope_change":
        hi = _param_range("boom_length_max")[1]
        return -hi, hi, "m", False
    if name == "hoist_change":
        hi = _param_range("rope_length_max")[1]
        return -hi, hi, "m", False
    if name in ("boom_length_fraction", "min_support_share"):
        return 0.0, 1.0, "-", False
    raise KeyError(name)


@dataclass(frozen=True)
class EnvConfig:
    """Everything the compiled step needs, with the crane's position limits from CraneParams."""

    params: CraneParams
    limits: ActuatorLimits
    rewards: RewardWeights
    tolerance: GoalTolerance
    dt: float
    time_limit: float
    reward: str = "goal_pose"  # the compiled step's reward and termination (core.REWARDS)
    load_sway: bool = False  # the load swings on its rope (the seven-DOF crane, crane_env.physics.sway)
    swing_damping_ratio: float = 0.005  # the swing's damping ratio (load_sway)

    def __post_init__(self) -> None:
        for name, cls in (("params", CraneParams), ("limits", ActuatorLimits), ("rewards", RewardWeights),
                          ("tolerance", GoalTolerance)):
            object.__setattr__(self, name, instance(f"EnvConfig.{name}", getattr(self, name), cls))
        object.__setattr__(self, "dt", number("EnvConfig.dt", self.dt, 0.0, 1.0, unit="s", lo_open=True))
        # at least one control period (else no step fits in an episode)
        object.__setattr__(self, "time_limit", number("time_limit", self.time_limit, max(self.dt, TIME_LIMIT_RANGE[0]),
                                                      TIME_LIMIT_RANGE[1], unit="s"))
        if self.reward not in C.REWARDS:
            raise ValueError(f"EnvConfig.reward = {self.reward!r}; allowed: {', '.join(C.REWARDS)}")
        if not isinstance(self.load_sway, (bool, np.bool_)):
            raise InputTypeError(f"load_sway = {self.load_sway!r} must be True or False")
        object.__setattr__(self, "load_sway", bool(self.load_sway))
        object.__setattr__(self, "swing_damping_ratio", number("swing_damping_ratio", self.swing_damping_ratio,
                                                               0.0, 0.2))

    @property
    def max_steps(self) -> int:
        return int(round(self.time_limit / self.dt))

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of theta1 (unbounded), theta2 [rad], eta1, eta2 [m]."""
        p = self.params
        lo = np.array([-np.inf, p.boom_angle_min, p.boom_base_length, p.rope_length_min])
        hi = np.array([np.inf, p.boom_angle_max, p.boom_length_max, p.rope_length_max])
        return lo, hi

    def vector(self) -> np.ndarray:
        """The float64 ``cfg`` vector of :mod:`crane_env.envs.core`."""
        cfg = np.zeros(C.C_SIZE)
        cfg[C.C_DT] = self.dt
        cfg[C.C_VMAX : C.C_VMAX + C.N_DRIVES] = self.limits.rates
        cfg[C.C_AMAX : C.C_AMAX + C.N_DRIVES] = self.limits.accels
        lo, hi = self.position_limits
        cfg[C.C_LO : C.C_LO + C.N_DRIVES] = lo
        cfg[C.C_HI : C.C_HI + C.N_DRIVES] = hi
        w = self.rewards
        cfg[C.C_W_TIME] = w.time_cost
        cfg[C.C_W_PROG] = w.progress
        cfg[C.C_W_COND] = w.conditional_stability_cost
        cfg[C.C_W_TIP] = w.tip_over_cost
        cfg[C.C_W_SUCC] = w.success_bonus
        t = self.tolerance
        cfg[C.C_TOL_TH] = t.slew_angle
        cfg[C.C_TOL_R] = t.radius
        cfg[C.C_TOL_H] = t.hook_height
        cfg[C.C_TOL_RATE] = t.rate_fraction
        cfg[C.C_MAX_STEPS] = self.max_steps
        # potential scales: slew angle at the slew rate, radius at the telescope rate, height at
        # the hoist rate (the potential is then "seconds to go" at those rates)
        cfg[C.C_PHI : C.C_PHI + 3] = [self.limits.slew_rate, self.limits.telescope_rate,
                                      self.limits.hoist_rate]
        cfg[C.C_DEADBAND] = self.limits.command_deadband
        cfg[C.C_REWARD] = C.REWARDS[self.reward]
        cfg[C.C_CSUP] = self.params.outrigger_stiffness
        cfg[C.C_SWAY] = 1.0 if self.load_sway else 0.0
        cfg[C.C_ZETA_SWING] = self.swing_damping_ratio
        return cfg
