"""The load-moment indicator's compiled side: the lookup of the rated load in the environments' step
(:mod:`crane_env.physics.rating` builds the chart from the static force harmonics of
:func:`crane_env.physics.capacity.force_harmonics`).

The chart is one flat float64 array: a header (layout ``RC_*``), then the rated loads [kg] of the
rear, side and front sectors, each a row-major table over boom angle x boom length.
"""

from __future__ import annotations

import math

from numba import njit

from .grid import bilinear
from .layout import Layout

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
    return bilinear(chart, RC_HEADER + slew_sector(chart, th1) * n1 * n2, n1, n2, chart[RC_THETA2_LO],
                    chart[RC_THETA2_HI], chart[RC_ETA1_LO], chart[RC_ETA1_HI], th2, e1)


@njit(cache=True)
def rated_many(chart, th1, th2, e1, out):
    for i in range(th1.shape[0]):
        out[i] = rated_lookup(chart, th1[i], th2[i], e1[i])
