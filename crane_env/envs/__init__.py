"""Gymnasium environments of the truck crane (see :class:`TruckCraneEnv`)."""

# importing crane_env.physics first runs its stale-cache guard, which covers these kernels too
import crane_env.physics  # noqa: F401

from .config import ActuatorLimits, GoalTolerance, RewardWeights, TaskDistribution
from .crane import TruckCraneEnv
from .observation import OBSERVATION_LAYOUT, decode_observation
from .registration import ENV_IDS, register_envs
from .vector import TruckCraneVectorEnv

__all__ = [
    "ENV_IDS",
    "OBSERVATION_LAYOUT",
    "ActuatorLimits",
    "GoalTolerance",
    "RewardWeights",
    "SB3VecEnv",
    "TaskDistribution",
    "TruckCraneEnv",
    "TruckCraneVectorEnv",
    "decode_observation",
    "make_sb3_vec_env",
    "register_envs",
]


def __getattr__(name):
    # the SB3 adapter imports stable_baselines3 (and torch): only on demand
    if name in ("SB3VecEnv", "make_sb3_vec_env"):
        from . import sb3

        return getattr(sb3, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
