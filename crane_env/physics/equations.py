"""Equations of motion of the five-DOF truck-crane model (compiled with numba).

Derivation (see ``docs/model.md``): the paper applies Lagrange's equations of the second kind,

    d/dt dEk/dxi' - dEk/dxi + dPhi/dxi' + dEp/dxi = 0,      i = 0..4,

to Ek = Ek1 + ... + Ek6, Ep = Ep1 + ... + Ep8, Phi = Phi1 + Phi2. The model is declared once, in
:mod:`crane_env.physics.declared_crane` (bodies, springs, dampers, gravity, the chassis by its
energies), and its kernels are generated from that declaration by
:mod:`crane_env.physics.declaration` (``generated/truck_crane.py``): Kane's sums of the bodies'
partial velocities, M_jk = sum_B m V_j.V_k + W_j.(I W_k) and f_j = sum_B V_j.(m g - m a_bias) -
W_j.(I alpha_bias + w x I w) + the generalized forces of the springs, dampers and the chassis's
energies, the upper assembly summed as one rigid assembly about the bearing centre over the four
columns it moves in (w_B, alpha_B, beta_B, xi4) and mapped onto d by G. This module holds the
parameter vector's layout, the entry points the integrators and the rest of the package call (which
take the cosines and sines of the angles as the integrators compute them, :func:`kinematics_trig`),
the support forces and ground deflections, the 5x5 solve and the paper's named energy terms. The
tests check the kernels against Lagrange's
equations evaluated by finite differences of the named energy functions below
(:mod:`crane_env.physics.lagrange`), and against energy conservation.

State. The four support coordinates are carried as ``d_i`` [m], the downward displacement of the
chassis at support point S_i from its unloaded contact position (compression of the series pair
ground + outrigger). The paper's ground deflection follows from it (massless pad, equal
stiffness-proportional damping in both springs, so the split is exact at all times):

    xi_i = c_S / (c_T + c_S) * d_i      in contact (d_i > 0, or always in bilateral mode)
    xi_i = d_i                          lifted (unilateral mode): the pad hangs d_i above the ground

``xi4`` [rad] is the tilt of the slewing bearing, positive towards the boom. Chassis kinematics are
linear in d (bilinear deflection surface: heave, pitch, roll and frame twist); the upper assembly's
rotations theta1, xi4, theta2 are kept exact.

Upper-assembly frames: 1 chassis at the bearing (small roll alpha_B about x, then pitch beta_B about
y, both linear in d), 2 slewed by theta1 about the bearing axis, 3 tilted by xi4 about the axis
perpendicular to the boom plane through the bearing centre, 4 the boom, raised by theta2 at pivot A.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .generated.truck_crane import equations_bodies as generated_bodies
from .generated.truck_crane import equations_drives as generated_drives
from .generated.truck_crane import equations_trig as generated_equations_trig
from .layout import Layout

# ------------------------------------------------------------------------------------------------
# Layout of the flat parameter vector P (built by crane_env.physics.model.build_parameter_vector)
# ------------------------------------------------------------------------------------------------
CP_STRIDE = 15  # values per chassis mass point
MAX_CP = 16
P_LAYOUT = Layout("P")
P_G = P_LAYOUT.field()  # gravity [m/s^2]
P_XB = P_LAYOUT.field()  # x of bearing axis [m]
P_HB = P_LAYOUT.field()  # bearing plane height [m]
P_CL = P_LAYOUT.field()  # bearing rigidity c_L [N m/rad]
P_BL = P_LAYOUT.field()  # bearing damping [N m s/rad] (Phi2)
P_MU = P_LAYOUT.field()  # upper mass (operator's cab + working drive)
P_UX = P_LAYOUT.field()
P_UZ = P_LAYOUT.field()
P_UI = P_LAYOUT.field()  # upper inertia m r^2 (isotropic)
P_MCW = P_LAYOUT.field()
P_CWX = P_LAYOUT.field()
P_CWZ = P_LAYOUT.field()
P_CWI = P_LAYOUT.field()
P_AX = P_LAYOUT.field()  # boom pivot A in frame 3
P_AZ = P_LAYOUT.field()
P_MB0 = P_LAYOUT.field()  # boom base mass
P_LB0 = P_LAYOUT.field()  # base length
P_MB1 = P_LAYOUT.field()  # telescopic mass
P_LB1 = P_LAYOUT.field()  # telescopic length
P_MQ = P_LAYOUT.field()  # load mass
P_KT = P_LAYOUT.field()  # chassis torsional stiffness
P_TAU = P_LAYOUT.field()  # support damping time constant beta [s] (c = beta k)
P_BILAT = P_LAYOUT.field()  # 1.0 bilateral, 0.0 unilateral
P_BS = P_LAYOUT.field()  # half width of the support rectangle [m]
P_K = P_LAYOUT.field(4)  # 4 support stiffnesses (series ground + outrigger/tyre) [N/m]
P_FRAC = P_LAYOUT.field(4)  # 4 ground fractions c_sup/(c_T + c_sup)
P_G3 = P_LAYOUT.field(12)  # G (3x4): (w_B, alpha_B, beta_B) = G d
P_MC = P_LAYOUT.field(16)  # chassis mass matrix (4x4): beams (Ek1) + driver's cab (Ek2)
P_GC = P_LAYOUT.field(4)  # chassis gravity generalized force (4)
P_TC = P_LAYOUT.field(8)  # chassis travel coupling (4x2): f -= TC @ (eta3'', eta4'')
P_MCH = P_LAYOUT.field()  # chassis total mass
P_NCP = P_LAYOUT.field()  # number of chassis mass points
P_CP = P_LAYOUT.field(CP_STRIDE * MAX_CP)  # chassis mass points: (m, group, z, J 3x4) per point = CP_STRIDE values each
P_SIZE = P_LAYOUT.seal(globals(), "P_")

N_Q = 5  # free coordinates d0..d3, xi4
N_X = 2 * N_Q  # first-order state: the coordinates and their rates
N_U = 6  # prescribed theta1, theta2, eta1, eta2, eta3, eta4
N_SUPPORTS = 4  # supports S0..S3 (the ground deflections xi0..xi3 belong to d0..d3)
N_BODY = 5  # the declared bodies: operator's cab+drive, counterweight, boom base, boom telescope, load
U_TH1, U_TH2, U_ETA1, U_ETA2, U_ETA3, U_ETA4 = range(6)


@njit(cache=True, inline="always")
def chassis_angles(q, P):
    """Roll alpha_B and pitch beta_B [rad] of the chassis at the bearing (rows 1, 2 of G d), summed
    as the generated kernel's reduced coordinates are."""
    aB = 0.0
    bB = 0.0
    for i in range(4):
        aB += P[P_G3 + 4 + i] * q[i]
        bB += P[P_G3 + 8 + i] * q[i]
    return aB, bB


