"""Stable-Baselines3 adapter: SB3 takes its own ``VecEnv``, not a Gymnasium ``VectorEnv``.

``make_sb3_vec_env("TruckCrane/Slew-v0", n_envs=64)`` builds a :class:`TruckCraneVectorEnv` in
``SAME_STEP`` autoreset mode and wraps it in :class:`SB3VecEnv`, which speaks SB3's protocol: ``reset()``
returns observations only, ``step_wait()`` returns ``(obs, rewards, dones, infos)`` with a list of
per-crane info dicts, the reset observation in ``obs`` and the last one in
``infos[i]["terminal_observation"]``, and ``infos[i]["TimeLimit.truncated"]`` on time-outs. For the
manoeuvre-level id (``TruckCrane/SlewSafeManoeuvre-v0``) it builds a :class:`ManoeuvreVecEnv`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from .registration import ENV_IDS, MANOEUVRE_IDS
from .vector import TruckCraneVectorEnv

#: per-crane info keys copied into SB3's info dicts
_INFO_KEYS = ("stability", "stability_class", "worst_stability", "cost", "support_forces", "min_xi", "time",
              "is_success")


class _BatchVecEnv(VecEnv):
    """What SB3's ``VecEnv`` asks of a batch held as one :class:`TruckCraneVectorEnv` ``self.venv``:
    attributes and methods are the batch's (one object for every index), nothing is wrapped."""

    venv: TruckCraneVectorEnv

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        method = getattr(self.venv, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


class SB3VecEnv(_BatchVecEnv):
    """SB3 ``VecEnv`` over a :class:`TruckCraneVectorEnv` (which must use ``SAME_STEP`` autoreset)."""

    def __init__(self, venv: TruckCraneVectorEnv):
        if venv.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError("SB3VecEnv needs a TruckCraneVectorEnv with autoreset_mode=SAME_STEP")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        self.render_mode = venv.render_mode

    def reset(self):
        seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else None
        options = self._options[0] if self._options and self._options[0] else None
        obs, _ = self.venv.reset(seed=seed, options=options)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, rewards, term, trunc, info = self.venv.step(self._actions)
        dones = term | trunc
        src = info.get("final_info", info) if dones.any() else info
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            d = info if not dones[i] else src
            item = {k: d[k][i] for k in _INFO_KEYS}
            if dones[i]:
                item["terminal_observation"] = info["final_obs"][i]
                item["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
            infos.append(item)
        return obs, rewards.astype(np.float32), dones, infos


    def get_images(self):
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs


class ManoeuvreVecEnv(_BatchVecEnv):
    """SB3 ``VecEnv`` of n :class:`~crane_env.envs.manoeuvre_env.ManoeuvreEnv` cranes flown together in
    the compiled batch (:func:`~crane_env.envs.manoeuvre_env.fly`); every step ends every episode (the
    new episodes' observations are returned, the ended ones' in ``infos[i]["terminal_observation"]``).
    kwargs: ManoeuvreEnv's arguments."""

    def __init__(self, num_envs: int, **kwargs: Any):
        from .manoeuvre_env import RewardWeights, action_space, batch_of_the_task

        weights = {k: kwargs.pop(k) for k in list(kwargs) if k in RewardWeights.__dataclass_fields__}
        self.weights = RewardWeights(**weights)
        self.venv = batch_of_the_task(num_envs, kwargs)
        super().__init__(num_envs, self.venv.single_observation_space, action_space())
        self._actions: np.ndarray | None = None
        self._started = False

    def reset(self):
        seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else None
        obs, _ = self.venv.reset(seed=seed)
        self._reset_seeds()
        self._started = True
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        from .manoeuvre_env import fly, manoeuvre_of, manoeuvre_reward, outcome_info

        if not self._started:
            raise RuntimeError("call reset() before step()")
        z = manoeuvre_of(self._actions, self.num_envs)
        outcome = fly(self.venv, z)
        reward, terms = manoeuvre_reward(outcome, self.weights, self.venv.config.time_limit)
        infos = []
        for i in range(self.num_envs):
            item = outcome_info(outcome, terms, z, i)
            item["terminal_observation"] = outcome["obs"][i]
            item["TimeLimit.truncated"] = False
            infos.append(item)
        obs, _ = self.venv.reset()
        return obs, reward.astype(np.float32), np.ones(self.num_envs, bool), infos


def make_sb3_vec_env(env_id: str = "TruckCrane/Slew-v0", n_envs: int = 64, seed: int | None = None,
                     monitor: bool = True, **kwargs: Any) -> VecEnv:
    """An SB3 ``VecEnv`` of ``n_envs`` cranes of a registered id (kwargs: the env's arguments).

    With ``monitor`` (default) it is wrapped in SB3's ``VecMonitor`` so that episode returns and
    lengths reach the logger.
    """
    if env_id not in ENV_IDS and env_id not in MANOEUVRE_IDS:
        raise ValueError(f"env_id = {env_id!r}; registered: {', '.join([*ENV_IDS, *MANOEUVRE_IDS])}")
    if env_id in MANOEUVRE_IDS:  # one manoeuvre per episode, every crane's flown together
        env: VecEnv = ManoeuvreVecEnv(n_envs, **kwargs)
    else:
        env = SB3VecEnv(TruckCraneVectorEnv(num_envs=n_envs, task=ENV_IDS[env_id],
                                            autoreset_mode=AutoresetMode.SAME_STEP, **kwargs))
    if seed is not None:
        env.seed(seed)
    if monitor:
        env = VecMonitor(env)
    return env
