"""``TruckCraneEnv``: the truck crane of Mijailovic & Selmic as a Gymnasium environment."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from crane_env.physics.validation import InputTypeError

from .engine import CraneEngine, action_space, check_actions
from .info import INFO, single_info
from .observation import decode_observation, observation_space, observation_table
from .setup import SETUP_ARGUMENTS, check_arguments, make_setup

RENDER_FPS = 10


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

    Tasks (``task``: a registered task's name; one registered id each, :mod:`crane_env.envs.registry`;
    the task of an id cannot be changed):

    <tasks>

    The goal is a pose (slew angle, radius, hook height); which drives reach it is the policy's
    choice. The goal slew angle is absolute, not wrapped: a goal of +200 deg from the start means
    slewing by +200 deg. How the baselines, the learned policies and the optimal-control references do
    on each task is in ``docs/training.md``.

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
    [-1, 1] can drive past a limit. Out-of-range actions are clipped; NaN or inf, a wrong shape or a
    value that is not a number raise a one-line ``ValueError`` / ``TypeError``.

    ## Observation Space

    ``Box(42,)`` float32; the tasks with a rated chart (SlewSafe) ``Box(44,)``; four more with
    ``load_sway=True`` (the swing, last). Scaled to order one,
    declared once in :data:`crane_env.envs.observation.OBSERVATION_LAYOUT` (and ``LMI_LAYOUT``);
    :meth:`decode_observation` returns SI values under these names:

    <observation table>

    The coarse entries are clipped to +-100 and the fine ones to +-10 (the bounds of the space). The
    fine entries show what an operator watches near the goal (coarse entries resolve a 0.5 deg
    tolerance as 0.003, too little for a network to act on); the stopping error is the braking point a
    driver judges by eye.

    The radius is the horizontal distance of the boom tip from the slewing axis, the hook height
    that of the load centre above the support plane (rigid crane, as the load-moment indicator
    computes them). The lift-off load is the model's static load at which the first support lifts
    at the weakest slew angle, for the nominal crane (:mod:`crane_env.physics.capacity`); the rated
    load is the rated chart's (:mod:`crane_env.physics.rating`); the randomised ground and bearing are
    known to neither.

    ## Rewards

    ``reward = reward_time + reward_progress + reward_stability + reward_success`` with

    * ``reward_time = -time_cost * dt`` every step;
    * ``reward_progress = progress_weight * (Phi(s') - Phi(s))``, potential-based, with
      ``Phi = -(|slew error| / slew rate limit + |radius error| / telescope rate limit +
      |height error| / hoist rate limit)`` (seconds to go at those rates);
    * ``reward_stability = -conditional_stability_cost * dt`` while exactly one support is lifted
      (conditionally stable), ``-tip_over_cost`` once when two or more are (unstable);
    * ``reward_success = success_bonus`` once, when the goal is reached.

    Each term is in ``info`` under its name. The constraint of the safety-critical tasks is kept apart
    from the reward: ``info["cost"]`` (below).

    ## Starting State

    Drawn by :class:`crane_env.envs.config.TaskDistribution` (each task's defaults:
    ``Task.distribution``) from ``self.np_random``: load mass (default: a utilisation drawn in
    [0.7, 1.3] of the 360 deg lift-off load at the start boom pose, so the loads follow the crane
    data), bearing rigidity c_L (log-uniform 0.5e7-5e7 N m/rad, the paper's range), ground stiffness
    c_T (log-uniform 5-40 MN/m), start slew angle (-20..20 deg), slew angle to the goal (150-210 deg,
    either direction), boom angle (30-60 deg), boom length (first 60 % of its range), rope length
    (2-6 m). The crane starts at rest in its static equilibrium (the paper's initial condition). A
    draw is redrawn when at its start or goal pose some support would carry less than 15 % of a
    quarter of the total weight (an operator's margin). ``reset(options=...)`` fixes single
    quantities: ``load_mass``, ``utilisation``, ``bearing_rigidity``, ``ground_stiffness``,
    ``start_angle``, ``goal_angle``, ``boom_angle``, ``boom_length``, ``rope_length``,
    ``goal_boom_angle``, ``goal_boom_length``, ``goal_rope_length``. A ``params`` crane with a load,
    c_L or c_T of its own fixes that quantity for every episode (:mod:`crane_env.envs.setup`).

    ## Episode End

    * ``terminated`` on success (slew error <= 0.5 deg, radius and hook height errors <= 0.1 m,
      every drive's rate <= 1 % of its limit) or when the crane becomes unstable (two or more supports
      lifted within a control period, ``info["stability"] == "unstable"``). A diverged integration
      (the crane has tipped far beyond the model's range) counts as unstable, ``info["diverged"]``;
      the observation stays finite.
    * ``truncated`` at the task's time limit (``Task.time_limit``: 80 s for the slews, 100 s
      pick-and-place, 60 s single operations; the ``time_limit`` argument changes it).

    ``info`` (declared once, :data:`crane_env.envs.info.INFO`):

    <info table>

    The class of a period is the largest number of supports lifted (ground deflection <= 0) at the
    same RK4 substep end within it. ``reset`` adds what it drew (:attr:`episode_parameters`).

    ## Arguments

    ```python
    gymnasium.make("TruckCrane/Slew-v0", params=None, actuator_limits=None, time_cost=1.0,
                   progress_weight=1.0, conditional_stability_cost=10.0, tip_over_cost=200.0,
                   success_bonus=50.0, goal_tolerance=None, time_limit=None, task_distribution=None,
                   load_mass_range=None, utilisation_range=None, bearing_rigidity_range=None,
                   ground_stiffness_range=None, slew_angle_range=None, soil_yield=None,
                   load_sway=False, swing_damping_ratio=0.005, render_mode=None,
                   observation_noise=0.0, safety_filter=None)
    ```

    ``params``: crane data (``CraneParams``, default AD-16-like); ``actuator_limits``,
    ``goal_tolerance``, ``task_distribution`` (a ``TaskDistribution`` or a dict of its fields): see
    :mod:`crane_env.envs.config`; the ``*_range`` arguments replace single fields of the
    distribution; an unknown argument is a one-line error naming the nearest allowed one.
    ``render_mode``: ``"rgb_array"`` (720 x 1280 x 3 uint8 frames: top view of the support base with
    the tipping lines and the centre of pressure, side view of the boom plane, gauges of support
    forces, ground deflections, xi4 and the LMI; :mod:`crane_env.envs.render`) or ``"human"`` (the
    same picture in a matplotlib window paced to ``render_fps``; needs a display, else refuses in one
    line at the first ``reset``: on a headless machine run Gymnasium's checker as
    ``check_env(env.unwrapped, skip_render_check=True)``, docs/environments.md "Checking on a headless machine").
    ``observation_noise`` (default 0): sensor noise, the standard deviation of Gaussian noise added to
    every returned observation (in observation units, i.e. of the scaled entries: 0.02 on ``xi0`` is
    0.1 mm), one number for all entries, one per entry, or a dict of entry names of the table above to
    a std (e.g. ``{"xi": 0.1, "support_force_share": 0.1}``: noisy stability sensors, everything else
    exact). It is added after the compiled step, from a generator jumped off ``self.np_random``
    (:class:`~crane_env.envs.engine.ObservationNoise`): the crane itself (draws, state, rewards,
    ``info``, episode ends for the same actions) is the same with and without it, and with 0 nothing
    is drawn; noisy entries are clipped to the observation space.
    ``soil_yield`` (default None: off): the soil under one outrigger yields during the episode, the
    way a pad sinks on weak ground: its ground stiffness falls linearly from c_T to a drawn fraction
    of it over a drawn time from a drawn moment (``True`` for the defaults: in every episode, one of
    the four supports, to 0.2-0.5 of c_T over 0.5-3 s from 1-12 s after the start; or a
    :class:`~crane_env.envs.config.SoilYield` or a dict of its fields: ``probability``, ``fraction``,
    ``onset``, ``duration``). The draws come from ``self.np_random`` after every other draw, so
    the episode is the same crane with and without it; ``reset`` reports them (``yield_support``,
    -1 for none, ``yield_onset``, ``yield_duration``, ``yield_fraction``) and ``reset(options=...)``
    fixes them. Nothing observes the yield but its effects (the deflection and the support forces).
    ``load_sway`` (default False: the paper's five DOF, the load plumb below the boom tip): the load
    swings on its rope, the seven-DOF crane of :mod:`crane_env.physics.sway` (docs/model.md section
    14), with the swing's viscous damping ratio ``swing_damping_ratio`` (0-0.2); the observation gains
    the swing angles and their rates last (the table above), the load hangs still and plumb at every
    start, and one step integrates the seven-DOF equations (generated from the model's declaration:
    several times the five-DOF step's cost; the batched environment then steps crane by crane, not in
    blocks). The safety filter then certifies on the seven-DOF crane (its terminal set bounds the
    swing's modes with the crane's).
    ``safety_filter`` (``gymnasium.make`` only, default None): puts the model-predictive safety filter
    around the environment (:mod:`crane_env.envs.safety_filter`; ``True`` or ``"deployable"``: what a
    crane's controller knows, ``"privileged"``: the true crane, or a dict of the filter's arguments);
    each step's ``info`` then says whether it intervened.

    ## Performance

    One ``env.step`` is one 0.1 s control period of one crane: the compiled step of a batch of one
    (:class:`~crane_env.envs.engine.CraneEngine`) and a little Python (the action's check, the
    observation's copy, the info dict). ``make bench`` measures it beside ``Pendulum-v1``
    (``benchmarks/README.md``); many cranes are faster per crane in
    :class:`~crane_env.envs.vector.TruckCraneVectorEnv`.

    ## Version History

    * SlewSafe-v0: initial version (observation 44 entries: the 42 of every task and the two of the
      load-moment indicator).
    * ``load_sway`` added to every id, off by default (the observation is unchanged without it).
    * v0: initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": RENDER_FPS}

    def __init__(self, task: str = "slew", render_mode: str | None = None, observation_noise=0.0, **kwargs: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}; allowed: {self.metadata['render_modes']}")
        check_arguments(kwargs, {**SETUP_ARGUMENTS, "render_mode": None, "observation_noise": 0.0})
        self.setup = make_setup(task, **kwargs)
        #: the environment core: this crane as a batch of one (its state rows, kernels, observation)
        self.engine = CraneEngine(self.setup, 1, observation_noise)
        self.task = self.setup.task
        self.render_mode = render_mode
        self.config = self.setup.config
        self.action_space = action_space()
        self.observation_space = observation_space(self.setup.task_type.observes_chart, self.setup.load_sway)
        self._reset_done = False
        self._viewer = None
        self._renderer = None  # built at the first render() (render_mode None: never)

    # --- Gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = self.setup.check_options(options, 1)
        if "reset_mask" in options:
            raise InputTypeError("reset_mask is a reset option of the batched environment only")
        self.engine.reset_rows(self.np_random, np.zeros(1, np.int64), options)
        self._reset_done = True
        info = single_info(*self.engine.returns()[:3])
        info.update(self.episode_parameters)
        if self.render_mode == "human":
            self.render()
        return self.engine.observations(self.np_random)[0], info

    def step(self, action):
        if not self._reset_done:
            raise RuntimeError("call reset() before step()")
        info = self.engine.step_one(check_actions(action))
        if self.render_mode == "human":
            self.render()
        engine = self.engine
        obs = engine.OBS[0].copy() if engine.noise.std is None else engine.observations(self.np_random)[0]
        return obs, info.pop("reward"), info.pop("terminated"), info.pop("truncated"), info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        state = self.engine.row(0)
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
        """What reset() drew: load mass [kg], c_L [N m/rad], c_T [N/m], start and goal operating values, the
        yielding soil (``yield_support``: the support, -1 for none; ``yield_onset`` [s],
        ``yield_duration`` [s], ``yield_fraction``: ``config.SoilYield``)."""
        if not self._reset_done:
            raise RuntimeError("call reset() first")
        return {k: (v[0].copy() if v.ndim == 2 else float(v[0])) for k, v in self.engine.drawn.items()}

    @property
    def state(self) -> np.ndarray:
        """Physics state (d0..d3, xi4 and rates) of the current episode."""
        return self.engine.X[0].copy()

    @property
    def operating_values(self) -> tuple[np.ndarray, np.ndarray]:
        """(u, u') theta1, theta2, eta1, eta2, eta3, eta4 and their rates."""
        return self.engine.U[0].copy(), self.engine.UD[0].copy()

    @property
    def substeps_per_period(self) -> int:
        """RK4 substeps per control period of the current episode's crane (the automatic substep)."""
        from .core import EP_NSUB

        return int(self.engine.EP[0, EP_NSUB])

    @property
    def parameter_vector(self) -> np.ndarray:
        """The compiled model's parameter vector of the current episode's crane."""
        return self.engine.P[0].copy()


def _info_table() -> str:
    rows = ["| key | shape | what |", "|-----|-------|------|"]
    for e in INFO:
        rows.append(f"| ``{e.name}`` | {'(4,)' if e.length != 1 else 'scalar'} | {e.description} |")
    return "\n".join(rows)


def _task_list() -> str:
    from .registry import BUILTIN_TASKS

    items = []
    for t in BUILTIN_TASKS:
        text = " ".join((t.__doc__ or t.summary).split("\n\n")[0].split())
        items.append(f"* ``{t.name!r}`` (``{t.env_id}``): {text}")
    return "\n".join(items)


if TruckCraneEnv.__doc__:  # None under python -OO
    TruckCraneEnv.__doc__ = (TruckCraneEnv.__doc__
                             .replace("<observation table>", observation_table().replace("\n", "\n    "))
                             .replace("<info table>", _info_table().replace("\n", "\n    "))
                             .replace("<tasks>", _task_list().replace("\n", "\n    ")))
