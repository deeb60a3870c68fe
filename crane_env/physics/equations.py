"""Equations of motion of the five-DOF truck-crane model (compiled with numba).

Derivation (see ``docs/model.md``): the paper applies Lagrange's equations of the second kind,

    d/dt dEk/dxi' - dEk/dxi + dPhi/dxi' + dEp/dxi = 0,      i = 0..4,

to Ek = Ek1 + ... + Ek6, Ep = Ep1 + ... + Ep8, Phi = Phi1 + Phi2. For a holonomic system the left
side equals Kane's generalized inertia and active forces, so we assemble it numerically from the
bodies' partial velocities: for every rigid body B with mass m, inertia I, velocity v = sum V_j y_j'
+ (prescribed part) and angular velocity w = sum W_j y_j' + (prescribed part),

    M_jk += m V_j.V_k + W_j.(I W_k)                          (= d2 Ek_B / dy_j' dy_k')
    f_j  += V_j.(m g - m a_bias) - W_j.(I alpha_bias + w x I w)

where a_bias, alpha_bias are the accelerations with the free accelerations set to zero (they carry
the prescribed accelerations theta'', eta'' and all velocity-product terms). This is exact, needs no
symbolic expression swell and costs about a microsecond per evaluation. The tests check it against
Lagrange's equations evaluated by finite differences of the named energy functions below, and
against energy conservation.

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
N_Y = 10  # upper-assembly columns: w_B, alpha_B, beta_B, xi4, theta1, theta2, eta1, eta2, eta3, eta4
N_BODY = 5  # operator's cab+drive, counterweight, boom base, boom telescope, load
U_TH1, U_TH2, U_ETA1, U_ETA2, U_ETA3, U_ETA4 = range(6)


@njit(cache=True, inline="always")
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, inline="always")
def chassis_angles(q, P):
    """Roll alpha_B and pitch beta_B [rad] of the chassis at the bearing (rows 1, 2 of G d), summed
    as in :func:`upper_kinematics`."""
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
    """The cosines and sines :func:`upper_kinematics` needs, (cos, sin) of alpha_B, beta_B, theta1,
    xi4 and theta2 in this order. Those of the small angles alpha_B, beta_B and xi4 come from
    :func:`cos_sin`, those of the operating values theta1 and theta2 from libm."""
    return kinematics_trig_th(q, P, np.cos(u[0]), np.sin(u[0]), np.cos(u[1]), np.sin(u[1]))


@njit(cache=True, inline="always")
def kinematics_trig_th(q, P, c1, s1, c2, s2):
    """:func:`kinematics_trig` given the cosines and sines of theta1 (c1, s1) and theta2 (c2, s2):
    the integrators take those once per row of the operating values' table, not once per stage."""
    aB, bB = chassis_angles(q, P)
    ca, sa = cos_sin(aB)
    cb, sb = cos_sin(bB)
    c4, s4 = cos_sin(q[4])
    return (ca, sa, cb, sb, c1, s1, c4, s4, c2, s2)


@njit(cache=True, inline="always")
def upper_kinematics(q, qd, u, ud, udd, P, pos, vel, omg, abias, albias, ax):
    """Positions, velocities and bias accelerations of the upper bodies and their joint axes
    (:func:`upper_kinematics_trig` with the cosines and sines of :func:`kinematics_trig`)."""
    upper_kinematics_trig(q, qd, u, ud, udd, P, kinematics_trig(q, u, P), pos, vel, omg, abias, albias, ax)


