"""Fixed-step integration of the ten first-order equations (the paper's eq. 7), compiled with numba.

State ``x = (d0, d1, d2, d3, xi4, d0', d1', d2', d3', xi4')``. The scheme is the classical
fourth-order Runge-Kutta method at a fixed substep ``h``, chosen automatically as a whole fraction
of a period with ``rate_max h <= 2`` (the crane's fastest eigenvalue, damping included: RK4's stability
region holds |lambda h| <= 2.62; :mod:`crane_env.physics.substeps`):
with the default data (frame twist near 25 Hz) 8 substeps of 12.5 ms per 0.1 s, accurate to about
5e-5 of the response against ``solve_ivp`` (``benchmarks/bench_model.py``). Any count works:
:func:`work_size` sizes the work array of :func:`step_period` for it.

The operating values enter through a table of (u, u', u'') at the RK4 stage times t, t + h/2,
t + h of every substep: rows ``2k, 2k+1, 2k+2`` belong to substep ``k``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .equations import (
    accelerations_trig,
    ground_deflection,
    kinematics_trig_th,
    support_forces,
)
from .layout import Layout

OK = 0
NOT_SPD = 1
DIVERGED = 2
WORK_TOO_SMALL = 3
#: |d_i| above this [m] or |xi4| above MAX_TILT [rad] counts as divergence (the model's
#: linearised chassis kinematics are meaningless there; a real crane has long tipped over).
MAX_DEFLECTION = 0.5
MAX_TILT = 0.5
#: |phi_t|, |phi_r| above this [rad] leave the seven-DOF model's range (its two swing angles are a
#: gimbal, singular at phi_r = +-pi/2; a load swung this far has long hit the boom)
MAX_SWING = 1.2

#: numba options of the hot-path kernels that take arrays but neither allocate nor return one: no
#: reference counting. With it, numba's runtime (NRT) increments and decrements an atomic counter
#: of the work array for every view and every array argument of an inlined call that its pruning
#: pass cannot pair up, a few dozen per evaluation of the equations of motion: about a third of a
#: control period (benchmarks/README.md "Where a control period goes"). Arithmetic is untouched,
#: so results are the same to the last bit. A kernel compiled so cannot allocate (numba refuses to
#: compile ``np.empty`` there), and must never return an array to a caller that counts references.
NO_REFCOUNT = {"_nrt": False}


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _rk4_substep(x, U, k, h, P, M, f, qdd, K, xt, th):
    """Advance x in place by one RK4 substep using table rows 2k, 2k+1, 2k+2. Returns status.

    The four stages run in one loop so that the (inlined) equations of motion are compiled once
    and no array arguments are passed per evaluation. ``th`` (12 values) holds cos, sin of theta1 and
    of theta2 at the substep's three rows, computed once per row (rows 2k + 1 and 2k + 2 here; row 2k
    is the previous substep's last, so the substeps of one table must come in order k = 0, 1, ...
    with the same ``th``).
    """
    for r in range(3):
        if r == 0 and k > 0:
            for j in range(4):
                th[j] = th[8 + j]
            continue
        row = 2 * k + r
        th[4 * r] = np.cos(U[row, 0])
        th[4 * r + 1] = np.sin(U[row, 0])
        th[4 * r + 2] = np.cos(U[row, 1])
        th[4 * r + 3] = np.sin(U[row, 1])
    for st in range(4):
        if st == 0:
            for i in range(10):
                xt[i] = x[i]
        else:
            c = h if st == 3 else 0.5 * h
            for i in range(10):
                xt[i] = x[i] + c * K[st - 1, i]
        r = 0 if st == 0 else (2 if st == 3 else 1)
        row = 2 * k + r
        trig = kinematics_trig_th(xt[:5], P, th[4 * r], th[4 * r + 1], th[4 * r + 2], th[4 * r + 3])
        if not accelerations_trig(xt[:5], xt[5:], U[row, 0:6], U[row, 6:12], U[row, 12:18], P, M, f, qdd, trig):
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


@njit(cache=True, error_model="numpy")
def integrate_table(x0, U, P, h, n_steps, X):
    """Integrate n_steps RK4 substeps from x0 with the stage table U (2 n_steps + 1 rows, 18 cols).

    Writes the state after every substep into X (n_steps + 1 rows, row 0 = x0). Returns
    (status, index of the failing substep or -1); on failure row k + 1 holds the offending state.
    """
    M = np.empty((5, 5))
    f = np.empty(5)
    qdd = np.empty(5)
    K = np.empty((4, 10))
    xt = np.empty(10)
    th = np.empty(12)
    x = x0.copy()
    X[0, :] = x
    for k in range(n_steps):
        st = _rk4_substep(x, U, k, h, P, M, f, qdd, K, xt, th)
        X[k + 1, :] = x
        if st != OK:
            return st, k
    return OK, -1


@njit(cache=True, **NO_REFCOUNT)
def constant_acceleration_table(u0, ud0, udd, h, n_sub, U):
    """Stage table for operating values moving with constant acceleration ``udd`` over the period."""
    for r in range(2 * n_sub + 1):
        t = 0.5 * h * r
        for j in range(6):
            U[r, j] = u0[j] + ud0[j] * t + 0.5 * udd[j] * t * t
            U[r, 6 + j] = ud0[j] + udd[j] * t
            U[r, 12 + j] = udd[j]


#: Layout of the flat work array of :func:`step_period`: the integrator's
#: own arrays, then the stage table, whose length depends on the substep count (so the table
#: comes last and :func:`work_size` sizes it for any count). One work array per crane, reused
#: across calls: no allocation on the hot path.
WORK_LAYOUT = Layout("work")
W_M = WORK_LAYOUT.field(25)  # mass matrix (5x5)
W_F = WORK_LAYOUT.field(5)  # generalized forces
W_QDD = WORK_LAYOUT.field(5)  # accelerations
W_K = WORK_LAYOUT.field(40)  # RK4 stage derivatives (4x10)
W_XT = WORK_LAYOUT.field(10)  # stage state
W_XI = WORK_LAYOUT.field(4)  # ground deflections [m]
W_FEND = WORK_LAYOUT.field(4)  # support forces at the end of the period [N]
W_TH = WORK_LAYOUT.field(12)  # cos, sin of theta1 and theta2 at a substep's three table rows
#: offset of the stage table ((2 n_sub + 1) rows of 18: u, u', u'')
W_TABLE = WORK_LAYOUT.seal(globals(), "W_")
TABLE_COLS = 18

#: Layout of the diagnostics ``diag`` that :func:`step_period` fills
DIAG_LAYOUT = Layout("diag")
D_MIN_XI = DIAG_LAYOUT.field(4)  # min xi0..xi3 over the substep ends [m]
D_MAX_TILT = DIAG_LAYOUT.field()  # max |xi4| over the substep ends [rad]
D_FORCE = DIAG_LAYOUT.field(4)  # support forces F0..F3 at the end of the period [N]
D_LIFTED = DIAG_LAYOUT.field()  # most supports lifted (xi <= 0) at the same substep end
DIAG_SIZE = DIAG_LAYOUT.seal(globals(), "D_")


@njit(cache=True, inline="always")
def work_size(n_sub):
    """Length of a work array for :func:`step_period` with ``n_sub`` substeps per period."""
    return W_TABLE + (2 * n_sub + 1) * TABLE_COLS


def make_work(n_sub: int = 64) -> np.ndarray:
    """Work array for :func:`step_period` with up to ``n_sub`` substeps (one per crane; reuse it)."""
    return np.zeros(work_size(int(n_sub)))


@njit(cache=True, inline="always")
def _views(work):
    return (work[W_M : W_M + 25].reshape((5, 5)), work[W_F : W_F + 5],
            work[W_QDD : W_QDD + 5], work[W_K : W_K + 40].reshape((4, 10)), work[W_XT : W_XT + 10],
            work[W_XI : W_XI + 4], work[W_FEND : W_FEND + 4], work[W_TH : W_TH + 12])


@njit(cache=True, inline="always", **NO_REFCOUNT)
def start_diagnostics(diag):
    """Reset the period's diagnostics ``diag`` (layout ``D_*``) before its first substep."""
    for i in range(4):
        diag[D_MIN_XI + i] = np.inf
    diag[D_MAX_TILT] = 0.0
    diag[D_LIFTED] = 0.0


