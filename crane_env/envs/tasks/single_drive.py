"""``TruckCrane/Luff-v0``, ``Telescope-v0``, ``Hoist-v0``: the paper's other working operations as
single moves of theta2, eta1 or eta2 to a goal pose."""

from __future__ import annotations

from typing import ClassVar

from .base import Changes, Draws, Task, signed_change


class SingleDrive(Task):
    """Move one drive (``drives[0]``: 1 theta2, 2 eta1, 3 eta2) by its drawn change (``change``: the
    field of :class:`~crane_env.envs.tasks.base.Changes`, its sign drawn) to the goal and stop."""

    change: ClassVar[str]

    @classmethod
    def draw_goal(cls, draws: Draws, u0, ug, changes: Changes) -> None:
        j = cls.drives[0]
        step = draws.signs[:, j - 1] * getattr(changes, cls.change)
        ug[:, j] = signed_change(u0[:, j], step, draws.lo[j], draws.hi[j])


class Luff(SingleDrive):
    """Luff the boom (theta2) up or down by 10-25 deg to the goal boom angle and stop."""

    name, env_id, drives, change = "luff", "TruckCrane/Luff-v0", (1,), "luff"
    summary = "the paper's luffing operation as a single-drive task"
    time_limit = 60.0


class Telescope(SingleDrive):
    """Telescope the boom (eta1) in or out by 2-6 m to the goal boom length and stop."""

    name, env_id, drives, change = "telescope", "TruckCrane/Telescope-v0", (2,), "telescope"
    summary = "the paper's telescoping operation as a single-drive task"
    time_limit = 60.0


class Hoist(SingleDrive):
    """Hoist the load (eta2) up or down by 1-4 m to the goal rope length and stop."""

    name, env_id, drives, change = "hoist", "TruckCrane/Hoist-v0", (3,), "hoist"
    summary = "the paper's load-lifting operation as a single-drive task"
    time_limit = 60.0
