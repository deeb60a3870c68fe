"""The observation vector: layout, bounds, and decoding back to physical units."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from gymnasium import spaces

from . import core as C
from .config import EnvConfig

OBS_SIZE = C.OBS_SIZE


class ObservationEntry(NamedTuple):
    """One entry of the observation: ``obs[start : start + length]``."""

    name: str  # key of decode_observation
    start: int
    length: int
    description: str  # what it is after decoding, with its SI unit
    scale: str  # how it is observed (the scaling decode_observation undoes)


#: The observation, in index order (the one table: the kernels' ``OB_*`` offsets give the starts,
#: :func:`decode_observation` its keys, ``TruckCraneEnv``'s docstring table is generated from it)
OBSERVATION_LAYOUT = tuple(ObservationEntry(*row) for row in (
    ("xi", C.OB_XI, 4, "ground deflection xi0..xi3 under S0..S3 [m], positive = contact",
     f"/ {C.XI_SCALE} m"),
    ("xi4", C.OB_XI + 4, 1, "slewing-bearing tilt xi4 [rad]", f"/ {C.TILT_SCALE} rad"),
    ("xi_rate", C.OB_XI_RATE, 4, "d(xi0..xi3)/dt [m/s]", f"/ {C.XI_RATE_SCALE} m/s"),
    ("xi4_rate", C.OB_XI_RATE + 4, 1, "d(xi4)/dt [rad/s]", f"/ {C.TILT_RATE_SCALE} rad/s"),
    ("support_force_share", C.OB_FORCE, 4, "support force F0..F3 / (total weight / 4) [-]", "-"),
    ("theta1", C.OB_SIN_TH1, 2, "slew angle theta1 [rad]", "sin theta1, cos theta1"),
    ("theta2", C.OB_TH2, 1, "boom angle theta2 [rad]", "-"),
    ("eta1", C.OB_ETA1, 1, "boom length eta1 [m]", f"/ {C.LENGTH_SCALE:g} m"),
    ("eta2", C.OB_ETA2, 1, "rope length eta2, boom tip to load centre [m]", f"/ {C.LENGTH_SCALE:g} m"),
    ("rates", C.OB_RATE, 4, "rates of theta1, theta2 [rad/s], eta1, eta2 [m/s]", "/ their rate limits"),
    ("goal_error", C.OB_ERR_TH, 3, "goal minus current: slew angle [rad], radius [m], hook height [m]",
     f"/ pi rad, / {C.LENGTH_SCALE:g} m"),
    ("radius", C.OB_RADIUS, 1, "load radius from the slewing axis [m] (load-moment indicator)",
     f"/ {C.LENGTH_SCALE:g} m"),
    ("hook_height", C.OB_HEIGHT, 1, "load centre above the support plane [m]", f"/ {C.LENGTH_SCALE:g} m"),
    ("load_mass", C.OB_LOAD, 1, "load mass [kg]", f"/ {C.LOAD_SCALE:g} kg"),
    ("task", C.OB_TASK_TH, 3, "the task as set, goal minus start: slew angle [rad], radius [m], "
                              "hook height [m]", f"/ pi rad, / {C.LENGTH_SCALE:g} m"),
    ("time", C.OB_TIME, 1, "time since reset [s]", "/ time limit"),
    ("utilisation", C.OB_LMI, 1, "load / 360 deg lift-off load at the current boom pose [-] (LMI)", "-"),
    ("goal_error_fine", C.OB_ERR_FINE, 3, "goal_error again, fine: slew, radius, height [-]",
     f"/ their goal tolerances, clipped to +-{C.FINE_CLIP:g}"),
    ("stopping_error", C.OB_STOP_TH, 1, "slew error left after braking now at the slew acceleration "
                                          "limit, e - v abs(v) / (2 a_max) [rad]",
     f"/ slew tolerance, clipped to +-{C.FINE_CLIP:g}"),
    ("rates_fine", C.OB_RATE_FINE, 4, "rates of theta1, theta2, eta1, eta2, fine: abs <= 1 is 'stopped' [-]",
     f"/ (tolerance rate fraction x limit), clipped to +-{C.FINE_CLIP:g}"),
))


#: the entries only the tasks with a load-moment indicator observe (``TruckCrane/SlewSafe-v0``), after
#: the common ones (:mod:`crane_env.envs.safety`)
LMI_LAYOUT = (
    ObservationEntry("rated_utilisation", C.OBS_SIZE, 1, "load / rated load of the current slew sector at the "
                     "current boom pose [-] (load-moment indicator, SlewSafe only)", "-"),
    ObservationEntry("rated_utilisation_ahead", C.OBS_SIZE + 1, 1, "the largest rated utilisation over the slew "
                     "still to go, at the current boom pose [-] (SlewSafe only)", "-"),
)


def observation_size(task: str = "slew") -> int:
    """Length of a task's observation: the common entries, plus the load-moment indicator's where the
    task has one."""
    from .tasks import CHART_TASKS

    return C.OBS_SIZE + (len(LMI_LAYOUT) if task in CHART_TASKS else 0)


def observation_table() -> str:
    """The Markdown table of :data:`OBSERVATION_LAYOUT` (in ``TruckCraneEnv``'s docstring)."""
    rows = ["| index | observation | observed as |", "|-------|-------------|-------------|"]
    for e in OBSERVATION_LAYOUT + LMI_LAYOUT:
        idx = str(e.start) if e.length == 1 else f"{e.start}-{e.start + e.length - 1}"
        rows.append(f"| {idx} | {e.description} | {e.scale} |")
    return "\n".join(rows)


def observation_space(task: str = "slew") -> spaces.Box:
    n = observation_size(task)
    low = np.full(n, -C.OBS_CLIP, dtype=np.float32)
    high = np.full(n, C.OBS_CLIP, dtype=np.float32)
    low[C.OB_SIN_TH1 : C.OB_COS_TH1 + 1] = -1.0
    high[C.OB_SIN_TH1 : C.OB_COS_TH1 + 1] = 1.0
    low[C.OB_TIME] = 0.0
    high[C.OB_TIME] = 1.0
    low[C.OB_LMI] = 0.0
    low[C.OB_ERR_FINE : C.OBS_SIZE] = -C.FINE_CLIP
    high[C.OB_ERR_FINE : C.OBS_SIZE] = C.FINE_CLIP
    low[C.OBS_SIZE :] = 0.0
    return spaces.Box(low, high, dtype=np.float32)


def decode_observation(obs, config: EnvConfig) -> dict[str, np.ndarray]:
    """Physical quantities from one observation (shape (42,), SlewSafe (44,)) or a batch (shape (n, 42)).

    Keys are the names of :data:`OBSERVATION_LAYOUT`; each value has the batch shape plus the
    entry's length (no trailing axis for length 1). xi values are exact up to the clip at
    +-``OBS_CLIP`` scaled units; the fine entries (``goal_error_fine``, ``stopping_error``,
    ``rates_fine``) only within their clip at +-``FINE_CLIP``.
    """
    o = np.asarray(obs, dtype=np.float64)
    sizes = (C.OBS_SIZE, C.OBS_SIZE + len(LMI_LAYOUT))
    if o.ndim == 0 or o.shape[-1] not in sizes:
        raise ValueError(f"observation must have {sizes[0]} (SlewSafe: {sizes[1]}) entries in its last axis, "
                         f"got shape {o.shape}")
    rates = config.limits.rates
    tol = config.tolerance
    extra = {e.name: o[..., e.start] for e in LMI_LAYOUT} if o.shape[-1] == sizes[1] else {}
    return extra | {
        "xi": o[..., C.OB_XI : C.OB_XI + 4] * C.XI_SCALE,
        "xi4": o[..., C.OB_XI + 4] * C.TILT_SCALE,
        "xi_rate": o[..., C.OB_XI_RATE : C.OB_XI_RATE + 4] * C.XI_RATE_SCALE,
        "xi4_rate": o[..., C.OB_XI_RATE + 4] * C.TILT_RATE_SCALE,
        "support_force_share": o[..., C.OB_FORCE : C.OB_FORCE + 4],
        "theta1": np.arctan2(o[..., C.OB_SIN_TH1], o[..., C.OB_COS_TH1]),
        "theta2": o[..., C.OB_TH2],
        "eta1": o[..., C.OB_ETA1] * C.LENGTH_SCALE,
        "eta2": o[..., C.OB_ETA2] * C.LENGTH_SCALE,
        "rates": o[..., C.OB_RATE : C.OB_RATE + 4] * rates,
        "goal_error": o[..., C.OB_ERR_TH : C.OB_ERR_TH + 3] * np.array([math.pi, C.LENGTH_SCALE,
                                                                           C.LENGTH_SCALE]),
        "radius": o[..., C.OB_RADIUS] * C.LENGTH_SCALE,
        "hook_height": o[..., C.OB_HEIGHT] * C.LENGTH_SCALE,
        "load_mass": o[..., C.OB_LOAD] * C.LOAD_SCALE,
        "task": o[..., C.OB_TASK_TH : C.OB_TASK_TH + 3] * np.array([math.pi, C.LENGTH_SCALE,
                                                                   C.LENGTH_SCALE]),
        "time": o[..., C.OB_TIME] * config.time_limit,
        "utilisation": o[..., C.OB_LMI],
        "goal_error_fine": o[..., C.OB_ERR_FINE : C.OB_ERR_FINE + 3],
        "stopping_error": o[..., C.OB_STOP_TH] * tol.slew_angle,
        "rates_fine": o[..., C.OB_RATE_FINE : C.OB_RATE_FINE + 4],
    }
