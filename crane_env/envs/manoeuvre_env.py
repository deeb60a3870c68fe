"""``TruckCrane/SlewSafeManoeuvre-v0``: SlewSafe with one manoeuvre per episode.

The step-level SlewSafe task (``TruckCrane/SlewSafe-v0``, 10 commands a second) asks a policy for a
long sequence of rates whose effect on stability shows only seconds later. This environment asks for
the decision a crane operator takes before slewing: *how* to slew (how fast, how far to bring the
load in, when to start and finish luffing), as one member of the six-number manoeuvre family of
:mod:`crane_env.control.manoeuvre`, chosen from what the crane shows at rest before the slew (the
SlewSafe observation: ground deflections xi0..xi3 and bearing tilt xi4 under the load, support
forces, pose, goal, the load-moment indicator). The environment then flies the whole manoeuvre in the
compiled SlewSafe model and returns its outcome. A policy trained here is evaluated on the step-level
task by :class:`ManoeuvrePolicy` (``evaluate.py --env TruckCrane/SlewSafe-v0 --policy RUN``), which
replays its manoeuvre step by step: same crane, same physics, same success and cost.

:class:`ManoeuvreEnv` is the Gymnasium environment (one crane);
:class:`crane_env.envs.sb3.ManoeuvreVecEnv` is Stable-Baselines3's ``VecEnv`` over the compiled batch
(every crane's manoeuvre flown together), which ``train.py`` uses. Both draw their episodes as
``TruckCrane/SlewSafe-v0`` does and score them with the same arithmetic (:func:`fly`,
:func:`manoeuvre_reward`); the optimal-control reference (``agents.oracle``) flies its candidate
manoeuvres with :func:`fly` too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from crane_env.control.manoeuvre import PARAM_NAMES, ManoeuvreLaw, ManoeuvreReplay

from . import core as C
from .config import number
from .registration import MANOEUVRE_IDS
from .vector import TruckCraneVectorEnv

__all__ = ["MANOEUVRE_IDS", "ManoeuvreEnv", "ManoeuvrePolicy", "RewardWeights", "fly", "manoeuvre_reward"]
#: the step-level task
TASK = "slew_safe"
N_ACTIONS = len(PARAM_NAMES)
#: actions within this distance of -1 or 1 give the family's bound (z = 0 or 1). A tanh-squashed
#: policy (SAC's) reaches +-1 only in the limit, and the fastest manoeuvre is often at a bound (the
#: slew at the rate limit, no luff-up where the load is light): with z = (a + 1) / 2 a trained SAC
#: chose a small luff-up and slew_rate 0.94-0.98 where the oracle chose no luff-up and 1.
ACTION_SATURATION = 0.1


def action_space() -> spaces.Box:
    """[-1, 1]^6: the manoeuvre numbers in the order of ``PARAM_NAMES`` (:func:`manoeuvre_of`)."""
    return spaces.Box(-1.0, 1.0, shape=(N_ACTIONS,), dtype=np.float32)


def manoeuvre_of(action, n: int | None = None) -> np.ndarray:
    """(n, 6) manoeuvre numbers z = clip(1/2 + a / (2 (1 - ACTION_SATURATION)), 0, 1) of actions a in
    [-1, 1] (a = 0 is the middle of the family, |a| >= 0.9 a bound); a one-line error for actions of
    the wrong shape or not finite."""
    a = np.asarray(action, dtype=float)
    want = (N_ACTIONS,) if n is None else (n, N_ACTIONS)
    if a.shape != want:
        raise ValueError(f"action must have shape {want} (the manoeuvre numbers {', '.join(PARAM_NAMES)} "
                         f"in [-1, 1]), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("action must be finite (the manoeuvre numbers in [-1, 1]), got NaN or inf")
    return np.atleast_2d(np.clip(0.5 + a / (2.0 * (1.0 - ACTION_SATURATION)), 0.0, 1.0))


@dataclass(frozen=True)
class RewardWeights:
    """The reward of one manoeuvre (class docstring of :class:`ManoeuvreEnv`)."""

    time_weight: float = 0.1  # per second of the manoeuvre (the time limit when it fails)
    lift_penalty: float = 1.0  # once, when any support lifted
    lifted_time_weight: float = 1.0  # per second with a support lifted
    tip_penalty: float = 5.0  # two supports lifted (the crane tipped)
    failure_penalty: float = 2.0  # the goal not reached in the time limit without tipping
    margin_weight: float = 1.0  # times the shortfall of the smallest support force below the margin
    support_margin: float = 0.1  # the margin: a share of the mean support force W / 4

    def __post_init__(self):
        for name in ("time_weight", "lift_penalty", "lifted_time_weight", "tip_penalty", "failure_penalty",
                     "margin_weight"):
            number(name, getattr(self, name), 0.0, 1e6)
        number("support_margin", self.support_margin, 1e-6, 1.0)


def batch_of_the_task(num_envs: int, kwargs: dict[str, Any]) -> TruckCraneVectorEnv:
    """The compiled SlewSafe batch (autoreset disabled) a manoeuvre-level environment flies on; a
    ``task`` argument other than SlewSafe's is refused."""
    if kwargs.pop("task", TASK) != TASK:
        raise ValueError(f"the manoeuvre environment's task is {TASK!r} only")
    return TruckCraneVectorEnv(num_envs=num_envs, task=TASK, autoreset_mode="Disabled", **kwargs)


