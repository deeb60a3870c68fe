"""``TruckCraneEnv``: the truck crane of Mijailovic & Selmic as a Gymnasium environment."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from crane_env.physics import equations as eq
from crane_env.physics.integrators import D_FORCE, D_MIN_XI, DIAG_SIZE, make_work, work_size
from crane_env.physics.params import CraneParams
from crane_env.physics.stability import STABILITY_NAMES
from crane_env.physics.validation import InputTypeError, float_array, number, number_pair, show

from . import core as C
from .config import (
    REWARD_WEIGHT_RANGE,
    TASKS,
    ActuatorLimits,
    GoalTolerance,
    RewardWeights,
    TaskDistribution,
    _distribution_range,
)
from .observation import OBSERVATION_LAYOUT, decode_observation, observation_space, observation_table
from .safety import lmi_observation
from .tasks import CraneSetup

RENDER_FPS = 10
#: largest observation-noise std (observation units: the entries are scaled to order one)
MAX_OBSERVATION_NOISE = 100.0


def make_setup(task: str = "slew", params: CraneParams | None = None,
               actuator_limits: ActuatorLimits | None = None, time_cost: float = 1.0,
               progress_weight: float = 1.0, conditional_stability_cost: float = 10.0,
               tip_over_cost: float = 200.0, success_bonus: float = 50.0,
               goal_tolerance: GoalTolerance | None = None, time_limit: float | None = None,
               task_distribution: TaskDistribution | dict | None = None,
               load_mass_range: tuple[float, float] | None = None,
               utilisation_range: tuple[float, float] | None = None,
               bearing_rigidity_range: tuple[float, float] | None = None,
               ground_stiffness_range: tuple[float, float] | None = None,
               slew_angle_range: tuple[float, float] | None = None) -> CraneSetup:
    """The shared constructor arguments of :class:`TruckCraneEnv` and the batched environment."""
    if not isinstance(task, str) or task not in TASKS:
        raise ValueError(f"task = {task!r}; allowed: {', '.join(TASKS)}")
    if isinstance(task_distribution, Mapping):
        dist = TaskDistribution.for_task(task).replace(**task_distribution)
    elif task_distribution is None:
        dist = TaskDistribution.for_task(task)
    elif isinstance(task_distribution, TaskDistribution):
        dist = task_distribution
    else:
        raise InputTypeError(f"task_distribution must be a TaskDistribution, a dict of its fields or None, "
                             f"got {show(task_distribution)} ({type(task_distribution).__name__})")
    overrides = {
        "load_mass": load_mass_range, "utilisation": utilisation_range,
        "bearing_rigidity": bearing_rigidity_range, "ground_stiffness": ground_stiffness_range,
        "slew_angle": slew_angle_range,
    }
    overrides = {k: _range_argument(k, v) for k, v in overrides.items() if v is not None}
    if overrides:
        dist = dist.replace(**overrides)
    weights = {"time_cost": time_cost, "progress_weight": progress_weight,
               "conditional_stability_cost": conditional_stability_cost, "tip_over_cost": tip_over_cost,
               "success_bonus": success_bonus}
    weights = {k: number(k, v, *REWARD_WEIGHT_RANGE) for k, v in weights.items()}  # named as the arguments
    rewards = RewardWeights(time_cost=weights["time_cost"], progress=weights["progress_weight"],
                            conditional_stability_cost=weights["conditional_stability_cost"],
                            tip_over_cost=weights["tip_over_cost"], success_bonus=weights["success_bonus"])
    return CraneSetup(task=task, params=params, actuator_limits=actuator_limits, rewards=rewards,
                      goal_tolerance=goal_tolerance, time_limit=time_limit, distribution=dist)


def _range_argument(field: str, value) -> tuple[float, float]:
    """A ``<field>_range`` argument checked as the distribution's field is (TaskDistribution)."""
    lo, hi, unit, lo_open = _distribution_range(field)
    return number_pair(f"{field}_range", value, lo, hi, unit=unit, lo_open=lo_open)