@njit(cache=True, inline="always")
def upper_kinematics_values(q, qd, u, ud, udd, P, trig):
    """Positions, velocities and bias accelerations of the upper bodies and their joint axes, given
    ``trig`` of :func:`kinematics_trig`, as values: ``(pos, vel, omg, abias, albias, ax)``, each a
    tuple of (x, y, z) tuples (world frame).

    For body b in (0 operator's cab + drive, 1 counterweight, 2 boom base, 3 boom telescope,
    4 load): ``pos[b]`` [m], ``vel[b]`` [m/s], ``omg[b]`` [rad/s], ``abias[b]`` [m/s^2] and
    ``albias[b]`` [rad/s^2] (accelerations with xi'' = 0; prescribed accelerations included).
    ``ax`` rows: 0 O1 (chassis at the bearing, support plane), 1 O2 (bearing centre), 2 boom pivot
    A, 3 boom tip, 4 beta_B axis, 5 xi4 axis, 6 slewing axis, 7 boom-plane normal (frame 3 y),
    8 boom axis e_b. :func:`_partial_at` turns them into partial velocities.

    Values, not arrays: inlined into the integrators, the compiler keeps them in registers, and
    what the equations of motion do not read (the velocities) it does not compute; written into
    arrays (:func:`upper_kinematics_trig`), every value was a store and a load again, and the
    stores kept the compiler from keeping ``P`` in registers.
    """
    wB = 0.0
    wBd = 0.0
    aBd = 0.0
    bBd = 0.0
    for i in range(4):
        wB += P[P_G3 + i] * q[i]
        wBd += P[P_G3 + i] * qd[i]
        aBd += P[P_G3 + 4 + i] * qd[i]
        bBd += P[P_G3 + 8 + i] * qd[i]
    xi4d = qd[4]
    e1, e2, e3, e4 = u[2], u[3], u[4], u[5]
    th1d, th2d, e1d, e2d, e3d, e4d = ud[0], ud[1], ud[2], ud[3], ud[4], ud[5]
    th1dd, th2dd, e1dd, e2dd, e3dd, e4dd = udd[0], udd[1], udd[2], udd[3], udd[4], udd[5]
    hB = P[P_HB]

    ca, sa, cb, sb, c1, s1, c4_, s4_, c2_, s2_ = trig
    # R1 = Rx(alpha_B) Ry(beta_B): its columns
    c1x = (cb, sa * sb, -ca * sb)
    c1y = (0.0, ca, sa)
    c1z = (sb, -sa * cb, ca * cb)
    # R2 = R1 Rz(theta1)
    c2x = (c1x[0] * c1 + c1y[0] * s1, c1x[1] * c1 + c1y[1] * s1, c1x[2] * c1 + c1y[2] * s1)
    c2y = (-c1x[0] * s1 + c1y[0] * c1, -c1x[1] * s1 + c1y[1] * c1, -c1x[2] * s1 + c1y[2] * c1)
    c2z = c1z
    # R3 = R2 Ry(xi4): positive xi4 lowers the boom side
    c3x = (c2x[0] * c4_ - c2z[0] * s4_, c2x[1] * c4_ - c2z[1] * s4_, c2x[2] * c4_ - c2z[2] * s4_)
    c3y = c2y
    c3z = (c2x[0] * s4_ + c2z[0] * c4_, c2x[1] * s4_ + c2z[1] * c4_, c2x[2] * s4_ + c2z[2] * c4_)
    # boom axis: R4 = R3 Ry(-theta2)
    e_b = (c3x[0] * c2_ + c3z[0] * s2_, c3x[1] * c2_ + c3z[1] * s2_, c3x[2] * c2_ + c3z[2] * s2_)

    # angular velocities and bias angular accelerations (axis k fixed in the parent: k' = w_p x k)
    w1 = (aBd, bBd * c1y[1], bBd * c1y[2])
    t = _cross(1.0, 0.0, 0.0, c1y[0], c1y[1], c1y[2])
    al1 = (aBd * bBd * t[0], aBd * bBd * t[1], aBd * bBd * t[2])
    w2 = (w1[0] + th1d * c1z[0], w1[1] + th1d * c1z[1], w1[2] + th1d * c1z[2])
    t = _cross(w1[0], w1[1], w1[2], c1z[0], c1z[1], c1z[2])
    al2 = (al1[0] + th1dd * c1z[0] + th1d * t[0], al1[1] + th1dd * c1z[1] + th1d * t[1],
           al1[2] + th1dd * c1z[2] + th1d * t[2])
    w3 = (w2[0] + xi4d * c2y[0], w2[1] + xi4d * c2y[1], w2[2] + xi4d * c2y[2])
    t = _cross(w2[0], w2[1], w2[2], c2y[0], c2y[1], c2y[2])
    al3 = (al2[0] + xi4d * t[0], al2[1] + xi4d * t[1], al2[2] + xi4d * t[2])
    w4 = (w3[0] - th2d * c3y[0], w3[1] - th2d * c3y[1], w3[2] - th2d * c3y[2])
    t = _cross(w3[0], w3[1], w3[2], c3y[0], c3y[1], c3y[2])
    al4 = (al3[0] - th2dd * c3y[0] - th2d * t[0], al3[1] - th2dd * c3y[1] - th2d * t[1],
           al3[2] - th2dd * c3y[2] - th2d * t[2])

    # O1 (chassis at the bearing, on the support plane) and O2 (bearing centre)
    o1 = (P[P_XB] + e3, e4, wB)
    s12 = (hB * c1z[0], hB * c1z[1], hB * c1z[2])
    o2 = (o1[0] + s12[0], o1[1] + s12[1], o1[2] + s12[2])
    t = _cross(w1[0], w1[1], w1[2], s12[0], s12[1], s12[2])
    v2 = (e3d + t[0], e4d + t[1], wBd + t[2])
    t2 = _cross(w1[0], w1[1], w1[2], t[0], t[1], t[2])
    t3 = _cross(al1[0], al1[1], al1[2], s12[0], s12[1], s12[2])
    a2 = (e3dd + t3[0] + t2[0], e4dd + t3[1] + t2[1], t3[2] + t2[2])

    # points fixed in frame 3: operator's cab + drive (0), counterweight (1), pivot A
    p0, v0, a0 = _frame3_point(P[P_UX], P[P_UZ], c3x, c3z, o2, v2, a2, w3, al3)
    p1, v1, a1 = _frame3_point(P[P_CWX], P[P_CWZ], c3x, c3z, o2, v2, a2, w3, al3)
    pA, vA, aA = _frame3_point(P[P_AX], P[P_AZ], c3x, c3z, o2, v2, a2, w3, al3)

    # boom points: base CoM (2), telescope CoM (3), tip (4, the load's slot, then shifted)
    wxe = _cross(w4[0], w4[1], w4[2], e_b[0], e_b[1], e_b[2])
    t2 = _cross(w4[0], w4[1], w4[2], wxe[0], wxe[1], wxe[2])
    t3 = _cross(al4[0], al4[1], al4[2], e_b[0], e_b[1], e_b[2])
    p2, v2b, a2b = _boom_point(0.5 * P[P_LB0], 0.0, 0.0, pA, vA, aA, e_b, wxe, t2, t3)
    p3, v3, a3 = _boom_point(e1 - 0.5 * P[P_LB1], e1d, e1dd, pA, vA, aA, e_b, wxe, t2, t3)
    tip, vt, at = _boom_point(e1, e1d, e1dd, pA, vA, aA, e_b, wxe, t2, t3)
    # the load hangs eta2 below the tip along the world vertical
    p4 = (tip[0], tip[1], tip[2] - e2)
    v4 = (vt[0], vt[1], vt[2] - e2d)
    a4 = (at[0], at[1], at[2] - e2dd)
    return ((p0, p1, p2, p3, p4), (v0, v1, v2b, v3, v4), (w3, w3, w4, w4, w4), (a0, a1, a2b, a3, a4),
            (al3, al3, al4, al4, al4), (o1, o2, pA, tip, c1y, c2y, c1z, c3y, e_b))


