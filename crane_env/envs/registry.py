"""The one registry of tasks and environment ids (registered with Gymnasium on ``import crane_env``).

Every task family is a type (:class:`~crane_env.envs.tasks.Task`, one module each in
:mod:`crane_env.envs.tasks`); :data:`BUILTIN_TASKS` lists them, one line a task. Each task gives one
step-level id (``Task.env_id``: actions are the drives' rate commands, every step is a control period;
single environment and ``vector_entry_point``) and, where it has one, a manoeuvre-level id
(``Task.manoeuvre_env_id``: one manoeuvre per episode, :mod:`crane_env.envs.manoeuvre_env`).
Registration, the baselines' drives, the command lines and the shipped hyperparameter files all read
this registry; a task of one's own is registered with :func:`register_task`.

The task of an id is fixed: ``gymnasium.make(id, task=...)`` is refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .tasks import Hoist, Luff, PickAndPlace, Slew, SlewSafe, Task, Telescope

#: the task families shipped with crane_env, one line a task
BUILTIN_TASKS = (Slew, PickAndPlace, Luff, Telescope, Hoist, SlewSafe)
LEVELS = ("step", "manoeuvre")


@dataclass(frozen=True)
class EnvEntry:
    """One registered id: its task and its level (``"step"`` or ``"manoeuvre"``)."""

    id: str
    task: type[Task]
    level: str

    @property
    def step_id(self) -> str:
        """The step-level id of the task: where policies of this id are evaluated."""
        return self.task.env_id


#: registered tasks by name
TASKS: dict[str, type[Task]] = {}
#: registered ids
ENVIRONMENTS: dict[str, EnvEntry] = {}


def register_task(task: type[Task]) -> type[Task]:
    """Add a task type to the registry and register its ids with Gymnasium (returns the task, so it
    serves as a class decorator). A name or an id already taken is refused."""
    from .core import REWARDS

    if not (isinstance(task, type) and issubclass(task, Task)):
        raise TypeError(f"register_task needs a subclass of crane_env.envs.tasks.Task, got {task!r}")
    for attr in ("name", "env_id", "summary", "time_limit", "drives"):
        if not hasattr(task, attr):
            raise TypeError(f"task {task.__name__} has no {attr!r} (see crane_env.envs.tasks.Task)")
    if task.reward not in REWARDS:
        raise ValueError(f"task {task.name!r}: reward = {task.reward!r}; allowed: {', '.join(REWARDS)}")
    if task.manoeuvre_env_id is not None and not task.slews:
        raise ValueError(f"task {task.name!r}: a manoeuvre-level id needs a slewing task (the manoeuvre family "
                         "is a slew)")
    ids = [task.env_id] + ([task.manoeuvre_env_id] if task.manoeuvre_env_id else [])
    if task.name in TASKS and TASKS[task.name] is not task:
        raise ValueError(f"a task named {task.name!r} is registered already ({TASKS[task.name].__name__})")
    for env_id in ids:
        if env_id in ENVIRONMENTS and ENVIRONMENTS[env_id].task is not task:
            raise ValueError(f"the id {env_id!r} is registered already (task {ENVIRONMENTS[env_id].task.name!r})")
    TASKS[task.name] = task
    ENVIRONMENTS[task.env_id] = EnvEntry(task.env_id, task, "step")
    if task.manoeuvre_env_id:
        ENVIRONMENTS[task.manoeuvre_env_id] = EnvEntry(task.manoeuvre_env_id, task, "manoeuvre")
    _register_with_gymnasium(task)
    return task


def task_named(name) -> type[Task]:
    """The registered task ``name``; a one-line error names the registered ones."""
    if not isinstance(name, str) or name not in TASKS:
        raise ValueError(f"task = {name!r}; registered: {', '.join(TASKS)}")
    return TASKS[name]


def entry(env_id) -> EnvEntry:
    """The registered id ``env_id``; a one-line error names the registered ones."""
    if not isinstance(env_id, str) or env_id not in ENVIRONMENTS:
        raise ValueError(f"unknown environment id {env_id!r}; crane_env provides: {', '.join(ENVIRONMENTS)}")
    return ENVIRONMENTS[env_id]


def step_ids() -> list[str]:
    """The step-level ids, in registration order."""
    return [e.id for e in ENVIRONMENTS.values() if e.level == "step"]


class _Maker:
    """Gymnasium entry point of one id: builds the environment of its task and refuses a ``task``
    argument (the task of an id is fixed); ``safety_filter`` (a variant name, ``True`` for the
    deployable one, or a dict of :class:`~crane_env.envs.safety_filter.SafetyFilter`'s arguments) puts
    the environment in the safety filter's wrapper. ``metadata`` is the environment class's (Gymnasium
    reads the render modes from it)."""

    def __init__(self, env_id: str, target: str, task: str):
        self.env_id, self.target, self.task = env_id, target, task

    def _cls(self):
        from importlib import import_module

        module, name = self.target.split(":")
        return getattr(import_module(module), name)

    @property
    def metadata(self) -> dict:
        return self._cls().metadata

    def __call__(self, **kwargs: Any):
        if "task" in kwargs:
            raise ValueError(f"the task of {self.env_id} is {self.task!r} and cannot be changed (task = "
                             f"{kwargs['task']!r}); make the id of the task you want: "
                             f"{', '.join(e for e in ENVIRONMENTS if ENVIRONMENTS[e].level == 'step')}")
        spec = kwargs.pop("safety_filter", None)
        env = self._cls()(task=self.task, **kwargs)
        if spec is None or spec is False:
            return env
        from .safety_filter import filter_arguments, wrap

        return wrap(env, **filter_arguments(spec))

    def __repr__(self) -> str:
        return f"{self.target}(task={self.task!r})"


_ENTRY_POINTS = {
    "step": ("crane_env.envs.crane:TruckCraneEnv", "crane_env.envs.vector:TruckCraneVectorEnv"),
    "manoeuvre": ("crane_env.envs.manoeuvre_env:ManoeuvreEnv", "crane_env.envs.manoeuvre_env:ManoeuvreVectorEnv"),
}


def _register_with_gymnasium(task: type[Task]) -> None:
    import gymnasium as gym

    for env_id, level in ((task.env_id, "step"), (task.manoeuvre_env_id, "manoeuvre")):
        if env_id is None or env_id in gym.registry:
            continue
        single, vector = _ENTRY_POINTS[level]
        gym.register(id=env_id, entry_point=_Maker(env_id, single, task.name),
                     vector_entry_point=_Maker(env_id, vector, task.name))


def register_envs() -> None:
    """Register every built-in task's ids with Gymnasium (single environment and ``vector_entry_point``);
    a second call does nothing. The time limit is the environment's own (``time_limit`` argument,
    truncation inside the environment) so that the single and the batched environment agree; no
    TimeLimit wrapper is registered."""
    for task in BUILTIN_TASKS:
        register_task(task)


#: registered step-level id -> task name (the built-in tasks'; the registry above is the source)
ENV_IDS = {t.env_id: t.name for t in BUILTIN_TASKS}
