"""Non-learned controllers with Stable-Baselines3's ``predict`` call.

Each baseline is a fixed plan in time, decoded from the observation alone (no hidden state): the
observation carries the time since reset and the task as set (goal minus start pose), so the plan
and the progress along it are known at every step, and one evaluation loop runs these and SB3 models
alike. ``predict(obs, state=None, episode_start=None, deterministic=True) -> (action, state)`` takes
one observation (42,) or a batch (n, 42) (44 with a rated chart, four more with ``load_sway``); ``state``
is passed through.

Which drives move (the goal is a pose, the drives are the baseline's choice):

* slew: theta1 only; luff: theta2; telescope: eta1; hoist: eta2 (each at fixed other drives);
* pick and place: theta1, theta2 for the radius at the start boom length, eta2 for the height.

After the plan has stopped, a slow proportional correction removes any residue (round-off of the
float32 observation; a goal a plan cannot reach exactly) so that the episode ends within tolerance.

Baselines:

* :class:`PaperProfile` - the paper's fixed profile: smooth start, 0.0675 rad/s, smooth stop (2 s
  ramps, ``crane_env.physics.cases``); the other drives at the paper's rates of its other operations,
  capped at the actuator limits.
* :class:`LimitProfile` - the same shape at the actuator limits (rate limit, ramp as short as the
  acceleration limit allows).
* :class:`ShapedLimitProfile` - that profile convolved with a ZVD (or ZV) shaper tuned to the crane's
  dominant mode, from the linearised model (:func:`dominant_mode`).
* :class:`BringInProfile` - the limit profile for the slew while luffing up so that the load
  moment indicator reads at most ``target_utilisation`` through the slew, and back down to the goal
  radius at the end: what an operator does in the weak sector (slew task only).
* :class:`BrakingFeedback` - not a plan but a closed-loop law: each moving drive runs at the rate
  from which braking at a fraction of its acceleration limit stops at the goal. It is the
  demonstrator the default PPO config clones before fine-tuning (``agents/pretrain.py``).
* :func:`lower_bound_time` - the actuator-limited lower bound on the task time (time-optimal
  bang-coast-bang moves, stability ignored), a number to report against.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.linalg import eigh

from crane_env.control.planning import (
    CORRECTION_RATE,
    CORRECTION_TIME,
    UNSHAPED,
    Shaper,
    min_move_time,
    plan_rates,
    ramp_time,
    zv_shaper,
    zvd_shaper,
)
from crane_env.envs.observation import decode_observation
from crane_env.physics.cases import SLEW_RATE_PAPER, paper_profile
from crane_env.physics.model import CraneModel
from crane_env.physics.params import CraneParams


def _paper_rates() -> tuple[np.ndarray, np.ndarray]:
    """(rates, ramp times) of the paper's fixed profiles for theta1, theta2, eta1, eta2."""
    rates, ramps = [], []
    for case, name in (("slewing", "theta1"), ("boom_raising", "theta2"), ("telescoping", "eta1"),
                       ("load_lifting", "eta2")):
        ramp = getattr(paper_profile(case)[0], name)
        rates.append(ramp.max_rate)
        ramps.append(ramp.t_ramp)
    assert rates[0] == SLEW_RATE_PAPER
    return np.array(rates), np.array(ramps)


class _EnvView:
    """What a baseline needs to know of the environment: config, kinematics, capacity table."""

    def __init__(self, env):
        base = getattr(env, "unwrapped", env)
        setup = getattr(base, "setup", None)
        if setup is None:
            raise ValueError("baselines need a crane_env environment (TruckCraneEnv or TruckCraneVectorEnv)")
        self.setup = setup
        self.config = setup.config
        self.task = setup.task
        #: the task's type (crane_env.envs.tasks): its drives, whether it slews
        self.task_type = setup.task_type
        self.params: CraneParams = setup.params
        self.dt = self.config.dt
        self.vmax = self.config.limits.rates
        self.amax = self.config.limits.accels