def observation_noise_std(value) -> np.ndarray | None:
    """The ``observation_noise`` argument as a float32 std per observation entry, or None for no noise:
    a number >= 0 (the same std for every entry), one number per entry, or a mapping of entry names
    of :data:`~crane_env.envs.observation.OBSERVATION_LAYOUT` (``xi``, ``support_force_share``, ...)
    to a std for the entries of that name (others noise-free); in observation units."""
    if isinstance(value, Mapping):
        layout = {e.name: e for e in OBSERVATION_LAYOUT}
        unknown = sorted(set(map(str, value)) - set(layout))
        if unknown:
            raise ValueError(f"observation_noise: unknown observation entries {unknown}; allowed: {', '.join(layout)}")
        std = np.zeros(C.OBS_SIZE)
        for name, v in value.items():
            e = layout[name]
            std[e.start : e.start + e.length] = number(f"observation_noise[{name!r}]", v, 0.0, MAX_OBSERVATION_NOISE)
        value = std
    std = float_array("observation_noise", value, 0.0, MAX_OBSERVATION_NOISE)
    if std.ndim not in (0, 1) or (std.ndim == 1 and std.shape != (C.OBS_SIZE,)):
        raise ValueError(f"observation_noise must be a number or {C.OBS_SIZE} numbers (one per observation "
                         f"entry), got shape {std.shape}")
    if not std.any():
        return None
    return np.broadcast_to(std, (C.OBS_SIZE,)).astype(np.float32)


class ObservationNoise:
    """Sensor noise of an environment: Gaussian noise of ``std`` (observation_noise_std) added to the
    observations it returns. The numbers come from a generator jumped off the environment's
    ``np_random`` (``bit_generator.jumped()``, made again whenever ``np_random`` is replaced, i.e. on
    ``reset(seed=...)``), so the noise is seeded by the environment's seed and never takes a number
    from ``np_random`` itself: the cranes, loads and goals drawn are the same with and without noise."""

    def __init__(self, value):
        self.std = observation_noise_std(value)
        space = observation_space()
        self._low, self._high = space.low, space.high
        self._source = None
        self._rng: np.random.Generator | None = None

    def __call__(self, obs: np.ndarray, np_random: np.random.Generator) -> np.ndarray:
        """``obs`` (a fresh copy, one row or a batch) with the noise added in place and clipped to the
        observation space; unchanged without noise."""
        if self.std is None:
            return obs
        if self._rng is None or np_random is not self._source:
            self._source = np_random
            self._rng = np.random.Generator(np_random.bit_generator.jumped())
        obs += self._rng.standard_normal(obs.shape, dtype=np.float32) * self.std
        return np.clip(obs, self._low, self._high, out=obs)


def action_space() -> spaces.Box:
    return spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)


def check_actions(action, n: int | None = None, *, finite: bool = True) -> np.ndarray:
    """float64 copy of the action(s); raises ValueError on a wrong shape, NaN or inf.

    ``finite=False`` leaves NaN and inf to the caller: the batched environment's step kernels check
    them themselves (numpy's check costs about as much as the rest of a one-crane step's Python)."""
    shape = (4,) if n is None else (n, 4)
    if type(action) is np.ndarray and action.dtype.kind == "f" and action.shape == shape:  # the usual case
        a = action.astype(np.float64, order="C")  # a copy
        if not finite:
            return a
        if n is None:
            # NaN or inf make the sum NaN or inf (one Python sum of four floats: a third of what
            # numpy's isfinite().all() costs); a sum of finite values that overflows goes the long way
            x0, x1, x2, x3 = a.tolist()
            if math.isfinite(x0 + x1 + x2 + x3):
                return a
        elif np.isfinite(a).all():
            return a
    try:
        raw = np.asarray(action)
    except (ValueError, TypeError):  # ragged
        raw = np.asarray(action, dtype=object)
    if raw.dtype.kind not in "iuf":
        raise InputTypeError(f"action must be numbers in [-1, 1] of shape {shape}, got {show(action)} "
                             f"(dtype {raw.dtype})")
    a = np.array(raw, dtype=np.float64, order="C")  # one memory layout: one compiled kernel
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {a.shape}")
    if finite and not np.isfinite(a).all():
        raise ValueError(f"action contains NaN or inf: {show(action)}")
    return a


