"""Fixed-step integration of the equations of motion (the paper's eq. 7), compiled with numba: one
RK4, written once, for every model and for any number of cranes at a time.

State ``x = (q, q')``: for the five-DOF crane ``q = (d0, d1, d2, d3, xi4)``; a model generated from
another declaration has its own coordinates (the seven-DOF crane, :mod:`crane_env.physics.sway`,
adds the load's two swing angles). The scheme is the classical fourth-order Runge-Kutta method at
a fixed substep ``h``, chosen automatically as a whole fraction of a period with ``rate_max h <= 2``
(the crane's fastest eigenvalue, damping included: RK4's stability region holds |lambda h| <= 2.62;
:mod:`crane_env.physics.substeps`): with the default data (frame twist near 25 Hz) 8 substeps of
12.5 ms per 0.1 s, accurate to about 5e-5 of the response against ``solve_ivp``
(``benchmarks/bench_model.py``).

**One RK4, lanes of cranes.** :func:`rk4_lanes` advances ``lanes`` cranes of one model together
over ``n_sub`` substeps: every quantity of a substep (state, stage state, stage derivatives,
operating values, parameters, mass matrix and forces) is a row of ``lanes`` values, one per crane, in
one flat lane work array (rows :func:`lane_rows`), and every step of the integration is a loop over
the cranes with the crane index innermost. The model enters as three compiled functions (its
generated kernel ``equations_trig``, its linear solve, and the same evaluation compiled on its own
for a lane beyond the small angles' series) and its sizes. One crane's period
(:func:`step_period`, :func:`integrate_table`) is one lane; a block of cranes
(:func:`crane_env.physics.batch.step_period_block`) is eight, which the compiler turns into SIMD
instructions. Both run the same source, so a crane's results are the same to the last bit whichever
way it is integrated.

Per substep ``k`` the operating values (u, u', u'') and the cosines and sines of the slew and luffing
angles are taken at the stage times t, t + h/2, t + h (rows ``2k, 2k+1, 2k+2`` of a table of the
period; the stages use rows 2k, 2k+1, 2k+1, 2k+2): from a constant acceleration over the period
(:func:`step_period`) or from a given table (:func:`integrate_table`). The cosines and sines of
the small angles (chassis roll and pitch, bearing tilt) are the Taylor series of
:func:`~crane_env.physics.equations.small_cos_sin`, arithmetic like the rest; a lane where one of
them is beyond ``SMALL_ANGLE`` has that stage evaluated again with
:func:`~crane_env.physics.equations.cos_sin` (libm's cosine and sine there).

LLVM vectorises only a loop it has not unrolled, and it unrolls every small loop over a block's 8
cranes into scalar code: so everything a stage computes per crane (stage state, the series, the
equations, the solve, RK4's running sum of the stage derivatives) is in one loop over the cranes,
with no branch that reads memory: the first stage's state is ``x + c k`` with ``k = -0.0``, which
leaves every ``x`` as it is, and RK4's combination ``k1 + 2 k2 + 2 k3 + k4`` is summed stage by stage
in this order from -0.0 (``benchmarks/README.md``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from . import _numba_compat
from .equations import (
    N_Q,
    P_CP,
    SMALL_ANGLE,
    accelerations_call,
    chassis_angles,
    ground_deflection,
    small_cos_sin,
    solve_spd5,
    support_forces,
)
from .generated.truck_crane import equations_trig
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
#: gimbal, singular at phi_r = +-pi/2; a load swung this far has long hit the boom); every coordinate
#: after xi4 of a generated model is checked against it
MAX_SWING = 1.2

#: numba options of the hot-path kernels that take arrays but neither allocate nor return one: no
#: reference counting. With it, numba's runtime (NRT) increments and decrements an atomic counter
#: of the work array for every view and every array argument of an inlined call that its pruning
#: pass cannot pair up, a few dozen per evaluation of the equations of motion: about a third of a
#: control period (benchmarks/README.md "Where a control period goes"). Arithmetic is untouched,
#: so results are the same to the last bit. A kernel compiled so cannot allocate (numba refuses to
#: compile ``np.empty`` there), and must never return an array to a caller that counts references.
NO_REFCOUNT = {"_nrt": False}

#: columns of a row of the operating values' table: u, u', u'' (6 each)
TABLE_COLS = 18

#: Layout of the diagnostics ``diag`` that :func:`step_period` fills
DIAG_LAYOUT = Layout("diag")
D_MIN_XI = DIAG_LAYOUT.field(4)  # min xi0..xi3 over the substep ends [m]
D_MAX_TILT = DIAG_LAYOUT.field()  # max |xi4| over the substep ends [rad]
D_FORCE = DIAG_LAYOUT.field(4)  # support forces F0..F3 at the end of the period [N]
D_LIFTED = DIAG_LAYOUT.field()  # most supports lifted (xi <= 0) at the same substep end
DIAG_SIZE = DIAG_LAYOUT.seal(globals(), "D_")


class LaneRows(NamedTuple):
    """Where the rows of a lane work array start (in rows; a row is ``lanes`` values, crane index
    innermost) for a model of ``n_q`` coordinates whose equations read the first ``n_p`` entries of
    the parameter vector: "in" rows the caller fills, "out" rows it reads, the others scratch."""

    n_q: int
    n_p: int
    lanes: int
    X: int  #: in/out: the state (q, q'), 2 n_q rows
    U0: int  #: in: the operating values at the start of the period
    UD0: int  #: in: their rates
    UDD: int  #: in: their (constant) accelerations over the period
    P: int  #: in: the parameter vector's first n_p entries
    DIAG: int  #: out: the diagnostics (``D_*``)
    STATUS: int  #: out: OK, or the status of the substep that failed (the lane stays as it failed)
    FAILED_AT: int  #: out: the failing substep, -1 if none
    XT: int  #: the stage state
    KL: int  #: the last stage's derivatives (-0.0 before a substep's first stage)
    KA: int  #: RK4's sum k1 + 2 k2 + 2 k3 + k4 of the stages so far (from -0.0)
    KAP: int  #: the sum before the stage
    UR: int  #: the operating values at the substep's three table rows (3 x (u, u', u''))
    TH: int  #: cos, sin of theta1 and of theta2 at the substep's three table rows
    M: int  #: mass matrix (n_q x n_q)
    F: int  #: generalized forces
    QDD: int  #: accelerations
    XI: int  #: ground deflections
    STF: int  #: 1.0 where the stage's mass matrix was not positive definite
    BIG: int  #: 1.0 where one of the stage's small angles is beyond SMALL_ANGLE
    LANE: int  #: one crane's contiguous arrays for the stage evaluated again (``lane_arrays``)
    size: int  #: length of the lane work array (values)


def lane_layout(n_q: int, n_p: int, lanes: int) -> Layout:
    """The rows of a lane work array for ``lanes`` cranes of a model of ``n_q`` coordinates reading
    ``n_p`` parameters, as a sealed :class:`~crane_env.physics.layout.Layout` (field lengths in rows;
    the names those of :class:`LaneRows`)."""
    nx = 2 * n_q
    lane_size = nx + TABLE_COLS + n_p + n_q * n_q + 2 * n_q  # q, q', u, u', u'', P, M, f, q''
    lengths = {"X": nx, "U0": 6, "UD0": 6, "UDD": 6, "P": n_p, "DIAG": DIAG_SIZE, "STATUS": 1, "FAILED_AT": 1,
               "XT": nx, "KL": nx, "KA": nx, "KAP": nx, "UR": 3 * TABLE_COLS, "TH": 12, "M": n_q * n_q, "F": n_q,
               "QDD": n_q, "XI": 4, "STF": 1, "BIG": 1, "LANE": -(-lane_size // lanes)}
    layout = Layout(f"lane rows ({n_q} coordinates, {lanes} lanes)")
    layout.seal({name: layout.field(n) for name, n in lengths.items()}, "")
    return layout


def lane_rows(n_q: int, n_p: int, lanes: int) -> LaneRows:
    """The rows of a lane work array (:class:`LaneRows`, :func:`lane_layout`)."""
    layout = lane_layout(n_q, n_p, lanes)
    return LaneRows(n_q, n_p, lanes, **{f.name: f.offset for f in layout.fields}, size=layout.size * lanes)


#: ``_view(bw, offset, shape)``: a C-contiguous float64 view of ``shape`` on the 1-D array ``bw``
#: starting at element ``offset`` (the caller keeps it inside ``bw``; the layouts are sized so).
#: Fast path: numba's internals, without the clamping of slice bounds that keeps LLVM from telling
#: the rows apart and vectorising; fallback: public slicing, the same elements
#: (:mod:`crane_env.physics._numba_compat`, which says which is used)
_view = _numba_compat.view


@njit(cache=True, inline="always")
def rows_of(bw, R, row, n):
    """Rows ``row .. row + n`` of the lane work array ``bw`` (rows ``R``) as an (n, lanes) array."""
    return _view(bw, row * R.lanes, (n, R.lanes))


@njit(cache=True, inline="always")
def _lane_arrays(bw, R):
    """One crane's contiguous q, q', u, u', u'', P, M, f, q'' in rows ``R.LANE`` of ``bw``."""
    n, o = R.n_q, R.LANE * R.lanes
    return (_view(bw, o, (n,)), _view(bw, o + n, (n,)), _view(bw, o + 2 * n, (6,)), _view(bw, o + 2 * n + 6, (6,)),
            _view(bw, o + 2 * n + 12, (6,)), _view(bw, o + 2 * n + 18, (R.n_p,)),
            _view(bw, o + 2 * n + 18 + R.n_p, (n, n)), _view(bw, o + 2 * n + 18 + R.n_p + n * n, (n,)),
            _view(bw, o + 3 * n + 18 + R.n_p + n * n, (n,)))


