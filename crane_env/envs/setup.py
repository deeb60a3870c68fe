"""What an environment holds that does not change per episode, and how it draws episodes.

:class:`CraneSetup` holds the task (a type of :mod:`crane_env.envs.tasks`), the base crane
(``CraneModel``), its capacity table and rated chart, the compiled config vector and the task
distribution; :func:`make_setup` builds it from an environment's constructor arguments (the one place
they are checked). ``draw`` takes every random number from the generator it is given (the
environment's ``np_random``): the quantities every task draws, then the task's own start angle and
goal (``Task.draw_start_angle``, ``Task.draw_goal``); ``build`` turns draws into parameter vectors and
static start states with a compiled, parallel kernel (about 0.1 ms per crane: no Python model build,
no scipy root), rejecting draws whose start or goal pose does not have all four supports in contact.

**One source per physical quantity.** The load, the bearing rigidity c_L and the ground stiffness
c_T are drawn per episode from the task distribution. A crane given in ``params`` with a value of its
own for one of them (not the ``CraneParams`` default) fixes it: the distribution's range becomes that
value, so the draw, the rated chart and the capacity table all follow it; giving such a value and a
range for the same quantity is refused. With the defaults the rated chart and the capacity table are
the nominal crane's (``params``), the drawn c_L and c_T vary around it unknown to them, as a crane's
load chart does not know the soil it stands on.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from crane_env.physics import kinematics
from crane_env.physics.capacity import capacity_table
from crane_env.physics.equations import N_U, N_X
from crane_env.physics.kinematics import hook_height, radius
from crane_env.physics.model import CraneModel
from crane_env.physics.parameters import REFERENCE_U
from crane_env.physics.params import CraneParams
from crane_env.physics.rating import rated_chart
from crane_env.physics.substeps import substep_table, substeps_for
from crane_env.physics.validation import InputTypeError, float_array, instance, mapping, number, number_pair, show

from . import core as C
from .config import (
    ANGLE_RANGE,
    CONTROL_PERIOD,
    REWARD_WEIGHT_RANGE,
    ActuatorLimits,
    EnvConfig,
    GoalTolerance,
    RewardWeights,
    SoilYield,
    TaskDistribution,
    _distribution_range,
)
from .observation import observation_space
from .tasks import Changes, Draws, Task

#: reset(options=...) keys that fix one drawn quantity (scalars; the batched env also takes arrays)
OPTION_KEYS = (
    "load_mass", "utilisation", "bearing_rigidity", "ground_stiffness",
    "start_angle", "goal_angle", "boom_angle", "boom_length", "rope_length",
    "goal_boom_angle", "goal_boom_length", "goal_rope_length",
    "yield_support", "yield_onset", "yield_duration", "yield_fraction",
)
#: the yielding soil's reset options, in the order of TaskDraws.soil's columns
YIELD_OPTIONS = ("yield_support", "yield_onset", "yield_duration", "yield_fraction")
MAX_DRAW_ROUNDS = 200
#: batches of fewer cranes than this are reset and stepped by the serial kernels (same results bit
#: for bit): a few cranes gain little from a thread pool and pay for waking it (measured on 2 cores
#: with sleeping idle threads, OMP_WAIT_POLICY=PASSIVE, crane_env/__init__.py: a batch of 4 cranes
#: stepped faster serially with another process busy, one of 16 in parallel; benchmarks/README.md)
PARALLEL_MIN_CRANES = 16
#: batches of at least this many cranes step in blocks of cranes of one substep count, integrated
#: together (structure of arrays, vectorised: crane_env.physics.batch, core.step_many_blocks; same
#: results bit for bit); smaller ones crane by crane (benchmarks/README.md)
BLOCK_MIN_CRANES = 64
#: the quantities drawn per episode that ``CraneParams`` also holds: field -> the distribution's fields
#: that draw it (the first is fixed by a value of params)
DRAWN_PARAMETERS = {"load_mass": ("load_mass", "utilisation"), "bearing_rigidity": ("bearing_rigidity",),
                    "ground_stiffness": ("ground_stiffness",)}


class InfeasibleEpisode(ValueError):
    """No episode of the task's distribution (and the reset options) has a start and a goal pose that
    carry the load with the distribution's margin: the options or the distribution must change."""


