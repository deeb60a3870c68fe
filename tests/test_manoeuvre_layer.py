"""Tests that fail on the bugs a mutation audit found unnoticed in the manoeuvre and oracle layer: the
plans' signs, ramps and limits against the planning functions; the clean oracle where the fastest
manoeuvre lifts; a batched flight with cranes that tip early beside slow ones, period by period
against single flights; the oracle ratio on a hand-worked example."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401  (registers the ids)
from agents.evaluate import Episode, summarize
from agents.oracle import OracleSettings, plan_episodes, simulate
from crane_env.control.flight import fly
from crane_env.control.manoeuvre import (
    LIFT_MARGIN,
    MIN_LUFF_ACCEL_FRACTION,
    MIN_LUFF_FRACTION,
    MIN_SLEW_FRACTION,
    ManoeuvreLaw,
    ManoeuvreReplay,
)
from crane_env.control.planning import plan_rates, ramp_time
from crane_env.envs import TruckCraneVectorEnv
from crane_env.envs.setup import episode_options

ID = "TruckCrane/SlewSafe-v0"
FULL_RATE = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 1.0])  # the plain slew at the rate limit
TINY = OracleSettings(initial=12, popsize=6, generations=3, episodes_per_batch=4)


@pytest.fixture(scope="module")
def crane():
    env = gym.make(ID)
    _, info = env.reset(seed=1)
    return env.unwrapped, info


@pytest.mark.parametrize("z", [(1.0, 0.0, 0.0, 0.0, 1.0, 1.0), (0.4, 0.7, 0.5, 0.3, 0.6, 0.2),
                               (0.0, 1.0, 1.0, 1.0, 0.0, 0.0)])
def test_the_plans_signs_ramps_and_limits_are_the_planning_functions(crane, z):
    base, info = crane
    cfg, lim, dt = base.config, base.config.limits, base.config.dt
    u0, ug = info["u_start"], info["u_goal"]
    law = ManoeuvreLaw(cfg, base.setup.params, u0[:2], ug[:2], np.array([z]))
    s, lift, delay, lead, lr, la = z
    # the slew: plan_rates over the whole slew at its cruise rate, the ramp of the slew's own limits
    rate = (MIN_SLEW_FRACTION + (1 - MIN_SLEW_FRACTION) * s) * lim.slew_rate
    want = plan_rates(round(float(ug[0] - u0[0]), 9), float(rate), ramp_time(rate, lim.slew_accel), dt)
    v = law.v_slew[0][~np.isnan(law.v_slew[0])]
    # a plan longer than the episode is cut at its horizon (max_steps + 1 periods), never stretched
    whole = want[1:][want[1:] != 0.0]
    np.testing.assert_array_equal(v[v != 0.0], whole[: np.count_nonzero(v)])
    if np.count_nonzero(v) < whole.size:
        assert v.size == cfg.max_steps + 1
    assert np.sign(v[v != 0.0]).tolist() == [np.sign(ug[0] - u0[0])] * int(np.sum(v != 0.0))
    assert np.max(np.abs(np.diff(np.r_[0.0, v]))) <= lim.slew_accel * dt * 1.0001
    # the luff: up first (positive rates), then down by as much, within its rate and acceleration
    vl = law.v_luff[0][~np.isnan(law.v_luff[0])]
    room = max(base.setup.params.boom_angle_max - LIFT_MARGIN - u0[1], 0.0)
    height = round(lift * room, 9)
    if height == 0.0:
        assert np.all(vl == 0.0)
        return
    first = vl[np.nonzero(vl)[0][0]]
    assert first > 0.0  # a luff-up: the load is brought in before the slew
    up, down = vl[vl > 0.0], vl[vl < 0.0]
    luff = (MIN_LUFF_FRACTION + (1 - MIN_LUFF_FRACTION) * lr) * lim.luff_rate
    accel = (MIN_LUFF_ACCEL_FRACTION + (1 - MIN_LUFF_ACCEL_FRACTION) * la) * lim.luff_accel
    plan_up = plan_rates(height, luff, ramp_time(luff, accel), dt)[1:]
    plan_down = plan_rates(-height, luff, ramp_time(luff, accel), dt)[1:]
    np.testing.assert_array_equal(up, plan_up[plan_up > 0.0])
    assert np.sum(up) * dt == pytest.approx(height, rel=1e-9)
    # the luff-down is the luff-up mirrored, cut at the horizon when the slew ends after it
    np.testing.assert_array_equal(down, plan_down[plan_down < 0.0][: down.size])
    if down.size < np.count_nonzero(plan_down):
        assert vl.size == cfg.max_steps + 1
    else:
        assert np.sum(down) * dt == pytest.approx(-height, rel=1e-9)
    assert np.max(np.abs(vl)) <= luff * (1 + 1e-6)
    assert np.max(np.abs(np.diff(np.r_[0.0, vl]))) <= accel * dt * 1.0001
    if down.size:
        assert np.nonzero(vl < 0.0)[0][0] > np.nonzero(vl > 0.0)[0][-1]  # down only after up


def _lifting_episodes(n: int) -> list[dict]:
    """Episodes (reset options) in which the plain full-rate slew lifts a support."""
    vec = TruckCraneVectorEnv(num_envs=16, task="slew_safe", autoreset_mode="Disabled")
    vec.reset(seed=321, options={"utilisation": np.full(16, 0.9)})
    params = vec.episode_parameters
    out = fly(vec, np.tile(FULL_RATE, (16, 1)))
    lifting = np.flatnonzero((out["worst"] >= 1) & (out["worst"] < 2))
    assert lifting.size >= n
    return [{k: v[i] for k, v in params.items()} for i in lifting[:n]]


def test_the_clean_oracle_lifts_nothing_where_the_fastest_manoeuvre_lifts():
    setup = TruckCraneVectorEnv(num_envs=1, task="slew_safe").setup
    episodes = _lifting_episodes(2)
    clean = plan_episodes(setup, episodes, "clean", TINY, seed=0)
    one = plan_episodes(setup, episodes, "one-lift", TINY, seed=0)
    env = gym.make(ID)
    for p, c, o in zip(episodes, clean, one, strict=True):
        if not c.feasible:
            continue
        assert c.worst_stability == 0 and c.min_support_share > 0.0
        # its replay in the single environment lifts nothing
        env.reset(options=episode_options(p))
        replay = ManoeuvreReplay(env.unwrapped, c.manoeuvre.array())
        worst = 0
        while True:
            *_, term, trunc, info = env.step(replay.command())
            worst = max(worst, info["stability_class"])
            if term or trunc:
                break
        assert worst == 0 and info["is_success"] and info["time"] == pytest.approx(c.time)
        # the plain full-rate slew (faster) lifts: the one-lift variant is at least as fast
        plain = simulate(TruckCraneVectorEnv(num_envs=1, autoreset_mode="Disabled", setup=setup),
                         [episode_options(p)], FULL_RATE[None])
        assert plain["worst"][0] == 1 and o.feasible and o.time <= c.time + 1e-9


def test_a_batched_flight_with_early_tip_overs_is_the_single_flights_period_by_period():
    """Heavy cranes that tip early beside slow, clean ones: each crane's outcome in the batch (its
    lifted periods counted until its end, not after) is that of its single flight."""
    n = 6
    vec = TruckCraneVectorEnv(num_envs=n, task="slew_safe", autoreset_mode="Disabled")
    opts = {"utilisation": np.array([1.3, 0.5, 1.3, 0.5, 1.3, 0.5]),
            "boom_angle": np.array([math.radians(30.0), math.radians(50.0)] * 3)}
    vec.reset(seed=77, options=opts)
    params = vec.episode_parameters
    z = np.array([[1.0, 0.0, 0.0, 0.0, 1.0, 1.0], [0.2, 1.0, 1.0, 0.0, 0.3, 0.3]] * 3)
    out = fly(vec, z)
    assert np.any(out["worst"] == 2) and np.any(out["worst"] == 0)  # both kinds are in the batch
    env = gym.make(ID)
    for i in range(n):
        env.reset(options=episode_options({k: v[i] for k, v in params.items()}))
        replay = ManoeuvreReplay(env.unwrapped, z[i])
        lifted, worst, share = 0.0, 0, np.inf
        quarter = (env.unwrapped.setup.params.total_mass - env.unwrapped.setup.params.load_mass
                   + env.unwrapped.episode_parameters["load_mass"]) * env.unwrapped.setup.params.gravity / 4.0
        while True:
            *_, term, trunc, info = env.step(replay.command())
            lifted += info["cost"]
            worst = max(worst, info["stability_class"])
            share = min(share, info["support_forces"].min() / quarter)
            if term or trunc:
                break
        assert out["worst"][i] == worst and out["lifted_periods"][i] == lifted, i
        # (W / 4 worked out here from the masses, in the engine from its own sum: equal to rounding)
        assert out["min_support_share"][i] == pytest.approx(share, rel=1e-7), i
        assert out["success"][i] == info["is_success"]
        if info["is_success"]:
            assert out["time"][i] == info["time"]


def _episode(completion: float | None, oracle: float | None) -> Episode:
    return Episode(index=0, seed=0, success=completion is not None, tipped=False, lifted=False,
                   end_time=completion or 80.0, completion_time=completion, lower_bound=10.0, min_xi=0.001,
                   max_abs_xi4=0.01, steps=100, cond_steps=0, residual_xi4=None, episode_return=0.0,
                   oracle_time=oracle, oracle_free_time=oracle)


def test_the_oracle_ratio_is_averaged_per_episode_by_hand():
    # completions 20 s and 30 s against oracle times 10 s and 30 s: per episode 2.0 and 1.0, mean 1.5
    # (the ratio of the means, 50 / 40 = 1.25, is not it); an unsolved or failed episode is left out
    eps = [_episode(20.0, 10.0), _episode(30.0, 30.0), _episode(None, 12.0), _episode(25.0, None)]
    s = summarize(eps)
    assert s.oracle_ratio_mean == pytest.approx(1.5) and s.oracle_free_ratio_mean == pytest.approx(1.5)
