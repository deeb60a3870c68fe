"""Rated capacity of the crane on outriggers, from the model: first-lift and tipping loads per
slew sector, and the rated load by the outrigger rule of ASME B30.5 / SAE J765.

Definitions (loads in kg, angles in rad, lengths in m; the frame of ``docs/model.md``: x to the rear,
y to the truck's right, theta1 = 0 with the boom over the rear, positive towards the right):

* **First-lift load** at a pose (theta1, theta2, eta1): the largest hook load with which every support
  still carries a positive static force; a heavier load lifts a support (the paper's "conditionally
  stable"). It depends on the stiffnesses (bearing c_L, ground c_T, frame twist).
* **Tipping load**: the model's own tipping, as the environments tip: the largest hook load with which
  the static equilibrium of the unilateral contact law has fewer than two supports lifted (the
  paper's "unstable" is two lifted), its rest state within the model's validity
  (``statics.MAX_STATIC_DEFLECTION``, ``MAX_STATIC_TILT``: on soft ground heavy loads high up may
  reach that first). Once one support has lifted the crane stands on three and tilts further than
  a bilateral (pulling) support would let it, so near the diagonals it tips earlier than where the
  centre of pressure of the bilateral forces reaches an edge of the outrigger rectangle (the rigid
  crane's moment balance about the edge, which over the sides it still is).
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
  ``CraneParams.rated_capacity`` (16 t for the AD-16). :class:`RatedChart`'s ``rated`` is the 85 % rule
  alone, ``capped`` the chart with the cap, and ``array`` (what the environments' load-moment indicator
  reads, and what SlewSafe's loads are legal by) the capped chart.

Method. For a boom pose the static states are first harmonics of the slew angle for a linear contact
law (the upper assembly's load on the chassis only rotates with theta1,
:func:`crane_env.physics.capacity.force_harmonics_at`): three solutions of the crane on four supports
(bilateral) give every slew angle where all four press; where one would pull, that support is lifted
and three solutions of the crane on the other three (its spring removed) give the state there.
Searches on the load over the slew-angle samples (:func:`_search_loads`: a secant of the Illinois
kind with a bisection safeguard) find each sector's weak slew angle; the static solutions at that
angle, and at check angles every ``CHECK_STEP`` across the sector, then fix the load to
``LOAD_TOLERANCE`` (:func:`_refine`: on soft ground the statics of a leaning crane stop being
harmonics).

:class:`RatedChart` tabulates the rated loads over boom angle x boom length; its flat ``array`` is
read in the environments' compiled step by :func:`rated_lookup` (the load-moment indicator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import equations as eq
from .capacity import force_harmonics_at
from .integrators import MAX_TILT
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
from .model import parameter_vector
from .params import CraneParams
from .stability import centre_of_pressure
from .statics import MAX_STATIC_DEFLECTION, MAX_STATIC_TILT
from .tipping import exact_measure, lifted_supports, tipping_measure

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
#: largest step [rad] between the slew angles at which a sector's tipping load is checked with
#: static solutions (5 deg)
CHECK_STEP = math.radians(5.0)
#: the check angles are solved where the states of a sector reach beyond this share of the rest-state
#: validity limits (0.05 m of support deflection, 0.05 rad of bearing tilt): below, the statics are
#: nearly linear and their harmonics exact to a few newtons
CHECK_REACH = 0.2
#: a refinement that moves the harmonics' load by more than this share checks the sector's angles
CHECK_MOVE = 0.01
#: relative tolerance of the first search of a tipping load, over the slew-angle samples, before the
#: static solutions at the slew angle it found refine the load to LOAD_TOLERANCE
TIPPING_LOCATE = 2e-3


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


def tipping_margin(forces, params: CraneParams) -> np.ndarray:
    """Distance [m] of the centre of pressure of support forces (..., 4) [N] inside the outrigger
    rectangle (negative: outside)."""
    c = centre_of_pressure(support_coordinates(params), forces)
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


def _illinois_steps(m0, g0, m1, g1, rel=0.0):
    """From a bracket [m0 safe (g0 >= 0), m1 unsafe (g1 < 0)] narrower than LOAD_TOLERANCE (or
    ``rel`` times the safe load, if more), as a generator (it
    yields loads, is sent g there and returns the safe end): the Illinois variant of the secant
    (false position that halves the measure at an end kept twice in a row, so that neither end
    stalls), bisection where the step leaves the bracket or g is -inf (no equilibrium)."""
    kept = 0  # +1: the safe end was replaced last, -1: the unsafe end
    for _ in range(60):
        if abs(m1 - m0) < max(LOAD_TOLERANCE, rel * m0):
            break
        lo, up = min(m0, m1), max(m0, m1)
        m2 = m1 - g1 * (m1 - m0) / (g1 - g0) if math.isfinite(g0) and math.isfinite(g1) and g1 != g0 else lo
        if not (lo < m2 < up):
            m2 = 0.5 * (lo + up)
        g2 = yield m2
        if g2 >= 0.0:
            m0, g0 = m2, g2
            if kept == 1:
                g1 *= 0.5
            kept = 1
        else:
            m1, g1 = m2, g2
            if kept == -1:
                g0 *= 0.5
            kept = -1
    return m0


def _largest_load_steps(hi=LOAD_SEARCH_MAX, rel=0.0):
    """The search of :func:`_largest_load` as a generator: it yields the loads [kg] at which it needs
    the measure g, is sent g there, and returns the load found (to LOAD_TOLERANCE, or ``rel`` of it
    if more). Written once, so that one search and many searches in lockstep (:func:`_search_loads`,
    batched statics) take the same steps."""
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
    return max((yield from _illinois_steps(m0, g0, m1, g1, rel)), 0.0)


def _run(steps):
    """Drive a search generator with a function g: ``_run(steps)(g)``."""
    def drive(g):
        m = next(steps)
        while True:
            try:
                m = steps.send(float(g(m)))
            except StopIteration as done:
                return done.value
    return drive


def _largest_load(g, hi=LOAD_SEARCH_MAX) -> float:
    """Largest load m in [0, hi] with g(m) >= 0 for the measure g (positive = safe), which is concave
    or decreasing in the load: step up while g rises, then the Illinois secant from the bracket (as
    :func:`crane_env.physics.capacity.lift_off_load`). 0 when g < 0 already without a load."""
    return _run(_largest_load_steps(hi))(g)


def _load_near(g, m, hi=LOAD_SEARCH_MAX) -> float:
    """Largest load [kg] with g >= 0 near a first estimate m (g decreasing there): steps of 1 % of m
    (doubling) away from m until the sign changes, then :func:`_illinois_steps`."""
    step = max(0.01 * m, 10 * LOAD_TOLERANCE)
    g0 = g(m)
    if g0 >= 0.0:
        m0, m1 = m, min(m + step, hi)
        g1 = g(m1)
        while g1 >= 0.0:
            if m1 >= hi:
                return hi
            m0, g0 = m1, g1
            step *= 2.0
            m1 = min(m1 + step, hi)
            g1 = g(m1)
    else:
        m1, g1 = m, g0
        m0 = max(m - step, 0.0)
        g0 = g(m0)
        while g0 < 0.0:
            if m0 <= 0.0:
                return 0.0
            m1, g1 = m0, g0
            step *= 2.0
            m0 = max(m0 - step, 0.0)
            g0 = g(m0)
    return max(_run(_illinois_steps(m0, g0, m1, g1))(g), 0.0)


#: static measures of a pose at a load, in the order of :class:`_Statics`' output
MEASURES = ("first_lift", "tipping")
#: (pose, load) pairs of one batched evaluation (memory: about 100 kB each)
_BATCH = 32
#: slew angles [rad] at which the statics on four supports are fitted (as capacity.force_harmonics)
_FOUR_FIT = 2.0 * np.pi * np.arange(3) / 3.0


def three_support_vectors(P: np.ndarray) -> list[np.ndarray]:
    """Copies of the bilateral parameter vector P with the spring of S0, S1, S2 and S3 removed (zero
    stiffness): the crane on the other three supports, that support lifted off."""
    out = []
    for a in range(4):
        Pa = P.copy()
        Pa[eq.P_K + a] = 0.0
        out.append(Pa)
    return out


def lift_fit_angles(params: CraneParams) -> list[np.ndarray]:
    """Slew angles [rad] at which the statics on three supports are fitted, per lifted support: the
    boom opposite the lifted support, seen from the slewing axis (where the support is most
    unloaded), and 45 deg either side."""
    s = support_coordinates(params)
    return [math.atan2(-s[a, 1], -(s[a, 0] - params.bearing_x)) + np.radians([-45.0, 0.0, 45.0])
            for a in range(4)]


class _Statics:
    """Static measures of boom poses at loads, for the slew-angle samples ``slews`` and the sample
    masks ``masks`` (one per sector), both [N] (positive: safe): the smallest support force (first
    lift) and the tipping measure of the unilateral static equilibrium (:meth:`exact`) over each
    mask. Evaluated for many (pose, load) pairs at once; the arithmetic is the one of a single pose,
    element by element (the samples sorted so that a mask is a few slices), so batching changes no
    bit of a result.

    Over the samples the statics come from first harmonics of the slew angle (exact for a linear
    contact law, to a few newtons with the model's geometry: :func:`.capacity.force_harmonics_at`):
    with every support pressed, the state of the crane on four supports (bilateral); where its
    smallest support force is negative, that support S_a is lifted, and the state is the one of the
    crane on the other three (its spring removed, :func:`three_support_vectors`; S2 and S3 from S1
    and S0 by the mirror image), fitted where S_a is most unloaded (:func:`lift_fit_angles`). Lifting
    is continuous: where S_a's force is zero the two states agree."""

    def __init__(self, params: CraneParams, P: np.ndarray, slews, masks, first_lift: bool = True, checks=None):
        self.params, self.P, self.first_lift = params, P, first_lift
        #: per mask, the slew angles [rad] at which the tipping load is checked with static solutions
        self.checks = [np.zeros(0)] * len(masks) if checks is None else checks
        self.P3 = three_support_vectors(P)
        self._P3 = np.ascontiguousarray(np.stack(self.P3))
        self.P3 = list(self._P3)  # views: one set of vectors for the harmonics and the exact solutions
        self._fit = lift_fit_angles(params)
        t = np.asarray(slews, float)
        order = np.argsort(t, kind="stable")
        self.theta = t[order]
        self._cos, self._sin = np.cos(self.theta), np.sin(self.theta)
        masks = [np.asarray(m, bool)[order] for m in masks]
        self._runs = [_runs(m) for m in masks]
        # a mask of every sample after masks that cover them all (the 360 deg sector): the minimum of
        # their minima (the same number, without another pass)
        parts = [j for j, m in enumerate(masks) if not m.all()]
        cover = len(parts) > 0 and np.logical_or.reduce([masks[j] for j in parts]).all()
        self._whole = [j for j, m in enumerate(masks) if m.all()] if cover else []
        self._parts = parts if cover else list(range(len(masks)))

    def evaluate(self, items) -> tuple[np.ndarray, np.ndarray]:
        """(k, 2, n_masks) measures (``MEASURES`` order) of the items (theta2, eta1, load), -inf where
        the model has no static equilibrium within its range (the load is beyond any rating); (k,
        n_masks) the sample (index into ``theta``) where each mask's tipping measure is least; and
        (k, n_masks) how far the mask's states go towards the validity limits (the largest ``reach``
        of :func:`.tipping.tipping_measure`)."""
        out = np.empty((len(items), 2, len(self._runs)))
        where = np.zeros((len(items), len(self._runs)), dtype=np.int64)
        far = np.empty((len(items), len(self._runs)))
        ns = self.theta.size
        k = np.ascontiguousarray(self.P[eq.P_K:eq.P_K + 4])
        for a in range(0, len(items), _BATCH):
            chunk = items[a:a + _BATCH]
            c = len(chunk)
            H4 = np.zeros((c, 3, 9))
            ok = np.ones(c, bool)
            for j, (th2, e1, load) in enumerate(chunk):  # rope length: no static effect
                ok[j] = force_harmonics_at(self.P, th2, e1, 1.0, load, _FOUR_FIT, H4[j], np.inf, MAX_TILT)
            least = np.empty((c, ns))
            lifted = np.empty((c, ns), dtype=np.int64)
            need = np.zeros((c, 2), dtype=np.bool_)
            lifted_supports(H4, self._cos, self._sin, least, lifted, need)
            H3 = np.zeros((c, 2, 3, 9))
            ok3 = np.zeros((c, 2), dtype=np.bool_)
            for j, b in zip(*np.nonzero(need & ok[:, None]), strict=True):
                th2, e1, load = chunk[j]
                ok3[j, b] = force_harmonics_at(self.P3[b], th2, e1, 1.0, load, self._fit[b], H3[j, b], np.inf,
                                               MAX_TILT)
            g = np.empty((c, ns))
            reach = np.empty((c, ns))
            tipping_measure(H4, H3, ok3, self._cos, self._sin, lifted, k, MAX_STATIC_DEFLECTION, MAX_STATIC_TILT, g,
                            reach)
            rows = out[a:a + c]
            at = where[a:a + c]
            if self.first_lift:
                for j in self._parts:
                    rows[:, 0, j] = np.minimum.reduce([least[:, i:e].min(axis=1) for i, e in self._runs[j]])
                for j in self._whole:
                    rows[:, 0, j] = rows[:, 0, self._parts].min(axis=1)
            else:
                rows[:, 0] = np.nan
            for j in self._parts + self._whole:
                idx = np.stack([g[:, i:e].argmin(axis=1) + i for i, e in self._runs[j]], axis=1)
                val = np.take_along_axis(g, idx, axis=1)
                best = val.argmin(axis=1)
                rows[:, 1, j] = val[np.arange(c), best]
                at[:, j] = idx[np.arange(c), best]
                far[a:a + c, j] = np.maximum.reduce([reach[:, i:e].max(axis=1) for i, e in self._runs[j]])
            rows[~ok] = -np.inf
            far[a:a + c][~ok] = np.inf
        return out, where, far

    def exact(self, theta1: float, theta2: float, eta1: float, load: float) -> float:
        """The tipping measure [N] of :func:`.tipping.tipping_measure` at one slew angle theta1 [rad]
        from the static solutions there (no harmonics, :func:`.tipping.exact_measure`): positive while
        the unilateral equilibrium has fewer than two supports lifted within the rest-state validity;
        -inf where no equilibrium is found within the model's range."""
        u = np.array([theta1, theta2, eta1, 1.0, 0.0, 0.0])
        return float(exact_measure(self.P, self._P3, u, float(load), MAX_STATIC_DEFLECTION, MAX_STATIC_TILT))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of the runs of True in a boolean vector."""
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def _search_loads(statics: _Statics, poses, searches, progress=None) -> np.ndarray:
    """Largest safe load [kg] of each search (pose index, measure index, mask index): every search
    runs :func:`_largest_load_steps` in lockstep, and each round evaluates the loads they ask for in
    one batch (a load asked for twice at one pose is evaluated once). A tipping search then refines
    its load at the slew angle where its mask's measure was least (:func:`_load_near` on
    :meth:`_Statics.exact`): the harmonics find the critical slew angle, the static solutions there
    the load."""
    # the harmonics locate a tipping search's slew angle and load to TIPPING_LOCATE; the static
    # solutions there give the load to LOAD_TOLERANCE
    gens = [_largest_load_steps(rel=TIPPING_LOCATE if meas == 1 else 0.0) for _, meas, _ in searches]
    want = [next(g) for g in gens]
    cache: dict[tuple[int, float], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    found = np.zeros(len(searches))
    active = list(range(len(searches)))
    while active:
        todo = sorted({(searches[i][0], want[i]) for i in active} - cache.keys())
        values, where, far = statics.evaluate([(poses[p][0], poses[p][1], m) for p, m in todo])
        for key, v, w, r in zip(todo, values, where, far, strict=True):
            cache[key] = (v, w, r)
        for p, m in todo:
            if m == 0.0 and np.isneginf(cache[(p, m)][0]).all():
                raise RatingError(f"no static equilibrium at theta2 = {poses[p][0]:.4g} rad, eta1 = "
                                  f"{poses[p][1]:.4g} m without a load: the crane data are outside the "
                                  f"model's range")
        still = []
        for i in active:
            p, meas, k = searches[i]
            try:
                want[i] = gens[i].send(float(cache[(p, want[i])][0][meas, k]))
                still.append(i)
            except StopIteration as done:
                found[i] = done.value
        active = still
        if progress is not None:
            progress(len(searches) - len(active), len(searches))
    for i, (p, meas, k) in enumerate(searches):
        if meas == 1 and 0.0 < found[i] < LOAD_SEARCH_MAX:
            _, at, far = cache[(p, found[i])]
            found[i] = _refine(statics, poses[p], k, found[i], float(statics.theta[at[k]]), far[k] > CHECK_REACH)
    return found


def _refine(statics: _Statics, pose, k: int, m: float, theta1: float, check: bool = True) -> float:
    """The tipping load [kg] of mask k at a pose from the harmonics' estimate m at slew angle theta1:
    the static solutions at theta1 refine it (:func:`_load_near`); with ``check``, every slew angle of
    the mask's check grid (``statics.checks[k]``) must then carry it (:meth:`_Statics.exact` >= 0; so
    also where the static solutions moved the load by more than CHECK_MOVE);
    where one does not, the load is found there instead, until all do. (On soft ground, heavy loads
    high up lean the crane so far that the statics stop being first harmonics of the slew angle: the
    harmonics still find the weak slew angles, the checks correct the load. The search checks where
    the harmonics' states reach beyond CHECK_REACH of the validity limits.)"""
    th2, e1 = pose
    for _ in range(8):
        estimate = m
        m = _load_near(lambda x, t=theta1: statics.exact(t, th2, e1, x), m)
        if m <= 0.0:
            return 0.0
        if not check and abs(m - estimate) <= CHECK_MOVE * estimate:
            break
        checks = statics.checks[k]
        g = [statics.exact(float(t), th2, e1, m) for t in checks]
        if min(g) >= 0.0:
            break
        theta1 = float(checks[int(np.argmin(g))])
    return m


def _sector_masks(params: CraneParams) -> tuple[np.ndarray, list[np.ndarray]]:
    """Slew-angle samples [rad] (half a turn, 0 to 180 deg: the crane is mirror-symmetric about its
    x-z plane, so the other half gives the same loads; the sector boundaries included) and a mask
    per sector (``SECTORS`` order; a boundary belongs to both sectors it separates)."""
    a_r, a_f = sector_bounds(params)
    t = np.concatenate([np.linspace(0.0, math.pi, N_SLEW // 2 + 1), [a_r, a_f]])
    eps = 1e-12
    return t, [t <= a_r + eps, (t >= a_r - eps) & (t <= a_f + eps), t >= a_f - eps, np.ones(t.size, bool)]


def _check_grids(params: CraneParams) -> list[np.ndarray]:
    """Per sector (rear, side, front), slew angles [rad] at most CHECK_STEP apart from one boundary to
    the other (0 to 180 deg: the crane is mirror-symmetric)."""
    a_r, a_f = sector_bounds(params)
    return [np.linspace(lo, hi, max(2, math.ceil((hi - lo) / CHECK_STEP - 1e-9) + 1))
            for lo, hi in ((0.0, a_r), (a_r, a_f), (a_f, math.pi))]


def _bilateral_P(params: CraneParams) -> np.ndarray:
    return parameter_vector(params, contact="bilateral")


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
    statics = _Statics(params, P, slews, masks[:3], first_lift, checks=_check_grids(params))
    found = _search_loads(statics, poses, searches, progress)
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
    statics = _Statics(params, _bilateral_P(params), [float(theta1)], [np.ones(1, bool)], first_lift=which == 0,
                       checks=[np.array([float(theta1)])])
    return float(_search_loads(statics, [(float(theta2), float(eta1))], [(0, which, 0)])[0])


def tipping_load(params: CraneParams, theta1: float, theta2: float, eta1: float) -> float:
    """Tipping load [kg] at one slew angle theta1 [rad]: the largest load with which the unilateral
    static equilibrium has fewer than two supports lifted (and lies within the rest-state validity)."""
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
        P = _bilateral_P(params)
        self.theta2 = np.linspace(params.boom_angle_min, params.boom_angle_max, n_theta2)
        self.eta1 = np.linspace(params.boom_base_length, params.boom_length_max, n_eta1)
        th2, e1 = np.meshgrid(self.theta2, self.eta1, indexing="ij")
        first, tip = rate_poses(params, th2.ravel(), e1.ravel(), first_lift=first_lift, P=P, progress=progress)
        self.first_lift = first.reshape(4, n_theta2, n_eta1)
        self.tipping = tip.reshape(4, n_theta2, n_eta1)
        self.radius = np.array([[_radius(np.array([0.0, a, b, 1.0, 0.0, 0.0]), P) for b in self.eta1]
                                for a in self.theta2])
        self.rated = RATING_FACTOR * self.tipping
        a = np.zeros(RC_HEADER + 3 * n_theta2 * n_eta1)
        a[RC_N_THETA2], a[RC_N_ETA1] = n_theta2, n_eta1
        a[RC_THETA2_LO], a[RC_THETA2_HI] = self.theta2[0], self.theta2[-1]
        a[RC_ETA1_LO], a[RC_ETA1_HI] = self.eta1[0], self.eta1[-1]
        a[RC_ALPHA_REAR], a[RC_ALPHA_FRONT] = sector_bounds(params)
        a[RC_HEADER:] = self.capped[:3].ravel()  # what a load-moment indicator reads: the capped chart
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
