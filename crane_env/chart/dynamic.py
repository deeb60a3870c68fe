"""The dynamic rating: the largest load that a rest-to-rest slew at the actuator limits through a
sector carries with no support lifted, as a function of the bearing rigidity c_L.

Definitions (angles in rad, loads in kg; sectors and static loads of :mod:`crane_env.physics.rating`):

* **The slew of a sector** (:func:`sector_slew`) sweeps the whole sector, from rest at one boundary to
  rest at the other: *rear* from -alpha_rear to +alpha_rear (through theta1 = 0), *side* from
  alpha_rear to alpha_front (the right side; the left is its mirror image), *front* from alpha_front to
  2 pi - alpha_front (through pi), *360* a full turn from theta1 = 0 to 2 pi. The boom pose (theta2,
  eta1) and the rope length are held.
* **The manoeuvre**: ``max-rate``, the paper's profile shape at the actuator limits (0.25 rad/s, ramps
  at 0.10 rad/s^2: the plain slew of :mod:`crane_env.control.manoeuvre`'s family, the same plan as the
  ``max-rate`` baseline of ``agents.baselines``), or any policy with SB3's ``predict`` (``policy``: a
  callable that builds it from the environment), run in the compiled batched environment
  (:class:`crane_env.envs.vector.TruckCraneVectorEnv`, task ``slew``), followed by ``settle`` seconds
  with zero commands once the goal is reached (the residual oscillation after the stop).
* **Clean**: no support lifted at any RK4 substep of the manoeuvre and the settle window (stability
  class 0 of the paper's criterion in every control period), and the goal reached.
* **Dynamic rating** of (c_L, sector, pose): the largest clean load. It is searched below the static
  first-lift load of the sector at that c_L (heavier loads lift a support at rest, and the start and
  goal poses must carry the load at rest: the environment builds the static start state), by
  bracketing: each round runs ``points`` loads evenly inside every open bracket [clean, lifts] at once
  in one batch of cranes, until the bracket is narrower than ``tolerance`` kg. The result is the
  heaviest load found clean, so the rating lies in [result, result + tolerance). The search assumes
  that a heavier load lifts sooner (it counts the rounds in which a lighter load lifted while a
  heavier one did not: ``non_monotone``). When the static first-lift load itself (less 0.01 %) is
  clean, the rating is that static limit (``at_static``): the dynamics of this slew do not lower it.

The static first-lift, tipping and rated loads of the same sector and pose at each c_L are returned
beside it (:func:`crane_env.physics.rating.rate_poses`), so that the chart shows how much the
dynamics of a full-rate slew take off the static margin, and how that depends on the bearing.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from crane_env.physics.kinematics import radius as _radius
from crane_env.physics.params import CraneParams
from crane_env.physics.rating import SECTORS, rate_poses, rated_load, sector_bounds

#: [s] zero-command window after the goal is reached (as the evaluation's default settle window)
DEFAULT_SETTLE = 5.0
#: [kg] width of the final bracket
DEFAULT_TOLERANCE = 25.0
#: loads per open bracket and round
DEFAULT_POINTS = 3
#: [m] rope length of the dynamic runs (boom tip to load centre)
DEFAULT_ROPE_LENGTH = 3.0
#: the static ceiling: the sector's first-lift load times this (the start and goal must carry the load)
STATIC_CEILING = 1.0 - 1e-4
#: [s] time limit of one manoeuvre (a full turn at 0.25 rad/s takes about 28 s)
TIME_LIMIT = 80.0
#: most cranes of one batch (points x open brackets)
MAX_CRANES = 4096


def sector_slew(params: CraneParams, sector: str) -> tuple[float, float]:
    """(start, goal) slew angles [rad] of the rest-to-rest slew through ``sector`` (module doc)."""
    a_r, a_f = sector_bounds(params)
    slews = {"rear": (-a_r, a_r), "side": (a_r, a_f), "front": (a_f, 2.0 * math.pi - a_f),
             "360": (0.0, 2.0 * math.pi)}
    if sector not in slews:
        raise ValueError(f"sector = {sector!r}; allowed: {', '.join(SECTORS)}")
    return slews[sector]


@dataclass
class DynamicRating:
    """Dynamic and static ratings [kg], arrays (n_c_L, n_sectors, n_poses)."""

    params: CraneParams
    bearing_rigidity: np.ndarray  # (n_c_L,) N m/rad
    sectors: tuple[str, ...]
    theta2: np.ndarray  # (n_poses,) rad
    eta1: np.ndarray  # (n_poses,) m
    radius: np.ndarray  # (n_poses,) m
    ground_stiffness: float  # N/m
    rope_length: float  # m
    tolerance: float  # kg
    settle: float  # s
    policy: str
    dynamic: np.ndarray  # heaviest clean load found
    unclean: np.ndarray  # lightest load found to lift a support (nan: none did, the static ceiling was clean)
    at_static: np.ndarray  # bool: the static ceiling itself was clean
    first_lift: np.ndarray  # static, the sector at that c_L
    tipping: np.ndarray
    rated: np.ndarray
    slew_time: np.ndarray  # s, manoeuvre time of the heaviest clean load (to the goal, settle excluded)
    non_monotone: int = 0
    rounds: int = 0
    cranes_simulated: int = 0
    compute_time: float = 0.0  # s
    meta: dict = field(default_factory=dict)

    def rows(self) -> list[dict]:
        """One dict per (c_L, sector, pose) (the CSV rows)."""
        out = []
        for i, c_L in enumerate(self.bearing_rigidity):
            for j, sector in enumerate(self.sectors):
                for k in range(self.theta2.size):
                    out.append({
                        "bearing_rigidity_Nm_per_rad": float(c_L), "sector": sector,
                        "boom_angle_deg": math.degrees(self.theta2[k]), "boom_length_m": float(self.eta1[k]),
                        "radius_m": float(self.radius[k]), "dynamic_rating_kg": float(self.dynamic[i, j, k]),
                        "lifts_at_kg": float(self.unclean[i, j, k]), "at_static_limit": bool(self.at_static[i, j, k]),
                        "static_first_lift_kg": float(self.first_lift[i, j, k]),
                        "static_tipping_kg": float(self.tipping[i, j, k]), "rated_kg": float(self.rated[i, j, k]),
                        "dynamic_over_first_lift": float(self.dynamic[i, j, k] / self.first_lift[i, j, k])
                        if self.first_lift[i, j, k] > 0 else math.nan,
                        "slew_time_s": float(self.slew_time[i, j, k]),
                    })
        return out


class MaxRateSlew:
    """The ``max-rate`` slew (module doc) with SB3's ``predict`` on a batched environment whose cranes
    were reset together: the plain slew of the manoeuvre family
    (:class:`crane_env.control.manoeuvre.ManoeuvreLaw`: full slew rate, no luff-up) from each crane's
    start to its goal, commanded at the control period the observations' clock gives."""

    PLAIN_SLEW = (1.0, 0.0, 0.0, 0.0, 1.0, 1.0)

    def __init__(self, env):
        self.env = env
        self._law = self._poses = None

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        from crane_env.control.manoeuvre import ManoeuvreLaw
        from crane_env.envs.observation import decode_observation

        env = self.env
        drawn = env.episode_parameters
        poses = np.concatenate([drawn["u_start"][:, :2], drawn["u_goal"][:, :2]], axis=1)
        if self._law is None or not np.array_equal(poses, self._poses):  # the plans of these poses
            self._law = ManoeuvreLaw(env.config, env.setup.params, poses[:, :2], poses[:, 2:],
                                     np.tile(self.PLAIN_SLEW, (env.num_envs, 1)))
            self._poses = poses
        k = int(round(float(decode_observation(observation, env.config)["time"][0]) / env.config.dt))
        u, _ = env.operating_values
        return self._law.commands(k, u[:, 0], u[:, 1]).astype(np.float32), state


