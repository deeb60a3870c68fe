"""crane_env.physics.declaration: a model declared once, its equations derived by sympy's Kane's
method and generated as a numba kernel; checked on the spherical pendulum (the load on its rope)
against its equations derived by hand, its small-swing period and its energy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("sympy")

from crane_env.physics.declaration import compile_source, generate, spherical_pendulum  # noqa: E402

DECLARED = spherical_pendulum()
SOURCE = generate(DECLARED)
KERNEL = compile_source(SOURCE)


def by_hand(q, qd, p):
    """M and f of the spherical pendulum from T = m L^2 (b'^2 + cos^2 b a'^2) / 2, V = -m g L cos a cos b
    and the dissipation c (a'^2 + b'^2) / 2 (Lagrange's equations, derived by hand)."""
    a, b = q
    ad, bd = qd
    m, L, g, c = p
    M = np.array([[m * L * L * math.cos(b) ** 2, 0.0], [0.0, m * L * L]])
    f = np.array([2 * m * L * L * math.sin(b) * math.cos(b) * ad * bd - m * g * L * math.sin(a) * math.cos(b) - c * ad,
                  -m * L * L * math.sin(b) * math.cos(b) * ad * ad - m * g * L * math.cos(a) * math.sin(b) - c * bd])
    return M, f


def kernel(q, qd, p):
    M, f = np.empty((2, 2)), np.empty(2)
    KERNEL(np.asarray(q, float), np.asarray(qd, float), np.asarray(p, float), M, f)
    return M, f


angle = st.floats(-1.4, 1.4)
rate = st.floats(-3.0, 3.0)


@settings(max_examples=60, deadline=None)
@given(a=angle, b=angle, ad=rate, bd=rate, m=st.floats(100.0, 2e4), L=st.floats(0.5, 40.0), c=st.floats(0.0, 1e4))
def test_the_generated_equations_are_the_hand_derived_ones(a, b, ad, bd, m, L, c):
    p = (m, L, 9.81, c)
    M, f = kernel((a, b), (ad, bd), p)
    Mh, fh = by_hand((a, b), (ad, bd), p)
    scale = m * L * L
    np.testing.assert_allclose(M, Mh, rtol=1e-12, atol=1e-12 * scale)
    np.testing.assert_allclose(f, fh, rtol=1e-10, atol=1e-10 * scale * (1.0 + ad * ad + bd * bd + 9.81 / L) + 1e-10 * c)


@pytest.mark.parametrize("L", [2.0, 10.0, 30.0])
def test_the_small_swing_period_is_two_pi_root_l_over_g(L):
    p = np.array([1500.0, L, 9.81, 0.0])
    h = 1e-6
    M, f0 = kernel((0.0, 0.0), (0.0, 0.0), p)
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        _, f1 = kernel(e, (0.0, 0.0), p)
        omega = math.sqrt(-(f1[j] - f0[j]) / h / M[j, j])
        assert 2 * math.pi / omega == pytest.approx(2 * math.pi * math.sqrt(L / 9.81), rel=1e-6)


def _rk4(q, qd, p, dt, steps):
    def acc(q, qd):
        M, f = kernel(q, qd, p)
        return np.linalg.solve(M, f)

    x = np.r_[q, qd].astype(float)
    for _ in range(steps):
        def deriv(x):
            return np.r_[x[2:], acc(x[:2], x[2:])]
        k1 = deriv(x)
        k2 = deriv(x + 0.5 * dt * k1)
        k3 = deriv(x + 0.5 * dt * k2)
        k4 = deriv(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def _energy(x, p):
    m, L, g, _ = p
    a, b, ad, bd = x
    return 0.5 * m * L * L * (bd * bd + math.cos(b) ** 2 * ad * ad) - m * g * L * math.cos(a) * math.cos(b)


def test_without_damping_the_energy_is_conserved_and_damping_dissipates_it():
    x0 = np.array([0.5, -0.3, 0.2, 0.4])
    p = np.array([2000.0, 8.0, 9.81, 0.0])
    x = _rk4(x0[:2], x0[2:], p, 1e-3, 5000)
    e0 = _energy(x0, p)
    assert abs(_energy(x, p) - e0) < 1e-8 * abs(e0)
    damped = p.copy()
    damped[3] = 5e3
    assert _energy(_rk4(x0[:2], x0[2:], damped, 1e-3, 5000), damped) < e0 - 1e-3 * abs(e0)


def test_the_generated_source_is_the_same_text_each_time_and_names_its_model():
    assert generate(spherical_pendulum()) == SOURCE
    assert SOURCE.startswith("def kernel(q, qd, p, M, f):") and "spherical pendulum" in SOURCE
