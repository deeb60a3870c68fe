"""Stable-Baselines3 adapter: SB3 takes its own ``VecEnv``, not a Gymnasium ``VectorEnv``.

``make_sb3_vec_env(env_id, n_envs=64)`` builds the id's batched environment (its
``vector_entry_point``, ``SAME_STEP`` autoreset) and wraps it in :class:`SB3VecEnv`, which speaks
SB3's protocol: ``reset()`` returns observations only, ``step_wait()`` returns ``(obs, rewards, dones,
infos)`` with a list of per-crane info dicts, the reset observation in ``obs`` and the last one in
``infos[i]["terminal_observation"]``, and ``infos[i]["TimeLimit.truncated"]`` on time-outs. The same
adapter serves every registered id (step-level and manoeuvre-level).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector import VectorEnv as GymVectorEnv
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from .registry import entry


class SB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` over a Gymnasium ``VectorEnv`` of crane_env (which must use ``SAME_STEP``
    autoreset): attributes and methods are the batch's (one object for every index), nothing is
    wrapped. The per-crane info dicts hold the entries the batch names in ``sb3_info_keys`` (every
    entry when it names none)."""

    def __init__(self, venv: GymVectorEnv):
        if getattr(venv, "autoreset_mode", None) != AutoresetMode.SAME_STEP:
            raise ValueError("SB3VecEnv needs a batched environment with autoreset_mode=SAME_STEP")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        self._info_keys = getattr(venv, "sb3_info_keys", None)
        self.render_mode = getattr(venv, "render_mode", None)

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
        ended = bool(dones.any())
        src = info.get("final_info", info) if ended else info
        keys = self._info_keys or tuple(k for k in src if not k.startswith("_"))
        # one column per entry (a crane that ended reads its episode's last info), split into the
        # per-crane dicts at once: an entry of one number per crane as Python scalars, a row as its view
        columns = []
        for k in keys:
            now = info[k] if k in info else src[k]
            col = np.asarray(_ended_rows(now, src[k], dones) if ended else now)
            columns.append(col.tolist() if col.ndim == 1 else list(col))
        infos: list[dict[str, Any]] = ([dict(zip(keys, row, strict=True)) for row in zip(*columns, strict=True)]
                                       if columns else [{} for _ in range(self.num_envs)])
        if ended:
            final_obs = info.get("final_obs")
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = final_obs[i]
                infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
        return obs, rewards.astype(np.float32), dones, infos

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

    def get_images(self):
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs


def _ended_rows(now: np.ndarray, last: np.ndarray, dones: np.ndarray) -> np.ndarray:
    """An info entry of every crane: ``last`` (the ended episode's) where ``dones``, else ``now``."""
    now, last = np.asarray(now), np.asarray(last)
    return np.where(dones.reshape((-1,) + (1,) * (now.ndim - 1)), last, now)


def make_sb3_vec_env(env_id: str = "TruckCrane/Slew-v0", n_envs: int = 64, seed: int | None = None,
                     monitor: bool = True, **kwargs: Any) -> VecEnv:
    """An SB3 ``VecEnv`` of ``n_envs`` cranes of a registered id (kwargs: the environment's arguments),
    stepped by the id's compiled batch (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``).

    With ``monitor`` (default) it is wrapped in SB3's ``VecMonitor`` so that episode returns and
    lengths reach the logger.
    """
    entry(env_id)  # a one-line error for an unknown id
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point",
                        autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
    env: VecEnv = SB3VecEnv(venv)
    if seed is not None:
        env.seed(seed)
    if monitor:
        env = VecMonitor(env)
    return env
