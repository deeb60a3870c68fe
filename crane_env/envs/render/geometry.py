"""The geometry of the stability picture: support polygon, centre of pressure, distances from the
tipping lines, the convex hull of the supports in contact (plain numpy, tested by value)."""

from __future__ import annotations

import math

import numpy as np

from crane_env.physics.stability import centre_of_pressure  # noqa: F401  (the one definition; drawn here)


def edge_distances(points, p) -> np.ndarray:
    """Signed distances [m] of point p from the edges k = (S_k, S_{k+1}) of the convex support
    polygon ``points`` (4, 2) in order: positive inside, zero on a tipping line, negative beyond."""
    pts = np.asarray(points, dtype=float)
    centre = pts.mean(axis=0)
    out = np.empty(len(pts))
    for k in range(len(pts)):
        a, b = pts[k], pts[(k + 1) % len(pts)]
        n = np.array([a[1] - b[1], b[0] - a[0]])
        n /= np.hypot(*n)
        if np.dot(centre - a, n) < 0:
            n = -n
        out[k] = float(np.dot(np.asarray(p, dtype=float) - a, n))
    return out


def ray_exit(points, origin, direction) -> float:
    """Distance [m] along ``direction`` (unit, 2) from ``origin`` (inside) to the support polygon's
    boundary: where the tipping line lies under the boom."""
    pts = np.asarray(points, dtype=float)
    o, d = np.asarray(origin, float), np.asarray(direction, float)
    best = math.inf
    for k in range(len(pts)):
        a, b = pts[k], pts[(k + 1) % len(pts)]
        e = b - a
        den = d[0] * (-e[1]) + d[1] * e[0]
        if abs(den) < 1e-12:
            continue
        w = a - o
        t = (w[0] * (-e[1]) + w[1] * e[0]) / den  # distance along the ray
        s = (d[0] * w[1] - d[1] * w[0]) / den  # position along the edge (0..1)
        if t > 0 and -1e-9 <= s <= 1 + 1e-9:
            best = min(best, t)
    return best



def hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise) of up to four points (monotone chain)."""
    pts = sorted(map(tuple, points))
    if len(pts) <= 2:
        return np.array(pts)

    def half(seq):
        h = []
        for p in seq:
            while len(h) >= 2 and ((h[-1][0] - h[-2][0]) * (p[1] - h[-2][1])
                                   - (h[-1][1] - h[-2][1]) * (p[0] - h[-2][0])) <= 0:
                h.pop()
            h.append(p)
        return h

    lo, hi = half(pts), half(reversed(pts))
    return np.array(lo[:-1] + hi[:-1])



def nice_ceil(v: float) -> float:
    """The smallest of 1, 2, 2.5, 5 x 10^k not below v (v > 0)."""
    k = math.floor(math.log10(v))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * 10**k >= v * (1 - 1e-12):
            return m * 10**k
    return 10.0 ** (k + 1)
