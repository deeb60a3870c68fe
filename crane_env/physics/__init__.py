"""Physics core: the five-DOF truck-crane model of Mijailovic & Selmic (AD-16)."""

from ._cache import clear_stale_numba_cache

clear_stale_numba_cache()

# ruff: noqa: E402  (the cache check must run before the kernels are imported)

from .model import CraneModel, SimulationDiverged, SimulationResult
from .params import CraneParams
from .profiles import Hold, OperatingProfile, ShapedRamp, SmoothRamp
from .stability import STABILITY_NAMES, stability_class, summarize_stability

__all__ = [
    "CraneModel",
    "CraneParams",
    "Hold",
    "OperatingProfile",
    "STABILITY_NAMES",
    "SimulationDiverged",
    "SimulationResult",
    "ShapedRamp",
    "SmoothRamp",
    "stability_class",
    "summarize_stability",
]