class ProfilePolicy:
    """Base: a smooth rest-to-rest plan per moving drive (rates ``self.rates``, ramps ``self.ramps``)."""

    name = "profile"

    def __init__(self, env, rates=None, ramps=None):
        self.env = _EnvView(env)
        self.rates = np.minimum(np.asarray(rates if rates is not None else self.env.vmax, float),
                                self.env.vmax)
        given = np.asarray(ramps, float) if ramps is not None else np.zeros(4)
        self.ramps = np.array([ramp_time(self.rates[j], self.env.amax[j], given[j]) for j in range(4)])

    # --- SB3's predict ---------------------------------------------------------------------------
    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        batch = obs.reshape(-1, obs.shape[-1])
        d = decode_observation(batch, self.env.config)
        actions = np.zeros((batch.shape[0], 4), dtype=np.float32)
        for i in range(batch.shape[0]):
            actions[i] = self.act({k: v[i] for k, v in d.items()})
        return (actions[0] if single else actions), state

    # --- the plan ----------------------------------------------------------------------------------
    def shaper(self, obs) -> Shaper:
        return UNSHAPED

    def drive_moves(self, obs) -> tuple[np.ndarray, np.ndarray]:
        """(start, goal) operating values theta1, theta2, eta1, eta2 of the drives this task moves."""
        return drive_moves(self.env, obs)

    def act(self, obs) -> np.ndarray:
        start, goal = self.drive_moves(obs)
        k = int(round(obs["time"] / self.env.dt))
        shaper = self.shaper(obs)
        current = current_drives(obs)
        action = np.zeros(4)
        for j in self.env.task_type.drives:
            action[j] = self._drive_command(j, goal[j] - start[j], goal[j] - current[j], k, shaper)
        return action

    def _drive_command(self, j, distance, error, k, shaper) -> float:
        """Command of drive j at step k: its plan over ``distance``, then the correction of ``error``."""
        v = plan_or_correction(distance, error, self.rates[j], self.ramps[j], self.env.dt, k,
                               self.env.vmax[j], shaper)
        return float(self.env.config.limits.command_for(v / self.env.vmax[j]))


class BrakingFeedback:
    """Closed-loop braking-curve law, drive by drive, from the error ``e`` to the goal operating value
    (:func:`drive_moves`):

    * target rate ``sign(e) * min(vmax, sqrt(2 beta amax |e|), |e| / approach_time)``: the rate from
      which braking at ``beta`` times the acceleration limit stops at the goal (``beta`` < 1 leaves a
      margin for the rate lag of one control period), and near the goal a proportional approach (the
      square root alone has an infinite gain at the goal and chatters around it);
    * within ``stop_fraction`` of the goal tolerance: stick released (zero command), so that the
      drive comes to rest inside the tolerance;
    * the slew task also keeps the load radius and hook height at the goal: a radius error is
      corrected by luffing and a height error by hoisting, through the local kinematics
      (``dr = -eta1 sin(theta2) dtheta2``, ``dh = eta1 cos(theta2) dtheta2 - deta2``), so that after a
      disturbance of those drives the law still ends inside the goal tolerance;
    * the drives the task does not move are held.

    It ignores stability (the crane's state is not used): it is the demonstrator for behaviour
    cloning, a time-optimal-like law that a learned policy can then be trained to improve on.
    """

    name = "feedback"

    def __init__(self, env, beta: float = 0.8, approach_time: float = 0.5, stop_fraction: float = 0.4):
        for what, v, lo, hi in (("beta", beta, 0.0, 1.0), ("stop_fraction", stop_fraction, 0.0, 1.0)):
            if not (isinstance(v, (int, float)) and lo < v <= hi):
                raise ValueError(f"{what} = {v!r} must be in ({lo:g}, {hi:g}]")
        if not (isinstance(approach_time, (int, float)) and math.isfinite(approach_time) and approach_time > 0):
            raise ValueError(f"approach_time = {approach_time!r} s must be > 0")
        self.env = _EnvView(env)
        self.beta = float(beta)
        self.approach_time = float(approach_time)
        # the slew task: slew, and hold radius and height with luff and hoist (see above)
        self.drives = (0, 1, 3) if self.env.task_type.slews else self.env.task_type.drives
        tol = self.env.config.tolerance
        # goal tolerance per drive in its own unit (radius and height tolerances for the lengths,
        # through the boom length for the boom angle)
        base = self.env.params.boom_base_length
        self.stop_band = stop_fraction * np.array([tol.slew_angle, min(tol.radius, tol.hook_height) / base / 2.0,
                                                   tol.radius, tol.hook_height])

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        batch = obs.reshape(-1, obs.shape[-1])
        err = np.zeros((batch.shape[0], 4))
        if self.env.task_type.slews:
            # errors straight from the observation (vectorised: the demonstrator of behaviour cloning)
            d = decode_observation(batch, self.env.config)
            err[:, 0] = d["goal_error"][:, 0]
            th2 = d["theta2"]
            e1 = np.maximum(d["eta1"], 1.0)  # a boom is never shorter than 1 m
            e_r, e_h = d["goal_error"][:, 1], d["goal_error"][:, 2]
            err[:, 1] = -e_r / (e1 * np.maximum(np.sin(th2), 0.05))
            err[:, 3] = e1 * np.cos(th2) * err[:, 1] - e_h
        else:
            d = decode_observation(batch, self.env.config)
            for i in range(batch.shape[0]):
                row = {k: v[i] for k, v in d.items()}
                _, goal = drive_moves(self.env, row)
                err[i] = goal - current_drives(row)
        actions = np.zeros((batch.shape[0], 4), dtype=np.float32)
        limits = self.env.config.limits
        for j in self.drives:
            e = np.abs(err[:, j])
            v = np.minimum.reduce([np.full_like(e, self.env.vmax[j]), np.sqrt(2.0 * self.beta * self.env.amax[j] * e),
                                   e / self.approach_time])
            v = np.where(e <= self.stop_band[j], 0.0, np.sign(err[:, j]) * v)
            actions[:, j] = limits.command_for(v / self.env.vmax[j])
        return (actions[0] if single else actions), state


