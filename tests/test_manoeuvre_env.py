"""The manoeuvre-level SlewSafe environment (``TruckCrane/SlewSafeManoeuvre-v0``): the same episodes
as the step-level task, the same outcome when its manoeuvre is replayed there, the batched and the
single path alike, reward terms that add up and penalise what they say, one-line errors."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401  (registers the ids)
from agents.manoeuvre import ManoeuvrePolicy
from crane_env.control.flight import fly
from crane_env.envs.manoeuvre_env import ManoeuvreEnv, ManoeuvreRewards, manoeuvre_of, manoeuvre_reward
from crane_env.envs.registry import ENVIRONMENTS
from crane_env.envs.sb3 import make_sb3_vec_env
from crane_env.envs.setup import episode_options
from crane_env.envs.vector import TruckCraneVectorEnv

ID = "TruckCrane/SlewSafeManoeuvre-v0"
#: full rate at the start radius, no luff (lifts a support on heavy loads) and a slow bring-in
FULL_RATE = np.array([1.0, -1.0, -1.0, -1.0, 1.0, 1.0])
CAREFUL = np.array([-0.2, 1.0, 1.0, -1.0, -0.6, -0.4])


class Constant:
    """A chooser with SB3's predict that always picks one action."""

    def __init__(self, action):
        self.action = np.asarray(action, np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.tile(self.action, (np.asarray(obs).shape[0], 1)), state


def test_registered_and_both_checkers_pass():
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    assert ENVIRONMENTS[ID].step_id == "TruckCrane/SlewSafe-v0" and ENVIRONMENTS[ID].level == "manoeuvre"
    env = gym.make(ID, time_limit=40.0)
    gym_check(env.unwrapped, skip_render_check=True)
    sb3_check(ManoeuvreEnv(time_limit=40.0), warn=True)


def test_reset_draws_the_step_level_episode_of_the_same_seed():
    step_env = gym.make("TruckCrane/SlewSafe-v0")
    env = ManoeuvreEnv()
    for seed in (3, 1000):
        o1, i1 = step_env.reset(seed=seed)
        o2, i2 = env.reset(seed=seed)
        np.testing.assert_array_equal(o1, o2)
        for key in ("load_mass", "bearing_rigidity", "ground_stiffness"):
            assert i1[key] == i2[key] == env.episode_parameters[key]
        for key in ("u_start", "u_goal"):
            np.testing.assert_array_equal(i1[key], i2[key])
        np.testing.assert_array_equal(i1["u_goal"], env.vec.episode_parameters["u_goal"][0])


@pytest.mark.parametrize("action", [FULL_RATE, CAREFUL], ids=["full-rate", "careful"])
def test_the_manoeuvre_replayed_on_the_step_level_task_has_the_same_outcome(action):
    seed = 1003
    env = ManoeuvreEnv()
    env.reset(seed=seed)
    _, reward, terminated, truncated, info = env.step(action)
    assert terminated and not truncated
    step_env = gym.make("TruckCrane/SlewSafe-v0")
    policy = ManoeuvrePolicy(step_env, Constant(action))
    obs, _ = step_env.reset(seed=seed)
    start, cost, worst = True, 0.0, 0
    while True:
        a, _ = policy.predict(obs, episode_start=np.array([start]))
        start = False
        obs, _, term, trunc, step_info = step_env.step(a)
        cost += step_info["cost"]
        worst = max(worst, step_info["stability_class"])
        if term or trunc:
            break
    assert step_info["time"] == info["time"]
    assert bool(step_info["is_success"]) == info["reached_goal"]
    assert worst == info["worst_stability_class"]
    assert cost == info["cost"]
    assert cost * step_env.unwrapped.config.dt == pytest.approx(info["lifted_time"], abs=1e-12)
    np.testing.assert_allclose(policy.manoeuvres[0], np.clip(0.5 + np.asarray(action) / 1.8, 0, 1))


def test_actions_near_the_bounds_give_the_family_bounds_and_the_middle_stays_the_middle():
    from crane_env.envs.manoeuvre_env import ACTION_SATURATION

    assert ACTION_SATURATION == pytest.approx(0.1)
    a = np.array([[-1.0, -0.95, -0.9, 0.0, 0.9, 1.0], [-0.45, 0.45, 0.5, -0.5, 0.89, -0.89]])
    z = manoeuvre_of(a, 2)
    np.testing.assert_array_equal(z[0], [0.0, 0.0, 0.0, 0.5, 1.0, 1.0])
    np.testing.assert_allclose(z[1], [0.25, 0.75, 0.5 + 0.5 / 1.8, 0.5 - 0.5 / 1.8, 0.5 + 0.89 / 1.8,
                                      0.5 - 0.89 / 1.8], rtol=0, atol=1e-15)
    assert 0.0 < z[1, 5] and z[1, 4] < 1.0
    # monotone and inside [0, 1] over the whole action space
    grid = np.linspace(-1, 1, 401)
    zz = manoeuvre_of(np.repeat(grid[:, None], 6, axis=1), len(grid))[:, 0]
    assert np.all(np.diff(zz) >= 0) and zz.min() == 0.0 and zz.max() == 1.0


def test_the_full_rate_slew_lifts_and_pays_for_it_and_the_terms_add_up():
    env = ManoeuvreEnv()
    w = env.weights
    seen_lift = seen_clean = False
    for seed in range(1000, 1030):
        env.reset(seed=seed)
        _, reward, _, _, info = env.step(FULL_RATE)
        terms = {k: v for k, v in info.items() if k.startswith("reward_")}
        assert reward == pytest.approx(sum(terms.values()), abs=1e-12)
        lifted = info["worst_stability_class"] >= 1
        assert info["is_success"] == (info["reached_goal"] and not lifted)
        assert info["cost"] == round(info["cost"]) and info["cost"] * env.config.dt == info["lifted_time"]
        if lifted:
            seen_lift = True
            assert info["lifted_time"] > 0 and info["min_support_share"] <= 0.0
            assert terms["reward_lift"] == pytest.approx(-w.lift_penalty - w.lifted_time_weight * info["lifted_time"])
            assert terms["reward_margin"] == -w.margin_weight
        else:
            assert terms["reward_lift"] == 0.0 and info["lifted_time"] == 0.0
            assert info["min_support_share"] > 0.0
        if info["tipped"]:
            assert terms["reward_tip"] == -w.tip_penalty and terms["reward_failure"] == 0.0
        if info["is_success"]:
            seen_clean = True
            assert terms["reward_time"] == pytest.approx(-w.time_weight * info["time"])
    assert seen_lift and seen_clean  # the task's trade: full rate is clean in some episodes, not all


def test_the_batched_path_flies_exactly_what_single_environments_fly():
    n = 4
    env = ManoeuvreEnv()
    params, singles = [], []
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (n, 6))
    for i in range(n):
        env.reset(seed=2000 + i)
        params.append(episode_options(env.episode_parameters))
        singles.append(env.step(actions[i]))
    vec = TruckCraneVectorEnv(num_envs=n, task="slew_safe", autoreset_mode="Disabled")
    vec.reset(options={k: np.array([p[k] for p in params]) for k in params[0]})
    outcome = fly(vec, manoeuvre_of(actions, n))
    reward, _ = manoeuvre_reward(outcome, ManoeuvreRewards(), vec.config.time_limit)
    for i, (_, r, _, _, info) in enumerate(singles):
        assert reward[i] == r
        assert outcome["time"][i] == info["time"] and outcome["worst"][i] == info["worst_stability_class"]


