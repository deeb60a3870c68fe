"""The numerical building blocks of an evaluation of the equations of motion, checked against
numpy's and libm's: the small angles' cosines and sines by series, the 5x5
LDL^T solve and the one of any size, and the generated equations as the integrators inline them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from crane_env.physics import CraneModel, CraneParams
from crane_env.physics import equations as eq

SETTINGS = settings(max_examples=300, deadline=None, derandomize=True)


@njit(cache=False)
def _small(x):
    return eq.small_cos_sin(x)


@njit(cache=False)
def _cos_sin(x):
    return eq.cos_sin(x)


@njit(cache=False)
def _solve(M, f):
    out = np.zeros(5)
    ok = eq.solve_spd5(M, f, out)
    return ok, out


def _ulps(a: float, b: float) -> float:
    return abs(a - b) / np.spacing(max(abs(a), abs(b), np.finfo(float).tiny))


@SETTINGS
@given(st.floats(-eq.SMALL_ANGLE, eq.SMALL_ANGLE, allow_subnormal=True))
def test_small_angle_series_is_within_an_ulp_of_libm(x):
    c, s = _small(x)
    assert _ulps(c, math.cos(x)) <= 1.0
    assert _ulps(s, math.sin(x)) <= 1.0
    assert math.copysign(1.0, s) == math.copysign(1.0, x)  # odd, down to -0.0
    assert _cos_sin(x) == (c, s)


@pytest.mark.parametrize("x", [0.0, -0.0, 1e-300, 2.0**-30, 1e-3, -4e-3, eq.SMALL_ANGLE, -eq.SMALL_ANGLE])
def test_small_angle_series_at_chosen_points(x):
    c, s = _small(x)
    assert _ulps(c, math.cos(x)) <= 1.0 and _ulps(s, math.sin(x)) <= 1.0


@given(st.floats(eq.SMALL_ANGLE, 0.6, exclude_min=True) | st.floats(-0.6, -eq.SMALL_ANGLE, exclude_max=True))
@settings(max_examples=50, deadline=None, derandomize=True)
def test_beyond_the_small_angles_libm_decides(x):
    assert _cos_sin(x) == (math.cos(x), math.sin(x))


def test_cos_sin_of_nan_is_nan():
    assert all(math.isnan(v) for v in _cos_sin(math.nan))


@st.composite
def spd5(draw):
    """Symmetric positive definite 5x5 matrices scaled like the crane's (support coordinates in
    kg, the bearing tilt in kg m^2), condition numbers up to about 1e8."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.normal(size=(5, 5)))
    lam = 10.0 ** rng.uniform(0.0, draw(st.floats(0.0, 8.0)), 5)
    S = np.diag(np.r_[np.full(4, 10.0 ** rng.uniform(2, 4)), 10.0 ** rng.uniform(4, 6)] ** 0.5)
    M = S @ (Q * lam) @ Q.T @ S
    return 0.5 * (M + M.T), rng.normal(size=5) * 1e4


@SETTINGS
@given(spd5())
def test_ldlt_solve_matches_numpy(Mf):
    M, f = Mf
    ok, x = _solve(M, f)
    assert ok
    ref = np.linalg.solve(M, f)
    cond = np.linalg.cond(M)
    # backward stable: the error is of the order of cond(M) times the rounding unit
    assert np.max(np.abs(x - ref)) <= 1e-14 * cond * np.max(np.abs(ref)) + 1e-300
    assert np.max(np.abs(M @ x - f)) <= 1e-12 * np.max(np.abs(M)) * np.max(np.abs(x)) + 1e-12 * np.max(np.abs(f))


@njit(cache=False)
def _solve_n(M, f):
    out = np.zeros(f.shape[0])
    ok = eq.solve_spd(M, f, out)
    return ok, out


@SETTINGS
@given(spd5())
def test_the_solve_of_any_size_is_the_5x5_solve_to_the_last_bit(Mf):
    M, f = Mf
    ok5, x5 = _solve(M, f)
    upper_garbage = M.copy()
    upper_garbage[np.triu_indices(5, 1)] = 1e9  # it too reads the lower triangle only
    ok, x = _solve_n(upper_garbage, f)
    assert ok and ok5
    assert np.array_equal(x.view(np.uint64), x5.view(np.uint64))


@pytest.mark.parametrize("n", [1, 2, 7, 9])
def test_the_solve_of_any_size_solves_and_refuses(n):
    rng = np.random.default_rng(n)
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    lam = 10.0 ** rng.uniform(0.0, 6.0, n)
    M = (Q * lam) @ Q.T
    M = 0.5 * (M + M.T)
    f = rng.normal(size=n)
    ok, x = _solve_n(M.copy(), f)
    assert ok
    np.testing.assert_allclose(M @ x, f, rtol=0, atol=1e-9 * np.abs(f).max())
    lam[n - 1] = -1.0
    assert not _solve_n(0.5 * ((Q * lam) @ Q.T + ((Q * lam) @ Q.T).T), f)[0]