def fly(vec: TruckCraneVectorEnv, z: np.ndarray, cutoff=None) -> dict[str, np.ndarray]:
    """Fly manoeuvre z[i] (n, 6) on crane i of ``vec`` (autoreset disabled, just reset) until every
    crane is done, or past its ``cutoff`` (n,) [s] (a crane past it counts as unfinished: time NaN).
    Per crane: success, time [s] (of the end), worst stability class, lifted periods (control periods
    with a support lifted) and lifted time [s], the smallest support force over the manoeuvre as a
    share of W / 4, and the observation at its end."""
    n = vec.num_envs
    drawn = vec.episode_parameters
    law = ManoeuvreLaw(vec.config, vec.setup.params, drawn["u_start"][:, :2], drawn["u_goal"][:, :2], z)
    cutoff = np.full(n, np.inf) if cutoff is None else np.asarray(cutoff, float)
    done = np.zeros(n, bool)
    out = {"success": np.zeros(n, bool), "time": np.full(n, np.nan), "worst": np.zeros(n, np.int64),
           "lifted_periods": np.zeros(n), "min_support_share": np.full(n, np.inf)}
    quarter_weight = vec._EP[:, C.EP_WEIGHT] / 4.0
    dt = vec.config.dt
    for k in range(vec.config.max_steps):
        u, _ = vec.operating_values
        info = vec.advance(law.commands(k, u[:, 0], u[:, 1]))
        live = ~done
        out["worst"][live] = np.maximum(out["worst"][live], info["stability_class"][live])
        out["lifted_periods"][live] += info["cost"][live]
        share = info["support_forces"].min(axis=1) / quarter_weight
        out["min_support_share"] = np.where(live, np.minimum(out["min_support_share"], share),
                                            out["min_support_share"])
        end = live & (info["terminated"] | info["truncated"])
        out["success"][end] = info["is_success"][end]
        out["time"][end] = info["time"][end]
        done |= end
        if np.all(done | ((k + 1) * dt > cutoff)):
            break
    out["lifted_time"] = out["lifted_periods"] * dt
    out["obs"] = vec.observations()  # a finished crane keeps its last state (advance)
    return out


def manoeuvre_reward(outcome: dict[str, np.ndarray], w: RewardWeights, time_limit: float):
    """(reward (n,), terms {name: (n,)}) of flown manoeuvres (:func:`fly`)."""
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


def outcome_info(outcome, terms, z, i: int) -> dict[str, Any]:
    """The info dict of crane i (:class:`ManoeuvreEnv` docstring)."""
    worst = int(outcome["worst"][i])
    success = bool(outcome["success"][i])
    return {"is_success": success and worst == 0, "reached_goal": success, "time": float(outcome["time"][i]),
            "worst_stability_class": worst, "tipped": worst >= 2, "cost": float(outcome["lifted_periods"][i]),
            "lifted_time": float(outcome["lifted_time"][i]), "manoeuvre": z[i].copy(),
            "min_support_share": float(outcome["min_support_share"][i]),
            **{k: float(v[i]) for k, v in terms.items()}}


