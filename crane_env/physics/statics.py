"""Static equilibrium of the crane under gravity, compiled (one solver for the model and the
environments).

For frozen operating values u the rest state q = (d0..d3 [m], xi4 [rad]) solves f(q) = 0, the
generalized forces of :func:`crane_env.physics.equations.mass_matrix_and_forces` at zero rates and
accelerations (support springs, frame twist and bearing spring against gravity). The residual is
scaled by the stiffnesses (support k_i [N/m], bearing c_L [N m/rad]) so that it reads in metres
and radians; a support of zero stiffness (removed: the rating's statics on three supports) is scaled
by the mean stiffness of the others.

**Validity of a rest state.** The model holds to support deflections ``|d_i| <= MAX_DEFLECTION``
(0.5 m) and a bearing tilt ``|xi4| <= MAX_TILT`` (0.5 rad); beyond, the integration stops as a
tip-over (:mod:`crane_env.physics.integrators`). A rest state from which a simulation starts must
leave room for the motion: :func:`static_state` accepts only equilibria with ``|d_i| <=
MAX_STATIC_DEFLECTION`` (0.25 m, half the range) and ``|xi4| <= MAX_STATIC_TILT`` (0.25 rad). A
crane that would sink deeper (too soft a ground for its weight) or tilt further (too soft a bearing
for its boom and load) has no valid rest state: the model refuses it rather than fly it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import equations as eq
from .integrators import MAX_DEFLECTION, MAX_TILT

#: largest support deflection |d_i| [m] of a valid rest state (half the model's range MAX_DEFLECTION)
MAX_STATIC_DEFLECTION = 0.5 * MAX_DEFLECTION
#: largest bearing tilt |xi4| [rad] of a valid rest state (half the model's range MAX_TILT)
MAX_STATIC_TILT = 0.5 * MAX_TILT


@njit(cache=True)
def _static_residual(q, u, P, M, f, zq, zu, res):
    eq.mass_matrix_and_forces_call(q, zq, u, zu, zu, P, M, f)
    for i in range(4):
        k = P[eq.P_K + i]
        if k > 0.0:
            res[i] = f[i] / k
        else:  # a removed support: the scale of the others
            k_sum = 0.0
            n = 0
            for j in range(4):
                if P[eq.P_K + j] > 0.0:
                    k_sum += P[eq.P_K + j]
                    n += 1
            res[i] = f[i] * n / k_sum
    res[4] = f[4] / P[eq.P_CL]


@njit(cache=True)
def _newton(P, u, q, tol, max_iter, cold):
    """Newton's method on the scaled residual from the rigid-plate guess (``cold``) or from q; the
    Jacobian is a forward difference of the compiled equations. True when the scaled residual is
    below ``tol`` (q the solution); False when it does not converge, leaves the model's range
    (|xi4| > MAX_TILT) or meets a non-finite value."""
    M = np.empty((5, 5))
    f = np.empty(5)
    zq = np.zeros(5)
    zu = np.zeros(6)
    r0 = np.empty(5)
    r1 = np.empty(5)
    J = np.empty((5, 5))
    qp = np.empty(5)
    if cold:
        # rigid-plate guess: the weight shared equally
        w = 0.0
        for i in range(4):
            w += P[eq.P_K + i]
        mass_guess = 0.0
        eq.mass_matrix_and_forces_call(zq, zq, u, zu, zu, P, M, f)
        for i in range(4):
            mass_guess += f[i]
        for i in range(4):
            q[i] = max(mass_guess, 1.0) / w
        q[4] = 0.0
    for _ in range(max_iter):
        _static_residual(q, u, P, M, f, zq, zu, r0)
        err = 0.0
        for i in range(5):
            err = max(err, abs(r0[i]))
        if not math.isfinite(err):
            return False
        if err < tol:
            return True
        for j in range(5):
            step = 1e-7 if j < 4 else 1e-6
            for i in range(5):
                qp[i] = q[i]
            qp[j] += step
            _static_residual(qp, u, P, M, f, zq, zu, r1)
            for i in range(5):
                J[i, j] = (r1[i] - r0[i]) / step
        dq = np.linalg.solve(J, -r0)
        for i in range(5):
            q[i] += dq[i]
        if abs(q[4]) > MAX_TILT:
            return False
    return False


@njit(cache=True)
def _n_lifted(q):
    n = 0
    for i in range(4):
        if q[i] <= 0.0:
            n += 1
    return n


@njit(cache=True)
def static_state(P, u, q, require_contact=True, tol=1e-12, max_iter=40,
                 max_deflection=MAX_STATIC_DEFLECTION, max_tilt=MAX_STATIC_TILT):
    """Static equilibrium q = (d0..d3, xi4) for frozen operating values u, by Newton's method.

    Starts from the rigid-plate guess (every support pressed, the weight shared equally). With the
    unilateral contact law Newton's method may then cycle between contact states, or end on the
    unstable branch with two supports lifted where one of them still carries (a crane leaning on
    soft ground, just short of tipping): in either case it starts again from the bilateral solution
    (the supports in tension are the lifted ones) and keeps that equilibrium if it has fewer than
    two supports lifted. Writes q and returns True when the scaled residual is below ``tol``, the
    rest state is valid (``|d_i| <= max_deflection`` [m], ``|xi4| <= max_tilt`` [rad]; by default the
    module's limits) and, with ``require_contact``, all four supports are in contact (d > 0); False
    when Newton's method does not converge, leaves the model's range (|xi4| > 0.5 rad), meets a
    non-finite value or ends outside those limits (q then holds the solution found).
    """
    found = _newton(P, u, q, tol, max_iter, True)
    if P[eq.P_BILAT] < 0.5 and (not found or _n_lifted(q) >= 2):
        Pb = P.copy()
        Pb[eq.P_BILAT] = 1.0
        q2 = np.zeros(5)
        if _newton(Pb, u, q2, tol, max_iter, True) and _newton(P, u, q2, tol, max_iter, False):
            if not found or _n_lifted(q2) < 2:
                for i in range(5):
                    q[i] = q2[i]
                found = True
    if not found:
        return False
    for i in range(4):
        if abs(q[i]) > max_deflection:
            return False
    if abs(q[4]) > max_tilt:
        return False
    if require_contact:
        for i in range(4):
            if q[i] <= 0.0:
                return False
    return True


@njit(cache=True)
def rest_state(P, u, q, qs):
    """The rest state ``qs`` (5,) near ``q`` for frozen operating values u: Newton's method from q,
    else :func:`static_state`. True when it is valid with all four supports in contact."""
    for i in range(5):
        qs[i] = q[i]
    if not _newton(P, u, qs, 1e-12, 40, False) or _n_lifted(qs) > 0:
        if not static_state(P, u, qs):
            return False
    return True


@njit(cache=True)
def rest_modes(P, u, q, qs, Phi, omega2, PhiTM):
    """The rest state near ``q`` for frozen operating values u and the crane's small oscillations about
    it: writes the rest state ``qs`` (5,) (Newton's method from q, else :func:`static_state`), the
    mode shapes ``Phi`` (5, 5) (columns, normalised so that Phi^T M Phi = I), their squared angular
    frequencies ``omega2`` (5,) [rad^2/s^2] of the linearised equations K Phi = M Phi diag(omega2),
    with M the mass matrix and K = -df/dq (symmetrised) at qs, and ``PhiTM`` = Phi^T M (the modal
    coordinates of a displacement). True when the rest state is valid with all four supports in
    contact and K is positive definite (every mode oscillates)."""
    if not rest_state(P, u, q, qs):
        return False
    M = np.empty((5, 5))
    Mp = np.empty((5, 5))
    f0 = np.empty(5)
    f1 = np.empty(5)
    zq = np.zeros(5)
    zu = np.zeros(6)
    qp = np.empty(5)
    K = np.empty((5, 5))
    eq.mass_matrix_and_forces_call(qs, zq, u, zu, zu, P, M, f0)
    for j in range(5):
        h = 1e-7 * max(abs(qs[j]), 1e-3)
        for i in range(5):
            qp[i] = qs[i]
        qp[j] += h
        eq.mass_matrix_and_forces_call(qp, zq, u, zu, zu, P, Mp, f1)
        for i in range(5):
            K[i, j] = -(f1[i] - f0[i]) / h
    return normal_modes(M, K, Phi, omega2, PhiTM)


@njit(cache=True)
def normal_modes(M, K, Phi, omega2, PhiTM):
    """The undamped modes of M q'' + K q = 0 (n x n, both symmetrised here): the mode shapes ``Phi``
    (columns, Phi^T M Phi = I), their squared angular frequencies ``omega2`` (ascending) and ``PhiTM``
    = Phi^T M. True when M and K are finite, M's diagonal positive and K positive definite."""
    n = M.shape[0]
    for i in range(n):
        if not (M[i, i] > 0.0 and math.isfinite(M[i, i])):
            return False
        for j in range(n):
            if not (math.isfinite(K[i, j]) and math.isfinite(M[i, j])):
                return False
    L = np.linalg.cholesky(0.5 * (M + M.T))
    Li = np.linalg.inv(L)
    w2, Y = np.linalg.eigh(Li @ (0.5 * (K + K.T)) @ Li.T)
    Z = Li.T @ Y
    ZTM = Z.T @ M
    for j in range(n):
        if not (w2[j] > 0.0):
            return False
        omega2[j] = w2[j]
        for i in range(n):
            Phi[i, j] = Z[i, j]
            PhiTM[j, i] = ZTM[j, i]
    return True


@njit(cache=True)
def modal_amplitudes(x, qs, PhiTM, omega2, A):
    """The amplitudes ``A`` (5,) of the crane's free oscillation about its rest state ``qs`` (the modes
    of :func:`rest_modes`) in state ``x`` = (q, q'): A_m = sqrt(eta_m^2 + eta_m'^2 / omega_m^2) with
    eta = Phi^T M (q - qs). With the drives at rest no mode's amplitude grows (the supports' and the
    bearing's damping only dissipate), so a coordinate stays within sum_m |Phi_jm| A_m of its rest
    value, and the support force k_i (d_i + beta d_i') within k_i sum_m |Phi_im| A_m sqrt(1 +
    beta^2 omega_m^2) of k_i qs_i."""
    for m in range(5):
        eta = 0.0
        etad = 0.0
        for i in range(5):
            eta += PhiTM[m, i] * (x[i] - qs[i])
            etad += PhiTM[m, i] * x[5 + i]
        A[m] = math.sqrt(eta * eta + etad * etad / omega2[m])
