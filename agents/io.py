"""Plumbing of the command lines over ``agents``: the one user-error type, the argument parser with
one-line errors, atomic writes and the output-folder guard (from ``crane_env._io``, shared with
``python -m crane_env.paper``), and the version record written beside every result."""

from __future__ import annotations

import platform

from crane_env._io import (
    EXIT_INTERRUPTED,
    EXIT_USER_ERROR,
    ArgumentParser,
    UserError,
    atomic_save,
    atomic_write_text,
    check_out_dir,
    run_main,
)

__all__ = ["EXIT_INTERRUPTED", "EXIT_USER_ERROR", "ArgumentParser", "UserError", "atomic_save",
           "atomic_write_text", "check_out_dir", "host", "run_main", "versions"]


def host() -> dict[str, object]:
    """The machine a result was measured on: CPU model (Linux ``/proc/cpuinfo``), cores, OS."""
    import os

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "system": platform.platform(terse=True)}


def versions() -> dict[str, str]:
    """Versions of Python and of the packages a result depends on."""
    import gymnasium
    import numpy
    import stable_baselines3
    import torch

    import crane_env

    found = {"python": platform.python_version(), "crane_env": crane_env.__version__,
             "stable_baselines3": stable_baselines3.__version__, "gymnasium": gymnasium.__version__,
             "torch": torch.__version__, "numpy": numpy.__version__}
    return {k: str(v) for k, v in found.items()}  # torch's version is a str subclass
