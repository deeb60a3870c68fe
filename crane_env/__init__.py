"""crane_env: truck-crane dynamic stability (Mijailovic & Selmic, AD-16) for engineers and RL."""

import importlib.util

from .physics import CraneModel, CraneParams, OperatingProfile, SmoothRamp

# the Gymnasium ids TruckCrane/Slew-v0, ... (crane_env.envs.registration.ENV_IDS); the physics alone
# (crane_env.physics) needs no Gymnasium
try:
    _HAVE_GYMNASIUM = importlib.util.find_spec("gymnasium") is not None
except ValueError:  # sys.modules["gymnasium"] = None: treated as absent
    _HAVE_GYMNASIUM = False
if _HAVE_GYMNASIUM:
    from .envs.registration import register_envs

    register_envs()

__version__ = "0.1.0"
__all__ = ["CraneModel", "CraneParams", "OperatingProfile", "SmoothRamp", "__version__"]
