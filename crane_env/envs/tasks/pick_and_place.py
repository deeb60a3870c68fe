"""``TruckCrane/PickAndPlace-v0``: move the load from one pose to another anywhere around the crane."""

from __future__ import annotations

import math

from .base import Changes, Draws, Task, signed_change


class PickAndPlace(Task):
    """Move the load from one pose (slew angle, radius, hook height) to another one anywhere around the
    crane, using all four rates as the policy sees fit; the goal is drawn as a slew, luff and hoist
    move at the start boom length, so it can be reached with or without telescoping."""

    name = "pick_and_place"
    env_id = "TruckCrane/PickAndPlace-v0"
    summary = "move the load from one pose (slew angle, radius, hook height) to another"
    time_limit = 100.0
    drives = (0, 1, 3)

    @staticmethod
    def draw_start_angle(draws: Draws):
        return draws.rng.uniform(-math.pi, math.pi, size=draws.k)

    @staticmethod
    def draw_goal(draws: Draws, u0, ug, changes: Changes) -> None:
        ug[:, 0] = u0[:, 0] + draws.sign * changes.slew
        ug[:, 1] = signed_change(u0[:, 1], draws.signs[:, 0] * changes.luff, draws.lo[1], draws.hi[1])
        ug[:, 3] = signed_change(u0[:, 3], draws.signs[:, 2] * changes.hoist, draws.lo[3], draws.hi[3])