#: |angle| [rad] up to which :func:`cos_sin` sums the Taylor series instead of calling libm: the
#: chassis roll and pitch and the bearing tilt stay within a few milliradians while the crane stands
SMALL_ANGLE = 0.0625


@njit(cache=True, inline="always")
def small_cos_sin(x):
    """(cos x, sin x) of an angle |x| <= SMALL_ANGLE [rad] by their Taylor series, to the x^10 and
    x^11 terms. The remainders (x^12/12!, x^13/13!) are below 1e-23 of the values there, so the
    result is as exact as libm's (within an ulp: rounding, not truncation) but plain arithmetic,
    which the batched integrator vectorises; no branch, no call."""
    x2 = x * x
    c = 1.0 + x2 * (-1.0 / 2.0 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40320.0 + x2 * (
        -1.0 / 3628800.0)))))
    s = x * (1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362880.0 + x2 * (
        -1.0 / 39916800.0))))))
    return c, s


@njit(cache=True, inline="always")
def cos_sin(x):
    """(cos x, sin x) of a small angle [rad]: :func:`small_cos_sin` for |x| <= SMALL_ANGLE, libm
    beyond (and for NaN)."""
    if abs(x) <= SMALL_ANGLE:
        return small_cos_sin(x)
    return np.cos(x), np.sin(x)


@njit(cache=True, inline="always")
def kinematics_trig(q, u, P):
    """The cosines and sines the generated kernel takes, (cos, sin) of alpha_B, beta_B, theta1,
    xi4 and theta2 in this order. Those of the small angles alpha_B, beta_B and xi4 come from
    :func:`cos_sin`, those of the operating values theta1 and theta2 from libm (the integrator takes
    those once per stage time, :func:`crane_env.physics.integrators.rk4_lanes`)."""
    aB, bB = chassis_angles(q, P)
    ca, sa = cos_sin(aB)
    cb, sb = cos_sin(bB)
    c4, s4 = cos_sin(q[4])
    return (ca, sa, cb, sb, np.cos(u[0]), np.sin(u[0]), c4, s4, np.cos(u[1]), np.sin(u[1]))


