"""The flat parameter vector P of the compiled kernels: built from the crane data, with damping.

:func:`build_parameter_vector` lays out a :class:`CraneParams` (layout ``P_*`` in
:mod:`crane_env.physics.equations`); :func:`set_damping` derives the two damping coefficients
from the damping ratios (it needs the model's own mass matrix, so it is compiled and runs on the
vector); :func:`vary_parameters` is the environments' reset: the same vector with load, bearing
rigidity and ground stiffness replaced and the damping derived again, without a Python model build.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import equations as eq
from .params import CraneParams

#: Support numbering signs (xi_i, eta_i) on the support rectangle: S0 rear left, S1 front left,
#: S2 front right, S3 rear right (rear = +x, the truck's right = +y: x rear, y right, z up is the
#: right-handed frame of :mod:`crane_env.physics.params`).
_SIGNS = ((1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0), (1.0, 1.0))

#: Reference pose for the damping coefficients (the paper's slewing case).
REFERENCE_U = np.array([0.0, math.radians(45.0), 12.342, 3.0, 0.0, 0.0])


@dataclass(frozen=True)
class SupportGeometry:
    """Rectangle of the four support points and their stiffness."""

    x_front: float
    x_rear: float
    half_width: float
    stiffness: np.ndarray  # series stiffness of ground + outrigger/tyre [N/m], per support
    ground_fraction: np.ndarray  # c_sup / (c_T + c_sup): share of the compression in the ground

    @property
    def points(self) -> np.ndarray:
        """(4, 2) x, y of S0..S3 [m]."""
        xc = 0.5 * (self.x_front + self.x_rear)
        hx = 0.5 * (self.x_rear - self.x_front)
        return np.array([[xc + sx * hx, sy * self.half_width] for sx, sy in _SIGNS])

    def shape(self, x: float, y: float):
        """Bilinear shape functions N_i and their x, y derivatives at (x, y)."""
        xc = 0.5 * (self.x_front + self.x_rear)
        hx = 0.5 * (self.x_rear - self.x_front)
        b = self.half_width
        s, t = (x - xc) / hx, y / b
        N = np.array([(1 + s * si) * (1 + t * ti) / 4 for si, ti in _SIGNS])
        Nx = np.array([si * (1 + t * ti) / (4 * hx) for si, ti in _SIGNS])
        Ny = np.array([ti * (1 + s * si) / (4 * b) for si, ti in _SIGNS])
        return N, Nx, Ny


def support_geometry(params: CraneParams, supports: str) -> SupportGeometry:
    if supports == "outriggers":
        c_sup = np.full(4, params.outrigger_stiffness)
        xf = params.outrigger_center_x - params.outrigger_half_span_x
        xr = params.outrigger_center_x + params.outrigger_half_span_x
        b = params.outrigger_half_span_y
    elif supports == "tyres":
        nf, nr = params.tyres_front_per_side, params.tyres_rear_per_side
        c_sup = params.tyre_stiffness * np.array([nr, nf, nf, nr], dtype=float)  # S0..S3: RL, FL, FR, RR
        xf, xr, b = params.front_axle_x, params.rear_axle_x, params.tyre_half_track
    else:
        raise ValueError(f"supports = {supports!r}; allowed: 'outriggers', 'tyres'")
    cT = params.ground_stiffness
    k = cT * c_sup / (cT + c_sup)
    return SupportGeometry(xf, xr, b, k, c_sup / (cT + c_sup))


def chassis_mass_points(params: CraneParams) -> list[tuple[float, float, float, float, int]]:
    """Point masses (m, x, y, z, group) that integrate the chassis beams exactly.

    The beams are rigid with distributed mass; the deflection surface is bilinear, so along each
    beam the velocity is linear and a 2-point Gauss rule integrates |v|^2 exactly (group 0 = Ek1).
    The driver's cab is a point mass (group 1 = Ek2).
    """
    g = 1.0 / math.sqrt(3.0)
    pts = []
    xr = params.outrigger_center_x + params.outrigger_half_span_x
    xf = params.outrigger_center_x - params.outrigger_half_span_x
    b = params.outrigger_half_span_y
    for x, m in ((xr, params.beam_rear_mass), (xf, params.beam_front_mass)):
        for s in (-g, g):
            pts.append((0.5 * m, x, s * b, 0.0, 0))
    x0, x1 = params.beam_long_front_x, params.beam_long_rear_x
    for s in (-g, g):
        pts.append((0.5 * params.beam_long_mass, 0.5 * (x0 + x1) + 0.5 * s * (x1 - x0), 0.0, 0.0, 0))
    if params.driver_cab_mass > 0:
        pts.append((params.driver_cab_mass, params.driver_cab_x, 0.0, params.driver_cab_z, 1))
    return pts


def build_parameter_vector(params: CraneParams, supports: str = "outriggers",
                           contact: str = "unilateral") -> np.ndarray:
    """The flat float64 vector the compiled kernels read (layout in :mod:`equations`).

    Damping coefficients are left at zero here; :func:`set_damping` sets them from the damping
    ratios (they need the model's own mass matrix; :class:`CraneModel` calls it).
    """
    if contact not in ("unilateral", "bilateral"):
        raise ValueError(f"contact = {contact!r}; allowed: 'unilateral', 'bilateral'")
    geo = support_geometry(params, supports)
    P = np.zeros(eq.P_SIZE)
    P[eq.P_G] = params.gravity
    P[eq.P_XB] = params.bearing_x
    P[eq.P_HB] = params.bearing_height
    P[eq.P_CL] = params.bearing_rigidity
    P[eq.P_MU] = params.upper_mass
    P[eq.P_UX] = params.upper_cg_x
    P[eq.P_UZ] = params.upper_cg_z
    P[eq.P_UI] = params.upper_mass * params.upper_gyration_radius**2
    P[eq.P_MCW] = params.counterweight_mass
    P[eq.P_CWX] = params.counterweight_x
    P[eq.P_CWZ] = params.counterweight_z
    P[eq.P_CWI] = params.counterweight_mass * params.counterweight_gyration_radius**2
    P[eq.P_AX] = params.boom_pivot_x
    P[eq.P_AZ] = params.boom_pivot_z
    P[eq.P_MB0] = params.boom_base_mass
    P[eq.P_LB0] = params.boom_base_length
    P[eq.P_MB1] = params.boom_tele_mass
    P[eq.P_LB1] = params.boom_tele_length
    P[eq.P_MQ] = params.load_mass
    P[eq.P_KT] = params.chassis_torsional_stiffness
    P[eq.P_BILAT] = 1.0 if contact == "bilateral" else 0.0
    P[eq.P_BS] = geo.half_width
    P[eq.P_K : eq.P_K + 4] = geo.stiffness
    P[eq.P_FRAC : eq.P_FRAC + 4] = geo.ground_fraction
    N, Nx, Ny = geo.shape(params.bearing_x, 0.0)
    G = np.vstack([-N, -Ny, Nx])  # (w_B, alpha_B, beta_B) = G d
    P[eq.P_G3 : eq.P_G3 + 12] = G.ravel()
    pts = chassis_mass_points(params)
    if len(pts) > eq.MAX_CP:
        raise ValueError("too many chassis mass points")
    MC = np.zeros((4, 4))
    GC = np.zeros(4)
    TC = np.zeros((4, 2))
    mch = 0.0
    for p, (m, x, y, z, grp) in enumerate(pts):
        N, Nx, Ny = geo.shape(x, y)
        J = np.vstack([z * Nx, z * Ny, -N])  # displacement of the point = J d
        MC += m * J.T @ J
        GC += m * params.gravity * N
        TC[:, 0] += m * J[0]
        TC[:, 1] += m * J[1]
        mch += m
        base = eq.P_CP + eq.CP_STRIDE * p
        P[base] = m
        P[base + 1] = grp
        P[base + 2] = z
        P[base + 3 : base + 15] = J.ravel()
    P[eq.P_MC : eq.P_MC + 16] = MC.ravel()
    P[eq.P_GC : eq.P_GC + 4] = GC
    P[eq.P_TC : eq.P_TC + 8] = TC.ravel()
    P[eq.P_MCH] = mch
    P[eq.P_NCP] = len(pts)
    return P


@njit(cache=True)
def set_damping(P, total_mass, zeta_s, zeta_L, ref_u):
    """Set the damping coefficients of P from the damping ratios.

    Support damping beta = 2 zeta_s / omega_bounce [s] (c = beta k: stiffness proportional and
    equal in ground and outrigger, so that the series pair condenses exactly), with omega_bounce =
    sqrt(sum k_i / total_mass) [rad/s]; bearing damping (Phi2) b_L = 2 zeta_L sqrt(c_L J)
    [N m s/rad] with J the tilt inertia M[4, 4] at the reference pose ``ref_u``.
    """
    # pairwise: exactly 4 k for four equal supports
    k_sum = (P[eq.P_K] + P[eq.P_K + 1]) + (P[eq.P_K + 2] + P[eq.P_K + 3])
    omega_b = math.sqrt(k_sum / total_mass)
    P[eq.P_TAU] = 2.0 * zeta_s / omega_b
    M = np.zeros((5, 5))
    f = np.zeros(5)
    z5 = np.zeros(5)
    z6 = np.zeros(6)
    eq.mass_matrix_and_forces_call(z5, z5, ref_u, z6, z6, P, M, f)
    P[eq.P_BL] = 2.0 * zeta_L * math.sqrt(P[eq.P_CL] * M[4, 4])


@njit(cache=True)
def vary_parameters(P_base, P, load_mass, c_L, c_T, c_sup, zeta_s, zeta_L, mass_without_load, ref_u):
    """P_base (outrigger supports, all four alike: stiffness ``c_sup`` [N/m]) with the load mass
    [kg], bearing rigidity c_L [N m/rad] and ground stiffness c_T [N/m] replaced, written to P, and
    the damping derived again (:func:`set_damping`): the same vector as ``CraneModel`` builds for
    these data (``tests/test_envs.py`` checks it)."""
    for i in range(P_base.shape[0]):
        P[i] = P_base[i]
    P[eq.P_MQ] = load_mass
    P[eq.P_CL] = c_L
    k = c_T * c_sup / (c_T + c_sup)
    frac = c_sup / (c_T + c_sup)
    for i in range(4):
        P[eq.P_K + i] = k
        P[eq.P_FRAC + i] = frac
    set_damping(P, mass_without_load + load_mass, zeta_s, zeta_L, ref_u)