def _check_grid(name, values, lo, hi, unit) -> np.ndarray:
    v = np.atleast_1d(np.asarray(values, dtype=float))
    if v.ndim != 1 or v.size == 0:
        raise ValueError(f"{name} must be a non-empty sequence of numbers")
    if not np.all(np.isfinite(v)) or v.min() < lo or v.max() > hi:
        raise ValueError(f"{name} = {v.tolist()} [{unit}]: every value must lie in [{lo:g}, {hi:g}]")
    return v


@dataclass(frozen=True)
class RatingInputs:
    """Checked inputs of :func:`dynamic_rating` (:func:`check_inputs`)."""

    params: CraneParams
    bearing_rigidity: np.ndarray
    sectors: tuple[str, ...]
    theta2: np.ndarray
    eta1: np.ndarray
    ground_stiffness: float
    rope_length: float
    tolerance: float
    points: int
    settle: float
    policy: str | Callable


def check_inputs(params: CraneParams | None = None, bearing_rigidity: Sequence[float] = (0.5e7, 1e7, 2e7, 5e7),
                 sectors: Sequence[str] = SECTORS, theta2: Sequence[float] = (math.radians(40.0),),
                 eta1: Sequence[float] = (12.0,), ground_stiffness: float | None = None,
                 rope_length: float = DEFAULT_ROPE_LENGTH, tolerance: float = DEFAULT_TOLERANCE,
                 points: int = DEFAULT_POINTS, settle: float = DEFAULT_SETTLE,
                 policy: str | Callable = "max-rate") -> RatingInputs:
    """The arguments of :func:`dynamic_rating`, checked (a ValueError names the bad one and what is
    allowed) before any work."""
    params = CraneParams() if params is None else params
    if not isinstance(params, CraneParams):
        raise TypeError(f"params must be a CraneParams, got {type(params).__name__}")
    c_L = _check_grid("bearing_rigidity", bearing_rigidity, 1e5, 1e11, "N m/rad")
    c_T = params.ground_stiffness if ground_stiffness is None else float(ground_stiffness)
    _check_grid("ground_stiffness", c_T, 1e5, 1e10, "N/m")
    sectors = tuple(sectors)
    for s in sectors:
        sector_slew(params, s)
    if len(set(sectors)) != len(sectors) or not sectors:
        raise ValueError(f"sectors = {list(sectors)}: give each of {', '.join(SECTORS)} at most once")
    th2 = _check_grid("theta2", theta2, params.boom_angle_min, params.boom_angle_max, "rad")
    e1 = _check_grid("eta1", eta1, params.boom_base_length, params.boom_length_max, "m")
    if th2.shape != e1.shape:
        raise ValueError(f"theta2 and eta1 must have one value per pose, got {th2.size} and {e1.size}")
    _check_grid("rope_length", rope_length, params.rope_length_min, params.rope_length_max, "m")
    _check_grid("tolerance", tolerance, 1e-3, 1e5, "kg")
    _check_grid("settle", settle, 0.0, 60.0, "s")
    if isinstance(points, bool) or not isinstance(points, int | np.integer) or not 1 <= points <= 16:
        raise ValueError(f"points = {points!r}: must be an integer in [1, 16]")
    if not (policy == "max-rate" or callable(policy)):
        raise ValueError(f"policy = {policy!r}; allowed: 'max-rate' or a callable that builds a policy with SB3's "
                         "predict from the environment (e.g. agents.baselines.BASELINES['bring-in'])")
    n_cranes = c_L.size * len(sectors) * th2.size * int(points)
    if n_cranes > MAX_CRANES:
        raise ValueError(f"{c_L.size} c_L x {len(sectors)} sectors x {th2.size} poses x {points} points = "
                         f"{n_cranes} cranes per batch; at most {MAX_CRANES}")
    return RatingInputs(params, c_L, sectors, th2, e1, float(c_T), float(rope_length), float(tolerance),
                        int(points), float(settle), policy)


