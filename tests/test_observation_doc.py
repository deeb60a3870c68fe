"""Each observation entry against the table in ``TruckCraneEnv``'s docstring.

The physical values come from the crane itself (``state``, ``operating_values``,
``episode_parameters``, ``info``), from ``CraneModel`` for ground deflections and forces and from the
rigid-crane kinematics written out here; the scales are the docstring's numbers typed in again.
Nothing goes through ``decode_observation`` or the layout constants, which share the env's scales.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

import crane_env  # noqa: F401  (registers the ids)
from crane_env.physics import CraneModel, CraneParams

RATE_LIMITS = np.array([0.25, 0.06, 0.25, 0.40])  # documented defaults
SLEW_ACCEL = 0.10
TOL = np.array([math.radians(0.5), 0.10, 0.10])
TOL_RATE = 0.01
P = CraneParams()
# a pick-and-place move that stays within ten goal tolerances of the goal: every fine entry resolves
NEAR = {"utilisation": 0.5, "start_angle": 0.3, "goal_angle": 0.3 + 0.04, "boom_angle": 0.7,
        "goal_boom_angle": 0.704, "boom_length": 11.0, "rope_length": 4.0, "goal_rope_length": 4.3,
        "bearing_rigidity": 2e7, "ground_stiffness": 1.5e7}


def radius(u):
    return P.boom_pivot_x + u[2] * math.cos(u[1])


def hook_height(u):
    return P.bearing_height + P.boom_pivot_z + u[2] * math.sin(u[1]) - u[3]


def lifts_somewhere(load, th2, e1):
    """Does a support of the nominal crane lift at rest at some slew angle (bilateral springs, so the
    static state exists on both sides of lift-off)?"""
    model = CraneModel(P.replace(load_mass=load), contact="bilateral")
    for th1 in np.radians(np.arange(0.0, 360.0, 5.0)):
        u = np.array([th1, th2, e1, 3.0, 0.0, 0.0])
        if model.support_forces(model.static_equilibrium(u), np.zeros(5)).min() < 0:
            return True
    return False


def expected_observation(env, info, time_limit):
    """The 42 entries from the documentation, from the crane's physical state."""
    base = env.unwrapped
    ep = base.episode_parameters
    crane = P.replace(load_mass=ep["load_mass"], bearing_rigidity=ep["bearing_rigidity"],
                      ground_stiffness=ep["ground_stiffness"])
    model = CraneModel(crane)
    x = base.state
    u, ud = base.operating_values
    q, qd = x[:5], x[5:]
    xi = model.ground_deflection(q)
    eps = 1e-7  # xi is linear in d within one contact state: d(xi)/dt along the velocity
    xi_rate = (model.ground_deflection(q + eps * qd) - model.ground_deflection(q - eps * qd)) / (2 * eps)
    forces = model.support_forces(q, qd)
    weight = crane.total_mass * crane.gravity
    goal, start = ep["u_goal"], ep["u_start"]
    e = np.array([goal[0] - u[0], radius(goal) - radius(u), hook_height(goal) - hook_height(u)])
    task = np.array([goal[0] - start[0], radius(goal) - radius(start), hook_height(goal) - hook_height(start)])
    o = np.zeros(42)
    o[0:4] = np.clip(xi / 0.005, -100, 100)
    o[4] = np.clip(q[4] / 0.02, -100, 100)
    o[5:9] = np.clip(xi_rate[:4] / 0.05, -100, 100)
    o[9] = np.clip(qd[4] / 0.1, -100, 100)
    o[10:14] = np.clip(forces / (weight / 4), -100, 100)
    o[14], o[15] = math.sin(u[0]), math.cos(u[0])
    o[16] = u[1]
    o[17], o[18] = u[2] / 10, u[3] / 10
    o[19:23] = ud[:4] / RATE_LIMITS
    o[23] = np.clip(e[0] / math.pi, -100, 100)
    o[24:26] = e[1:] / 10
    o[26], o[27] = radius(u) / 10, hook_height(u) / 10
    o[28] = ep["load_mass"] / 10000
    o[29], o[30], o[31] = task[0] / math.pi, task[1] / 10, task[2] / 10
    o[32] = info["time"] / time_limit
    o[33] = np.nan  # utilisation: checked separately against the lift-off load
    o[34:37] = np.clip(e / TOL, -10, 10)
    o[37] = np.clip((e[0] - ud[0] * abs(ud[0]) / (2 * SLEW_ACCEL)) / TOL[0], -10, 10)
    o[38:42] = np.clip(ud[:4] / (TOL_RATE * RATE_LIMITS), -10, 10)
    return o


def check(obs, expected):
    mask = ~np.isnan(expected)
    np.testing.assert_allclose(obs[mask], expected[mask], rtol=2e-6, atol=2e-6)


def test_every_entry_is_the_documented_scaled_physical_value_near_the_goal():
    env = gym.make("TruckCrane/PickAndPlace-v0")
    obs, info = env.reset(seed=0, options=NEAR)
    check(obs, expected_observation(env, info, 100.0))
    limits = env.unwrapped.config.limits
    resolved = np.zeros(42, bool)
    for k in range(12):
        sign = 1.0 if k < 8 else -1.0
        obs, _, term, trunc, info = env.step(sign * limits.command_for(np.array([0.05, 0.05, 0.05, 0.05])))
        check(obs, expected_observation(env, info, 100.0))
        resolved |= (np.abs(obs) < 9.9) & (obs != 0.0)
        assert not (term or trunc)
    assert resolved[34:42].all()  # every fine entry was seen within its clip, and moving
    assert resolved[19:23].all() and resolved[5:10].any()


def test_every_entry_is_the_documented_scaled_physical_value_mid_slew():
    env = gym.make("TruckCrane/Slew-v0")
    obs, info = env.reset(seed=5)
    check(obs, expected_observation(env, info, 80.0))
    for k in range(30):
        obs, _, _, _, info = env.step(np.array([1.0, 0.6, 0.5, -0.5] if k < 20 else [1.0, -0.6, -0.5, 0.5]))
        check(obs, expected_observation(env, info, 80.0))
    assert np.all(np.abs(obs[34:42]) <= 10.0) and np.abs(obs[34]) == 10.0  # far from the goal: clipped


def test_utilisation_is_the_load_over_the_360_degree_lift_off_load():
    env = gym.make("TruckCrane/Slew-v0")
    for seed, th2, e1 in ((0, math.radians(40.0), 10.0), (1, math.radians(55.0), 13.0)):
        obs, info = env.reset(seed=seed, options={"boom_angle": th2, "boom_length": e1})
        lift_off = info["load_mass"] / float(obs[33])
        # 3 % below the implied lift-off load no support lifts at any slew angle, 3 % above one does
        assert not lifts_somewhere(0.97 * lift_off, th2, e1)
        assert lifts_somewhere(1.03 * lift_off, th2, e1)

