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
    Declaration,
    Parts,
    compile_source,
    generate,
    located,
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


def mast() -> Declaration:
    """A mast on a soft base (heave ``z`` on a spring and damper, roll ``a`` on a torsion spring about
    an axis ``d`` below the base) that slews by the prescribed ``theta``, carrying a cab, a
    counterweight with an anisotropic inertia, a boom luffed by the prescribed ``psi`` and a load
    hanging plumb the prescribed ``rope`` below the boom's tip, under ``Parts.gravity``: four bodies
    the generator sums as one rigid assembly."""

    def build(sm, q, qd, u, p):
        t = sm.dynamicsymbols._t
        kd = {q[n].diff(t): qd[n] for n in q}
        N = sm.ReferenceFrame("N")
        R = N.orientnew("R", "Axis", (q["a"], N.x))
        S = R.orientnew("S", "Axis", (u["theta"], R.z))
        B = S.orientnew("B", "Axis", (-u["psi"], S.y))
        for F in (R, S, B):
            F.set_ang_vel(N, F.ang_vel_in(N).subs(kd))
        O = sm.Point("O")
        O.set_vel(N, 0)

        def point(name, r):
            return located(O, N, name, r, kd)

        base = q["z"] * N.z + p["d"] * R.z
        pivot = base + p["h"] * S.z + p["e"] * S.x
        tip = pivot + p["l"] * B.x
        iso = p["k"] * (sm.outer(S.x, S.x) + sm.outer(S.y, S.y) + sm.outer(S.z, S.z))
        aniso = p["i1"] * sm.outer(S.x, S.x) + p["i2"] * sm.outer(S.y, S.y) + p["i3"] * sm.outer(S.z, S.z)
        rod = p["mb"] * p["l"] ** 2 / 12 * (sm.outer(B.y, B.y) + sm.outer(B.z, B.z))
        cab, weight = point("cab", base + p["h"] / 2 * S.z), point("weight", base - p["w"] * S.x + p["h"] * S.z)
        boom, hook = point("boom", pivot + p["l"] / 2 * B.x), point("hook", tip - u["rope"] * N.z)
        bodies = (sm.RigidBody("cab", cab, S, p["mc"], (iso, cab)),
                  sm.RigidBody("weight", weight, S, p["mw"], (aniso, weight)),
                  sm.RigidBody("boom", boom, B, p["mb"], (rod, boom)), sm.Particle("load", hook, p["mq"]))
        base_point = point("base", base)
        potential = p["kz"] * q["z"] ** 2 / 2 + p["ka"] * q["a"] ** 2 / 2
        return Parts(frame=N, bodies=bodies, loads=((base_point, -p["cz"] * qd["z"] * N.z),), potential=potential,
                     origin=O, gravity=-p["g"] * N.z)

    parameters = ("mc", "mw", "mb", "mq", "k", "i1", "i2", "i3", "h", "e", "l", "w", "d", "kz", "ka", "cz", "g")
    return Declaration("mast", ("z", "a"), parameters, build, prescribed=("theta", "psi", "rope"), simplify=False)


MAST = mast()
MAST_KERNEL = compile_source(generate(MAST))


def _evaluated(declaration, expressions, q, qd, u, ud, udd, p):
    """The declaration's sympy expressions at a state (derivatives of the prescribed functions first)."""
    import sympy as sp

    qs, qds, us, ps = declaration.symbols()[:4]
    t = sp.Symbol("t")
    values = {}
    for k, name in enumerate(declaration.prescribed):
        values[us[name].diff(t, 2)] = udd[k]
        values[us[name].diff(t)] = ud[k]
        values[us[name]] = u[k]
    for k, name in enumerate(declaration.coordinates):
        values[qds[name]] = qd[k]
        values[qs[name]] = q[k]
    values.update({ps[name]: v for name, v in zip(declaration.parameters, p, strict=True)})
    return np.array([[float(e.xreplace(values)) for e in row] for row in expressions.tolist()])


def _kernel_and_kanes(declaration, kernel, q, qd, u, ud, udd, p):
    """(M, f) of the generated ``kernel`` and of sympy's KanesMethod (:meth:`Declaration.equations`)
    at one state."""
    n = len(declaration.coordinates)
    M, f = np.empty((n, n)), np.empty(n)
    kernel(*(np.asarray(a, float) for a in (q, qd, u, ud, udd, p)), M, f)
    Mk, fk, *_ = declaration.equations()
    state = (q, qd, u, ud, udd, p)
    return M, f, _evaluated(declaration, Mk, *state), _evaluated(declaration, fk, *state)[:, 0]


