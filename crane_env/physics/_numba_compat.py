"""The two places the block kernel (:mod:`crane_env.physics.batch`) goes beyond numba's public API,
each with a fallback through public API that gives the same results, slower.

* :func:`view` (the view of a block work array's rows). Fast path: an ``@intrinsic`` built from
  numba's internals ``numba.core.cgutils``, ``numba.core.imputils.impl_ret_borrowed`` and
  ``numba.np.arrayobj.make_array`` / ``populate_array``: a C-contiguous view of ``shape`` starting at
  element ``offset``, without the clamping of slice bounds to the array's length that numba's
  slicing does. Every view of a block work array is then the same base pointer plus a constant, so
  LLVM can tell the rows apart and vectorises the loops over the cranes. Fallback
  (:func:`view_public`): ``bw[offset:offset + n].reshape(shape)`` (numba's public slicing and
  reshape): the same elements, so the same results bit for bit (``tests/test_batch.py``), but with
  clamped bounds LLVM cannot prove that the rows do not overlap and vectorises less.
* :func:`unroll_threshold` (LLVM's loop-unrolling threshold, raised for the one compilation of the
  block kernel and set back after it): ``llvmlite.binding.set_option``, public llvmlite API but a
  process-wide LLVM command-line option whose name belongs to LLVM. Fallback: the option is left
  alone (the kernel then unrolls less and vectorises less: slower, the same results, since
  unrolling changes no operation).

Which path is used: :data:`VIEW_IMPL` (``"intrinsic"`` or ``"public"``) and :data:`UNROLL_OPTION`
(whether the option is set), chosen at import. The intrinsic is used when numba's internals
import and a small kernel compiled with it (``_probe``, cached like the others) reads and writes
the elements the public view does; the option is set when ``llvmlite.binding.set_option`` is
there. Checked on numba 0.68 with llvmlite 0.50 (the range of ``pyproject.toml``): both fast
paths are used. Where the internals are missing or behave differently the public view is used,
without a warning (the results are the same; the batched environment is slower:
``benchmarks/README.md``).

``CRANE_ENV_NUMBA_COMPAT`` forces fallbacks, to compare the paths (``tests/test_batch.py``,
``benchmarks/bench_env.py``): ``public`` (both), ``public-view`` (the view only),
``no-unroll-option`` (the option only). It needs a numba cache of its own (``NUMBA_CACHE_DIR``):
numba's on-disk cache does not know which path a cached kernel was compiled with.
"""

from __future__ import annotations

import os

import numpy as np
from numba import njit

#: the environment variable that forces the public-API fallbacks ("public")
FORCE_ENV = "CRANE_ENV_NUMBA_COMPAT"


class NumbaCompatError(ValueError):
    """A bad CRANE_ENV_NUMBA_COMPAT setting."""


@njit(inline="always")
def view_public(bw, offset, shape):
    """``shape`` elements of the 1-D array ``bw`` from element ``offset`` on, C-contiguous, through
    numba's public slicing and reshape (the fallback of :func:`view`)."""
    n = 1
    for s in shape:
        n *= s
    return bw[offset : offset + n].reshape(shape)


try:  # numba's internals the intrinsic view is built from
    from numba import types
    from numba.core import cgutils
    from numba.core.imputils import impl_ret_borrowed
    from numba.extending import intrinsic
    from numba.np.arrayobj import make_array, populate_array
except ImportError:
    intrinsic = None

