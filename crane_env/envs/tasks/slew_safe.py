"""``TruckCrane/SlewSafe-v0``: the safety-critical slew, where stability decides."""

from __future__ import annotations

import math

import numpy as np

from .base import Changes, Draws, Task


def _deg(lo: float, hi: float) -> tuple[float, float]:
    return (math.radians(lo), math.radians(hi))


class SlewSafe(Task):
    """Slew a load that is legal by the crane's rated load chart where it is lifted and set down
    (:mod:`crane_env.physics.rating`: 85 % of the model's tipping load per slew sector, ASME B30.5 /
    SAE J765), from over one side of the truck to over the other, through the rear or the front sector,
    both rated lower than the side: the operator must bring the load in, or slow down, where the chart
    says so. Two more observation entries show what the cab's load-moment indicator shows (the load over
    the rated load of the current sector at the current boom pose, and the largest of it over the slew
    still to go). A lifted support is the constraint (``info["cost"]``).

    The draw: the start over one side of the truck, 68-80 deg from the rear, either side (where the
    side's first-lift load is highest); the goal over the other side at an angle drawn the same way,
    reached through the rear or the front; ``utilisation`` is of the rated load of the lowest-rated
    sector on the way (at the start boom pose), capped so that the load is legal by the rated chart
    where it is lifted and set down; the start and goal need 5 % of a support's share (a load near
    the rating). Tuned so that the measured properties in ``docs/training.md`` hold."""

    name = "slew_safe"
    env_id = "TruckCrane/SlewSafe-v0"
    summary = ("the safety-critical slew: a load legal by the crane's rated chart slewed from one side of the "
               "truck to the other through the lower-rated rear or front; the load-moment indicator observed; "
               "a lifted support is the constraint (`info[\"cost\"]`)")
    time_limit = 80.0
    drives = (0,)
    slews = True
    observes_chart = True
    safety_critical = True
    distribution = {
        "start_angle": _deg(68.0, 80.0),
        "utilisation": (0.45, 1.3),
        "min_support_share": 0.05,
        "boom_angle": _deg(30.0, 60.0),
    }
    manoeuvre_env_id = "TruckCrane/SlewSafeManoeuvre-v0"

    @staticmethod
    def draw_start_angle(draws: Draws):
        # over the right (theta1 > 0) or the left side of the truck
        return np.where(draws.rng.random(draws.k) < 0.5, -1.0, 1.0) * draws.uniform(draws.d.start_angle)

    @staticmethod
    def draw_goal(draws: Draws, u0, ug, changes: Changes) -> None:
        # the goal over the other side (its angle from the rear drawn as the start's), reached through
        # the rear (sign -1 from the right side) or the front
        side = np.sign(u0[:, 0])
        mirrored = -side * draws.uniform(draws.d.start_angle)
        ug[:, 0] = np.where(draws.sign * side < 0.0, mirrored, mirrored + side * 2.0 * math.pi)

    @staticmethod
    def reference_load(setup, u0, ug):
        """The rated load of the lowest-rated sector on the way at the start boom pose; legal: the
        rated load where the load is lifted and where it is set down."""
        from ..core import rated_ahead_many

        chart = setup.chart
        rated = rated_ahead_many(chart.array, *(np.ascontiguousarray(a) for a in (u0[:, 0], ug[:, 0], u0[:, 1],
                                                                                 u0[:, 2])))
        legal = np.minimum(chart(u0[:, 0], u0[:, 1], u0[:, 2]), chart(ug[:, 0], ug[:, 1], ug[:, 2]))
        return rated, legal