def test_the_sb3_vec_env_ends_every_episode_and_draws_new_ones():
    venv = make_sb3_vec_env(ID, n_envs=3, seed=7, monitor=False)
    obs = venv.reset()
    venv.step_async(np.zeros((3, 6)))
    new_obs, rewards, dones, infos = venv.step_wait()
    assert dones.all() and rewards.shape == (3,) and np.all(np.isfinite(rewards))
    for i in range(3):
        assert not np.array_equal(infos[i]["terminal_observation"], obs[i])  # the crane at the end
        assert not np.array_equal(new_obs[i], obs[i])  # a new episode
        assert infos[i]["TimeLimit.truncated"] is False


def test_a_finished_crane_of_a_disabled_autoreset_batch_is_not_stepped_again():
    vec = TruckCraneVectorEnv(num_envs=2, task="slew_safe", autoreset_mode="Disabled", time_limit=0.3)
    vec.reset(seed=0)
    for _ in range(3):
        obs, reward, term, trunc, info = vec.step(np.zeros((2, 4)))
    assert trunc.all()
    state = vec.engine.X.copy()
    obs2, reward2, term2, trunc2, info2 = vec.step(np.ones((2, 4)))
    np.testing.assert_array_equal(vec.engine.X, state)
    np.testing.assert_array_equal(obs2, obs)
    np.testing.assert_array_equal(reward2, reward)
    assert (trunc2 == trunc).all() and (info2["time"] == info["time"]).all()
    vec.reset(options={"reset_mask": np.array([True, False])})
    vec.step(np.ones((2, 4)))
    assert not np.array_equal(vec.engine.X[0], state[0]) and np.array_equal(vec.engine.X[1], state[1])


@pytest.mark.parametrize("action,match", [
    (np.zeros(4), r"shape \(6,\)"),
    (np.array([0.0, np.nan, 0.0, 0.0, 0.0, 0.0]), "NaN or inf"),
    ({"slew_rate": 1.0}, "manoeuvre numbers"),
    ("fast", "manoeuvre numbers"),
    ([[0.0, 0.1], [0.2]], "ragged"),
    (np.array(["1"] * 6), "dtype"),
    (np.zeros(6, complex), "dtype"),
    (np.zeros(6, bool), "dtype"),
    (np.zeros(6, "datetime64[s]"), "dtype"),
])
def test_bad_actions_get_one_line_errors_as_in_the_step_level_task(action, match):
    env = ManoeuvreEnv()
    env.reset(seed=0)
    with pytest.raises((ValueError, TypeError), match=match) as e:
        env.step(action)
    assert "\n" not in str(e.value)