def plan_or_correction(distance, error, rate, ramp, dt, k, vmax, shaper=UNSHAPED) -> float:
    """Target rate at the end of step k: the plan's while it runs, then a slow proportional approach
    to the goal (time constant CORRECTION_TIME, at most CORRECTION_RATE of the rate limit). Before
    the plan starts (k < 0, a delayed plan) the drive is held."""
    if k < 0:
        return 0.0  # not v[k + 1]: a negative index would replay the end of the plan
    # the distance comes from float32 observations: round it so that one episode keeps one plan
    v = plan_rates(round(float(distance), 9), float(rate), float(ramp), float(dt), shaper)
    if k + 1 < v.size:
        return float(v[k + 1])
    return float(np.clip(error / CORRECTION_TIME, -CORRECTION_RATE * vmax, CORRECTION_RATE * vmax))


def current_drives(obs) -> np.ndarray:
    """Current theta1 (in the frame of :func:`drive_moves`), theta2, eta1, eta2 of an observation."""
    return np.array([obs["theta1"], obs["theta2"], obs["eta1"], obs["eta2"]], dtype=float)


def drive_moves(env: _EnvView, obs) -> tuple[np.ndarray, np.ndarray]:
    """(start, goal) theta1, theta2, eta1, eta2 under the baselines' choice of drives (module doc).

    The start pose is the goal pose minus the task; the goal slew angle is the current one plus its
    error. Drives a task does not move keep their current values.
    """
    setup = env.setup
    drives = env.task_type.drives
    th2, e1, e2 = float(obs["theta2"]), float(obs["eta1"]), float(obs["eta2"])
    th1_now = float(obs["theta1"])
    e_th, e_r, e_h = (float(v) for v in obs["goal_error"])
    d_th, d_r, d_h = (float(v) for v in obs["task"])
    r_goal = float(obs["radius"]) + e_r
    h_goal = float(obs["hook_height"]) + e_h
    r_start, h_start = r_goal - d_r, h_goal - d_h
    th1_goal = th1_now + e_th
    start = np.array([th1_goal - d_th, th2, e1, e2])
    goal = np.array([th1_goal, th2, e1, e2])
    lo, hi = env.config.position_limits
    if 1 in drives:
        start[1] = setup.boom_angle_for_radius(r_start, e1)
        goal[1] = setup.boom_angle_for_radius(r_goal, e1)
    if 2 in drives:
        start[2] = setup.boom_length_for_radius(r_start, th2)
        goal[2] = setup.boom_length_for_radius(r_goal, th2)
    if 3 in drives:
        for arr, h in ((start, h_start), (goal, h_goal)):
            u = np.array([0.0, arr[1], arr[2], 0.0])
            arr[3] = setup.hook_height(u) - h  # tip height minus hook height
    goal[1:] = np.clip(goal[1:], lo[1:], hi[1:])
    start[1:] = np.clip(start[1:], lo[1:], hi[1:])
    return start, goal