@njit(cache=True, inline="always")
def support_forces(q, qd, P, out):
    """Vertical force of the ground on each support [N] (positive = pushes the chassis up)."""
    bil = P[P_BILAT] > 0.5
    beta = P[P_TAU]
    for i in range(4):
        out[i] = _support_force(P, i, q[i], qd[i], bil, beta)


@njit(cache=True, inline="always")
def _support_force(P, i, d, dd, bil, beta):
    """Force of support i [N] at compression d [m] and its rate dd [m/s] (see support_forces)."""
    if bil or d > 0.0:
        F = P[P_K + i] * (d + beta * dd)
        if not bil and F < 0.0:
            F = 0.0
    else:
        F = 0.0
    return F


@njit(cache=True, inline="always")
def ground_deflection(q, P, out):
    """The paper's xi0..xi3 [m] from the support compressions d (positive = contact)."""
    bil = P[P_BILAT] > 0.5
    for i in range(4):
        d = q[i]
        if bil or d > 0.0:
            out[i] = P[P_FRAC + i] * d
        else:
            out[i] = d


@njit(cache=True, inline="always")
def twist_angle(q, P):
    """Frame twist [rad]: roll (about +x) of the front support line minus that of the rear one.

    Roll of a line = (d(y = -b) - d(y = +b)) / (2 b) = (d_left - d_right) / (2 b), with d positive
    down and +y the truck's right (x rear, y right, z up: right-handed); S0/S3 rear left/right,
    S1/S2 front left/right.
    """
    return (q[1] - q[2] - q[0] + q[3]) / (2.0 * P[P_BS])


@njit(cache=True, inline="always")
def mass_matrix_and_forces(q, qd, u, ud, udd, P, M, f):
    """Fill M (5x5) and f (5) so that M q'' = f: Lagrange's equations for d0..d3, xi4, generated from
    the declaration (:func:`mass_matrix_and_forces_trig` with the cosines and sines of
    :func:`kinematics_trig`).

    ``f`` holds every force not proportional to q'': gravity, support springs and dampers (Ep1,
    Phi1), frame twist (Ep2), bearing spring and damper (Ep4, Phi2), and the inertia forces of the
    prescribed motions and velocity products (Ek3..Ek6 through the bias accelerations, Ek1/Ek2
    through travel).
    """
    mass_matrix_and_forces_trig(q, qd, u, ud, udd, P, M, f, kinematics_trig(q, u, P))


@njit(cache=True, inline="always")
def mass_matrix_and_forces_trig(q, qd, u, ud, udd, P, M, f, trig):
    """:func:`mass_matrix_and_forces` given the cosines and sines of :func:`kinematics_trig` (or
    computed as the integrator computes them: those of the operating values once per stage time,
    those of the small angles as series): the kernel generated from the crane's declaration
    (``generated/truck_crane.py``, ``equations_trig``), inlined."""
    generated_equations_trig(q, qd, u, ud, udd, P, M, f, trig)


@njit(cache=True)
def mass_matrix_and_forces_call(q, qd, u, ud, udd, P, M, f):
    """:func:`mass_matrix_and_forces` as a compiled function of its own, for every caller off the
    integrator's hot path (statics, damping, the Python model): the equations of motion are compiled
    once for all of them instead of inlined into each, which cost numba's cold compile ~30 s per
    caller and signature. The same operations in the same order: the same result to the last bit."""
    mass_matrix_and_forces(q, qd, u, ud, udd, P, M, f)