def dynamic_rating(params: CraneParams | None = None, bearing_rigidity: Sequence[float] = (0.5e7, 1e7, 2e7, 5e7),
                   sectors: Sequence[str] = SECTORS, theta2: Sequence[float] = (math.radians(40.0),),
                   eta1: Sequence[float] = (12.0,), ground_stiffness: float | None = None,
                   rope_length: float = DEFAULT_ROPE_LENGTH, tolerance: float = DEFAULT_TOLERANCE,
                   points: int = DEFAULT_POINTS, settle: float = DEFAULT_SETTLE,
                   policy: str | Callable = "max-rate",
                   progress: Callable[[int, int], None] | None = None) -> DynamicRating:
    """The dynamic rating (module doc) of every (c_L, sector, boom pose (theta2[k], eta1[k])).

    ``policy``: ``"max-rate"`` (module doc) or a callable building a policy with SB3's ``predict`` from
    the batched environment.
    ``progress(done, total)`` is called after every batch step (total: the steps of all rounds, an
    upper bound; the last call has done == total). The arguments are checked by :func:`check_inputs`.
    """
    from crane_env.envs.vector import TruckCraneVectorEnv

    x = check_inputs(params, bearing_rigidity, sectors, theta2, eta1, ground_stiffness, rope_length, tolerance,
                     points, settle, policy)
    params, c_L, sectors, th2, e1, c_T = x.params, x.bearing_rigidity, x.sectors, x.theta2, x.eta1, x.ground_stiffness
    rope_length, tolerance, points, settle = x.rope_length, x.tolerance, x.points, x.settle
    n_c, n_s, n_p = c_L.size, len(sectors), th2.size
    n_search = n_c * n_s * n_p
    n_cranes = n_search * points
    t0 = time.perf_counter()

    # static loads of each sector at each c_L (the search's ceiling, and the chart's comparison lines)
    first = np.zeros((n_c, n_s, n_p))
    tip = np.zeros((n_c, n_s, n_p))
    idx = [SECTORS.index(s) for s in sectors]
    for i, c in enumerate(c_L):
        f, t = rate_poses(params.replace(bearing_rigidity=float(c), ground_stiffness=c_T), th2, e1)
        first[i], tip[i] = f[idx], t[idx]
    ceiling = STATIC_CEILING * first

    # the searches: (c_L, sector, pose) flattened in C order
    starts = np.array([sector_slew(params, s)[0] for s in sectors])
    goals = np.array([sector_slew(params, s)[1] for s in sectors])
    grid = np.indices((n_c, n_s, n_p)).reshape(3, -1)
    s_cL, s_start, s_goal = c_L[grid[0]], starts[grid[1]], goals[grid[1]]
    s_th2, s_e1 = th2[grid[2]], e1[grid[2]]
    lo = np.zeros(n_search)  # heaviest clean load so far (0: assumed)
    hi = ceiling.ravel().copy()  # lightest load that lifted (or the untested ceiling)
    hi_tested = np.zeros(n_search, bool)
    clean_time = np.full(n_search, np.nan)
    at_static = np.zeros(n_search, bool)
    non_monotone = 0

    dist = {"bearing_rigidity": (float(c_L.min()), float(c_L.max())), "ground_stiffness": (c_T, c_T),
            "load_mass_limits": (0.0, float(max(ceiling.max(), 1.0))), "min_support_share": 0.0}
    env = TruckCraneVectorEnv(num_envs=n_cranes, task="slew", params=params, autoreset_mode="Disabled",
                              task_distribution=dist, time_limit=TIME_LIMIT)
    agent = MaxRateSlew(env) if policy == "max-rate" else policy(env)
    dt = env.config.dt
    max_steps = int(round(TIME_LIMIT / dt))
    settle_steps = int(round(settle / dt))
    # rounds: the first tests the ceiling; each further one shrinks a bracket (points + 1)-fold
    widest = float(ceiling.max())
    max_rounds = 1 + max(0, math.ceil(math.log(max(widest / tolerance, 1.0)) / math.log(points + 1)))
    total = max_rounds * max_steps
    done_steps = 0
    rounds = simulated = 0
    open_ = hi > tolerance  # a ceiling below the tolerance: rating 0 within the tolerance, nothing to run
    first_round = True
    while open_.any():
        rounds += 1
        rows = np.flatnonzero(open_)
        if first_round:
            # the ceiling and points - 1 loads evenly below it
            fr = np.linspace(1.0, 0.0, points, endpoint=False)
            loads = hi[rows, None] * fr[None, :]
        else:
            fr = np.arange(1, points + 1) / (points + 1)
            loads = lo[rows, None] + (hi[rows] - lo[rows])[:, None] * fr[None, :]
        search = np.repeat(rows, points)
        load = loads.ravel()
        k = load.size
        pad = n_cranes - k  # unused cranes repeat the first case (their results are ignored)
        sel = np.r_[search, np.full(pad, search[0], int)]
        opts = {"load_mass": np.r_[load, np.full(pad, load[0])], "bearing_rigidity": s_cL[sel],
                "ground_stiffness": np.full(n_cranes, c_T), "start_angle": s_start[sel],
                "goal_angle": s_goal[sel], "boom_angle": s_th2[sel], "boom_length": s_e1[sel],
                "rope_length": np.full(n_cranes, float(rope_length))}
        obs, _ = env.reset(seed=0, options=opts)
        worst = np.zeros(n_cranes, int)
        reached = np.full(n_cranes, -1)
        for step in range(max_steps):
            action, _ = agent.predict(obs, deterministic=True)
            action = np.asarray(action, np.float32)
            action[reached >= 0] = 0.0  # the settle window: zero commands once the goal is reached
            obs, _, term, _, info = env.step(action)
            live = (reached < 0) | (step < reached + settle_steps)
            worst = np.where(live, np.maximum(worst, info["stability_class"]), worst)
            newly = (reached < 0) & np.asarray(info["is_success"])
            reached[newly] = step + 1
            done_steps += 1
            if progress is not None:
                progress(min(done_steps, total), total)
            finished = (worst >= 2) | ((reached >= 0) & (step + 1 >= reached + settle_steps))
            if finished[:k].all():
                break
        simulated += k
        clean = (worst[:k] == 0) & (reached[:k] >= 0)
        for r_i, r in enumerate(rows):
            c = clean[r_i * points:(r_i + 1) * points]
            ld = load[r_i * points:(r_i + 1) * points]
            if c.any() and (~c).any() and ld[c].max() > ld[~c].min():
                non_monotone += 1
            if c.any():
                best = int(np.argmax(np.where(c, ld, -np.inf)))
                if ld[best] > lo[r]:
                    lo[r] = ld[best]
                    clean_time[r] = reached[r_i * points + best] * dt
            if (~c).any():
                hi[r] = min(hi[r], float(ld[~c].min()))
                hi_tested[r] = True
            if first_round and c[0]:
                at_static[r] = True
        first_round = False
        open_ = (hi - lo > tolerance) & ~at_static
    if progress is not None:
        progress(total, total)
    env.close()

    shape = (n_c, n_s, n_p)
    P = env.setup.P_base
    radius = np.array([_radius(np.array([0.0, a, b, 1.0, 0.0, 0.0]), P) for a, b in zip(th2, e1, strict=True)])
    return DynamicRating(
        params=params, bearing_rigidity=c_L, sectors=sectors, theta2=th2, eta1=e1, radius=radius,
        ground_stiffness=c_T, rope_length=float(rope_length), tolerance=float(tolerance), settle=float(settle),
        policy=policy if isinstance(policy, str) else getattr(policy, "__name__", repr(policy)),
        dynamic=lo.reshape(shape), unclean=np.where(hi_tested, hi, np.nan).reshape(shape),
        at_static=at_static.reshape(shape), first_lift=first, tipping=tip, rated=rated_load(tip, params),
        slew_time=clean_time.reshape(shape), non_monotone=non_monotone, rounds=rounds, cranes_simulated=simulated,
        compute_time=time.perf_counter() - t0)