class PaperProfile(ProfilePolicy):
    """The paper's fixed profile (smooth start, 0.0675 rad/s, smooth stop), the user's baseline."""

    name = "paper"

    def __init__(self, env):
        rates, ramps = _paper_rates()
        super().__init__(env, rates, ramps)


class LimitProfile(ProfilePolicy):
    """The paper's profile shape at the actuator limits."""

    name = "max-rate"

    def __init__(self, env):
        super().__init__(env)


class ShapedLimitProfile(ProfilePolicy):
    """The limit profile through a ZVD (``shaper="zvd"``) or ZV shaper tuned to the dominant mode.

    The mode is that of the nominal crane (the environment's ``CraneParams``: the randomised bearing
    and ground are not observed) carrying the observed load at the start pose, from the model's
    linearisation (:func:`dominant_mode`): frequency and modal damping; with ``load_sway`` that of
    the seven-DOF crane, the load on its rope (the slew excites its swing most).
    """

    name = "shaped"

    def __init__(self, env, shaper: str = "zvd"):
        if shaper not in ("zv", "zvd"):
            raise ValueError(f"shaper = {shaper!r}; allowed: 'zv', 'zvd'")
        super().__init__(env)
        self.kind = shaper
        self.name = "shaped" if shaper == "zvd" else f"shaped-{shaper}"

    def shaper(self, obs) -> Shaper:
        start, _ = self.drive_moves(obs)
        u = (round(float(start[0]), 6), round(float(start[1]), 6), round(float(start[2]), 5),
             round(float(start[3]), 5))
        setup = self.env.setup
        load = "pendulum" if setup.load_sway else "hook"
        f, zeta = dominant_mode(self.env.params, round(float(obs["load_mass"]), 3), u, load,
                                setup.config.swing_damping_ratio)
        return zvd_shaper(f, zeta) if self.kind == "zvd" else zv_shaper(f, zeta)


