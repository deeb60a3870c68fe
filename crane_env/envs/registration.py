"""Registration of the environments with Gymnasium (done on ``import crane_env``)."""

from __future__ import annotations

import gymnasium as gym

#: registered id -> task
ENV_IDS = {
    "TruckCrane/Slew-v0": "slew",
    "TruckCrane/PickAndPlace-v0": "pick_and_place",
    "TruckCrane/Luff-v0": "luff",
    "TruckCrane/Telescope-v0": "telescope",
    "TruckCrane/Hoist-v0": "hoist",
    "TruckCrane/SlewSafe-v0": "slew_safe",
}
#: registered arguments that differ from the environment's defaults, per id
ENV_KWARGS = {"TruckCrane/SlewSafe-v0": {}}
#: manoeuvre-level ids (one manoeuvre per episode: crane_env.envs.manoeuvre_env) -> the step-level id
#: their policies are evaluated on
MANOEUVRE_IDS = {"TruckCrane/SlewSafeManoeuvre-v0": "TruckCrane/SlewSafe-v0"}


def register_envs() -> None:
    """Register every id (single env and ``vector_entry_point``); a second call does nothing.

    The time limit is the environment's own (``time_limit`` argument, truncation inside the env) so
    that the single and the batched environment agree; no TimeLimit wrapper is registered.
    """
    for env_id, task in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="crane_env.envs.crane:TruckCraneEnv",
            vector_entry_point="crane_env.envs.vector:TruckCraneVectorEnv",
            kwargs={"task": task, **ENV_KWARGS.get(env_id, {})},
        )
    for env_id in MANOEUVRE_IDS:
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="crane_env.envs.manoeuvre_env:ManoeuvreEnv")
