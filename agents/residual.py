"""Residual policy learning: the learner's action is a correction added to a hand-written law's command.

    # an RL Zoo / train.py config entry
    vec_env_wrapper:
      - agents.residual.ResidualVecEnv: {base: lmi-keep, scale: 0.5}

:class:`ResidualVecEnv` is a Stable-Baselines3 ``VecEnvWrapper``: every step it asks the base law
(a baseline of :data:`agents.baselines.BASELINES`, built on the crane data of the wrapped environment)
for its command on the present observations and steps the environment with
``clip(base + scale * action, -1, 1)``; observations, rewards, dones and infos pass through unchanged
(each info also keeps the learner's own action as ``residual_action``). A learner whose actions are
near zero, as a freshly initialised PPO's are, starts as the base law itself and learns only the
correction (Silver et al., "Residual Policy Learning", 2018; Johannink et al., "Residual
Reinforcement Learning for Robot Control", 2019). The wrapper belongs under VecNormalize, which
normalises the observations the learner sees: the base law reads the environment's own.

:class:`ResidualPolicy` is the same sum for a trained model outside the wrapper (evaluate.py: a run
whose config has this wrapper is evaluated as the base law plus the model's correction).
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

#: the base law of a residual learner unless its config names another (a key of agents.baselines.BASELINES)
DEFAULT_BASE = "lmi-keep"


def make_base(name: str, setup, kwargs: dict[str, Any] | None = None):
    """The baseline ``name`` on the crane data ``setup`` (an environment's ``setup``); ValueError
    naming the allowed ones for an unknown name or bad arguments."""
    from .baselines import BASELINES

    if not isinstance(name, str) or name not in BASELINES:
        raise ValueError(f"base = {name!r}; allowed: {', '.join(BASELINES)}")
    if not isinstance(kwargs or {}, dict):
        raise ValueError(f"base_kwargs = {kwargs!r} must be a mapping")
    try:
        return BASELINES[name](SimpleNamespace(setup=setup), **(kwargs or {}))
    except TypeError as e:
        raise ValueError(f"base_kwargs {kwargs!r} for {name}: {e}") from None


def _scale(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0.0 < float(value) <= 2.0):
        raise ValueError(f"scale = {value!r} must be a number in (0, 2]: the command's share of a unit action")
    return float(value)


def combine(base_actions: np.ndarray, residual: np.ndarray, scale: float) -> np.ndarray:
    """``clip(base + scale * residual, -1, 1)`` as float32 (the commands' range)."""
    return np.clip(np.asarray(base_actions, np.float32) + np.float32(scale) * np.asarray(residual, np.float32),
                   -1.0, 1.0).astype(np.float32)


class ResidualVecEnv(VecEnvWrapper):
    """The wrapped environment stepped with the base law's command plus ``scale`` times the action.

    ``base``: a baseline name (default ``lmi-keep``); ``base_kwargs``: its arguments; ``scale``: the
    command a unit action adds, in (0, 2] (a residual of 1 with ``scale`` 0.5 moves a command by half
    its range). A non-finite action is refused with ValueError before anything is stepped.
    """

    def __init__(self, venv: VecEnv, base: str = DEFAULT_BASE, scale: float = 0.5,
                 base_kwargs: dict[str, Any] | None = None):
        self.scale = _scale(scale)
        self.base = make_base(base, venv.get_attr("setup", [0])[0], base_kwargs)
        super().__init__(venv)
        self._obs: np.ndarray | None = None
        self._residual: np.ndarray | None = None

    def reset(self):
        self._obs = self.venv.reset()
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        if self._obs is None:
            raise RuntimeError("ResidualVecEnv: step before reset")
        actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        if not np.all(np.isfinite(actions)):
            raise ValueError("ResidualVecEnv: the residual actions must be finite")
        base, _ = self.base.predict(self._obs, deterministic=True)
        self._residual = actions
        self.venv.step_async(combine(np.asarray(base).reshape(actions.shape), actions, self.scale))

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        # at a done the observation is the next episode's first (SB3's autoreset): the base reads it next
        self._obs = obs
        for info, a in zip(infos, self._residual, strict=True):
            info["residual_action"] = a
        return obs, rewards, dones, infos


class ResidualPolicy:
    """A trained residual model as one policy with SB3's ``predict``: the base law's command on the raw
    observation plus ``scale`` times the model's action (``policy``: the model with its frozen
    observation statistics, e.g. :class:`agents.policies.TrainedPolicy`)."""

    def __init__(self, env, policy, base: str = DEFAULT_BASE, scale: float = 0.5,
                 base_kwargs: dict[str, Any] | None = None):
        self.scale = _scale(scale)
        self.base = make_base(base, getattr(env, "unwrapped", env).setup, base_kwargs)
        self.policy = policy

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        residual, state = self.policy.predict(observation, state=state, episode_start=episode_start,
                                              deterministic=deterministic)
        base, _ = self.base.predict(observation, deterministic=True)
        a = combine(np.asarray(base).reshape(np.shape(residual)), residual, self.scale)
        return a, state


def residual_settings(vec_env_wrapper) -> dict[str, Any] | None:
    """The keyword arguments of the :class:`ResidualVecEnv` entry of a run's ``vec_env_wrapper`` list
    ({dotted class name: kwargs} items), or None when it has none."""
    for item in vec_env_wrapper or []:
        for name, kwargs in (item.items() if isinstance(item, dict) else [(item, {})]):
            if str(name).rsplit(".", 1)[-1] == ResidualVecEnv.__name__:
                return dict(kwargs or {})
    return None