class BringInProfile(ProfilePolicy):
    """Bring the load in (luff up) for the slew, as an operator does in the weak sector (slew task).

    The boom is raised until the capacity table's utilisation (load / 360 deg lift-off load of the
    nominal crane) is at most ``target_utilisation``; the slew, at the limit profile, starts so that
    it has covered only ``overlap`` (the strong rear sector) when the boom is up, and the boom is
    lowered back to the goal radius once the slew has stopped.
    """

    name = "bring-in"

    def __init__(self, env, target_utilisation: float = 0.65, overlap: float = math.radians(60.0)):
        super().__init__(env)
        if not self.env.task_type.slews:
            raise ValueError(f"BringInProfile is defined for the slewing tasks, not {self.env.task!r}")
        self.target = float(target_utilisation)
        self.overlap = float(overlap)

    def raised_angle(self, load, th2, e1) -> float:
        """Smallest boom angle >= th2 with load / lift-off load <= target (capped below the limit)."""
        cap = self.env.setup.capacity
        hi = self.env.params.boom_angle_max - math.radians(2.0)
        grid = np.linspace(th2, max(hi, th2), 200)
        ok = load <= self.target * cap(grid, np.full_like(grid, e1))
        return float(grid[np.argmax(ok)]) if ok.any() else hi

    def act(self, obs) -> np.ndarray:
        start, goal = self.drive_moves(obs)
        k = int(round(obs["time"] / self.env.dt))
        dt, vmax = self.env.dt, self.env.vmax
        slew = round(goal[0] - start[0], 9)
        r_goal = float(obs["radius"]) + float(obs["goal_error"][1])
        th2_0 = float(self.env.setup.boom_angle_for_radius(r_goal, obs["eta1"]))
        lift = round(self.raised_angle(float(obs["load_mass"]), th2_0, float(obs["eta1"])) - th2_0, 9)
        n_luff = plan_rates(lift, self.rates[1], self.ramps[1], dt).size - 1 if lift > 0 else 0
        v_slew = plan_rates(slew, self.rates[0], self.ramps[0], dt)
        covered = np.cumsum(0.5 * dt * np.abs(v_slew[1:] + v_slew[:-1]))
        k_slew = max(n_luff - int(np.searchsorted(covered, self.overlap)), 0)
        k_down = k_slew + v_slew.size - 1
        action = np.zeros(4)
        action[0] = self._drive_command(0, slew, float(obs["goal_error"][0]), k - k_slew, UNSHAPED)
        if lift <= 0.0:
            return action
        rate, ramp = self.rates[1], self.ramps[1]
        if k < k_down:
            v = plan_or_correction(lift, 0.0, rate, ramp, dt, k, vmax[1])
        else:
            v = plan_or_correction(-lift, th2_0 - float(obs["theta2"]), rate, ramp, dt, k - k_down, vmax[1])
        action[1] = float(self.env.config.limits.command_for(v / vmax[1]))
        return action


class LoadMomentIndicator(BrakingFeedback):
    """A rule-based load-moment-indicator controller, the kind manufacturers build (slew tasks).

    On top of :class:`BrakingFeedback` (the braking-curve slew, radius and height held) it reads the
    indicator's utilisation ``u`` (SlewSafe: the largest rated utilisation over the slew still to go,
    observation ``rated_utilisation_ahead``; other tasks: the 360 deg ``utilisation``) and

    * caps the slew rate at ``vmax * clip((u_stop - u) / (u_stop - u_target), min_slew, 1)``: full rate
      up to ``u_target``, slowing to ``min_slew`` of the limit at ``u_stop``;
    * luffs up (brings the load in) at the full luff rate while ``u > u_target``, holds the boom while
      ``u_target - band < u <= u_target``, and lets the feedback lower it back to the goal radius
      below that (once the lower-rated sector is behind, ``u`` falls) or within ``release`` [rad] of
      the goal slew angle (where only the goal's own sector is left, in which the load is legal).
    """

    name = "lmi"

    def __init__(self, env, u_target: float = 0.6, u_stop: float = 1.0, min_slew: float = 0.02,
                 band: float = 0.1, beta: float = 0.6, release: float = math.radians(25.0)):
        super().__init__(env, beta=beta)
        if not self.env.task_type.slews:
            raise ValueError(f"the lmi baseline is defined for the slewing tasks, not {self.env.task!r}")
        for what, v, lo, hi in (("u_target", u_target, 0.0, 10.0), ("min_slew", min_slew, 0.0, 1.0),
                                ("band", band, 0.0, 10.0)):
            if not (isinstance(v, (int, float)) and lo < v <= hi):
                raise ValueError(f"{what} = {v!r} must be in ({lo:g}, {hi:g}]")
        if not (isinstance(u_stop, (int, float)) and u_stop > u_target):
            raise ValueError(f"u_stop = {u_stop!r} must be > u_target = {u_target!r}")
        self.u_target, self.u_stop = float(u_target), float(u_stop)
        self.min_slew, self.band = float(min_slew), float(band)
        self.release = float(release)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        actions, state = super().predict(observation, state, episode_start, deterministic)
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        batch = obs.reshape(-1, obs.shape[-1])
        a = np.array(actions, dtype=np.float32).reshape(-1, 4)
        d = decode_observation(batch, self.env.config)
        u = d.get("rated_utilisation_ahead", d["utilisation"])
        limits = self.env.config.limits
        frac = np.clip((self.u_stop - u) / (self.u_stop - self.u_target), self.min_slew, 1.0)
        cap = limits.command_for(frac)
        a[:, 0] = np.clip(a[:, 0], -cap, cap)
        far = np.abs(d["goal_error"][:, 0]) > self.release
        up = far & (u > self.u_target)
        hold = far & ~up & (u > self.u_target - self.band)
        a[:, 1] = np.where(up, 1.0, np.where(hold, 0.0, a[:, 1]))
        return (a[0] if single else a), state


