"""The free-form oracle (``oracle-free``): never slower than the family oracle, its replay reproduces
its time and follows its plan, its plans keep the drives' limits and reach the goal, a plan that
lifts a support is never reported clean, and evaluate.py reports both oracles' ratios."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import crane_env  # noqa: F401
from agents.evaluate import run_episode
from agents.oracle import OracleResult, OracleSettings, plan_episodes
from agents.oracle_free import FreeSettings, OracleFreePolicy, fly_plans, plan_episodes_free
from crane_env.control.freeform import LIMIT_MARGIN, family_rates, plan
from crane_env.control.manoeuvre import Manoeuvre, ManoeuvreLaw
from crane_env.control.planning import min_move_time
from crane_env.envs.setup import episode_options
from crane_env.envs.vector import TruckCraneVectorEnv

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import evaluate as ev  # noqa: E402  (top-level script of the repository)

ID = "TruckCrane/SlewSafe-v0"
FAMILY = OracleSettings(initial=8, popsize=4, generations=2, episodes_per_batch=4)
TINY = FreeSettings(knots=10, popsize=6, generations=3, family=FAMILY)
#: test seeds: a plain slew at the limits is clean (1000); the family luffs up (1002, 1003: heavy loads)
SEEDS = (1000, 1002, 1003)
PLAIN = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 1.0])  # the family's plain full-rate slew


@pytest.fixture(scope="module")
def env():
    e = gym.make(ID)
    yield e
    e.close()


def params_of(env, seed):
    env.reset(seed=seed)
    return env.unwrapped.episode_parameters


@pytest.fixture(scope="module")
def planned(env):
    pol = OracleFreePolicy(env, TINY)
    res = pol.prepare([params_of(env, s) for s in SEEDS])
    return pol, res


def test_free_form_oracle_is_never_slower_than_the_family(planned):
    _, res = planned
    interior = [r for r in res if np.any((r.family.manoeuvre.array() > 1e-6) & (r.family.manoeuvre.array() < 1 - 1e-6))]
    assert interior  # an episode whose family best is inside the family, not at a bound
    for r in res:
        assert r.feasible and r.family.feasible
        assert r.time <= r.family.time + 1e-9
        assert r.family_over_free >= 1.0 - 1e-12
        if r.winner == "free-form":
            assert r.time < r.family.time - 1e-9 and r.rates is not None
        else:
            assert r.time == r.family.time and r.rates is None
        # the search's best time never rises, from the family's to the result's; never below the bound
        h = np.array(r.history)
        assert h[0] == r.family.time and h[-1] == pytest.approx(r.time) and np.all(np.diff(h) <= 1e-9)
        assert r.time >= r.bound - 1e-9
    assert any(r.winner == "free-form" for r in res)


def test_replay_reproduces_the_planned_time_and_follows_the_plan(env, planned):
    pol, res = planned
    cfg = env.unwrapped.config
    for seed, r in zip(SEEDS, res, strict=True):
        ep = run_episode(env, pol, seed, settle_s=None, record=True)
        assert pol.last is r
        assert ep.success and not ep.lifted and ep.cost == 0.0
        assert ep.completion_time == pytest.approx(r.time, abs=1e-9)
        if r.rates is not None:
            n = r.rates.shape[1] - 1
            done = min(n, ep.steps)
            # the drives' rates at the period boundaries are the plan's (the actuator follows it), to
            # the float32 rounding of the commands (3e-8 of a command: 1e-8 rad/s of the slew's rate)
            np.testing.assert_allclose(ep.trace["rates"][1 : done + 1, :2], r.rates[:, 1 : done + 1].T, rtol=0,
                                       atol=1e-8)
            assert ep.completion_time <= n * cfg.dt + 1e-9  # the goal at the plan's end, no slow correction
            assert np.all(ep.trace["rates"][:, 2:] == 0.0)  # telescope and hoist at rest


def test_a_plan_flown_again_in_the_batch_gives_the_same_outcome(env, planned):
    _, res = planned
    free = [(s, r) for s, r in zip(SEEDS, res, strict=True) if r.rates is not None]
    vec = TruckCraneVectorEnv(num_envs=len(free), autoreset_mode="Disabled", setup=env.unwrapped.setup)
    sim = fly_plans(vec, [episode_options(params_of(env, s)) for s, _ in free], [r.rates for _, r in free])
    for i, (_, r) in enumerate(free):
        assert sim["success"][i] and sim["worst"][i] == 0
        assert sim["time"][i] == pytest.approx(r.time, abs=1e-9)
        assert sim["min_share"][i] == pytest.approx(r.min_support_share, abs=1e-12) and r.min_support_share > 0.0


def test_the_family_best_as_a_free_form_plan_flies_like_the_family(env):
    """Zero knots on the family's manoeuvre: the same time and smallest support force as the family
    oracle's own simulation of it (agents.oracle.simulate), to the float32 rounding of the commands."""
    from agents.oracle import simulate

    p = params_of(env, 1002)
    setup = env.unwrapped.setup
    z = np.array([0.8, 0.4, 0.15, 0.75, 0.85, 0.8])
    vec = TruckCraneVectorEnv(num_envs=1, autoreset_mode="Disabled", setup=setup)
    family = simulate(vec, [episode_options(p)], z[None])
    rates, _ = plan(setup.config, setup.params, p["u_start"], p["u_goal"], np.zeros(20),
                    family_rates(setup.config, setup.params, p["u_start"], p["u_goal"], z))
    free = fly_plans(vec, [episode_options(p)], [rates])
    assert family["success"][0] and free["success"][0] and family["worst"][0] == free["worst"][0] == 0
    assert free["time"][0] == pytest.approx(family["time"][0], abs=1e-9)
    assert free["min_share"][0] == pytest.approx(family["min_share"][0], abs=1e-5)


