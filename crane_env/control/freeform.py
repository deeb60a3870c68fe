"""Free-form slewing plans: the rate profiles of the slew and the luff as piecewise-linear knots.

The six-number manoeuvre family of :mod:`crane_env.control.manoeuvre` is a hand-written shape: luff
up, slew, luff down, each drive on a smooth (half-cosine) rest-to-rest ramp. A *free-form plan* lets
every control period's rate of both drives be what a search wants, within the drives' limits, so
that the time it needs measures what the crane allows rather than what the family allows.

**The plan.** Both drives share one time grid of N control periods (N dt: the plan's duration).
Each drive's rate at the period boundaries k dt (k = 0..N) is

    v_j(k) = clip(b_j(k / N) + r_j(k / N), lo_j, hi_j) x vmax_j,       then made feasible (below)

* ``b_j`` is a base profile in normalised time (the family's best manoeuvre's rates stretched over
  the plan: :func:`family_rates`), a fraction of the rate limit; zero gives a purely piecewise-linear
  plan;
* ``r_j`` is the free part: piecewise linear through K knots at the normalised times
  i / (K - 1), i = 0..K-1, the knots' values fractions of the rate limit (``knots``: the slew's K
  values, then the luff's K);
* the slew's rates stay in [0, 1] x its limit in the direction of the goal (the plan never slews
  back), the luff's in [-1, 1] x its limit.

**Feasible by construction.** A forward pass (each rate within ``accel dt`` of the one
before, starting from rest) and a backward pass (the same towards the end, ending at rest) keep every
rate change within the acceleration limit and the plan rest-to-rest; both passes keep the rate
limits. The environment integrates a period's rate as linear (constant acceleration), so each drive
travels ``dt`` times the sum of its boundary rates. **The slew covers its distance**: N is the
fewest periods whose slew covers the goal distance, then the slew's rates are scaled down to cover
it exactly (where N periods fall short by less than a share 1e-4 of it, far within the goal
tolerance, they are kept as they are: the family's plans reach the rate limit to about 1e-5, and
scaling up would pass it). **The luff ends at the goal's boom angle** (the start's, in the slewing
tasks): the part of its rates on the side that travels too far is scaled down; scaling a part of
one sign by a factor in [0, 1] keeps every limit. A plan whose boom angle would pass a
position limit (less :data:`LIMIT_MARGIN`) is scaled down as a whole. Telescope and hoist stay at
rest: the slewing tasks' goals keep the boom and rope lengths of the start
(``crane_env.envs.tasks``).

Since the plan is within the limits, the actuator (which sets a target rate and moves the actual
rate towards it by at most ``accel dt`` per period) follows it: the commanded target of period k is
the plan's rate at its end. After the plan both drives correct the remaining error slowly, as the
family does (:data:`~crane_env.control.planning.CORRECTION_TIME`,
:data:`~crane_env.control.planning.CORRECTION_RATE`). :class:`FreeformLaw` gives the commands of many
plans at once, :class:`FreeformReplay` of one plan on a single environment; the commands are
rounded to float32 in both, so that a plan flown in the batched environment and replayed in the
single one receive the same numbers. ``agents.oracle_free`` searches the knots per episode.
"""

from __future__ import annotations

import math

import numpy as np

from .manoeuvre import ManoeuvreLaw, PlanReplay
from .planning import CORRECTION_RATE, CORRECTION_TIME

#: the fewest knots per driven axis
MIN_KNOTS = 2
#: a plan keeps the boom this far inside its position limits [rad] (the actuator's braking cap
#: near a limit would otherwise change the plan)
LIMIT_MARGIN = math.radians(0.5)
#: the slew covers at least this share of its distance before its rates are scaled down (the
#: family's plans, scaled to cover their distance exactly, are at the rate limit to ~1e-5)
_COVER = 1.0 - 1e-4
#: the largest rate change per period planned, a share of accel x dt (round-off headroom)
_STEP = 1.0 - 1e-9


def _desired(base, knots, n, lo, hi) -> np.ndarray:
    """(n + 1,) clip(base(k/n) + knots(k/n), lo, hi) at k = 0..n, both linearly interpolated in
    normalised time (``base``: its samples at the normalised times i / (base.size - 1))."""
    s = np.arange(n + 1) / n
    v = np.interp(s, np.linspace(0.0, 1.0, base.size), base) if base.size > 1 else np.full(n + 1, base[0])
    v = v + np.interp(s, np.linspace(0.0, 1.0, knots.size), knots)
    return np.clip(v, lo, hi)


def _project(v, step) -> np.ndarray:
    """v (boundary rates) made rest-to-rest with every change within ``step``: a forward pass from
    rest (what the actuator makes of target rates), then a backward pass to rest. Each keeps the
    other's bound (after the forward pass v[k] <= k step, and the backward pass never raises a rate
    above that), so the result starts and ends at rest."""
    w = v.tolist()
    n = len(w) - 1
    prev = 0.0
    w[0] = 0.0
    for k in range(1, n + 1):
        x = w[k]
        prev = x if prev - step <= x <= prev + step else (prev + step if x > prev else prev - step)
        w[k] = prev
    prev = 0.0
    w[n] = 0.0
    for k in range(n - 1, -1, -1):
        x = w[k]
        prev = x if prev - step <= x <= prev + step else (prev + step if x > prev else prev - step)
        w[k] = prev
    w[0] = 0.0
    return np.array(w)