@dataclass
class TaskDraws:
    """One row per crane: load [kg], c_L [N m/rad], c_T [N/m], start and goal operating values, and the
    yielding soil (``soil`` (k, 4): support or -1 for none, start [s], duration [s], fraction)."""

    load: np.ndarray
    c_L: np.ndarray
    c_T: np.ndarray
    u_start: np.ndarray  # (k, N_U)
    u_goal: np.ndarray  # (k, N_U)
    soil: np.ndarray  # (k, 4)

    def take(self, idx) -> TaskDraws:
        return TaskDraws(self.load[idx], self.c_L[idx], self.c_T[idx], self.u_start[idx], self.u_goal[idx],
                         self.soil[idx])

    def put(self, idx, other: TaskDraws) -> None:
        self.load[idx] = other.load
        self.c_L[idx] = other.c_L
        self.c_T[idx] = other.c_T
        self.u_start[idx] = other.u_start
        self.u_goal[idx] = other.u_goal
        self.soil[idx] = other.soil


class CraneSetup:
    """Per-environment constants and the episode generator (shared by the single and batched env).

    ``task``: a task type (:mod:`crane_env.envs.tasks`) or a registered task's name."""

    def __init__(self, task: type[Task] | str = "slew", params: CraneParams | None = None,
                 actuator_limits: ActuatorLimits | None = None, rewards: RewardWeights | None = None,
                 goal_tolerance: GoalTolerance | None = None, time_limit: float | None = None,
                 distribution: TaskDistribution | None = None, soil_yield: SoilYield | None = None,
                 load_sway: bool = False, swing_damping_ratio: float = 0.005):
        from .registry import task_named

        task_type = task if isinstance(task, type) and issubclass(task, Task) else task_named(task)
        params = instance("params", params, CraneParams, from_dict=False)
        distribution = (task_type.default_distribution() if distribution is None
                        else instance("task_distribution", distribution, TaskDistribution, from_dict=False))
        time_limit = task_type.time_limit if time_limit is None else time_limit
        #: the task type, and its name
        self.task_type = task_type
        self.task = task_type.name
        self.params = params
        self.distribution = distribution
        #: the yielding soil of the episodes (config.SoilYield), or None
        self.soil_yield = SoilYield.of(soil_yield)
        self.model = CraneModel(params)
        self.config = EnvConfig(
            params=params,
            limits=instance("actuator_limits", actuator_limits, ActuatorLimits),
            rewards=instance("rewards", rewards, RewardWeights),
            tolerance=instance("goal_tolerance", goal_tolerance, GoalTolerance),
            dt=CONTROL_PERIOD,
            time_limit=time_limit,
            reward=task_type.reward,
            load_sway=load_sway,
            swing_damping_ratio=swing_damping_ratio,
        )
        #: the load swings on its rope (the seven-DOF crane; the observation gains the swing)
        self.load_sway = self.config.load_sway
        self.cfg = self.config.vector()
        self.capacity = capacity_table(params)
        self.cap = self.capacity.array
        #: the rated load chart (load-moment indicator) of the tasks that observe it, else None
        self.chart = rated_chart(params) if task_type.observes_chart else None
        #: the chart as the compiled step takes it (an empty header for tasks without one)
        self.chart_array = self.chart.array if self.chart is not None else C.NO_CHART
        #: length of the task's observation
        self.observation_size = len(observation_space(task_type.observes_chart, self.load_sway).low)
        self.P_base = self.model.P
        loads = distribution.load_mass if distribution.load_mass is not None else distribution.load_mass_limits
        if self.load_sway and not loads[0] > 0.0:
            which = "load_mass" if distribution.load_mass is not None else "load_mass_limits"
            raise ValueError(f"load_sway=True needs loads above 0 kg (the rope's pendulum is the load), and the task "
                             f"distribution's {which} starts at {float(loads[0]):g} kg")
        self._substeps = substep_table(params, self.config.dt, distribution.ground_stiffness,
                                       distribution.bearing_rigidity, (float(loads[0]), float(loads[1])))

    def substeps(self, c_T, c_L, load) -> np.ndarray:
        """RK4 substeps per control period for cranes (c_T, c_L, load): the automatic substep of
        :mod:`crane_env.physics.substeps` (stable for the crane's highest natural frequency)."""
        return substeps_for(self._substeps, self.params, self.config.dt, c_T, c_L, load)

    # --- kinematics of the operating values ------------------------------------------------------
    def radius(self, u) -> float:
        """Load radius [m] of operating values u (theta1, theta2, eta1, eta2, ...)."""
        return float(radius(np.asarray(u, float), self.P_base))

    def hook_height(self, u) -> float:
        """Height of the load centre above the support plane [m]."""
        return float(hook_height(np.asarray(u, float), self.P_base))

    def boom_angle_for_radius(self, radius, eta1) -> np.ndarray:
        """theta2 [rad] that puts the boom tip at ``radius`` with boom length ``eta1``."""
        return kinematics.boom_angle_for_radius(self.P_base, radius, eta1)

    def boom_length_for_radius(self, radius, theta2) -> np.ndarray:
        """eta1 [m] that puts the boom tip at ``radius`` with boom angle ``theta2``."""
        return kinematics.boom_length_for_radius(self.P_base, radius, theta2)

    # --- episodes ----------------------------------------------------------------------------------
    def option_range(self, name: str) -> tuple[float, float, str, bool]:
        """(lo, hi, unit, lo excluded) allowed for the reset option ``name`` (the crane's own limits for
        the boom pose)."""
        lim_lo, lim_hi = self.config.position_limits
        if name in ("boom_angle", "goal_boom_angle"):
            return float(lim_lo[1]), float(lim_hi[1]), "rad", False
        if name in ("boom_length", "goal_boom_length"):
            return float(lim_lo[2]), float(lim_hi[2]), "m", False
        if name in ("rope_length", "goal_rope_length"):
            return float(lim_lo[3]), float(lim_hi[3]), "m", False
        if name in ("start_angle", "goal_angle"):
            return (*ANGLE_RANGE, "rad", False)
        if name == "load_mass" and self.load_sway:  # the rope's pendulum is the load
            return (*_distribution_range(name)[:3], True)
        if name == "yield_support":
            return -1.0, 3.0, "", False
        if name == "yield_fraction":
            return 0.0, 1.0, "", True
        if name in ("yield_onset", "yield_duration"):
            return 0.0, 1e6, "s", name == "yield_duration"
        return _distribution_range(name)

    def check_options(self, options, n: int) -> dict[str, np.ndarray]:
        """Reset options as float arrays (a scalar or one value per crane, shape (n,)), each checked
        against :meth:`option_range`; a one-line error names a bad option and what it allows."""
        options = mapping("reset options", options)
        unknown = set(options) - set(OPTION_KEYS) - {"reset_mask"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; allowed: {', '.join(OPTION_KEYS)}")
        out = {}
        for name, value in options.items():
            if name == "reset_mask":
                out[name] = value
                continue
            lo, hi, unit, lo_open = self.option_range(name)
            v = float_array(f"reset option {name}", value, lo, hi, unit=unit, lo_open=lo_open)
            if name == "yield_support" and np.any(v != np.round(v)):
                raise ValueError(f"reset option yield_support must be a support index 0..3 or -1 (none), got "
                                 f"{show(value)}")
            if v.ndim != 0 and v.shape != (n,):
                raise ValueError(f"reset option {name} must be a number or have shape ({n},) (one value per "
                                 f"crane), got shape {v.shape}")
            out[name] = v
        return out

    def draw(self, rng: np.random.Generator, k: int, options: dict | None = None) -> TaskDraws:
        """k episodes from the task distribution; ``options`` fix single quantities (OPTION_KEYS)."""
        d = self.distribution
        p = self.params
        options = self.check_options(options, k)

        def uni(rng_range):
            return rng.uniform(rng_range[0], rng_range[1], size=k)

        def loguni(rng_range):
            # exp(log(x)) may round past the range's ends (a range (1e10, 1e10) would leave the crane's)
            draw = np.exp(rng.uniform(math.log(rng_range[0]), math.log(rng_range[1]), size=k))
            return np.minimum(np.maximum(draw, rng_range[0]), rng_range[1])  # np.clip's values, cheaper

        def opt(name, value):
            if name in options:
                return np.broadcast_to(options[name], (k,)).copy()
            return value

        lim_lo, lim_hi = self.config.position_limits
        # draw margin inside the limits, at most a quarter of a (short) range
        margin = np.minimum(np.array([0.0, math.radians(1.0), 0.0, 0.1]), 0.25 * (lim_hi - lim_lo))
        lo = lim_lo + margin
        hi = lim_hi - margin

        def within(rng_range, j):
            """A distribution range intersected with the crane's range j (a range wholly outside
            collapses onto the nearest end): the draws follow the crane's own limits."""
            a = min(max(rng_range[0], float(lo[j])), float(hi[j]))
            b = min(max(rng_range[1], float(lo[j])), float(hi[j]))
            return (a, b)

        # every quantity is drawn in a fixed order so that a seed fixes the episode
        c_L = opt("bearing_rigidity", loguni(d.bearing_rigidity))
        c_T = opt("ground_stiffness", loguni(d.ground_stiffness))
        rho = opt("utilisation", uni(d.utilisation))
        load_uniform = uni(d.load_mass) if d.load_mass is not None else None
        boom_span = p.boom_length_max - p.boom_base_length
        th2 = opt("boom_angle", uni(within(d.boom_angle, 1)))
        e1 = opt("boom_length", p.boom_base_length + boom_span * uni(d.boom_length_fraction))
        e2 = opt("rope_length", uni(within(d.rope_length, 3)))
        sign = np.where(rng.random(k) < 0.5, -1.0, 1.0)
        signs = np.where(rng.random((k, 3)) < 0.5, -1.0, 1.0)
        draws = Draws(rng=rng, k=k, d=d, lo=lo, hi=hi, sign=sign, signs=signs)
        th1 = opt("start_angle", self.task_type.draw_start_angle(draws))
        u0 = np.zeros((k, N_U))
        u0[:, 0], u0[:, 1], u0[:, 2], u0[:, 3] = th1, th2, e1, e2
        ug = u0.copy()
        changes = Changes(slew=uni(d.slew_angle), luff=uni(d.luff_change), telescope=uni(d.telescope_change),
                          hoist=uni(d.hoist_change))
        self.task_type.draw_goal(draws, u0, ug, changes)
        ug[:, 0] = opt("goal_angle", ug[:, 0])
        ug[:, 1] = opt("goal_boom_angle", ug[:, 1])
        ug[:, 2] = opt("goal_boom_length", ug[:, 2])
        ug[:, 3] = opt("goal_rope_length", ug[:, 3])
        # one test of both poses (a draw is redrawn in rounds: twelve tests of small arrays cost as
        # much as the draw), then the first quantity outside its range named
        lo3, hi3 = lim_lo[1:4], lim_hi[1:4]
        if ((u0[:, 1:4] < lo3) | (u0[:, 1:4] > hi3) | (ug[:, 1:4] < lo3) | (ug[:, 1:4] > hi3)).any():
            for j, name in ((1, "boom angle"), (2, "boom length"), (3, "rope length")):
                for arr, which in ((u0, "start"), (ug, "goal")):
                    if np.any(arr[:, j] < lim_lo[j]) or np.any(arr[:, j] > lim_hi[j]):
                        raise ValueError(f"{which} {name} outside the crane's range "
                                         f"[{lim_lo[j]:.4g}, {lim_hi[j]:.4g}]")
        rated, legal = self.task_type.reference_load(self, u0, ug)
        load = np.minimum(rho * rated, legal) if load_uniform is None else load_uniform
        load = np.minimum(np.maximum(load, d.load_mass_limits[0]), d.load_mass_limits[1])
        load = opt("load_mass", load)
        soil = np.zeros((k, 4))
        soil[:, 0] = -1.0
        y = self.soil_yield
        if y is not None:  # drawn last: without it, the same seed draws the same episodes
            happens = rng.random(k) < y.probability
            soil[:, 0] = np.where(happens, rng.integers(0, 4, size=k), -1.0)
            soil[:, 1], soil[:, 2], soil[:, 3] = uni(y.onset), uni(y.duration), uni(y.fraction)
        for j, name in enumerate(YIELD_OPTIONS):
            soil[:, j] = opt(name, soil[:, j])
        missing = [name for name in YIELD_OPTIONS[1:] if name not in options]
        if "yield_support" in options and self.soil_yield is None and missing:  # a yield fixed by options alone
            raise ValueError(f"reset option yield_support needs {', '.join(missing)} too where the environment "
                             "has no soil_yield to draw them from")
        return TaskDraws(load, c_L, c_T, u0, ug, soil)

    def build(self, draws: TaskDraws, P_out, X_out, EP_out) -> np.ndarray:
        """Fill parameter rows, start states and episode records; returns the accepted mask."""
        p = self.params
        ok = np.zeros(draws.load.shape[0], dtype=np.bool_)
        n_sub = self.substeps(draws.c_T, draws.c_L, draws.load)
        kernel = C.build_cranes if draws.load.shape[0] >= PARALLEL_MIN_CRANES else C.build_cranes_serial
        kernel(self.P_base, p.outrigger_stiffness, p.support_damping_ratio, p.bearing_damping_ratio,
               p.total_mass - p.load_mass, p.gravity, REFERENCE_U, draws.load, draws.c_L, draws.c_T,
               n_sub, np.ascontiguousarray(draws.u_start), np.ascontiguousarray(draws.u_goal),
               self.distribution.min_support_share, np.ascontiguousarray(draws.soil), P_out, X_out, EP_out, ok)
        return ok

    def new_episodes(self, rng, k, options, P_out, X_out, EP_out, U_out, UD_out) -> TaskDraws:
        """Draw and build k episodes into the given rows, redrawing rejected ones."""
        draws = self.draw(rng, k, options)
        todo = np.arange(k)
        for _ in range(MAX_DRAW_ROUNDS):
            sub = draws.take(todo)
            Pt = np.empty((todo.size, P_out.shape[1]))
            Xt = np.empty((todo.size, N_X))
            Et = np.empty((todo.size, C.EP_SIZE))
            ok = self.build(sub, Pt, Xt, Et)
            acc = todo[ok]
            P_out[acc], X_out[acc], EP_out[acc] = Pt[ok], Xt[ok], Et[ok]
            todo = todo[~ok]
            if todo.size == 0:
                break
            draws.put(todo, self.draw(rng, todo.size, _option_rows(options, todo, k)))
        else:
            raise InfeasibleEpisode(
                f"no feasible episode after {MAX_DRAW_ROUNDS} draws: at the start or goal pose some support "
                f"carries less than {self.distribution.min_support_share:.0%} of its share of the weight "
                f"(options={show(options, 200)}); change the options or the task distribution"
            )
        U_out[:] = draws.u_start
        UD_out[:] = 0.0
        return draws


def episode_options(episode_parameters: dict) -> dict[str, float]:
    """reset options (``OPTION_KEYS``) that rebuild the episode of ``episode_parameters`` (a single
    env's, or one crane's row of a batched env's): the load, c_L, c_T, the start and goal poses, and
    the yielding soil (where the parameters have one)."""
    p = episode_parameters
    u0, ug = np.asarray(p["u_start"], float), np.asarray(p["u_goal"], float)
    out = {"load_mass": float(p["load_mass"]), "bearing_rigidity": float(p["bearing_rigidity"]),
           "ground_stiffness": float(p["ground_stiffness"]), "start_angle": float(u0[0]),
           "goal_angle": float(ug[0]), "boom_angle": float(u0[1]), "boom_length": float(u0[2]),
           "rope_length": float(u0[3]), "goal_boom_angle": float(ug[1]), "goal_boom_length": float(ug[2]),
           "goal_rope_length": float(ug[3])}
    if float(p.get("yield_support", -1.0)) >= 0.0:
        out.update({k: float(p[k]) for k in YIELD_OPTIONS})
    return out


def _option_rows(options, rows, k):
    """The options of the episodes ``rows`` (per-episode arrays of length k are indexed)."""
    out = {}
    for key, v in (options or {}).items():
        a = np.asarray(v)
        out[key] = a[rows] if a.ndim == 1 and a.shape[0] == k else v
    return out


#: the environments' constructor arguments that make_setup takes, with their defaults
SETUP_ARGUMENTS = {
    "params": None, "actuator_limits": None, "time_cost": 1.0, "progress_weight": 1.0,
    "conditional_stability_cost": 10.0, "tip_over_cost": 200.0, "success_bonus": 50.0, "goal_tolerance": None,
    "time_limit": None, "task_distribution": None, "load_mass_range": None, "utilisation_range": None,
    "bearing_rigidity_range": None, "ground_stiffness_range": None, "slew_angle_range": None,
    "soil_yield": None, "load_sway": False, "swing_damping_ratio": 0.005,
}
#: the ``<field>_range`` arguments: argument -> TaskDistribution field
RANGE_ARGUMENTS = {"load_mass_range": "load_mass", "utilisation_range": "utilisation",
                   "bearing_rigidity_range": "bearing_rigidity", "ground_stiffness_range": "ground_stiffness",
                   "slew_angle_range": "slew_angle"}


def check_arguments(kwargs: Mapping[str, Any], allowed, what: str = "environment argument") -> None:
    """A one-line error for an argument not in ``allowed``, with the nearest allowed name."""
    unknown = [k for k in kwargs if k not in allowed]
    if unknown:
        name = unknown[0]
        near = difflib.get_close_matches(str(name), list(allowed), n=1)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise InputTypeError(f"unknown {what} {name!r}{hint} (allowed: {', '.join(allowed)})")


def make_setup(task: type[Task] | str = "slew", **kwargs: Any) -> CraneSetup:
    """The shared constructor arguments of the single and the batched environment (``SETUP_ARGUMENTS``;
    ``TruckCraneEnv``'s docstring), checked: an unknown argument is a one-line error naming the nearest
    allowed one; a quantity both fixed by ``params`` and given a range is refused (module doc)."""
    from .registry import task_named

    check_arguments(kwargs, SETUP_ARGUMENTS)
    a = {**SETUP_ARGUMENTS, **kwargs}
    task_type = task if isinstance(task, type) and issubclass(task, Task) else task_named(task)
    given = a["task_distribution"]
    if isinstance(given, Mapping):
        if "task" in given:
            raise ValueError(f"task_distribution has no field 'task': the task of this environment is "
                             f"{task_type.name!r} (make the id of another task instead)")
        dist = task_type.default_distribution().replace(**given)
        explicit = set(map(str, given))
    elif given is None:
        dist = task_type.default_distribution()
        explicit = set()
    elif isinstance(given, TaskDistribution):
        dist = given
        explicit = {f.name for f in fields(TaskDistribution)}
    else:
        raise InputTypeError(f"task_distribution must be a TaskDistribution, a dict of its fields or None, "
                             f"got {show(given)} ({type(given).__name__})")
    overrides = {field: _range_argument(arg, field, a[arg]) for arg, field in RANGE_ARGUMENTS.items()
                 if a[arg] is not None}
    explicit |= set(overrides)
    params = instance("params", a["params"], CraneParams, from_dict=False)
    defaults = CraneParams()
    for name, drawn_by in DRAWN_PARAMETERS.items():
        value = getattr(params, name)
        if value == getattr(defaults, name):
            continue
        clash = [f for f in drawn_by if f in explicit]
        if clash:
            arg = next((k for k, f in RANGE_ARGUMENTS.items() if f == clash[0]), "task_distribution")
            raise ValueError(f"params.{name} = {value:g} fixes the {name.replace('_', ' ')} of every episode, and "
                             f"{arg} gives a range for it ({clash[0]}): give one of the two")
        overrides[drawn_by[0]] = (value, value)
        if name == "load_mass":  # the clip of the utilisation's draw must not move a fixed load
            lim = dist.load_mass_limits
            overrides["load_mass_limits"] = (min(lim[0], value), max(lim[1], value))
    if overrides:
        dist = dist.replace(**overrides)
    weights = {k: number(k, a[k], *REWARD_WEIGHT_RANGE) for k in ("time_cost", "progress_weight",
                                                                  "conditional_stability_cost", "tip_over_cost",
                                                                  "success_bonus")}
    rewards = RewardWeights(time_cost=weights["time_cost"], progress=weights["progress_weight"],
                            conditional_stability_cost=weights["conditional_stability_cost"],
                            tip_over_cost=weights["tip_over_cost"], success_bonus=weights["success_bonus"])
    return CraneSetup(task=task_type, params=params, actuator_limits=a["actuator_limits"], rewards=rewards,
                      goal_tolerance=a["goal_tolerance"], time_limit=a["time_limit"], distribution=dist,
                      soil_yield=a["soil_yield"], load_sway=a["load_sway"],
                      swing_damping_ratio=a["swing_damping_ratio"])


def _range_argument(arg: str, field: str, value) -> tuple[float, float]:
    """A ``<field>_range`` argument checked as the distribution's field is (TaskDistribution)."""
    lo, hi, unit, lo_open = _distribution_range(field)
    return number_pair(arg, value, lo, hi, unit=unit, lo_open=lo_open)