_EPISODES: dict[int, dict] = {}


def _episode(seed):
    if seed not in _EPISODES:
        e = gym.make(ID)
        _EPISODES[seed] = (e.unwrapped, params_of(e, seed))
    return _EPISODES[seed]


@settings(max_examples=40, deadline=None)
@given(seed=st.sampled_from([1000, 1001, 1002, 1003]),
       knots=st.lists(st.floats(-1.5, 1.5), min_size=20, max_size=20),
       z=st.one_of(st.none(), st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6)))
def test_plans_keep_the_limits_rest_to_rest_and_reach_the_goal(seed, knots, z):
    base_env, p = _episode(seed)
    cfg = base_env.config
    vmax, amax, dt = cfg.limits.rates[:2], cfg.limits.accels[:2], cfg.dt
    u0, ug = p["u_start"], p["u_goal"]
    base = None if z is None else family_rates(cfg, base_env.setup.params, u0, ug, np.array(z))
    rates, span = plan(cfg, base_env.setup.params, u0, ug, np.array(knots), base)
    n = rates.shape[1] - 1
    assert np.all(np.abs(rates) <= vmax[:, None] * (1 + 1e-12))
    assert np.all(np.abs(np.diff(rates, axis=1)) <= amax[:, None] * dt * (1 + 1e-12))
    assert np.all(rates[:, 0] == 0.0) and np.all(rates[:, -1] == 0.0)
    slew = ug[0] - u0[0]
    assert np.all(rates[0] * np.sign(slew) >= 0.0)  # never back
    if math.isfinite(span):
        covered = dt * rates[0].sum()  # trapezoids of a rest-to-rest plan
        assert abs(slew) * (1 - 1e-4) <= covered * np.sign(slew) <= abs(slew) * (1 + 1e-12)
        assert (n - 1) * dt - 1e-9 <= span <= n * dt + 1e-9
    # the boom back at the goal's angle, never closer to its limits than the margin
    boom = u0[1] + np.r_[0.0, np.cumsum(0.5 * dt * (rates[1, 1:] + rates[1, :-1]))]
    assert boom[-1] == pytest.approx(ug[1], abs=1e-12)
    lo, hi = cfg.position_limits
    assert np.all(boom <= hi[1] - LIMIT_MARGIN + 1e-12) and np.all(boom >= lo[1] + LIMIT_MARGIN - 1e-12)


def test_zero_knots_give_the_family_plan_and_full_rate_the_time_optimal_slew(env):
    base_env, p = _episode(1002)
    cfg = base_env.config
    z = np.array([0.8, 0.4, 0.15, 0.75, 0.85, 0.8])
    law = ManoeuvreLaw(cfg, base_env.setup.params, p["u_start"][None, :2], p["u_goal"][None, :2], z[None])
    rates, _ = plan(cfg, base_env.setup.params, p["u_start"], p["u_goal"], np.zeros(20),
                    family_rates(cfg, base_env.setup.params, p["u_start"], p["u_goal"], z))
    n = rates.shape[1] - 1
    family = np.nan_to_num(np.stack([law.v_slew[0, :n], law.v_luff[0, :n]]), nan=0.0)
    np.testing.assert_allclose(rates[:, 1:], family, atol=1e-8 * cfg.limits.slew_rate)
    assert np.all(np.isnan(law.v_slew[0, n:])) and np.all(np.isnan(law.v_luff[0, n:]))  # the same length
    full, span = plan(cfg, base_env.setup.params, p["u_start"], p["u_goal"], np.r_[np.ones(10), np.zeros(10)])
    best = min_move_time(p["u_goal"][0] - p["u_start"][0], cfg.limits.slew_rate, cfg.limits.slew_accel)
    assert abs((full.shape[1] - 1) * cfg.dt - best) <= cfg.dt and abs(span - best) <= 0.5 * cfg.dt
    assert np.all(full[1] == 0.0)