def _is_kanes_method(declaration, seed=0):
    """The generated kernel of ``declaration`` equals sympy's KanesMethod at a random state."""
    rng = np.random.default_rng(seed)
    n, m, k = len(declaration.coordinates), len(declaration.prescribed), len(declaration.parameters)
    q, qd = rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n)
    u, ud, udd = rng.uniform(0.5, 1.5, m), rng.uniform(-0.5, 0.5, m), rng.uniform(-0.5, 0.5, m)
    p = rng.uniform(0.5, 2.0, k)
    M, f, Me, fe = _kernel_and_kanes(declaration, compile_source(generate(declaration)), q, qd, u, ud, udd, p)
    np.testing.assert_allclose(M, Me, rtol=1e-12, atol=1e-12 * np.abs(Me).max())
    np.testing.assert_allclose(f, fe, rtol=1e-12, atol=1e-12 * np.abs(fe).max())


def gimbal(case: str) -> Declaration:
    """A rigid body and a particle on a two-axis gimbal (``a`` about z, then ``b`` about the turned
    x), under gravity along -y: ``case`` "about the pivot" gives the body's inertia tensor, with
    products of inertia, about the pivot instead of its mass centre; "velocity only" adds a spring
    on a point declared by its velocity alone (no position); "moving origin" moves the origin."""

    def build(sm, q, qd, u, p):
        t = sm.dynamicsymbols._t
        kd = {q[n].diff(t): qd[n] for n in q}
        N = sm.ReferenceFrame("N")
        A = N.orientnew("A", "Axis", (q["a"], N.z))
        B = A.orientnew("B", "Axis", (q["b"], A.x))
        A.set_ang_vel(N, qd["a"] * N.z)
        B.set_ang_vel(A, qd["b"] * A.x)
        O = sm.Point("O")
        O.set_vel(N, u["s"].diff(t) * N.x if case == "moving origin" else 0)
        G = located(O, N, "G", p["l"] * B.y + p["h"] * A.x, kd)
        H = located(O, N, "H", p["l"] * B.y - u["s"] * N.y, kd)
        I = sm.inertia(B, p["i1"], p["i2"], p["i3"], p["i12"], p["i23"], 0)
        bodies = (sm.RigidBody("b", G, B, p["m"], (I, O if case == "about the pivot" else G)),
                  sm.Particle("hook", H, p["mq"]))
        loads = ()
        if case == "velocity only":
            S = sm.Point("S")
            S.set_vel(N, qd["a"] * p["l"] * N.y)
            loads = ((S, -p["k"] * N.y),)
        return Parts(frame=N, bodies=bodies, loads=loads, origin=O, gravity=-p["g"] * N.y)

    return Declaration(f"gimbal, {case}", ("a", "b"), ("m", "mq", "l", "h", "i1", "i2", "i3", "i12", "i23", "k", "g"),
                       build, prescribed=("s",), simplify=False)


@pytest.mark.parametrize("case", ["about the centre", "about the pivot", "velocity only"])
def test_bodies_declared_every_way_sympy_allows_give_kanes_method(case):
    """An inertia tensor with products of inertia, given about the mass centre or about another
    point; a particle hanging a prescribed length below a point of the rigid body (one assembly); a
    load on a point declared by its velocity alone: the kernel is sympy's KanesMethod."""
    _is_kanes_method(gimbal(case))


def test_a_moving_origin_is_refused_in_one_line():
    with pytest.raises(ValueError, match="origin O is not fixed in the inertial frame") as e:
        generate(gimbal("moving origin"))
    assert "\n" not in str(e.value)


@settings(max_examples=15, deadline=None)
@given(q=st.lists(st.floats(-0.3, 0.3), min_size=2, max_size=2), qd=st.lists(rate, min_size=2, max_size=2),
       u=st.tuples(st.floats(-3.1, 3.1), st.floats(0.0, 1.3), st.floats(1.0, 12.0)),
       ud=st.lists(rate, min_size=3, max_size=3), udd=st.lists(rate, min_size=3, max_size=3))
def test_a_rigid_assembly_summed_as_one_body_is_kanes_method(q, qd, u, ud, udd):
    """The generator sums the four bodies moving with the mast as one rigid assembly (one group of
    Kane's sums besides the energies' and the loads'), with gravity in its resultant; its kernel equals
    sympy's ``KanesMethod`` expanded over every body (:meth:`Declaration.equations`)."""
    assert len(MAST.assembly()[1]) == 3
    p = (900.0, 1500.0, 400.0, 2500.0, 350.0, 120.0, 800.0, 300.0, 2.5, 0.6, 9.0, 1.8, 0.7, 4e6, 9e6, 2e4, 9.81)
    M, f, Me, fe = _kernel_and_kanes(MAST, MAST_KERNEL, q, qd, u, ud, udd, p)
    np.testing.assert_allclose(M, Me, rtol=1e-10, atol=1e-10 * np.abs(Me).max())
    np.testing.assert_allclose(f, fe, rtol=1e-9, atol=1e-9 * np.abs(fe).max())