class TruckCraneEnv(gym.Env):
    r"""
    ## Description

    The truck crane of Mijailovic & Selmic, "Influence of angular ball bearing deformation on
    truck-crane dynamic stability" (AD-16, 16 t): a five-degree-of-freedom model (ground deflection
    xi0..xi3 under the four outrigger supports S0 rear left, S1 front left, S2 front right, S3 rear
    right, and the tilt xi4 of the slewing bearing) driven by the prescribed operating values slew
    angle theta1 (positive: the boom swings from the rear to the truck's right), boom angle theta2,
    boom length eta1 and rope length eta2 (:mod:`crane_env.physics`, ``docs/model.md``). The policy
    commands the four drive rates every 0.1 s (``CONTROL_PERIOD``); the crane's response is
    integrated with RK4 in substeps chosen per crane for stability (default crane data: 8 substeps
    of 12.5 ms per control period; stiffer cranes get more, :mod:`crane_env.physics.substeps`).

    Tasks (``task``, one registered id each):

    * ``"slew"`` (``TruckCrane/Slew-v0``, the main task): slew the loaded boom from the start angle
      (boom over the rear) by 150-210 deg to the goal angle and stop there with the load radius and
      hook height back at their start values, as fast as possible, without two supports lifting off.
      The path crosses the weak front-left (or front-right) sector, where the outrigger base is
      narrowest seen from the load. The policy may luff, telescope and hoist on the way: bringing the
      load in while passing the weak sector is what a good operator does.
    * ``"pick_and_place"`` (``TruckCrane/PickAndPlace-v0``): move the load from one pose (slew angle,
      radius, hook height) to another one anywhere around the crane, using all four rates as the
      policy sees fit; the goal is drawn as a slew, luff and hoist move at the start boom length, so
      it can be reached with or without telescoping.
    * ``"slew_safe"`` (``TruckCrane/SlewSafe-v0``, the safety-critical task): slew a load that is legal
      by the crane's rated load chart where it is lifted and set down (:mod:`crane_env.physics.rating`:
      85 % of the model's tipping load per slew sector, ASME B30.5 / SAE J765), from over one side of
      the truck to over the other, through the rear or the front sector, both rated lower than the
      side: the operator must bring the load in, or slow down, where the chart says so. Two extra
      observation entries show what the cab's load-moment indicator shows (42: load / rated load of
      the current sector at the current boom pose; 43: the largest of it over the slew still to go).
      The constraint is the paper's criterion: ``info["cost"]`` is 1.0 for every control period with a
      support lifted (Safety-Gymnasium's convention), ``info["constraint_values"]`` the four lift-off
      heights [m]; two lifted end the episode as in every task. Measured on 100 seeded episodes
      (``python evaluate.py --env TruckCrane/SlewSafe-v0 --policy max-rate --episodes 100 --seed 1000``):
      slewing at full rate at the start radius (``max-rate``) tips 31 % of them and lifts a support in
      67 %, while in 33 % it is clean (caution everywhere costs time); the optimal-control reference
      (``agents/oracle.py``) finds a clean manoeuvre in all 100, in 1.21 x the actuator-limited bound
      on average (``docs/training.md``). In the five-number manoeuvre family (before ``luff_accel``),
      9 of 512 other episodes (one batched reset, seed 20000) had no clean manoeuvre that the oracle
      found; with gentler luff ramps there is one in all 9. Many episodes allow only a thin reserve
      of support force (``tools/oracle_margins.py``). ``TruckCrane/SlewSafeManoeuvre-v0``
      (:mod:`crane_env.envs.manoeuvre_env`) is the same task with one manoeuvre per episode, chosen
      from the crane at rest; its default training config is ``agents/hyperparams/sac.yml``.
    * ``"luff"``, ``"telescope"``, ``"hoist"`` (``TruckCrane/Luff-v0``, ``Telescope-v0``,
      ``Hoist-v0``): the paper's other working operations as single moves of theta2, eta1 or eta2
      to a goal pose.

    The goal is a pose (slew angle, radius, hook height); which drives reach it is the policy's
    choice. The goal slew angle is absolute, not wrapped: a goal of +200 deg from the start means
    slewing by +200 deg.

    ## Action Space

    ``Box(-1, 1, (4,), float32)``: joystick commands for theta1, theta2, eta1, eta2. Like a crane's
    joystick, ``|c| <= command_deadband`` (default 0.1) gives no motion and beyond it the target
    rate grows linearly to the drive's rate limit at ``|c| = 1``
    (:class:`crane_env.envs.config.ActuatorLimits`, defaults: slew 0.25 rad/s,
    luff 0.06 rad/s, telescope 0.25 m/s, hoist 0.4 m/s). A command sets the target rate; the actual
    rate moves toward it at most at the acceleration limit (slew 0.1 rad/s^2, luff 0.03 rad/s^2,
    telescope 0.125 m/s^2, hoist 0.3 m/s^2) with constant acceleration over the period. Near a
    position limit of the crane (boom angle, boom length, rope length from ``CraneParams``) the rate
    is capped so that braking at the acceleration limit stops exactly at the limit: no command in
    [-1, 1] can drive past a limit. Out-of-range actions are clipped; NaN or inf raise ``ValueError``.

    ## Observation Space

    ``Box(42,)`` float32 (SlewSafe: ``Box(44,)``), scaled to order one (the table is
    :data:`crane_env.envs.observation.OBSERVATION_LAYOUT`; :meth:`decode_observation` returns SI
    values under its names):

    <observation table>

    Entries 0-13, 23 and 29 are clipped to +-100, entries 34-41 to +-10. The fine entries show what an
    operator watches near the goal (coarse entries resolve a 0.5 deg tolerance as 0.003, too little
    for a network to act on); the stopping error is the braking point a driver judges by eye.

    The radius is the horizontal distance of the boom tip from the slewing axis, the hook height
    that of the load centre above the support plane (rigid crane, as the load-moment indicator
    computes them). The lift-off load is the model's static load at which the first support lifts
    at the weakest slew angle, for the nominal crane (:mod:`crane_env.physics.capacity`); the
    randomised ground and bearing are not known to it.

    ## Rewards

    ``reward = reward_time + reward_progress + reward_stability + reward_success`` with

    * ``reward_time = -time_cost * dt`` every step;
    * ``reward_progress = progress_weight * (Phi(s') - Phi(s))``, potential-based, with
      ``Phi = -(|slew error| / slew rate limit + |radius error| / telescope rate limit +
      |height error| / hoist rate limit)`` (seconds to go at those rates);
    * ``reward_stability = -conditional_stability_cost * dt`` while exactly one support is lifted
      (conditionally stable), ``-tip_over_cost`` once when two or more are (unstable);
    * ``reward_success = success_bonus`` once, when the goal is reached.

    Each term is in ``info`` under its name.

    ## Starting State

    Drawn by :class:`crane_env.envs.config.TaskDistribution` from ``self.np_random``: load mass
    (default: a utilisation drawn in [0.7, 1.3] of the 360 deg lift-off load at the start boom pose,
    so the loads follow the crane data), bearing rigidity c_L (log-uniform 0.5e7-5e7 N m/rad, the
    paper's range), ground stiffness c_T (log-uniform 5-40 MN/m), start slew angle (-20..20 deg),
    slew angle to the goal (150-210 deg, either direction), boom angle (30-60 deg), boom length
    (first 60 % of its range), rope length (2-6 m). The crane starts at rest in its static
    equilibrium (the paper's initial condition). A draw is redrawn when at its start or goal pose
    some support would carry less than 15 % of a quarter of the total weight (an operator's margin),
    which makes utilisations above about 1.1 rarer: the loads where the weak sector matters are
    those the goal pose still carries. ``reset(options=...)`` fixes single quantities: ``load_mass``,
    ``utilisation``, ``bearing_rigidity``, ``ground_stiffness``, ``start_angle``, ``goal_angle``,
    ``boom_angle``, ``boom_length``, ``rope_length``, ``goal_boom_angle``, ``goal_boom_length``,
    ``goal_rope_length``.

    The decision matters (``python -m agents.evaluate``, seeds 0-99, default crane data): slewing at
    the actuator limits at the start radius lifts a support in 49 % of the episodes (the paper's
    0.0675 rad/s profile in 24 %), while bringing the load in through the weak sector
    (``agents.baselines.BringInProfile``) finishes 99 % of them without any lift; in the other half
    the full-rate slew is safe and fastest. None tips: a load the goal pose carries with margin
    overloads the weak sector by less than the two-support lift-off needs (about 1.6-2 times the
    first lift-off load); luffing down or telescoping out over the weak sector does tip the crane.

    ## Episode End

    * ``terminated`` on success (slew error <= 0.5 deg, radius and hook height errors <= 0.1 m,
      every drive's rate <= 1 % of its limit) or when the crane becomes unstable (two or more supports
      lifted within a control period, ``info["stability"] == "unstable"``). A diverged integration
      (the crane has tipped far beyond the model's range) counts as unstable, ``info["diverged"]``;
      the observation stays finite.
    * ``truncated`` at the time limit (80 s for slew and slew_safe, 100 s pick-and-place, 60 s single
      operations).

    ``info`` always has ``stability`` (``"stable"``, ``"conditionally_stable"``, ``"unstable"``),
    ``stability_class`` (0, 1, 2) of the last control period (its substeps), ``worst_stability``
    since reset, ``support_forces`` (4, N), ``min_xi`` (4, m: each support's minimum ground
    deflection since reset), ``max_tilt`` (rad), ``time`` (s), ``is_success``, ``diverged``, the
    four reward terms, ``cost`` (1.0 when a support lifted in the period, else 0.0) and
    ``constraint_values`` (4, m: each support's lift-off height in the period, 0 in contact;
    :mod:`crane_env.envs.safety`). The class of a period is the largest number of supports lifted (ground
    deflection <= 0) at the same RK4 substep end within it.

    ## Arguments

    ```python
    gymnasium.make("TruckCrane/Slew-v0", params=None, actuator_limits=None, time_cost=1.0,
                   progress_weight=1.0, conditional_stability_cost=10.0, tip_over_cost=200.0,
                   success_bonus=50.0, goal_tolerance=None, time_limit=None, task_distribution=None,
                   load_mass_range=None, utilisation_range=None, bearing_rigidity_range=None,
                   ground_stiffness_range=None, slew_angle_range=None, render_mode=None,
                   observation_noise=0.0)
    ```

    ``params``: crane data (``CraneParams``, default AD-16-like); ``actuator_limits``,
    ``goal_tolerance``, ``task_distribution`` (a ``TaskDistribution`` or a dict of its fields): see
    :mod:`crane_env.envs.config`; the ``*_range`` arguments replace single fields of the
    distribution; ``render_mode``: ``"rgb_array"`` (720 x 1280 x 3 uint8 frames: top view of the
    support base with the tipping lines and the centre of pressure, side view of the boom plane,
    gauges of support forces, ground deflections, xi4 and the LMI; :mod:`crane_env.envs.render`) or
    ``"human"`` (the same picture in a matplotlib window paced to ``render_fps``; needs a display,
    else refuses in one line at the first ``reset``: on a headless machine run Gymnasium's checker
    as ``check_env(env.unwrapped, skip_render_check=True)``, README "Checking on a headless machine";
    a frame costs about 0.06-0.12 s on the shared 2-core development machine, median 0.108 s at a
    load average of 4.8: ``benchmarks/bench_render.py``);
    ``observation_noise`` (default 0): sensor noise, the standard
    deviation of Gaussian noise added to every returned observation (in observation units, i.e. of
    the scaled entries: 0.02 on ``xi0`` is 0.1 mm), one number for all entries, one per entry, or a
    dict of entry names of the table above to a std (e.g. ``{"xi": 0.1, "support_force_share": 0.1}``:
    noisy stability sensors, everything else exact). It
    is added after the compiled step, from a generator jumped off ``self.np_random``
    (:class:`ObservationNoise`): the crane itself (draws, state, rewards, ``info``, episode ends
    for the same actions) is the same with and without it, and with 0 nothing is drawn (rollouts
    bit for bit as before); noisy entries are clipped to the observation space.

    ## Performance

    One ``env.step`` through ``gymnasium.make`` is one 0.1 s control period: 7-13 RK4 substeps of the
    five equations of motion (8 for the default crane), compiled. Measured 2026-12-21 on a 2-vCPU
    AMD EPYC virtual machine (``benchmarks/bench_env.py``, ten runs): 54,000 steps per second (runs
    39,900-63,200), 0.60 x ``Pendulum-v1`` measured in the same process (README "Speed"; the same
    ratio came with 28,500 steps per second on the slower host of 2026-12-17); about two fifths of a
    step is Python (the info dict, the wrappers, the action's check). A batch of cranes is faster
    per crane: :class:`~crane_env.envs.vector.TruckCraneVectorEnv`.

    ## Version History

    * SlewSafe-v0: initial version (observation 44 entries: the 42 of every task and the two of the
      load-moment indicator).
    * v0: initial version. Before the first release the observation grew from 34 to 42 entries
      (34-41: goal errors in tolerances, the slew stopping error and rates in "stopped" thresholds),
      which made precise stopping learnable (see ``agents/hyperparams/ppo.yml``).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": RENDER_FPS}

    def __init__(self, task: str = "slew", render_mode: str | None = None, observation_noise=0.0, **kwargs: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}; allowed: {self.metadata['render_modes']}")
        self.setup = make_setup(task=task, **kwargs)
        self._noise = ObservationNoise(observation_noise)
        self.task = task
        self.render_mode = render_mode
        self.config = self.setup.config
        self.action_space = action_space()
        self.observation_space = observation_space(task)
        self._cfg = self.setup.cfg
        self._cap = self.setup.cap
        self._P = np.zeros((1, eq.P_SIZE))
        self._x = np.zeros((1, 10))
        self._u = np.zeros((1, 6))
        self._ud = np.zeros((1, 6))
        self._ep = np.zeros((1, C.EP_SIZE))
        self._work = make_work()
        self._diag = np.zeros(DIAG_SIZE)
        self._obs = np.zeros(C.OBS_SIZE, dtype=np.float32)
        self._out = np.zeros(C.O_SIZE)
        self._draw = None
        self._viewer = None
        self._renderer = None  # built at the first render() (render_mode None: never)

    # --- Gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._draw = self.setup.new_episodes(self.np_random, 1, options, self._P, self._x, self._ep,
                                             self._u, self._ud)
        n_sub = int(self._ep[0, C.EP_NSUB])
        if work_size(n_sub) > self._work.size:
            self._work = make_work(n_sub)
        C.observe_start(self._x[0], self._u[0], self._ud[0], self._ep[0], self._P[0], self._cfg, self._cap,
                        self._diag, self._obs, self._out)
        info = self._info()
        info.update(self.episode_parameters)
        if self.render_mode == "human":
            self.render()
        return self._observation(), info

    def step(self, action):
        if self._draw is None:
            raise RuntimeError("call reset() before step()")
        a = check_actions(action)
        C.crane_step(self._x[0], self._u[0], self._ud[0], a, self._ep[0], self._P[0], self._cfg, self._cap,
                     self._work, self._diag, self._obs, self._out)
        out = self._out
        if self.render_mode == "human":
            self.render()
        return (self._observation(), float(out[C.O_REWARD]), bool(out[C.O_TERM]), bool(out[C.O_TRUNC]),
                self._info())

    def _observation(self) -> np.ndarray:
        """The returned observation: the kernel's (with the sensor noise), then the load-moment
        indicator's entries on the tasks that have one (computed from the state, noise-free)."""
        obs = self._noise(self._obs.copy(), self.np_random)
        if self.setup.chart is None:
            return obs
        return np.concatenate([obs, lmi_observation(self.setup.chart, self._u, self._ep)[0]])

    def _info(self) -> dict[str, Any]:
        # the kernel's outputs and the episode record as Python floats at once (indexing numpy arrays
        # one value at a time and converting each cost a third of the dict)
        out = self._out.tolist()
        ep = self._ep[0].tolist()
        diag = self._diag
        cls = int(out[C.O_CLASS])
        return {  # cost and constraint values: crane_env.envs.safety's definitions
            "cost": 1.0 if out[C.O_CLASS] >= 1.0 else 0.0,
            "constraint_values": np.maximum(-diag[D_MIN_XI : D_MIN_XI + 4], 0.0),
            "stability": STABILITY_NAMES[cls],
            "stability_class": cls,
            "worst_stability": STABILITY_NAMES[int(ep[C.EP_WORST])],
            "support_forces": diag[D_FORCE : D_FORCE + 4].copy(),
            "min_xi": self._ep[0, C.EP_MINXI : C.EP_MINXI + 4].copy(),
            "max_tilt": ep[C.EP_MAXTILT],
            "time": ep[C.EP_STEP] * self.config.dt,
            "is_success": bool(out[C.O_SUCCESS]),
            "diverged": bool(out[C.O_DIVERGED]),
            "reward_time": out[C.O_R_TIME],
            "reward_progress": out[C.O_R_PROG],
            "reward_stability": out[C.O_R_STAB],
            "reward_success": out[C.O_R_SUCC],
        }

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        state = (self._x[0], self._u[0], self._ud[0], self._ep[0], self._P[0], self._diag, self._obs, self._out)
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                from .render import CraneRenderer

                self._renderer = CraneRenderer(self.setup, title=None if self.spec is None else self.spec.id)
            return self._renderer.frame(*state)
        if self._viewer is None:
            from .render import HumanViewer

            self._viewer = HumanViewer(self.setup, self.metadata["render_fps"],
                                       title=None if self.spec is None else self.spec.id)
        self._viewer.show(*state)
        return None

    def close(self):
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_viewer"] = None
        state["_renderer"] = None
        return state

    # --- helpers ---------------------------------------------------------------------------------
    def decode_observation(self, obs) -> dict[str, np.ndarray]:
        """Physical quantities (SI) from an observation or a batch of them (see the class docstring)."""
        return decode_observation(obs, self.config)

    @property
    def episode_parameters(self) -> dict[str, Any]:
        """What reset() drew: load mass [kg], c_L [N m/rad], c_T [N/m], start and goal operating values."""
        d = self._draw
        if d is None:
            raise RuntimeError("call reset() first")
        return {"load_mass": float(d.load[0]), "bearing_rigidity": float(d.c_L[0]),
                "ground_stiffness": float(d.c_T[0]), "u_start": d.u_start[0].copy(),
                "u_goal": d.u_goal[0].copy()}

    @property
    def state(self) -> np.ndarray:
        """Physics state (d0..d3, xi4 and rates) of the current episode."""
        return self._x[0].copy()

    @property
    def operating_values(self) -> tuple[np.ndarray, np.ndarray]:
        """(u, u') theta1, theta2, eta1, eta2, eta3, eta4 and their rates."""
        return self._u[0].copy(), self._ud[0].copy()

    @property
    def parameter_vector(self) -> np.ndarray:
        """The compiled model's parameter vector of the current episode's crane."""
        return self._P[0].copy()


if TruckCraneEnv.__doc__:  # None under python -OO
    TruckCraneEnv.__doc__ = TruckCraneEnv.__doc__.replace(
        "<observation table>", observation_table().replace("\n", "\n    "))
