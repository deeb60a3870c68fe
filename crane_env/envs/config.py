"""Documented constants of the crane environments: actuator limits, rewards, tolerances, tasks.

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
from dataclasses import asdict, dataclass, field

import numpy as np

from crane_env.physics.params import CraneParams

from . import core as C

#: control period [s]: the policy acts every 0.1 s; the physics integrates it in automatic substeps
#: (:mod:`crane_env.physics.substeps`)
CONTROL_PERIOD = 0.1
ACTUATOR_NAMES = ("theta1", "theta2", "eta1", "eta2")
TASKS = ("slew", "pick_and_place", "luff", "telescope", "hoist")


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
        for k, v in asdict(self).items():
            if k == "command_deadband":
                if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 <= v < 1):
                    raise ValueError(f"ActuatorLimits.command_deadband = {v!r} must be in [0, 1)")
            elif not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"ActuatorLimits.{k} = {v!r} must be a finite number > 0")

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
        for k, v in asdict(self).items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"reward weight {k} = {v!r} must be a finite number >= 0")


@dataclass(frozen=True)
class GoalTolerance:
    """When the goal counts as reached: errors within these and every drive (nearly) stopped."""

    slew_angle: float = math.radians(0.5)  # rad
    radius: float = 0.10  # m
    hook_height: float = 0.10  # m
    rate_fraction: float = 0.01  # |rate| <= rate_fraction * rate limit for every drive

    def __post_init__(self) -> None:
        for k, v in asdict(self).items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"GoalTolerance.{k} = {v!r} must be a finite number > 0")


def _deg(lo: float, hi: float) -> tuple[float, float]:
    return (math.radians(lo), math.radians(hi))


@dataclass(frozen=True)
class TaskDistribution:
    """How reset() draws an episode. Angles in rad, lengths in m, stiffness in SI.

    ``boom_length_fraction`` and the other fractions are of the crane's own range (CraneParams), so
    the distribution follows the crane data. ``utilisation`` is the load as a fraction of the
    nominal crane's 360 deg lift-off load at the start boom pose (the capacity table,
    :class:`crane_env.physics.capacity.CapacityTable`); ``load_mass`` (kg), when given, replaces it by a
    uniform draw. Log-uniform: ``bearing_rigidity`` and ``ground_stiffness``.
    """

    task: str = "slew"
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
        if self.task not in TASKS:
            raise ValueError(f"task = {self.task!r}; allowed: {', '.join(TASKS)}")
        for k, v in asdict(self).items():
            if k in ("task", "min_support_share") or v is None:
                continue
            lo, hi = v
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"TaskDistribution.{k} = {v!r} must be a finite range (lo <= hi)")
        for k in ("bearing_rigidity", "ground_stiffness", "utilisation"):
            if getattr(self, k)[0] <= 0:
                raise ValueError(f"TaskDistribution.{k} must be > 0")

    def replace(self, **changes) -> TaskDistribution:
        d = asdict(self)
        unknown = set(changes) - set(d)
        if unknown:
            raise ValueError(f"unknown task distribution field(s): {sorted(unknown)}")
        d.update(changes)
        return TaskDistribution(**d)


#: time limits per task [s]
TIME_LIMITS = {"slew": 80.0, "pick_and_place": 100.0, "luff": 60.0, "telescope": 60.0, "hoist": 60.0}


@dataclass(frozen=True)
class EnvConfig:
    """Everything the compiled step needs, with the crane's position limits from CraneParams."""

    params: CraneParams
    limits: ActuatorLimits
    rewards: RewardWeights
    tolerance: GoalTolerance
    dt: float
    time_limit: float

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
        cfg[C.C_VMAX : C.C_VMAX + 4] = self.limits.rates
        cfg[C.C_AMAX : C.C_AMAX + 4] = self.limits.accels
        lo, hi = self.position_limits
        cfg[C.C_LO : C.C_LO + 4] = lo
        cfg[C.C_HI : C.C_HI + 4] = hi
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
        return cfg
