"""The automatic RK4 substep: how many substeps a period needs for a crane to integrate stably, and
the cap on that cost.

**Stability.** RK4 applied to a mode x' = lambda x is stable while lambda h lies in its stability
region. In the left half-plane that region contains the half-disc |lambda h| <= 2.62 (its boundary
is 2.83 on the imaginary axis, an undamped mode; 2.79 on the negative real axis, an overdamped one;
2.62 at its closest, near 122 deg). So the automatic choice keeps ``rate_max h <= STABILITY_MARGIN``
(2.0) for the crane's fastest rate ``rate_max`` [1/s] (:attr:`CraneModel.rate_max`): the largest
modulus of an eigenvalue of its linearised first-order equations, damping included, and never less
than its highest undamped natural frequency omega_max [rad/s] (equal to it while every mode is
underdamped). The support damping is stiffness proportional, so the fast modes are the most damped:
at ``support_damping_ratio`` = 0.5 the frame-twist mode of the default crane is overdamped and its
fast eigenvalue is -370 1/s, 2.3 times omega_max: a substep from omega_max alone (8 per 0.1 s) puts
lambda h at -4.6, outside the region, and a crane at rest drifts off. A stiff bearing's tilt mode
is fastest with the boom short and steep (the tilt inertia least): rate_max also covers the
corners of the boom's range at ``|lambda h| <= POSE_MARGIN`` (2.5). A period is divided evenly:
``n = ceil(period * rate_max / STABILITY_MARGIN)`` substeps of ``period / n``
(``docs/model.md`` §6, §13; ``tools/range_audit.py`` writes the counts).

**Cost.** A period may take at most :data:`MAX_SUBSTEPS` (1024) substeps per 0.1 s, the environments'
control period: a crane that needs more (a frame or a bearing tens of thousands of times stiffer than
the default, on very light chassis beams) is refused with a one-line ``ValueError`` that names its
fastest rate and the stiffnesses, where the crane is built (:class:`CraneModel` with the automatic
substep, :func:`crane_substeps`, :func:`substep_table`). The default crane takes 8; every field of
``CraneParams`` at either end of its range with the others at their defaults takes at most 761 (the
frame at 1e12 N m/rad).

:func:`substep_table` tabulates the count over ranges of ground stiffness, bearing rigidity and load
(what the environments randomise), so that a reset needs no model build: between two nodes of
ground stiffness the larger count is taken (the rate grows with the stiffness).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .params import CraneParams

#: rate_max * h allowed for the automatic substep (RK4's stability region holds |lambda h| <= 2.62)
STABILITY_MARGIN = 2.0
#: |lambda h| allowed at the corners of the boom's range, where a stiff bearing's tilt mode is fastest
#: (the tilt inertia least): the rate there counts STABILITY_MARGIN / POSE_MARGIN towards rate_max
POSE_MARGIN = 2.5
#: most RK4 substeps per CAP_PERIOD [s] (a substep of at least 0.1 s / 1024 = 98 us)
MAX_SUBSTEPS = 1024
#: the interval [s] the cap counts substeps over (the environments' control period)
CAP_PERIOD = 0.1


def substeps_per_period(rate_max: float, period: float) -> int:
    """RK4 substeps [-] of a period [s] for a crane with fastest rate rate_max [1/s] (its highest
    natural frequency [rad/s] when no mode is overdamped)."""
    return max(1, math.ceil(period * rate_max / STABILITY_MARGIN))


def check_substeps(n: int, period: float, params: CraneParams, rate_max: float, omega_max: float) -> int:
    """``n`` (substeps per ``period`` [s]) if within the cap :data:`MAX_SUBSTEPS` per ``CAP_PERIOD``,
    else a one-line ValueError naming the crane's rates and stiffnesses and what is allowed."""
    allowed = MAX_SUBSTEPS * period / CAP_PERIOD
    if n <= allowed * (1.0 + 1e-12):
        return n
    p = params
    per_cap = math.ceil(CAP_PERIOD * rate_max / STABILITY_MARGIN)
    raise ValueError(
        f"the crane needs {per_cap:,} RK4 substeps per {CAP_PERIOD:g} s, more than MAX_SUBSTEPS = "
        f"{MAX_SUBSTEPS:,}: its fastest rate is {rate_max:.4g} 1/s (undamped omega_max {omega_max:.4g} "
        f"rad/s; stable while rate * substep <= {STABILITY_MARGIN:g}), allowed <= "
        f"{MAX_SUBSTEPS * STABILITY_MARGIN / CAP_PERIOD:.6g} 1/s; soften the stiffest spring "
        f"(chassis_torsional_stiffness = {p.chassis_torsional_stiffness:.4g} N m/rad, bearing_rigidity = "
        f"{p.bearing_rigidity:.4g} N m/rad, ground_stiffness = {p.ground_stiffness:.4g} N/m, "
        f"outrigger_stiffness = {p.outrigger_stiffness:.4g} N/m), make the chassis beams heavier, lower the "
        f"damping (support_damping_ratio = {p.support_damping_ratio:g}, bearing_damping_ratio = "
        f"{p.bearing_damping_ratio:g}), or give CraneModel an explicit substep")


