"""Physics checks of the five-DOF truck-crane model (docs/model.md section 12 and more).

Every test asserts a physical relation, never the default data's outcome: the default parameter
values may be retuned. Tolerances are a few times the error measured with a correct model, so that a
wrong term (a factor, a sign, a missing body) fails them by orders of magnitude.

Independent references used here:

* ``_ReferenceKinematics``: the bodies' positions and orientations written out again from the model
  description (docs/model.md sections 1-2 and the docstrings of ``params`` / ``equations``), with rotation
  matrices in numpy. Velocities come from finite differences of these positions in time, so the
  energies it gives do not share any code with the compiled kernels.
* Lagrange's equations evaluated by finite differences of the model's own named energy functions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from crane_env.physics import CraneModel, CraneParams, Hold, OperatingProfile, SmoothRamp, lagrange
from crane_env.physics.cases import paper_cases
from crane_env.physics.lagrange import kinetic_energy, lagrange_forces, lagrange_mass_matrix, potential_energy
from crane_env.physics.profiles import OPERATING_NAMES
from crane_env.physics.stability import (
    CONDITIONALLY_STABLE,
    STABLE,
    UNSTABLE,
    stability_class,
    summarize_stability,
)

DEG = math.pi / 180.0
#: the paper's slewing pose: boom to the rear, 45 deg, one section out, 3 m rope
U_REF = np.array([0.0, 45 * DEG, 12.342, 3.0, 0.0, 0.0])
ZERO5 = np.zeros(5)
ZERO6 = np.zeros(6)
#: support numbering (params.py): S0 rear left, S1 front left, S2 front right, S3 rear right;
#: (sign along x, rear = +x; sign along y, the truck's right = +y: x rear, y right, z up)
SIGNS = np.array([(1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)])
#: mirror image in the x-z plane swaps right and left: S0 <-> S3, S1 <-> S2
MIRROR = [3, 2, 1, 0]
#: on tyres the crane carries the travel case's load (the paper's 3 t over the rear may tip it)
TRAVEL_CASE = next(c for c in paper_cases() if c.case == "travel")
EK = ["Ek1", "Ek2", "Ek3", "Ek4", "Ek5", "Ek6"]
EP = ["Ep1", "Ep2", "Ep3", "Ep4", "Ep5", "Ep6", "Ep7", "Ep8"]


# ------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------
def hold_profile(u) -> OperatingProfile:
    """All six operating values frozen at u."""
    return OperatingProfile(**{n: Hold(float(v)) for n, v in zip(OPERATING_NAMES, u, strict=True)})


kinetic = kinetic_energy
potential = potential_energy


def dissipation_function(model, q, qd) -> float:
    """Phi1 + Phi2 [W] (does not depend on the operating values)."""
    e = model.energy_terms(q, qd, U_REF, ZERO6)
    return e["Phi1"] + e["Phi2"]


def energy_history(model, result):
    """(E, T) at every sample of a run: total energy and kinetic energy [J]."""
    E = np.empty(len(result.t))
    T = np.empty(len(result.t))
    for i, (x, u, ud) in enumerate(zip(result.state, result.u, result.ud, strict=True)):
        E[i] = model.total_energy(x[:5], x[5:], u, ud)
        T[i] = kinetic(model, x[:5], x[5:], u, ud)
    return E, T


def rectangle(params: CraneParams, supports: str = "outriggers"):
    """(x_front, x_rear, half width) of the support rectangle, from the crane data."""
    if supports == "outriggers":
        return (params.outrigger_center_x - params.outrigger_half_span_x,
                params.outrigger_center_x + params.outrigger_half_span_x,
                params.outrigger_half_span_y)
    return params.front_axle_x, params.rear_axle_x, params.tyre_half_track


def params_for(supports: str) -> CraneParams:
    return TRAVEL_CASE.params() if supports == "tyres" else CraneParams()


def support_points(params: CraneParams, supports: str = "outriggers") -> np.ndarray:
    xf, xr, b = rectangle(params, supports)
    xc, a = 0.5 * (xf + xr), 0.5 * (xr - xf)
    return np.column_stack([xc + SIGNS[:, 0] * a, SIGNS[:, 1] * b])


def random_state(rng, params: CraneParams):
    """A state and operating values inside the crane's working range (support compressions a few
    mm, tilt within 1 deg, rates of the order of the paper's)."""
    q = np.r_[rng.uniform(0.0005, 0.012, 4), rng.uniform(-0.02, 0.02)]
    qd = rng.uniform(-0.05, 0.05, 5)
    u = np.array([
        rng.uniform(-math.pi, math.pi),
        rng.uniform(params.boom_angle_min, params.boom_angle_max),
        rng.uniform(params.boom_base_length, params.boom_length_max),
        rng.uniform(params.rope_length_min, min(params.rope_length_max, 20.0)),
        rng.uniform(-5, 5),
        rng.uniform(-5, 5),
    ])
    ud = np.array([rng.uniform(-0.15, 0.15), rng.uniform(-0.1, 0.1), rng.uniform(-0.3, 0.3),
                   rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)])
    udd = rng.uniform(-0.3, 0.3, 6)
    return q, qd, u, ud, udd


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class _ReferenceKinematics:
    """The model's bodies written out again from its description, with numpy rotation matrices.

    Chassis: rigid beams I (rear), II (front), III (longitudinal) with distributed mass and the
    driver's cab (a point mass at height z), on a bilinear deflection surface z = -sum N_i d_i of
    the support rectangle (linear in d: a point at height z moves z * grad(-z) sideways).
    Upper assembly: slews by theta1 about the chassis axis through the bearing, tilts by xi4 about
    the horizontal axis perpendicular to the boom plane (towards the boom: the boom's angle to the
    horizontal is theta2 - xi4), the boom is raised by theta2 at pivot A and telescopes (its
    sections are slender rods), the load hangs eta2 below the tip. Travel moves everything by
    (eta3, eta4).
    """

    def __init__(self, params: CraneParams, supports: str = "outriggers"):
        self.p = params
        self.xf, self.xr, self.b = rectangle(params, supports)
        self.xc, self.a = 0.5 * (self.xf + self.xr), 0.5 * (self.xr - self.xf)

    def shape(self, x, y):
        s, t = (x - self.xc) / self.a, y / self.b
        N = (1 + s * SIGNS[:, 0]) * (1 + t * SIGNS[:, 1]) / 4
        Nx = SIGNS[:, 0] * (1 + t * SIGNS[:, 1]) / (4 * self.a)
        Ny = SIGNS[:, 1] * (1 + s * SIGNS[:, 0]) / (4 * self.b)
        return N, Nx, Ny

    def upper_bodies(self, q, u):
        """[(name, mass, position, rotation, inertia in the body frame)] of the upper bodies."""
        p = self.p
        d, xi4 = np.asarray(q[:4]), q[4]
        th1, th2, e1, e2, e3, e4 = u
        N, Nx, Ny = self.shape(p.bearing_x, 0.0)
        w_b, roll, pitch = -N @ d, -Ny @ d, Nx @ d  # chassis at the bearing: heave, roll, pitch
        R1 = _rx(roll) @ _ry(pitch)
        R3 = R1 @ _rz(th1) @ _ry(xi4)  # upper assembly: slewed, then tilted towards the boom
        R4 = R3 @ _ry(-th2)  # boom, raised by theta2
        o2 = np.array([p.bearing_x + e3, e4, w_b]) + R1 @ np.array([0.0, 0.0, p.bearing_height])
        pivot = o2 + R3 @ np.array([p.boom_pivot_x, 0.0, p.boom_pivot_z])
        axis = R4[:, 0]

        def rod(m, length):
            return m * length**2 / 12.0 * np.diag([0.0, 1.0, 1.0])

        return [
            ("Ek3", p.upper_mass, o2 + R3 @ np.array([p.upper_cg_x, 0.0, p.upper_cg_z]), R3,
             p.upper_mass * p.upper_gyration_radius**2 * np.eye(3)),
            ("Ek4", p.counterweight_mass,
             o2 + R3 @ np.array([p.counterweight_x, 0.0, p.counterweight_z]), R3,
             p.counterweight_mass * p.counterweight_gyration_radius**2 * np.eye(3)),
            ("Ek5", p.boom_base_mass, pivot + 0.5 * p.boom_base_length * axis, R4,
             rod(p.boom_base_mass, p.boom_base_length)),
            ("Ek5", p.boom_tele_mass, pivot + (e1 - 0.5 * p.boom_tele_length) * axis, R4,
             rod(p.boom_tele_mass, p.boom_tele_length)),
            ("Ek6", p.load_mass, pivot + e1 * axis - np.array([0.0, 0.0, e2]), np.eye(3),
             np.zeros((3, 3))),
        ]

    def chassis_points(self):
        """(name, mass, x, y, z): 4-point Gauss rules along the beams (exact for |v|^2), the cab."""
        p = self.p
        gx, gw = np.polynomial.legendre.leggauss(4)
        xr = p.outrigger_center_x + p.outrigger_half_span_x
        xf = p.outrigger_center_x - p.outrigger_half_span_x
        bo = p.outrigger_half_span_y
        pts = []
        for x, m in ((xr, p.beam_rear_mass), (xf, p.beam_front_mass)):
            pts += [("Ek1", 0.5 * w * m, x, s * bo, 0.0) for s, w in zip(gx, gw, strict=True)]
        x0, x1 = p.beam_long_front_x, p.beam_long_rear_x
        pts += [("Ek1", 0.5 * w * p.beam_long_mass, 0.5 * (x0 + x1) + 0.5 * s * (x1 - x0), 0.0, 0.0)
                for s, w in zip(gx, gw, strict=True)]
        pts.append(("Ek2", p.driver_cab_mass, p.driver_cab_x, 0.0, p.driver_cab_z))
        return pts

    def energies(self, q, qd, u, ud, h=1e-5):
        """Kinetic energies Ek1..Ek6 and gravity potentials (J) by name: velocities and angular
        velocities by central differences in time of the positions and rotation matrices."""
        q, qd, u, ud = (np.asarray(a, float) for a in (q, qd, u, ud))
        g = self.p.gravity
        ek = dict.fromkeys(EK, 0.0)
        ep = {"chassis": 0.0, "Ep3": 0.0, "Ep5": 0.0, "Ep6": 0.0, "Ep7": 0.0, "Ep8": 0.0}
        now = self.upper_bodies(q, u)
        fwd = self.upper_bodies(q + h * qd, u + h * ud)
        bwd = self.upper_bodies(q - h * qd, u - h * ud)
        ep_name = {"Ek3": "Ep5", "Ek4": "Ep6", "Ek5": "Ep7", "Ek6": "Ep8"}
        for (name, m, r, R, inertia), (_, _, rf, Rf, _), (_, _, rb, Rb, _) in zip(now, fwd, bwd,
                                                                                 strict=True):
            v = (rf - rb) / (2 * h)
            om = (Rf - Rb) / (2 * h) @ R.T
            w = np.array([om[2, 1], om[0, 2], om[1, 0]])
            ek[name] += 0.5 * m * v @ v + 0.5 * w @ (R @ inertia @ R.T) @ w
            ep[ep_name[name]] += m * g * r[2]
        d, dd = q[:4], qd[:4]
        for name, m, x, y, z in self.chassis_points():
            N, Nx, Ny = self.shape(x, y)
            v = np.array([ud[4] + z * Nx @ dd, ud[5] + z * Ny @ dd, -N @ dd])
            ek[name] += 0.5 * m * v @ v
            ep["chassis" if name == "Ek1" else "Ep3"] += m * g * (z - N @ d)
        return ek, ep

    def weight_moments(self, q, u):
        """(W, M_x, M_y): total weight [N] and its moments sum W_b y_b, sum W_b (x_b - x_c) [N m]
        about the rectangle centre, the upper bodies at their deflected positions; the chassis
        (linearised in d) at its undeflected ones."""
        g = self.p.gravity
        W = mx = my = 0.0
        for _, m, r, _, _ in self.upper_bodies(q, u):
            W, mx, my = W + m * g, mx + m * g * r[1], my + m * g * (r[0] - self.xc)
        for _, m, x, y, _ in self.chassis_points():
            W, mx, my = W + m * g, mx + m * g * y, my + m * g * (x - self.xc)
        return W, mx, my

    def chassis_tilt(self, q):
        """(roll, pitch) [rad] of the chassis at the bearing."""
        N, Nx, Ny = self.shape(self.p.bearing_x, 0.0)
        return float(-Ny @ q[:4]), float(Nx @ q[:4])

    def rigid_plate(self, W, mx, my):
        """R_i = W/4 +- M_x/(4b) +- M_y/(4a): a rigid plate on four equal springs."""
        return W / 4 + SIGNS[:, 1] * mx / (4 * self.b) + SIGNS[:, 0] * my / (4 * self.a)