@njit(cache=True, inline="always", **NO_REFCOUNT)
def _stage_again(evaluate, bw, R, c, XT, UR, ro, PB, MM, FF, QDD):
    """The stage's evaluation of lane ``c`` again with ``evaluate`` (the model's equations and solve
    compiled on their own, taking libm's cosine and sine of a small angle beyond SMALL_ANGLE): the
    lane's stage state, operating values (row ``ro`` of ``UR``) and parameters copied into contiguous
    arrays, M, f and q'' written back. Returns whether the mass matrix was positive definite."""
    q, qd, u, ud, udd, P, M, f, qdd = _lane_arrays(bw, R)
    n = R.n_q
    for i in range(n):
        q[i] = XT[i, c]
        qd[i] = XT[n + i, c]
    for j in range(6):
        u[j] = UR[ro + j, c]
        ud[j] = UR[ro + 6 + j, c]
        udd[j] = UR[ro + 12 + j, c]
    for j in range(R.n_p):
        P[j] = PB[j, c]
    ok = evaluate(q, qd, u, ud, udd, P, M, f, qdd)
    for i in range(n):
        for j in range(n):
            MM[i, j, c] = M[i, j]
        FF[i, c] = f[i]
        QDD[i, c] = qdd[i]
    return ok


@njit(cache=True, inline="always", error_model="numpy", **NO_REFCOUNT)
def rk4_lanes(equations, solve, evaluate, R, bw, nb, n_sub, h, table, from_table, hist, to_hist):
    """Advance the first ``nb`` (1 to ``R.lanes``) cranes of the lane work array ``bw`` (rows ``R``,
    :func:`lane_rows`) over ``n_sub`` RK4 substeps of ``h`` [s]. The model: ``equations(q, qd, u, ud,
    udd, P, M, f, trig)`` its generated kernel (M q'' = f, given the cosines and sines of alpha_B,
    beta_B, theta1, xi4, theta2), ``solve(M, f, qdd)`` its linear solve (False where M is not
    positive definite), ``evaluate(q, qd, u, ud, udd, P, M, f, qdd)`` both compiled on their own with
    :func:`~crane_env.physics.equations.cos_sin` for the small angles (a lane beyond the series). The
    model is a truck crane's: its first five coordinates are d0..d3 and xi4 (the small angles, the
    divergence test and the diagnostics read them, and the parameters up to ``P_CP``), any further
    ones angles bounded by ``MAX_SWING``.

    The operating values at the stage times come from the rows "in" (a constant acceleration) or,
    with ``from_table`` True (one lane), from rows ``2k .. 2k + 2`` of ``table``. With ``to_hist``
    True (one lane) the state after every substep is written into row ``k + 1`` of ``hist``. A crane's
    period stops at its first failing substep: status NOT_SPD leaves its state as it was before that
    substep, DIVERGED (not finite, or out of the model's range) as it was after it; the diagnostics
    hold the substeps before it, the support forces are not written. Returns the number of cranes
    that failed; each crane's status and failing substep in rows ``R.STATUS``, ``R.FAILED_AT``."""
    n_q, L = R.n_q, R.lanes
    nx = 2 * n_q
    X = rows_of(bw, R, R.X, nx)
    U0 = rows_of(bw, R, R.U0, 6)
    UD0 = rows_of(bw, R, R.UD0, 6)
    UDD = rows_of(bw, R, R.UDD, 6)
    PB = rows_of(bw, R, R.P, R.n_p)
    DG = rows_of(bw, R, R.DIAG, DIAG_SIZE)
    ST = _view(bw, R.STATUS * L, (L,))
    FK = _view(bw, R.FAILED_AT * L, (L,))
    XT = rows_of(bw, R, R.XT, nx)
    KL = rows_of(bw, R, R.KL, nx)
    KA = rows_of(bw, R, R.KA, nx)
    KAP = rows_of(bw, R, R.KAP, nx)
    UR = rows_of(bw, R, R.UR, 3 * TABLE_COLS)
    TH = rows_of(bw, R, R.TH, 12)
    MM = _view(bw, R.M * L, (n_q, n_q, L))
    FF = rows_of(bw, R, R.F, n_q)
    QDD = rows_of(bw, R, R.QDD, n_q)
    XI = rows_of(bw, R, R.XI, 4)
    STF = _view(bw, R.STF * L, (L,))
    BIG = _view(bw, R.BIG * L, (L,))
    # the lanes beyond nb compute a copy of the first crane (discarded): every loop below runs over
    # all lanes, whole SIMD vectors, no scalar remainder (which costs some 2.5 times a lane)
    for c in range(nb, L):
        for i in range(nx):
            X[i, c] = X[i, 0]
        for j in range(6):
            U0[j, c] = U0[j, 0]
            UD0[j, c] = UD0[j, 0]
            UDD[j, c] = UDD[j, 0]
        for j in range(R.n_p):
            PB[j, c] = PB[j, 0]
    for c in range(L):
        for i in range(4):
            DG[D_MIN_XI + i, c] = np.inf
        DG[D_MAX_TILT, c] = 0.0
        DG[D_LIFTED, c] = 0.0
        ST[c] = OK
        FK[c] = -1.0
    live = nb
    for k in range(n_sub):
        if live == 0:
            break
        # the operating values and the cosines and sines of theta1 and theta2 at the table rows 2k,
        # 2k+1, 2k+2 (row 2k is the previous substep's last)
        for c in range(L):
            for r in range(3):
                if r == 0 and k > 0:
                    for j in range(TABLE_COLS):
                        UR[j, c] = UR[2 * TABLE_COLS + j, c]
                    for j in range(4):
                        TH[j, c] = TH[8 + j, c]
                    continue
                o = r * TABLE_COLS
                if from_table:
                    for j in range(TABLE_COLS):
                        UR[o + j, c] = table[2 * k + r, j]
                else:
                    t = 0.5 * h * (2 * k + r)
                    for j in range(6):
                        UR[o + j, c] = U0[j, c] + UD0[j, c] * t + 0.5 * UDD[j, c] * t * t
                        UR[o + 6 + j, c] = UD0[j, c] + UDD[j, c] * t
                        UR[o + 12 + j, c] = UDD[j, c]
                TH[4 * r, c] = np.cos(UR[o, c])
                TH[4 * r + 1, c] = np.sin(UR[o, c])
                TH[4 * r + 2, c] = np.cos(UR[o + 1, c])
                TH[4 * r + 3, c] = np.sin(UR[o + 1, c])
        for i in range(nx):
            for c in range(L):
                KL[i, c] = -0.0
                KA[i, c] = -0.0
        for st in range(4):
            cst = h if st == 3 else 0.5 * h
            w = 2.0 if st == 1 or st == 2 else 1.0  # the stage's weight in RK4's combination
            r = 0 if st == 0 else (2 if st == 3 else 1)  # the stage's table row 2k + r
            ro = r * TABLE_COLS
            o = 4 * r
            # the stage, every lane: the loop the compiler vectorises
            for c in range(L):
                for i in range(nx):
                    XT[i, c] = X[i, c] + cst * KL[i, c]  # x + (-0.0) = x at the first stage
                    KAP[i, c] = KA[i, c]
                aB, bB = chassis_angles(XT[0:n_q, c], PB[:, c])
                x4 = XT[4, c]
                ca, sa = small_cos_sin(aB)
                cb, sb = small_cos_sin(bB)
                c4, s4 = small_cos_sin(x4)
                small = (abs(aB) <= SMALL_ANGLE) & (abs(bB) <= SMALL_ANGLE) & (abs(x4) <= SMALL_ANGLE)
                BIG[c] = 0.0 if small else 1.0
                trig = (ca, sa, cb, sb, TH[o, c], TH[o + 1, c], c4, s4, TH[o + 2, c], TH[o + 3, c])
                equations(XT[0:n_q, c], XT[n_q:nx, c], UR[ro : ro + 6, c], UR[ro + 6 : ro + 12, c],
                          UR[ro + 12 : ro + 18, c], PB[:, c], MM[:, :, c], FF[:, c], trig)
                STF[c] = 0.0 if solve(MM[:, :, c], FF[:, c], QDD[:, c]) else 1.0
                # the stage derivative and RK4's running sum (k1 + 2 k2 + 2 k3 + k4, in this order)
                for i in range(n_q):
                    KL[i, c] = XT[n_q + i, c]
                    KL[n_q + i, c] = QDD[i, c]
                for i in range(nx):
                    KA[i, c] = KA[i, c] + w * KL[i, c]
            # the lanes the series did not cover, evaluated again with libm's cosines and sines
            for c in range(L):
                if BIG[c] != 0.0:
                    STF[c] = 0.0 if _stage_again(evaluate, bw, R, c, XT, UR, ro, PB, MM, FF, QDD) else 1.0
                    for i in range(n_q):
                        KL[n_q + i, c] = QDD[i, c]
                        KA[n_q + i, c] = KAP[n_q + i, c] + w * QDD[i, c]
                if STF[c] != 0.0 and ST[c] == OK:
                    ST[c] = NOT_SPD
                    FK[c] = k
                    if c < nb:
                        live -= 1
        # the substep's combination, its divergence test and the diagnostics at its end
        for c in range(L):
            if ST[c] == NOT_SPD and FK[c] == k:
                pass  # failed in this substep: the state stays as it was before it
            elif ST[c] != OK:
                continue  # failed before
            else:
                for i in range(nx):
                    X[i, c] += h / 6.0 * KA[i, c]
                bad = False
                for i in range(nx):
                    if not np.isfinite(X[i, c]):
                        bad = True
                for i in range(4):
                    if abs(X[i, c]) > MAX_DEFLECTION:
                        bad = True
                if abs(X[4, c]) > MAX_TILT:
                    bad = True
                for i in range(5, n_q):
                    if abs(X[i, c]) > MAX_SWING:
                        bad = True
                if bad:
                    ST[c] = DIVERGED
                    FK[c] = k
                    if c < nb:
                        live -= 1
                else:
                    record_substep(X[0:5, c], PB[:, c], XI[:, c], DG[:, c])
            if to_hist:
                for i in range(nx):
                    hist[k + 1, i] = X[i, c]
    n_fail = 0
    for c in range(L):
        if ST[c] == OK:
            support_forces(X[0:5, c], X[n_q : n_q + 5, c], PB[:, c], DG[D_FORCE : D_FORCE + 4, c])
        elif c < nb:
            n_fail += 1
    return n_fail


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


