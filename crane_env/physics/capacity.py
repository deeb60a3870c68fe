"""The crane's 360 deg capacity table: the load at which a support first lifts off, statically.

For a boom pose (theta2, eta1) the static support forces of the model are, to a fraction of a
newton, first harmonics of the slew angle, ``F_i(theta1) = a_i + b_i cos theta1 + c_i sin theta1``
(the upper assembly's load on the chassis only rotates with theta1), and nearly affine in the load
mass. So three static solutions (theta1 = 0, 120, 240 deg) give the weakest slew angle of every
support in closed form, and a secant iteration on the load finds the lift-off load. The solves use
the bilateral contact law so that they exist on both sides of the lift-off point (where the
unilateral and bilateral models coincide). The rope length does not enter the statics.

This is what a load-moment indicator's "360 deg rating" is for the model's crane; the environments
use it to draw loads at a chosen utilisation (robust to changes of the crane data) and show the
utilisation in the observation (:func:`capacity_lookup` in their compiled step). The table is
computed for the nominal crane (the ``CraneParams`` given, with their own bearing rigidity and
ground stiffness), about 0.1 s, and cached per crane.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit

from . import equations as eq
from .grid import bilinear
from .integrators import MAX_TILT
from .layout import Layout
from .model import parameter_vector
from .params import CraneParams
from .statics import static_state

N_THETA2 = 17
N_ETA1 = 7
#: lift-off loads are searched in [0, LOAD_SEARCH_MAX] kg
LOAD_SEARCH_MAX = 1.0e5


#: Layout of the flat capacity table: a header, then the lift-off loads [kg] row-major by theta2
CAP_LAYOUT = Layout("capacity header")
CAP_N_THETA2 = CAP_LAYOUT.field()  # number of boom angles
CAP_N_ETA1 = CAP_LAYOUT.field()  # number of boom lengths
CAP_THETA2_LO = CAP_LAYOUT.field()  # boom angle range [rad]
CAP_THETA2_HI = CAP_LAYOUT.field()
CAP_ETA1_LO = CAP_LAYOUT.field()  # boom length range [m]
CAP_ETA1_HI = CAP_LAYOUT.field()
#: offset of the values
CAP_HEADER = CAP_LAYOUT.seal(globals(), "CAP_")


@njit(cache=True)
def capacity_lookup(cap, th2, e1):
    """Lift-off load [kg] at boom angle th2 [rad] and boom length e1 [m]: bilinear in the table
    (clamped to its ranges)."""
    return bilinear(cap, CAP_HEADER, int(cap[CAP_N_THETA2]), int(cap[CAP_N_ETA1]), cap[CAP_THETA2_LO],
                    cap[CAP_THETA2_HI], cap[CAP_ETA1_LO], cap[CAP_ETA1_HI], th2, e1)


@njit(cache=True)
def force_harmonics(P, th2, e1, rope, load, out):
    """Static support forces [N] as first harmonics of the slew angle at one boom pose and load:
    ``F_i(theta1) = out[0, i] + out[1, i] cos theta1 + out[2, i] sin theta1`` (exact for the
    bilateral model, whose forces are affine in cos and sin of the slew angle: fitted at three slew
    angles 120 deg apart).

    ``P`` must be a bilateral parameter vector; its load entry is overwritten. Returns False when a
    static solution is not found.
    """
    P[eq.P_MQ] = load
    q = np.zeros(5)
    u = np.zeros(6)
    u[1] = th2
    u[2] = e1
    u[3] = rope
    F = np.zeros(4)
    zero = np.zeros(5)
    for k in range(3):
        for i in range(4):
            out[k, i] = 0.0
    for k in range(3):
        th1 = 2.0 * math.pi * k / 3.0
        u[0] = th1
        # the model's range (no rest-state limit): the fit extrapolates to the other slew angles
        if not static_state(P, u, q, False, 1e-12, 40, np.inf, MAX_TILT):
            return False
        eq.support_forces(q, zero, P, F)
        for i in range(4):
            out[0, i] += F[i] / 3.0
            out[1, i] += 2.0 / 3.0 * F[i] * math.cos(th1)
            out[2, i] += 2.0 / 3.0 * F[i] * math.sin(th1)
    return True


@njit(cache=True)
def force_harmonics_at(P, th2, e1, rope, load, angles, out, max_deflection=np.inf, max_tilt=MAX_TILT):
    """:func:`force_harmonics` fitted at the three slew angles ``angles`` [rad] (distinct modulo a
    turn), for the support forces F0..F3 [N] and the static state d0..d3 [m], xi4 [rad]: ``out``
    (3, 9) holds ``value(theta1) = out[0] + out[1] cos theta1 + out[2] sin theta1`` for (F0..F3,
    d0..d3, xi4). The static solutions at the three angles are held to ``|d_i| <= max_deflection``
    [m] and ``|xi4| <= max_tilt`` [rad] (default: no deflection limit, the model's tilt range).
    Exact for a contact law whose statics are affine in cos and sin of the slew angle; for the crane
    on three supports (:func:`crane_env.physics.rating.three_support_vectors`) the rating fits where
    the missing support would be most unloaded, where that support is lifted. ``P`` (bilateral) has
    its load entry overwritten. Returns False when a static solution is not found."""
    P[eq.P_MQ] = load
    q = np.zeros(5)
    u = np.zeros(6)
    u[1] = th2
    u[2] = e1
    u[3] = rope
    F = np.zeros((3, 9))
    A = np.zeros((3, 3))
    zero = np.zeros(5)
    Fk = np.zeros(4)
    for k in range(3):
        u[0] = angles[k]
        if not static_state(P, u, q, False, 1e-12, 40, max_deflection, max_tilt):
            return False
        eq.support_forces(q, zero, P, Fk)
        for i in range(4):
            F[k, i] = Fk[i]
        for i in range(5):
            F[k, 4 + i] = q[i]
        A[k, 0] = 1.0
        A[k, 1] = math.cos(angles[k])
        A[k, 2] = math.sin(angles[k])
    out[:, :] = np.linalg.solve(A, F)
    return True


@njit(cache=True)
def min_force_360(P, th2, e1, rope, load):
    """Smallest static support force over all slew angles [N] at one boom pose and load.

    ``P`` must be a bilateral parameter vector; its load entry is overwritten. Returns nan when a
    static solution is not found.
    """
    H = np.empty((3, 4))
    if not force_harmonics(P, th2, e1, rope, load, H):
        return np.nan
    worst = np.inf
    for i in range(4):
        worst = min(worst, H[0, i] - math.sqrt(H[1, i] * H[1, i] + H[2, i] * H[2, i]))
    return worst


@njit(cache=True)
def lift_off_load(P, th2, e1, rope):
    """Largest load mass [kg] with every support in contact at every slew angle (0 if none).

    The smallest support force g(m) is concave in the load (a minimum of affine-minus-norm terms):
    with a steep boom and no load the counterweight lifts the supports on the boom side, so g rises
    with the load first and falls later. Step the load up until g falls, then a secant iteration
    from the falling side finds the upper root.
    """
    m0 = 0.0
    g0 = min_force_360(P, th2, e1, rope, m0)
    m1 = 1000.0
    g1 = min_force_360(P, th2, e1, rope, m1)
    while math.isfinite(g0) and math.isfinite(g1) and g1 > g0 and m1 < LOAD_SEARCH_MAX:
        m0, g0 = m1, g1
        m1 = 2.0 * m1
        g1 = min_force_360(P, th2, e1, rope, m1)
    if not (math.isfinite(g0) and math.isfinite(g1)) or max(g0, g1) <= 0.0:
        return 0.0
    for _ in range(12):
        if not math.isfinite(g1) or g1 == g0:
            break
        m2 = m1 - g1 * (m1 - m0) / (g1 - g0)
        if m2 <= 0.0:
            m2 = 0.5 * min(m0, m1)
        if m2 >= LOAD_SEARCH_MAX:
            return LOAD_SEARCH_MAX
        m0, g0 = m1, g1
        m1 = m2
        g1 = min_force_360(P, th2, e1, rope, m1)
        if abs(m1 - m0) < 0.1:
            break
    return max(m1, 0.0)


@njit(cache=True)
def fill_table(P, cap):
    n1 = int(cap[CAP_N_THETA2])
    n2 = int(cap[CAP_N_ETA1])
    rope = 1.0
    for i in range(n1):
        th2 = cap[CAP_THETA2_LO] + (cap[CAP_THETA2_HI] - cap[CAP_THETA2_LO]) * i / (n1 - 1)
        for j in range(n2):
            e1 = cap[CAP_ETA1_LO] + (cap[CAP_ETA1_HI] - cap[CAP_ETA1_LO]) * j / (n2 - 1)
            cap[CAP_HEADER + i * n2 + j] = lift_off_load(P, th2, e1, rope)


@njit(cache=True)
def _lookup_many(cap, th2, e1, out):
    for i in range(th2.shape[0]):
        out[i] = capacity_lookup(cap, th2[i], e1[i])


class CapacityTable:
    """Lift-off load [kg] over boom angle x boom length for one crane (see the module docstring)."""

    def __init__(self, params: CraneParams, n_theta2: int = N_THETA2, n_eta1: int = N_ETA1):
        self.params = params
        P = parameter_vector(params, contact="bilateral")
        cap = np.zeros(CAP_HEADER + n_theta2 * n_eta1)
        cap[CAP_N_THETA2], cap[CAP_N_ETA1] = n_theta2, n_eta1
        cap[CAP_THETA2_LO], cap[CAP_THETA2_HI] = params.boom_angle_min, params.boom_angle_max
        cap[CAP_ETA1_LO], cap[CAP_ETA1_HI] = params.boom_base_length, params.boom_length_max
        fill_table(P, cap)
        cap.flags.writeable = False
        self.array = cap

    def __setstate__(self, state):
        # pickle and copy.deepcopy drop the read-only flag: restored, a copied environment hands
        # the kernels the same argument types, so it runs their cached machine code instead of
        # compiling every kernel from the table lookup up again (about a minute)
        self.__dict__.update(state)
        self.array.flags.writeable = False

    @property
    def theta2(self) -> np.ndarray:
        return np.linspace(self.array[CAP_THETA2_LO], self.array[CAP_THETA2_HI], int(self.array[CAP_N_THETA2]))

    @property
    def eta1(self) -> np.ndarray:
        return np.linspace(self.array[CAP_ETA1_LO], self.array[CAP_ETA1_HI], int(self.array[CAP_N_ETA1]))

    @property
    def values(self) -> np.ndarray:
        """(n_theta2, n_eta1) lift-off loads [kg]."""
        return self.array[CAP_HEADER:].reshape(int(self.array[CAP_N_THETA2]), int(self.array[CAP_N_ETA1]))

    def __call__(self, theta2, eta1):
        """Lift-off load [kg] (bilinear interpolation), scalar or array."""
        if (type(theta2) is np.ndarray and type(eta1) is np.ndarray and theta2.ndim == 1
                and theta2.shape == eta1.shape and theta2.dtype == eta1.dtype == np.float64):
            # the resets' case (columns of the drawn poses), without the broadcasting's overhead
            out = np.empty(theta2.size)
            _lookup_many(self.array, np.ascontiguousarray(theta2), np.ascontiguousarray(eta1), out)
            return out
        shape = np.broadcast(theta2, eta1).shape
        th = np.ascontiguousarray(np.broadcast_to(np.asarray(theta2, float), shape).ravel())
        e = np.ascontiguousarray(np.broadcast_to(np.asarray(eta1, float), shape).ravel())
        out = np.empty(th.size)
        _lookup_many(self.array, th, e, out)
        return out.reshape(shape) if shape else float(out[0])


@lru_cache(maxsize=16)
def capacity_table(params: CraneParams) -> CapacityTable:
    """The (cached) capacity table of a crane."""
    return CapacityTable(params)