# ------------------------------------------------------------------------------------------------
# 1. energy conservation
# ------------------------------------------------------------------------------------------------
def _frozen_energy_drift(contact, substep, u, perturb, t_end=5.0):
    model = CraneModel(contact=contact, substep=substep).without_damping()
    q = model.static_equilibrium(u)
    x0 = perturb(model, q)
    res = model.simulate(hold_profile(u), t_end, x0=x0)
    E, T = energy_history(model, res)
    return (E.max() - E.min()) / T.max(), res


def _kick(model, q):
    """Static state set in motion: every coordinate gets a velocity (all modes excited)."""
    return np.r_[q, 0.02, -0.01, 0.015, -0.005, 0.005]


def test_energy_conserved_bilateral_and_drift_shrinks_fourth_order():
    u = U_REF.copy()
    u[0] = 0.7  # slewed: no symmetry, every coordinate couples
    drift_coarse, _ = _frozen_energy_drift("bilateral", 0.002, u, _kick)
    drift_fine, res = _frozen_energy_drift("bilateral", 0.001, u, _kick)
    assert np.ptp(res.state[:, 5:], axis=0).min() > 1e-3  # it really moves
    assert drift_fine < 1e-4, drift_fine
    # RK4: the energy error over a fixed time falls at least like h^4 (16x per halving)
    assert drift_coarse / drift_fine > 8.0, (drift_coarse, drift_fine)


