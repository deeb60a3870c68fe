"""The linear analysis of benchmarks/integrator_study.py against textbook facts (no kernel compiled:
only numpy on the schemes' amplification matrices, and the manoeuvre's bookkeeping)."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "integrator_study.py"
_spec = importlib.util.spec_from_file_location("integrator_study", _PATH)
S = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("integrator_study", S)  # its dataclass looks its module up there
_spec.loader.exec_module(S)


@pytest.mark.parametrize("scheme, limit", [(S.RK4, 2.0 * math.sqrt(2.0)), (S.SSPRK3, math.sqrt(3.0)),
                                           (S.VV, 2.0), (S.VV_CARRY, 2.0)])
def test_undamped_stability_limits_are_the_textbook_ones(scheme, limit):
    # RK4: 2 sqrt 2 on the imaginary axis; any 3-stage RK3: sqrt 3; Stormer-Verlet: omega h < 2
    assert S.stability_limit(scheme, 0.0) == pytest.approx(limit, abs=1.5e-3)


@pytest.mark.parametrize("scheme, order", [(S.RK4, 4), (S.SSPRK3, 3), (S.VV, 2)])
def test_measured_orders(scheme, order):
    assert S.observed_order(scheme) == pytest.approx(order, abs=0.1)


def test_explicit_damping_lowers_verlet_limit_and_raises_rk4s():
    assert S.stability_limit(S.VV, 0.3) < S.stability_limit(S.VV, 0.1) < 2.0
    assert S.stability_limit(S.RK4, 0.1) > 2.0 * math.sqrt(2.0)


def test_period_map_of_n_steps_is_the_nth_power_of_one():
    Aq = np.array([[-4.0, 1.0], [1.0, -9.0]])
    Av = np.array([[-0.2, 0.0], [0.05, -0.3]])
    for code in (S.RK4, S.SSPRK3, S.VV_CARRY):
        one = S.period_map(code, 1, 0.01, Aq, Av)
        np.testing.assert_allclose(S.period_map(code, 5, 0.01, Aq, Av), np.linalg.matrix_power(one, 5), rtol=1e-12)
    # vv starts every period from a fresh q'' = Aq q + Av q': the same as vv_carry started so
    E = np.vstack([np.eye(4), np.hstack([Aq, Av])])
    np.testing.assert_allclose(S.period_map(S.VV, 5, 0.01, Aq, Av), (S.period_map(S.VV_CARRY, 5, 0.01, Aq, Av) @ E)[:4],
                               rtol=1e-12)


def test_manoeuvre_stays_in_the_actuator_limits_and_stops():
    from crane_env.envs.config import ActuatorLimits

    lim = ActuatorLimits()
    udd = S.manoeuvre_commands()
    U0, V0 = S.manoeuvre_start(udd, np.zeros(6))
    for col, k in ((0, 0), (1, 1), (3, 3)):
        assert np.max(np.abs(udd[:, col])) == pytest.approx(lim.accels[k])
        assert np.max(np.abs(V0[:, col])) <= lim.rates[k] + 1e-12
    np.testing.assert_allclose(V0[-1], 0.0, atol=1e-12)
    assert U0[40, 1] == pytest.approx(S.LUFF_ANGLE)  # the luff: 2 s up, 2 s braking


@pytest.mark.parametrize("wh", [0.5, 3.0, 30.0])
def test_newmark_average_acceleration_is_the_trapezoidal_rule(wh):
    # undamped: no amplitude error at any step (|lambda| = 1), the numerical frequency of the
    # trapezoidal rule, tan(omega~ h / 2) = omega h / 2, i.e. the phase per step 2 atan(omega h / 2)
    lam = np.linalg.eigvals(S.period_map(S.NM, 1, 1.0, np.array([[-wh * wh]]), np.array([[0.0]])))
    np.testing.assert_allclose(np.abs(lam), 1.0, atol=1e-12)
    assert np.max(np.abs(np.angle(lam))) == pytest.approx(2.0 * math.atan(wh / 2.0), rel=1e-12)
    assert S.stability_limit(S.NM, 0.0) == pytest.approx(4.499)  # stable on the whole grid
    assert S.observed_order(S.NM) == pytest.approx(2.0, abs=0.1)


def test_newmark_explicit_remainder_can_destabilise_it():
    # what nm leaves explicit limits it: with nothing implicit, its steps are stable up to omega h = 2
    # only (as the central difference); with the stiffness implicit, at any omega h
    zero = (np.zeros((1, 1)), np.zeros((1, 1)))
    for wh, explicit_stable in ((1.9, True), (2.1, False), (30.0, False)):
        Aq, Av = np.array([[-wh * wh]]), np.array([[0.0]])
        rho = S.spectral_radius_per_step(S.NM_CARRY, 1, 1.0, Aq, Av, implicit=zero)
        assert (rho <= 1.0 + 1e-12) == explicit_stable
        assert S.spectral_radius_per_step(S.NM_CARRY, 1, 1.0, Aq, Av) == pytest.approx(1.0, abs=1e-12)
    Aq, Av = np.array([[-9.0]]), np.array([[-0.3]])
    one = S.period_map(S.NM_CARRY, 1, 0.1, Aq, Av)
    np.testing.assert_allclose(S.period_map(S.NM_CARRY, 4, 0.1, Aq, Av), np.linalg.matrix_power(one, 4), rtol=1e-12)


def test_stiff_parts_are_the_supports_twist_and_bearing_of_the_model():
    from crane_env.physics import CraneModel
    from crane_env.physics.parameters import REFERENCE_U

    model = CraneModel()
    q = model.static_equilibrium(REFERENCE_U)
    Ks, Cs = np.zeros((5, 5)), np.zeros((5, 5))
    S.stiff_parts.py_func(q, np.zeros(5), model.P, Ks, Cs)
    # the stiffness that omega_max is computed from (built from the geometry, not from P)
    M, _ = model.mass_matrix_and_forces(np.zeros(5), np.zeros(5), REFERENCE_U, np.zeros(6), np.zeros(6))
    w2 = np.linalg.eigvals(np.linalg.solve(M, Ks)).real.max()
    assert math.sqrt(w2) == pytest.approx(S.highest_frequency(model, REFERENCE_U), rel=1e-9)
    # at rest every damping force is a stiff one: the linearisation's C (finite differences of the
    # equations of motion) is C_s; its K is K_s plus the geometric stiffness of gravity
    _, C, K = model.linearize(q, REFERENCE_U)
    np.testing.assert_allclose(Cs, C, rtol=1e-6, atol=1e-6 * np.abs(C).max())
    assert np.abs(K - Ks).max() < 0.05 * np.abs(Ks).max()
    # a lifted support (unilateral) carries no spring or damper
    q_lift = q.copy()
    q_lift[0] = -1e-3
    S.stiff_parts.py_func(q_lift, np.zeros(5), model.P, Ks, Cs)
    assert Cs[0, 0] == 0.0 and Cs[1, 1] > 0.0
    kt = Ks[0, 1] * -1.0  # twist only
    assert Ks[0, 0] == pytest.approx(kt)