@njit(cache=True, inline="always", **NO_REFCOUNT)
def load_lane(bw, R, c, x, u0, ud0, udd, P):
    """Copy one crane's state (2 ``R.n_q``, the model's order), operating values, rates,
    accelerations and the first ``R.n_p`` parameters into lane ``c`` of the lane work array ``bw``."""
    L = R.lanes
    for i in range(2 * R.n_q):
        bw[(R.X + i) * L + c] = x[i]
    for j in range(6):
        bw[(R.U0 + j) * L + c] = u0[j]
        bw[(R.UD0 + j) * L + c] = ud0[j]
        bw[(R.UDD + j) * L + c] = udd[j]
    for j in range(R.n_p):
        bw[(R.P + j) * L + c] = P[j]


@njit(cache=True, inline="always", **NO_REFCOUNT)
def unload_lane(bw, R, c, x):
    """The state of lane ``c`` of the lane work array ``bw`` into ``x`` (2 ``R.n_q``)."""
    for i in range(2 * R.n_q):
        x[i] = bw[(R.X + i) * R.lanes + c]


@njit(cache=True, inline="always")
def lane_status(bw, R, c):
    """(status, failing substep or -1) of lane ``c`` of the lane work array ``bw`` (rows ``R``)."""
    return int(bw[R.STATUS * R.lanes + c]), int(bw[R.FAILED_AT * R.lanes + c])


