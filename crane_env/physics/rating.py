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
  A sector's load is the smallest over its slew angles (so the 360 deg load is the smallest of the
  other three).
* **Rated load** of a sector: ``RATING_FACTOR`` (85 %) of its tipping load, the outrigger rule of
  ASME B30.5 / SAE J765 ("rated loads shall not exceed 85 % of the tipping load"). The model has no
  structural limits of its own; the manufacturer's form of the chart (:func:`rated_load`,
  ``python -m crane_env.chart``'s ``rated_chart.csv``) caps it by the crane's structural rated capacity
  ``CraneParams.rated_capacity`` (16 t for the AD-16). :class:`RatedChart`'s ``rated`` and ``array``
  (what the environments' load-moment indicator reads) are the uncapped 85 % rule; ``capped`` is the
  chart with the cap.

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

from .capacity import force_harmonics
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


def rated_load(tipping, params: CraneParams) -> np.ndarray:
    """Rated load [kg] of poses of tipping load ``tipping`` [kg]: min(85 % of the tipping load, the
    structural rated capacity ``params.rated_capacity``), the manufacturer's chart."""
    return np.minimum(RATING_FACTOR * np.asarray(tipping, float), params.rated_capacity)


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


def _largest_load_steps(hi=LOAD_SEARCH_MAX):
    """The search of :func:`_largest_load` as a generator: it yields the loads [kg] at which it needs
    the measure g, is sent g there, and returns the load found. Written once, so that one search and
    many searches in lockstep (:func:`_search_loads`, batched statics) take the same steps."""
    m0, g0 = 0.0, (yield 0.0)
    m1, g1 = 1000.0, (yield 1000.0)
    while g1 > g0 and m1 < hi:
        m0, g0 = m1, g1
        m1 = min(2.0 * m1, hi)
        g1 = yield m1
    if max(g0, g1) <= 0.0:
        return 0.0
    if g1 >= 0.0:  # still safe: march up until unsafe
        while g1 >= 0.0 and m1 < hi:
            m0, g0 = m1, g1
            m1 = min(2.0 * m1, hi)
            g1 = yield m1
        if g1 >= 0.0:
            return hi
    # bracket [m0 safe, m1 unsafe]: secant with bisection safeguard
    for _ in range(60):
        m2 = m1 - g1 * (m1 - m0) / (g1 - g0) if g1 != g0 else 0.5 * (m0 + m1)
        lo, up = min(m0, m1), max(m0, m1)
        if not (lo < m2 < up):  # also a nan step (g = -inf: no equilibrium)
            m2 = 0.5 * (lo + up)
        g2 = yield m2
        if g2 >= 0.0:
            m0, g0 = m2, g2
        else:
            m1, g1 = m2, g2
        if abs(m1 - m0) < LOAD_TOLERANCE:
            break
    return max(m0, 0.0)


def _largest_load(g, hi=LOAD_SEARCH_MAX) -> float:
    """Largest load m in [0, hi] with g(m) >= 0 for the measure g (positive = safe), which is concave
    or decreasing in the load: step up while g rises, then secant from the falling side (as
    :func:`crane_env.physics.capacity.lift_off_load`). 0 when g < 0 already without a load."""
    steps = _largest_load_steps(hi)
    m = next(steps)
    while True:
        try:
            m = steps.send(float(g(m)))
        except StopIteration as done:
            return done.value


#: static measures of a pose at a load, in the order of :class:`_Statics`' output
MEASURES = ("first_lift", "tipping")
#: (pose, load) pairs of one batched evaluation (memory: about 60 kB each)
_BATCH = 32


class _Statics:
    """Static measures of boom poses at loads, for the slew-angle samples ``slews`` and the sample
    masks ``masks`` (one per sector): the smallest support force [N] and the smallest tipping margin
    [m] over each mask. Evaluated for many (pose, load) pairs at once; the arithmetic is the one of
    a single pose, element by element (the samples sorted so that a mask is a few slices), so
    batching changes no bit of a result."""

    def __init__(self, params: CraneParams, P: np.ndarray, slews, masks, first_lift: bool = True):
        self.params, self.P, self.first_lift = params, P, first_lift
        t = np.asarray(slews, float)[:, None]
        order = np.argsort(t[:, 0], kind="stable")
        self._cos, self._sin = np.cos(t)[order], np.sin(t)[order]
        masks = [np.asarray(m, bool)[order] for m in masks]
        self._runs = [_runs(m) for m in masks]
        # a mask of every sample after masks that cover them all (the 360 deg sector): the minimum of
        # their minima (the same number, without another pass)
        parts = [j for j, m in enumerate(masks) if not m.all()]
        cover = len(parts) > 0 and np.logical_or.reduce([masks[j] for j in parts]).all()
        self._whole = [j for j, m in enumerate(masks) if m.all()] if cover else []
        self._parts = parts if cover else list(range(len(masks)))
        s = support_coordinates(params)
        self._x, self._y = s[:, 0], s[:, 1]

    def evaluate(self, items) -> np.ndarray:
        """(k, 2, n_masks) measures (``MEASURES`` order) of the items (theta2, eta1, load); -inf where
        the model has no static equilibrium within its range (the load is beyond any rating)."""
        p = self.params
        out = np.empty((len(items), 2, len(self._runs)))
        for a in range(0, len(items), _BATCH):
            chunk = items[a:a + _BATCH]
            H = np.zeros((len(chunk), 3, 4))
            ok = np.ones(len(chunk), bool)
            for k, (th2, e1, load) in enumerate(chunk):
                ok[k] = force_harmonics(self.P, th2, e1, 1.0, load, H[k])  # rope length: no static effect
            # F = h0 + h1 cos + h2 sin, in that order (as a single pose's); then tipping_margin's steps
            F = H[:, 1, None, :] * self._cos
            np.add(H[:, 0, None, :], F, out=F)
            F += H[:, 2, None, :] * self._sin
            with np.errstate(invalid="ignore", divide="ignore"):
                W = F.sum(axis=-1)
                cx = (F @ self._x) / W
                cy = (F @ self._y) / W
                np.subtract(cx, p.outrigger_center_x, out=cx)
                margin = np.minimum(p.outrigger_half_span_x - np.abs(cx, out=cx),
                                    p.outrigger_half_span_y - np.abs(cy, out=cy))
            rows = out[a:a + len(chunk)]
            todo = ((0, F.min(axis=2)), (1, margin)) if self.first_lift else ((1, margin),)
            if not self.first_lift:
                rows[:, 0] = np.nan
            for which, v in todo:
                for j in self._parts:
                    rows[:, which, j] = np.minimum.reduce([v[:, i:k].min(axis=1) for i, k in self._runs[j]])
                for j in self._whole:
                    rows[:, which, j] = rows[:, which, self._parts].min(axis=1)
            rows[~ok] = -np.inf
        return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of the runs of True in a boolean vector."""
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def _search_loads(statics: _Statics, poses, searches, progress=None) -> np.ndarray:
    """Largest safe load [kg] of each search (pose index, measure index, mask index): every search
    runs :func:`_largest_load_steps` in lockstep, and each round evaluates the loads they ask for in
    one batch (a load asked for twice at one pose is evaluated once)."""
    gens = [_largest_load_steps() for _ in searches]
    want = [next(g) for g in gens]
    cache: dict[tuple[int, float], np.ndarray] = {}
    found = np.zeros(len(searches))
    active = list(range(len(searches)))
    while active:
        todo = sorted({(searches[i][0], want[i]) for i in active} - cache.keys())
        values = statics.evaluate([(poses[p][0], poses[p][1], m) for p, m in todo])
        for key, v in zip(todo, values, strict=True):
            cache[key] = v
        for p, m in todo:
            if m == 0.0 and np.isneginf(cache[(p, m)]).all():
                raise RatingError(f"no static equilibrium at theta2 = {poses[p][0]:.4g} rad, eta1 = "
                                  f"{poses[p][1]:.4g} m without a load: the crane data are outside the "
                                  f"model's range")
        still = []
        for i in active:
            p, meas, k = searches[i]
            try:
                want[i] = gens[i].send(float(cache[(p, want[i])][meas, k]))
                still.append(i)
            except StopIteration as done:
                found[i] = done.value
        active = still
        if progress is not None:
            progress(len(searches) - len(active), len(searches))
    return found


def _sector_masks(params: CraneParams) -> tuple[np.ndarray, list[np.ndarray]]:
    """Slew-angle samples [rad] (a full turn, the sector boundaries included) and a mask per sector
    (``SECTORS`` order; a boundary belongs to both sectors it separates)."""
    a_r, a_f = sector_bounds(params)
    t = np.concatenate([np.linspace(-math.pi, math.pi, N_SLEW), [-a_r, a_r, -a_f, a_f]])
    a = np.abs(t)
    eps = 1e-12
    return t, [a <= a_r + eps, (a >= a_r - eps) & (a <= a_f + eps), a >= a_f - eps, np.ones(t.size, bool)]


def _bilateral_P(params: CraneParams) -> np.ndarray:
    return CraneModel(params, contact="bilateral").P.copy()


def rate_poses(params: CraneParams, theta2, eta1, first_lift: bool = True, P=None,
               progress=None) -> tuple[np.ndarray, np.ndarray]:
    """First-lift and tipping loads [kg], (4, k) each in ``SECTORS`` order, of the boom poses
    (theta2[i], eta1[i]) (rad, m; equal-length sequences), searched together. With
    ``first_lift=False`` only the tipping loads are searched (the first-lift row is nan).
    ``progress(done, total)`` is called after each round of the searches."""
    th2 = np.atleast_1d(np.asarray(theta2, float))
    e1 = np.atleast_1d(np.asarray(eta1, float))
    if th2.shape != e1.shape or th2.ndim != 1:
        raise ValueError(f"theta2 and eta1 must be equal-length sequences, got shapes {th2.shape} and {e1.shape}")
    P = _bilateral_P(params) if P is None else P
    slews, masks = _sector_masks(params)
    poses = list(zip(th2.tolist(), e1.tolist(), strict=True))
    measures = (0, 1) if first_lift else (1,)
    # the rear, side and front sectors cover every slew angle: the 360 deg load is their smallest
    searches = [(p, meas, k) for p in range(len(poses)) for meas in measures for k in range(3)]
    found = _search_loads(_Statics(params, P, slews, masks[:3], first_lift), poses, searches, progress)
    out = np.full((2, len(SECTORS), len(poses)), np.nan)
    for (p, meas, k), m in zip(searches, found, strict=True):
        out[meas, k, p] = m
    out[:, 3] = out[:, :3].min(axis=1)
    return out[0], out[1]


def rate_pose(params: CraneParams, theta2: float, eta1: float, P=None) -> PoseRating:
    """First-lift and tipping loads [kg] per sector at boom angle theta2 [rad] and boom length eta1 [m]."""
    first, tip = rate_poses(params, [float(theta2)], [float(eta1)], P=P)
    return PoseRating(float(theta2), float(eta1), first[:, 0], tip[:, 0])


def _one_slew(params, theta1, theta2, eta1, which):
    statics = _Statics(params, _bilateral_P(params), [float(theta1)], [np.ones(1, bool)])
    return float(_search_loads(statics, [(float(theta2), float(eta1))], [(0, which, 0)])[0])


def tipping_load(params: CraneParams, theta1: float, theta2: float, eta1: float) -> float:
    """Tipping load [kg] at one slew angle theta1 [rad] (the centre of pressure on the rectangle's edge)."""
    return _one_slew(params, theta1, theta2, eta1, 1)


def first_lift_load(params: CraneParams, theta1: float, theta2: float, eta1: float) -> float:
    """First-lift load [kg] at one slew angle theta1 [rad] (the smallest support force reaches zero)."""
    return _one_slew(params, theta1, theta2, eta1, 0)


class RatedChart:
    """First-lift, tipping and rated loads [kg] per sector over boom angle x boom length of one crane.

    ``first_lift``, ``tipping``, ``rated``: (4, n_theta2, n_eta1) arrays in ``SECTORS`` order
    (``first_lift`` is nan with ``first_lift=False``: only the tipping loads are searched, which is
    all that the rated loads need); ``radius``: (n_theta2, n_eta1) load radius [m] of each grid pose;
    ``array``: the flat, read-only table of the rated loads of the rear, side and front sectors for
    :func:`rated_lookup`. The searches of all grid poses run together (:func:`rate_poses`);
    ``progress(done, total)`` is called after each round of them.
    """

    def __init__(self, params: CraneParams, n_theta2: int = N_THETA2, n_eta1: int = N_ETA1, progress=None,
                 first_lift: bool = True):
        self.params = params
        model = CraneModel(params, contact="bilateral")
        P = model.P.copy()
        self.theta2 = np.linspace(params.boom_angle_min, params.boom_angle_max, n_theta2)
        self.eta1 = np.linspace(params.boom_base_length, params.boom_length_max, n_eta1)
        th2, e1 = np.meshgrid(self.theta2, self.eta1, indexing="ij")
        first, tip = rate_poses(params, th2.ravel(), e1.ravel(), first_lift=first_lift, P=P, progress=progress)
        self.first_lift = first.reshape(4, n_theta2, n_eta1)
        self.tipping = tip.reshape(4, n_theta2, n_eta1)
        self.radius = np.array([[_radius(np.array([0.0, a, b, 1.0, 0.0, 0.0]), model.P) for b in self.eta1]
                                for a in self.theta2])
        self.rated = RATING_FACTOR * self.tipping
        a = np.zeros(RC_HEADER + 3 * n_theta2 * n_eta1)
        a[RC_N_THETA2], a[RC_N_ETA1] = n_theta2, n_eta1
        a[RC_THETA2_LO], a[RC_THETA2_HI] = self.theta2[0], self.theta2[-1]
        a[RC_ETA1_LO], a[RC_ETA1_HI] = self.eta1[0], self.eta1[-1]
        a[RC_ALPHA_REAR], a[RC_ALPHA_FRONT] = sector_bounds(params)
        a[RC_HEADER:] = self.rated[:3].ravel()
        a.flags.writeable = False
        self.array = a

    @property
    def capped(self) -> np.ndarray:
        """(4, n_theta2, n_eta1) rated loads [kg] with the structural cap (:func:`rated_load`)."""
        return rated_load(self.tipping, self.params)

    def __setstate__(self, state):
        # a pickled or deep-copied chart is read-only again: one compiled kernel signature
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
    """The (cached) rated chart of a crane (tipping and rated loads only: ``first_lift`` is nan)."""
    return RatedChart(params, first_lift=False)