@njit(cache=True, inline="always")
def _frame3_point(rx, rz, c3x, c3z, o2, v2, a2, w3, al3):
    """Position, velocity and bias acceleration of the point (rx, 0, rz) of frame 3 (about O2)."""
    s = (rx * c3x[0] + rz * c3z[0], rx * c3x[1] + rz * c3z[1], rx * c3x[2] + rz * c3z[2])
    t = _cross(w3[0], w3[1], w3[2], s[0], s[1], s[2])
    t2 = _cross(w3[0], w3[1], w3[2], t[0], t[1], t[2])
    t3 = _cross(al3[0], al3[1], al3[2], s[0], s[1], s[2])
    pk = (o2[0] + s[0], o2[1] + s[1], o2[2] + s[2])
    vk = (v2[0] + t[0], v2[1] + t[1], v2[2] + t[2])
    ak = (a2[0] + t3[0] + t2[0], a2[1] + t3[1] + t2[1], a2[2] + t3[2] + t2[2])
    return pk, vk, ak


@njit(cache=True, inline="always")
def _boom_point(c, cd, cdd, pA, vA, aA, e_b, wxe, t2, t3):
    """Position, velocity and bias acceleration of the boom point ``c`` [m] from the pivot A along
    e_b, moving along the boom at cd [m/s] and cdd [m/s^2]."""
    p = (pA[0] + c * e_b[0], pA[1] + c * e_b[1], pA[2] + c * e_b[2])
    v = (vA[0] + c * wxe[0] + cd * e_b[0], vA[1] + c * wxe[1] + cd * e_b[1], vA[2] + c * wxe[2] + cd * e_b[2])
    a = (aA[0] + c * (t3[0] + t2[0]) + 2.0 * cd * wxe[0] + cdd * e_b[0],
         aA[1] + c * (t3[1] + t2[1]) + 2.0 * cd * wxe[1] + cdd * e_b[1],
         aA[2] + c * (t3[2] + t2[2]) + 2.0 * cd * wxe[2] + cdd * e_b[2])
    return p, v, a


@njit(cache=True, inline="always")
def upper_kinematics_trig(q, qd, u, ud, udd, P, trig, pos, vel, omg, abias, albias, ax):
    """:func:`upper_kinematics_values` written into the arrays ``pos``, ``vel``, ``omg``,
    ``abias``, ``albias`` (5 x 3) and ``ax`` (9 x 3), for the callers that keep them (energies,
    drive forces, the general Kane assembly)."""
    vals = upper_kinematics_values(q, qd, u, ud, udd, P, trig)
    for b in range(N_BODY):
        for i in range(3):
            pos[b, i] = vals[0][b][i]
            vel[b, i] = vals[1][b][i]
            omg[b, i] = vals[2][b][i]
            abias[b, i] = vals[3][b][i]
            albias[b, i] = vals[4][b][i]
    for r in range(9):
        for i in range(3):
            ax[r, i] = vals[5][r][i]