class KeepBoomIndicator(LoadMomentIndicator):
    """:class:`LoadMomentIndicator` set to run inside a safety filter (``lmi-keep``).

    Inside the filter a refused command is replaced by a recovery that raises the boom (the load comes
    in, the load moment falls). ``lmi`` then lowers the boom again once the utilisation ahead falls
    ``band`` below its target, which undoes the recovery: at the edge of a weak sector the two take
    turns until the filter holds the crane at rest. While it is farther than ``release`` from the goal's
    slew angle this law moves the boom only to luff up (``band`` = 10, beyond any utilisation: it holds
    the boom otherwise), so the load the filter or the law brought in stays in until only the goal's
    own sector is left; it luffs up above ``u_target`` = 0.7 (``lmi``: 0.6) and releases the boom
    0.6 rad (34 deg) before the goal (``lmi``: 25 deg). Its settings were chosen inside the soft
    filter with held back-ups on validation episodes (``docs/training.md``, "What was tried and not
    kept"). Alone, without a filter, it lifts supports as ``lmi`` does.
    """

    name = "lmi-keep"

    def __init__(self, env, u_target: float = 0.7, u_stop: float = 1.0, min_slew: float = 0.02,
                 band: float = 10.0, beta: float = 0.6, release: float = 0.6):
        super().__init__(env, u_target=u_target, u_stop=u_stop, min_slew=min_slew, band=band, beta=beta,
                         release=release)


class PassingIndicator(KeepBoomIndicator):
    """:class:`KeepBoomIndicator` that does not crawl towards a sector rated at its load (``lmi-pass``).

    ``lmi`` slows the slew to ``min_slew`` of its limit as the utilisation ahead reaches ``u_stop`` = 1:
    a load that is still at the rating of the weakest sector ahead with the boom fully up and the
    telescope in (the heaviest loads the chart allows where they are lifted and set down) then creeps
    towards that sector at 2 % of the slew rate, and the episode runs out of time before it gets there.
    The chart's rating is 85 % of the tipping load; inside a safety filter, which certifies the
    dynamics, this law slows only towards ``u_stop`` = 1.2 of it. Otherwise it is ``lmi-keep``. Its
    ``u_stop`` was chosen inside the self-testing filter on validation episodes (``docs/training.md``,
    "A filter that tests its sensors at rest"). Alone, without a filter, it lifts supports as ``lmi-keep``
    does.
    """

    name = "lmi-pass"

    def __init__(self, env, u_stop: float = 1.2, **kwargs):
        super().__init__(env, u_stop=u_stop, **kwargs)


