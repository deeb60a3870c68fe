"""Fixed-step integration of the ten first-order equations (the paper's eq. 7), compiled with numba.

State ``x = (d0, d1, d2, d3, xi4, d0', d1', d2', d3', xi4')``. The scheme is the classical
fourth-order Runge-Kutta method at a fixed substep ``h``. ``CraneModel`` picks it as the largest
divisor of the 0.1 s control period with ``omega_max h <= 2`` (RK4 is stable up to 2.83): with the
default data (frame twist near 25 Hz) 8 substeps of 12.5 ms, accurate to about 5e-5 of the
response against ``solve_ivp`` (``benchmarks/bench_model.py``).

The operating values enter through a table of (u, u', u'') at the RK4 stage times t, t + h/2,
t + h of every substep: rows ``2k, 2k+1, 2k+2`` belong to substep ``k``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .equations import accelerations, ground_deflection, make_scratch, support_forces

OK = 0
NOT_SPD = 1
DIVERGED = 2
#: |d_i| above this [m] or |xi4| above MAX_TILT [rad] counts as divergence (the model's
#: linearised chassis kinematics are meaningless there; a real crane has long tipped over).
MAX_DEFLECTION = 0.5
MAX_TILT = 0.5


@njit(cache=True)
def _rk4_substep(x, U, k, h, P, scratch, M, f, qdd, K, xt):
    """Advance x in place by one RK4 substep using table rows 2k, 2k+1, 2k+2. Returns status.

    The four stages run in one loop so that the (inlined) equations of motion are compiled once
    and no array arguments are passed per evaluation.
    """
    for st in range(4):
        if st == 0:
            for i in range(10):
                xt[i] = x[i]
        else:
            c = h if st == 3 else 0.5 * h
            for i in range(10):
                xt[i] = x[i] + c * K[st - 1, i]
        row = 2 * k + (0 if st == 0 else (2 if st == 3 else 1))
        if not accelerations(xt[:5], xt[5:], U[row, 0:6], U[row, 6:12], U[row, 12:18], P,
                             scratch, M, f, qdd):
            return NOT_SPD
        for i in range(5):
            K[st, i] = xt[5 + i]
            K[st, 5 + i] = qdd[i]
    for i in range(10):
        x[i] += h / 6.0 * (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i])
    for i in range(10):
        if not np.isfinite(x[i]):
            return DIVERGED
    for i in range(4):
        if abs(x[i]) > MAX_DEFLECTION:
            return DIVERGED
    if abs(x[4]) > MAX_TILT:
        return DIVERGED
    return OK


@njit(cache=True)
def integrate_table(x0, U, P, h, n_steps, X):
    """Integrate n_steps RK4 substeps from x0 with the stage table U (2 n_steps + 1 rows, 18 cols).

    Writes the state after every substep into X (n_steps + 1 rows, row 0 = x0). Returns
    (status, index of the failing substep or -1); on failure row k + 1 holds the offending state.
    """
    scratch = make_scratch()
    M = np.empty((5, 5))
    f = np.empty(5)
    qdd = np.empty(5)
    K = np.empty((4, 10))
    xt = np.empty(10)
    x = x0.copy()
    X[0, :] = x
    for k in range(n_steps):
        st = _rk4_substep(x, U, k, h, P, scratch, M, f, qdd, K, xt)
        X[k + 1, :] = x
        if st != OK:
            return st, k
    return OK, -1


@njit(cache=True)
def constant_acceleration_table(u0, ud0, udd, h, n_sub, U):
    """Stage table for operating values moving with constant acceleration ``udd`` over the period."""
    for r in range(2 * n_sub + 1):
        t = 0.5 * h * r
        for j in range(6):
            U[r, j] = u0[j] + ud0[j] * t + 0.5 * udd[j] * t * t
            U[r, 6 + j] = ud0[j] + udd[j] * t
            U[r, 12 + j] = udd[j]


#: Layout of the flat work array of :func:`step_period`: the stage table, then the kernels'
#: scratch (see :func:`_views`). One work array per crane, reused across calls: no allocation
#: on the hot path.
MAX_SUB = 64
_TABLE = (2 * MAX_SUB + 1) * 18
_SCRATCH = 5 * 15 + 27 + 60 + 100 + 10 + 4 + 25 + 25 + 5 + 5 + 40 + 10 + 4 + 4
WORK_SIZE = _TABLE + _SCRATCH


DIAG_SIZE = 10


def make_work() -> np.ndarray:
    """Work array for :func:`step_period` (one per crane; reuse it across calls)."""
    return np.zeros(WORK_SIZE)


@njit(cache=True, inline="always")
def _views(work):
    o = _TABLE
    pos = work[o : o + 15].reshape((5, 3))
    vel = work[o + 15 : o + 30].reshape((5, 3))
    omg = work[o + 30 : o + 45].reshape((5, 3))
    ab = work[o + 45 : o + 60].reshape((5, 3))
    alb = work[o + 60 : o + 75].reshape((5, 3))
    o += 75
    ax = work[o : o + 27].reshape((9, 3))
    o += 27
    Vs = work[o : o + 60].reshape((10, 6))
    o += 60
    My = work[o : o + 100].reshape((10, 10))
    o += 100
    fy = work[o : o + 10]
    o += 10
    F = work[o : o + 4]
    o += 4
    L = work[o : o + 25].reshape((5, 5))
    o += 25
    M = work[o : o + 25].reshape((5, 5))
    o += 25
    f = work[o : o + 5]
    o += 5
    qdd = work[o : o + 5]
    o += 5
    K = work[o : o + 40].reshape((4, 10))
    o += 40
    xt = work[o : o + 10]
    o += 10
    xi = work[o : o + 4]
    o += 4
    Fend = work[o : o + 4]
    return (pos, vel, omg, ab, alb, ax, Vs, My, fy, F, L), M, f, qdd, K, xt, xi, Fend


@njit(cache=True)
def step_period(x, u0, ud0, udd, P, h, n_sub, work, diag):
    """Advance x in place over one control period of ``n_sub`` RK4 substeps of ``h`` [s], the
    operating values moving with constant acceleration ``udd`` from (u0, ud0). The environments'
    hot path; callable from other numba functions (e.g. a batched loop over cranes).

    ``work``: from :func:`make_work` (``n_sub <= MAX_SUB``). ``diag`` (length ``DIAG_SIZE`` = 10)
    receives (min xi0..xi3 [m] over the substep ends, max |xi4| [rad], support forces F0..F3 [N] at
    the end of the period, the largest number of supports lifted (xi <= 0) at the same substep
    end). Returns (status, failing substep or -1); status 0 ok, 1 mass matrix not SPD, 2 diverged.
    """
    U = work[: (2 * n_sub + 1) * 18].reshape((2 * n_sub + 1, 18))
    constant_acceleration_table(u0, ud0, udd, h, n_sub, U)
    scratch, M, f, qdd, K, xt, xi, F = _views(work)
    for i in range(4):
        diag[i] = np.inf
    diag[4] = 0.0
    diag[9] = 0.0
    for k in range(n_sub):
        st = _rk4_substep(x, U, k, h, P, scratch, M, f, qdd, K, xt)
        if st != OK:
            return st, k
        ground_deflection(x[:5], P, xi)
        lifted = 0
        for i in range(4):
            if xi[i] < diag[i]:
                diag[i] = xi[i]
            if xi[i] <= 0.0:
                lifted += 1
        if lifted > diag[9]:
            diag[9] = lifted
        if abs(x[4]) > diag[4]:
            diag[4] = abs(x[4])
    support_forces(x[:5], x[5:], P, F)
    for i in range(4):
        diag[5 + i] = F[i]
    return OK, -1


@njit(cache=True)
def observe_many(X, P, XI, F):
    """Ground deflections xi0..xi3 and support forces for every row of a state history X."""
    for r in range(X.shape[0]):
        ground_deflection(X[r, :5], P, XI[r])
        support_forces(X[r, :5], X[r, 5:], P, F[r])