def test_energy_conserved_unilateral_with_repeated_lift_off():
    u = U_REF.copy()
    u[0] = 0.5 * math.pi + 0.3

    def lift_least_loaded(model, q):
        i = int(np.argmin(q[:4]))
        x0 = np.r_[q, ZERO5]
        x0[i] = -2.0 * abs(q[i]) - 1e-3  # that support starts lifted and falls back
        return x0

    drift, res = _frozen_energy_drift("unilateral", 0.0005, u, lift_least_loaded)
    i = int(np.argmin(res.state[0, :4]))
    lifted = res.d[:, i] < 0
    assert lifted.any() and (~lifted).any()
    assert np.count_nonzero(np.diff(lifted.astype(int))) >= 4  # lifts off and lands repeatedly
    np.testing.assert_array_equal(res.forces[lifted, i], 0.0)
    assert drift < 5e-4, drift


# ------------------------------------------------------------------------------------------------
# 2. energy balance with prescribed motion: E(t) - E(0) + dissipated = work of the drives
# ------------------------------------------------------------------------------------------------
def _energy_balance(model, profile, t_end):
    res = model.simulate(profile, t_end)
    u, ud, udd = profile.evaluate(res.t)
    E = np.empty(len(res.t))
    p_diss = np.empty(len(res.t))
    p_drive = np.empty(len(res.t))
    for i, x in enumerate(res.state):
        q, qd = x[:5], x[5:]
        qdd = model.accelerations(q, qd, u[i], ud[i], udd[i])
        E[i] = model.total_energy(q, qd, u[i], ud[i])
        p_diss[i] = model.dissipated_power(q, qd)
        p_drive[i] = model.drive_forces(q, qd, qdd, u[i], ud[i], udd[i]) @ ud[i]
    dt = np.diff(res.t)
    cum = np.r_[0.0, np.cumsum(0.5 * dt * (p_drive[1:] + p_drive[:-1]))]
    cum_d = np.r_[0.0, np.cumsum(0.5 * dt * (p_diss[1:] + p_diss[:-1]))]
    gross_work = np.trapezoid(np.abs(p_drive), res.t)
    residual = E - E[0] + cum_d - cum
    return residual, gross_work, cum[-1], cum_d[-1], E


def test_energy_balance_slew_and_luff_with_damping():
    model = CraneModel(substep=0.001)
    profile = OperatingProfile(
        theta1=SmoothRamp(0.0, 0.6, 0.135, t_ramp=1.0, t_start=0.2),
        theta2=SmoothRamp(45 * DEG, 60 * DEG, 0.08, t_ramp=1.0, t_start=0.5),
    )
    residual, gross, work, dissipated, E = _energy_balance(model, profile, profile.t_end + 1.0)
    assert dissipated > 0.0
    # raising the boom stores its weight's work as potential energy: the drives did positive work
    assert work > 0.5 * gross
    assert np.abs(residual).max() < 1e-5 * gross, (np.abs(residual).max(), gross)


