"""A policy of the manoeuvre-level environment flown on the step-level one (``evaluate.py --env
TruckCrane/SlewSafe-v0 --policy RUN`` of a run trained on ``TruckCrane/SlewSafeManoeuvre-v0``)."""

from __future__ import annotations

import numpy as np

from crane_env.control.manoeuvre import ManoeuvreReplay
from crane_env.envs.manoeuvre_env import manoeuvre_of


class ManoeuvrePolicy:
    """SB3's ``predict`` on the step-level environment ``env``: at an episode's first step it asks
    ``chooser`` (an object with SB3's ``predict``, observations of the crane at rest) for the
    manoeuvre, then commands it period by period (:class:`~crane_env.control.manoeuvre.ManoeuvreReplay`).
    It knows the task's start and goal poses and reads the pose sensors (operating values), nothing
    else."""

    def __init__(self, env, chooser):
        base = getattr(env, "unwrapped", env)
        setup = getattr(base, "setup", None)
        if setup is None or setup.task_type.manoeuvre_env_id is None:
            what = setup.task if setup is not None else type(base).__name__
            raise ValueError(f"a manoeuvre-level policy flies a task with a manoeuvre-level environment "
                             f"(SlewSafe), not {what!r}")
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
