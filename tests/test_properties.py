"""Property tests: physical relations that must hold for any crane data inside the design ranges.

Random crane data: every field of ``params.MODEL_RANGES`` drawn inside its range, the masses,
centres of mass and heights of the other bodies perturbed by up to +-20 % around the defaults, the
load up to 2 t (well inside the tipping load) and a random slew angle. The moments of the weights
are taken here from the gradient of the gravity potential along rigid rotations of the whole crane
(independent of the support-force code).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from crane_env.physics import CraneModel, CraneParams, Hold, OperatingProfile
from crane_env.physics.params import MODEL_RANGES
from crane_env.physics.profiles import OPERATING_NAMES

DEFAULT = CraneParams()
DEG = math.pi / 180.0
ZERO5 = np.zeros(5)
ZERO6 = np.zeros(6)
SIGNS = np.array([(1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)])  # S0..S3: (x, y) signs
PERTURBED = ("beam_rear_mass", "beam_front_mass", "beam_long_mass", "driver_cab_mass", "upper_mass",
             "upper_cg_x", "upper_cg_z", "counterweight_z", "boom_base_mass", "boom_tele_mass",
             "bearing_height", "bearing_x", "boom_pivot_x", "boom_pivot_z", "outrigger_center_x")
SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


@st.composite
def crane_data(draw) -> CraneParams:
    changes = {}
    for name, (lo, hi) in MODEL_RANGES.items():
        changes[name] = draw(st.floats(lo, hi))
    for name in PERTURBED:
        changes[name] = getattr(DEFAULT, name) * draw(st.floats(0.8, 1.2))
    changes["load_mass"] = draw(st.floats(0.0, 2000.0))
    return DEFAULT.replace(**changes)


@st.composite
def pose(draw) -> np.ndarray:
    return np.array([draw(st.floats(-math.pi, math.pi)), draw(st.floats(35 * DEG, 60 * DEG)),
                     draw(st.floats(DEFAULT.boom_base_length, 14.0)), 3.0, 0.0, 0.0])


def rectangle(p: CraneParams):
    xf = p.outrigger_center_x - p.outrigger_half_span_x
    xr = p.outrigger_center_x + p.outrigger_half_span_x
    return 0.5 * (xf + xr), 0.5 * (xr - xf), p.outrigger_half_span_y


def gravity_potential(model, q, u) -> float:
    """Potential energy of the weights alone: every term but the springs of supports and bearing
    (the frame-twist spring does not change under a rigid rotation)."""
    e = model.energy_terms(q, ZERO5, u, ZERO6)
    return sum(e[k] for k in ("Ep2", "Ep3", "Ep5", "Ep6", "Ep7", "Ep8"))


def weight_moments(model, q, u, h=1e-7):
    """(M_x, M_y) = (sum W y, sum W (x - x_c)) [N m] as derivatives of the gravity potential along a
    rigid roll (d_i = -y_i phi lifts the +y side, the truck's right, by y phi) and pitch (d_i = -(x_i - x_c) psi)."""
    xc, a, b = rectangle(model.params)
    out = []
    for direction in (-SIGNS[:, 1] * b, -SIGNS[:, 0] * a):
        dq = np.r_[direction, 0.0] * h
        out.append((gravity_potential(model, q + dq, u) - gravity_potential(model, q - dq, u)) / (2 * h))
    return out


def static_forces(params, u, contact="unilateral"):
    model = CraneModel(params, contact=contact)
    q = model.static_equilibrium(u)
    return model, q, model.support_forces(q, ZERO5)


@SETTINGS
@given(crane_data(), pose())
def test_static_forces_carry_the_weight_and_its_moments(params, u):
    model, q, F = static_forces(params, u)
    W = params.total_mass * params.gravity
    assert abs(F.sum() - W) < 1e-9 * W
    assert np.all(F >= 0.0)
    xc, a, b = rectangle(params)
    mx, my = weight_moments(model, q, u)
    assert abs(F @ (SIGNS[:, 1] * b) - mx) < 1e-7 * W * b
    assert abs(F @ (SIGNS[:, 0] * a) - my) < 1e-7 * W * a


@SETTINGS
@given(crane_data(), pose())
def test_rigid_plate_formula_with_a_stiff_chassis(params, u):
    """k_t -> infinity (Richardson extrapolation from 1e11 and 1e12 N m/rad, the twist compliance
    being proportional to 1/k_t): R_i = W/4 +- M_x/(4b) +- M_y/(4a)."""
    _, _, F11 = static_forces(params.replace(chassis_torsional_stiffness=1e11), u, "bilateral")
    model, q, F12 = static_forces(params.replace(chassis_torsional_stiffness=1e12), u, "bilateral")
    xc, a, b = rectangle(params)
    W = params.total_mass * params.gravity
    mx, my = weight_moments(model, q, u)
    R = W / 4 + SIGNS[:, 1] * mx / (4 * b) + SIGNS[:, 0] * my / (4 * a)
    assert np.abs(F12 - R).max() < 1e-4 * W
    F_inf = F12 + (F12 - F11) / 9.0
    assert np.abs(F_inf - R).max() < 1e-6 * W


@SETTINGS
@given(crane_data(), st.integers(0, 2**32 - 1))
def test_mass_matrix_symmetric_positive_definite(params, seed):
    rng = np.random.default_rng(seed)
    for supports in ("outriggers", "tyres"):
        model = CraneModel(params, supports=supports)
        for _ in range(10):
            q = np.r_[rng.uniform(-0.05, 0.05, 4), rng.uniform(-0.05, 0.05)]
            qd = rng.uniform(-0.1, 0.1, 5)
            u = np.array([rng.uniform(-math.pi, math.pi),
                          rng.uniform(params.boom_angle_min, params.boom_angle_max),
                          rng.uniform(params.boom_base_length, params.boom_length_max),
                          rng.uniform(params.rope_length_min, 20.0), 0.0, 0.0])
            M, _ = model.mass_matrix_and_forces(q, qd, u, rng.uniform(-0.2, 0.2, 6),
                                                rng.uniform(-0.2, 0.2, 6))
            assert np.abs(M - M.T).max() <= 1e-12 * np.abs(M).max()
            eig = np.linalg.eigvalsh(M)
            assert eig.min() > 1e-6 * eig.max()


@SETTINGS
@given(crane_data(), pose(), st.floats(0.005, 0.03))
def test_undamped_frozen_run_conserves_energy(params, u, kick):
    # RK4 loses about (h w)^6 / 72 of a mode's energy per substep: the substep resolves the highest
    # mode (h w <= 0.15: 5e-4 of its energy over the run). A fixed 1 ms, as before, lost 1e-3 of the
    # kinetic energy on stiff cranes inside the design ranges (top mode 43 Hz: h w = 0.27; the loss
    # fell 32x when h halved, the integrator's, not the model's)
    w_max = 2.0 * math.pi * CraneModel(params, contact="bilateral").natural_frequencies(u)[0].max()
    model = CraneModel(params, contact="bilateral", substep=min(0.001, 0.15 / w_max)).without_damping()
    q = model.static_equilibrium(u)
    x0 = np.r_[q, kick, -kick, 0.5 * kick, 0.0, 0.3 * kick]
    state = _held(model, u, 1.5, x0)
    E = np.array([model.total_energy(x[:5], x[5:], u, ZERO6) for x in state])
    T = np.array([sum(v for k, v in model.energy_terms(x[:5], x[5:], u, ZERO6).items()
                      if k.startswith("Ek")) for x in state])
    assert np.ptp(E) < 1e-3 * T.max()


@SETTINGS
@given(crane_data(), pose(), st.lists(st.floats(*MODEL_RANGES["bearing_rigidity"]), min_size=3,
                                      max_size=3))
def test_static_tilt_grows_as_bearing_rigidity_falls(params, u, rigidities):
    c_L = sorted(rigidities)
    assume(min(np.diff(c_L)) > 0.02 * c_L[0])
    tilt = [CraneModel(params.replace(bearing_rigidity=c)).static_equilibrium(u)[4] for c in c_L]
    assert tilt[0] != 0.0 and np.all(np.sign(tilt) == np.sign(tilt[0]))
    assert np.all(np.diff(np.abs(tilt)) < 0), (c_L, tilt)


def _held(model, u, t_end, x0):
    """The model's states over ``t_end`` seconds from ``x0`` with every operation held at ``u``."""
    prof = OperatingProfile(**{n: Hold(float(v)) for n, v in zip(OPERATING_NAMES, u, strict=True)})
    return model.simulate(prof, t_end, x0=x0).state


def _rest_modes(model, u):
    from crane_env.physics.statics import rest_modes

    qs, Phi, omega2, PhiTM = np.empty(5), np.empty((5, 5)), np.empty(5), np.empty((5, 5))
    q = model.static_equilibrium(u)
    ok = rest_modes(model.P, u, q * 1.01, qs, Phi, omega2, PhiTM)
    return ok, q, qs, Phi, omega2, PhiTM


@SETTINGS
@given(crane_data(), pose())
def test_rest_modes_are_the_linearised_model_s(params, u):
    """The compiled modes of the safety filter's terminal set against the model's own linearisation
    (central differences and scipy's generalised eigenproblem): the rest state, the frequencies and
    the mass normalisation."""
    model = CraneModel(params)
    ok, q, qs, Phi, omega2, PhiTM = _rest_modes(model, u)
    assume(np.all(q[:4] > 0.0))  # the terminal set needs every support down
    assert ok
    np.testing.assert_allclose(qs, q, rtol=1e-8, atol=1e-12)
    hz, _ = model.natural_frequencies(u, q)
    np.testing.assert_allclose(np.sqrt(omega2) / (2 * math.pi), hz, rtol=1e-4)
    np.testing.assert_allclose(PhiTM @ Phi, np.eye(5), atol=1e-8)


@pytest.mark.xfail(strict=True, reason="the five-DOF terminal set has no term for the damping's coupling of the modes")
def test_a_damped_stiff_mode_can_hand_energy_to_the_bearing_s_tilt_beyond_the_five_dof_bound():
    """A known gap of the five-DOF terminal set: the damping is not proportional, so a damped mode
    hands part of its energy to the others, and on this crane of the design ranges the third mode,
    started alone, takes support 0 to 1.7 times its modal reach (which is 1.4 % of its rest
    compression) while the reach's slack is 1.1. The seven-DOF set adds a share of the energy bound
    for it (``DAMPING_COUPLING``); the five-DOF one does not yet, so that its results stand."""
    from crane_env.envs.safety_filter import REACH_SLACK
    from crane_env.physics.statics import modal_amplitudes

    params = CraneParams(outrigger_half_span_x=2.0015832719822946, outrigger_half_span_y=2.456882155249887,
                         ground_stiffness=17677609.818618838, outrigger_stiffness=191519695.24182743,
                         support_damping_ratio=0.036772329434188414, tyre_stiffness=800001.0,
                         beam_rear_mass=1003.6463093903693, beam_front_mass=946.0684448924799, beam_long_mass=8118.0,
                         driver_cab_mass=1620.8111183337883, bearing_x=0.8302518606622008,
                         bearing_height=1.2090895593304551, bearing_rigidity=12579932.896351032, upper_mass=3999.96,
                         upper_cg_x=-0.3955867742180191, upper_cg_z=0.6783243297865692,
                         counterweight_mass=2108.7546035865494, counterweight_x=-1.952756316404865,
                         counterweight_z=0.6898172225504052, boom_pivot_x=-0.4932810550941527,
                         boom_pivot_z=1.9549756384971197, boom_base_mass=1481.5107239406418,
                         load_mass=831.3536986662011)
    u = np.array([0.05, 0.9815783278613026, 13.791372410187183, 3.0, 0.0, 0.0])
    model = CraneModel(params)
    ok, q, qs, Phi, omega2, PhiTM = _rest_modes(model, u)
    assert ok
    x0 = np.r_[qs + 1e-3 * Phi[:, 2], np.zeros(5)]
    A = np.empty(5)
    modal_amplitudes(x0, qs, PhiTM, omega2, A)
    reach = np.abs(Phi[:4]) @ A
    scale = 0.45 * np.min(qs[:4] / reach)
    x0 = np.r_[qs + scale * (x0[:5] - qs), scale * x0[5:]]
    state = _held(model, u, 6.0, x0)
    excursion = qs[:4] - state[:, :4].min(axis=0)
    assert np.all(excursion <= REACH_SLACK * scale * reach)


def _deviated(deviation, qs, Phi, omega2, scale):
    """A state about the rest state ``qs`` (coordinates, then rates): mode ``deviation`` (an int) from
    rest, or a random deviation (2 n numbers in [-1, 1]) of 1e-3 ``scale`` in the coordinates and
    1e-4 of the fastest mode's angular frequency in their rates."""
    n = len(qs)
    if isinstance(deviation, int):  # one mode, from rest
        return np.r_[qs + 1e-3 * Phi[:, deviation], np.zeros(n)]
    d = np.asarray(deviation)
    assume(np.any(d))
    return np.r_[qs + 1e-3 * d[:n] * scale, 1e-4 * d[n:] * np.sqrt(omega2.max())]


def _sway_rest_modes(model, u):
    from crane_env.physics import sway

    qs, Phi, omega2, PhiTM = np.empty(7), np.empty((7, 7)), np.empty(7), np.empty((7, 7))
    q = model.static_equilibrium(u)
    ok = sway.rest_modes(model.P, model.swing_damping_ratio, u, q[:5] * 1.01, qs, Phi, omega2, PhiTM)
    return ok, q, qs, Phi, omega2, PhiTM


@settings(SETTINGS, max_examples=30)
@given(crane_data(), pose())
def test_the_seven_dof_rest_modes_are_the_linearised_model_s(params, u):
    """The safety filter's terminal set with the load on its rope: the rest state is the seven-DOF
    static state (the five-DOF one, the load plumb), the seven frequencies and mode shapes those of
    the model's own linearisation, mass-normalised."""
    assume(params.load_mass > 0.0)  # the pendulum is the load
    model = CraneModel(params, load="pendulum")
    ok, q, qs, Phi, omega2, PhiTM = _sway_rest_modes(model, u)
    assume(np.all(q[:4] > 0.0))
    assert ok
    np.testing.assert_allclose(qs, q, rtol=1e-8, atol=1e-12)
    hz, _ = model.natural_frequencies(u, q)
    np.testing.assert_allclose(np.sqrt(omega2) / (2 * math.pi), hz, rtol=1e-4)
    np.testing.assert_allclose(PhiTM @ Phi, np.eye(7), atol=1e-8)


@settings(SETTINGS, max_examples=30)
@given(crane_data(), pose(), st.one_of(st.integers(0, 6), st.lists(st.floats(-1.0, 1.0), min_size=14, max_size=14)),
       st.floats(0.2, 0.95), st.booleans())
def test_free_oscillation_with_the_load_swinging_stays_inside_the_modal_bound(params, u, deviation, size, damped):
    """The terminal set is invariant with the load on its rope too: with the drives at rest every
    support's compression stays above qs_i (1 - SWING_SLACK phi_A^2) - s r_i - c e_i, r_i the linear
    reach of the seven modal amplitudes of the initial state
    (:func:`crane_env.physics.sway.modal_amplitudes`; the swing's two modes bounded together by their
    energy), phi_A the swing angles' reach and e_i the energy bound of the crane's modes (c =
    DAMPING_COUPLING: the damping hands energy between the modes), over 11 s (three periods of the
    swing), for one mode or a random deviation (the swing's included) kept ``size`` of the way to
    lifting by the linear bound and within the set's largest swing."""
    from crane_env.envs.safety_filter import DAMPING_COUPLING, MAX_TERMINAL_SWING, REACH_SLACK, SWING_SLACK
    from crane_env.physics import sway

    assume(params.load_mass >= 100.0)
    model = CraneModel(params, load="pendulum")
    ok, q, qs, Phi, omega2, PhiTM = _sway_rest_modes(model, u)
    assume(ok)
    z0 = _deviated(deviation, qs, Phi, omega2, np.r_[np.abs(qs[:4]), 0.1, 10.0, 10.0])
    env_order = lambda z: np.r_[z[0:5], z[7:12], z[5:7], z[12:14]]  # noqa: E731
    A = np.empty(7)
    sway.modal_amplitudes(env_order(z0), qs, PhiTM, omega2, A)
    # the documented bound: the swing pair (the two modes with the most modal mass in the swing
    # angles) bounded together by their energy, every other mode by its amplitude
    pair = np.argsort(np.einsum("mj,jm->m", PhiTM[:, 5:7], Phi[5:7]))[-2:]
    rest = np.setdiff1d(np.arange(7), pair)
    bound = (np.abs(Phi[:, rest]) @ A[rest]
             + np.sqrt((Phi[:, pair] ** 2 / omega2[pair]).sum(axis=1)) * np.sqrt((omega2[pair] * A[pair] ** 2).sum()))
    reach, swing = bound[:4], bound[5:7].max()
    scale = size * min(np.min(qs[:4] / reach), MAX_TERMINAL_SWING / (REACH_SLACK * swing))
    z0 = np.r_[qs + scale * (z0[:7] - qs), scale * z0[7:]]
    reach, swing = scale * reach, scale * swing
    if not damped:
        model = model.without_damping()
    state = _held(model, u, 11.0, z0)
    excursion = qs[:4] - state[:, :4].min(axis=0)
    energy = np.sqrt((Phi[:4] ** 2 / omega2).sum(axis=1)) * np.sqrt((omega2[rest] * (scale * A[rest]) ** 2).sum())
    assert np.all(excursion <= REACH_SLACK * reach + SWING_SLACK * swing**2 * qs[:4] + DAMPING_COUPLING * energy)
    assert np.abs(state[:, 5:7]).max() <= MAX_TERMINAL_SWING  # inside the range the slack was checked in


@settings(SETTINGS, max_examples=30)
@given(crane_data(), pose(), st.one_of(st.integers(0, 4), st.lists(st.floats(-1.0, 1.0), min_size=10, max_size=10)),
       st.floats(0.2, 0.95), st.booleans())
def test_free_oscillation_stays_inside_the_modal_bound(params, u, deviation, size, damped):
    """The safety filter's terminal set is invariant: with the drives at rest, every support's
    compression stays above qs_i - s sum_m |Phi_im| A_m (the modal amplitudes of the initial state, s
    the filter's ``REACH_SLACK`` for the model's nonlinearity) over 6 s of the compiled model, with
    and without damping, for one mode or a random deviation that the linear bound keeps ``size`` of
    the way to lifting. Damped, the linear bound itself holds to 1 %."""
    from crane_env.envs.safety_filter import REACH_SLACK
    from crane_env.physics.statics import modal_amplitudes

    model = CraneModel(params)
    ok, q, qs, Phi, omega2, PhiTM = _rest_modes(model, u)
    assume(ok)
    x0 = _deviated(deviation, qs, Phi, omega2, np.r_[np.abs(qs[:4]), 0.1])
    A = np.empty(5)
    modal_amplitudes(x0, qs, PhiTM, omega2, A)
    reach = np.abs(Phi[:4]) @ A
    scale = size * np.min(qs[:4] / reach)  # the closest support ``size`` of the way to lifting
    x0 = np.r_[qs + scale * (x0[:5] - qs), scale * x0[5:]]
    reach *= scale
    if not damped:
        model = model.without_damping()
    state = _held(model, u, 6.0, x0)  # three periods of the slowest mode at least
    excursion = qs[:4] - state[:, :4].min(axis=0)
    assert np.all(excursion <= REACH_SLACK * reach)
    if damped:
        assert np.all(excursion <= 1.01 * reach)
