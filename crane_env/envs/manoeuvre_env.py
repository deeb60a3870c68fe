"""``TruckCrane/SlewSafeManoeuvre-v0``: SlewSafe with one manoeuvre per episode.

The step-level SlewSafe task (``TruckCrane/SlewSafe-v0``, 10 commands a second) asks a policy for a
long sequence of rates whose effect on stability shows only seconds later. This environment asks for
the decision a crane operator takes before slewing: *how* to slew (how fast, how far to bring the
load in, when to start and finish luffing), as one member of the six-number manoeuvre family of
:mod:`crane_env.control.manoeuvre`, chosen from what the crane shows at rest before the slew (the
SlewSafe observation: ground deflections xi0..xi3 and bearing tilt xi4 under the load, support
forces, pose, goal, the load-moment indicator). The environment then flies the whole manoeuvre in the
compiled SlewSafe model (:func:`crane_env.control.flight.fly`) and returns its outcome. A policy trained
here is evaluated on the step-level task by ``agents.manoeuvre.ManoeuvrePolicy`` (``evaluate.py --env
TruckCrane/SlewSafe-v0 --policy RUN``), which replays its manoeuvre step by step: same crane, same
physics, same success and cost.

:class:`ManoeuvreVectorEnv` is the environment: a wrapper over the compiled SlewSafe batch
(:class:`~crane_env.envs.vector.TruckCraneVectorEnv`, autoreset disabled) in which every crane's
manoeuvre is flown together; :class:`ManoeuvreEnv` is its single-environment form (a batch of one).
Both draw their episodes as ``TruckCrane/SlewSafe-v0`` does.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from crane_env.control.flight import fly
from crane_env.control.manoeuvre import PARAM_NAMES
from crane_env.physics.validation import number

from .engine import _checked_actions
from .registry import task_named
from .vector import TruckCraneVectorEnv

N_ACTIONS = len(PARAM_NAMES)
#: actions within this distance of -1 or 1 give the family's bound (z = 0 or 1). A tanh-squashed
#: policy (SAC's) reaches +-1 only in the limit, and the fastest manoeuvre is often at a bound (the
#: slew at the rate limit, no luff-up where the load is light).
ACTION_SATURATION = 0.1


def action_space() -> spaces.Box:
    """[-1, 1]^6: the manoeuvre numbers in the order of ``PARAM_NAMES`` (:func:`manoeuvre_of`)."""
    return spaces.Box(-1.0, 1.0, shape=(N_ACTIONS,), dtype=np.float32)


def manoeuvre_of(action, n: int | None = None) -> np.ndarray:
    """(n, 6) manoeuvre numbers z = clip(1/2 + a / (2 (1 - ACTION_SATURATION)), 0, 1) of actions a in
    [-1, 1] (a = 0 is the middle of the family, |a| >= 0.9 a bound); the same one-line errors as the
    step-level action check for actions of the wrong type or shape, or not finite."""
    shape = (N_ACTIONS,) if n is None else (n, N_ACTIONS)
    if type(action) is np.ndarray and action.dtype.kind == "f" and action.shape == shape and np.isfinite(action).all():
        a = action.astype(np.float64)
    else:
        a = _checked_actions(action, shape, True, f"the manoeuvre numbers {', '.join(PARAM_NAMES)} in [-1, 1]")
    return np.atleast_2d(np.clip(0.5 + a / (2.0 * (1.0 - ACTION_SATURATION)), 0.0, 1.0))


@dataclass(frozen=True)
class ManoeuvreRewards:
    """The reward of one manoeuvre (:class:`ManoeuvreVectorEnv`'s docstring), every weight an
    environment argument."""

    time_weight: float = 0.1  # per second of the manoeuvre (the time limit when it fails)
    lift_penalty: float = 1.0  # once, when any support lifted
    lifted_time_weight: float = 1.0  # per second with a support lifted
    tip_penalty: float = 5.0  # two supports lifted (the crane tipped)
    failure_penalty: float = 2.0  # the goal not reached in the time limit without tipping
    margin_weight: float = 1.0  # times the shortfall of the smallest support force below the margin
    support_margin: float = 0.1  # the margin: a share of the mean support force W / 4

    def __post_init__(self):
        for f in fields(self):
            if f.name == "support_margin":
                v = number("support_margin", self.support_margin, 1e-6, 1.0)
            else:
                v = number(f.name, getattr(self, f.name), 0.0, 1e6)
            object.__setattr__(self, f.name, v)


def manoeuvre_reward(outcome: dict[str, np.ndarray], w: ManoeuvreRewards, time_limit: float):
    """(reward (n,), terms {name: (n,)}) of flown manoeuvres (:func:`crane_env.control.flight.fly`)."""
    success, worst = outcome["success"], outcome["worst"]
    tipped = worst >= 2
    terms = {
        "reward_time": -w.time_weight * np.where(success, outcome["time"], time_limit),
        "reward_lift": -w.lift_penalty * (worst >= 1) - w.lifted_time_weight * outcome["lifted_time"],
        "reward_tip": -w.tip_penalty * tipped,
        "reward_failure": -w.failure_penalty * (~success & ~tipped),
        "reward_margin": -w.margin_weight * np.clip(1.0 - outcome["min_support_share"] / w.support_margin, 0.0, 1.0),
    }
    return sum(terms.values()), terms


def outcome_info(outcome, terms, z) -> dict[str, np.ndarray]:
    """The info of flown manoeuvres, one array per entry (the docstring of :class:`ManoeuvreVectorEnv`)."""
    worst = outcome["worst"]
    success = outcome["success"]
    return {"is_success": success & (worst == 0), "reached_goal": success.copy(), "time": outcome["time"],
            "worst_stability_class": worst, "tipped": worst >= 2, "cost": outcome["lifted_periods"],
            "lifted_time": outcome["lifted_time"], "manoeuvre": z.copy(),
            "min_support_share": outcome["min_support_share"], **terms}


def _split_arguments(kwargs: dict[str, Any]) -> tuple[ManoeuvreRewards, dict[str, Any]]:
    """The reward weights of ``kwargs`` and the rest (the step-level environment's arguments)."""
    names = {f.name for f in fields(ManoeuvreRewards)}
    return ManoeuvreRewards(**{k: kwargs[k] for k in kwargs if k in names}), {k: v for k, v in kwargs.items()
                                                                              if k not in names}


class ManoeuvreVectorEnv(VectorEnv):
    """SlewSafe with one manoeuvre per episode (module doc), ``num_envs`` cranes flown together.

    ## Description
    The crane, load and task of ``TruckCrane/SlewSafe-v0`` (a load the rated chart allows at the start
    and the goal, slewed from over one side of the truck to over the other through a sector rated
    lower). The policy sees the crane at rest and chooses a manoeuvre of the six-number family of
    :mod:`crane_env.control.manoeuvre`; the environment flies it to the end in the SlewSafe model.

    ## Action Space
    ``Box(-1, 1, (6,), float32)`` per crane: the manoeuvre numbers ``z = clip(1/2 + a / 1.8, 0, 1)``
    (``a = +-0.9`` and beyond are the family's bounds, which a tanh-squashed policy reaches), in the order
    slew_rate, lift, slew_delay, lower_lead, luff_rate, luff_accel. ``a = 0`` is the middle of the
    family (slew at 55 % of the rate limit, luff half-way up at 60 % of the luff rate limit with ramps
    at 65 % of its acceleration limit). Actions are checked as the step-level environment checks its
    own (type, shape, finite).

    ## Observation Space
    The SlewSafe observation (44 entries: ``TruckCrane/SlewSafe-v0``'s table) of the crane at rest
    before the manoeuvre.

    ## Rewards
    One reward per episode, the sum of ``info``'s terms (weights: :class:`ManoeuvreRewards`)::

        reward_time    = -time_weight * T                 T: time of success [s] (the time limit if none)
        reward_lift    = -lift_penalty * [a support lifted] - lifted_time_weight * lifted time [s]
        reward_tip     = -tip_penalty * [two supports lifted]
        reward_failure = -failure_penalty * [goal not reached, not tipped]
        reward_margin  = -margin_weight * clip(1 - F_min / (support_margin W / 4), 0, 1)
                         F_min: the smallest support force over the manoeuvre [N], W: the weight [N]

    With the defaults a lift costs at least as much as 20 s of slewing (the lift and the full margin
    term), a tip-over 50 s more.

    ## Starting State
    ``TruckCrane/SlewSafe-v0``'s: ``reset(seed=s)`` draws the same cranes, loads and tasks as
    ``gymnasium.make_vec("TruckCrane/SlewSafe-v0", num_envs).reset(seed=s)``, with the same ``options``.

    ## Episode End
    Every episode is one step (``terminated=True``). ``autoreset_mode`` ``SAME_STEP`` (the default):
    each step returns the observations of the next episodes, the ended ones' in ``info["final_obs"]``
    and their info in ``info["final_info"]``; ``DISABLED``: each step returns the observations at the
    manoeuvres' ends, and ``reset`` starts the next episodes.

    ## Info
    Per crane: ``is_success`` (goal reached with no support ever lifted: the clean success),
    ``reached_goal``, ``time`` [s], ``worst_stability_class`` (0, 1, 2), ``tipped``, ``cost`` (control
    periods with a support lifted: the sum of SlewSafe-v0's per-step Safety-Gymnasium cost over the
    manoeuvre), ``lifted_time`` (the same in seconds), ``min_support_share`` (F_min / (W / 4)),
    ``manoeuvre`` (the six numbers), the reward terms.

    ## Arguments
    The reward weights of :class:`ManoeuvreRewards` (``time_weight``, ``lift_penalty``,
    ``lifted_time_weight``, ``tip_penalty``, ``failure_penalty``, ``margin_weight``, ``support_margin``),
    ``observation_noise`` and every argument of ``TruckCrane/SlewSafe-v0`` (``time_limit`` bounds a
    manoeuvre too: a shorter one makes slow manoeuvres fail and training faster).

    ## Version History
    * v0: initial version (six manoeuvre numbers; actions within 0.1 of -1 or 1 give the family's
      bounds, ``ACTION_SATURATION``).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}
    #: the Stable-Baselines3 adapter copies every info entry per crane (a step is a whole manoeuvre)
    sb3_info_keys = None

    def __init__(self, num_envs: int = 1, task: str = "slew_safe", render_mode: str | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP, **kwargs: Any):
        if render_mode is not None:
            raise ValueError(f"render_mode = {render_mode!r}; allowed: None (render the step-level "
                             "TruckCrane/SlewSafe-v0 to watch a manoeuvre)")
        task_type = task_named(task)
        if task_type.manoeuvre_env_id is None:
            raise ValueError(f"the task {task_type.name!r} has no manoeuvre-level environment")
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.SAME_STEP, AutoresetMode.DISABLED):
            raise ValueError(f"autoreset_mode = {mode.value!r}; allowed: SameStep, Disabled (every episode is "
                             "one manoeuvre)")
        self.weights, step_kwargs = _split_arguments(kwargs)
        #: the step-level batch the manoeuvres are flown on
        self.vec = TruckCraneVectorEnv(num_envs=num_envs, task=task_type.name, autoreset_mode="Disabled",
                                       **step_kwargs)
        self.num_envs = self.vec.num_envs
        self.task = task_type.name
        self.setup = self.vec.setup
        self.config = self.vec.config
        self.autoreset_mode = mode
        self.metadata = dict(self.metadata, autoreset_mode=mode)
        self.render_mode = None
        self.single_action_space = action_space()
        self.single_observation_space = self.vec.single_observation_space
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = self.vec.observation_space
        self._ready = False
        self._mask = np.ones(self.num_envs, bool)
        self._mask.flags.writeable = False

    @property
    def np_random(self) -> np.random.Generator:
        """The step-level batch's generator (one generator draws every episode)."""
        return self.vec.np_random

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.vec.reset(seed=seed, options=options)
        self._ready = True
        return obs, {k: v for k, v in info.items() if not k.startswith("_")}

    def step(self, actions):
        return self.step_manoeuvres(manoeuvre_of(actions, self.num_envs))

    def step_manoeuvres(self, z: np.ndarray):
        """:meth:`step` with the manoeuvre numbers z (n, 6) in [0, 1] instead of actions."""
        if not self._ready:
            raise RuntimeError("call reset() before step() (every episode is one manoeuvre)")
        outcome = fly(self.vec, z)
        reward, terms = manoeuvre_reward(outcome, self.weights, self.config.time_limit)
        info = outcome_info(outcome, terms, z)
        done = np.ones(self.num_envs, bool)
        if self.autoreset_mode is AutoresetMode.DISABLED:
            self._ready = False
            return outcome["obs"], reward, done, ~done, info
        final_obs = np.empty(self.num_envs, dtype=object)
        for i in range(self.num_envs):
            final_obs[i] = outcome["obs"][i]
        obs, _ = self.vec.reset()
        info = {"final_obs": final_obs, "_final_obs": self._mask, "final_info": info, "_final_info": self._mask}
        return obs, reward, done, ~done, info

    @property
    def episode_parameters(self) -> dict[str, np.ndarray]:
        """What reset drew (``TruckCrane/SlewSafe-v0``'s ``episode_parameters``, one row per crane)."""
        return self.vec.episode_parameters

    def close_extras(self, **kwargs):
        self.vec.close()


class ManoeuvreEnv(gym.Env):
    """:class:`ManoeuvreVectorEnv` as a single environment (a batch of one; its docstring): one step is
    one manoeuvre; ``step`` returns the observation at the manoeuvre's end, ``reset`` draws the next
    crane (as ``gymnasium.make("TruckCrane/SlewSafe-v0").reset`` does, with the same ``options``) and
    adds what it drew to its info."""

    metadata = {"render_modes": []}

    def __init__(self, task: str = "slew_safe", render_mode: str | None = None, **kwargs: Any):
        self.vec = ManoeuvreVectorEnv(num_envs=1, task=task, render_mode=render_mode, autoreset_mode="Disabled",
                                      **kwargs)
        self.weights = self.vec.weights
        self.render_mode = None
        self.action_space = action_space()
        self.observation_space = self.vec.single_observation_space

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, info = self.vec.reset(seed=seed, options=options)
        self._np_random = self.vec.np_random  # one generator: the step-level environment's
        return obs[0], {**{k: v[0] for k, v in info.items()}, **self.episode_parameters}

    def step(self, action):
        obs, reward, _, _, info = self.vec.step_manoeuvres(manoeuvre_of(action))
        return obs[0], float(reward[0]), True, False, {k: _scalar(v[0]) for k, v in info.items()}

    @property
    def episode_parameters(self) -> dict[str, Any]:
        """What reset() drew (``TruckCrane/SlewSafe-v0``'s ``episode_parameters``)."""
        d = self.vec.episode_parameters
        return {k: (float(v[0]) if v.ndim == 1 else v[0]) for k, v in d.items()}

    @property
    def setup(self):
        return self.vec.setup

    @property
    def config(self):
        return self.vec.config


def _scalar(v):
    return v.item() if isinstance(v, np.generic) else v
