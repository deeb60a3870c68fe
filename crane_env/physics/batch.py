"""One control period of a block of cranes at once, structure of arrays.

:func:`~crane_env.physics.integrators.step_period` advances one crane; a batch of cranes runs it
crane after crane. Here a block of up to ``BLOCK`` cranes sharing their substep count is advanced
together: every quantity of the RK4 substeps (state, stage states, stage derivatives, operating
values of the stage, parameters, mass matrix and forces) is a row of ``BLOCK`` values, one per crane,
in one flat block work array, and every step of the integration is a loop over the cranes with the
crane index innermost. The compiler turns those loops into SIMD instructions (several cranes per
instruction): the cosines and sines of the small angles (chassis roll and pitch, bearing tilt) are
the Taylor series of :func:`~crane_env.physics.equations.small_cos_sin`, arithmetic like the rest;
a lane where one of them is beyond ``SMALL_ANGLE`` (a crane far out of level, where ``cos_sin``
takes libm's) has that stage evaluated again by the scalar code. Those of the slew and luffing
angles are libm calls once per row of the operating values' table, as in
:func:`~crane_env.physics.integrators.step_period`. No fast-math, no vector math library, no
contraction into fused multiply-adds.

LLVM vectorises only a loop it has not unrolled, and it unrolls every small loop over the block's
8 cranes into scalar code: so everything a stage computes per crane (stage state, the operating
values' row, the small angles' series, the equations, the solve, RK4's running sum of the stage
derivatives) is in one loop over the cranes, with no branch that reads memory (the compiler will
not vectorise those): the first stage's state is ``x + c k`` with ``k = -0.0``, which leaves every
``x`` as it is, and RK4's combination ``k1 + 2 k2 + 2 k3 + k4`` is summed stage by stage in the same
order (from -0.0), so the bits are those of ``_rk4_substep`` (``benchmarks/README.md``).

A block of fewer than ``BLOCK`` cranes computes copies of its first crane in the other lanes: the
loops then run over whole SIMD vectors (a crane in a loop's scalar remainder cost some 2.5 times one
in a vector lane).

The arithmetic of a crane is the scalar code itself: the loop over the cranes calls the same inlined
functions of :mod:`crane_env.physics.equations` (the generated kernel among them) on views of the
block's rows (the crane's column), so the operations and their order are the same and the results
the same to the last bit (``tests/test_batch.py`` checks it against :func:`step_period`). A crane
whose period fails (mass matrix not positive definite, divergence) is flagged; the caller runs that
crane's period again with :func:`step_period`, which gives its status, its failing substep and its
partial diagnostics exactly.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from . import _numba_compat
from .equations import (
    P_CP,
    SMALL_ANGLE,
    accelerations_call,
    chassis_angles,
    ground_deflection,
    mass_matrix_and_forces_trig,
    small_cos_sin,
    solve_spd5,
    support_forces,
)
from .integrators import D_FORCE, D_LIFTED, D_MAX_TILT, D_MIN_XI, DIAG_SIZE, MAX_DEFLECTION, MAX_TILT, NO_REFCOUNT
from .layout import Layout

#: cranes per block (the rows' length): a few SIMD vectors' worth, small enough that a block's work
#: array stays in the core's caches
BLOCK = 8

#: Rows of a block work array (each ``BLOCK`` values long, crane index innermost)
BLOCK_LAYOUT = Layout("block rows")
B_X = BLOCK_LAYOUT.field(10)  # the state x (in: at the start of the period; out: at its end)
B_U0 = BLOCK_LAYOUT.field(6)  # in: operating values at the start of the period
B_UD0 = BLOCK_LAYOUT.field(6)  # in: their rates
B_UDD = BLOCK_LAYOUT.field(6)  # in: their (constant) accelerations over the period
B_P = BLOCK_LAYOUT.field(P_CP)  # in: the parameter vector up to the chassis mass points (all the equations read)
B_DIAG = BLOCK_LAYOUT.field(DIAG_SIZE)  # out: the diagnostics of step_period (D_*)
B_FAIL = BLOCK_LAYOUT.field()  # out: 1.0 where the period failed (run it again with step_period)
B_XT = BLOCK_LAYOUT.field(10)  # stage state
B_KL = BLOCK_LAYOUT.field(10)  # the last stage's derivatives (-0.0 before a substep's first stage)
B_KA = BLOCK_LAYOUT.field(10)  # RK4's sum k1 + 2 k2 + 2 k3 + k4 of the stages so far (from -0.0)
B_KAP = BLOCK_LAYOUT.field(10)  # the sum before the stage
B_UR = BLOCK_LAYOUT.field(18)  # the stage's row of the table: u, u', u''
B_TH = BLOCK_LAYOUT.field(12)  # cos, sin of theta1 and of theta2 at the substep's three table rows
B_M = BLOCK_LAYOUT.field(25)  # mass matrix (5x5)
B_F = BLOCK_LAYOUT.field(5)  # generalized forces
B_QDD = BLOCK_LAYOUT.field(5)  # accelerations
B_XI = BLOCK_LAYOUT.field(4)  # ground deflections
B_STF = BLOCK_LAYOUT.field()  # 1.0 where the stage's mass matrix was not positive definite
B_BIG = BLOCK_LAYOUT.field()  # 1.0 where one of the stage's small angles is beyond SMALL_ANGLE
#: Layout of one crane's contiguous arrays for :func:`_stage_with_libm` (rows ``B_LANE``)
LANE_LAYOUT = Layout("lane")
L_Q = LANE_LAYOUT.field(5)  # stage state q
L_QD = LANE_LAYOUT.field(5)  # and q'
L_U = LANE_LAYOUT.field(6)  # the stage's operating values u
L_UD = LANE_LAYOUT.field(6)  # u'
L_UDD = LANE_LAYOUT.field(6)  # u''
L_P = LANE_LAYOUT.field(P_CP)  # the parameter vector's part the equations read
L_M = LANE_LAYOUT.field(25)  # mass matrix (5x5)
L_F = LANE_LAYOUT.field(5)  # generalized forces
L_QDD = LANE_LAYOUT.field(5)  # accelerations
LANE_SIZE = LANE_LAYOUT.seal(globals(), "L_")
B_LANE = BLOCK_LAYOUT.field(-(-LANE_SIZE // BLOCK))
B_ROWS = BLOCK_LAYOUT.seal(globals(), "B_")
#: length of a block work array
BLOCK_WORK_SIZE = B_ROWS * BLOCK


def make_block_work(n: int = 1) -> np.ndarray:
    """``n`` block work arrays (one row each), e.g. one per thread."""
    return np.zeros((int(n), BLOCK_WORK_SIZE))


#: ``_view(bw, offset, shape)``: a C-contiguous float64 view of ``shape`` on the 1-D array ``bw``
#: starting at element ``offset`` (the caller keeps it inside ``bw``; the layouts below are sized
#: so). Fast path: numba's internals, without the clamping of slice bounds that keeps LLVM from
#: telling the rows apart and vectorising; fallback: public slicing, the same elements
#: (:mod:`crane_env.physics._numba_compat`, which says which is used)
_view = _numba_compat.view


@njit(cache=True, inline="always")
def block_rows(bw, row, n):
    """Rows ``row .. row + n`` of the block work array ``bw`` as an (n, BLOCK) array."""
    return _view(bw, row * BLOCK, (n, BLOCK))


@njit(cache=True, inline="always")
def _block3(bw, row, n, m):
    return _view(bw, row * BLOCK, (n, m, BLOCK))


@njit(cache=True, inline="always")
def _stage_with_libm(bw, c, XT, UR, PB, MM, FF, QDD):
    """The stage's evaluation of crane ``c`` of the block as the scalar path does it, for a lane with a
    small angle beyond ``SMALL_ANGLE``, whose cosine and sine :func:`~crane_env.physics.equations.cos_sin`
    takes from libm: the crane's stage state, operating values and parameters copied into contiguous
    arrays (rows ``B_LANE``), :func:`~crane_env.physics.equations.accelerations_call` (compiled on its
    own, not inlined a second time), M, f and q'' written back to the lane. Returns whether the mass
    matrix was positive definite."""
    o = B_LANE * BLOCK
    q = _view(bw, o + L_Q, (5,))
    qd = _view(bw, o + L_QD, (5,))
    u = _view(bw, o + L_U, (6,))
    ud = _view(bw, o + L_UD, (6,))
    udd = _view(bw, o + L_UDD, (6,))
    P = _view(bw, o + L_P, (P_CP,))
    M = _view(bw, o + L_M, (5, 5))
    f = _view(bw, o + L_F, (5,))
    qdd = _view(bw, o + L_QDD, (5,))
    for i in range(5):
        q[i] = XT[i, c]
        qd[i] = XT[5 + i, c]
    for j in range(6):
        u[j] = UR[j, c]
        ud[j] = UR[6 + j, c]
        udd[j] = UR[12 + j, c]
    for j in range(P_CP):
        P[j] = PB[j, c]
    ok = accelerations_call(q, qd, u, ud, udd, P, M, f, qdd)
    for i in range(5):
        for j in range(5):
            MM[i, j, c] = M[i, j]
        FF[i, c] = f[i]
        QDD[i, c] = qdd[i]
    return ok


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def step_period_block(bw, nb, n_sub, h):
    """Advance the first ``nb`` (1 to ``BLOCK``) cranes of the block work array ``bw`` (layout ``B_*``)
    over one control period of ``n_sub`` RK4 substeps of ``h`` [s], as
    :func:`~crane_env.physics.integrators.step_period` does each of them (the same operations: the
    same results to the last bit). The caller fills the rows marked "in" and reads those marked
    "out"; where ``B_FAIL`` is set the crane's period failed and the other outputs of that crane are
    meaningless. Returns the number of failed cranes."""
    X = block_rows(bw, B_X, 10)
    U0 = block_rows(bw, B_U0, 6)
    UD0 = block_rows(bw, B_UD0, 6)
    UDD = block_rows(bw, B_UDD, 6)
    PB = block_rows(bw, B_P, P_CP)
    DG = block_rows(bw, B_DIAG, DIAG_SIZE)
    FAIL = _view(bw, B_FAIL * BLOCK, (BLOCK,))
    XT = block_rows(bw, B_XT, 10)
    KL = block_rows(bw, B_KL, 10)
    KA = block_rows(bw, B_KA, 10)
    KAP = block_rows(bw, B_KAP, 10)
    UR = block_rows(bw, B_UR, 18)
    TH = block_rows(bw, B_TH, 12)
    MM = _block3(bw, B_M, 5, 5)
    FF = block_rows(bw, B_F, 5)
    QDD = block_rows(bw, B_QDD, 5)
    XI = block_rows(bw, B_XI, 4)
    STF = _view(bw, B_STF * BLOCK, (BLOCK,))
    BIG = _view(bw, B_BIG * BLOCK, (BLOCK,))
    # the lanes beyond nb compute a copy of the first crane (discarded): every loop below runs over
    # the whole block, whole SIMD vectors, no scalar remainder (which costs some 2.5 times a lane)
    for c in range(nb, BLOCK):
        for i in range(10):
            X[i, c] = X[i, 0]
        for j in range(6):
            U0[j, c] = U0[j, 0]
            UD0[j, c] = UD0[j, 0]
            UDD[j, c] = UDD[j, 0]
        for j in range(P_CP):
            PB[j, c] = PB[j, 0]
    for c in range(BLOCK):
        for i in range(4):
            DG[D_MIN_XI + i, c] = np.inf
        DG[D_MAX_TILT, c] = 0.0
        DG[D_LIFTED, c] = 0.0
        FAIL[c] = 0.0
    for k in range(n_sub):
        # cos and sin of the slew and luffing angles at the table rows 2k, 2k+1, 2k+2 (the stages
        # use rows 2k, 2k+1, 2k+1, 2k+2; row 2k is the previous substep's last): the values
        # kinematics_trig takes of the stage's u, computed as the stage loop below computes u
        for c in range(BLOCK):
            for r in range(3):
                if r == 0 and k > 0:
                    for j in range(4):
                        TH[j, c] = TH[8 + j, c]
                    continue
                t = 0.5 * h * (2 * k + r)
                th1 = U0[0, c] + UD0[0, c] * t + 0.5 * UDD[0, c] * t * t
                th2 = U0[1, c] + UD0[1, c] * t + 0.5 * UDD[1, c] * t * t
                TH[4 * r, c] = np.cos(th1)
                TH[4 * r + 1, c] = np.sin(th1)
                TH[4 * r + 2, c] = np.cos(th2)
                TH[4 * r + 3, c] = np.sin(th2)
        for i in range(10):
            for c in range(BLOCK):
                KL[i, c] = -0.0
                KA[i, c] = -0.0
        for st in range(4):
            cst = h if st == 3 else 0.5 * h
            w = 2.0 if st == 1 or st == 2 else 1.0  # the stage's weight in RK4's combination
            row = 2 * k + (0 if st == 0 else (2 if st == 3 else 1))
            t = 0.5 * h * row
            o = 4 * (0 if st == 0 else (2 if st == 3 else 1))
            # the stage, every lane: the loop the compiler vectorises
            for c in range(BLOCK):
                # the stage state, as _rk4_substep computes it (x + (-0.0) = x at the first stage)
                for i in range(10):
                    XT[i, c] = X[i, c] + cst * KL[i, c]
                    KAP[i, c] = KA[i, c]
                # the stage's row of the operating values' table, as constant_acceleration_table
                for j in range(6):
                    UR[j, c] = U0[j, c] + UD0[j, c] * t + 0.5 * UDD[j, c] * t * t
                    UR[6 + j, c] = UD0[j, c] + UDD[j, c] * t
                    UR[12 + j, c] = UDD[j, c]
                # kinematics_trig: the small angles' series (a lane beyond SMALL_ANGLE is redone below)
                aB, bB = chassis_angles(XT[0:5, c], PB[:, c])
                x4 = XT[4, c]
                ca, sa = small_cos_sin(aB)
                cb, sb = small_cos_sin(bB)
                c4, s4 = small_cos_sin(x4)
                small = (abs(aB) <= SMALL_ANGLE) & (abs(bB) <= SMALL_ANGLE) & (abs(x4) <= SMALL_ANGLE)
                BIG[c] = 0.0 if small else 1.0
                trig = (ca, sa, cb, sb, TH[o, c], TH[o + 1, c], c4, s4, TH[o + 2, c], TH[o + 3, c])
                mass_matrix_and_forces_trig(XT[0:5, c], XT[5:10, c], UR[0:6, c], UR[6:12, c], UR[12:18, c],
                                            PB[:, c], MM[:, :, c], FF[:, c], trig)
                STF[c] = 0.0 if solve_spd5(MM[:, :, c], FF[:, c], QDD[:, c]) else 1.0
                # the stage derivative and RK4's running sum (k1 + 2 k2 + 2 k3 + k4, in this order)
                for i in range(5):
                    KL[i, c] = XT[5 + i, c]
                    KL[5 + i, c] = QDD[i, c]
                for i in range(10):
                    KA[i, c] = KA[i, c] + w * KL[i, c]
            # the lanes the series did not cover, evaluated again as the scalar path does
            for c in range(BLOCK):
                if BIG[c] != 0.0:
                    STF[c] = 0.0 if _stage_with_libm(bw, c, XT, UR, PB, MM, FF, QDD) else 1.0
                    for i in range(5):
                        KL[5 + i, c] = QDD[i, c]
                        KA[5 + i, c] = KAP[5 + i, c] + w * QDD[i, c]
                if STF[c] != 0.0:
                    FAIL[c] = 1.0
        # the substep's combination, its divergence test and the diagnostics at its end
        for c in range(BLOCK):
            for i in range(10):
                X[i, c] += h / 6.0 * KA[i, c]
            bad = False
            for i in range(10):
                if not np.isfinite(X[i, c]):
                    bad = True
            for i in range(4):
                if abs(X[i, c]) > MAX_DEFLECTION:
                    bad = True
            if abs(X[4, c]) > MAX_TILT:
                bad = True
            if bad:
                FAIL[c] = 1.0
            ground_deflection(X[0:5, c], PB[:, c], XI[:, c])
            lifted = 0
            for i in range(4):
                if XI[i, c] < DG[D_MIN_XI + i, c]:
                    DG[D_MIN_XI + i, c] = XI[i, c]
                if XI[i, c] <= 0.0:
                    lifted += 1
            if lifted > DG[D_LIFTED, c]:
                DG[D_LIFTED, c] = lifted
            if abs(X[4, c]) > DG[D_MAX_TILT, c]:
                DG[D_MAX_TILT, c] = abs(X[4, c])
    n_fail = 0
    for c in range(BLOCK):
        support_forces(X[0:5, c], X[5:10, c], PB[:, c], DG[D_FORCE : D_FORCE + 4, c])
    for c in range(nb):
        if FAIL[c] != 0.0:
            n_fail += 1
    return n_fail


#: LLVM's threshold for unrolling a loop used to compile :func:`step_period_block` (numba's default
#: at -O3 is ``_numba_compat.DEFAULT_UNROLL_THRESHOLD``): the equations' small loops (over bodies,
#: axes, support pairs) must be unrolled for the loop over the cranes around them to be innermost,
#: the only kind LLVM vectorises; at the default some stay loops (their unrolled size exceeds it)
#: and nothing is vectorised (``benchmarks/README.md``). Unrolling changes no operation:
#: the results stay the same.
DEFAULT_UNROLL_THRESHOLD = _numba_compat.DEFAULT_UNROLL_THRESHOLD
BLOCK_UNROLL_THRESHOLD = 5000


def compile_block_kernel() -> None:
    """Compile :func:`step_period_block` (or load it from numba's cache) with LLVM's unrolling
    threshold raised to ``BLOCK_UNROLL_THRESHOLD`` for this one compilation, then set back
    (:class:`~crane_env.physics._numba_compat.unroll_threshold`; left alone where llvmlite cannot
    set it: the kernel is then slower, not different). Call it before the first call of a kernel
    that calls :func:`step_period_block` (which would otherwise compile it unvectorised);
    :func:`crane_env.envs.core.make_block_scratch` does."""
    if step_period_block.signatures:
        return
    with _numba_compat.unroll_threshold(BLOCK_UNROLL_THRESHOLD):
        step_period_block.compile((types.float64[::1], types.int64, types.int64, types.float64))