@njit(cache=True, inline="always")
def _partial_at(b, j, px, py, pz, ax):
    kx = ky = kz = 0.0  # axis
    ox = oy = oz = 0.0  # point on the axis
    rev = True
    if j == 0:
        return 0.0, 0.0, 1.0, 0.0, 0.0, 0.0
    elif j == 1:
        kx = 1.0
        ox, oy, oz = ax[0, 0], ax[0, 1], ax[0, 2]
    elif j == 2:
        kx, ky, kz = ax[4, 0], ax[4, 1], ax[4, 2]
        ox, oy, oz = ax[0, 0], ax[0, 1], ax[0, 2]
    elif j == 3:
        kx, ky, kz = ax[5, 0], ax[5, 1], ax[5, 2]
        ox, oy, oz = ax[1, 0], ax[1, 1], ax[1, 2]
    elif j == 4:
        kx, ky, kz = ax[6, 0], ax[6, 1], ax[6, 2]
        ox, oy, oz = ax[1, 0], ax[1, 1], ax[1, 2]
    elif j == 5:
        if b < 2:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        kx, ky, kz = -ax[7, 0], -ax[7, 1], -ax[7, 2]
        ox, oy, oz = ax[2, 0], ax[2, 1], ax[2, 2]
    else:
        rev = False
    if rev:
        if b == 4:  # the load is carried with the tip
            px, py, pz = ax[3, 0], ax[3, 1], ax[3, 2]
        v = _cross(kx, ky, kz, px - ox, py - oy, pz - oz)
        return v[0], v[1], v[2], kx, ky, kz
    if j == 6:
        if b >= 3:
            return ax[8, 0], ax[8, 1], ax[8, 2], 0.0, 0.0, 0.0
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if j == 7:
        if b == 4:
            return 0.0, 0.0, -1.0, 0.0, 0.0, 0.0
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if j == 8:
        return 1.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return 0.0, 1.0, 0.0, 0.0, 0.0, 0.0


@njit(cache=True, inline="always")
def _inertia_times(b, P, eb0, eb1, eb2, x, y, z):
    """I_b (world frame) times the vector (x, y, z) for upper body b.

    Operator's cab/drive and counterweight: isotropic m r^2; boom sections: slender rods
    m L^2 / 12 (1 - e_b e_b^T) (the boom's distributed mass); load: point mass.
    """
    if b == 0:
        k = P[P_UI]
        return k * x, k * y, k * z
    if b == 1:
        k = P[P_CWI]
        return k * x, k * y, k * z
    if b == 4:
        return 0.0, 0.0, 0.0
    if b == 2:
        k = P[P_MB0] * P[P_LB0] ** 2 / 12.0
    else:
        k = P[P_MB1] * P[P_LB1] ** 2 / 12.0
    d = eb0 * x + eb1 * y + eb2 * z
    return k * (x - d * eb0), k * (y - d * eb1), k * (z - d * eb2)


@njit(cache=True, inline="always")
def _body_mass(b, P):
    if b == 0:
        return P[P_MU]
    if b == 1:
        return P[P_MCW]
    if b == 2:
        return P[P_MB0]
    if b == 3:
        return P[P_MB1]
    return P[P_MQ]


@njit(cache=True)
def upper_generalized(P, ncol, pos, omg, abias, albias, ax, Vs, My, fy):
    """Kane assembly over the upper bodies: My (ncol x ncol) and fy (ncol) in the y columns.

    ``Vs`` is scratch of shape (>= ncol, 6) for one body's partial velocities.
    """
    g = P[P_G]
    eb0, eb1, eb2 = ax[8, 0], ax[8, 1], ax[8, 2]
    for j in range(ncol):
        fy[j] = 0.0
        for k in range(ncol):
            My[j, k] = 0.0
    for b in range(N_BODY):
        m = _body_mass(b, P)
        if m == 0.0:
            continue
        wx, wy, wz = omg[b, 0], omg[b, 1], omg[b, 2]
        Iw = _inertia_times(b, P, eb0, eb1, eb2, wx, wy, wz)
        gyro = _cross(wx, wy, wz, Iw[0], Iw[1], Iw[2])
        Ia = _inertia_times(b, P, eb0, eb1, eb2, albias[b, 0], albias[b, 1], albias[b, 2])
        Fx = -m * abias[b, 0]
        Fy = -m * abias[b, 1]
        Fz = -m * (g + abias[b, 2])
        Tx = -Ia[0] - gyro[0]
        Ty = -Ia[1] - gyro[1]
        Tz = -Ia[2] - gyro[2]
        for j in range(ncol):
            pv = _partial_at(b, j, pos[b, 0], pos[b, 1], pos[b, 2], ax)
            for i in range(6):
                Vs[j, i] = pv[i]
        for j in range(ncol):
            fy[j] += (Vs[j, 0] * Fx + Vs[j, 1] * Fy + Vs[j, 2] * Fz
                      + Vs[j, 3] * Tx + Vs[j, 4] * Ty + Vs[j, 5] * Tz)
            IW = _inertia_times(b, P, eb0, eb1, eb2, Vs[j, 3], Vs[j, 4], Vs[j, 5])
            for k in range(j + 1):
                My[j, k] += (m * (Vs[j, 0] * Vs[k, 0] + Vs[j, 1] * Vs[k, 1] + Vs[j, 2] * Vs[k, 2])
                             + IW[0] * Vs[k, 3] + IW[1] * Vs[k, 4] + IW[2] * Vs[k, 5])
    for j in range(ncol):
        for k in range(j):
            My[k, j] = My[j, k]


