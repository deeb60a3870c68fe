"""The observation, declared once: its entries, their scales and bounds, and their decoding.

:data:`OBSERVATION_LAYOUT` is the one table of the observation every task returns, in index order;
:data:`LMI_LAYOUT` the two entries the tasks with a rated chart add after it (the load-moment
indicator, ``TruckCrane/SlewSafe-v0``); :data:`SWAY_LAYOUT` the four every task adds last with
``load_sway=True`` (the load's swing on its rope). Everything else is generated from these declarations: the
compiled kernels' offsets and scales (:mod:`crane_env.envs.core` reads ``start`` and ``scale`` of
each entry), the observation space's bounds (:func:`observation_space`), the decoding back to SI
units (:func:`decode_observation`), the observation-noise names and the table in ``TruckCraneEnv``'s
docstring (:func:`observation_table`).

An entry is observed as its physical value divided by its ``scale``: a number (the same for every
component), one number per component, or the name of a quantity of the environment's config
(``"rate_limits"``, ``"time_limit"``, ``"slew_tolerance"``); ``"angle"`` is an angle observed as its
sine and cosine. The bounds are those of the space; the kernels clip to them (``OBS_CLIP``, the fine
entries to ``FINE_CLIP``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

#: the coarse entries are clipped to +-OBS_CLIP (scaled units)
OBS_CLIP = 100.0
#: the fine entries (goal errors in tolerances, rates in "stopped" thresholds) to +-FINE_CLIP
FINE_CLIP = 10.0
#: scales taken from the environment's config (EnvConfig): how each is read
CONFIG_SCALES = {
    "rate_limits": ("their rate limits", lambda config: config.limits.rates),
    "time_limit": ("time limit", lambda config: config.time_limit),
    "slew_tolerance": ("slew tolerance", lambda config: config.tolerance.slew_angle),
}


@dataclass(frozen=True)
class ObservationEntry:
    """One entry of the observation: ``obs[start : start + length]``, observed as value / scale."""

    name: str  # key of decode_observation, of observation_noise's mapping
    length: int
    description: str  # what it is after decoding, with its SI unit
    scale: float | tuple[float, ...] | str  # module doc
    unit: str | tuple[str, ...] = "-"  # of the scale (per component when a tuple)
    low: float = -OBS_CLIP
    high: float = OBS_CLIP
    as_text: str = ""  # how it is observed, where the scale alone does not say (decoded as is)
    start: int = -1  # index of the first component (set by _layout)

    @property
    def observed_as(self) -> str:
        """How the entry is observed (the docstring table's column)."""
        s = self.scale
        if self.as_text:
            text = self.as_text
        elif s == "angle":
            text = f"sin {self.name}, cos {self.name}"
        elif isinstance(s, str):
            text = f"/ {CONFIG_SCALES[s][0]}"
        elif isinstance(s, tuple):
            units = self.unit if isinstance(self.unit, tuple) else (self.unit,) * len(s)
            seen: list[str] = []
            for v, u in zip(s, units, strict=True):
                t = f"/ {_number(v)} {u}"
                if t not in seen:
                    seen.append(t)
            text = ", ".join(seen)
        elif s == 1.0:
            text = "-"
        else:
            text = f"/ {_number(s)} {self.unit}"
        if self.high == FINE_CLIP:
            text += f", clipped to +-{FINE_CLIP:g}"
        return text

    def factor(self, config) -> np.ndarray | float:
        """The scale as numbers (decoded = observed * factor) for the environment's ``config``."""
        if isinstance(self.scale, str):
            return CONFIG_SCALES[self.scale][1](config)
        return np.asarray(self.scale, float) if isinstance(self.scale, tuple) else float(self.scale)


def _number(v: float) -> str:
    return "pi" if v == math.pi else f"{v:g}"


def _layout(entries, start: int = 0) -> tuple[ObservationEntry, ...]:
    out = []
    for e in entries:
        out.append(ObservationEntry(**{**e.__dict__, "start": start}))
        start += e.length
    return tuple(out)


E = ObservationEntry
#: The observation of every task, in index order (module doc)
OBSERVATION_LAYOUT = _layout((
    E("xi", 4, "ground deflection xi0..xi3 under S0..S3 [m], positive = contact", 0.005, "m"),
    E("xi4", 1, "slewing-bearing tilt xi4 [rad]", 0.02, "rad"),
    E("xi_rate", 4, "d(xi0..xi3)/dt [m/s]", 0.05, "m/s"),
    E("xi4_rate", 1, "d(xi4)/dt [rad/s]", 0.1, "rad/s"),
    E("support_force_share", 4, "support force F0..F3 / (total weight / 4) [-]", 1.0),
    E("theta1", 2, "slew angle theta1 [rad]", "angle", low=-1.0, high=1.0),
    E("theta2", 1, "boom angle theta2 [rad]", 1.0),
    E("eta1", 1, "boom length eta1 [m]", 10.0, "m"),
    E("eta2", 1, "rope length eta2, boom tip to load centre [m]", 10.0, "m"),
    E("rates", 4, "rates of theta1, theta2 [rad/s], eta1, eta2 [m/s]", "rate_limits"),
    E("goal_error", 3, "goal minus current: slew angle [rad], radius [m], hook height [m]", (math.pi, 10.0, 10.0),
      ("rad", "m", "m")),
    E("radius", 1, "load radius from the slewing axis [m] (load-moment indicator)", 10.0, "m"),
    E("hook_height", 1, "load centre above the support plane [m]", 10.0, "m"),
    E("load_mass", 1, "load mass [kg]", 10000.0, "kg"),
    E("task", 3, "the task as set, goal minus start: slew angle [rad], radius [m], hook height [m]",
      (math.pi, 10.0, 10.0), ("rad", "m", "m")),
    E("time", 1, "time since reset [s]", "time_limit", low=0.0, high=1.0),
    E("utilisation", 1, "load / 360 deg lift-off load at the current boom pose [-] (LMI)", 1.0, low=0.0),
    E("goal_error_fine", 3, "goal_error again, fine: slew, radius, height [-]", 1.0, low=-FINE_CLIP,
      high=FINE_CLIP, as_text="/ their goal tolerances"),
    E("stopping_error", 1, "slew error left after braking now at the slew acceleration limit, "
                           "e - v abs(v) / (2 a_max) [rad]", "slew_tolerance", low=-FINE_CLIP, high=FINE_CLIP),
    E("rates_fine", 4, "rates of theta1, theta2, eta1, eta2, fine: abs <= 1 is 'stopped' [-]", 1.0,
      low=-FINE_CLIP, high=FINE_CLIP, as_text="/ (tolerance rate fraction x limit)"),
))
#: length of the observation every task returns
OBS_SIZE = sum(e.length for e in OBSERVATION_LAYOUT)
#: the entries the tasks with a rated chart add after the common ones (``Task.observes_chart``)
LMI_LAYOUT = _layout((
    E("rated_utilisation", 1, "load / rated load of the current slew sector at the current boom pose [-] "
                              "(load-moment indicator)", 1.0, low=0.0),
    E("rated_utilisation_ahead", 1, "the largest rated utilisation over the slew still to go, at the current "
                                    "boom pose [-]", 1.0, low=0.0),
), OBS_SIZE)
#: the entries every task adds with ``load_sway=True`` (the load swinging on its rope, the seven-DOF
#: crane), after all the others; ``start`` counts from their first index (:func:`observation_entries`)
SWAY_LAYOUT = _layout((
    E("swing", 2, "the load's swing on its rope: phi_t along the slew, phi_r radial (negative: outward) [rad]",
      0.1, "rad"),
    E("swing_rate", 2, "d(phi_t, phi_r)/dt [rad/s]", 0.1, "rad/s"),
))
del E


def observation_entries(observes_chart: bool = False, load_sway: bool = False) -> tuple[ObservationEntry, ...]:
    """The entries of a task's observation, in index order."""
    entries = OBSERVATION_LAYOUT + (LMI_LAYOUT if observes_chart else ())
    if load_sway:
        entries += _layout(SWAY_LAYOUT, sum(e.length for e in entries))
    return entries


def entry(name: str) -> ObservationEntry:
    """The declared entry ``name`` (common or load-moment indicator; the swing's with its ``start``
    counted from the swing's first index)."""
    for e in OBSERVATION_LAYOUT + LMI_LAYOUT + SWAY_LAYOUT:
        if e.name == name:
            return e
    raise KeyError(name)


def observation_table(observes_chart: bool = True, load_sway: bool = True) -> str:
    """The Markdown table of the entries (in ``TruckCraneEnv``'s docstring)."""
    rows = ["| index | observation | observed as |", "|-------|-------------|-------------|"]
    sway = {e.name for e in SWAY_LAYOUT}
    for e in observation_entries(observes_chart, load_sway):
        idx = str(e.start) if e.length == 1 else f"{e.start}-{e.start + e.length - 1}"
        only = " (tasks with a rated chart only)" if e in LMI_LAYOUT else ""
        if e.name in sway:
            only = (f" (``load_sway=True`` only; {sum(x.length for x in LMI_LAYOUT)} indices lower on a task without "
                    "a rated chart)")
        rows.append(f"| {idx} | {e.description}{only} | {e.observed_as} |")
    return "\n".join(rows)


def observation_space(observes_chart: bool = False, load_sway: bool = False) -> spaces.Box:
    """The Box of a task's observation (the declared bounds)."""
    entries = observation_entries(observes_chart, load_sway)
    low = np.concatenate([np.full(e.length, e.low, np.float32) for e in entries])
    high = np.concatenate([np.full(e.length, e.high, np.float32) for e in entries])
    return spaces.Box(low, high, dtype=np.float32)


def decode_observation(obs, config) -> dict[str, np.ndarray]:
    """Physical quantities (SI) from one observation (shape (42,), with a rated chart (44,), with
    ``load_sway`` four more) or a batch
    (shape (n, 42)), for the environment's ``config`` (``env.config``).

    Keys are the entries' names (:data:`OBSERVATION_LAYOUT`, :data:`LMI_LAYOUT`, :data:`SWAY_LAYOUT`); each value has
    the batch shape plus the entry's length (no trailing axis for length 1). Values are exact up to
    the clip at the entry's bounds (xi at +-``OBS_CLIP`` scaled units, the fine entries at
    +-``FINE_CLIP``).
    """
    o = np.asarray(obs, dtype=np.float64)
    chart, sway = sum(e.length for e in LMI_LAYOUT), sum(e.length for e in SWAY_LAYOUT)
    kinds = {OBS_SIZE + c + w: (bool(c), bool(w)) for c in (0, chart) for w in (0, sway)}
    if o.ndim == 0 or o.shape[-1] not in kinds:
        raise ValueError(f"observation must have {OBS_SIZE} (with a rated chart: {OBS_SIZE + chart}; with "
                         f"load_sway {sway} more) entries in its last axis, got shape {o.shape}")
    out = {}
    for e in observation_entries(*kinds[o.shape[-1]]):
        v = o[..., e.start : e.start + e.length]
        if e.scale == "angle":
            out[e.name] = np.arctan2(v[..., 0], v[..., 1])
            continue
        v = v * e.factor(config)
        out[e.name] = v[..., 0] if e.length == 1 else v
    return out
