"""crane_env: truck-crane dynamic stability (Mijailovic & Selmic, AD-16) for engineers and RL."""

from .physics import CraneModel, CraneParams, OperatingProfile, SmoothRamp

__version__ = "0.1.0"
__all__ = ["CraneModel", "CraneParams", "OperatingProfile", "SmoothRamp", "__version__"]