@njit(cache=True, inline="always", **NO_REFCOUNT)
def lane_diagnostics(bw, R, c, diag):
    """Copy the diagnostics of lane ``c`` of the lane work array ``bw`` (rows ``R``) into ``diag`` (the
    support forces only where the period did not fail: they were not computed, and ``diag`` keeps
    its own) and return :func:`lane_status`."""
    status, k = lane_status(bw, R, c)
    for j in range(DIAG_SIZE):
        if status == OK or j < D_FORCE or j >= D_FORCE + 4:
            diag[j] = bw[(R.DIAG + j) * R.lanes + c]
    return status, k


# ------------------------------------------------------------------------------------------------
# the five-DOF crane, one crane at a time
# ------------------------------------------------------------------------------------------------
#: the rows of one five-DOF crane's work array (its equations read the parameters up to P_CP)
ROWS = lane_rows(N_Q, P_CP, 1)
#: length of the work array of :func:`step_period`
WORK_SIZE = ROWS.size


def make_work() -> np.ndarray:
    """Work array for :func:`step_period` (one per crane; reuse it: no allocation on the hot path)."""
    return np.zeros(WORK_SIZE)


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def step_period(x, u0, ud0, udd, P, h, n_sub, work, diag):
    """Advance x in place over one control period of ``n_sub`` RK4 substeps of ``h`` [s], the
    operating values moving with constant acceleration ``udd`` from (u0, ud0). The environments'
    hot path; callable from other numba functions (e.g. a batched loop over cranes).

    ``work``: from :func:`make_work` (a shorter or strided one is refused with status
    ``WORK_TOO_SMALL``, nothing written). ``diag`` (layout ``D_*``, ``DIAG_SIZE``) receives the
    minimum xi0..xi3 [m] over the substep ends, the maximum |xi4| [rad], the support forces F0..F3
    [N] at the end of the period and the largest number of supports lifted (xi <= 0) at the same
    substep end. Returns (status, failing substep or -1); status 0 ok, 1 mass matrix not SPD,
    2 diverged, 3 work array too small. On failure x holds the state of :func:`rk4_lanes`, ``diag``
    the diagnostics before the failing substep (the support forces as they were).
    """
    if work.shape[0] < WORK_SIZE or work.strides[0] != 8:
        return WORK_TOO_SMALL, -1
    R = ROWS
    load_lane(work, R, 0, x, u0, ud0, udd, P)
    none = _view(work, 0, (1, TABLE_COLS))  # no table, no history
    rk4_lanes(equations_trig, solve_spd5, accelerations_call, R, work, 1, n_sub, h, none, False, none, False)
    unload_lane(work, R, 0, x)
    return lane_diagnostics(work, R, 0, diag)


