"""crane_env.physics.declaration: a model declared once, its equations derived by sympy's Kane's
method and generated as a numba kernel; checked on the spherical pendulum (the load on its rope)
against its equations derived by hand, its small-swing period and its energy, and on the rope below
a slewing arm against the conical pendulum of a steady slew."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("sympy")

from crane_env.physics.declaration import (  # noqa: E402
    compile_source,
    generate,
    slewing_pendulum,
    spherical_pendulum,
)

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


NONE = np.zeros(0)  # the spherical pendulum has no prescribed operation


def kernel(q, qd, p):
    M, f = np.empty((2, 2)), np.empty(2)
    KERNEL(np.asarray(q, float), np.asarray(qd, float), NONE, NONE, NONE, np.asarray(p, float), M, f)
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
    assert SOURCE.startswith("def kernel(q, qd, u, ud, udd, p, M, f):") and "spherical pendulum" in SOURCE


SLEWING = compile_source(generate(slewing_pendulum()))


@pytest.mark.parametrize(("omega", "R", "L"), [(0.15, 10.0, 8.0), (0.3, 6.0, 3.0), (-0.2, 15.0, 20.0)])
def test_in_a_steady_slew_the_load_settles_at_the_conical_pendulum_angle(omega, R, L):
    """The arm slewing at a constant rate from rest: with damping the swing settles outward at the
    angle phi of tan phi = omega^2 r / g, r = R + L sin phi the load's radius (the conical pendulum),
    with no swing along the slew."""
    m, g = 1000.0, 9.81
    c = 2 * 0.3 * m * L * L * math.sqrt(g / L)  # 30 % of critical damping on the small swing
    p = np.array([m, L, R, g, c])
    ud, udd = np.array([omega]), np.zeros(1)
    M, f = np.empty((2, 2)), np.empty(2)

    def deriv(t, x):
        SLEWING(x[:2], x[2:], np.array([omega * t]), ud, udd, p, M, f)
        return np.r_[x[2:], np.linalg.solve(M, f)]

    x, dt = np.zeros(4), 0.01
    for k in range(int(90.0 / dt)):
        t = k * dt
        k1 = deriv(t, x)
        k2 = deriv(t + dt / 2, x + dt / 2 * k1)
        k3 = deriv(t + dt / 2, x + dt / 2 * k2)
        k4 = deriv(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    alpha, beta = x[:2]
    phi = -beta  # outward
    assert abs(alpha) < 1e-6 and np.abs(x[2:]).max() < 1e-6
    assert phi > 0 and math.tan(phi) == pytest.approx(omega**2 * (R + L * math.sin(phi)) / g, rel=1e-5)
    assert math.tan(phi) == pytest.approx(omega**2 * R / g, rel=0.25)  # to first order: the tip's radius


def test_a_declaration_that_moves_with_an_undeclared_function_is_refused_in_one_line():
    from crane_env.physics.declaration import Declaration, Parts

    def build(sm, q, qd, u, p):
        N = sm.ReferenceFrame("N")
        O = sm.Point("O")
        O.set_vel(N, 0)
        drift = sm.dynamicsymbols("drift")  # neither a coordinate nor a prescribed operation
        load = O.locatenew("load", q["x"] * N.x + drift * N.y)
        load.set_vel(N, qd["x"] * N.x + drift.diff(sm.dynamicsymbols._t) * N.y)
        return Parts(frame=N, bodies=(sm.Particle("m", load, p["m"]),), loads=((load, -p["m"] * drift * N.x),))

    with pytest.raises(ValueError, match="drift") as e:
        generate(Declaration("bad", ("x",), ("m",), build))
    assert "\n" not in str(e.value)
