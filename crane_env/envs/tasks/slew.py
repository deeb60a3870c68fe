"""``TruckCrane/Slew-v0``: slew the loaded boom to a goal angle and stop there (the main task)."""

from __future__ import annotations

from .base import Changes, Draws, Task


class Slew(Task):
    """Slew the loaded boom from the start angle (boom over the rear) by 150-210 deg to the goal angle
    and stop there with the load radius and hook height back at their start values, as fast as
    possible, without two supports lifting off. The path crosses the weak front-left (or front-right)
    sector, where the outrigger base is narrowest seen from the load; the policy may luff, telescope
    and hoist on the way (bringing the load in while passing the weak sector is what a good operator
    does)."""

    name = "slew"
    env_id = "TruckCrane/Slew-v0"
    summary = ("slew the loaded boom to a goal angle (150-210 deg away) and stop there with radius and hook "
               "height back at their start values, as fast as possible, without two supports lifting")
    time_limit = 80.0
    drives = (0,)
    slews = True

    @staticmethod
    def draw_goal(draws: Draws, u0, ug, changes: Changes) -> None:
        ug[:, 0] = u0[:, 0] + draws.sign * changes.slew
