"""Baselines and the lower time bound by value, against numbers computed here by hand.

Rates, ramps and shaper impulses are the ones the docstrings of ``agents.baselines`` promise
(0.0675 rad/s with 2 s half-cosine ramps, the actuator limits, ZVD impulse times and amplitudes, the
braking-curve law); the bang-coast-bang time is written out. Only ``dominant_mode`` is taken from
the code for the shaper (its frequency is checked against a simulation in ``test_agents.py``).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401  (registers the ids)
from agents.baselines import (
    BrakingFeedback,
    LimitProfile,
    PaperProfile,
    ShapedLimitProfile,
    dominant_mode,
    lower_bound_time,
)
from crane_env.physics import CraneParams

RATES = np.array([0.25, 0.06, 0.25, 0.40])  # documented actuator limits
ACCELS = np.array([0.10, 0.03, 0.125, 0.30])
DT = 0.1
EASY = {"utilisation": 0.5, "start_angle": 0.0, "goal_angle": math.radians(160.0),
        "bearing_rigidity": 3e7, "ground_stiffness": 2e7}


def rest_to_rest(d, v, a):
    """Time-optimal move over |d| at rate limit v and acceleration limit a."""
    d = abs(d)
    if d == 0.0:
        return 0.0
    if d >= v * v / a:  # reaches the rate limit: accelerate, cruise, brake
        return d / v + v / a
    return 2.0 * math.sqrt(d / a)  # bang-bang


def half_cosine_rate(t, distance, v_max, t_ramp):
    """Rate of the paper's smooth ramp (half-cosine up, cruise, mirrored down) at times t."""
    V = min(v_max, distance / t_ramp)
    tc = max(distance / V - t_ramp, 0.0)
    t = np.asarray(t, float)
    v = np.where(t < t_ramp, 0.5 * V * (1 - np.cos(math.pi * t / t_ramp)), V)
    s = t - t_ramp - tc
    v = np.where(s > 0, V - 0.5 * V * (1 - np.cos(math.pi * np.minimum(s, t_ramp) / t_ramp)), v)
    return np.where((t <= 0) | (s >= t_ramp), 0.0, v)


def planned_rates(n, distance, v_max, t_ramp, amps=(1.0,), times=(0.0,)):
    """Rates after steps 1..n of a plan as the planning docstring describes it: the (shaped) smooth
    ramp sampled at the period boundaries and scaled so that its trapezoids cover the distance."""
    t_end = 2 * t_ramp + max(distance / min(v_max, distance / t_ramp) - t_ramp, 0.0)
    m = int(math.ceil((t_end + times[-1]) / DT)) + 1
    t = DT * np.arange(m + 1)
    v = sum(a * half_cosine_rate(t - ti, distance, v_max, t_ramp) for a, ti in zip(amps, times, strict=True))
    v = v * distance / (DT * np.sum(0.5 * (v[1:] + v[:-1])))
    out = np.zeros(n)
    k = min(n, m)
    out[:k] = v[1 : k + 1]
    return out


def slew_rates(env, policy, options, steps=None):
    """theta1 rate after every step (times dt, 2 dt, ...) of one episode, and the end info."""
    obs, info = env.reset(seed=0, options=options)
    rates = []
    for _ in range(steps or 10**6):
        action, _ = policy.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        rates.append(env.unwrapped.operating_values[1][0])
        if term or trunc:
            break
    return np.array(rates), info


# ------------------------------------------------------------------------------------------------
# the lower bound
# ------------------------------------------------------------------------------------------------
CASES = [
    ("TruckCrane/Slew-v0", {}, 0),
    ("TruckCrane/Luff-v0", {}, 1),
    ("TruckCrane/Telescope-v0", {}, 2),
    ("TruckCrane/Hoist-v0", {}, 3),
    # pick and place: slew, luff and hoist, each of them the slowest once
    ("TruckCrane/PickAndPlace-v0", {"start_angle": 0.0, "goal_angle": 2.5, "boom_angle": 0.8,
                                    "goal_boom_angle": 0.9, "rope_length": 3.0, "goal_rope_length": 4.0}, 0),
    ("TruckCrane/PickAndPlace-v0", {"start_angle": 0.0, "goal_angle": 0.1, "boom_angle": 0.5,
                                    "goal_boom_angle": 0.9, "rope_length": 3.0, "goal_rope_length": 4.0}, 1),
    ("TruckCrane/PickAndPlace-v0", {"start_angle": 0.0, "goal_angle": 0.1, "boom_angle": 0.8,
                                    "goal_boom_angle": 0.85, "rope_length": 3.0, "goal_rope_length": 12.0}, 3),
]