@njit(cache=True, error_model="numpy")
def integrate_table(x0, U, P, h, n_steps, X):
    """Integrate n_steps RK4 substeps from x0 with the stage table U (2 n_steps + 1 rows, 18 cols:
    u, u', u'' at the stage times; rows 2k, 2k+1, 2k+2 belong to substep k).

    Writes the state after every substep into X (n_steps + 1 rows, row 0 = x0). Returns
    (status, index of the failing substep or -1); on failure row k + 1 holds the offending state.
    """
    R = ROWS
    work = np.zeros(WORK_SIZE)
    z = np.zeros(6)
    load_lane(work, R, 0, x0, z, z, z, P)
    X[0, :] = x0
    rk4_lanes(equations_trig, solve_spd5, accelerations_call, R, work, 1, n_steps, h, U, True, X, True)
    return lane_status(work, R, 0)


@njit(cache=True, **NO_REFCOUNT)
def constant_acceleration_table(u0, ud0, udd, h, n_sub, U):
    """Stage table (``2 n_sub + 1`` rows of u, u', u'') for operating values moving with constant
    acceleration ``udd`` over the period: the values :func:`step_period` integrates with."""
    for r in range(2 * n_sub + 1):
        t = 0.5 * h * r
        for j in range(6):
            U[r, j] = u0[j] + ud0[j] * t + 0.5 * udd[j] * t * t
            U[r, 6 + j] = ud0[j] + udd[j] * t
            U[r, 12 + j] = udd[j]


@njit(cache=True)
def observe_many(X, P, XI, F):
    """Ground deflections xi0..xi3 and support forces for every row of a state history X."""
    for r in range(X.shape[0]):
        ground_deflection(X[r, :5], P, XI[r])
        support_forces(X[r, :5], X[r, 5:], P, F[r])
