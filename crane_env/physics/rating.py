"""Rated capacity of the crane on outriggers, from the model: first-lift and tipping loads per
slew sector, and the rated load by the outrigger rule of ASME B30.5 / SAE J765.

Definitions (loads in kg, angles in rad, lengths in m; the frame of ``docs/model.md``: x to the rear,
y to the truck's right, theta1 = 0 with the boom over the rear, positive towards the right):

* **First-lift load** at a pose (theta1, theta2, eta1): the largest hook load with which every support
  still carries a positive static force; a heavier load lifts a support (the paper's "conditionally
  stable"). It depends on the stiffnesses (bearing c_L, ground c_T, frame twist).
* **Tipping load**: the hook load at which the centre of pressure of the support forces,
  ``(sum F_i x_i, sum F_i y_i) / sum F_i``, reaches an edge of the outrigger rectangle: two supports
  carry nothing and the crane turns about the edge (the paper's "unstable"). By the moment balance
  about the edge this is rigid-body statics (stiffnesses enter only through the small tilt of the
  upper assembly).
* **Sectors** (:data:`SECTORS`), bounded by the lines from the slewing axis through the outrigger pads
  (the usual truck-crane load chart): *over the rear* ``|theta1| <= alpha_rear``, *over the side*
  ``alpha_rear < |theta1| < alpha_front``, *over the front* ``|theta1| >= alpha_front``
  (theta1 wrapped to [-pi, pi]; left and right sides are one sector), and *360 deg* (all).
  A sector's load is the smallest over its slew angles.
* **Rated load** of a sector: ``RATING_FACTOR`` (85 %) of its tipping load, the outrigger rule of
  ASME B30.5 / SAE J765 ("rated loads shall not exceed 85 % of the tipping load"). The model has no
  structural limits, so no structural cap is applied.

Every static solution uses the bilateral contact law so that it exists beyond lift-off. For a boom
pose the static support forces are first harmonics of the slew angle (the upper assembly's load on the
chassis only rotates with theta1, :mod:`crane_env.physics.capacity`), so three solves give every slew
angle; the loads are found by secant iterations on the load (the forces are nearly affine in it).

:class:`RatedChart` tabulates the rated loads over boom angle x boom length; its flat ``array`` is
read in the environments' compiled step by :func:`rated_lookup` (the load-moment indicator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .kinematics import radius as _radius
from .lmi import (
    RC_ALPHA_FRONT,
    RC_ALPHA_REAR,
    RC_ETA1_HI,
    RC_ETA1_LO,
    RC_HEADER,
    RC_N_ETA1,
    RC_N_THETA2,
    RC_THETA2_HI,
    RC_THETA2_LO,
    force_harmonics,
    rated_many,
)
from .model import CraneModel
from .params import CraneParams

#: sector names, in the order of the chart's tables
SECTORS = ("rear", "side", "front", "360")
#: ASME B30.5 / SAE J765: rated load <= 85 % of the tipping load (on outriggers)
RATING_FACTOR = 0.85
#: slew angles sampled per full turn when a sector's minimum is searched (0.5 deg)
N_SLEW = 721
#: chart grid (as the capacity table's)
N_THETA2 = 17
N_ETA1 = 7
#: loads are searched in [0, LOAD_SEARCH_MAX] kg
LOAD_SEARCH_MAX = 1.0e5
#: loads are found to this tolerance [kg]
LOAD_TOLERANCE = 0.5


class RatingError(ValueError):
    """No static solution of the model at a pose that the chart needs."""


def support_coordinates(params: CraneParams) -> np.ndarray:
    """(4, 2) x, y [m] of the supports S0 rear left, S1 front left, S2 front right, S3 rear right."""
    cx, hx, hy = params.outrigger_center_x, params.outrigger_half_span_x, params.outrigger_half_span_y
    return np.array([[cx + hx, -hy], [cx - hx, -hy], [cx - hx, hy], [cx + hx, hy]])


def sector_bounds(params: CraneParams) -> tuple[float, float]:
    """(alpha_rear, alpha_front) [rad]: slew angles of the lines from the slewing axis through the rear
    and the front outrigger pads (the sector boundaries)."""
    s = support_coordinates(params)
    xb = params.bearing_x
    return (math.atan2(s[3, 1], s[3, 0] - xb), math.atan2(s[2, 1], s[2, 0] - xb))


def sector_of(theta1, params: CraneParams) -> np.ndarray:
    """Index into ``SECTORS`` (0 rear, 1 side, 2 front) of slew angles theta1 [rad] (any turn)."""
    a_r, a_f = sector_bounds(params)
    t = np.abs(np.angle(np.exp(1j * np.asarray(theta1, float))))
    return np.where(t <= a_r, 0, np.where(t < a_f, 1, 2))


def centre_of_pressure(forces, params: CraneParams) -> np.ndarray:
    """(..., 2) centre of pressure x, y [m] of support forces ``forces`` (..., 4) [N]."""
    F = np.asarray(forces, float)
    s = support_coordinates(params)
    return np.stack([F @ s[:, 0], F @ s[:, 1]], axis=-1) / F.sum(axis=-1, keepdims=True)


def tipping_margin(forces, params: CraneParams) -> np.ndarray:
    """Distance [m] of the centre of pressure inside the outrigger rectangle (negative: outside)."""
    c = centre_of_pressure(forces, params)
    return np.minimum(params.outrigger_half_span_x - np.abs(c[..., 0] - params.outrigger_center_x),
                      params.outrigger_half_span_y - np.abs(c[..., 1]))


@dataclass(frozen=True)
class PoseRating:
    """Loads [kg] of one boom pose: per sector (``SECTORS`` order) and per slew angle."""

    theta2: float
    eta1: float
    first_lift: np.ndarray  # (4,) per sector
    tipping: np.ndarray  # (4,) per sector

    @property
    def rated(self) -> np.ndarray:
        return RATING_FACTOR * self.tipping


class _Pose:
    """Static forces of one boom pose as a function of the load, at the slew angles ``slews`` (cached
    per load: the searches of every sector share them)."""

    def __init__(self, P, params, th2, e1, slews):
        self.P, self.params, self.th2, self.e1 = P, params, th2, e1
        t = np.asarray(slews, float)[:, None]
        self._cos, self._sin = np.cos(t), np.sin(t)
        self._cache = {}

    def forces(self, load: float) -> tuple[np.ndarray, np.ndarray]:
        """(n, 4) support forces [N] and (n,) tipping margins [m] at the slew angles."""
        load = float(load)
        if load not in self._cache:
            h = np.zeros((3, 4))
            if not force_harmonics(self.P, self.th2, self.e1, load, h):
                raise RatingError(f"no static equilibrium at theta2 = {self.th2:.4g} rad, eta1 = {self.e1:.4g} m, "
                                  f"load {load:.4g} kg: the crane data are outside the model's range")
            F = h[0] + h[1] * self._cos + h[2] * self._sin
            self._cache[load] = (F, tipping_margin(F, self.params))
        return self._cache[load]


def _largest_load(g, hi=LOAD_SEARCH_MAX) -> float:
    """Largest load m in [0, hi] with g(m) >= 0 for the measure g (positive = safe), which is concave
    or decreasing in the load: step up while g rises, then secant from the falling side (as
    :func:`crane_env.physics.capacity.lift_off_load`). 0 when g < 0 already without a load."""
    m0, g0 = 0.0, g(0.0)
    m1, g1 = 1000.0, g(1000.0)
    while g1 > g0 and m1 < hi:
        m0, g0 = m1, g1
        m1 = min(2.0 * m1, hi)
        g1 = g(m1)
    if max(g0, g1) <= 0.0:
        return 0.0
    if g1 >= 0.0:  # still safe: march up until unsafe
        while g1 >= 0.0 and m1 < hi:
            m0, g0 = m1, g1
            m1 = min(2.0 * m1, hi)
            g1 = g(m1)
        if g1 >= 0.0:
            return hi
    # bracket [m0 safe, m1 unsafe]: secant with bisection safeguard
    for _ in range(60):
        m2 = m1 - g1 * (m1 - m0) / (g1 - g0) if g1 != g0 else 0.5 * (m0 + m1)
        lo, up = min(m0, m1), max(m0, m1)
        if not (lo < m2 < up):
            m2 = 0.5 * (lo + up)
        g2 = g(m2)
        if g2 >= 0.0:
            m0, g0 = m2, g2
        else:
            m1, g1 = m2, g2
        if abs(m1 - m0) < LOAD_TOLERANCE:
            break
    return max(m0, 0.0)


def _sector_masks(params: CraneParams) -> tuple[np.ndarray, list[np.ndarray]]:
    """Slew-angle samples [rad] (a full turn, the sector boundaries included) and a mask per sector
    (``SECTORS`` order; a boundary belongs to both sectors it separates)."""
    a_r, a_f = sector_bounds(params)
    t = np.concatenate([np.linspace(-math.pi, math.pi, N_SLEW), [-a_r, a_r, -a_f, a_f]])
    a = np.abs(t)
    eps = 1e-12
    return t, [a <= a_r + eps, (a >= a_r - eps) & (a <= a_f + eps), a >= a_f - eps, np.ones(t.size, bool)]


def rate_pose(params: CraneParams, theta2: float, eta1: float, P=None) -> PoseRating:
    """First-lift and tipping loads [kg] per sector at boom angle theta2 [rad] and boom length eta1 [m]."""
    if P is None:
        P = CraneModel(params, contact="bilateral").P.copy()
    slews, masks = _sector_masks(params)
    pose = _Pose(P, params, float(theta2), float(eta1), slews)
    first, tip = np.zeros(4), np.zeros(4)
    for k, mask in enumerate(masks):
        first[k] = _largest_load(lambda m, s=mask: float(pose.forces(m)[0][s].min()))
        tip[k] = _largest_load(lambda m, s=mask: float(pose.forces(m)[1][s].min()))
    return PoseRating(float(theta2), float(eta1), first, tip)


def _one_slew(params, theta1, theta2, eta1, which):
    pose = _Pose(CraneModel(params, contact="bilateral").P.copy(), params, float(theta2), float(eta1),
                 [float(theta1)])
    if which == 0:
        return _largest_load(lambda m: float(pose.forces(m)[0].min()))
    return _largest_load(lambda m: float(pose.forces(m)[1].min()))


def tipping_load(params: CraneParams, theta1: float, theta2: float, eta1: float) -> float:
    """Tipping load [kg] at one slew angle theta1 [rad] (the centre of pressure on the rectangle's edge)."""
    return _one_slew(params, theta1, theta2, eta1, 1)


def first_lift_load(params: CraneParams, theta1: float, theta2: float, eta1: float) -> float:
    """First-lift load [kg] at one slew angle theta1 [rad] (the smallest support force reaches zero)."""
    return _one_slew(params, theta1, theta2, eta1, 0)


class RatedChart:
    """First-lift, tipping and rated loads [kg] per sector over boom angle x boom length of one crane.

    ``first_lift``, ``tipping``, ``rated``: (4, n_theta2, n_eta1) arrays in ``SECTORS`` order;
    ``radius``: (n_theta2, n_eta1) load radius [m] of each grid pose; ``array``: the flat, read-only
    table of the rated loads of the rear, side and front sectors for :func:`rated_lookup`.
    """

    def __init__(self, params: CraneParams, n_theta2: int = N_THETA2, n_eta1: int = N_ETA1, progress=None):
        self.params = params
        model = CraneModel(params, contact="bilateral")
        P = model.P.copy()
        self.theta2 = np.linspace(params.boom_angle_min, params.boom_angle_max, n_theta2)
        self.eta1 = np.linspace(params.boom_base_length, params.boom_length_max, n_eta1)
        self.first_lift = np.zeros((4, n_theta2, n_eta1))
        self.tipping = np.zeros((4, n_theta2, n_eta1))
        self.radius = np.zeros((n_theta2, n_eta1))
        for i, th2 in enumerate(self.theta2):
            for j, e1 in enumerate(self.eta1):
                r = rate_pose(params, th2, e1, P)
                self.first_lift[:, i, j] = r.first_lift
                self.tipping[:, i, j] = r.tipping
                self.radius[i, j] = _radius(np.array([0.0, th2, e1, 1.0, 0.0, 0.0]), model.P)
            if progress is not None:
                progress(i + 1, n_theta2)
        self.rated = RATING_FACTOR * self.tipping
        a = np.zeros(RC_HEADER + 3 * n_theta2 * n_eta1)
        a[RC_N_THETA2], a[RC_N_ETA1] = n_theta2, n_eta1
        a[RC_THETA2_LO], a[RC_THETA2_HI] = self.theta2[0], self.theta2[-1]
        a[RC_ETA1_LO], a[RC_ETA1_HI] = self.eta1[0], self.eta1[-1]
        a[RC_ALPHA_REAR], a[RC_ALPHA_FRONT] = sector_bounds(params)
        a[RC_HEADER:] = self.rated[:3].ravel()
        a.flags.writeable = False
        self.array = a

    def __setstate__(self, state):
        # a pickled copy (subprocess vector envs) is read-only again: one compiled kernel signature
        self.__dict__.update(state)
        self.array.flags.writeable = False

    def __call__(self, theta1, theta2, eta1):
        """Rated load [kg] of the sector of theta1 (bilinear in the chart), scalar or array."""
        shape = np.broadcast(theta1, theta2, eta1).shape
        args = [np.ascontiguousarray(np.broadcast_to(np.asarray(v, float), shape).ravel())
                for v in (theta1, theta2, eta1)]
        out = np.empty(args[0].size)
        rated_many(self.array, *args, out)
        return out.reshape(shape) if shape else float(out[0])


@lru_cache(maxsize=16)
def rated_chart(params: CraneParams) -> RatedChart:
    """The (cached) rated chart of a crane."""
    return RatedChart(params)
