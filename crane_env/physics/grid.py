"""Bilinear interpolation in a table stored row-major inside a flat float64 record (compiled): the
lift-off capacity table (:mod:`crane_env.physics.capacity`) and the rated chart
(:mod:`crane_env.physics.lmi`) both read their values through :func:`bilinear`."""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def bilinear(table, base, n1, n2, lo1, hi1, lo2, hi2, x1, x2):
    """The value at (x1, x2) of the n1 x n2 grid stored row-major (x2 fastest) from ``table[base]``,
    its axes spanning lo1..hi1 and lo2..hi2 evenly: bilinear between the four nearest entries, x1
    and x2 clamped to the axes. An axis of one entry (hi2 == lo2, e.g. the lengths of a boom that
    does not telescope) is read at its one entry."""
    s = (x1 - lo1) / (hi1 - lo1) * (n1 - 1)
    if hi2 > lo2:
        t = (x2 - lo2) / (hi2 - lo2) * (n2 - 1)
    else:
        t = 0.0
    s = min(max(s, 0.0), n1 - 1.0)
    t = min(max(t, 0.0), n2 - 1.0)
    i = min(int(s), n1 - 2)
    j = min(int(t), n2 - 2)
    fs = s - i
    ft = t - j
    v00 = table[base + i * n2 + j]
    v01 = table[base + i * n2 + j + 1]
    v10 = table[base + (i + 1) * n2 + j]
    v11 = table[base + (i + 1) * n2 + j + 1]
    return (1 - fs) * ((1 - ft) * v00 + ft * v01) + fs * ((1 - ft) * v10 + ft * v11)