@njit(cache=True, inline="always")
def solve_spd5(M, f, out):
    """Solve M x = f for a symmetric positive definite 5x5 M by its LDL^T factorisation (lower
    triangle of M read): L unit lower triangular, D = diag(d0..d4), no square roots and five
    divisions (the pivots' reciprocals; the Cholesky factor this replaced took five square roots and
    twenty divisions, most of them waiting for the one before). Returns False when M is not positive
    definite (a pivot d_i <= 0, the same test as Cholesky's). Written out with the factor in local
    values, row by row: w_ij = M_ij - sum_k<j w_ik l_jk, l_ij = w_ij / d_j, d_i = M_ii - sum_j<i l_ij w_ij.
    """
    d0 = M[0, 0]
    if d0 <= 0.0:
        return False
    r0 = 1.0 / d0
    w10 = M[1, 0]
    l10 = w10 * r0
    d1 = M[1, 1] - l10 * w10
    if d1 <= 0.0:
        return False
    r1 = 1.0 / d1
    w20 = M[2, 0]
    l20 = w20 * r0
    w21 = M[2, 1] - w20 * l10
    l21 = w21 * r1
    d2 = M[2, 2] - l20 * w20 - l21 * w21
    if d2 <= 0.0:
        return False
    r2 = 1.0 / d2
    w30 = M[3, 0]
    l30 = w30 * r0
    w31 = M[3, 1] - w30 * l10
    l31 = w31 * r1
    w32 = M[3, 2] - w30 * l20 - w31 * l21
    l32 = w32 * r2
    d3 = M[3, 3] - l30 * w30 - l31 * w31 - l32 * w32
    if d3 <= 0.0:
        return False
    r3 = 1.0 / d3
    w40 = M[4, 0]
    l40 = w40 * r0
    w41 = M[4, 1] - w40 * l10
    l41 = w41 * r1
    w42 = M[4, 2] - w40 * l20 - w41 * l21
    l42 = w42 * r2
    w43 = M[4, 3] - w40 * l30 - w41 * l31 - w42 * l32
    l43 = w43 * r3
    d4 = M[4, 4] - l40 * w40 - l41 * w41 - l42 * w42 - l43 * w43
    if d4 <= 0.0:
        return False
    r4 = 1.0 / d4
    # L y = f, then D z = y
    y0 = f[0]
    y1 = f[1] - l10 * y0
    y2 = f[2] - l20 * y0 - l21 * y1
    y3 = f[3] - l30 * y0 - l31 * y1 - l32 * y2
    y4 = f[4] - l40 * y0 - l41 * y1 - l42 * y2 - l43 * y3
    # L^T x = z
    x4 = y4 * r4
    x3 = y3 * r3 - l43 * x4
    x2 = y2 * r2 - l32 * x3 - l42 * x4
    x1 = y1 * r1 - l21 * x2 - l31 * x3 - l41 * x4
    x0 = y0 * r0 - l10 * x1 - l20 * x2 - l30 * x3 - l40 * x4
    out[0] = x0
    out[1] = x1
    out[2] = x2
    out[3] = x3
    out[4] = x4
    return True


@njit(cache=True, inline="always")
def solve_spd(M, f, out):
    """Solve M x = f for a symmetric positive definite n x n M (lower triangle read) by the LDL^T
    factorisation of :func:`solve_spd5`, for any n: the same operations in the same order (for n = 5
    the same result to the last bit), the factor kept in M itself (below the diagonal w_ij, above it
    l_ij, on it 1 / d_i: M is overwritten). Returns False when M is not positive definite."""
    n = f.shape[0]
    for i in range(n):
        for j in range(i):
            s = M[i, j]
            for k in range(j):
                s = s - M[i, k] * M[k, j]  # w_ij = M_ij - sum_k<j w_ik l_jk
            M[i, j] = s
            M[j, i] = s * M[j, j]  # l_ij = w_ij / d_j
        d = M[i, i]
        for k in range(i):
            d = d - M[k, i] * M[i, k]  # d_i = M_ii - sum_k<i l_ik w_ik
        if d <= 0.0:
            return False
        M[i, i] = 1.0 / d
    for i in range(n):  # L y = f
        y = f[i]
        for k in range(i):
            y = y - M[k, i] * out[k]
        out[i] = y
    for i in range(n - 1, -1, -1):  # D z = y, L^T x = z
        x = out[i] * M[i, i]
        for k in range(i + 1, n):
            x = x - M[i, k] * out[k]
        out[i] = x
    return True


@njit(cache=True, inline="always")
def accelerations(q, qd, u, ud, udd, P, M, f, qdd):
    """q'' from the equations of motion. Returns False if the mass matrix is not SPD."""
    mass_matrix_and_forces(q, qd, u, ud, udd, P, M, f)
    return solve_spd5(M, f, qdd)


@njit(cache=True)
def accelerations_call(q, qd, u, ud, udd, P, M, f, qdd):
    """:func:`accelerations` for callers from Python (the reference solver's right-hand side),
    through :func:`mass_matrix_and_forces_call` (nothing inlined twice; the same result)."""
    mass_matrix_and_forces_call(q, qd, u, ud, udd, P, M, f)
    return solve_spd5(M, f, qdd)


