"""The six-number slewing manoeuvre family: luff up (bring the load in), slew, luff back down.

A :class:`Manoeuvre` is six numbers in [0, 1]; each drive follows a smooth rest-to-rest plan
(:mod:`crane_env.control.planning`, the baselines' ramps within the acceleration limits):

* ``slew_rate``: the slew's cruise rate, ``0.1 + 0.9 * slew_rate`` of the rate limit;
* ``lift``: the luff-up amplitude, a fraction of the way to 2 deg below the highest boom angle
  (0: the boom stays, the plain slew);
* ``slew_delay``: the slew starts after this fraction of the luff-up plan;
* ``lower_lead``: the luff-down plan starts this fraction of its duration before the slew's plan ends
  (0: after the slew has stopped; never before the boom is up);
* ``luff_rate``: the luff's cruise rate, ``0.2 + 0.8 * luff_rate`` of the rate limit;
* ``luff_accel``: the luff ramps' peak acceleration, ``0.3 + 0.7 * luff_accel`` of the acceleration
  limit (1: the shortest ramps). A heavy load at a pose near its first-lift load lifts a support
  while the boom is accelerated up at the start or decelerated down at the goal; a gentler ramp keeps
  it down there, at the price of time (``docs/training.md``).

After its plan a drive corrects the remaining error slowly (:data:`CORRECTION_TIME`,
:data:`CORRECTION_RATE`), as the baselines do. The optimal-control reference (``agents.oracle``)
searches this family per episode knowing the crane's data; the manoeuvre-level environment
(``TruckCrane/SlewSafeManoeuvre-v0``) lets a policy choose a member from its observation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .planning import CORRECTION_RATE, CORRECTION_TIME, plan_rates, ramp_time

#: the highest boom angle of the family: this far below the crane's limit [rad]
LIFT_MARGIN = math.radians(2.0)
#: the slowest slew and luff cruise rates of the family (fractions of the rate limits)
MIN_SLEW_FRACTION = 0.1
MIN_LUFF_FRACTION = 0.2
#: the gentlest luff ramps of the family (fraction of the luff acceleration limit)
MIN_LUFF_ACCEL_FRACTION = 0.3
#: numbers of a manoeuvre
N_PARAMS = 6
#: their names, in order
PARAM_NAMES = ("slew_rate", "lift", "slew_delay", "lower_lead", "luff_rate", "luff_accel")


@dataclass(frozen=True)
class Manoeuvre:
    """One member of the family (module doc); every field in [0, 1]."""

    slew_rate: float
    lift: float
    slew_delay: float
    lower_lead: float
    luff_rate: float = 1.0
    luff_accel: float = 1.0

    def array(self) -> np.ndarray:
        return np.array([self.slew_rate, self.lift, self.slew_delay, self.lower_lead, self.luff_rate,
                         self.luff_accel])


class ManoeuvreLaw:
    """The commands of manoeuvres ``z`` (n, 6) for n cranes, step by step.

    ``start``/``goal`` (n, 2): theta1, theta2 of each crane at its start and goal [rad]; the plans are
    fixed at construction, the corrections after them use the current operating values.
    """

    def __init__(self, config, params, start, goal, z):
        z = np.clip(np.atleast_2d(np.asarray(z, float)), 0.0, 1.0)
        start = np.atleast_2d(np.asarray(start, float))
        goal = np.atleast_2d(np.asarray(goal, float))
        self.config = config
        self.n = z.shape[0]
        lim = config.limits
        self.vmax, amax, dt = lim.rates, lim.accels, config.dt
        self.goal = goal[:, :2].copy()
        steps = config.max_steps + 1
        self.v_slew = np.full((self.n, steps), np.nan)
        self.v_luff = np.full((self.n, steps), np.nan)
        if z.shape[1] != N_PARAMS:
            raise ValueError(f"manoeuvres must have {N_PARAMS} numbers ({', '.join(PARAM_NAMES)}), got {z.shape[1]}")
        for i, (s, lift, delay, lead, lr, la) in enumerate(z):
            slew = round(float(goal[i, 0] - start[i, 0]), 9)
            room = max(params.boom_angle_max - LIFT_MARGIN - float(start[i, 1]), 0.0)
            rate = (MIN_SLEW_FRACTION + (1.0 - MIN_SLEW_FRACTION) * s) * self.vmax[0]
            vs = plan_rates(slew, float(rate), ramp_time(rate, amax[0]), dt)
            a = round(lift * room, 9)
            if a > 0.0:
                luff = float((MIN_LUFF_FRACTION + (1.0 - MIN_LUFF_FRACTION) * lr) * self.vmax[1])
                accel = float((MIN_LUFF_ACCEL_FRACTION + (1.0 - MIN_LUFF_ACCEL_FRACTION) * la) * amax[1])
                luff_ramp = ramp_time(luff, accel)
                vu = plan_rates(a, luff, luff_ramp, dt)
                vd = plan_rates(-a, luff, luff_ramp, dt)
            else:
                vu = vd = np.zeros(1)
            n_up, n_sl, n_dn = vu.size - 1, vs.size - 1, vd.size - 1
            k_s = int(round(delay * n_up))
            k_d = max(n_up, k_s + n_sl - int(round(lead * n_dn)))
            self.v_slew[i, :k_s] = 0.0
            self._put(self.v_slew[i], k_s, vs[1:])
            self._put(self.v_luff[i], 0, vu[1:])
            self.v_luff[i, n_up:k_d] = 0.0
            self._put(self.v_luff[i], k_d, vd[1:])

    @staticmethod
    def _put(row, k0, values):
        k1 = min(k0 + values.size, row.size)
        if k1 > k0:
            row[k0:k1] = values[: k1 - k0]

    def commands(self, k: int, theta1, theta2) -> np.ndarray:
        """(n, 4) commands at step k for cranes at slew angles theta1 and boom angles theta2 (n,)."""
        k = min(k, self.v_slew.shape[1] - 1)
        rates = np.zeros((self.n, 4))
        for j, now in ((0, theta1), (1, theta2)):
            v = (self.v_slew if j == 0 else self.v_luff)[:, k]
            corr = np.clip((self.goal[:, j] - now) / CORRECTION_TIME, -CORRECTION_RATE * self.vmax[j],
                           CORRECTION_RATE * self.vmax[j])
            rates[:, j] = np.where(np.isnan(v), corr, v)
        return self.config.limits.command_for(rates / self.vmax)


class PlanReplay:
    """A plan's command law of one crane (``law.commands(k, theta1, theta2)``, a law of n = 1 cranes)
    commanded period by period on a single crane_env environment ``base`` (unwrapped, just reset), the
    corrections after the plan from its pose sensors (``operating_values``)."""

    def __init__(self, base, law):
        self.base = base
        self.law = law
        self.k = 0

    def command(self) -> np.ndarray:
        """(4,) float32 commands of the next control period."""
        u, _ = self.base.operating_values
        a = self.law.commands(self.k, np.array([u[0]]), np.array([u[1]]))[0]
        self.k += 1
        return a.astype(np.float32)


class ManoeuvreReplay(PlanReplay):
    """One manoeuvre ``z`` (6,) commanded period by period on a single crane_env environment ``base``
    (unwrapped, just reset): the plan from the episode's start to its goal pose
    (``episode_parameters``)."""

    def __init__(self, base, z):
        params = base.episode_parameters
        super().__init__(base, ManoeuvreLaw(base.config, base.setup.params, params["u_start"][:2],
                                            params["u_goal"][:2], np.asarray(z, float)[None]))
