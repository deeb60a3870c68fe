"""crane_env: truck-crane dynamic stability (Mijailovic & Selmic, AD-16) for engineers and RL."""

import importlib.util
import os

# Idle OpenMP threads of numba's parallel loops (the batched environments' prange over cranes) sleep
# instead of spinning, unless the caller chose otherwise: with another process keeping one of two
# cores busy, spinning worker threads made a batch of 4-64 cranes 1.4-7x slower than the same cranes
# in one thread; sleeping ones cost about 0.05 ms of wake-up per step on an idle machine
# (benchmarks/bench_env.py --small-batch 1,4,16,64 --contend, benchmarks/README.md). It must be set
# before numba starts its threads (its first parallel call), hence here; OpenMP runtimes started
# before this import keep their own setting.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from .physics import CraneModel, CraneParams, OperatingProfile, SmoothRamp

# the Gymnasium ids TruckCrane/Slew-v0, ... (crane_env.envs.registry); the physics alone
# (crane_env.physics) needs no Gymnasium
try:
    _HAVE_GYMNASIUM = importlib.util.find_spec("gymnasium") is not None
except ValueError:  # sys.modules["gymnasium"] = None: treated as absent
    _HAVE_GYMNASIUM = False
if _HAVE_GYMNASIUM:
    from .envs.registry import register_envs

    register_envs()

__version__ = "0.1.0"
__all__ = ["CraneModel", "CraneParams", "OperatingProfile", "SmoothRamp", "__version__"]