def test_ldlt_reads_only_the_lower_triangle():
    M, f = np.diag([4.0, 3.0, 2.0, 5.0, 6.0]) + 0.5, np.arange(1.0, 6.0)
    upper_garbage = M.copy()
    upper_garbage[np.triu_indices(5, 1)] = 1e9
    assert _solve(upper_garbage, f)[1].tolist() == _solve(M, f)[1].tolist()


@pytest.mark.parametrize("pivot", range(5))
def test_ldlt_refuses_a_matrix_that_is_not_positive_definite(pivot):
    rng = np.random.default_rng(pivot)
    Q, _ = np.linalg.qr(rng.normal(size=(5, 5)))
    lam = np.ones(5)
    lam[pivot] = -0.5  # one negative eigenvalue
    M = (Q * lam) @ Q.T
    ok, _ = _solve(0.5 * (M + M.T), np.ones(5))
    assert not ok
    singular = np.zeros((5, 5))
    singular[:pivot, :pivot] = np.eye(pivot)
    assert not _solve(singular, np.ones(5))[0]


@pytest.mark.parametrize("theta1_deg", [0.0, 75.0, 180.0])
def test_ldlt_on_the_crane_mass_matrix(theta1_deg):
    model = CraneModel(CraneParams())
    u = np.array([math.radians(theta1_deg), math.radians(50.0), 14.0, 3.0, 0.0, 0.0])
    q = model.static_equilibrium(u)
    M, f = model.mass_matrix_and_forces(q, np.full(5, 0.01), u, np.r_[0.2, 0.05, np.zeros(4)], np.zeros(6))
    ok, x = _solve(M, f)
    assert ok
    np.testing.assert_allclose(x, np.linalg.solve(M, f), rtol=1e-11, atol=1e-11 * np.max(np.abs(x)))


# --- the equations of motion as the integrators inline them and as the callers off their path call them
def _called(q, qd, u, ud, udd, P):
    """The equations of motion as the Python model and the statics compute them
    (``mass_matrix_and_forces_call``, compiled on its own)."""
    M = np.zeros((5, 5))
    f = np.zeros(5)
    eq.mass_matrix_and_forces_call(q, qd, u, ud, udd, P, M, f)
    return M, f


@njit(cache=False)
def _inlined(q, qd, u, ud, udd, P):
    """As the integrators compute them: the generated kernel inlined, given the cosines and sines."""
    M = np.zeros((5, 5))
    f = np.zeros(5)
    eq.mass_matrix_and_forces_trig(q, qd, u, ud, udd, P, M, f, eq.kinematics_trig(q, u, P))
    return M, f


def _own_trig(q, qd, u, ud, udd, P):
    """The generated kernel computing its own cosines and sines (libm's)."""
    from crane_env.physics.generated import truck_crane

    M = np.zeros((5, 5))
    f = np.zeros(5)
    truck_crane.equations(q, qd, u, ud, udd, P, M, f)
    return M, f


_DEFAULT_P = CraneModel(CraneParams()).P
_STATE = st.tuples(
    st.lists(st.floats(-0.02, 0.02), min_size=4, max_size=4),  # support compressions d [m]
    st.floats(-0.08, 0.08),  # bearing tilt xi4 [rad] (beyond SMALL_ANGLE too)
    st.lists(st.floats(-0.5, 0.5), min_size=5, max_size=5),  # their rates
    st.floats(-7.0, 7.0), st.floats(0.1, 1.4), st.floats(9.0, 28.0), st.floats(1.0, 20.0),  # theta1, theta2, eta1, eta2
    st.lists(st.floats(-0.3, 0.3), min_size=12, max_size=12),  # operating rates and accelerations
)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(_STATE)
def test_the_inlined_equations_equal_the_called_ones_to_the_last_bit(state):
    # the integrators inline the generated kernel, the batched one into a loop over its cranes; the
    # callers off their path call it compiled on its own: the same bits from either, and within
    # rounding of the kernel that takes libm's cosines and sines of the small angles too
    d, xi4, rates, th1, th2, e1, e2, ud_udd = state
    P = _DEFAULT_P
    q = np.array([*d, xi4])
    qd = np.array(rates)
    u = np.array([th1, th2, e1, e2, 0.0, 0.0])
    ud, udd = np.array(ud_udd[:6]), np.array(ud_udd[6:])
    M, f = _called(q, qd, u, ud, udd, P)
    Mi, fi = _inlined(q, qd, u, ud, udd, P)
    assert np.array_equal(M, Mi) and np.array_equal(f, fi)
    Mo, fo = _own_trig(q, qd, u, ud, udd, P)
    assert np.abs(M - Mo).max() <= 1e-13 * np.abs(M).max()
    assert np.abs(f - fo).max() <= 1e-12 * np.abs(f).max()
