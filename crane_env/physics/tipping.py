"""Compiled sample loops of the rated chart's statics (:mod:`crane_env.physics.rating`): the support
forces over slew-angle samples from first harmonics, the lifted support, and the tipping measure of
the unilateral equilibrium.

A state's harmonics ``H`` (3, 9) (:func:`crane_env.physics.capacity.force_harmonics_at`) give, at a slew
angle theta1, ``value = H[0] + H[1] cos theta1 + H[2] sin theta1`` for the columns F0..F3 [N], d0..d3
[m], xi4 [rad]. The crane is mirror-symmetric about its x-z plane: the state with support S_a lifted
at theta1 is the mirror image of the one with S_MIRROR[a] lifted at -theta1 (S0 <-> S3, S1 <-> S2),
so the statics on three supports are solved for S0 and S1 lifted only (``LIFT_BASE``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import equations as eq
from .integrators import MAX_TILT
from .statics import static_state

#: the mirror image of each support (S0 <-> S3, S1 <-> S2)
MIRROR = np.array([3, 2, 1, 0])
#: the support whose statics on three supports give those of each support lifted (itself or its image)
LIFT_BASE = np.array([0, 1, 1, 0])
#: a lifted pad more than this [m] below the ground is no lifted pad: at lift-off the pad is at the
#: ground, and the harmonics' fit puts it there to a few newtons over the stiffness (under 1e-5 m)
LIFT_CONSISTENCY = 1e-4


@njit(cache=True)
def lifted_supports(H4, cos, sin, least, lifted, need):
    """Smallest support force ``least`` (c, n) [N] of the items' states on four supports H4 (c, 3, 9)
    at the samples (cos, sin of the slew angles, (n,)), the support lifted there ``lifted`` (c, n)
    (the one with the smallest force where it is negative, else -1), and ``need`` (c, 2): whether
    the statics with S0 (S1) lifted, or their mirror images, are needed for an item (for the support
    lifted and for the one with the second-smallest force, :func:`tipping_measure`'s second guess)."""
    for c in range(H4.shape[0]):
        need[c, 0] = False
        need[c, 1] = False
        for s in range(cos.shape[0]):
            best = np.inf
            second = np.inf
            at = -1
            at2 = -1
            for i in range(4):
                f = H4[c, 0, i] + H4[c, 1, i] * cos[s] + H4[c, 2, i] * sin[s]
                if f < best:
                    second, at2 = best, at
                    best, at = f, i
                elif f < second:
                    second, at2 = f, i
            least[c, s] = best
            if best < 0.0:
                lifted[c, s] = at
                need[c, LIFT_BASE[at]] = True
                need[c, LIFT_BASE[at2]] = True
            else:
                lifted[c, s] = -1


@njit(cache=True, inline="always")
def _on_three(H3, c, a, cs, sn, F, d):
    """The state at one sample with S_a lifted, from H3 (the statics with S0 and S1 lifted; S2 and S3
    as the mirror images: support i at theta1 is support MIRROR[i] at -theta1). Writes F, d; returns
    xi4."""
    b = LIFT_BASE[a]
    sg = 1.0 if a == b else -1.0
    for i in range(4):
        j = i if a == b else MIRROR[i]
        F[i] = H3[c, b, 0, j] + H3[c, b, 1, j] * cs + sg * H3[c, b, 2, j] * sn
        d[i] = H3[c, b, 0, 4 + j] + H3[c, b, 1, 4 + j] * cs + sg * H3[c, b, 2, 4 + j] * sn
    return H3[c, b, 0, 8] + H3[c, b, 1, 8] * cs + sg * H3[c, b, 2, 8] * sn


@njit(cache=True, inline="always")
def _measure(F, d, xi4, a, k_mean, dmax, tmax):
    """(measure [N], reach) of one state: the second-smallest support force (with S_a lifted, a >= 0:
    the smallest of the other three), the validity margin k_mean min(dmax - max |d_i|, dmax (1 -
    |xi4| / tmax)) and, with S_a lifted, the pad's height above the ground k_mean (LIFT_CONSISTENCY -
    d_a), whichever is least; reach = max(max |d_i| / dmax, |xi4| / tmax)."""
    f1 = np.inf
    f2 = np.inf
    for i in range(4):
        if i == a:
            continue
        if F[i] < f1:
            f2 = f1
            f1 = F[i]
        elif F[i] < f2:
            f2 = F[i]
    v = f1 if a >= 0 else f2
    dev = 0.0
    for i in range(4):
        dev = max(dev, abs(d[i]))
    v = min(v, k_mean * min(dmax - dev, dmax * (1.0 - abs(xi4) / tmax)))
    if a >= 0:
        v = min(v, k_mean * (LIFT_CONSISTENCY - d[a]))
    return v, max(dev / dmax, abs(xi4) / tmax)


@njit(cache=True)
def tipping_measure(H4, H3, ok3, cos, sin, lifted, k, dmax, tmax, g, reach):
    """Tipping measure ``g`` (c, n) [N] at the samples (positive: a rest state with fewer than two
    supports lifted): on four supports where none is lifted (``lifted`` = -1), the second-smallest
    support force; else on the other three, from H3 (c, 2, 3, 9), the statics with S0 and with S1
    lifted (``ok3`` (c, 2): whether they were solved), the smallest support force of the three, or the
    lifted pad's height above the ground times the mean stiffness if smaller (a three-support state
    with the pad below the ground is no rest state: on soft ground, heavy loads high up lean the crane
    past a limit point). The support lifted is the one that would pull on four supports, or the one
    with the second-smallest force (the frame's twist may lift that one instead), whichever state is
    better. Either way the validity margin caps it: the mean stiffness of the supports carrying
    [N/m] times min(dmax - max |d_i|, dmax (1 - |xi4| / tmax)), dmax [m], tmax [rad]. -inf where the
    statics on three supports were not solved. ``k`` (4,): the support stiffnesses [N/m] (F = k d on
    a pressed support of the linear law). ``reach`` (c, n): how far the state goes towards the
    validity limits, max(max |d_i| / dmax, |xi4| / tmax): where it is small the statics are nearly
    linear, and their harmonics exact."""
    F4 = np.empty(4)
    F = np.empty(4)
    d = np.empty(4)
    k_all = k[0] + k[1] + k[2] + k[3]
    for c in range(H4.shape[0]):
        for s in range(cos.shape[0]):
            for i in range(4):
                F4[i] = H4[c, 0, i] + H4[c, 1, i] * cos[s] + H4[c, 2, i] * sin[s]
            a = lifted[c, s]
            if a < 0:
                for i in range(4):
                    F[i] = F4[i]
                    d[i] = F[i] / k[i]
                xi4 = H4[c, 0, 8] + H4[c, 1, 8] * cos[s] + H4[c, 2, 8] * sin[s]
                v, r = _measure(F, d, xi4, -1, 0.25 * k_all, dmax, tmax)
            else:
                a2 = -1
                for i in range(4):
                    if i != a and (a2 < 0 or F4[i] < F4[a2]):
                        a2 = i
                v = -np.inf
                r = np.inf
                for cand in (a, a2):
                    if ok3[c, LIFT_BASE[cand]]:
                        xi4 = _on_three(H3, c, cand, cos[s], sin[s], F, d)
                        vc, rc = _measure(F, d, xi4, cand, (k_all - k[cand]) / 3.0, dmax, tmax)
                        if vc > v:
                            v, r = vc, rc
            g[c, s] = v if v == v else -np.inf  # nan (a failed fit): no equilibrium
            reach[c, s] = r if r == r else np.inf


@njit(cache=True)
def exact_measure(P, P3, u, load, dmax, tmax):
    """The tipping measure [N] of :func:`tipping_measure` at the operating values u from the static
    solutions there (no harmonics): P the bilateral parameter vector, P3 (4, len(P)) the vectors with
    S0..S3 removed (their load entries are overwritten with ``load`` [kg]); -inf where no
    equilibrium is found within the model's range."""
    q = np.zeros(5)
    F = np.zeros(4)
    zero = np.zeros(5)
    k_all = 0.0
    for i in range(4):
        k_all += P[eq.P_K + i]
    P[eq.P_MQ] = load
    if not static_state(P, u, q, False, 1e-12, 40, np.inf, MAX_TILT):
        return -np.inf
    eq.support_forces(q, zero, P, F)
    a = -1
    a2 = -1
    for i in range(4):
        if a < 0 or F[i] < F[a]:
            a2 = a
            a = i
        elif a2 < 0 or F[i] < F[a2]:
            a2 = i
    if F[a] >= 0.0:
        v, _ = _measure(F, q[:4], q[4], -1, 0.25 * k_all, dmax, tmax)
        return v
    best = -np.inf
    for cand in (a, a2):  # the support that pulls, then the next
        Pc = P3[cand]
        Pc[eq.P_MQ] = load
        if static_state(Pc, u, q, False, 1e-12, 40, np.inf, MAX_TILT):
            eq.support_forces(q, zero, Pc, F)
            v, _ = _measure(F, q[:4], q[4], cand, (k_all - P[eq.P_K + cand]) / 3.0, dmax, tmax)
            if v > best:
                best = v
    return best