class ManoeuvreEnv(gym.Env):
    """SlewSafe with one manoeuvre per episode (module doc).

    ## Description
    The crane, load and task of ``TruckCrane/SlewSafe-v0`` (a load the rated chart allows at the start
    and the goal, slewed from over one side of the truck to over the other through a sector rated
    lower). The policy sees the crane at rest and chooses a manoeuvre of the six-number family of
    :mod:`crane_env.control.manoeuvre`; the environment flies it to the end in the SlewSafe model.

    ## Action Space
    ``Box(-1, 1, (6,), float32)``: the manoeuvre numbers ``z = clip(1/2 + a / 1.8, 0, 1)``
    (``a = +-0.9`` and beyond are the family's bounds, which a tanh-squashed policy reaches), in the order
    slew_rate, lift, slew_delay, lower_lead, luff_rate, luff_accel. ``a = 0`` is the middle of the
    family (slew at 55 % of the rate limit, luff half-way up at 60 % of the luff rate limit with ramps
    at 65 % of its acceleration limit).

    ## Observation Space
    The SlewSafe observation (44 entries: ``TruckCrane/SlewSafe-v0``'s table) of the crane at rest
    before the manoeuvre; the final observation of ``step`` is the crane's at the manoeuvre's end.

    ## Rewards
    One reward per episode, the sum of ``info``'s terms::

        reward_time    = -time_weight * T                 T: time of success [s] (the time limit if none)
        reward_lift    = -lift_penalty * [a support lifted] - lifted_time_weight * lifted time [s]
        reward_tip     = -tip_penalty * [two supports lifted]
        reward_failure = -failure_penalty * [goal not reached, not tipped]
        reward_margin  = -margin_weight * clip(1 - F_min / (support_margin W / 4), 0, 1)
                         F_min: the smallest support force over the manoeuvre [N], W: the weight [N]

    With the defaults a lift costs at least as much as 20 s of slewing (the lift and the full margin
    term), a tip-over 50 s more.

    ## Starting State
    ``TruckCrane/SlewSafe-v0``'s: ``reset(seed=s)`` draws the same crane, load and task as
    ``gymnasium.make("TruckCrane/SlewSafe-v0").reset(seed=s)``, with the same ``options``.

    ## Episode End
    Every episode is one step (``terminated=True``).

    ## Info
    ``is_success`` (goal reached with no support ever lifted: the clean success), ``reached_goal``,
    ``time`` [s], ``worst_stability_class`` (0, 1, 2), ``tipped``, ``cost`` (control periods with a
    support lifted: the sum of SlewSafe-v0's per-step Safety-Gymnasium cost over the manoeuvre),
    ``lifted_time`` (the same in seconds), ``min_support_share`` (F_min / (W / 4)), ``manoeuvre`` (the
    six numbers), the reward terms; at reset the SlewSafe reset info.

    ## Arguments
    The reward weights of :class:`RewardWeights` (``time_weight``, ``lift_penalty``,
    ``lifted_time_weight``, ``tip_penalty``, ``failure_penalty``, ``margin_weight``, ``support_margin``),
    ``observation_noise`` and every
    argument of ``TruckCrane/SlewSafe-v0`` (``time_limit`` bounds a manoeuvre too: a shorter one makes
    slow manoeuvres fail and training faster).

    ## Version History
    * v0: initial version. Before the first release the manoeuvre family grew from five numbers to
      six (``luff_accel``, the luff ramps' acceleration), so the action space from 5 to 6 entries,
      and actions within 0.1 of -1 or 1 came to give the family's bounds (``ACTION_SATURATION``;
      before, ``z = (a + 1) / 2``).
    """

    metadata = {"render_modes": []}

    def __init__(self, time_weight: float = 0.1, lift_penalty: float = 1.0, lifted_time_weight: float = 1.0,
                 tip_penalty: float = 5.0, failure_penalty: float = 2.0, margin_weight: float = 1.0,
                 support_margin: float = 0.1, render_mode: str | None = None, **kwargs: Any):
        if render_mode is not None:
            raise ValueError(f"render_mode = {render_mode!r}; allowed: None (render the step-level "
                             "TruckCrane/SlewSafe-v0 to watch a manoeuvre)")
        self.weights = RewardWeights(time_weight, lift_penalty, lifted_time_weight, tip_penalty, failure_penalty,
                                     margin_weight, support_margin)
        self.vec = batch_of_the_task(1, kwargs)
        self.render_mode = None
        self.action_space = action_space()
        self.observation_space = self.vec.single_observation_space
        self._ready = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, info = self.vec.reset(seed=seed, options=options)
        self._np_random = self.vec.np_random  # one generator: the step-level environment's
        self._ready = True
        return obs[0], {**{k: v[0] for k, v in info.items() if not k.startswith("_")}, **self.episode_parameters}

    def step(self, action):
        if not self._ready:
            raise RuntimeError("call reset() before step() (every episode is one manoeuvre)")
        z = manoeuvre_of(action)
        outcome = fly(self.vec, z)
        reward, terms = manoeuvre_reward(outcome, self.weights, self.vec.config.time_limit)
        self._ready = False
        return outcome["obs"][0], float(reward[0]), True, False, outcome_info(outcome, terms, z, 0)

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


class ManoeuvrePolicy:
    """A policy of the manoeuvre-level environment flown on the step-level one (SB3's ``predict``):
    at an episode's first step it asks ``chooser`` (an object with SB3's ``predict``, observations of
    the crane at rest) for the manoeuvre, then commands it period by period.
    It knows the task's start and goal poses and reads the pose sensors (operating values), nothing
    else (:class:`~crane_env.control.manoeuvre.ManoeuvreReplay`)."""

    def __init__(self, env, chooser):
        base = getattr(env, "unwrapped", env)
        if getattr(base, "setup", None) is None or base.setup.task != TASK:
            raise ValueError(f"a manoeuvre-level policy flies the {TASK!r} task, not "
                             f"{getattr(getattr(base, 'setup', None), 'task', type(base).__name__)!r}")
        self.base = base
        self.chooser = chooser
        self.manoeuvres: list[np.ndarray] = []
        self._replay: ManoeuvreReplay | None = None

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        start = episode_start is not None and bool(np.asarray(episode_start).any())
        if start or self._replay is None:
            action, _ = self.chooser.predict(np.asarray(observation, np.float32)[None], deterministic=deterministic)
            z = manoeuvre_of(np.asarray(action).reshape(-1))[0]
            self._replay = ManoeuvreReplay(self.base, z)
            self.manoeuvres.append(z)
        return self._replay.command(), state