def _slew(base, knots, n, step):
    """The slew's rates (fractions of its limit) over n periods and the distance they cover in
    units of (rate limit x dt)."""
    v = _project(_desired(base, knots, n, 0.0, 1.0), step)
    return v, float(v.sum())


def shape_plan(base_slew, base_luff, knots_slew, knots_luff, distance, luff_change, vmax, amax, dt,
               room_up, room_down, n_start, n_max):
    """The rates (2, N + 1) [rad/s] at the period boundaries of the free-form plan (module doc) and
    the slew's duration in continuous time [s] (between (N - 1) dt and N dt: interpolated between
    the distances covered in N - 1 and N periods; inf when ``n_max`` periods do not cover it).
    ``base_*``: the base profiles
    (fractions of the rate limits, the slew's towards the goal), ``knots_*``: the free parts,
    ``distance``: the slew's signed distance [rad], ``luff_change``: the boom angle's change [rad],
    ``vmax``/``amax`` (2,): the drives' limits, ``room_up``/``room_down`` [rad]: how far the boom may
    rise above / fall below its start, ``n_start``: the first duration tried [periods]."""
    d = abs(distance) / (vmax[0] * dt)  # in units of (rate limit x dt)
    step = amax[0] * dt / vmax[0] * _STEP
    n = max(min(int(n_start), n_max), 2)
    span = float(n)
    if d > 0.0:
        v, cover = _slew(base_slew, knots_slew, n, step)
        if cover > 0.0 and abs(cover - d) > 1.0:  # a first guess in proportion to the shortfall
            n = max(min(int(math.ceil(n * d / cover)), n_max), 2)
            v, cover = _slew(base_slew, knots_slew, n, step)
        before = 0.0  # the distance covered in n - 1 periods
        if cover >= d * _COVER:
            while n > 2:
                w, c = _slew(base_slew, knots_slew, n - 1, step)
                if c < d * _COVER:
                    before = c
                    break
                n, v, cover = n - 1, w, c
        else:
            while n < n_max:
                n, before = n + 1, cover
                v, cover = _slew(base_slew, knots_slew, n, step)
                if cover >= d * _COVER:
                    break
        if cover >= d * _COVER:
            span = n - 1 + min(max((d - before) / (cover - before), 0.0), 1.0) if cover > before else float(n)
        else:
            span = math.inf
        scale = min(d / cover, 1.0) if cover > 0.0 else 0.0
        v1 = v * (scale * vmax[0] * (1.0 if distance > 0.0 else -1.0))
    else:
        v1 = np.zeros(n + 1)
    v2 = _project(_desired(base_luff, knots_luff, n, -1.0, 1.0), amax[1] * dt / vmax[1] * _STEP) * vmax[1]
    up = dt * float(np.maximum(v2, 0.0).sum())
    down = dt * float(np.maximum(-v2, 0.0).sum())
    # the part that travels too far scaled down (a factor in [0, 1] on one sign keeps every limit)
    cp = cn = 1.0
    if up - down > luff_change:
        if down + luff_change >= 0.0:
            cp = (down + luff_change) / up
        else:
            cp, cn = 0.0, -luff_change / down
    elif up - down < luff_change:
        if up - luff_change >= 0.0:
            cn = (up - luff_change) / down
        else:
            cp, cn = luff_change / up, 0.0
    v2 = np.where(v2 > 0.0, v2 * cp, v2 * cn)
    # the boom angle along the plan within its room (scaled as a whole)
    pos = np.cumsum(0.5 * dt * (v2[1:] + v2[:-1]))
    top, bottom = max(float(pos.max()), 0.0), min(float(pos.min()), 0.0)
    c = 1.0
    if top > room_up:
        c = min(c, max(room_up, 0.0) / top)
    if -bottom > room_down:
        c = min(c, max(room_down, 0.0) / -bottom)
    return np.stack([v1, v2 * c]), span * dt


