"""The automatic RK4 substep: how many substeps a period needs for a crane to integrate stably.

RK4 is stable for omega h <= 2.83; the automatic choice keeps ``omega_max h <= STABILITY_MARGIN``
(2.0), with omega_max [rad/s] the crane's highest undamped natural frequency
(:attr:`CraneModel.omega_max`), and divides a period evenly:
``n = ceil(period * omega_max / STABILITY_MARGIN)`` substeps of ``period / n``.

:func:`substep_table` tabulates the count over ranges of ground stiffness, bearing rigidity and load
(what the environments randomise), so that a reset needs no model build: between two nodes of
ground stiffness the larger count is safe (omega_max grows with the stiffness).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .params import CraneParams

#: omega_max * h allowed for the automatic substep (RK4 is stable up to 2.83)
STABILITY_MARGIN = 2.0


def substeps_per_period(omega_max: float, period: float) -> int:
    """RK4 substeps [-] of a period [s] for a crane with highest natural frequency omega_max [rad/s]."""
    return max(1, math.ceil(period * omega_max / STABILITY_MARGIN))


def crane_substeps(params: CraneParams, period: float) -> int:
    """:func:`substeps_per_period` of the crane ``params`` (outrigger supports)."""
    from .model import CraneModel

    return substeps_per_period(CraneModel(params).omega_max, period)


@lru_cache(maxsize=16)
def substep_table(params: CraneParams, period: float, ground_stiffness: tuple[float, float],
                  bearing_rigidity: tuple[float, float], load: tuple[float, float], n_nodes: int = 9):
    """Substeps per period over a log grid of ground stiffness [N/m]: at each node the most that the
    corners of the bearing-rigidity [N m/rad] and load [kg] ranges need. Returns (nodes, counts,
    c_L range, load range) for :func:`substeps_for`."""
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
