"""crane_env: truck-crane dynamic stability (Mijailovic & Selmic, AD-16) for engineers and RL."""

from .envs.registration import register_envs
from .physics import CraneModel, CraneParams, OperatingProfile, SmoothRamp

# the Gymnasium ids TruckCrane/Slew-v0, ... (crane_env.envs.registration.ENV_IDS)
register_envs()

__version__ = "0.1.0"
__all__ = ["CraneModel", "CraneParams", "OperatingProfile", "SmoothRamp", "__version__"]