def test_energy_balance_travel_on_tyres():
    model = CraneModel(params_for("tyres"), supports="tyres", substep=0.001)
    profile = OperatingProfile(eta3=SmoothRamp(0.0, 1.5, 1 / 3.6, t_ramp=1.0, t_start=0.2))
    residual, gross, work, dissipated, E = _energy_balance(model, profile, profile.t_end + 1.0)
    assert dissipated > 0.0
    # the travel drive accelerates the whole crane: its gross work exceeds 1/2 m v^2
    assert gross > 0.5 * model.params.total_mass * (1 / 3.6) ** 2
    assert np.abs(residual).max() < 1e-5 * gross, (np.abs(residual).max(), gross)


def test_energy_balance_telescoping_while_hoisting():
    """eta1 and eta2 at once: the telescope's and the hoist's work against gravity and inertia."""
    model = CraneModel(substep=0.002)
    profile = OperatingProfile(
        eta1=SmoothRamp(12.342, 15.0, 0.25, t_ramp=1.0, t_start=0.2),
        eta2=SmoothRamp(8.0, 3.0, 0.4, t_ramp=0.5, t_start=0.4),
    )
    residual, gross, work, dissipated, E = _energy_balance(model, profile, profile.t_end + 1.0)
    assert dissipated > 0.0
    assert work > 0.5 * gross  # hoisting the load and pushing the boom out both store energy
    assert np.abs(residual).max() < 1e-5 * gross, (np.abs(residual).max(), gross)


# ------------------------------------------------------------------------------------------------
# 3. Lagrange cross-check of the compiled Kane assembly
# ------------------------------------------------------------------------------------------------
def _lagrange_forces(model, q, qd, u, ud, udd):
    """f from Lagrange's equations of the named energies (crane_env.physics.lagrange: finite
    differences of Ek1..Ek6, Ep1..Ep8, Phi1, Phi2 only; nothing of the compiled assembly)."""
    return lagrange_forces(model, q, qd, u, ud, udd)