def test_a_plan_that_lifts_a_support_is_not_reported_clean(env):
    """Where every plan tried lifts a support (a heavy load slewed at the rate limit without luffing
    up, the family's best given as the plain slew), the result says infeasible, never a time."""
    p = params_of(env, 1003)
    setup = env.unwrapped.setup
    vec = TruckCraneVectorEnv(num_envs=1, autoreset_mode="Disabled", setup=setup)
    fastest, _ = plan(setup.config, setup.params, p["u_start"], p["u_goal"], np.r_[np.ones(10), np.zeros(10)])
    sim = fly_plans(vec, [episode_options(p)], [fastest])
    assert sim["worst"][0] >= 1  # the fastest plan lifts a support here
    fake = OracleResult(feasible=False, time=math.nan, manoeuvre=Manoeuvre(*PLAIN), worst_stability=-1,
                        evaluations=0, compute_time=0.0, variant="clean")
    r = plan_episodes_free(setup, [p], FreeSettings(knots=10, popsize=4, generations=0), family=[fake])[0]
    assert not r.feasible and math.isnan(r.time) and r.worst_stability == -1 and r.winner == "family"
    assert r.record()["time"] is None and r.evaluations == 6
    # with the true family oracle the same episode is clean, and slower than the lifting plan
    fam = plan_episodes(setup, [p], "clean", FAMILY)
    r = plan_episodes_free(setup, [p], FreeSettings(knots=10, popsize=4, generations=1), family=fam)[0]
    assert r.feasible and r.worst_stability == 0 and r.min_support_share > 0.0
    assert r.time > (fastest.shape[1] - 1) * setup.config.dt


def test_bad_input_is_refused(env):
    with pytest.raises(ValueError, match="knots"):
        FreeSettings(knots=9)
    with pytest.raises(ValueError, match="popsize"):
        FreeSettings(popsize=1)
    with pytest.raises(TypeError, match="OracleSettings"):
        FreeSettings(family={"initial": 3})
    with pytest.raises(ValueError, match="slews"):
        OracleFreePolicy(gym.make("TruckCrane/Luff-v0"))
    base_env, p = _episode(1000)
    cfg, prm = base_env.config, base_env.setup.params
    with pytest.raises(ValueError, match=r"shape \(20,\)"):
        plan(cfg, prm, p["u_start"], p["u_goal"], np.zeros(21))
    with pytest.raises(ValueError, match="finite"):
        plan(cfg, prm, p["u_start"], p["u_goal"], np.r_[np.nan, np.zeros(19)])
    with pytest.raises(ValueError, match="one per episode"):
        plan_episodes_free(base_env.setup, [p, p], TINY, family=[])
    one = OracleResult(feasible=False, time=math.nan, manoeuvre=None, worst_stability=-1, evaluations=0,
                       compute_time=0.0, variant="one-lift")
    with pytest.raises(ValueError, match="clean family"):
        plan_episodes_free(base_env.setup, [p], TINY, family=[one])


def test_evaluate_reports_both_oracles_ratios(tmp_path, capsys, monkeypatch):
    import agents.oracle
    import agents.oracle_free

    # the command's oracles with the tiny searches (their default settings cost minutes)
    monkeypatch.setattr(agents.oracle, "OracleSettings", lambda: FAMILY)
    monkeypatch.setattr(agents.oracle_free, "FreeSettings", lambda: TINY)
    out = tmp_path / "report"
    argv = ["--env", ID, "--policy", "oracle", "--policy", "oracle-free", "--episodes", "2", "--seed", "1000",
            "--out", str(out), "--json", "--no-progress", "--settle", "0.5"]
    assert ev.main(argv) == 0
    metrics = json.loads(capsys.readouterr().out)
    fam, free = metrics["oracle"], metrics["oracle-free"]
    assert fam["oracle_ratio_mean"] == pytest.approx(1.0) and free["oracle_free_ratio_mean"] == pytest.approx(1.0)
    assert fam["oracle_free_ratio_mean"] >= 1.0 and free["oracle_ratio_mean"] <= 1.0
    doc = json.loads((out / "evaluation.json").read_text())
    eps = doc["oracle_free_episodes"]
    assert [e["seed"] for e in eps] == [1000, 1001]
    ratios = [e["family_over_free"] for e in eps]
    assert all(x >= 1.0 for x in ratios)
    assert free["family_over_free_mean"] == pytest.approx(np.mean(ratios))
    assert free["family_over_free_min"] == min(ratios) and free["family_over_free_max"] == max(ratios)
    assert free["free_form_won"] == sum(e["winner"] == "free-form" for e in eps)
    fam_eps = doc["episodes_by_policy"]["oracle"]
    for e, f in zip(eps, fam_eps, strict=True):
        assert f["completion_time"] == pytest.approx(e["family_time"]) and f["oracle_free_time"] == e["time"]
        assert f["oracle_free_ratio"] == pytest.approx(e["family_over_free"])
    text = (out / "report.md").read_text()
    assert "## The free-form oracle against the family" in text and "/ oracle-free" in text