@njit(cache=True, inline="always")
def upper_generalized4(P, pos, omg, abias, albias, ax, My, fy):
    """Fast path of :func:`upper_generalized` for the four free columns (w_B, alpha_B, beta_B, xi4).

    The three joints behind these columns carry the whole upper assembly, so their partial angular
    velocities are the same for every body (0, e_x, beta axis, xi4 axis) and the partial
    velocities are k x r. The Kane sums then reduce to the assembly's mass, first and second
    moments about O1, summed inertia tensor, resultant force and moment: O(bodies) work instead
    of O(bodies x columns^2). The tests check it against the general assembly.

    ``pos``, ``omg``, ``abias``, ``albias`` and ``ax`` are those of :func:`upper_kinematics_values`
    (tuples) or of :func:`upper_kinematics_trig` (arrays), row by row.
    """
    g = P[P_G]
    eb0, eb1, eb2 = ax[8][0], ax[8][1], ax[8][2]
    o1 = (ax[0][0], ax[0][1], ax[0][2])
    s = (ax[1][0] - o1[0], ax[1][1] - o1[1], ax[1][2] - o1[2])  # O2 - O1
    mt = 0.0
    S0 = S1 = S2 = 0.0
    J00 = J01 = J02 = J11 = J12 = J22 = 0.0
    I00 = I01 = I02 = I11 = I12 = I22 = 0.0
    F0 = F1 = F2 = 0.0
    M0 = M1 = M2 = 0.0
    for b in range(N_BODY):
        m = _body_mass(b, P)
        if m == 0.0:
            continue
        # the body's wrench is written out here as in upper_generalized: a shared helper taking
        # the arrays cost 40 % of the RK4 throughput (benchmarks/bench_model.py)
        if b == 4:  # the load's partial velocities are the tip's (it hangs plumb, no sway)
            rx, ry, rz = ax[3][0] - o1[0], ax[3][1] - o1[1], ax[3][2] - o1[2]
        else:
            rx, ry, rz = pos[b][0] - o1[0], pos[b][1] - o1[1], pos[b][2] - o1[2]
        mt += m
        S0 += m * rx
        S1 += m * ry
        S2 += m * rz
        J00 += m * rx * rx
        J01 += m * rx * ry
        J02 += m * rx * rz
        J11 += m * ry * ry
        J12 += m * ry * rz
        J22 += m * rz * rz
        wx, wy, wz = omg[b][0], omg[b][1], omg[b][2]
        Iw = _inertia_times(b, P, eb0, eb1, eb2, wx, wy, wz)
        gyro = _cross(wx, wy, wz, Iw[0], Iw[1], Iw[2])
        Ia = _inertia_times(b, P, eb0, eb1, eb2, albias[b][0], albias[b][1], albias[b][2])
        Fx = -m * abias[b][0]
        Fy = -m * abias[b][1]
        Fz = -m * (g + abias[b][2])
        F0 += Fx
        F1 += Fy
        F2 += Fz
        t = _cross(rx, ry, rz, Fx, Fy, Fz)
        M0 += t[0] - Ia[0] - gyro[0]
        M1 += t[1] - Ia[1] - gyro[1]
        M2 += t[2] - Ia[2] - gyro[2]
        if b < 2:
            k = P[P_UI] if b == 0 else P[P_CWI]
            I00 += k
            I11 += k
            I22 += k
        elif b < 4:
            k = P[P_MB0] * P[P_LB0] ** 2 / 12.0 if b == 2 else P[P_MB1] * P[P_LB1] ** 2 / 12.0
            I00 += k * (1.0 - eb0 * eb0)
            I01 -= k * eb0 * eb1
            I02 -= k * eb0 * eb2
            I11 += k * (1.0 - eb1 * eb1)
            I12 -= k * eb1 * eb2
            I22 += k * (1.0 - eb2 * eb2)
    trJ = J00 + J11 + J22
    # axes of columns 1..3 and their points: e_x and the beta axis through O1, the xi4 axis
    # through O2 = O1 + s
    ks = ((1.0, 0.0, 0.0), (ax[4][0], ax[4][1], ax[4][2]), (ax[5][0], ax[5][1], ax[5][2]))
    # f: column 0 (heave) takes the vertical resultant, the rotations the moment about their point
    fy[0] = F2
    sxF = _cross(s[0], s[1], s[2], F0, F1, F2)
    for j in range(3):
        a = ks[j]
        mx, my, mz = M0, M1, M2
        if j == 2:
            mx, my, mz = M0 - sxF[0], M1 - sxF[1], M2 - sxF[2]
        fy[1 + j] = a[0] * mx + a[1] * my + a[2] * mz
    # M: heave-heave, heave-rotation, rotation-rotation
    My[0, 0] = mt
    for j in range(3):
        a = ks[j]
        # V0 . (a x r) summed = e_z . (a x S'), S' the first moment about the column's point
        Sx, Sy, Sz = S0, S1, S2
        if j == 2:
            Sx, Sy, Sz = S0 - mt * s[0], S1 - mt * s[1], S2 - mt * s[2]
        v = _cross(a[0], a[1], a[2], Sx, Sy, Sz)
        My[0, 1 + j] = v[2]
        My[1 + j, 0] = v[2]
    for j in range(3):
        a = ks[j]
        Ia0 = I00 * a[0] + I01 * a[1] + I02 * a[2]
        Ia1 = I01 * a[0] + I11 * a[1] + I12 * a[2]
        Ia2 = I02 * a[0] + I12 * a[1] + I22 * a[2]
        for k in range(j + 1):
            c = ks[k]
            Jc0 = J00 * c[0] + J01 * c[1] + J02 * c[2]
            Jc1 = J01 * c[0] + J11 * c[1] + J12 * c[2]
            Jc2 = J02 * c[0] + J12 * c[1] + J22 * c[2]
            ac = a[0] * c[0] + a[1] * c[1] + a[2] * c[2]
            # sum m (a x r).(c x r) = (a.c) tr J - a^T J c
            val = ac * trJ - (a[0] * Jc0 + a[1] * Jc1 + a[2] * Jc2)
            if j == 2 and k == 2:
                # about O2: sum m |c x (r - s)|^2
                cs = _cross(c[0], c[1], c[2], s[0], s[1], s[2])
                cS = _cross(c[0], c[1], c[2], S0, S1, S2)
                val += -2.0 * (cS[0] * cs[0] + cS[1] * cs[1] + cS[2] * cs[2]) + mt * (
                    cs[0] * cs[0] + cs[1] * cs[1] + cs[2] * cs[2])
            elif j == 2:
                # sum m (c x r).(a x (r - s)) with a the xi4 axis = ... - (c x S).(a x s)
                as_ = _cross(a[0], a[1], a[2], s[0], s[1], s[2])
                cS = _cross(c[0], c[1], c[2], S0, S1, S2)
                val -= cS[0] * as_[0] + cS[1] * as_[1] + cS[2] * as_[2]
            val += c[0] * Ia0 + c[1] * Ia1 + c[2] * Ia2
            My[1 + j, 1 + k] = val
            My[1 + k, 1 + j] = val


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


