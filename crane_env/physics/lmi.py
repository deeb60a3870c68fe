"""The load-moment indicator's compiled side: static force harmonics for the rated chart, and the
lookup of the rated load in the environments' step (:mod:`crane_env.physics.rating` builds the chart).

The chart is one flat float64 array: a header (layout ``RC_*``), then the rated loads [kg] of the
rear, side and front sectors, each a row-major table over boom angle x boom length.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import equations as eq
from .layout import Layout
from .statics import static_state


@njit(cache=True)
def force_harmonics(P, th2, e1, load, out):
    """Static support forces [N] as first harmonics of the slew angle at one boom pose and load:
    ``F_i(theta1) = out[0, i] + out[1, i] cos theta1 + out[2, i] sin theta1``.

    ``P`` must be a bilateral parameter vector; its load entry is overwritten. Returns False when a
    static solution is not found.
    """
    P[eq.P_MQ] = load
    q = np.zeros(5)
    u = np.zeros(6)
    u[1] = th2
    u[2] = e1
    u[3] = 1.0
    F = np.zeros(4)
    zero = np.zeros(5)
    for k in range(3):
        for i in range(4):
            out[k, i] = 0.0
    for k in range(3):
        th1 = 2.0 * math.pi * k / 3.0
        u[0] = th1
        if not static_state(P, u, q, False):
            return False
        eq.support_forces(q, zero, P, F)
        for i in range(4):
            out[0, i] += F[i] / 3.0
            out[1, i] += 2.0 / 3.0 * F[i] * math.cos(th1)
            out[2, i] += 2.0 / 3.0 * F[i] * math.sin(th1)
    return True


CHART_LAYOUT = Layout("rated chart header")
RC_N_THETA2 = CHART_LAYOUT.field()  # number of boom angles
RC_N_ETA1 = CHART_LAYOUT.field()  # number of boom lengths
RC_THETA2_LO = CHART_LAYOUT.field()  # boom angle range [rad]
RC_THETA2_HI = CHART_LAYOUT.field()
RC_ETA1_LO = CHART_LAYOUT.field()  # boom length range [m]
RC_ETA1_HI = CHART_LAYOUT.field()
RC_ALPHA_REAR = CHART_LAYOUT.field()  # sector boundaries [rad]
RC_ALPHA_FRONT = CHART_LAYOUT.field()
#: offset of the values: the rated loads [kg] of the rear, side and front sectors, each row-major by theta2
RC_HEADER = CHART_LAYOUT.seal(globals(), "RC_")

@njit(cache=True)
def slew_sector(chart, th1):
    """Sector index (0 rear, 1 side, 2 front) of slew angle th1 [rad] (any turn)."""
    t = abs(math.atan2(math.sin(th1), math.cos(th1)))
    if t <= chart[RC_ALPHA_REAR]:
        return 0
    if t < chart[RC_ALPHA_FRONT]:
        return 1
    return 2


@njit(cache=True)
def rated_lookup(chart, th1, th2, e1):
    """Rated load [kg] of the sector of slew angle th1 at boom angle th2 [rad] and boom length e1 [m]:
    bilinear in the chart (clamped to its ranges)."""
    n1 = int(chart[RC_N_THETA2])
    n2 = int(chart[RC_N_ETA1])
    s = (th2 - chart[RC_THETA2_LO]) / (chart[RC_THETA2_HI] - chart[RC_THETA2_LO]) * (n1 - 1)
    if chart[RC_ETA1_HI] > chart[RC_ETA1_LO]:
        t = (e1 - chart[RC_ETA1_LO]) / (chart[RC_ETA1_HI] - chart[RC_ETA1_LO]) * (n2 - 1)
    else:
        t = 0.0
    s = min(max(s, 0.0), n1 - 1.0)
    t = min(max(t, 0.0), n2 - 1.0)
    i = min(int(s), n1 - 2)
    j = min(int(t), n2 - 2)
    fs = s - i
    ft = t - j
    b = RC_HEADER + slew_sector(chart, th1) * n1 * n2
    v00 = chart[b + i * n2 + j]
    v01 = chart[b + i * n2 + j + 1]
    v10 = chart[b + (i + 1) * n2 + j]
    v11 = chart[b + (i + 1) * n2 + j + 1]
    return (1 - fs) * ((1 - ft) * v00 + ft * v01) + fs * ((1 - ft) * v10 + ft * v11)


@njit(cache=True)
def rated_many(chart, th1, th2, e1, out):
    for i in range(th1.shape[0]):
        out[i] = rated_lookup(chart, th1[i], th2[i], e1[i])