@lru_cache(maxsize=1024)
def dominant_mode(params: CraneParams, load_mass: float, u4: tuple[float, float, float, float], load: str = "hook",
                  swing_damping_ratio: float = 0.005):
    """(frequency [Hz], damping ratio) of the mode the slew excites most, at rest in pose u4, of the
    crane with its ``load`` (``CraneModel``'s: ``"pendulum"``, the load swinging on its rope, with
    ``swing_damping_ratio``).

    Modes from the linearised model (``CraneModel.linearize``: M, C, K at the static state). The
    slew drive enters through the generalized force of a unit slew acceleration, b; a mode's share
    of the support response is |phi^T b| / omega^2 (mass-normalised phi) times its largest support
    displacement. The damping ratio is phi^T C phi / (2 omega).
    """
    model = CraneModel(params.replace(load_mass=load_mass), load=load, swing_damping_ratio=swing_damping_ratio)
    u = np.array([u4[0], u4[1], u4[2], u4[3], 0.0, 0.0])
    q = model.static_equilibrium(u)
    M, Cd, K = model.linearize(q, u)
    w2, phi = eigh(K, M)
    w = np.sqrt(np.clip(w2, 1e-12, None))
    zq, zu = np.zeros(model.n_q), np.zeros(6)
    acc = np.zeros(6)
    acc[0] = 1.0
    _, f1 = model.mass_matrix_and_forces(q, zq, u, zu, acc)
    _, f0 = model.mass_matrix_and_forces(q, zq, u, zu, zu)
    share = np.abs(phi.T @ (f1 - f0)) / w**2 * np.abs(phi[:4]).max(axis=0)
    i = int(np.argmax(share))
    zeta = float(phi[:, i] @ Cd @ phi[:, i] / (2.0 * w[i]))
    return float(w[i] / (2.0 * math.pi)), min(max(zeta, 0.0), 0.5)


def lower_bound_time(env, observation) -> float | np.ndarray:
    """Actuator-limited lower bound on the task time [s] of the episode an observation belongs to:
    the slowest of the drives' time-optimal rest-to-rest moves (baselines' choice of drives), with
    stability ignored. One observation or a batch."""
    view = _EnvView(env)
    obs = np.asarray(observation, dtype=np.float32)
    batch = obs.reshape(-1, obs.shape[-1])
    d = decode_observation(batch, view.config)
    out = np.zeros(batch.shape[0])
    for i in range(batch.shape[0]):
        start, goal = drive_moves(view, {k: v[i] for k, v in d.items()})
        out[i] = max(min_move_time(goal[j] - start[j], view.vmax[j], view.amax[j]) for j in range(4))
    return float(out[0]) if obs.ndim == 1 else out


class HoldStill:
    """Every drive held at rest (the zero command) for the whole episode: not a controller but the
    reference for what a disturbance does to a crane that does nothing (the soil yielding under a pad
    lifts supports of a crane at rest too). It never reaches a goal away from its start. Not one of
    :data:`BASELINES` (it finishes no task); ``--policy hold`` of evaluate.py and the tools."""

    name = "hold"

    def __init__(self, env):
        self.env = env

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float32)
        shape = (4,) if obs.ndim == 1 else (obs.reshape(-1, obs.shape[-1]).shape[0], 4)
        return np.zeros(shape, dtype=np.float32), state


class _Baselines(dict):
    """name -> constructor taking the env; a former name (:data:`FORMER_NAMES`) finds its baseline
    too, but iteration, ``keys()`` and reports give only the one name of each."""

    def __missing__(self, key):
        if key in FORMER_NAMES:
            return self[FORMER_NAMES[key]]
        raise KeyError(key)

    def __contains__(self, key) -> bool:
        return dict.__contains__(self, key) or key in FORMER_NAMES

    def canonical(self, key: str) -> str:
        """The one name of a baseline given by its name or a former name (KeyError otherwise)."""
        if dict.__contains__(self, key):
            return key
        return FORMER_NAMES[key]


#: the baselines by their one name: the class's ``name``, the ``--policy`` and ``--policies`` names
#: of evaluate.py and ``python -m agents.evaluate``, the keys of their reports, ``pretrain.expert``
BASELINES = _Baselines({
    PaperProfile.name: PaperProfile,
    LimitProfile.name: LimitProfile,
    ShapedLimitProfile.name: lambda env: ShapedLimitProfile(env, "zvd"),
    BringInProfile.name: BringInProfile,
    BrakingFeedback.name: BrakingFeedback,
    LoadMomentIndicator.name: LoadMomentIndicator,
    KeepBoomIndicator.name: KeepBoomIndicator,
    PassingIndicator.name: PassingIndicator,
})
#: names of earlier versions (keys of BASELINES then), still accepted on input
FORMER_NAMES = {"paper_profile": "paper", "limit_profile": "max-rate", "zvd_shaped_limit_profile": "shaped",
                "bring_in_profile": "bring-in", "braking_feedback": "feedback"}