def crane_substeps(params: CraneParams, period: float) -> int:
    """:func:`substeps_per_period` of the crane ``params`` (outrigger supports); a ValueError when it
    needs more than the cap (:func:`check_substeps`)."""
    from .model import crane_rates

    omega_max, rate_max = crane_rates(params)
    return check_substeps(substeps_per_period(rate_max, period), period, params, rate_max, omega_max)


@lru_cache(maxsize=16)
def substep_table(params: CraneParams, period: float, ground_stiffness: tuple[float, float],
                  bearing_rigidity: tuple[float, float], load: tuple[float, float], n_nodes: int = 9):
    """Substeps per period over a log grid of ground stiffness [N/m]: at each node the most that the
    corners of the bearing-rigidity [N m/rad] and load [kg] ranges need. Returns (nodes, counts,
    c_L range, load range) for :func:`substeps_for`. A ValueError when a corner needs more than the
    cap (:func:`check_substeps`)."""
    lo, hi = ground_stiffness
    nodes = np.geomspace(lo, hi, n_nodes) if hi > lo else np.array([lo, lo])
    counts = np.array([
        max(crane_substeps(params.replace(ground_stiffness=float(c), bearing_rigidity=float(cl),
                                          load_mass=float(m)), period)
            for cl in bearing_rigidity for m in load)
        for c in nodes
    ])
    return nodes, counts, tuple(bearing_rigidity), tuple(load)


def substeps_for(table, params: CraneParams, period: float, c_T, c_L, load) -> np.ndarray:
    """Substeps per period (as float64) of cranes ``params`` with ground stiffness c_T [N/m], bearing
    rigidity c_L [N m/rad] and load [kg] replaced: from ``table`` (:func:`substep_table`) inside its
    ranges (the larger count of the enclosing ground-stiffness nodes), from the crane's own model
    outside them."""
    nodes, counts, (cl_lo, cl_hi), (m_lo, m_hi) = table
    c_T, c_L, load = (np.asarray(a, float) for a in (c_T, c_L, load))
    j = np.clip(np.searchsorted(nodes, c_T), 1, nodes.size - 1)
    n = np.maximum(counts[j - 1], counts[j]).astype(float)
    outside = ((c_T < nodes[0]) | (c_T > nodes[-1]) | (c_L < cl_lo) | (c_L > cl_hi) | (load < m_lo)
               | (load > m_hi))
    for i in np.flatnonzero(outside):
        crane = params.replace(ground_stiffness=float(c_T[i]), bearing_rigidity=float(c_L[i]),
                               load_mass=float(load[i]))
        n[i] = crane_substeps(crane, period)
    return n
