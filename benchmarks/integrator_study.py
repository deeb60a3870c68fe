"""What a cheaper fixed-step integrator could save: accuracy and stability at equal cost.

    python benchmarks/integrator_study.py [--out results/integrator_study] [--json]

The environments integrate the crane with classical RK4 at ``n = ceil(0.1 s omega_max / 2)``
substeps per 0.1 s control period (:mod:`crane_env.physics.substeps`): 4 n evaluations of the
equations of motion per period, 32 for the default crane. This script compares, at a cost counted
in those evaluations per period, the schemes of :data:`SCHEMES`:

* ``rk4``: the package's scheme, run through the package's own code (``CraneModel.simulate(...,
  method="fixed")`` on the paper cases, ``integrators.step_period`` on the manoeuvres), and through
  this script's kernel as a check that the kernel consumes the stage tables as the package does
  (``kernel_check``: the largest difference, 0 when bit for bit);
* ``ssprk3``: the three-stage strong-stability-preserving RK3 of Shu and Osher (stage times
  t, t + h, t + h/2: on the package's half-substep stage table);
* ``vv``: velocity Verlet for M(q, u) q'' = f(q, q', u) with a first-order velocity predictor for
  the velocity-dependent forces (damping, gyroscopic and Coriolis terms), one evaluation per step
  (the last acceleration is reused), plus one at the start of every period, where the operating
  accelerations jump (the environments' actuators change u'' each period);
* ``vv_carry``: the same, carrying the last acceleration over the period boundary instead (n
  evaluations per period; the first step of a period then uses the previous period's u'');
* ``nm``: Newmark's average-acceleration rule (beta 1/4, gamma 1/2), linearly implicit in the stiff
  forces: the springs and dampers of the supports in contact, the frame twist and the bearing's
  spring and damper (:func:`stiff_parts`; linear in q, q' while the contact does not change) are
  taken at the end of the step, everything else (inertia of the prescribed motion, gravity through
  the moving geometry, gyroscopic terms) at the predicted state: one evaluation and one solve of
  ``(M + h/2 C_s + h^2/4 K_s) q'' = f(predicted)`` per step, plus one evaluation at the start of
  every period (as ``vv``); unconditionally stable for the linear stiff part, second order;
* ``nm_carry``: the same, carrying the last acceleration over the period boundary.

Every scheme's order and linear stability limit (omega h on an undamped oscillator, and at the
damping ratio of the default crane's highest mode) are computed here from its amplification
matrix, not quoted.

Measured, per scheme and substep count n (the count for the default crane; a randomised crane gets
``ceil(n omega_max(crane) / omega_max(default))``, as the automatic substep scales):

1. the paper cases (:func:`crane_env.physics.cases.paper_cases`, fixed n): max over the cases and
   xi0..xi4 of ``max |xi - xi_ref| / max |xi_ref|`` against ``solve_ivp`` (DOP853, rtol 1e-10),
   sampled at the period ends (``bench_model.py`` samples every substep: 5.2e-5 for RK4 at 8);
2. a hard manoeuvre (:func:`manoeuvre_commands`: full slew acceleration and braking, a luff and a
   hoist at their acceleration limits, then a burst of u'' flipping sign every period, as a policy
   does) on the corners of what the environments randomise (ground stiffness 5e6/4e7 N/m, bearing
   rigidity 5e6/5e7 N m/rad, load 200 kg / the 360 deg lift-off load of the pose) and the default
   crane, at boom angle 30/60 deg and boom length 8.5/15.4 m (the distribution's extremes) and the
   crane's steepest boom (73 deg, luffing to 80); the reference integrates each period separately
   (u'' jumps at the boundaries). A run whose reference lifts two supports (tips over) is compared
   up to that period end, where an environment ends its episode; a run counts unstable when it
   leaves the model's range or its error exceeds :data:`UNSTABLE_ERROR`;
3. omega_max over poses: the highest frequency of ``CraneModel._highest_frequency`` (the mass
   matrix at zero deflection, the support, twist and bearing stiffness) at every pose of a grid
   over the crane's whole range, not only the reference pose; the largest omega h a row reaches;
4. linear stability over poses: at the static equilibrium of poses over the range
   (``CraneModel.linearize``, gravity and contact included), the spectral radius per substep of
   each row's period map (above 1: a growing mode).

The ``solve_ivp`` references are cached in ``OUT/cache`` (keyed by the physics sources and the run),
so a rerun takes under a minute instead of about three. Writes ``study.json``, ``table.md`` and
``study.png`` to ``--out``; ``--json`` prints the same JSON on stdout; progress on stderr.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from crane_env._io import atomic_save, atomic_write_text, check_out_dir, run_main
from crane_env.physics import equations as EQ
from crane_env.physics.equations import accelerations_call
from crane_env.physics.integrators import DIVERGED, MAX_DEFLECTION, MAX_TILT, NOT_SPD, OK

ROOT = Path(__file__).resolve().parents[1]
PERIOD = 0.1
RTOL, ATOL = 1e-10, 1e-13
#: the physics sources a reference depends on (their hash keys the cache)
PHYSICS_SOURCES = ("equations.py", "parameters.py", "params.py", "model.py", "statics.py", "profiles.py",
                   "cases.py", "integrators.py")
FILES = ("table.md", "study.json", "study.png", "cache")
MARKER = "<!-- integrator_study -->"

RK4, SSPRK3, VV, VV_CARRY, NM, NM_CARRY = 0, 1, 2, 3, 4, 5


@dataclass(frozen=True)
class Scheme:
    code: int
    name: str
    description: str
    evals_per_step: int
    extra_per_period: int  # evaluations per period beyond evals_per_step * n

    def evals(self, n: int) -> int:
        return self.evals_per_step * n + self.extra_per_period


SCHEMES = {
    "rk4": Scheme(RK4, "rk4", "classical RK4 (the package's)", 4, 0),
    "ssprk3": Scheme(SSPRK3, "ssprk3", "SSP RK3 (Shu-Osher), 3 stages", 3, 0),
    "vv": Scheme(VV, "vv", "velocity Verlet + velocity predictor, fresh q'' each period", 1, 1),
    "vv_carry": Scheme(VV_CARRY, "vv_carry", "velocity Verlet + velocity predictor, q'' carried over", 1, 0),
    "nm": Scheme(NM, "nm", "Newmark average acceleration, stiff forces implicit, fresh q'' each period", 1, 1),
    "nm_carry": Scheme(NM_CARRY, "nm_carry", "Newmark average acceleration, stiff forces implicit, q'' carried over",
                       1, 0),
}
#: (scheme, substeps per period of the default crane); "auto" = the package's automatic count
ROWS = ([("rk4", "auto")] + [("rk4", n) for n in (8, 7, 6, 5, 4)]
        + [("ssprk3", n) for n in (12, 10, 8, 7)]
        + [("vv", n) for n in (23, 19, 15, 13, 11, 9)]
        + [("vv_carry", n) for n in (24, 20, 16, 14, 12, 10)]
        + [("nm", n) for n in (16, 12, 8, 6, 4, 3)]
        + [("nm_carry", n) for n in (12, 8, 6, 4)])


# ------------------------------------------------------------------------------------------------
# the schemes, compiled
# ------------------------------------------------------------------------------------------------
@njit(cache=True)
def stiff_parts(q, qd, P, Ks, Cs):
    """The stiff forces' stiffness ``Ks`` [N/m, N m/rad] and damping ``Cs`` [N s/m, N m s/rad] (5 x 5,
    f_stiff = -Ks q - Cs q' in the free coordinates d0..d3, xi4) at the state (q, q'): the springs
    and dampers of the supports in contact (those pushing, as ``equations._support_force`` decides;
    all of them in bilateral mode), the frame twist and the bearing's spring and damper (Ep1, Phi1,
    Ep2, Ep4, Phi2). What ``nm`` takes implicitly."""
    for i in range(5):
        for j in range(5):
            Ks[i, j] = 0.0
            Cs[i, j] = 0.0
    bil = P[EQ.P_BILAT] > 0.5
    beta = P[EQ.P_TAU]
    for i in range(4):
        k = P[EQ.P_K + i]
        if (bil or q[i] > 0.0) and (bil or k * (q[i] + beta * qd[i]) > 0.0):
            Ks[i, i] += k
            Cs[i, i] += beta * k
    # twist tau = (d1 - d2 - d0 + d3) / (2 b): d tau / d d = s / (2 b), s = (-1, 1, -1, 1)
    kt = P[EQ.P_KT] / (2.0 * P[EQ.P_BS]) ** 2
    s = (-1.0, 1.0, -1.0, 1.0)
    for i in range(4):
        for j in range(4):
            Ks[i, j] += kt * s[i] * s[j]
    Ks[4, 4] += P[EQ.P_CL]
    Cs[4, 4] += P[EQ.P_BL]


@njit(cache=True, error_model="numpy")
def run_periods(scheme, x0, U, P, h, X):
    """Integrate ``U.shape[0]`` periods of ``n = (U.shape[1] - 1) // 2`` substeps of ``h`` from x0.

    ``U[p]``: the stage table of period p (rows at t_p + r h / 2, r = 0..2n; columns u, u', u''),
    as the package builds it (:func:`crane_env.physics.integrators.constant_acceleration_table`,
    ``CraneModel.stage_table``). Writes the state at every period end to X (row 0 = x0). Returns
    (status, failing period or -1, evaluations of the equations of motion).
    """
    n = (U.shape[1] - 1) // 2
    M = np.empty((5, 5))
    f = np.empty(5)
    qdd = np.empty(5)
    K = np.empty((4, 10))
    xt = np.empty(10)
    a = np.empty(5)
    vp = np.empty(5)
    qp = np.empty(5)
    Ks = np.empty((5, 5))
    Cs = np.empty((5, 5))
    x = x0.copy()
    X[0, :] = x
    evals = 0
    have_a = False
    for p in range(U.shape[0]):
        T = U[p]
        if scheme == VV or scheme == NM or ((scheme == VV_CARRY or scheme == NM_CARRY) and not have_a):
            if not accelerations_call(x[:5], x[5:], T[0, 0:6], T[0, 6:12], T[0, 12:18], P, M, f, qdd):
                return NOT_SPD, p, evals
            evals += 1
            for i in range(5):
                a[i] = qdd[i]
            have_a = True
        for k in range(n):
            if scheme == RK4 or scheme == SSPRK3:
                ns = 4 if scheme == RK4 else 3
                for st in range(ns):
                    if st == 0:
                        row = 2 * k
                        for i in range(10):
                            xt[i] = x[i]
                    elif scheme == RK4:  # the arithmetic of integrators._rk4_substep
                        c = h if st == 3 else 0.5 * h
                        row = 2 * k + (2 if st == 3 else 1)
                        for i in range(10):
                            xt[i] = x[i] + c * K[st - 1, i]
                    elif st == 1:  # SSPRK3: y + h k1 at t + h
                        row = 2 * k + 2
                        for i in range(10):
                            xt[i] = x[i] + h * K[0, i]
                    else:  # SSPRK3: y + h/4 (k1 + k2) at t + h/2
                        row = 2 * k + 1
                        for i in range(10):
                            xt[i] = x[i] + 0.25 * h * (K[0, i] + K[1, i])
                    if not accelerations_call(xt[:5], xt[5:], T[row, 0:6], T[row, 6:12], T[row, 12:18], P, M, f, qdd):
                        return NOT_SPD, p, evals
                    evals += 1
                    for i in range(5):
                        K[st, i] = xt[5 + i]
                        K[st, 5 + i] = qdd[i]
                if scheme == RK4:
                    for i in range(10):
                        x[i] += h / 6.0 * (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i])
                else:
                    for i in range(10):
                        x[i] += h / 6.0 * (K[0, i] + K[1, i] + 4.0 * K[2, i])
            elif scheme == NM or scheme == NM_CARRY:  # Newmark, the stiff forces implicit
                for i in range(5):
                    qp[i] = x[i] + h * x[5 + i] + 0.25 * h * h * a[i]
                    vp[i] = x[5 + i] + 0.5 * h * a[i]
                row = 2 * k + 2
                EQ.mass_matrix_and_forces_call(qp, vp, T[row, 0:6], T[row, 6:12], T[row, 12:18], P, M, f)
                stiff_parts(qp, vp, P, Ks, Cs)
                for i in range(5):
                    for j in range(5):
                        M[i, j] += 0.5 * h * Cs[i, j] + 0.25 * h * h * Ks[i, j]
                if not EQ.solve_spd5(M, f, qdd):
                    return NOT_SPD, p, evals
                evals += 1
                for i in range(5):
                    x[i] = qp[i] + 0.25 * h * h * qdd[i]
                    x[5 + i] = vp[i] + 0.5 * h * qdd[i]
                    a[i] = qdd[i]
            else:  # velocity Verlet with a velocity predictor
                for i in range(5):
                    x[i] += h * x[5 + i] + 0.5 * h * h * a[i]
                    vp[i] = x[5 + i] + h * a[i]
                row = 2 * k + 2
                if not accelerations_call(x[:5], vp, T[row, 0:6], T[row, 6:12], T[row, 12:18], P, M, f,
                                          qdd):
                    return NOT_SPD, p, evals
                evals += 1
                for i in range(5):
                    x[5 + i] += 0.5 * h * (a[i] + qdd[i])
                    a[i] = qdd[i]
            for i in range(10):
                if not np.isfinite(x[i]):
                    return DIVERGED, p, evals
            for i in range(4):
                if abs(x[i]) > MAX_DEFLECTION:
                    return DIVERGED, p, evals
            if abs(x[4]) > MAX_TILT:
                return DIVERGED, p, evals
        X[p + 1, :] = x
    return OK, -1, evals


# ------------------------------------------------------------------------------------------------
# linear analysis of the schemes: amplification (period) matrices of x' = F x, q'' = Aq q + Av q'
# ------------------------------------------------------------------------------------------------
def period_map(scheme: int, n: int, h: float, Aq: np.ndarray, Av: np.ndarray, theta: float = 1.0,
               implicit=None) -> np.ndarray:
    """The matrix that maps the state at a period start to the next one for the linear system
    q'' = Aq q + Av q' (m coordinates): 2m x 2m, or 3m x 3m (q, q', the carried q'') for vv_carry
    and nm_carry. ``theta``: vv's velocity predictor v + theta h q'' (the scheme's is 1).
    ``implicit``: for nm, the part (Aq_s, Av_s) of (Aq, Av) that it takes implicitly (M^-1 times the
    stiff forces' -K_s, -C_s); all of it when None."""
    m = Aq.shape[0]
    eye, zero = np.eye(m), np.zeros((m, m))
    if scheme in (NM, NM_CARRY):
        # q_p = q + h v + h^2/4 a, v_p = v + h/2 a; (I - h/2 Av_s - h^2/4 Aq_s) a+ = Aq q_p + Av v_p;
        # q+ = q_p + h^2/4 a+, v+ = v_p + h/2 a+
        Aqs, Avs = (Aq, Av) if implicit is None else implicit
        W = eye - 0.5 * h * Avs - 0.25 * h * h * Aqs
        Qp = np.block([[eye, h * eye, 0.25 * h * h * eye]])
        Vp = np.block([[zero, eye, 0.5 * h * eye]])
        Anew = np.linalg.solve(W, Aq @ Qp + Av @ Vp)
        S = np.vstack([Qp + 0.25 * h * h * Anew, Vp + 0.5 * h * Anew, Anew])
        Sn = np.linalg.matrix_power(S, n)
        if scheme == NM_CARRY:
            return Sn
        E = np.vstack([np.eye(2 * m), np.hstack([Aq, Av])])  # a fresh q'' at the period start
        return (Sn @ E)[: 2 * m]
    if scheme in (RK4, SSPRK3):
        Z = h * np.block([[zero, eye], [Aq, Av]])
        R = np.eye(2 * m) + Z + Z @ Z / 2 + Z @ Z @ Z / 6
        if scheme == RK4:
            R = R + Z @ Z @ Z @ Z / 24
        return np.linalg.matrix_power(R, n)
    # one velocity Verlet step on (q, v, a): q+ = q + h v + h^2/2 a; vp = v + h a;
    # a+ = Aq q+ + Av vp; v+ = v + h/2 (a + a+)
    Q = np.block([[eye, h * eye, 0.5 * h * h * eye]])
    Vp = np.block([[zero, eye, theta * h * eye]])
    Anew = Aq @ Q + Av @ Vp
    Vnew = np.block([[zero, eye, 0.5 * h * eye]]) + 0.5 * h * Anew
    S = np.vstack([Q, Vnew, Anew])
    Sn = np.linalg.matrix_power(S, n)
    if scheme == VV_CARRY:
        return Sn
    E = np.vstack([np.eye(2 * m), np.hstack([Aq, Av])])  # a fresh q'' at the period start
    return (Sn @ E)[: 2 * m]


def spectral_radius_per_step(scheme: int, n: int, h: float, Aq, Av, implicit=None) -> float:
    rho = float(np.max(np.abs(np.linalg.eigvals(period_map(scheme, n, h, Aq, Av, implicit=implicit)))))
    return rho ** (1.0 / n)


def stability_limit(scheme: int, zeta: float, theta: float = 1.0) -> float:
    """Largest omega h [-] (on a grid of 0.001) up to which the scheme is stable for
    q'' = -omega^2 q - 2 zeta omega q' (one step per period; for vv its fresh start every step
    would change the scheme, so vv's limit is that of its steps, i.e. vv_carry's; the same for nm,
    whose stiffness is all implicit here: stable on the whole grid, up to 4.5)."""
    code = {VV: VV_CARRY, NM: NM_CARRY}.get(scheme, scheme)
    grid = np.arange(0.001, 4.5, 0.001)
    for wh in grid:
        Aq, Av = np.array([[-wh * wh]]), np.array([[-2 * zeta * wh]])
        if np.max(np.abs(np.linalg.eigvals(period_map(code, 1, 1.0, Aq, Av, theta)))) > 1 + 1e-12:
            return float(wh - 0.001)
    return float(grid[-1])


def observed_order(scheme: int) -> float:
    """Order of the global error on a damped oscillator (omega 1, zeta 0.05, 1 s) from steps h and
    h/2 (vv and nm from their steps alone, i.e. vv_carry and nm_carry): log2 of the error ratio."""
    code = {VV: VV_CARRY, NM: NM_CARRY}.get(scheme, scheme)
    w, z = 1.0, 0.05
    lam = complex(-z * w, w * math.sqrt(1 - z * z))
    # exact: q(0) = 1, v(0) = 0
    c2 = -lam.real / lam.imag
    exact = math.exp(lam.real) * (math.cos(lam.imag) + c2 * math.sin(lam.imag))
    errs = []
    for n in (64, 128):
        h = 1.0 / n
        Mp = period_map(code, n, h, np.array([[-w * w]]), np.array([[-2 * z * w]]))
        s0 = np.array([1.0, 0.0, -w * w]) if code in (VV_CARRY, NM_CARRY) else np.array([1.0, 0.0])
        errs.append(abs((Mp @ s0)[0] - exact))
    return float(math.log2(errs[0] / errs[1]))


# ------------------------------------------------------------------------------------------------
# cranes, poses, manoeuvres
# ------------------------------------------------------------------------------------------------
def highest_frequency(model, u) -> float:
    """omega_max [rad/s] of ``CraneModel._highest_frequency`` at the operating values u instead of
    the reference pose (mass matrix at zero deflection; support, twist and bearing stiffness)."""
    from scipy.linalg import eigh

    M, _ = model.mass_matrix_and_forces(np.zeros(5), np.zeros(5), np.asarray(u, float), np.zeros(6), np.zeros(6))
    K = np.zeros((5, 5))
    K[:4, :4] = np.diag(model.geometry.stiffness)
    dtau = np.array([-1.0, 1.0, -1.0, 1.0]) / (2.0 * model.geometry.half_width)
    K[:4, :4] += model.params.chassis_torsional_stiffness * np.outer(dtau, dtau)
    K[4, 4] = model.params.bearing_rigidity
    return float(np.sqrt(eigh(K, M, eigvals_only=True)[-1]))


def pose_grid(params, fine: bool):
    """Operating values over the crane's whole range: theta1 all round, theta2, eta1, eta2."""
    th1 = np.radians(np.arange(0.0, 360.0, 15.0 if fine else 30.0))
    th2 = np.linspace(params.boom_angle_min, params.boom_angle_max, 9 if fine else 4)
    e1 = np.linspace(params.boom_base_length, params.boom_length_max, 4 if fine else 2)
    e2 = np.array([params.rope_length_min, 3.0, 6.0, 12.0]) if fine else np.array([3.0])
    return [np.array([a, b, c, d, 0.0, 0.0]) for a in th1 for b in th2 for c in e1 for d in e2]


def analysis_cranes():
    """(label, CraneParams) of the corners of what the environments randomise, and the default."""
    from crane_env.envs.config import TaskDistribution
    from crane_env.physics import CraneParams

    d = TaskDistribution()
    base = CraneParams()
    out = [("default", base)]
    for cT in d.ground_stiffness:
        for cL in d.bearing_rigidity:
            for m in d.load_mass_limits:
                out.append((f"cT={cT:.0e} cL={cL:.0e} load={m:.0f}",
                            base.replace(ground_stiffness=float(cT), bearing_rigidity=float(cL), load_mass=float(m))))
    return out


def manoeuvre_cranes():
    """(label, CraneParams) of the default crane and the (ground stiffness, bearing rigidity) corners
    of the environments' distribution (the load is set per run)."""
    from crane_env.envs.config import TaskDistribution
    from crane_env.physics import CraneParams

    d = TaskDistribution()
    base = CraneParams()
    return [("default", base)] + [(f"cT={cT:.0e} cL={cL:.0e}",
                                   base.replace(ground_stiffness=float(cT), bearing_rigidity=float(cL)))
                                  for cT in d.ground_stiffness for cL in d.bearing_rigidity]


def boom_configs():
    """(theta2 [rad], eta1 [m]) at the extremes of the default distribution (30-60 deg; boom
    length fraction 0-0.6 of the crane's range) and the crane's steepest boom (the manoeuvre's
    luff of 6.9 deg ends at ``boom_angle_max``)."""
    from crane_env.envs.config import TaskDistribution
    from crane_env.physics import CraneParams

    d, p = TaskDistribution(), CraneParams()
    lengths = [p.boom_base_length + f * (p.boom_length_max - p.boom_base_length) for f in d.boom_length_fraction]
    angles = [*d.boom_angle, p.boom_angle_max - LUFF_ANGLE]
    return [(float(a), float(e)) for a in angles for e in lengths]


MANOEUVRE_PERIODS = 90
#: the manoeuvre's luff [rad]: 2 s up at the acceleration limit, 2 s braking (0.03 rad/s^2)
LUFF_ANGLE = 0.03 * 2.0 * 2.0
#: a run whose error exceeds this is counted unstable even when it stays in the model's range (an
#: unstable support mode grows until the support lifts, and the unilateral contact bounds it: the
#: crane rattles on its supports instead of leaving the range)
UNSTABLE_ERROR = 0.1
ROPE_START = 4.0
#: the light load of the manoeuvres [kg] (the distribution's lower clip, TaskDistribution.load_mass_limits)
LIGHT_LOAD = 200.0
#: the heavy load is the 360 deg lift-off load of the pose, clipped as the distribution clips it [kg]
HEAVY_LOAD_CLIP = 16000.0


def manoeuvre_commands() -> np.ndarray:
    """(periods, 6) operating accelerations u'' [rad/s^2, m/s^2], constant over each period, at the
    actuators' limits (config.ActuatorLimits): the slew accelerates to 0.25 rad/s in 2.5 s, holds
    1 s and brakes in 2.5 s; the luff accelerates up for 2 s and stops in 2 s; the hoist lifts at
    0.39 m/s and stops; then 1 s of all three flipping sign every period; 2 s to settle."""
    from crane_env.envs.config import ActuatorLimits

    lim = ActuatorLimits()
    A = np.zeros((MANOEUVRE_PERIODS, 6))
    A[0:25, 0] = lim.slew_accel
    A[35:60, 0] = -lim.slew_accel
    A[0:20, 1] = lim.luff_accel
    A[20:40, 1] = -lim.luff_accel
    A[5:18, 3] = -lim.hoist_accel
    A[18:31, 3] = lim.hoist_accel
    sign = np.where(np.arange(10) % 2 == 0, 1.0, -1.0)
    A[60:70, 0] = sign * lim.slew_accel
    A[60:70, 1] = sign * lim.luff_accel
    A[60:70, 3] = -sign * lim.hoist_accel
    return A


def manoeuvre_start(udd: np.ndarray, u0: np.ndarray):
    """(u, u') at every period start of the piecewise-constant accelerations ``udd``."""
    U0 = np.zeros((udd.shape[0] + 1, 6))
    V0 = np.zeros_like(U0)
    U0[0] = u0
    for p in range(udd.shape[0]):
        U0[p + 1] = U0[p] + V0[p] * PERIOD + 0.5 * udd[p] * PERIOD * PERIOD
        V0[p + 1] = V0[p] + udd[p] * PERIOD
    return U0, V0


def manoeuvre_tables(U0, V0, udd, n: int) -> np.ndarray:
    """Per-period stage tables (periods, 2n+1, 18), by the package's constant_acceleration_table."""
    from crane_env.physics.integrators import TABLE_COLS, constant_acceleration_table

    out = np.zeros((udd.shape[0], 2 * n + 1, TABLE_COLS))
    for p in range(udd.shape[0]):
        constant_acceleration_table(U0[p], V0[p], udd[p], PERIOD / n, n, out[p])
    return out


# ------------------------------------------------------------------------------------------------
# references, cached
# ------------------------------------------------------------------------------------------------
def physics_hash() -> str:
    h = hashlib.sha256()
    for name in PHYSICS_SOURCES:
        h.update((ROOT / "crane_env" / "physics" / name).read_bytes())
    return h.hexdigest()[:16]


class Cache:
    def __init__(self, folder: Path, refresh: bool):
        self.folder = folder
        self.refresh = refresh
        self.salt = physics_hash()
        folder.mkdir(parents=True, exist_ok=True)

    def get(self, key: str, compute):
        """compute() -> dict of arrays, stored as OUT/cache/ref-<hash>.npz."""
        name = hashlib.sha256((self.salt + key).encode()).hexdigest()[:20]
        path = self.folder / f"ref-{name}.npz"
        if path.exists() and not self.refresh:
            with np.load(path) as z:
                return {k: z[k] for k in z.files}
        data = compute()
        atomic_save(lambda p: np.savez(open(p, "wb"), **data), path)
        return data


def paper_reference(case, cache: Cache):
    from crane_env.physics import CraneModel

    n_periods = math.ceil(case.t_end / PERIOD - 1e-9)

    def compute():
        model = CraneModel(case.params(), supports=case.supports, substep=PERIOD / 2)
        r = model.simulate(case.profile, n_periods * PERIOD, method="reference", rtol=RTOL, atol=ATOL,
                           sample_dt=PERIOD)
        return {"xi": r.xi_all, "x0": r.state[0]}

    key = f"paper {case.case} {case.c_L!r} {case.load_mass!r} {case.supports} {case.t_end!r} {RTOL} {ATOL}"
    return n_periods, cache.get(key, compute)


def manoeuvre_reference(model, x0, U0, V0, udd, key: str, cache: Cache):
    """solve_ivp over each period (u'' jumps at the boundaries). 'ok' = 0 if it stayed in range."""
    from scipy import integrate

    from crane_env.physics import equations as eq

    def compute():
        M, f, qdd = np.zeros((5, 5)), np.zeros(5), np.zeros(5)
        P = model.P
        X = np.full((udd.shape[0] + 1, 10), np.nan)
        X[0] = x0
        x = x0.copy()
        status = 0
        for p in range(udd.shape[0]):
            u0, v0, a0 = U0[p], V0[p], udd[p]

            def rhs(t, y, u0=u0, v0=v0, a0=a0):
                u = u0 + v0 * t + 0.5 * a0 * t * t
                if not eq.accelerations_call(y[:5], y[5:], u, v0 + a0 * t, a0, P, M, f, qdd):
                    raise RuntimeError("mass matrix not SPD in the reference")
                return np.concatenate((y[5:], qdd))

            def leaves(t, y):
                return min(MAX_DEFLECTION - np.abs(y[:4]).max(), MAX_TILT - abs(y[4]))

            leaves.terminal = True
            sol = integrate.solve_ivp(rhs, (0.0, PERIOD), x, method="DOP853", rtol=RTOL, atol=ATOL, max_step=0.02,
                                      events=leaves)
            if sol.status != 0:
                status = 1
                break
            x = sol.y[:, -1].copy()
            X[p + 1] = x
        return {"X": X, "status": np.array(status)}

    return cache.get(key, compute)


# ------------------------------------------------------------------------------------------------
# the study
# ------------------------------------------------------------------------------------------------
def rel_error(xi, ref) -> float:
    """max over xi0..xi4 of max_t |xi - ref| / max_t |ref| (benchmarks/bench_model.py's measure)."""
    return float(np.max(np.max(np.abs(xi - ref), axis=0) / np.max(np.abs(ref), axis=0)))


def xi_of(X, P):
    from crane_env.physics.integrators import observe_many

    XI = np.zeros((X.shape[0], 4))
    F = np.zeros((X.shape[0], 4))
    observe_many(np.ascontiguousarray(X), P, XI, F)
    return np.column_stack([XI, X[:, 4]])


def scaled_n(n_default: int, omega: float, omega_default: float) -> int:
    """Substeps of a crane with highest frequency omega when the default crane gets n_default."""
    return max(1, math.ceil(n_default * omega / omega_default - 1e-9))


def row_n(row, model, omega_default: float) -> int:
    scheme, n = row
    return model.substeps_per_period if n == "auto" else scaled_n(n, model.omega_max, omega_default)


def study(args) -> dict:
    from tqdm import tqdm

    from crane_env.physics import CraneModel, CraneParams, SimulationDiverged
    from crane_env.physics.capacity import capacity_table
    from crane_env.physics.cases import paper_cases
    from crane_env.physics.integrators import DIAG_SIZE, make_work, step_period
    from crane_env.physics.parameters import REFERENCE_U

    t_start = time.perf_counter()
    cache = Cache(args.out / "cache", args.refresh)
    omega_default = CraneModel().omega_max
    cases = paper_cases()
    booms = boom_configs()
    cranes = analysis_cranes()
    cap = capacity_table(CraneParams())
    udd = manoeuvre_commands()

    # ---- the schemes' own properties
    default_model = CraneModel()
    u_ref = REFERENCE_U
    Mr, Cr, Kr = default_model.linearize(default_model.static_equilibrium(u_ref), u_ref)
    lam = np.linalg.eigvals(np.block([[np.zeros((5, 5)), np.eye(5)],
                                      [-np.linalg.solve(Mr, Kr), -np.linalg.solve(Mr, Cr)]]))
    top = lam[np.argmax(np.abs(lam))]
    zeta_top = float(-top.real / abs(top))
    schemes = {}
    for name, s in SCHEMES.items():
        schemes[name] = {"description": s.description, "evals_per_substep": s.evals_per_step,
                         "extra_evals_per_period": s.extra_per_period, "order": round(observed_order(s.code), 2),
                         "stability_limit_undamped": stability_limit(s.code, 0.0),
                         "stability_limit_at_zeta_top": stability_limit(s.code, zeta_top)}
    # the velocity predictor of vv: v + theta h q'' (theta = 1: second order; 1/2: the half-step
    # velocity, first order in the velocity-dependent forces)
    predictor = {f"theta={th}": {f"zeta={z}": stability_limit(VV, z, theta=th) for z in (0.0, 0.137, 0.3, 0.6)}
                 for th in (1.0, 0.5)}

    # ---- omega_max over poses, per crane (grid over the crane's whole range)
    omega_poses = []
    models = {}
    for label, params in tqdm(cranes, desc="omega over poses", file=sys.stderr):
        m = CraneModel(params)
        models[label] = m
        assert abs(highest_frequency(m, u_ref) - m.omega_max) < 1e-9 * m.omega_max
        best, best_u = 0.0, None
        for u in pose_grid(params, fine=True):
            w = highest_frequency(m, u)
            if w > best:
                best, best_u = w, u
        omega_poses.append({"crane": label, "omega_ref": m.omega_max, "omega_max_over_poses": best,
                            "ratio": best / m.omega_max, "at_pose": [round(float(v), 4) for v in best_u[:4]],
                            "rk4_auto_n": m.substeps_per_period})

    # ---- linearisations over poses (static equilibrium, gravity and contact included)
    linear = []
    for label, params in tqdm(cranes, desc="linearisations", file=sys.stderr):
        m = models[label]
        for u in pose_grid(params, fine=False):
            try:
                q = m.static_equilibrium(u)
            except ValueError:  # tips over statically at this pose
                continue
            M, C, K = m.linearize(q, u)
            Aq, Av = -np.linalg.solve(M, K), -np.linalg.solve(M, C)
            Ks, Cs = np.zeros((5, 5)), np.zeros((5, 5))
            stiff_parts(q, np.zeros(5), m.P, Ks, Cs)
            implicit = (-np.linalg.solve(M, Ks), -np.linalg.solve(M, Cs))
            lam = np.linalg.eigvals(np.block([[np.zeros((5, 5)), np.eye(5)], [Aq, Av]]))
            linear.append({"crane": label, "pose": [round(float(v), 3) for v in u[:4]], "Aq": Aq, "Av": Av,
                           "implicit": implicit, "zeta_max": float(np.max(-lam.real / np.abs(lam)))})
    zeta_max = max(lin["zeta_max"] for lin in linear)

    # ---- the manoeuvre runs: (ground stiffness, bearing rigidity) corners and the default crane,
    # each with a light load and the 360 deg lift-off load of the pose, at every boom configuration
    man_runs = []
    ref_tipped = []
    items = [(c, b, heavy) for c in manoeuvre_cranes() for b in booms for heavy in (False, True)]
    for (label, params), (th2, e1), heavy in tqdm(items, desc="manoeuvre references", file=sys.stderr):
        load = min(float(cap(th2, e1)), HEAVY_LOAD_CLIP) if heavy else LIGHT_LOAD
        p = params.replace(load_mass=load)
        m = CraneModel(p)
        u0 = np.array([0.0, th2, e1, ROPE_START, 0.0, 0.0])
        name = f"{label} load={load:.0f} theta2={math.degrees(th2):.0f} eta1={e1:.2f}"
        try:
            q0 = m.static_equilibrium(u0)
        except ValueError:
            ref_tipped.append(name + " (no static equilibrium)")
            continue
        x0 = np.r_[q0, np.zeros(5)]
        U0, V0 = manoeuvre_start(udd, u0)
        key = f"manoeuvre v1 {name} {p!r} {x0.tobytes().hex()} {udd.tobytes().hex()} {RTOL} {ATOL}"
        ref = manoeuvre_reference(m, x0, U0, V0, udd, key, cache)
        if int(ref["status"]) != 0:
            ref_tipped.append(name + " (tips over in the reference)")
            continue
        xi_ref = xi_of(ref["X"], m.P)
        # compared up to the first period end with two supports lifted (the environments end the
        # episode there: tipped over), if any
        lifted = np.sum(xi_ref[:, :4] <= 0.0, axis=1)
        tips = np.flatnonzero(lifted >= 2)
        end = int(tips[0]) + 1 if tips.size else xi_ref.shape[0]
        man_runs.append({"name": name, "model": m, "x0": x0, "U0": U0, "V0": V0, "xi_ref": xi_ref[:end],
                         "end": end, "tips": bool(tips.size), "lifts": bool(np.any(lifted[:end] >= 1))})

    # ---- paper references
    paper = []
    for c in tqdm(cases, desc="paper references", file=sys.stderr):
        n_periods, ref = paper_reference(c, cache)
        paper.append((c, n_periods, ref))

    # ---- every row
    rows = []
    kernel_check = 0.0
    work = make_work()
    diag = np.zeros(DIAG_SIZE)
    for scheme, n_def in tqdm(ROWS, desc="schemes", file=sys.stderr):
        s = SCHEMES[scheme]
        r = {"scheme": scheme, "n_default": n_def}
        # paper cases, fixed n (auto: each case's automatic count)
        errs, diverged, unstable, evals = [], [], [], []
        for c, n_periods, ref in paper:
            model = CraneModel(c.params(), supports=c.supports)
            n = model.substeps_per_period if n_def == "auto" else n_def
            model = CraneModel(c.params(), supports=c.supports, substep=PERIOD / n)
            evals.append(s.evals(n))
            if scheme == "rk4":
                try:
                    res = model.simulate(c.profile, n_periods * PERIOD, method="fixed", sample_dt=PERIOD)
                    errs.append(rel_error(res.xi_all, ref["xi"]))
                except SimulationDiverged as e:
                    diverged.append(f"{c.case} c_L={c.c_L:.0e}: {e}")
                    unstable.append(f"{c.case} c_L={c.c_L:.0e}")
                    continue
            table = model.stage_table(c.profile, 0.0, n_periods * n)
            idx = (2 * n * np.arange(n_periods))[:, None] + np.arange(2 * n + 1)[None, :]
            U = np.ascontiguousarray(table[idx])
            X = np.zeros((n_periods + 1, 10))
            st, _, _ = run_periods(s.code, ref["x0"], U, model.P, PERIOD / n, X)
            if scheme == "rk4":
                if st == OK:
                    kernel_check = max(kernel_check, float(np.max(np.abs(xi_of(X, model.P) - res.xi_all))))
                continue
            if st != OK:
                diverged.append(f"{c.case} c_L={c.c_L:.0e}: status {st}")
                unstable.append(f"{c.case} c_L={c.c_L:.0e}")
                continue
            errs.append(rel_error(xi_of(X, model.P), ref["xi"]))
            if errs[-1] > UNSTABLE_ERROR:
                unstable.append(f"{c.case} c_L={c.c_L:.0e}")
        r["paper_evals_per_period"] = max(evals)
        r["paper_max_rel_error"] = max(errs) if errs and not diverged else None
        r["paper_diverged"] = diverged
        r["paper_unstable"] = unstable
        # manoeuvres on the randomised corners
        merrs, mdiv, mevals, munst = [], [], [], []
        for run in man_runs:
            m = run["model"]
            n = row_n((scheme, n_def), m, omega_default)
            mevals.append(s.evals(n))
            U = manoeuvre_tables(run["U0"], run["V0"], udd, n)
            X = np.zeros((udd.shape[0] + 1, 10))
            st, fail, _ = run_periods(s.code, run["x0"], U, m.P, PERIOD / n, X)
            good = udd.shape[0] + 1 if st == OK else fail + 1  # rows of X written
            if scheme == "rk4":  # the package's own hot path, as the environments call it
                Xp = np.zeros_like(X)
                x = run["x0"].copy()
                Xp[0] = x
                good_p = udd.shape[0] + 1
                for p in range(udd.shape[0]):
                    stp, _ = step_period(x, run["U0"][p], run["V0"][p], udd[p], m.P, PERIOD / n, n, work, diag)
                    if stp != OK:
                        good_p = p + 1
                        break
                    Xp[p + 1] = x
                k = min(good, good_p)
                kernel_check = max(kernel_check, float(np.max(np.abs(Xp[:k] - X[:k]))) if good == good_p else math.inf)
                X, good = Xp, good_p
            if good < run["end"]:  # left the model's range before the reference tipped over (if it did)
                mdiv.append(run["name"])
                munst.append(run["name"])
                continue
            merrs.append((rel_error(xi_of(X[: run["end"]], m.P), run["xi_ref"]), run["name"], run["lifts"]))
            if merrs[-1][0] > UNSTABLE_ERROR:
                munst.append(run["name"])
        r["manoeuvre_evals_per_period"] = [min(mevals), max(mevals)]
        worst = max(merrs) if merrs else (None, None)
        r["manoeuvre_max_rel_error"] = worst[0] if not mdiv else None
        r["manoeuvre_worst_run"] = worst[1]
        r["manoeuvre_median_rel_error"] = float(np.median([e[0] for e in merrs])) if merrs else None
        for group, lifts in (("in_contact", False), ("lift_off", True)):
            es = [e[0] for e in merrs if e[2] == lifts]
            r[f"manoeuvre_{group}_max_rel_error"] = max(es) if es and not mdiv else None
        r["manoeuvre_diverged"] = mdiv
        r["manoeuvre_unstable"] = munst
        # omega h over poses and linear stability over poses
        wh = 0.0
        for op in omega_poses:
            m = models[op["crane"]]
            wh = max(wh, op["omega_max_over_poses"] * PERIOD / row_n((scheme, n_def), m, omega_default))
        r["max_omega_h_over_poses"] = wh
        radii = []
        for lin in linear:
            n = row_n((scheme, n_def), models[lin["crane"]], omega_default)
            radii.append(spectral_radius_per_step(s.code, n, PERIOD / n, lin["Aq"], lin["Av"], lin["implicit"]))
        k = int(np.argmax(radii))
        rho = radii[k]
        r["linear_max_spectral_radius_per_substep"] = rho
        r["linear_worst"] = f"{linear[k]['crane']} at (theta1, theta2, eta1, eta2) = {linear[k]['pose']}"
        r["linear_unstable_poses"] = int(sum(x > 1.0 + 1e-9 for x in radii))
        r["linear_stable"] = bool(rho <= 1.0 + 1e-9)
        r["stable_everywhere"] = bool(r["linear_stable"] and not unstable and not munst)
        rows.append(r)

    return {
        "period_s": PERIOD, "omega_max_default": omega_default, "zeta_top_default": zeta_top,
        "schemes": schemes, "vv_predictor_stability_limits": predictor, "rows": rows,
        "omega_over_poses": omega_poses, "zeta_max_over_poses": zeta_max,
        "stability_limit_at_zeta_max": {name: stability_limit(s.code, zeta_max) for name, s in SCHEMES.items()},
        "paper_cases": [f"{c.case} c_L={c.c_L:.0e}" for c in cases],
        "manoeuvre_runs": [r["name"] for r in man_runs], "manoeuvre_skipped": ref_tipped,
        "manoeuvre_runs_lifting_a_support": [r["name"] for r in man_runs if r["lifts"]],
        "manoeuvre_runs_tipping_over": [f"{r['name']} at t = {(r['end'] - 1) * PERIOD:.1f} s" for r in man_runs
                                        if r["tips"]],
        "linearisations": len(linear), "kernel_check_max_abs_diff": kernel_check,
        "seconds": time.perf_counter() - t_start,
    }


# ------------------------------------------------------------------------------------------------
# output
# ------------------------------------------------------------------------------------------------
def _fmt(e) -> str:
    return "diverged" if e is None else f"{e:.1e}"


def markdown(res: dict) -> str:
    n_man, n_lin = len(res["manoeuvre_runs"]), res["linearisations"]
    lines = [MARKER, "",
             "| scheme | n (default crane) | evals / period: default crane; randomised cranes | max rel. error, "
             "paper cases | max rel. error, manoeuvres in contact | max rel. error, manoeuvres lifting a support | "
             "median rel. error, manoeuvres | unstable runs: paper; manoeuvres | "
             "max omega h over poses | linear: max spectral radius / substep (unstable poses) | stable everywhere |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        lo, hi = r["manoeuvre_evals_per_period"]
        med = r["manoeuvre_median_rel_error"]
        man = (f"{_fmt(r['manoeuvre_in_contact_max_rel_error'])} | {_fmt(r['manoeuvre_lift_off_max_rel_error'])} | "
               + (f"{med:.1e}" if med is not None else "-"))
        unst = f"{len(r['paper_unstable'])}/{len(res['paper_cases'])}; {len(r['manoeuvre_unstable'])}/{n_man}"
        lines.append(f"| {r['scheme']} | {r['n_default']} | {r['paper_evals_per_period']}; {lo}-{hi} | "
                     f"{_fmt(r['paper_max_rel_error'])} | {man} | {unst} | {r['max_omega_h_over_poses']:.2f} | "
                     f"{r['linear_max_spectral_radius_per_substep']:.4f} ({r['linear_unstable_poses']}/{n_lin}) | "
                     f"{'yes' if r['stable_everywhere'] else 'no'} |")
    z = res["zeta_max_over_poses"]
    lines += ["", "| scheme | order (measured) | stability limit omega h: undamped | at zeta = "
              f"{res['zeta_top_default']:.3f} (default crane's top mode) | at zeta = {z:.3f} (most damped mode "
              "over poses) |", "|---|---|---|---|---|"]
    for name, sc in res["schemes"].items():
        lines.append(f"| {name}: {sc['description']} | {sc['order']} | {sc['stability_limit_undamped']:.3f} | "
                     f"{sc['stability_limit_at_zeta_top']:.3f} | {res['stability_limit_at_zeta_max'][name]:.3f} |")
    pred = res["vv_predictor_stability_limits"]
    zs = list(next(iter(pred.values())))
    lines += ["", "| vv's velocity predictor v + theta h q'' | " + " | ".join(zs) + " |",
              "|---|" + "---|" * len(zs)]
    for th, lim in pred.items():
        lines.append(f"| {th} | " + " | ".join(f"{lim[k]:.3f}" for k in zs) + " |")
    lines += ["", "| crane | omega_max at the reference pose [rad/s] | over poses | ratio | RK4 auto n |",
              "|---|---|---|---|---|"]
    for o in res["omega_over_poses"]:
        lines.append(f"| {o['crane']} | {o['omega_ref']:.1f} | {o['omega_max_over_poses']:.1f} | {o['ratio']:.3f} | "
                     f"{o['rk4_auto_n']} |")
    return "\n".join(lines) + "\n"


def figure(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.8))
    colors = {"rk4": "C0", "ssprk3": "C1", "vv": "C2", "vv_carry": "C3", "nm": "C4", "nm_carry": "C5"}
    ceiling = 1.0
    for name in SCHEMES:
        rs = [r for r in res["rows"] if r["scheme"] == name and r["n_default"] != "auto"]
        ev = [r["paper_evals_per_period"] for r in rs]
        for key, ls, lab in (("paper_max_rel_error", "-", "paper cases"),
                             ("manoeuvre_max_rel_error", "--", "manoeuvres")):
            ys = [r[key] if r[key] is not None else ceiling for r in rs]
            ax1.plot(ev, ys, ls, color=colors[name], marker="o", label=f"{name}, {lab}")
            bad = [(e, y) for e, y, r in zip(ev, ys, rs, strict=True) if r[key] is None]
            if bad:
                ax1.plot(*zip(*bad, strict=True), "x", color="k", ms=9)
            shaky = [(e, y) for e, y, r in zip(ev, ys, rs, strict=True) if not r["stable_everywhere"]]
            if shaky:
                ax1.plot(*zip(*shaky, strict=True), "o", mfc="none", mec="k", ms=11)
        wh = [r["max_omega_h_over_poses"] for r in rs]
        ax2.plot(ev, wh, "o-", color=colors[name], label=name)
        ax2.axhline(res["schemes"][name]["stability_limit_at_zeta_top"], color=colors[name], ls=":", lw=1)
        ax2.axhline(res["stability_limit_at_zeta_max"][name], color=colors[name], ls="-.", lw=0.8)
    for level in (1e-3, 1e-2):
        ax1.axhline(level, color="grey", lw=0.8, ls=":")
    ax1.set_yscale("log")
    ax1.set_xlabel("evaluations of the equations of motion per 0.1 s period (default crane)")
    ax1.set_ylabel("max relative error vs solve_ivp")
    ax1.set_title("solid: paper cases, dashed: manoeuvres; ringed: not stable everywhere; x: diverged (at 1)",
                  fontsize=8)
    ax1.legend(fontsize=7, ncol=2)
    ax1.grid(True, which="both", alpha=0.3)
    ax2.set_xlabel("evaluations per period (default crane)")
    ax2.set_ylabel("largest omega h over poses and cranes")
    ax2.set_title(f"each scheme's limit: dotted at zeta {res['zeta_top_default']:.2f} (default crane's top mode), "
                  f"dash-dot at {res['zeta_max_over_poses']:.2f} (most damped mode)", fontsize=8)
    ax2.legend(fontsize=8)
    ax2.grid(True, alpha=0.3)
    fig.tight_layout()
    atomic_save(lambda p: fig.savefig(p, dpi=110), path)
    plt.close(fig)


def _refuse(out: Path) -> str | None:
    """A non-empty --out is accepted when it holds only this script's files (a previous study, or
    one interrupted after its references were cached)."""
    foreign = sorted(e.name for e in out.iterdir() if e.name not in FILES and not e.name.startswith(".tmp-"))
    if foreign:
        return (f"--out {out}: refusing to write into a folder holding other files (e.g. {foreign[0]!r}); "
                f"choose an empty or new folder, or a previous study's")
    return None


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=ROOT / "results" / "integrator_study",
                   help="output folder (table.md, study.json, study.png, cache/)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--refresh", action="store_true", help="recompute the cached solve_ivp references")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)

    def body():
        check_out_dir(args.out, refuse=_refuse)
        res = study(args)
        args.out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.out / "study.json", json.dumps(res, indent=1))
        atomic_write_text(args.out / "table.md", markdown(res))
        figure(res, args.out / "study.png")
        if args.json:
            print(json.dumps(res))
        else:
            print(markdown(res))
            print(f"written to {args.out}")

    return run_main("integrator_study", body)


if __name__ == "__main__":
    sys.exit(main())
