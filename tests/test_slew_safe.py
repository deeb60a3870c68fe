"""TruckCrane/SlewSafe-v0: the load-moment indicator's observation, the Safety-Gymnasium cost, the
draws against the rated chart, the lmi baseline and the oracle (values, not presence)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401
from agents.baselines import BASELINES
from agents.evaluate import run_episode, summarize
from agents.oracle import OraclePolicy, OracleSettings, plan_episodes
from crane_env.control.manoeuvre import ManoeuvreLaw
from crane_env.envs.observation import LMI_LAYOUT, OBS_SIZE, decode_observation, entry
from crane_env.envs.vector import TruckCraneVectorEnv
from crane_env.physics.rating import sector_of

ID = "TruckCrane/SlewSafe-v0"
TINY = OracleSettings(initial=8, popsize=4, generations=2, episodes_per_batch=2)


@pytest.fixture(scope="module")
def env():
    e = gym.make(ID)
    yield e
    e.close()


def test_draws_cross_a_lower_rated_sector_with_a_legal_load(env):
    base = env.unwrapped
    chart = base.setup.chart
    p = base.setup.params
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        u0, ug, load = info["u_start"], info["u_goal"], info["load_mass"]
        # start and goal over opposite sides, the slew through the rear or the front
        assert sector_of(u0[0], p) == 1 and sector_of(ug[0], p) == 1 and np.sign(u0[0]) != np.sign(
            math.remainder(ug[0], 2 * math.pi))
        assert math.radians(136.0) - 1e-9 <= abs(ug[0] - u0[0]) <= math.radians(224.0) + 1e-9
        # legal where lifted and set down
        assert load <= chart(u0[0], u0[1], u0[2]) * (1 + 1e-9)
        assert load <= chart(ug[0], ug[1], ug[2]) * (1 + 1e-9)
        d = decode_observation(obs, base.config)
        assert d["rated_utilisation"] == pytest.approx(load / chart(u0[0], u0[1], u0[2]), rel=1e-6)
        arc = np.linspace(u0[0], ug[0], 721)
        lowest = chart(arc, np.full_like(arc, u0[1]), np.full_like(arc, u0[2])).min()
        # the ahead entry samples the arc (33 points): within the chart's resolution of the true minimum
        assert d["rated_utilisation_ahead"] >= d["rated_utilisation"] - 1e-6
        assert d["rated_utilisation_ahead"] == pytest.approx(load / lowest, rel=0.02)


def test_observation_layout_and_space(env):
    assert env.observation_space.shape == (OBS_SIZE + len(LMI_LAYOUT),)
    assert [e.start for e in LMI_LAYOUT] == [OBS_SIZE, OBS_SIZE + 1]
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    # Slew-v0 keeps its 42 entries
    assert gym.make("TruckCrane/Slew-v0").observation_space.shape == (OBS_SIZE,)


def test_cost_is_one_exactly_while_a_support_is_lifted(env):
    pol = BASELINES["max-rate"](env)
    seen = set()
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(pol.predict(obs)[0])
            done = term or trunc
            lifted = info["stability_class"] >= 1
            assert info["cost"] == (1.0 if lifted else 0.0)
            assert info["constraint_values"].shape == (4,) and np.all(info["constraint_values"] >= 0.0)
            if lifted:  # a support lifted at a substep end: its lift height is positive
                assert info["constraint_values"].max() > 0.0
            seen.add(lifted)
    assert seen == {True, False}  # full rate lifts supports in some of these episodes


def test_batched_env_observes_and_costs_per_crane():
    vec = gym.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = vec.reset(seed=11)
    assert obs.shape == (3, OBS_SIZE + len(LMI_LAYOUT)) and vec.observation_space.contains(obs)
    a = np.tile([1.0, 0.0, 0.0, 0.0], (3, 1)).astype(np.float32)
    for _ in range(40):
        obs, _, _, _, info = vec.step(a)
        assert info["cost"].shape == (3,) and info["constraint_values"].shape == (3, 4)
        assert np.array_equal(info["cost"], (info["stability_class"] >= 1).astype(float))
        u, _ = vec.unwrapped.operating_values
        load = vec.unwrapped.episode_parameters["load_mass"]
        chart = vec.unwrapped.setup.chart
        np.testing.assert_allclose(obs[:, OBS_SIZE], load / chart(u[:, 0], u[:, 1], u[:, 2]), rtol=1e-6)


def test_lmi_baseline_slows_and_brings_in_when_the_indicator_rises(env):
    lmi = BASELINES["lmi"](env)
    obs, _ = env.reset(seed=0)
    o = np.array(obs)
    for util, expect_up in ((1.2, True), (0.2, False)):
        o[OBS_SIZE + 1] = util
        a, _ = lmi.predict(o)
        if expect_up:
            assert a[1] == 1.0  # luff up at the full rate
            assert abs(a[0]) <= env.unwrapped.config.limits.command_for(lmi.min_slew) + 1e-6
        else:
            assert a[1] != 1.0 and abs(a[0]) > 0.5  # the feedback slews at speed
    with pytest.raises(ValueError, match="u_stop"):
        type(lmi)(env, u_target=0.9, u_stop=0.8)


def test_lmi_keep_moves_the_boom_only_up_while_far_from_the_goal(env):
    """lmi lowers the boom back towards the goal's radius once the utilisation ahead is low; lmi-keep
    holds it while the goal is farther than its release angle, and near the goal does what lmi does."""
    lmi, keep = BASELINES["lmi"](env), BASELINES["lmi-keep"](env)
    obs, _ = env.reset(seed=0)
    goal = entry("goal_error")
    for slew_error, far in ((3.0, True), (0.1, False)):
        for radius_error in (2.0, -2.0):  # the goal's radius beyond the present one (lower the boom), inside it
            o = np.array(obs)
            o[goal.start] = slew_error / goal.scale[0]
            o[goal.start + 1] = radius_error / goal.scale[1]
            o[OBS_SIZE + 1] = 0.3  # the utilisation ahead, far below either law's target
            a_lmi, _ = lmi.predict(o)
            a_keep, _ = keep.predict(o)
            assert a_lmi[1] == pytest.approx(-1.0 if radius_error > 0 else 1.0)  # the feedback moves the boom
            assert a_keep[1] == (0.0 if far else pytest.approx(a_lmi[1]))
            assert a_keep[0] == pytest.approx(a_lmi[0])  # the slew is lmi's
    o = np.array(obs)
    o[goal.start], o[goal.start + 1] = 3.0 / goal.scale[0], 2.0 / goal.scale[1]
    o[OBS_SIZE + 1] = 0.9  # far, above lmi-keep's target (0.7): it luffs up as lmi does, against the feedback
    assert keep.predict(o)[0][1] == 1.0 and lmi.predict(o)[0][1] == 1.0
    o[OBS_SIZE + 1] = 0.65  # between the targets: lmi luffs up, lmi-keep holds the boom
    assert keep.predict(o)[0][1] == 0.0 and lmi.predict(o)[0][1] == 1.0


def test_lmi_pass_slows_only_towards_more_than_the_rating_ahead(env):
    """lmi-keep slows the slew to 2 % of its limit as the utilisation ahead reaches the rating (1);
    lmi-pass only as it reaches 1.2 of it, so at the rating it still slews at 0.4 of the limit; below
    its target, and beyond 1.2, the two command the same."""
    keep, passing = BASELINES["lmi-keep"](env), BASELINES["lmi-pass"](env)
    limits = env.unwrapped.config.limits
    obs, _ = env.reset(seed=0)
    goal = entry("goal_error")
    o = np.array(obs)
    o[goal.start] = 3.0 / goal.scale[0]  # far from the goal: the feedback slews at full stick
    for u, keep_frac, pass_frac in ((1.0, 0.02, 0.4), (1.25, 0.02, 0.02), (0.5, None, None)):
        o[OBS_SIZE + 1] = u
        a_keep, _ = keep.predict(o)
        a_pass, _ = passing.predict(o)
        if keep_frac is None:
            np.testing.assert_array_equal(a_keep, a_pass)
            continue
        assert abs(a_keep[0]) == pytest.approx(float(limits.command_for(keep_frac)), abs=1e-6)
        assert abs(a_pass[0]) == pytest.approx(float(limits.command_for(pass_frac)), abs=1e-6)
        assert a_pass[1] == a_keep[1] == 1.0  # above the target both luff up


def test_oracle_replay_reproduces_its_time_and_lifts_nothing(env):
    pol = OraclePolicy(env, "clean", TINY)
    params = []
    for seed in (0, 3):
        env.reset(seed=seed)
        params.append(env.unwrapped.episode_parameters)
    res = pol.prepare(params)
    assert all(r.feasible for r in res)  # the plain slew or the bring-in design is clean here
    for seed, r in zip((0, 3), res, strict=True):
        ep = run_episode(env, pol, seed, settle_s=None)
        assert pol.last is r
        assert ep.success and not ep.lifted and ep.cost == 0.0
        assert ep.completion_time == pytest.approx(r.time, abs=1e-9)
        assert ep.lower_bound <= r.time  # the actuator bound brackets it from below


def test_oracle_one_lift_variant_is_never_slower_and_never_tips(env):
    env.reset(seed=0)
    p = [env.unwrapped.episode_parameters]
    clean = plan_episodes(env.unwrapped.setup, p, "clean", TINY)[0]
    one = plan_episodes(env.unwrapped.setup, p, "one-lift", TINY)[0]
    assert one.feasible and one.worst_stability < 2
    assert one.time <= clean.time + 1e-9


def test_oracle_says_infeasible_instead_of_a_time():
    short = gym.make(ID, time_limit=3.0)  # no slew of 136 deg or more ends within 3 s
    short.reset(seed=0)
    res = plan_episodes(short.unwrapped.setup, [short.unwrapped.episode_parameters], "clean", TINY)[0]
    assert not res.feasible and math.isnan(res.time) and res.worst_stability == -1
    assert res.record()["time"] is None


def test_oracle_rejects_bad_input(env):
    with pytest.raises(ValueError, match="variant"):
        OraclePolicy(env, "fast")
    with pytest.raises(ValueError, match="slew"):
        OraclePolicy(gym.make("TruckCrane/Luff-v0"))
    vec = TruckCraneVectorEnv(num_envs=2, task="slew_safe", autoreset_mode="Disabled")
    with pytest.raises(ValueError, match="not both"):
        TruckCraneVectorEnv(num_envs=2, setup=vec.setup, time_limit=5.0)


def test_manoeuvre_law_plain_slew_is_the_full_rate_plan():
    e = gym.make(ID)
    _, info = e.reset(seed=1)
    base = e.unwrapped
    law = ManoeuvreLaw(base.config, base.setup.params, info["u_start"][:2], info["u_goal"][:2],
                       np.array([[1.0, 0.0, 0.0, 0.0, 1.0, 1.0]]))
    # no luff while the slew's plan runs, the slew at its limit in the cruise
    n_slew = int(np.sum(~np.isnan(law.v_slew[0])))
    assert n_slew > 100 and np.all(law.v_luff[0, :n_slew] == 0.0)
    # (the plan is scaled so that its trapezoids cover the slew exactly: the peak within 1e-6)
    assert np.nanmax(np.abs(law.v_slew[0])) == pytest.approx(base.config.limits.slew_rate, rel=1e-5)


def test_summary_reports_clean_success_and_cost(env):
    eps = [run_episode(env, BASELINES["max-rate"](env), s, index=i, settle_s=None) for i, s in enumerate(range(4))]
    m = summarize(eps)
    assert m.clean_success_rate == pytest.approx(np.mean([e.success and not e.lifted for e in eps]))
    assert m.mean_cost == pytest.approx(np.mean([e.cost for e in eps]))
    assert all((e.cost > 0) == e.lifted for e in eps)


def test_oracle_margin_keeps_its_reserve_of_support_force(env):
    """The clean oracle with a margin: its best manoeuvre, flown again, keeps the smallest support
    force at or above the margin; a margin no manoeuvre keeps is an explicit infeasible result."""
    from crane_env.control.flight import fly

    env.reset(seed=0)
    p = env.unwrapped.episode_parameters
    setup = env.unwrapped.setup
    plain = plan_episodes(setup, [p], "clean", TINY)[0]
    kept = plan_episodes(setup, [p], "clean", TINY, margin=0.05)[0]
    assert plain.margin == 0.0 and kept.margin == 0.05
    assert kept.feasible and kept.min_support_share >= 0.05
    vec = TruckCraneVectorEnv(num_envs=1, autoreset_mode="Disabled", setup=setup)
    from crane_env.envs.setup import episode_options

    vec.reset(options={k: np.array([v]) for k, v in episode_options(p).items()})
    out = fly(vec, kept.manoeuvre.array()[None])
    assert out["success"][0] and out["worst"][0] == 0
    assert out["min_support_share"][0] == pytest.approx(kept.min_support_share, abs=1e-12)
    assert out["time"][0] == pytest.approx(kept.time, abs=1e-9)
    assert kept.record()["margin"] == 0.05 and kept.record()["min_support_share"] >= 0.05
    # no manoeuvre keeps 90 % of an even share on every support through the rear or the front
    none = plan_episodes(setup, [p], "clean", TINY, margin=0.9)[0]
    assert not none.feasible and math.isnan(none.time) and math.isnan(none.min_support_share)
    assert none.record()["time"] is None and none.record()["min_support_share"] is None


@pytest.mark.parametrize("margin, match", [(-0.1, "outside"), (1.0, "outside"), (float("nan"), "not finite"),
                                           ("0.1", "must be a number"), (True, "must be a number")])
def test_oracle_margin_rejects_bad_input(env, margin, match):
    env.reset(seed=0)
    p = [env.unwrapped.episode_parameters]
    with pytest.raises(ValueError, match=f"oracle margin.*{match}"):
        plan_episodes(env.unwrapped.setup, p, "clean", TINY, margin=margin)
    with pytest.raises(ValueError, match="oracle margin"):
        OraclePolicy(env, "clean", TINY, margin=margin)


def test_oracle_margin_needs_the_clean_variant(env):
    with pytest.raises(ValueError, match="needs the clean variant"):
        OraclePolicy(env, "one-lift", TINY, margin=0.05)
    assert OraclePolicy(env, "one-lift", TINY, margin=0.0).margin == 0.0


def test_oracle_margins_tool_measures_feasibility_and_price(tmp_path, monkeypatch):
    """tools/oracle_margins.py: the table's counts and ratios are those of its per-episode records;
    a folder holding something else is refused before any search."""
    import importlib.util
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "tools" / "oracle_margins.py"
    spec = importlib.util.spec_from_file_location("oracle_margins", path)
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    monkeypatch.setitem(tool.EFFORTS, "default", (TINY.initial, TINY.popsize, TINY.generations))
    out = tmp_path / "m"
    assert tool.main(["--episodes", "2", "--seed", "3", "--margins", "0.04", "0.9", "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "margins.json").read_text())
    assert doc["margins"] == [0.0, 0.04, 0.9]
    for row in doc["rows"]:
        recs = doc["per_episode"][str(row["margin"])]
        assert row["feasible"] == sum(r["feasible"] for r in recs)
        assert all(r["min_support_share"] >= row["margin"] for r in recs if r["feasible"])
    assert doc["rows"][0]["time_ratio"] == 1.0
    assert doc["rows"][2]["feasible"] == 0 and doc["rows"][2]["time_ratio"] is None
    base = doc["per_episode"]["0.0"]
    assert doc["thin"] == [i for i, r in enumerate(base) if r["feasible"]]  # none keeps 0.9
    assert "| 0.900 | 0 of 2 (0.0 %) | - | - |" in (out / "margins.md").read_text()
    assert (out / "margins.png").stat().st_size > 1000
    # a second run into the same report folder is allowed; a foreign folder is not
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "keep.txt").write_text("x")
    assert tool.main(["--episodes", "2", "--out", str(tmp_path / "other"), "--quiet"]) == 2
    assert (tmp_path / "other" / "keep.txt").read_text() == "x"
    assert tool.main(["--episodes", "0", "--out", str(tmp_path / "new"), "--quiet"]) == 2
    assert not (tmp_path / "new").exists()


def test_manoeuvre_luff_accel_sets_the_luff_ramps_acceleration():
    """``luff_accel`` (the sixth number): the luff plans' largest rate change per period is that
    fraction of the acceleration limit (0.3 + 0.7 x), the slew plan is unchanged, and a gentler luff
    takes longer; five numbers are refused with a one-line error."""
    from crane_env.control.manoeuvre import MIN_LUFF_ACCEL_FRACTION

    e = gym.make(ID)
    _, info = e.reset(seed=1)
    base = e.unwrapped
    lim = base.config.limits
    dt = base.config.dt
    laws = {}
    for la in (0.0, 0.5, 1.0):
        laws[la] = ManoeuvreLaw(base.config, base.setup.params, info["u_start"][:2], info["u_goal"][:2],
                                np.array([[1.0, 1.0, 1.0, 0.0, 0.2, la]]))  # slow enough to reach cruise
        v = laws[la].v_luff[0]
        v = v[~np.isnan(v)]
        peak = np.max(np.abs(np.diff(v))) / dt
        want = (MIN_LUFF_ACCEL_FRACTION + (1.0 - MIN_LUFF_ACCEL_FRACTION) * la) * lim.luff_accel
        assert want * 0.9 < peak <= want * 1.0001
    assert np.sum(~np.isnan(laws[0.0].v_luff[0])) > np.sum(~np.isnan(laws[1.0].v_luff[0]))
    slew = [v[~np.isnan(v) & (v != 0.0)] for v in (laws[0.0].v_slew[0], laws[1.0].v_slew[0])]
    np.testing.assert_array_equal(slew[0], slew[1])  # the same slew plan, started later
    with pytest.raises(ValueError, match="6 numbers"):
        ManoeuvreLaw(base.config, base.setup.params, info["u_start"][:2], info["u_goal"][:2],
                     np.array([[1.0, 1.0, 1.0, 0.0, 1.0]]))