#: Layout of the kernels' scratch space (one flat array, viewed by :func:`scratch_views`)
SCRATCH_LAYOUT = Layout("scratch")
S_POS = SCRATCH_LAYOUT.field(N_BODY * 3)  # body positions [m]
S_VEL = SCRATCH_LAYOUT.field(N_BODY * 3)  # body velocities [m/s]
S_OMG = SCRATCH_LAYOUT.field(N_BODY * 3)  # body angular velocities [rad/s]
S_AB = SCRATCH_LAYOUT.field(N_BODY * 3)  # bias accelerations [m/s^2]
S_ALB = SCRATCH_LAYOUT.field(N_BODY * 3)  # bias angular accelerations [rad/s^2]
S_AX = SCRATCH_LAYOUT.field(9 * 3)  # joint points and axes (see upper_kinematics)
S_VS = SCRATCH_LAYOUT.field(N_Y * 6)  # partial velocities
S_MY = SCRATCH_LAYOUT.field(N_Y * N_Y)  # upper-assembly mass matrix
S_FY = SCRATCH_LAYOUT.field(N_Y)  # upper-assembly forces
SCRATCH_SIZE = SCRATCH_LAYOUT.seal(globals(), "S_")


@njit(cache=True, inline="always")
def scratch_views(work, o):
    """The scratch arrays of the kernels as views of ``work[o : o + SCRATCH_SIZE]``."""
    return (work[o + S_POS : o + S_POS + N_BODY * 3].reshape((N_BODY, 3)),
            work[o + S_VEL : o + S_VEL + N_BODY * 3].reshape((N_BODY, 3)),
            work[o + S_OMG : o + S_OMG + N_BODY * 3].reshape((N_BODY, 3)),
            work[o + S_AB : o + S_AB + N_BODY * 3].reshape((N_BODY, 3)),
            work[o + S_ALB : o + S_ALB + N_BODY * 3].reshape((N_BODY, 3)),
            work[o + S_AX : o + S_AX + 27].reshape((9, 3)),
            work[o + S_VS : o + S_VS + N_Y * 6].reshape((N_Y, 6)),
            work[o + S_MY : o + S_MY + N_Y * N_Y].reshape((N_Y, N_Y)),
            work[o + S_FY : o + S_FY + N_Y])


