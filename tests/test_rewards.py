"""Every reward term and every episode end by value, on short scripted episodes.

Expected values come from the env docstring (``TruckCraneEnv``: Rewards, Episode End) and the
documented defaults (rate limits, tolerances), computed here from the operating values with the
rigid-crane kinematics written out by hand: nothing is taken from the env's kernels.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401  (registers the ids)
from crane_env.physics import CraneParams

DT = 0.1
#: distinct weights, so that a term computed with the wrong weight shows
W = {"time_cost": 0.7, "progress_weight": 1.3, "conditional_stability_cost": 7.0, "tip_over_cost": 123.0,
     "success_bonus": 31.0}
#: documented potential scales: slew rate, telescope rate, hoist rate limits (defaults)
SLEW_RATE, TELESCOPE_RATE, HOIST_RATE = 0.25, 0.25, 0.40
RATE_LIMITS = np.array([0.25, 0.06, 0.25, 0.40])
TOL_SLEW, TOL_R, TOL_H, TOL_RATE = math.radians(0.5), 0.10, 0.10, 0.01
# slew over the weak front-left sector while luffing down and telescoping out: one support lifts
# (about 2.4 s), then a second one (tip-over, about 10.9 s)
TIP_OPTIONS = {"utilisation": 0.7, "boom_angle": math.radians(60.0), "boom_length": 12.0,
               "start_angle": math.radians(135.0), "goal_angle": math.radians(145.0)}
TIP_ACTION = np.array([0.0, -1.0, 1.0, 0.0], dtype=np.float32)
P = CraneParams()


def radius(u):
    return P.boom_pivot_x + u[2] * math.cos(u[1])


def hook_height(u):
    return P.bearing_height + P.boom_pivot_z + u[2] * math.sin(u[1]) - u[3]


def potential(u, goal):
    """Phi = -(seconds to go at the slew, telescope and hoist rate limits)."""
    return -(abs(goal[0] - u[0]) / SLEW_RATE + abs(radius(goal) - radius(u)) / TELESCOPE_RATE
             + abs(hook_height(goal) - hook_height(u)) / HOIST_RATE)


def check_terms(info, reward, cls, success):
    assert info["reward_time"] == pytest.approx(-W["time_cost"] * DT, abs=1e-15)
    stab = {0: 0.0, 1: -W["conditional_stability_cost"] * DT, 2: -W["tip_over_cost"]}[cls]
    assert info["reward_stability"] == pytest.approx(stab, abs=1e-15)
    assert info["reward_success"] == (W["success_bonus"] if success else 0.0)
    total = info["reward_time"] + info["reward_progress"] + info["reward_stability"] + info["reward_success"]
    assert reward == pytest.approx(total, rel=1e-14, abs=1e-14)


def test_progress_is_the_potential_difference_in_seconds_to_go():
    env = gym.make("TruckCrane/PickAndPlace-v0", **W)
    _, info = env.reset(seed=3, options={"utilisation": 0.4})
    base = env.unwrapped
    goal = info["u_goal"]
    u0 = base.operating_values[0]
    assert abs(radius(goal) - radius(u0)) > 0.5 and abs(hook_height(goal) - hook_height(u0)) > 0.5
    # every drive moves, toward and away from the goal: all three errors change
    actions = [np.array([0.8, -0.6, 0.5, -0.7])] * 15 + [np.array([-0.9, 0.7, -0.4, 0.9])] * 15
    phi_sum = 0.0
    for a in actions:
        phi0 = potential(base.operating_values[0], goal)
        _, reward, term, trunc, info = env.step(a)
        phi1 = potential(base.operating_values[0], goal)
        assert info["reward_progress"] == pytest.approx(W["progress_weight"] * (phi1 - phi0), rel=1e-9, abs=1e-12)
        check_terms(info, reward, info["stability_class"], False)
        assert info["stability_class"] == 0 and not (term or trunc)
        phi_sum += info["reward_progress"]
    # potential-based: the sum telescopes to the change of Phi over the episode
    phi_end = potential(base.operating_values[0], goal)
    assert phi_sum == pytest.approx(W["progress_weight"] * (phi_end - potential(u0, goal)), rel=1e-9)


def test_conditional_stability_costs_per_second_and_the_tip_over_once_and_ends_the_episode():
    env = gym.make("TruckCrane/Slew-v0", **W)
    env.reset(seed=0, options=TIP_OPTIONS)
    classes = []
    for _ in range(200):
        _, reward, term, trunc, info = env.step(TIP_ACTION)
        cls = info["stability_class"]
        classes.append(cls)
        check_terms(info, reward, cls, False)
        assert info["stability"] == ("stable", "conditionally_stable", "unstable")[cls]
        assert term == (cls == 2) and not trunc and not info["is_success"] and not info["diverged"]
        if term:
            break
    assert classes[-1] == 2 and classes.count(2) == 1
    assert classes.count(1) >= 10 and classes[0] == 0  # the case of one lifted support was reached
    assert info["worst_stability"] == "unstable"


def test_at_the_goal_pose_but_still_moving_is_no_success_then_stopping_there_is():
    env = gym.make("TruckCrane/Slew-v0", slew_angle_range=(0.3, 0.3), **W)
    goal_angle = 0.02
    _, info = env.reset(seed=0, options={"start_angle": 0.0, "goal_angle": goal_angle, "utilisation": 0.5})
    base = env.unwrapped
    limits = base.config.limits
    slow = float(limits.command_for(0.04))  # 0.01 rad/s: 4 times the "stopped" rate of 0.0025 rad/s
    inside_moving = 0
    for _ in range(40):
        _, reward, term, trunc, info = env.step(np.array([slow, 0.0, 0.0, 0.0]))
        u, ud = base.operating_values
        assert abs(ud[0]) > TOL_RATE * RATE_LIMITS[0]
        check_terms(info, reward, 0, False)
        assert not term and not info["is_success"]
        if abs(goal_angle - u[0]) <= TOL_SLEW:
            inside_moving += 1
        if goal_angle - u[0] < 0.0:
            break
    assert inside_moving >= 10  # many periods inside the angle tolerance, all still moving
    # released stick: the slew brakes at 0.1 rad/s^2 and stops within the tolerance
    _, reward, term, trunc, info = env.step(np.zeros(4))
    u, ud = base.operating_values
    assert abs(goal_angle - u[0]) <= TOL_SLEW and np.all(np.abs(ud[:4]) <= TOL_RATE * RATE_LIMITS)
    assert abs(radius(u) - radius(info_goal := base.episode_parameters["u_goal"])) <= TOL_R
    assert abs(hook_height(u) - hook_height(info_goal)) <= TOL_H
    assert term and not trunc and info["is_success"]
    check_terms(info, reward, 0, True)


def test_success_needs_every_error_within_its_tolerance():
    env = gym.make("TruckCrane/Luff-v0", **W)
    _, info = env.reset(seed=1, options={"utilisation": 0.5})
    base = env.unwrapped
    goal = info["u_goal"]
    # drive the boom angle to the goal slowly, braking early; success exactly when the documented
    # conditions hold
    for _ in range(600):
        u, ud = base.operating_values
        e = goal[1] - u[1]
        frac = np.clip(e / 0.5 / RATE_LIMITS[1], -0.3, 0.3)
        _, reward, term, trunc, info = env.step(np.array([0.0, base.config.limits.command_for(frac), 0.0, 0.0]))
        u, ud = base.operating_values
        documented = (abs(goal[0] - u[0]) <= TOL_SLEW and abs(radius(goal) - radius(u)) <= TOL_R
                      and abs(hook_height(goal) - hook_height(u)) <= TOL_H
                      and bool(np.all(np.abs(ud[:4]) <= TOL_RATE * RATE_LIMITS)))
        assert info["is_success"] == documented == term
        check_terms(info, reward, info["stability_class"], documented)
        if term or trunc:
            break
    assert info["is_success"]


def test_time_limit_truncates_at_exactly_its_period():
    env = gym.make("TruckCrane/Hoist-v0", time_limit=1.0, **W)
    env.reset(seed=2)
    for k in range(10):
        _, reward, term, trunc, info = env.step(np.zeros(4))
        assert not term and trunc == (k == 9)
        assert info["time"] == pytest.approx(0.1 * (k + 1), abs=1e-12)
        assert info["reward_progress"] == 0.0  # nothing moves: the potential stays
        check_terms(info, reward, 0, False)
        assert reward == pytest.approx(-W["time_cost"] * DT, abs=1e-15)
    assert info["time"] == pytest.approx(1.0)


def test_diverged_integration_is_a_tip_over_by_value():
    env = gym.make("TruckCrane/Slew-v0", **W)
    env.reset(seed=0)
    env.unwrapped.engine.X[0, 5:9] = [-50.0, 40.0, -50.0, 40.0]  # a violent kick: the state leaves the model
    obs, reward, term, trunc, info = env.step(np.zeros(4))
    assert info["diverged"] and term and not trunc and not info["is_success"]
    assert info["stability_class"] == 2 and info["stability"] == "unstable"
    check_terms(info, reward, 2, False)
    assert info["reward_progress"] == 0.0  # nothing was commanded to move
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