def test_bad_arguments_and_order_get_one_line_errors():
    with pytest.raises(RuntimeError, match="reset"):
        ManoeuvreEnv().step(np.zeros(6))
    with pytest.raises(ValueError, match="lift_penalty"):
        ManoeuvreEnv(lift_penalty=-1.0)
    with pytest.raises(ValueError, match="render_mode"):
        ManoeuvreEnv(render_mode="human")
    with pytest.raises(ValueError, match="no manoeuvre-level environment"):
        ManoeuvreEnv(task="slew")
    with pytest.raises(ValueError, match="cannot be changed"):
        make_sb3_vec_env(ID, n_envs=2, task="slew")
    env = ManoeuvreEnv()
    env.reset(seed=0)
    env.step(np.zeros(6))
    with pytest.raises(RuntimeError, match="one manoeuvre"):
        env.step(np.zeros(6))
    with pytest.raises(ValueError, match="manoeuvre-level environment"):
        ManoeuvrePolicy(gym.make("TruckCrane/Slew-v0"), Constant(np.zeros(6)))


def test_a_manoeuvre_level_run_trains_and_is_evaluated_on_the_step_level_task(tmp_path, capsys):
    """train.py on the manoeuvre-level id (the compiled batch, periodic evaluation on the fixed
    validation episodes), then evaluate.py on TruckCrane/SlewSafe-v0: the run's manoeuvres flown step
    by step, its learning curve in the report (Figure 5) and the manoeuvre-level id refused as an
    evaluation env."""
    import json
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    import evaluate as ev
    import train

    cfg = tmp_path / "sac.yml"
    cfg.write_text(f"""{ID}:
  n_timesteps: 32
  policy: MlpPolicy
  n_envs: 4
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_starts: 8
  batch_size: 8
  gamma: 0.0
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[8, 8])"
  env_kwargs: {{time_limit: 30.0}}
""")
    out = tmp_path / "run"
    assert train.main(["--env", ID, "--algo", "sac", "--config", str(cfg), "--out", str(out), "--eval-freq", "16",
                       "--eval-episodes", "4", "--no-progress"]) == 0
    log = np.load(out / "eval" / "evaluations.npz")
    assert list(log["timesteps"]) == [16, 32] and log["results"].shape == (2, 4)
    assert log["successes"].shape == (2, 4)
    capsys.readouterr()
    rep = tmp_path / "rep"
    assert ev.main(["--env", "TruckCrane/SlewSafe-v0", "--policy", str(out), "--policy", "max-rate",
                    "--episodes", "2", "--seed", "1000", "--out", str(rep), "--no-progress",
                    "--env-kwargs", "time_limit:30.0"]) == 0
    doc = json.loads((rep / "evaluation.json").read_text())
    assert "manoeuvre flown step by step" in doc["metrics"]["run"]["source"]
    assert doc["metrics"]["run"]["episodes"] == 2
    text = (rep / "report.md").read_text()
    assert "Figure 5" in text and (rep / "learning_curves.png").stat().st_size > 1000
    assert "| run | 2 | 32 |" in text  # the learning table: two evaluations, the last at step 32
    capsys.readouterr()
    assert ev.main(["--env", ID, "--policy", "max-rate", "--episodes", "1"]) == 2
    assert "evaluate its runs on the step-level task, --env TruckCrane/SlewSafe-v0" in capsys.readouterr().err
    assert ev.main(["--env", "TruckCrane/Slew-v0", "--policy", str(out), "--episodes", "1"]) == 2
    assert f"trained on {ID}" in capsys.readouterr().err


def test_the_seed_table_reports_each_run_and_the_spread(tmp_path, capsys):
    """tools/seed_table.py: one row per run, the mean and min-max over them, ratios to bring-in."""
    import json
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    if str(root / "tools") not in sys.path:
        sys.path.insert(0, str(root / "tools"))
    import seed_table

    def m(clean, time):
        return {"clean_success_rate": clean, "success_rate": 1.0, "tip_over_rate": 0.0, "lift_rate": 1 - clean,
                "completion_time_mean": time, "oracle_ratio_mean": time / 20.0}

    doc = {"metrics": {"a": m(0.9, 20.0), "b": m(0.96, 22.0), "bring-in": m(0.8, 25.0)}}
    (tmp_path / "evaluation.json").write_text(json.dumps(doc))
    assert seed_table.main([str(tmp_path), "--runs", "a", "b"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[2] == "| a | 90 % | 100 % | 0 % | 10 % | 20.0 | 1.00 | 0.80 |"
    assert out[4] == ("| mean of 2 (min-max) | 93 % (90 %-96 %) | 100 % (100 %-100 %) | 0 % (0 %-0 %) | "
                      "7 % (4 %-10 %) | 21.0 (20.0-22.0) | 1.05 (1.00-1.10) | 0.84 (0.80-0.88) |")
    assert seed_table.main([str(tmp_path), "--runs", "c"]) == 2
    err = capsys.readouterr().err
    assert "no policy c in the report" in err and err.count("\n") == 1