def check_knots(knots, n_knots: int) -> np.ndarray:
    """(2 K,) float knots (the slew's K values, then the luff's), finite; a one-line error otherwise."""
    x = np.asarray(knots, dtype=float)
    if n_knots < MIN_KNOTS:
        raise ValueError(f"a free-form plan needs at least {MIN_KNOTS} knots per drive, got {n_knots}")
    if x.shape != (2 * n_knots,):
        raise ValueError(f"free-form knots must have shape ({2 * n_knots},) (the slew's {n_knots} values, "
                         f"then the luff's), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("free-form knots must be finite, got NaN or inf")
    return x


def family_rates(config, params, start, goal, z) -> np.ndarray:
    """(2, M + 1) the rates of manoeuvre ``z`` (6,) of the family at its period boundaries, as
    fractions of the rate limits, the slew's towards the goal (M: the plan's periods, the later of
    the two drives' ends): a base profile of :func:`shape_plan` that, with zero knots, gives back
    the family's plan."""
    law = ManoeuvreLaw(config, params, np.asarray(start, float)[None, :2], np.asarray(goal, float)[None, :2],
                       np.asarray(z, float)[None])
    rows = (law.v_slew[0], law.v_luff[0])
    m = max(int(np.flatnonzero(~np.isnan(r))[-1]) + 1 if np.any(~np.isnan(r)) else 0 for r in rows)
    out = np.zeros((2, m + 1))
    for j, r in enumerate(rows):
        out[j, 1:] = np.nan_to_num(r[:m], nan=0.0) / config.limits.rates[j]
    distance = float(goal[0] - start[0])
    if distance < 0.0:
        out[0] = -out[0]
    return out


def plan(config, params, start, goal, knots, base=None) -> tuple[np.ndarray, float]:
    """The free-form plan (module doc): rates (2, N + 1) [rad/s] of the slew and the luff at the
    period boundaries of one episode from ``start`` to ``goal`` (operating values, theta1 and theta2
    used) for ``knots`` (2 K,), on the base profile ``base`` (2, M + 1) (:func:`family_rates`; None:
    zero, a purely piecewise-linear plan), and the slew's duration in continuous time [s]
    (:func:`shape_plan`; inf when it does not reach its goal within the time limit)."""
    knots = np.asarray(knots, dtype=float)
    k = knots.size // 2
    x = check_knots(knots, k)
    lim = config.limits
    vmax, amax = lim.rates[:2].astype(float), lim.accels[:2].astype(float)
    start = np.asarray(start, float)
    goal = np.asarray(goal, float)
    lo, hi = config.position_limits
    if base is None:
        base = np.zeros((2, 1))
    base = np.ascontiguousarray(base, dtype=float)
    n_start = max(base.shape[1] - 1, 1)
    if n_start <= 1:  # no base: start from the duration at the mean of the slew's knots
        mean = max(float(np.clip(x[:k], 0.0, 1.0).mean()), 0.05)
        n_start = int(math.ceil(abs(goal[0] - start[0]) / (mean * vmax[0] * config.dt)))
    return shape_plan(base[0], base[1], np.ascontiguousarray(x[:k]), np.ascontiguousarray(x[k:]),
                      float(goal[0] - start[0]), float(goal[1] - start[1]), vmax, amax, float(config.dt),
                      float(hi[1] - LIMIT_MARGIN - start[1]), float(start[1] - lo[1] - LIMIT_MARGIN),
                      int(n_start), int(config.max_steps))


class FreeformLaw:
    """The commands of free-form plans (n cranes, one plan each: rates (2, N_i + 1) of
    :func:`plan`), step by step: during a plan the target of period k is the plan's rate at its end;
    after it a slow correction towards ``goal`` (n, 2) (theta1, theta2) from the current operating
    values. Commands are rounded to float32 (module doc)."""

    def __init__(self, config, goal, plans):
        self.config = config
        self.n = len(plans)
        self.vmax = config.limits.rates
        self.goal = np.atleast_2d(np.asarray(goal, float))[:, :2].copy()
        if self.goal.shape[0] != self.n:
            raise ValueError(f"FreeformLaw needs one goal per plan ({self.n}), got {self.goal.shape[0]}")
        steps = config.max_steps + 1
        self.v = np.full((2, self.n, steps), np.nan)
        for i, p in enumerate(plans):
            p = np.asarray(p, float)
            if p.ndim != 2 or p.shape[0] != 2 or p.shape[1] < 2:
                raise ValueError(f"a free-form plan is rates of shape (2, N + 1) with N >= 1, got {p.shape}")
            m = min(p.shape[1] - 1, steps)
            self.v[:, i, :m] = p[:, 1 : m + 1]

    def commands(self, k: int, theta1, theta2) -> np.ndarray:
        """(n, 4) commands at step k for cranes at slew angles theta1 and boom angles theta2 (n,)."""
        k = min(k, self.v.shape[2] - 1)
        rates = np.zeros((self.n, 4))
        for j, now in ((0, theta1), (1, theta2)):
            v = self.v[j, :, k]
            corr = np.clip((self.goal[:, j] - now) / CORRECTION_TIME, -CORRECTION_RATE * self.vmax[j],
                           CORRECTION_RATE * self.vmax[j])
            rates[:, j] = np.where(np.isnan(v), corr, v)
        c = self.config.limits.command_for(rates / self.vmax)
        return c.astype(np.float32).astype(np.float64)


class FreeformReplay(PlanReplay):
    """One free-form plan (rates (2, N + 1)) commanded period by period on a single crane_env
    environment ``base`` (unwrapped, just reset)."""

    def __init__(self, base, rates):
        goal = np.asarray(base.episode_parameters["u_goal"], float)[None, :2]
        super().__init__(base, FreeformLaw(base.config, goal, [rates]))
