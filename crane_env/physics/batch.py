"""One control period of a block of cranes at once, structure of arrays.

:func:`~crane_env.physics.integrators.step_period` advances one crane; a batch of cranes runs it
crane after crane. Here a block of up to ``BLOCK`` cranes sharing their substep count is advanced
together by the same RK4, :func:`~crane_env.physics.integrators.rk4_lanes`, over ``BLOCK`` lanes: every
loop over the cranes then runs over whole SIMD vectors, which the compiler vectorises (several cranes
per instruction; no fast-math, no vector math library, no contraction into fused multiply-adds), and
a crane's results are those of :func:`~crane_env.physics.integrators.step_period` to the last bit
(``tests/test_batch.py``). A block of fewer than ``BLOCK`` cranes computes copies of its first crane
in the other lanes (a crane in a loop's scalar remainder cost some 2.5 times one in a vector lane).
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from . import _numba_compat
from .equations import N_Q, P_CP, accelerations_call, solve_spd5
from .generated.truck_crane import equations_trig
from .integrators import NO_REFCOUNT, TABLE_COLS, _view, lane_rows, rk4_lanes, rows_of

#: cranes per block (the rows' length): a few SIMD vectors' worth, small enough that a block's work
#: array stays in the core's caches
BLOCK = 8

#: the rows of a block work array (:func:`~crane_env.physics.integrators.lane_rows`), each ``BLOCK``
#: values long, crane index innermost
ROWS = lane_rows(N_Q, P_CP, BLOCK)
B_X = ROWS.X  # in: the state x at the start of the period; out: at its end
B_U0 = ROWS.U0  # in: operating values at the start of the period
B_UD0 = ROWS.UD0  # in: their rates
B_UDD = ROWS.UDD  # in: their (constant) accelerations over the period
B_P = ROWS.P  # in: the parameter vector up to the chassis mass points (all the equations read)
B_DIAG = ROWS.DIAG  # out: the diagnostics of step_period (D_*)
B_FAIL = ROWS.STATUS  # out: nonzero where the period failed (the status of integrators.step_period)
#: length of a block work array
BLOCK_WORK_SIZE = ROWS.size


def make_block_work(n: int = 1) -> np.ndarray:
    """``n`` block work arrays (one row each), e.g. one per thread."""
    return np.zeros((int(n), BLOCK_WORK_SIZE))


@njit(cache=True, inline="always")
def block_rows(bw, row, n):
    """Rows ``row .. row + n`` of the block work array ``bw`` as an (n, BLOCK) array."""
    return rows_of(bw, ROWS, row, n)


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def step_period_block(bw, nb, n_sub, h):
    """Advance the first ``nb`` (1 to ``BLOCK``) cranes of the block work array ``bw`` (rows ``B_*``)
    over one control period of ``n_sub`` RK4 substeps of ``h`` [s], as
    :func:`~crane_env.physics.integrators.step_period` does each of them (the same source: the same
    results to the last bit). The caller fills the rows marked "in" and reads those marked "out";
    where ``B_FAIL`` is set the crane's period failed: its state and diagnostics are those
    ``step_period`` leaves, but for the support forces, which are not written. Returns the number of
    failed cranes."""
    none = _view(bw, 0, (1, TABLE_COLS))  # no table, no history
    return rk4_lanes(equations_trig, solve_spd5, accelerations_call, ROWS, bw, nb, n_sub, h, none, False, none, False)


#: LLVM's threshold for unrolling a loop used to compile :func:`step_period_block` (numba's default
#: at -O3 is ``_numba_compat.DEFAULT_UNROLL_THRESHOLD``): the equations' small loops (over bodies,
#: axes, support pairs) must be unrolled for the loop over the cranes around them to be innermost,
#: the only kind LLVM vectorises; at the default some stay loops (their unrolled size exceeds it)
#: and nothing is vectorised (``benchmarks/README.md``). Unrolling changes no operation:
#: the results stay the same.
DEFAULT_UNROLL_THRESHOLD = _numba_compat.DEFAULT_UNROLL_THRESHOLD
BLOCK_UNROLL_THRESHOLD = 5000


def compile_block_kernel(kernel=None) -> None:
    """Compile the block kernel ``kernel`` (:func:`step_period_block` by default, or the seven-DOF
    crane's :func:`crane_env.physics.sway.step_period_block`; or load it from numba's cache) with
    LLVM's unrolling threshold raised to ``BLOCK_UNROLL_THRESHOLD`` for this one compilation, then
    set back (:class:`~crane_env.physics._numba_compat.unroll_threshold`; left alone where llvmlite
    cannot set it: the kernel is then slower, not different). Call it before the first call of a
    kernel that calls the block kernel (which would otherwise compile it unvectorised);
    :func:`crane_env.envs.core.make_block_scratch` does."""
    kernel = step_period_block if kernel is None else kernel
    if kernel.signatures:
        return
    with _numba_compat.unroll_threshold(BLOCK_UNROLL_THRESHOLD):
        kernel.compile((types.float64[::1], types.int64, types.int64, types.float64))