# ------------------------------------------------------------------------------------------------
# Energies, each named as in the paper (J). Reference level of potential energy: z = 0 on the
# support plane; spring energies zero when unstrained.
# ------------------------------------------------------------------------------------------------
@njit(cache=True)
def _chassis_energies(q, qd, ud, P):
    """(Ek1, Ek2, Ep2 gravity part, Ep3) of the chassis beams and the driver's cab."""
    g = P[P_G]
    ek1 = 0.0
    ek2 = 0.0
    ep2 = 0.0
    ep3 = 0.0
    n = int(P[P_NCP])
    for p in range(n):
        base = P_CP + CP_STRIDE * p
        m = P[base]
        grp = P[base + 1]
        z0 = P[base + 2]
        vx = ud[4]
        vy = ud[5]
        vz = 0.0
        dz = 0.0
        for i in range(4):
            vx += P[base + 3 + i] * qd[i]
            vy += P[base + 7 + i] * qd[i]
            vz += P[base + 11 + i] * qd[i]
            dz += P[base + 11 + i] * q[i]
        ek = 0.5 * m * (vx * vx + vy * vy + vz * vz)
        ep = m * g * (z0 + dz)
        if grp < 0.5:
            ek1 += ek
            ep2 += ep
        else:
            ek2 += ek
            ep3 += ep
    return ek1, ek2, ep2, ep3


@njit(cache=True)
def energy_terms(q, qd, u, ud, P):
    """The paper's energy terms at one state, as an array (J):

    [Ek1 chassis, Ek2 driver's cab + travel drive, Ek3 operator's cab + working drive,
     Ek4 counterweight, Ek5 telescopic boom, Ek6 load,
     Ep1 outriggers + ground, Ep2 chassis (gravity + frame twist), Ep3 driver's cab,
     Ep4 slewing bearing, Ep5 operator's cab, Ep6 counterweight, Ep7 boom, Ep8 load,
     Phi1 outriggers + ground (dissipation function, W), Phi2 boom-elevation cylinder (W)]
    """
    bodies = np.zeros(2 * N_BODY)  # per body its kinetic energy and the height of its mass centre
    generated_bodies(q, qd, u, ud, P, bodies)
    out = np.zeros(16)
    ek1, ek2, ep2g, ep3 = _chassis_energies(q, qd, ud, P)
    out[0] = ek1
    out[1] = ek2
    g = P[P_G]
    out[2] = bodies[0]
    out[3] = bodies[2]
    out[4] = bodies[4] + bodies[6]
    out[5] = bodies[8]
    # Ep1: springs of the supports (both springs of each series pair)
    bil = P[P_BILAT] > 0.5
    ep1 = 0.0
    phi1 = 0.0
    for i in range(4):
        d = q[i]
        if bil or d > 0.0:
            ep1 += 0.5 * P[P_K + i] * d * d
            # Phi1 = 1/2 beta k d'^2 while in contact (the damper force cannot pull in unilateral mode)
            Fd = P[P_K + i] * (d + P[P_TAU] * qd[i])
            if bil or Fd > 0.0:
                phi1 += 0.5 * P[P_TAU] * P[P_K + i] * qd[i] ** 2
    out[6] = ep1
    tw = twist_angle(q, P)
    out[7] = ep2g + 0.5 * P[P_KT] * tw * tw
    out[8] = ep3
    out[9] = 0.5 * P[P_CL] * q[4] ** 2
    out[10] = P[P_MU] * g * bodies[1]
    out[11] = P[P_MCW] * g * bodies[3]
    out[12] = (P[P_MB0] * bodies[5] + P[P_MB1] * bodies[7]) * g
    out[13] = P[P_MQ] * g * bodies[9]
    out[14] = phi1
    out[15] = 0.5 * P[P_BL] * qd[4] ** 2
    return out


@njit(cache=True)
def dissipated_power(q, qd, P):
    """Power lost in the support and bearing dampers [W] (= 2 Phi for linear dampers)."""
    bil = P[P_BILAT] > 0.5
    p = P[P_BL] * qd[4] ** 2
    for i in range(4):
        d = q[i]
        if bil or d > 0.0:
            Fel = P[P_K + i] * d
            Fd = P[P_K + i] * P[P_TAU] * qd[i]
            if bil or Fel + Fd > 0.0:
                p += Fd * qd[i]
            else:
                # force clipped to zero: the damper gives back the elastic part only
                p += -Fel * qd[i]
    return p


@njit(cache=True)
def drive_forces(q, qd, qdd, u, ud, udd, P):
    """Generalized forces the drives must exert along theta1, theta2, eta1..eta4 (N m or N).

    Kane's equations along the prescribed coordinates, generated from the declaration
    (``equations_drives``): the bodies' inertia, gravity and the bearing's torque along each, and the
    chassis's share for travel. Their power sum Q_u u' closes the energy balance with the drives.
    """
    Q = np.zeros(N_U)
    generated_drives(q, qd, qdd, u, ud, udd, P, Q)
    return Q