@njit(cache=True)
def make_scratch():
    """Scratch arrays of the kernels (allocate once, reuse for every evaluation)."""
    return scratch_views(np.zeros(SCRATCH_SIZE), 0)


@njit(cache=True, inline="always")
def mass_matrix_and_forces(q, qd, u, ud, udd, P, M, f, scratch, ncol=4):
    """Fill M (5x5) and f (5) so that M q'' = f: Lagrange's equations for d0..d3, xi4.

    ``f`` holds every force not proportional to q'': gravity, support springs and dampers (Ep1,
    Phi1), frame twist (Ep2), bearing spring and damper (Ep4, Phi2), and the inertia forces of the
    prescribed motions and velocity products (Ek3..Ek6 through the bias accelerations, Ek1/Ek2
    through travel). Returns nothing; ``scratch`` comes from :func:`make_scratch`.
    """
    pos, vel, omg, ab, alb, ax, Vs, My, fy = scratch
    if ncol == 4:
        mass_matrix_and_forces_trig(q, qd, u, ud, udd, P, M, f, My, fy, kinematics_trig(q, u, P))
    else:
        upper_kinematics(q, qd, u, ud, udd, P, pos, vel, omg, ab, alb, ax)
        upper_generalized(P, ncol, pos, omg, ab, alb, ax, Vs, My, fy)
        _to_free_coordinates(q, qd, udd, P, My, fy, M, f)


@njit(cache=True, inline="always")
def mass_matrix_and_forces_trig(q, qd, u, ud, udd, P, M, f, My, fy, trig):
    """:func:`mass_matrix_and_forces` (four free columns) given the cosines and sines of
    :func:`kinematics_trig`: the same operations in the same order (the integrators, which take the
    cosines and sines of the operating values once per table row). ``My`` (>= 4 x 4) and ``fy``
    (>= 4) are the only scratch it needs: the kinematics stay values."""
    kin = upper_kinematics_values(q, qd, u, ud, udd, P, trig)
    upper_generalized4(P, kin[0], kin[2], kin[3], kin[4], kin[5], My, fy)
    _to_free_coordinates(q, qd, udd, P, My, fy, M, f)


@njit(cache=True, inline="always")
def _to_free_coordinates(q, qd, udd, P, My, fy, M, f):
    """M and f of the five free coordinates from the upper assembly's My, fy (the end of
    :func:`mass_matrix_and_forces`)."""
    # map y = (w_B, alpha_B, beta_B, xi4) to q = (d0..d3, xi4): y[0:3] = G d, so
    # M_dd = MC + G^T My[0:3, 0:3] G, M_d4 = G^T My[0:3, 3], f_d = GC - TC eta'' + G^T fy[0:3].
    # Written with local values (tuples), not scratch arrays: stores into arrays that may share
    # memory with P and My made the compiler reload them (benchmarks/profile_period.py)
    G0 = (P[P_G3], P[P_G3 + 1], P[P_G3 + 2], P[P_G3 + 3])
    G1 = (P[P_G3 + 4], P[P_G3 + 5], P[P_G3 + 6], P[P_G3 + 7])
    G2 = (P[P_G3 + 8], P[P_G3 + 9], P[P_G3 + 10], P[P_G3 + 11])
    T0 = _g_row(My[0, 0], My[0, 1], My[0, 2], G0, G1, G2)  # (My[0:3, 0:3] G)[a]
    T1 = _g_row(My[1, 0], My[1, 1], My[1, 2], G0, G1, G2)
    T2 = _g_row(My[2, 0], My[2, 1], My[2, 2], G0, G1, G2)
    my03, my13, my23 = My[0, 3], My[1, 3], My[2, 3]
    fy0, fy1, fy2 = fy[0], fy[1], fy[2]
    u4dd, u5dd = udd[4], udd[5]
    # supports (Ep1, Phi1) and frame twist (Ep2)
    bil = P[P_BILAT] > 0.5
    beta = P[P_TAU]
    tw = P[P_KT] * twist_angle(q, P) / (2.0 * P[P_BS])  # k_t tau dtau/dd_i = +-tw
    for i in range(4):
        g0, g1, g2 = G0[i], G1[i], G2[i]
        for k in range(i, 4):
            v = P[P_MC + 4 * i + k] + g0 * T0[k] + g1 * T1[k] + g2 * T2[k]
            M[i, k] = v
            M[k, i] = v
        v = g0 * my03 + g1 * my13 + g2 * my23
        M[i, 4] = v
        M[4, i] = v
        fi = (P[P_GC + i] - P[P_TC + 2 * i] * u4dd - P[P_TC + 2 * i + 1] * u5dd
              + g0 * fy0 + g1 * fy1 + g2 * fy2)
        Fi = _support_force(P, i, q[i], qd[i], bil, beta)
        f[i] = fi + (-Fi + tw if i == 0 or i == 2 else -Fi - tw)
    M[4, 4] = My[3, 3]
    f[4] = fy[3] - P[P_CL] * q[4] - P[P_BL] * qd[4]


