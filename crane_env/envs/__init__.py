"""Gymnasium environments of the truck crane (see :class:`TruckCraneEnv`)."""

# importing crane_env.physics first runs its stale-cache guard, which covers these kernels too
import crane_env.physics  # noqa: F401

from .config import ActuatorLimits, GoalTolerance, RewardWeights, TaskDistribution
from .crane import TruckCraneEnv
from .info import INFO
from .observation import LMI_LAYOUT, OBSERVATION_LAYOUT, decode_observation
from .registry import ENV_IDS, ENVIRONMENTS, TASKS, register_envs, register_task
from .setup import episode_options
from .tasks import Task
from .vector import TruckCraneVectorEnv

__all__ = [
    "ENVIRONMENTS",
    "ENV_IDS",
    "INFO",
    "LMI_LAYOUT",
    "OBSERVATION_LAYOUT",
    "TASKS",
    "ActuatorLimits",
    "GoalTolerance",
    "RewardWeights",
    "SB3VecEnv",
    "Task",
    "TaskDistribution",
    "TruckCraneEnv",
    "TruckCraneVectorEnv",
    "decode_observation",
    "episode_options",
    "make_sb3_vec_env",
    "register_envs",
    "register_task",
]


def __getattr__(name):
    # the SB3 adapter imports stable_baselines3 (and torch): only on demand
    if name in ("SB3VecEnv", "make_sb3_vec_env"):
        from . import sb3

        return getattr(sb3, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