@pytest.mark.parametrize("supports", ["outriggers", "tyres"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mass_matrix_is_the_hessian_of_the_kinetic_energy(supports, seed):
    model = CraneModel(supports=supports, contact="bilateral")
    q, qd, u, ud, udd = random_state(np.random.default_rng(seed), model.params)
    M, _ = model.mass_matrix_and_forces(q, qd, u, ud, udd)
    H = lagrange_mass_matrix(model, q, qd, u, ud)
    np.testing.assert_allclose(M, H, rtol=0, atol=1e-9 * np.abs(M).max())


@pytest.mark.parametrize("supports", ["outriggers", "tyres"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_generalized_forces_are_lagrange_equations_of_the_energies(supports, seed):
    model = CraneModel(supports=supports, contact="bilateral")
    q, qd, u, ud, udd = random_state(np.random.default_rng(100 + seed), model.params)
    _, f = model.mass_matrix_and_forces(q, qd, u, ud, udd)
    f_lagrange, dV_dq = _lagrange_forces(model, q, qd, u, ud, udd)
    scale = np.abs(dV_dq).max()
    np.testing.assert_allclose(f, f_lagrange, rtol=0, atol=1e-6 * scale)
    # the motion-dependent part alone (inertia of the prescribed motion, velocity products,
    # damping) is much smaller than gravity and the springs: check it against its own size
    _, f_static = model.mass_matrix_and_forces(q, ZERO5, u, ZERO6, ZERO6)
    _, f_vel = model.mass_matrix_and_forces(q, qd, u, ud, ZERO6)
    fl_static, _ = _lagrange_forces(model, q, ZERO5, u, ZERO6, ZERO6)
    fl_vel, _ = _lagrange_forces(model, q, qd, u, ud, ZERO6)
    dyn, dyn_l = f_vel - f_static, fl_vel - fl_static
    assert np.abs(dyn).max() > 1.0  # velocity products and damping are really there
    np.testing.assert_allclose(dyn, dyn_l, rtol=0, atol=1e-6 * np.abs(dyn).max())
    acc, acc_l = f - f_vel, f_lagrange - fl_vel
    np.testing.assert_allclose(acc, acc_l, rtol=0, atol=1e-6 * np.abs(acc).max())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_load_on_its_rope_is_lagrange_equations_of_the_declared_energies(seed):
    """The seven-DOF Kane sums (generated from the declaration) against Lagrange's equations of the
    declaration's kinetic and potential energy (sympy's energies of the bodies, a path of their own)
    and the named dissipation functions with the swing's dampers, the load swung and swinging."""
    model = CraneModel(contact="bilateral", load="pendulum", swing_damping_ratio=0.05)
    q, qd, u, ud, udd = lagrange.random_state(np.random.default_rng(200 + seed), model.params, swing=True)
    M, f = model.mass_matrix_and_forces(q, qd, u, ud, udd)
    np.testing.assert_allclose(M, lagrange_mass_matrix(model, q, qd, u, ud), rtol=0, atol=1e-9 * np.abs(M).max())
    f_lagrange, dV_dq = _lagrange_forces(model, q, qd, u, ud, udd)
    np.testing.assert_allclose(f, f_lagrange, rtol=0, atol=1e-6 * np.abs(dV_dq).max())
    zero = np.zeros(7)
    # the motion's part alone (the swing's centrifugal and Coriolis terms, its dampers) at its own size
    dyn = f - model.mass_matrix_and_forces(q, zero, u, ZERO6, ZERO6)[1]
    dyn_l = f_lagrange - _lagrange_forces(model, q, zero, u, ZERO6, ZERO6)[0]
    assert np.abs(dyn[5:]).max() > 1.0
    np.testing.assert_allclose(dyn, dyn_l, rtol=0, atol=1e-6 * np.abs(dyn).max())


def test_unilateral_contact_forces_are_lagrange_equations_while_in_contact():
    model = CraneModel(contact="unilateral")
    q, qd, u, ud, udd = random_state(np.random.default_rng(7), model.params)
    qd[:4] = np.sign(qd[:4]) * 1e-4  # slow: every damper force keeps the support pressed
    assert np.all(model.support_forces(q, qd) > 0)
    _, f = model.mass_matrix_and_forces(q, qd, u, ud, udd)
    f_lagrange, dV_dq = _lagrange_forces(model, q, qd, u, ud, udd)
    np.testing.assert_allclose(f, f_lagrange, rtol=0, atol=1e-6 * np.abs(dV_dq).max())


# ------------------------------------------------------------------------------------------------
# the named energies are those of the described bodies (independent kinematics)
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("supports", ["outriggers", "tyres"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_energy_terms_match_independent_body_kinematics(supports, seed):
    params = CraneParams()
    model = CraneModel(params, supports=supports, contact="bilateral")
    ref = _ReferenceKinematics(params, supports)
    q, qd, u, ud, _ = random_state(np.random.default_rng(200 + seed), params)
    e = model.energy_terms(q, qd, u, ud)
    ek, ep = ref.energies(q, qd, u, ud)
    for name in EK:
        assert e[name] > 0.0
        assert e[name] == pytest.approx(ek[name], rel=1e-7, abs=1e-9), name
    g_scale = params.total_mass * params.gravity * 10.0  # J, weight times a boom height
    for name in ("Ep3", "Ep5", "Ep6", "Ep7", "Ep8"):
        assert e[name] == pytest.approx(ep[name], rel=0, abs=1e-12 * g_scale), name
    # chassis: gravity of the beams and the frame twist (roll of the front line minus the rear's)
    twist = ((q[1] - q[2]) - (q[0] - q[3])) / (2 * ref.b)
    ep2 = ep["chassis"] + 0.5 * params.chassis_torsional_stiffness * twist**2
    assert e["Ep2"] == pytest.approx(ep2, rel=0, abs=1e-12 * g_scale)
    assert e["Ep4"] == pytest.approx(0.5 * params.bearing_rigidity * q[4] ** 2, rel=1e-12)
    # supports: ground and outrigger (or tyre) springs in series, both energies
    c_T = params.ground_stiffness
    if supports == "outriggers":
        c_s = np.full(4, params.outrigger_stiffness)
    else:
        n = np.where(SIGNS[:, 0] < 0, params.tyres_front_per_side, params.tyres_rear_per_side)
        c_s = params.tyre_stiffness * n
    k = c_T * c_s / (c_T + c_s)
    assert e["Ep1"] == pytest.approx(np.sum(0.5 * k * q[:4] ** 2), rel=1e-12), (
        "Ep1: support i must have the series stiffness of the ground and its own outrigger / tyres "
        f"(S1, S2 front); expected per-support k = {k}")


def test_boom_angle_to_horizontal_is_theta2_minus_xi4():
    """docs/model.md section 1: positive xi4 tilts the upper assembly towards the boom, the boom's real angle to
    the horizontal is theta2 - xi4: the load height (from Ep8) at zero support deflection."""
    params = CraneParams()
    model = CraneModel(params, contact="bilateral")
    u = U_REF.copy()
    for xi4 in (-0.02, 0.0, 0.03):
        z0 = model.energy_terms(np.r_[0.0, 0.0, 0.0, 0.0, xi4], ZERO5, u, ZERO6)["Ep8"]
        z0 /= params.load_mass * params.gravity
        u2 = u.copy()
        u2[1] -= xi4
        z1 = model.energy_terms(np.r_[0.0, 0.0, 0.0, 0.0, 0.0], ZERO5, u2, ZERO6)["Ep8"]
        z1 /= params.load_mass * params.gravity
        # the same boom angle, the pivot A rotated by xi4 about the bearing centre
        ax, az = params.boom_pivot_x, params.boom_pivot_z
        dz_pivot = (-ax * math.sin(xi4) + az * math.cos(xi4)) - az
        assert z0 == pytest.approx(z1 + dz_pivot, abs=1e-12)
        tip = params.bearing_height + az + dz_pivot + u[2] * math.sin(u[1] - xi4) - u[3]
        assert z0 == pytest.approx(tip, abs=1e-12)


# ------------------------------------------------------------------------------------------------
# 4. statics
# ------------------------------------------------------------------------------------------------
STATIC_POSES = [0.0, 0.7, 0.5 * math.pi, 2.5, math.pi, -1.2]


@pytest.mark.parametrize("theta1", STATIC_POSES)
def test_static_forces_carry_the_weight_and_balance_its_moments(theta1):
    params = CraneParams()
    model = CraneModel(params)
    ref = _ReferenceKinematics(params)
    u = U_REF.copy()
    u[0] = theta1
    q = model.static_equilibrium(u)
    F = model.support_forces(q, ZERO5)
    W, mx, my = ref.weight_moments(q, u)
    assert W == pytest.approx(params.total_mass * params.gravity, rel=1e-14)
    assert F.sum() == pytest.approx(W, rel=1e-9)
    pts = support_points(params)
    # linearised chassis kinematics: the balance is exact up to second order in the chassis tilt
    roll, pitch = ref.chassis_tilt(q)
    tol = (1e-9 + roll**2 + pitch**2) * W
    assert abs(F @ pts[:, 1] - mx) < tol * ref.b
    assert abs(F @ (pts[:, 0] - ref.xc) - my) < tol * ref.a


@pytest.mark.parametrize("supports", ["outriggers", "tyres"])
@pytest.mark.parametrize("theta1", [0.0, 0.7, 0.5 * math.pi, 2.5])
def test_static_forces_mirror_with_the_slew_angle(supports, theta1):
    """The crane is symmetric about its x-z plane: slewing to -theta1 mirrors the support forces
    (S0 <-> S3, S1 <-> S2) and the bearing tilt stays the same."""
    model = CraneModel(params_for(supports), supports=supports)
    u_pos, u_neg = U_REF.copy(), U_REF.copy()
    u_pos[0], u_neg[0] = theta1, -theta1
    q_p, q_n = model.static_equilibrium(u_pos), model.static_equilibrium(u_neg)
    F_p, F_n = model.support_forces(q_p, ZERO5), model.support_forces(q_n, ZERO5)
    W = model.params.total_mass * model.params.gravity
    np.testing.assert_allclose(F_p, F_n[MIRROR], rtol=0, atol=1e-9 * W)
    assert q_p[4] == pytest.approx(q_n[4], rel=1e-9)


def test_slewing_to_the_right_unloads_the_left_supports_s0_s1():
    """Support numbering (params.py): slewing from the rear in the positive sense (towards +y, the
    truck's right) unloads S0 and S1, the left-hand supports."""
    model = CraneModel()
    u = U_REF.copy()
    u[0] = 0.5 * math.pi
    F = model.support_forces(model.static_equilibrium(u), ZERO5)
    assert max(F[0], F[1]) < min(F[2], F[3])
    u[0] = 0.0  # boom over the rear: the rear supports S0, S3 carry more
    F = model.support_forces(model.static_equilibrium(u), ZERO5)
    assert min(F[0], F[3]) > max(F[1], F[2])


def _static_forces(params, u):
    model = CraneModel(params)
    q = model.static_equilibrium(u)
    return model.support_forces(q, ZERO5), q


@pytest.mark.parametrize("theta1", [0.0, math.pi])
def test_rigid_plate_formula_exact_when_the_load_is_on_the_axis(theta1):
    """Boom along the truck axis: no twisting load, the frame stiffness does not matter."""
    params = CraneParams().replace(chassis_torsional_stiffness=1e12)
    ref = _ReferenceKinematics(params)
    u = U_REF.copy()
    u[0] = theta1
    F, q = _static_forces(params, u)
    W, mx, my = ref.weight_moments(q, u)
    np.testing.assert_allclose(F, ref.rigid_plate(W, mx, my), rtol=0, atol=1e-9 * W)


@pytest.mark.parametrize("theta1", [0.7, 0.5 * math.pi, 2.5, -2.0])
def test_rigid_plate_formula_with_a_stiff_chassis(theta1):
    """With k_t = 1e12 N m/rad the frame barely twists. The remaining deviation from the rigid
    plate is the twist compliance, proportional to 1/k_t (the support springs are ~1e7 N/m, so
    about k b^2 / k_t ~ 1e-4 of the twisting part of the load): extrapolating k_t -> infinity from
    1e11 and 1e12 gives the rigid plate to 1e-6."""
    base = CraneParams()
    ref = _ReferenceKinematics(base)
    u = U_REF.copy()
    u[0] = theta1
    F11, _ = _static_forces(base.replace(chassis_torsional_stiffness=1e11), u)
    F12, q = _static_forces(base.replace(chassis_torsional_stiffness=1e12), u)
    W, mx, my = ref.weight_moments(q, u)
    R = ref.rigid_plate(W, mx, my)
    assert np.abs(F12 - R).max() < 2e-5 * W
    # the deviation scales like 1/k_t: ten times smaller at ten times the stiffness
    ratio = np.abs(F11 - R).max() / np.abs(F12 - R).max()
    assert 8.0 < ratio < 12.0, ratio
    F_inf = F12 + (F12 - F11) / 9.0
    roll, pitch = ref.chassis_tilt(q)
    np.testing.assert_allclose(F_inf, R, rtol=0, atol=(1e-6 + roll**2 + pitch**2) * W)


# ------------------------------------------------------------------------------------------------
# 5. mass matrix
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("supports", ["outriggers", "tyres"])
def test_mass_matrix_symmetric_positive_definite(supports):
    model = CraneModel(supports=supports)
    rng = np.random.default_rng(11)
    for _ in range(200):
        q, qd, u, ud, udd = random_state(rng, model.params)
        q[:4] = rng.uniform(-0.05, 0.05, 4)  # lifted supports too
        M, _ = model.mass_matrix_and_forces(q, qd, u, ud, udd)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-12 * np.abs(M).max())
        eig = np.linalg.eigvalsh(M)
        assert eig.min() > 1e-6 * eig.max()


# ------------------------------------------------------------------------------------------------
# 6. fixed-step integrator against a tight-tolerance reference on every paper case
# ------------------------------------------------------------------------------------------------
_CASES = paper_cases()


@pytest.mark.parametrize("case", _CASES, ids=[f"{c.case}-cL{c.c_L:.1e}" for c in _CASES])
def test_fixed_step_matches_reference_on_paper_case(case):
    model = CraneModel(case.params(), supports=case.supports)
    # slewing is 180 deg at constant rate: its first 20 s hold the start ramp and the cruise, the
    # rest repeats the cruise at other angles (kept short for runtime); the others run in full
    t_end = min(case.t_end, 20.0) if case.case == "slewing" else case.t_end
    fixed = model.simulate(case.profile, t_end, method="fixed", sample_dt=0.05)
    refr = model.simulate(case.profile, t_end, method="reference", sample_dt=0.05)
    np.testing.assert_array_equal(fixed.t, refr.t)
    a, b = fixed.xi_all, refr.xi_all
    err03 = np.abs(a[:, :4] - b[:, :4]).max() / np.abs(b[:, :4]).max()
    err4 = np.abs(a[:, 4] - b[:, 4]).max() / np.abs(b[:, 4]).max()
    assert err03 <= 0.01, err03
    assert err4 <= 0.01, err4
    # the operation really moved the crane: the support deflections or the tilt changed by far
    # more than the error allowed
    assert max(np.ptp(b[:, :4], axis=0).max() / np.abs(b[:, :4]).max(),
               np.ptp(b[:, 4]) / np.abs(b[:, 4]).max()) > 0.05


# ------------------------------------------------------------------------------------------------
# 7. linearised natural frequencies vs simulated oscillation
# ------------------------------------------------------------------------------------------------
def _frequency_from_zero_crossings(t, y):
    s = np.signbit(y)
    i = np.nonzero(s[1:] != s[:-1])[0]
    tc = t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])
    assert len(tc) >= 10
    return (len(tc) - 1) / (2.0 * (tc[-1] - tc[0]))


@pytest.mark.parametrize("supports,theta1", [("outriggers", 0.0), ("outriggers", 0.9),
                                             ("tyres", 0.9)])
def test_natural_frequencies_match_simulated_oscillation(supports, theta1):
    model = CraneModel(params_for(supports), supports=supports, contact="bilateral",
                       substep=0.001).without_damping()
    u = U_REF.copy()
    u[0] = theta1
    q = model.static_equilibrium(u)
    freqs, modes = model.natural_frequencies(u, q)
    assert np.all(np.diff(freqs) > 0) and freqs[0] > 0
    M, _ = model.mass_matrix_and_forces(q, ZERO5, u, ZERO6, ZERO6)
    if supports == "outriggers":
        # on outriggers the lowest mode is the bearing tilt: most of its strain energy (phi^T K phi
        # = omega^2 for M-normalised modes) is in the bearing spring (on tyres the soft tyres
        # rock the whole crane lower still)
        phi0 = modes[:, 0]
        strain_bearing = model.params.bearing_rigidity * phi0[4] ** 2
        assert strain_bearing > 0.5 * (2 * math.pi * freqs[0]) ** 2 * (phi0 @ M @ phi0)
    for k in range(5):  # tilt, support and frame-twist modes
        phi = modes[:, k]
        amp = 1e-4 / np.abs(phi[:4]).max()  # 0.1 mm at the supports: linear range
        res = model.simulate(hold_profile(u), 12.0 / freqs[k], x0=np.r_[q + amp * phi, ZERO5])
        modal = (res.state[:, :5] - q) @ M @ phi
        f_sim = _frequency_from_zero_crossings(res.t, modal)
        assert f_sim == pytest.approx(freqs[k], rel=5e-3), (k, f_sim, freqs[k])
        # a mode shape oscillates alone
        others = (res.state[:, :5] - q) @ M @ np.delete(modes, k, axis=1)
        assert np.abs(others).max() < 0.01 * np.abs(modal).max()


# ------------------------------------------------------------------------------------------------
# 8. stability criterion
# ------------------------------------------------------------------------------------------------
def test_stability_class_counts_lifted_supports():
    assert stability_class([1e-3, 2e-3, 3e-3, 4e-3]) == STABLE
    assert stability_class([1e-3, -2e-3, 3e-3, 4e-3]) == CONDITIONALLY_STABLE
    assert stability_class([1e-3, 0.0, 3e-3, 4e-3]) == CONDITIONALLY_STABLE  # xi = 0 is lifted
    assert stability_class([-1e-3, 0.0, 3e-3, 4e-3]) == UNSTABLE
    assert stability_class([-1e-3, -1e-3, -1e-3, 4e-3]) == UNSTABLE
    assert stability_class([-1e-3, -1e-3, -1e-3, -1e-3]) == UNSTABLE
    assert stability_class([1e-12, 1e-12, 1e-12, 1e-12]) == STABLE
    xi = np.array([[1e-3, 1e-3, 1e-3, 1e-3], [0.0, 1e-3, 1e-3, 1e-3], [0.0, 0.0, 1e-3, 1e-3],
                   [-1e-3, -1e-3, -1e-3, 1e-3]])
    np.testing.assert_array_equal(stability_class(xi), [0, 1, 2, 2])
    np.testing.assert_array_equal(stability_class(xi.reshape(2, 2, 4)), [[0, 1], [2, 2]])


def test_summarize_stability_worst_class_first_time_and_minima():
    t = np.arange(6) * 0.5
    xi = np.array([
        [3e-3, 2e-3, 2e-3, 3e-3],
        [2e-3, -1e-4, 2e-3, 3e-3],  # conditionally stable at 0.5 s
        [2e-3, -3e-4, 2e-3, 3e-3],
        [-1e-4, -2e-4, 2e-3, 3e-3],  # unstable first at 1.5 s
        [-5e-4, 1e-4, 2e-3, 3e-3],  # conditionally stable again
        [1e-3, 1e-4, 1e-3, 4e-3],
    ])
    F = np.abs(xi) * 1e7 * (xi > 0)
    s = summarize_stability(t, xi, F)
    assert s.worst_class == UNSTABLE and s.worst == "unstable"
    assert s.first_time == pytest.approx(1.5)
    np.testing.assert_allclose(s.min_xi, [-5e-4, -3e-4, 1e-3, 3e-3])
    np.testing.assert_allclose(s.min_force, F.min(axis=0))
    np.testing.assert_allclose(s.max_force, F.max(axis=0))
    s = summarize_stability(t, np.abs(xi) + 1e-4, F)
    assert s.worst_class == STABLE and s.first_time is None
    s = summarize_stability(t, xi[[0, 1, 2, 4, 5, 5]], F)
    assert s.worst_class == CONDITIONALLY_STABLE and s.first_time == pytest.approx(0.5)


def test_run_reports_the_paper_criterion_on_its_own_histories():
    """A full-rate slew through the front with a heavy load: S0 lifts in the front-left sector, S3
    in the front-right one, and for a few substeps near 180 deg both. The reported class of every
    sample is the number of supports whose compression d (the state, not xi) is <= 0, a lifted
    support carries no force and its xi is its d; the summary's times are counted by hand."""
    model = CraneModel(CraneParams().replace(load_mass=4550.0, bearing_rigidity=1e7, ground_stiffness=1e7))
    prof = OperatingProfile(theta1=SmoothRamp(60 * DEG, 300 * DEG, 0.25, t_ramp=2.0), theta2=Hold(45 * DEG),
                            eta1=Hold(12.0), eta2=Hold(3.0))
    res = model.simulate(prof, prof.t_end + 1.0)
    lifted = res.state[:, :4] <= 0.0
    np.testing.assert_array_equal(res.stability, np.minimum(lifted.sum(axis=1), 2))
    assert set(np.unique(res.stability)) == {0, 1, 2}
    assert lifted[:, 0].any() and lifted[:, 3].any() and not lifted[:, 1:3].any()
    assert np.all(res.forces[lifted] == 0.0) and np.all(res.forces[~lifted] >= 0.0)
    np.testing.assert_array_equal(res.xi[lifted], res.state[:, :4][lifted])
    assert np.all(res.xi[~lifted] > 0.0)
    s = res.summary()
    h = model.substep
    assert s.worst == "unstable" and s.worst_class == 2
    assert s.first_time == pytest.approx(h * np.flatnonzero(lifted.sum(axis=1) >= 2)[0], abs=1e-12)
    assert s.time_conditionally_stable == pytest.approx(h * np.count_nonzero(lifted.any(axis=1)), rel=1e-12)
    np.testing.assert_array_equal(s.min_xi, [res.xi[:, i].min() for i in range(4)])
    assert s.min_xi[0] < 0 and s.min_xi[3] < 0 and s.min_xi[1] > 0 and s.min_xi[2] > 0


# ------------------------------------------------------------------------------------------------
# 9. unilateral vs bilateral contact
# ------------------------------------------------------------------------------------------------
def test_lifted_support_carries_no_force_unilateral_and_pulls_bilateral():
    """Raise the load over the side until one support lifts: unilaterally it then carries exactly
    nothing and xi equals its (negative) d; the bilateral spring of the same support pulls."""
    base = CraneParams()
    u = U_REF.copy()
    u[0] = 0.5 * math.pi + 0.3
    load = base.load_mass
    for _ in range(60):
        load *= 1.05
        params = base.replace(load_mass=load)
        uni = CraneModel(params, contact="unilateral")
        q = uni.static_equilibrium(u)
        if np.any(q[:4] < 0):
            break
    else:
        pytest.fail("no support lifted up to the largest load tried")
    i = int(np.argmin(q[:4]))
    assert np.count_nonzero(q[:4] < 0) == 1
    F = uni.support_forces(q, ZERO5)
    xi = uni.ground_deflection(q)
    assert F[i] == 0.0
    assert xi[i] == q[i] < 0.0
    assert np.all(np.delete(F, i) > 0) and np.all(np.delete(xi, i) > 0)
    assert F.sum() == pytest.approx(params.total_mass * params.gravity, rel=1e-9)
    assert stability_class(xi) == CONDITIONALLY_STABLE
    # in contact, xi is the ground's share of the series compression: c_S / (c_T + c_S) d
    share = params.outrigger_stiffness / (params.ground_stiffness + params.outrigger_stiffness)
    np.testing.assert_allclose(np.delete(xi, i), share * np.delete(q[:4], i), rtol=1e-12)
    bil = CraneModel(params, contact="bilateral")
    qb = bil.static_equilibrium(u)
    Fb = bil.support_forces(qb, ZERO5)
    assert Fb[i] < 0.0  # the spring pulls the chassis down
    assert bil.ground_deflection(qb)[i] < 0.0
    assert Fb.sum() == pytest.approx(params.total_mass * params.gravity, rel=1e-9)
    # a lifted support with the damper moving: still no force, unilaterally
    qd = np.zeros(5)
    qd[i] = -0.1
    assert uni.support_forces(q, qd)[i] == 0.0
    # a support in contact moving up fast enough: the damper cannot pull either
    assert uni.support_damping_time > 0.0
    j = int(np.argmax(q[:4]))
    qd = np.zeros(5)
    qd[j] = -10.0 * q[j] / uni.support_damping_time
    assert uni.support_forces(q, qd)[j] == 0.0
    assert bil.support_forces(qb, qd)[j] < 0.0


@pytest.mark.parametrize("contact", ["unilateral", "bilateral"])
def test_reported_xi_rates_are_the_rates_of_xi(contact):
    """SimulationResult.xi_dot integrates to the xi history (also while a support is lifted)."""
    model = CraneModel(contact=contact, substep=0.001)
    u = U_REF.copy()
    u[0] = 0.5 * math.pi
    q = model.static_equilibrium(u)
    i = int(np.argmin(q[:4]))
    x0 = np.r_[q, ZERO5]
    x0[5 + i] = -0.3  # thrown upwards: this support lifts off and lands again
    res = model.simulate(hold_profile(u), 1.0, x0=x0)
    assert (res.d[:, i] < 0).any() and (res.d[:, i] > 0).any()
    increments = np.diff(res.xi_all, axis=0)
    trapezoid = 0.5 * np.diff(res.t)[:, None] * (res.xi_dot[1:] + res.xi_dot[:-1])
    keep = ~np.diff(np.signbit(res.d), axis=0).any(axis=1)  # not across a touchdown
    err = np.abs(increments - trapezoid)[keep]
    assert err.max() < 1e-2 * np.abs(increments).max()