if intrinsic is not None:
    @intrinsic
    def view_intrinsic(typingctx, bw, offset, shape):
        """A C-contiguous float64 view of ``shape`` on the 1-D array ``bw`` starting at element
        ``offset``, without numba's clamping of slice bounds to the array's length. The caller keeps
        the view inside ``bw`` (the block layouts are sized so)."""
        if not (isinstance(bw, types.Array) and bw.dtype == types.float64 and bw.ndim == 1
                and isinstance(offset, types.Integer) and isinstance(shape, types.BaseTuple)):
            return None
        ndim = len(shape)
        retty = types.Array(types.float64, ndim, "C")

        def codegen(context, builder, sig, args):
            src = make_array(sig.args[0])(context, builder, args[0])
            data = builder.gep(src.data, [args[1]])
            shapes = [context.cast(builder, v, t, types.intp)
                      for v, t in zip(cgutils.unpack_tuple(builder, args[2], ndim), sig.args[2], strict=True)]
            strides = [None] * ndim
            acc = context.get_constant(types.intp, 8)
            for d in range(ndim - 1, -1, -1):
                strides[d] = acc
                acc = builder.mul(acc, shapes[d])
            out = make_array(retty)(context, builder)
            populate_array(out, data=data, shape=shapes, strides=strides,
                           itemsize=context.get_constant(types.intp, 8), meminfo=src.meminfo, parent=None)
            return impl_ret_borrowed(context, builder, retty, out._getvalue())

        return retty(bw, offset, shape), codegen

    @njit(cache=True)
    def _probe(bw):
        a = view_intrinsic(bw, 3, (2, 4))
        b = view_intrinsic(bw, 12, (3,))
        a[1, 2] = 1.0
        b[2] = 2.0
        return a.shape[0] * 10 + a.shape[1], b.shape[0]
else:
    view_intrinsic = _probe = None


def _intrinsic_works() -> bool:
    """Whether the intrinsic view compiles and gives the public view's elements (2-D and 1-D,
    written through to the array): a changed internal fails here rather than in the kernel."""
    if _probe is None:
        return False
    bw = np.zeros(16)
    try:
        shapes = _probe(bw)
    except Exception:  # any failure of numba's internals: the public view is used
        return False
    want = np.zeros(16)
    want[3 + 4 + 2] = 1.0
    want[12 + 2] = 2.0
    return shapes == (24, 3) and np.array_equal(bw, want)


def _have_set_option() -> bool:
    try:
        import llvmlite.binding as llvm
    except ImportError:
        return False
    return callable(getattr(llvm, "set_option", None))


#: the values of CRANE_ENV_NUMBA_COMPAT: which fallbacks each forces (view, LLVM option)
FORCED = {"public": (True, True), "public-view": (True, False), "no-unroll-option": (False, True)}


def _select() -> tuple[str, bool, object]:
    forced = os.environ.get(FORCE_ENV, "")
    if forced and forced not in FORCED:
        raise NumbaCompatError(f"{FORCE_ENV}={forced!r}; allowed: unset, " + ", ".join(map(repr, FORCED)))
    public_view, no_option = FORCED.get(forced, (False, False))
    if forced and not os.environ.get("NUMBA_CACHE_DIR"):
        raise NumbaCompatError(f"{FORCE_ENV}={forced} needs a numba cache of its own: set NUMBA_CACHE_DIR too "
                               "(the default cache holds the kernels compiled with the fast path)")
    option = _have_set_option() and not no_option
    if public_view or not _intrinsic_works():
        return "public", option, view_public
    return "intrinsic", option, view_intrinsic


#: the view :func:`view` is ("intrinsic": numba's internals; "public": :func:`view_public`) and whether
#: :func:`unroll_threshold` sets LLVM's option (chosen at import; see the module docstring)
VIEW_IMPL, UNROLL_OPTION, view = _select()

#: LLVM's unrolling threshold that :func:`unroll_threshold` sets back: numba's default at -O3
DEFAULT_UNROLL_THRESHOLD = 300


class unroll_threshold:
    """``with unroll_threshold(n):`` LLVM's loop-unrolling threshold is ``n`` inside and
    :data:`DEFAULT_UNROLL_THRESHOLD` after (LLVM has no way to read an option back); nothing is set
    where :data:`UNROLL_OPTION` is False. The option is process-wide: keep the block one compilation."""

    def __init__(self, n: int):
        self.n = int(n)

    def __enter__(self):
        if UNROLL_OPTION:
            import llvmlite.binding as llvm

            llvm.set_option("", f"-unroll-threshold={self.n}")
        return self

    def __exit__(self, *exc):
        if UNROLL_OPTION:
            import llvmlite.binding as llvm

            llvm.set_option("", f"-unroll-threshold={DEFAULT_UNROLL_THRESHOLD}")
        return False
