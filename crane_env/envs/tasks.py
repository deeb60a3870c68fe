"""Drawing episodes: randomised crane, start and goal poses, static start state.

:class:`CraneSetup` holds what one environment (single or batched) needs that does not change per
episode: the base crane (``CraneModel``), its capacity table, the compiled config vector and the task
distribution. ``draw`` takes every random number from the generator it is given (the environment's
``np_random``), ``build`` turns draws into parameter vectors and static start states with a compiled,
parallel kernel (about 0.1 ms per crane: no Python model build, no scipy root), rejecting draws
whose start or goal pose does not have all four supports in contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from crane_env.physics import equations as eq
from crane_env.physics import kinematics
from crane_env.physics.capacity import capacity_table
from crane_env.physics.kinematics import hook_height, radius
from crane_env.physics.model import CraneModel
from crane_env.physics.parameters import REFERENCE_U, vary_parameters
from crane_env.physics.params import CraneParams
from crane_env.physics.rating import rated_chart
from crane_env.physics.statics import static_state
from crane_env.physics.substeps import substep_table, substeps_for
from crane_env.physics.validation import float_array, instance, mapping, show

from . import core as C
from .config import (
    ANGLE_RANGE,
    CONTROL_PERIOD,
    TASKS,
    TIME_LIMITS,
    ActuatorLimits,
    EnvConfig,
    GoalTolerance,
    RewardWeights,
    TaskDistribution,
    _distribution_range,
)
from .safety import rated_on_the_way

#: tasks whose observation includes the rated chart's utilisation (the load-moment indicator)
CHART_TASKS = ("slew_safe",)
#: reset(options=...) keys that fix one drawn quantity (scalars; the batched env also takes arrays)
OPTION_KEYS = (
    "load_mass", "utilisation", "bearing_rigidity", "ground_stiffness",
    "start_angle", "goal_angle", "boom_angle", "boom_length", "rope_length",
    "goal_boom_angle", "goal_boom_length", "goal_rope_length",
)
MAX_DRAW_ROUNDS = 200
#: batches of fewer cranes than this are reset and stepped by the serial kernels (same results bit
#: for bit): a few cranes gain little from a thread pool and pay for waking it. Measured on 2 cores
#: (sleeping idle threads, OMP_WAIT_POLICY=PASSIVE, see crane_env/__init__.py), ms per step serial /
#: parallel: 4 cranes 0.32 / 0.26 idle, 0.37 / 0.51 with another process busy; 16 cranes 1.13 / 0.93
#: idle, 1.51 / 1.45 busy (issue 9).
PARALLEL_MIN_CRANES = 16
#: batches of at least this many cranes step in blocks of cranes of one substep count, integrated
#: together (structure of arrays, vectorised: crane_env.physics.batch, core.step_many_blocks; same
#: results bit for bit); smaller ones crane by crane (benchmarks/README.md, issue 12)
BLOCK_MIN_CRANES = 64


@dataclass
class TaskDraws:
    """One row per crane: load [kg], c_L [N m/rad], c_T [N/m], start and goal operating values."""

    load: np.ndarray
    c_L: np.ndarray
    c_T: np.ndarray
    u_start: np.ndarray  # (k, 6)
    u_goal: np.ndarray  # (k, 6)

    def take(self, idx) -> TaskDraws:
        return TaskDraws(self.load[idx], self.c_L[idx], self.c_T[idx], self.u_start[idx], self.u_goal[idx])

    def put(self, idx, other: TaskDraws) -> None:
        self.load[idx] = other.load
        self.c_L[idx] = other.c_L
        self.c_T[idx] = other.c_T
        self.u_start[idx] = other.u_start
        self.u_goal[idx] = other.u_goal


@njit(cache=True)
def _build_one(i, P_base, c_sup, zeta_s, zeta_L, mass_without_load, gravity, ref_u, loads, cLs, cTs,
               n_sub, U0, UG, min_share, P_out, X_out, EP_out, ok):
    """Row i of :func:`build_cranes`."""
    P = P_out[i]
    vary_parameters(P_base, P, loads[i], cLs[i], cTs[i], c_sup, zeta_s, zeta_L,
                    mass_without_load, ref_u)
    q = np.zeros(5)
    xi = np.zeros(4)
    F = np.zeros(4)
    zero = np.zeros(5)
    least = min_share * 0.25 * (mass_without_load + loads[i]) * gravity
    good = static_state(P, UG[i], q)
    if good:
        eq.support_forces(q, zero, P, F)
        good = F.min() >= least
    if good:
        good = static_state(P, U0[i], q)
    if good:
        eq.support_forces(q, zero, P, F)
        good = F.min() >= least
    ok[i] = good
    if not good:
        return
    eq.ground_deflection(q, P, xi)
    x = X_out[i]
    for j in range(5):
        x[j] = q[j]
        x[5 + j] = 0.0
    ep = EP_out[i]
    for j in range(C.EP_SIZE):
        ep[j] = 0.0
    u0 = U0[i]
    ug = UG[i]
    ep[C.EP_GOAL_TH] = ug[0]
    ep[C.EP_GOAL_R] = radius(ug, P)
    ep[C.EP_GOAL_H] = hook_height(ug, P)
    ep[C.EP_TASK_TH] = ug[0] - u0[0]
    ep[C.EP_TASK_R] = ep[C.EP_GOAL_R] - radius(u0, P)
    ep[C.EP_TASK_H] = ep[C.EP_GOAL_H] - hook_height(u0, P)
    ep[C.EP_LOAD] = loads[i]
    ep[C.EP_WEIGHT] = (mass_without_load + loads[i]) * gravity
    for j in range(4):
        ep[C.EP_MINXI + j] = xi[j]
    ep[C.EP_MAXTILT] = abs(q[4])
    ep[C.EP_NSUB] = n_sub[i]


@njit(cache=True, parallel=True)
def build_cranes(P_base, c_sup, zeta_s, zeta_L, mass_without_load, gravity, ref_u, loads, cLs, cTs,
                 n_sub, U0, UG, min_share, P_out, X_out, EP_out, ok):
    """Parameter vector, static start state and episode record of every drawn crane (in parallel).

    ``ok[i]`` is False when the start or the goal pose has no static equilibrium in which every
    support carries at least ``min_share`` of its share (a quarter) of the total weight.
    """
    for i in prange(loads.shape[0]):
        # prange's index is unsigned: cast it so that both builders share one compiled _build_one
        _build_one(np.int64(i), P_base, c_sup, zeta_s, zeta_L, mass_without_load, gravity, ref_u, loads, cLs, cTs,
                   n_sub, U0, UG, min_share, P_out, X_out, EP_out, ok)


@njit(cache=True)
def build_cranes_serial(P_base, c_sup, zeta_s, zeta_L, mass_without_load, gravity, ref_u, loads, cLs, cTs,
                        n_sub, U0, UG, min_share, P_out, X_out, EP_out, ok):
    """:func:`build_cranes` in one thread (a few cranes: no thread pool to wake; same results)."""
    for i in range(loads.shape[0]):
        _build_one(i, P_base, c_sup, zeta_s, zeta_L, mass_without_load, gravity, ref_u, loads, cLs, cTs,
                   n_sub, U0, UG, min_share, P_out, X_out, EP_out, ok)


class CraneSetup:
    """Per-environment constants and the episode generator (shared by the single and batched env)."""

    def __init__(self, task: str = "slew", params: CraneParams | None = None,
                 actuator_limits: ActuatorLimits | None = None, rewards: RewardWeights | None = None,
                 goal_tolerance: GoalTolerance | None = None, time_limit: float | None = None,
                 distribution: TaskDistribution | None = None):
        if not isinstance(task, str) or task not in TASKS:
            raise ValueError(f"task = {task!r}; allowed: {', '.join(TASKS)}")
        params = instance("params", params, CraneParams, from_dict=False)
        distribution = (TaskDistribution.for_task(task) if distribution is None
                        else instance("task_distribution", distribution, TaskDistribution, from_dict=False))
        if distribution.task != task:
            distribution = distribution.replace(task=task)
        time_limit = TIME_LIMITS[task] if time_limit is None else time_limit
        self.task = task
        self.params = params
        self.distribution = distribution
        self.model = CraneModel(params)
        self.config = EnvConfig(
            params=params,
            limits=instance("actuator_limits", actuator_limits, ActuatorLimits),
            rewards=instance("rewards", rewards, RewardWeights),
            tolerance=instance("goal_tolerance", goal_tolerance, GoalTolerance),
            dt=CONTROL_PERIOD,
            time_limit=time_limit,
        )
        self.cfg = self.config.vector()
        self.capacity = capacity_table(params)
        self.cap = self.capacity.array
        #: the rated load chart (load-moment indicator) of the tasks that observe it, else None
        self.chart = rated_chart(params) if task in CHART_TASKS else None
        self.P_base = self.model.P
        loads = distribution.load_mass if distribution.load_mass is not None else distribution.load_mass_limits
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
        if self.task == "pick_and_place":
            th1 = rng.uniform(-math.pi, math.pi, size=k)
        elif self.task == "slew_safe":
            # over the right (theta1 > 0) or the left side of the truck
            th1 = np.where(rng.random(k) < 0.5, -1.0, 1.0) * uni(d.start_angle)
        else:
            th1 = uni(d.start_angle)
        th1 = opt("start_angle", th1)
        u0 = np.zeros((k, 6))
        u0[:, 0], u0[:, 1], u0[:, 2], u0[:, 3] = th1, th2, e1, e2
        ug = u0.copy()
        slew = uni(d.slew_angle)
        luff = uni(d.luff_change)
        tele = uni(d.telescope_change)
        hoist = uni(d.hoist_change)
        if self.task in ("slew", "pick_and_place"):
            ug[:, 0] = th1 + sign * slew
        if self.task == "slew_safe":
            # the goal over the other side (its angle from the rear drawn as the start's), reached
            # through the rear (sign -1 from the right side) or the front
            side = np.sign(th1)
            mirrored = -side * uni(d.start_angle)
            ug[:, 0] = np.where(sign * side < 0.0, mirrored, mirrored + side * 2.0 * math.pi)
        if self.task in ("luff", "pick_and_place"):
            ug[:, 1] = _signed_change(th2, signs[:, 0] * luff, lo[1], hi[1])
        if self.task == "telescope":
            ug[:, 2] = _signed_change(e1, signs[:, 1] * tele, lo[2], hi[2])
        if self.task in ("hoist", "pick_and_place"):
            ug[:, 3] = _signed_change(e2, signs[:, 2] * hoist, lo[3], hi[3])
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
        legal = np.inf
        if self.chart is not None:
            # a utilisation of the lowest-rated sector on the way (at the start boom pose), and legal
            # by the rated chart where the load is lifted and set down
            rated = rated_on_the_way(self.chart, u0[:, 0], ug[:, 0], u0[:, 1], u0[:, 2])
            legal = np.minimum(self.chart(u0[:, 0], u0[:, 1], u0[:, 2]), self.chart(ug[:, 0], ug[:, 1], ug[:, 2]))
        else:
            rated = np.minimum(self.capacity(u0[:, 1], u0[:, 2]), self.capacity(ug[:, 1], ug[:, 2]))
        load = np.minimum(rho * rated, legal) if load_uniform is None else load_uniform
        load = np.minimum(np.maximum(load, d.load_mass_limits[0]), d.load_mass_limits[1])
        load = opt("load_mass", load)
        return TaskDraws(load, c_L, c_T, u0, ug)

    def build(self, draws: TaskDraws, P_out, X_out, EP_out) -> np.ndarray:
        """Fill parameter rows, start states and episode records; returns the accepted mask."""
        p = self.params
        ok = np.zeros(draws.load.shape[0], dtype=np.bool_)
        n_sub = self.substeps(draws.c_T, draws.c_L, draws.load)
        kernel = build_cranes if draws.load.shape[0] >= PARALLEL_MIN_CRANES else build_cranes_serial
        kernel(self.P_base, p.outrigger_stiffness, p.support_damping_ratio, p.bearing_damping_ratio,
               p.total_mass - p.load_mass, p.gravity, REFERENCE_U, draws.load, draws.c_L, draws.c_T,
               n_sub, np.ascontiguousarray(draws.u_start), np.ascontiguousarray(draws.u_goal),
               self.distribution.min_support_share, P_out, X_out, EP_out, ok)
        return ok

    def new_episodes(self, rng, k, options, P_out, X_out, EP_out, U_out, UD_out) -> TaskDraws:
        """Draw and build k episodes into the given rows, redrawing rejected ones."""
        draws = self.draw(rng, k, options)
        todo = np.arange(k)
        for _ in range(MAX_DRAW_ROUNDS):
            sub = draws.take(todo)
            Pt = np.empty((todo.size, P_out.shape[1]))
            Xt = np.empty((todo.size, 10))
            Et = np.empty((todo.size, C.EP_SIZE))
            ok = self.build(sub, Pt, Xt, Et)
            acc = todo[ok]
            P_out[acc], X_out[acc], EP_out[acc] = Pt[ok], Xt[ok], Et[ok]
            todo = todo[~ok]
            if todo.size == 0:
                break
            draws.put(todo, self.draw(rng, todo.size, _option_rows(options, todo, k)))
        else:
            raise ValueError(
                f"no feasible episode after {MAX_DRAW_ROUNDS} draws: at the start or goal pose some support "
                f"carries less than {self.distribution.min_support_share:.0%} of its share of the weight "
                f"(options={show(options, 200)}); change the options or the task distribution"
            )
        U_out[:] = draws.u_start
        UD_out[:] = 0.0
        return draws


def episode_options(episode_parameters: dict) -> dict[str, float]:
    """reset options (``OPTION_KEYS``) that rebuild the episode of ``episode_parameters`` (a single
    env's, or one crane's row of a batched env's): the load, c_L, c_T and the start and goal poses."""
    p = episode_parameters
    u0, ug = np.asarray(p["u_start"], float), np.asarray(p["u_goal"], float)
    return {"load_mass": float(p["load_mass"]), "bearing_rigidity": float(p["bearing_rigidity"]),
            "ground_stiffness": float(p["ground_stiffness"]), "start_angle": float(u0[0]),
            "goal_angle": float(ug[0]), "boom_angle": float(u0[1]), "boom_length": float(u0[2]),
            "rope_length": float(u0[3]), "goal_boom_angle": float(ug[1]), "goal_boom_length": float(ug[2]),
            "goal_rope_length": float(ug[3])}


def _option_rows(options, rows, k):
    """The options of the episodes ``rows`` (per-episode arrays of length k are indexed)."""
    out = {}
    for key, v in (options or {}).items():
        a = np.asarray(v)
        out[key] = a[rows] if a.ndim == 1 and a.shape[0] == k else v
    return out


def _signed_change(value, change, lo, hi):
    """value + change, flipping the sign of the change where it would leave [lo, hi], then clipped."""
    out = value + change
    bad = (out < lo) | (out > hi)
    out[bad] = value[bad] - change[bad]
    return np.clip(out, lo, hi)
