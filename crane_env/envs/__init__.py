"""Gymnasium environments of the truck crane (see :class:`TruckCraneEnv`)."""

from ._jit_cache import refresh as _refresh_jit_cache

_refresh_jit_cache()

from .config import ActuatorLimits, GoalTolerance, RewardWeights, TaskDistribution  # noqa: E402
from .crane import TruckCraneEnv  # noqa: E402
from .observation import OBSERVATION_LAYOUT, decode_observation  # noqa: E402
from .registration import ENV_IDS, register_envs  # noqa: E402
from .vector import TruckCraneVectorEnv  # noqa: E402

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
