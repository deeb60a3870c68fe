"""Static equilibrium of the crane under gravity, compiled (one solver for the model and the
environments).

For frozen operating values u the rest state q = (d0..d3 [m], xi4 [rad]) solves f(q) = 0, the
generalized forces of :func:`crane_env.physics.equations.mass_matrix_and_forces` at zero rates and
accelerations (support springs, frame twist and bearing spring against gravity). The residual is
scaled by the stiffnesses (support k_i [N/m], bearing c_L [N m/rad]) so that it reads in metres
and radians.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import equations as eq


@njit(cache=True)
def _static_residual(q, u, P, scratch, M, f, zq, zu, res):
    eq.mass_matrix_and_forces_call(q, zq, u, zu, zu, P, M, f, scratch)
    for i in range(4):
        res[i] = f[i] / P[eq.P_K + i]
    res[4] = f[4] / P[eq.P_CL]


@njit(cache=True)
def static_state(P, u, q, require_contact=True, tol=1e-12, max_iter=40):
    """Static equilibrium q = (d0..d3, xi4) for frozen operating values u, by Newton's method.

    Starts from the rigid-plate guess; the Jacobian is a forward difference of the compiled
    equations. Writes q and returns True when the scaled residual is below ``tol`` (and, with
    ``require_contact``, all four supports are in contact, d > 0); False when Newton's method does
    not converge, leaves the model's range (|xi4| > 0.5 rad) or meets a non-finite value.
    """
    scratch = eq.make_scratch()
    M = np.empty((5, 5))
    f = np.empty(5)
    zq = np.zeros(5)
    zu = np.zeros(6)
    r0 = np.empty(5)
    r1 = np.empty(5)
    J = np.empty((5, 5))
    qp = np.empty(5)
    # rigid-plate guess: the weight shared equally
    w = 0.0
    for i in range(4):
        w += P[eq.P_K + i]
    mass_guess = 0.0
    eq.mass_matrix_and_forces_call(zq, zq, u, zu, zu, P, M, f, scratch)
    for i in range(4):
        mass_guess += f[i]
    for i in range(4):
        q[i] = max(mass_guess, 1.0) / w
    q[4] = 0.0
    for _ in range(max_iter):
        _static_residual(q, u, P, scratch, M, f, zq, zu, r0)
        err = 0.0
        for i in range(5):
            err = max(err, abs(r0[i]))
        if not math.isfinite(err):
            return False
        if err < tol:
            if require_contact:
                for i in range(4):
                    if q[i] <= 0.0:
                        return False
            return True
        for j in range(5):
            step = 1e-7 if j < 4 else 1e-6
            for i in range(5):
                qp[i] = q[i]
            qp[j] += step
            _static_residual(qp, u, P, scratch, M, f, zq, zu, r1)
            for i in range(5):
                J[i, j] = (r1[i] - r0[i]) / step
        dq = np.linalg.solve(J, -r0)
        for i in range(5):
            q[i] += dq[i]
        if abs(q[4]) > 0.5:
            return False
    return False
