"""What a task is: the base type of every task family (:class:`Task`).

A task is a type: one class per family (:mod:`crane_env.envs.tasks`), registered by one line of
:mod:`crane_env.envs.registry`. It says what reset draws beyond what every task draws (the start
slew angle and the goal pose), which drives its goal asks to move, what the policy observes beyond the
common observation (the rated chart's load-moment indicator), which reward and termination of the
compiled step apply, its time limit, and the ids it is registered under. Everything else (the crane,
the load and soil draws, the static start state, the physics, the observation) is shared.

The draws go through :class:`Draws` (the environment's ``np_random`` and the distribution); a task's
hooks are called in a fixed order (the start angle after the common quantities, the goal after the
changes of every drive), so a seed fixes the episode.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..config import TaskDistribution


@dataclass
class Draws:
    """What a task's hooks draw from: ``rng`` (the environment's ``np_random``), ``k`` episodes, the
    distribution ``d``, the crane's drawable ranges ``lo``/``hi`` (theta1, theta2, eta1, eta2, inside
    the position limits by a margin), and the common draws (``sign``: a slew direction per episode,
    ``signs``: (k, 3) signs of the luff, telescope and hoist changes)."""

    rng: np.random.Generator
    k: int
    d: TaskDistribution
    lo: np.ndarray
    hi: np.ndarray
    sign: np.ndarray
    signs: np.ndarray

    def uniform(self, bounds) -> np.ndarray:
        """k numbers uniform in ``bounds`` (lo, hi)."""
        return self.rng.uniform(bounds[0], bounds[1], size=self.k)


@dataclass(frozen=True)
class Changes:
    """The drawn size of each drive's move (k,): slew angle [rad], luff [rad], telescope [m], hoist [m]
    (every task draws all four, in this order, so that the draws stay aligned across tasks)."""

    slew: np.ndarray
    luff: np.ndarray
    telescope: np.ndarray
    hoist: np.ndarray


def signed_change(value, change, lo, hi):
    """value + change, flipping the sign of the change where it would leave [lo, hi], then clipped."""
    out = value + change
    bad = (out < lo) | (out > hi)
    out[bad] = value[bad] - change[bad]
    return np.clip(out, lo, hi)


class Task:
    """Base of the task families (module doc). Subclasses set the class attributes and may override
    the hooks; an instance is never needed."""

    #: the task's name (``env.task``, ``TaskDistribution`` defaults, config files)
    name: ClassVar[str]
    #: the Gymnasium id of the step-level environment
    env_id: ClassVar[str]
    #: one line for the environment table (README)
    summary: ClassVar[str]
    #: time limit of an episode [s]
    time_limit: ClassVar[float]
    #: the drives the goal asks to move (indices into theta1, theta2, eta1, eta2): the baselines move these
    drives: ClassVar[tuple[int, ...]]
    #: the goal is a slew angle: the slewing baselines and the oracles plan for it
    slews: ClassVar[bool] = False
    #: the task observes the rated chart's load-moment indicator (two more observation entries,
    #: :data:`crane_env.envs.observation.LMI_LAYOUT`), and its loads are drawn from the rated chart
    observes_chart: ClassVar[bool] = False
    #: a lifted support is the task's constraint: its results are judged by the clean success (no
    #: support ever lifted) and the cost (``info["cost"]``) beside the success and the time
    safety_critical: ClassVar[bool] = False
    #: the compiled step's reward and termination (:data:`crane_env.envs.core.REWARDS`)
    reward: ClassVar[str] = "goal_pose"
    #: ``TaskDistribution`` fields whose default differs for this task
    distribution: ClassVar[Mapping[str, Any]] = {}
    #: the id of a manoeuvre-level environment of this task (one manoeuvre per episode), or None
    manoeuvre_env_id: ClassVar[str | None] = None

    @classmethod
    def default_distribution(cls) -> TaskDistribution:
        """The task's distribution with its defaults (:attr:`distribution`)."""
        return TaskDistribution(**cls.distribution)

    @staticmethod
    def draw_start_angle(draws: Draws) -> np.ndarray:
        """(k,) start slew angles [rad]: uniform in the distribution's ``start_angle``."""
        return draws.uniform(draws.d.start_angle)

    @staticmethod
    def draw_goal(draws: Draws, u0: np.ndarray, ug: np.ndarray, changes: Changes) -> None:
        """Set the goal operating values ``ug`` (k, 6) in place, from the start ``u0`` (a copy of which
        ``ug`` is on entry) and the drawn changes; may draw more from ``draws``."""
        raise NotImplementedError

    @staticmethod
    def reference_load(setup, u0: np.ndarray, ug: np.ndarray) -> tuple[np.ndarray, np.ndarray | float]:
        """(k,) the load [kg] the distribution's ``utilisation`` is a fraction of, and the largest load
        allowed (k,) or ``inf``: the nominal crane's lift-off load (capacity table) at the start and at
        the goal boom pose, whichever is lower."""
        rated = np.minimum(setup.capacity(u0[:, 1], u0[:, 2]), setup.capacity(ug[:, 1], ug[:, 2]))
        return rated, math.inf