@njit(cache=True, inline="always", **NO_REFCOUNT)
def record_substep(x, P, xi, diag):
    """Fold the state ``x`` (d0..d3, xi4 first) at a substep's end into the period's diagnostics
    ``diag``: least xi0..xi3, most |xi4|, most supports lifted at once (``xi``: scratch (4,))."""
    ground_deflection(x[:5], P, xi)
    lifted = 0
    for i in range(4):
        if xi[i] < diag[D_MIN_XI + i]:
            diag[D_MIN_XI + i] = xi[i]
        if xi[i] <= 0.0:
            lifted += 1
    if lifted > diag[D_LIFTED]:
        diag[D_LIFTED] = lifted
    if abs(x[4]) > diag[D_MAX_TILT]:
        diag[D_MAX_TILT] = abs(x[4])


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def step_period(x, u0, ud0, udd, P, h, n_sub, work, diag):
    """Advance x in place over one control period of ``n_sub`` RK4 substeps of ``h`` [s], the
    operating values moving with constant acceleration ``udd`` from (u0, ud0). The environments'
    hot path; callable from other numba functions (e.g. a batched loop over cranes).

    ``work``: from :func:`make_work` for at least ``n_sub`` substeps (a shorter one is refused with
    status ``WORK_TOO_SMALL``, nothing written). ``diag`` (layout ``D_*``, ``DIAG_SIZE``) receives
    the minimum xi0..xi3 [m] over the substep ends, the maximum |xi4| [rad], the support forces
    F0..F3 [N] at the end of the period and the largest number of supports lifted (xi <= 0) at the
    same substep end. Returns (status, failing substep or -1); status 0 ok, 1 mass matrix not SPD,
    2 diverged, 3 work array too small.
    """
    if work.shape[0] < work_size(n_sub):
        return WORK_TOO_SMALL, -1
    U = work[W_TABLE : W_TABLE + (2 * n_sub + 1) * TABLE_COLS].reshape((2 * n_sub + 1, TABLE_COLS))
    constant_acceleration_table(u0, ud0, udd, h, n_sub, U)
    M, f, qdd, K, xt, xi, F, th = _views(work)
    start_diagnostics(diag)
    for k in range(n_sub):
        st = _rk4_substep(x, U, k, h, P, M, f, qdd, K, xt, th)
        if st != OK:
            return st, k
        record_substep(x, P, xi, diag)
    support_forces(x[:5], x[5:], P, F)
    for i in range(4):
        diag[D_FORCE + i] = F[i]
    return OK, -1


@njit(cache=True)
def observe_many(X, P, XI, F):
    """Ground deflections xi0..xi3 and support forces for every row of a state history X."""
    for r in range(X.shape[0]):
        ground_deflection(X[r, :5], P, XI[r])
        support_forces(X[r, :5], X[r, 5:], P, F[r])