@njit(cache=True)
def mass_matrix_and_forces_call(q, qd, u, ud, udd, P, M, f, scratch):
    """:func:`mass_matrix_and_forces` (four free columns) as a compiled function of its own, for
    every caller off the integrator's hot path (statics, damping, the Python model): the equations
    of motion are compiled once for all of them instead of inlined into each, which cost numba's
    cold compile ~30 s per caller and signature. The same operations in the same order: the same
    result to the last bit."""
    mass_matrix_and_forces(q, qd, u, ud, udd, P, M, f, scratch)


@njit(cache=True, inline="always")
def _g_row(a0, a1, a2, G0, G1, G2):
    """(a0, a1, a2) @ G for the 3x4 G given by its rows."""
    return (a0 * G0[0] + a1 * G1[0] + a2 * G2[0], a0 * G0[1] + a1 * G1[1] + a2 * G2[1],
            a0 * G0[2] + a1 * G1[2] + a2 * G2[2], a0 * G0[3] + a1 * G1[3] + a2 * G2[3])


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
def accelerations(q, qd, u, ud, udd, P, scratch, M, f, qdd):
    """q'' from the equations of motion. Returns False if the mass matrix is not SPD."""
    mass_matrix_and_forces(q, qd, u, ud, udd, P, M, f, scratch)
    return solve_spd5(M, f, qdd)


@njit(cache=True, inline="always")
def accelerations_trig(q, qd, u, ud, udd, P, My, fy, M, f, qdd, trig):
    """:func:`accelerations` given the cosines and sines of :func:`kinematics_trig` (the
    integrators' hot path; the same operations in the same order)."""
    mass_matrix_and_forces_trig(q, qd, u, ud, udd, P, M, f, My, fy, trig)
    return solve_spd5(M, f, qdd)


@njit(cache=True)
def accelerations_call(q, qd, u, ud, udd, P, scratch, M, f, qdd):
    """:func:`accelerations` for callers from Python (the reference solver's right-hand side),
    through :func:`mass_matrix_and_forces_call` (nothing inlined twice; the same result)."""
    mass_matrix_and_forces_call(q, qd, u, ud, udd, P, M, f, scratch)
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
    pos, vel, omg, ab, alb, ax, Vs, My, fy = make_scratch()
    udd = np.zeros(6)
    upper_kinematics(q, qd, u, ud, udd, P, pos, vel, omg, ab, alb, ax)
    out = np.zeros(16)
    ek1, ek2, ep2g, ep3 = _chassis_energies(q, qd, ud, P)
    out[0] = ek1
    out[1] = ek2
    g = P[P_G]
    ekb = np.zeros(N_BODY)
    for b in range(N_BODY):
        m = _body_mass(b, P)
        Iw = _inertia_times(b, P, ax[8, 0], ax[8, 1], ax[8, 2], omg[b, 0], omg[b, 1], omg[b, 2])
        ekb[b] = 0.5 * m * (vel[b, 0] ** 2 + vel[b, 1] ** 2 + vel[b, 2] ** 2) + 0.5 * (
            Iw[0] * omg[b, 0] + Iw[1] * omg[b, 1] + Iw[2] * omg[b, 2]
        )
    out[2] = ekb[0]
    out[3] = ekb[1]
    out[4] = ekb[2] + ekb[3]
    out[5] = ekb[4]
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
    out[10] = P[P_MU] * g * pos[0, 2]
    out[11] = P[P_MCW] * g * pos[1, 2]
    out[12] = (P[P_MB0] * pos[2, 2] + P[P_MB1] * pos[3, 2]) * g
    out[13] = P[P_MQ] * g * pos[4, 2]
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

    From Kane's equations for the prescribed coordinates: Q_u = sum_k M_uk y_k'' - f_u, plus the
    chassis' share for travel. Their power sum Q_u u' closes the energy balance with the drives.
    """
    pos, vel, omg, ab, alb, ax, Vs, My, fy = make_scratch()
    upper_kinematics(q, qd, u, ud, udd, P, pos, vel, omg, ab, alb, ax)
    upper_generalized(P, N_Y, pos, omg, ab, alb, ax, Vs, My, fy)
    ydd = np.zeros(4)
    for i in range(4):
        for a in range(3):
            ydd[a] += P[P_G3 + 4 * a + i] * qdd[i]
    ydd[3] = qdd[4]
    Q = np.zeros(6)
    for j in range(6):
        acc = -fy[4 + j]
        for k in range(4):
            acc += My[4 + j, k] * ydd[k]
        Q[j] = acc
    # chassis bodies under travel: their x/y momentum is carried by the travel drive
    for a in range(2):
        acc = P[P_MCH] * udd[4 + a]
        for i in range(4):
            acc += P[P_TC + 2 * i + a] * qdd[i]
        Q[4 + a] += acc
    return Q
