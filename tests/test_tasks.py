"""Tasks are types with one registry: a new task is one class and one registration; the registry feeds
Gymnasium, the baselines, the command lines and the shipped hyperparameter files; the task of an id is
fixed."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import crane_env  # noqa: F401  (registers the ids)
from crane_env.envs import TASKS, Task, TruckCraneEnv, TruckCraneVectorEnv, register_task
from crane_env.envs.registry import BUILTIN_TASKS, ENVIRONMENTS, entry, task_named
from crane_env.envs.tasks import Changes, Draws

HYPERPARAMS = Path(__file__).parents[1] / "agents" / "hyperparams"


class ShortSlew(Task):
    """A small task of one's own: slew 30-60 deg and stop (the whole task is this class)."""

    name = "short_slew_test"
    env_id = "TruckCraneTest/ShortSlew-v0"
    summary = "slew 30-60 deg and stop"
    time_limit = 30.0
    drives = (0,)
    slews = True
    distribution = {"slew_angle": (math.radians(30.0), math.radians(60.0))}

    @staticmethod
    def draw_goal(draws: Draws, u0, ug, changes: Changes) -> None:
        ug[:, 0] = u0[:, 0] + draws.sign * changes.slew


@pytest.fixture(scope="module")
def short_slew():
    register_task(ShortSlew)  # the one registry line
    yield ShortSlew


def test_a_new_task_is_one_class_and_one_registration(short_slew):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gym.make(short_slew.env_id)
    assert env.unwrapped.task == "short_slew_test" and env.unwrapped.config.time_limit == 30.0
    gym_check(env.unwrapped, skip_render_check=True)
    sb3_check(TruckCraneEnv(task="short_slew_test"), warn=True)
    obs, info = env.reset(seed=3)
    slew = abs(info["u_goal"][0] - info["u_start"][0])
    assert math.radians(30.0) <= slew <= math.radians(60.0)
    vec = gym.make_vec(short_slew.env_id, num_envs=3, vectorization_mode="vector_entry_point")
    obs, info = vec.reset(seed=3)
    assert obs.shape == (3, 42) and vec.observation_space.contains(obs)
    d = vec.unwrapped.episode_parameters
    assert np.all(np.abs(d["u_goal"][:, 0] - d["u_start"][:, 0]) <= math.radians(60.0) + 1e-12)
    # the baselines read the task's drives from its type
    from agents.baselines import BASELINES

    policy = BASELINES["max-rate"](env)
    action, _ = policy.predict(env.reset(seed=3)[0])
    assert action[0] != 0.0 and np.all(action[1:] == 0.0)


def test_the_registry_refuses_clashes_and_incomplete_tasks():
    class Clash(ShortSlew):
        name = "slew"

    with pytest.raises(ValueError, match="registered already"):
        register_task(Clash)

    class SameId(ShortSlew):
        name = "other_test"
        env_id = "TruckCrane/Slew-v0"

    with pytest.raises(ValueError, match="registered already"):
        register_task(SameId)

    class BadReward(ShortSlew):
        name = "bad_reward_test"
        env_id = "TruckCraneTest/BadReward-v0"
        reward = "nope"

    with pytest.raises(ValueError, match="reward"):
        register_task(BadReward)
    with pytest.raises(TypeError, match="subclass"):
        register_task(dict)
    with pytest.raises(ValueError, match="registered: slew"):
        task_named("slwe")
    with pytest.raises(ValueError, match="crane_env provides"):
        entry("TruckCrane/Nope-v0")


def test_every_builtin_task_has_its_ids_and_the_manoeuvre_id_its_step_id():
    for task in BUILTIN_TASKS:
        assert TASKS[task.name] is task
        assert ENVIRONMENTS[task.env_id].level == "step" and task.env_id in gym.registry
        if task.manoeuvre_env_id:
            e = ENVIRONMENTS[task.manoeuvre_env_id]
            assert e.level == "manoeuvre" and e.step_id == task.env_id and task.slews
    assert ENVIRONMENTS["TruckCrane/SlewSafeManoeuvre-v0"].step_id == "TruckCrane/SlewSafe-v0"


@pytest.mark.parametrize("make", [
    lambda: gym.make("TruckCrane/SlewSafe-v0", task="slew"),
    lambda: gym.make_vec("TruckCrane/SlewSafe-v0", num_envs=2, vectorization_mode="vector_entry_point",
                         task="slew"),
    lambda: gym.make("TruckCrane/SlewSafeManoeuvre-v0", task="slew"),
])
def test_the_task_of_an_id_cannot_be_changed(make):
    with pytest.raises(ValueError, match="cannot be changed") as e:
        make()
    assert "\n" not in str(e.value)


def test_a_distribution_has_no_task_and_unknown_arguments_are_named():
    with pytest.raises(ValueError, match="no field 'task'"):
        gym.make("TruckCrane/SlewSafe-v0", task_distribution={"task": "slew"})
    for make in (lambda: gym.make("TruckCrane/Slew-v0", load_mass_rang=(1, 2)),
                 lambda: TruckCraneVectorEnv(num_envs=2, load_mass_rang=(1, 2)),
                 lambda: gym.make("TruckCrane/SlewSafeManoeuvre-v0", load_mass_rang=(1, 2))):
        with pytest.raises(TypeError, match="did you mean 'load_mass_range'") as e:
            make()
        assert "\n" not in str(e.value)


def test_one_source_per_quantity_params_fix_a_drawn_quantity_and_a_clash_is_refused():
    from crane_env.physics import CraneParams

    env = TruckCraneEnv(params=CraneParams(bearing_rigidity=2e7, load_mass=4000.0))
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert info["bearing_rigidity"] == 2e7 and info["load_mass"] == 4000.0
    assert env.setup.chart is None and env.setup.params.bearing_rigidity == 2e7
    with pytest.raises(ValueError, match="give one of the two"):
        TruckCraneEnv(params=CraneParams(bearing_rigidity=2e7), bearing_rigidity_range=(1e7, 3e7))
    with pytest.raises(ValueError, match="give one of the two"):
        TruckCraneEnv(params=CraneParams(ground_stiffness=2e7), task_distribution={"ground_stiffness": (1e7, 3e7)})
    with pytest.raises(ValueError, match="give one of the two"):
        TruckCraneEnv(params=CraneParams(load_mass=2e3), utilisation_range=(0.5, 0.6))


def test_the_shipped_hyperparameter_files_name_registered_ids():
    for path in sorted(HYPERPARAMS.rglob("*.yml")):
        ids = yaml.safe_load(path.read_text())
        for env_id in ids:
            assert env_id in ENVIRONMENTS, f"{path.name}: {env_id} is not a registered id"