@pytest.mark.parametrize("env_id, options, slowest", CASES)
def test_lower_bound_is_the_slowest_moved_drive_at_its_limits(env_id, options, slowest):
    env = gym.make(env_id)
    times = []
    for seed in range(3):
        obs, info = env.reset(seed=seed, options=dict(options, utilisation=0.5))
        move = info["u_goal"][:4] - info["u_start"][:4]  # the goal is drawn as moves of these drives
        per_drive = [rest_to_rest(move[j], RATES[j], ACCELS[j]) for j in range(4)]
        times.append(per_drive)
        assert lower_bound_time(env, obs) == pytest.approx(max(per_drive), rel=1e-5)
        assert int(np.argmax(per_drive)) == slowest
    if env_id.endswith("PickAndPlace-v0"):  # the other two drives move too
        assert all(np.count_nonzero(t) == 3 for t in times)


def test_lower_bound_on_a_batch_is_per_episode():
    from crane_env.envs import TruckCraneVectorEnv

    venv = TruckCraneVectorEnv(num_envs=3, task="pick_and_place")
    obs, _ = venv.reset(seed=4)
    bounds = lower_bound_time(venv, obs)
    assert bounds.shape == (3,) and len(set(np.round(bounds, 6))) == 3
    for i in range(3):
        assert bounds[i] == pytest.approx(lower_bound_time(venv, obs[i]), rel=1e-12)


# ------------------------------------------------------------------------------------------------
# the profiles
# ------------------------------------------------------------------------------------------------
def test_paper_profile_is_the_papers_half_cosine_slew_at_0_0675_rad_s():
    env = gym.make("TruckCrane/Slew-v0")
    rates, info = slew_rates(env, PaperProfile(env), EASY)
    D = math.radians(160.0)
    t = DT * np.arange(1, rates.size + 1)
    np.testing.assert_allclose(rates, half_cosine_rate(t, D, 0.0675, 2.0), rtol=0, atol=1e-3 * 0.0675)
    np.testing.assert_allclose(rates, planned_rates(rates.size, D, 0.0675, 2.0), rtol=0, atol=1e-6 * 0.0675)
    assert rates.max() == pytest.approx(0.0675, rel=1e-3)
    t_end = D / 0.0675 + 2.0  # two 2 s ramps and the cruise between them
    assert info["is_success"] and info["time"] == pytest.approx(t_end, abs=0.3)


def test_limit_profile_ramps_as_fast_as_the_acceleration_limit_allows():
    env = gym.make("TruckCrane/Slew-v0")
    rates, info = slew_rates(env, LimitProfile(env), EASY)
    T = math.pi * RATES[0] / (2 * ACCELS[0])  # peak acceleration pi V / (2 T) = the limit
    t = DT * np.arange(1, rates.size + 1)
    np.testing.assert_allclose(rates, half_cosine_rate(t, math.radians(160.0), RATES[0], T), rtol=0,
                               atol=3e-3 * RATES[0])
    # exactly: the ramp lengthened by the documented round-off headroom of 1.001
    np.testing.assert_allclose(rates, planned_rates(rates.size, math.radians(160.0), RATES[0], 1.001 * T),
                               rtol=0, atol=1e-6 * RATES[0])
    assert rates.max() == pytest.approx(RATES[0], rel=1e-3)
    peak_accel = np.abs(np.diff(np.r_[0.0, rates])).max() / DT
    assert 0.97 * ACCELS[0] < peak_accel <= ACCELS[0] * (1 + 1e-6)
    assert info["time"] == pytest.approx(math.radians(160.0) / RATES[0] + T, abs=0.3)


@pytest.mark.parametrize("kind", ["zvd", "zv"])
def test_shaped_profile_is_the_limit_profile_through_the_documented_impulses(kind):
    env = gym.make("TruckCrane/Slew-v0")
    obs, info = env.reset(seed=0, options=EASY)
    u0 = info["u_start"]
    f, zeta = dominant_mode(CraneParams(), info["load_mass"], tuple(u0[:4]))
    wd = 2 * math.pi * f * math.sqrt(1 - zeta**2)
    K = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    if kind == "zvd":  # three impulses one damped period long
        amps = np.array([1.0, 2 * K, K * K]) / (1 + K) ** 2
        times = np.array([0.0, math.pi / wd, 2 * math.pi / wd])
    else:  # two impulses half a damped period apart
        amps, times = np.array([1.0, K]) / (1 + K), np.array([0.0, math.pi / wd])
    rates, info = slew_rates(env, ShapedLimitProfile(env, kind), EASY)
    T = math.pi * RATES[0] / (2 * ACCELS[0]) * 1.001  # the limit profile's ramp
    D = math.radians(160.0)
    expected = planned_rates(rates.size, D, RATES[0], T, tuple(amps), tuple(times))
    np.testing.assert_allclose(rates, expected, rtol=0, atol=1e-5 * RATES[0])
    assert info["is_success"]
    assert info["time"] == pytest.approx(D / RATES[0] + T + times[-1], abs=0.3)
    assert rates.max() < RATES[0] * (1 + 1e-6)


def test_braking_feedback_commands_the_documented_braking_curve():
    env = gym.make("TruckCrane/Slew-v0")
    policy = BrakingFeedback(env)
    obs, info = env.reset(seed=0, options=dict(EASY, goal_angle=math.radians(100.0)))
    goal = info["u_goal"][0]
    band = 0.4 * math.radians(0.5)
    seen = set()
    for _ in range(600):
        action, _ = policy.predict(obs)
        e = goal - env.unwrapped.operating_values[0][0]
        v = min(RATES[0], math.sqrt(2 * 0.8 * ACCELS[0] * abs(e)), abs(e) / 0.5)
        if abs(abs(e) - band) > 1e-5:
            expected = 0.0 if abs(e) <= band else math.copysign(0.1 + 0.9 * v / RATES[0], e)
            assert action[0] == pytest.approx(expected, abs=2e-5)
            seen.add("stop" if expected == 0 else ("limit" if v == RATES[0] else
                                                   ("sqrt" if v < abs(e) / 0.5 else "linear")))
        obs, _, term, trunc, info = env.step(action)
        if term or trunc:
            break
    assert info["is_success"] and {"limit", "sqrt", "linear"} <= seen


def test_bring_in_raises_the_boom_just_to_the_target_utilisation_and_lowers_it_after_the_slew():
    from agents.baselines import BringInProfile

    env = gym.make("TruckCrane/Slew-v0")
    policy = BringInProfile(env)  # documented defaults: utilisation 0.65, overlap 60 deg
    obs, info = env.reset(seed=0, options=dict(EASY, utilisation=1.15, goal_angle=math.radians(185.0)))
    th1_0, th2_0 = info["u_start"][0], info["u_start"][1]
    hist = []
    while True:
        action, _ = policy.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        u, ud = env.unwrapped.operating_values
        hist.append((u[0], u[1], ud[0], ud[1], float(obs[33])))
        if term or trunc:
            break
    th1, th2, v1, v2, util = np.array(hist).T
    top = th2.max()
    k_top = int(np.argmax(th2 >= top - 1e-9))
    assert top > th2_0 + math.radians(3.0)
    # raised just far enough: the load-moment indicator reads at most 0.65 at the top, more below it
    assert util[k_top] <= 0.65 + 1e-4
    assert np.all(util[:k_top][th2[:k_top] < top - math.radians(0.5)] > 0.65)
    # the slew has not moved before its start, and has covered the 60 deg of the strong rear sector when
    # the boom is up (within two periods of full-rate slew: 57.8 deg when the boom reaches its top)
    k_start = int(np.argmax(np.abs(v1) > 0))
    assert k_start > 5 and np.all(th1[:k_start] == th1_0)
    assert abs(th1[k_top] - th1_0) == pytest.approx(math.radians(60.0), abs=2 * RATES[0] * DT)
    assert v1.max() == pytest.approx(RATES[0], rel=1e-3) and v2.max() <= RATES[1] * (1 + 1e-9)
    # lowered only once the slew has stopped at the goal, back to the start boom angle
    lowering = v2 < -1e-9
    assert lowering.any() and np.all(np.abs(v1[lowering]) <= 0.01 * RATES[0])
    assert np.all(np.abs(th1[lowering] - th1[-1]) <= math.radians(0.5))
    assert info["is_success"] and th2[-1] == pytest.approx(th2_0, abs=1e-3)
