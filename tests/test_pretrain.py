"""Behaviour cloning (agents.pretrain) and the braking-curve demonstrator (agents.baselines)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch

import crane_env  # noqa: F401
from agents.baselines import BrakingFeedback
from agents.evaluate import evaluate
from agents.pretrain import PretrainConfig, actor_parameters, behaviour_clone, collect, value_warmup_callback
from crane_env.envs import make_sb3_vec_env
from crane_env.envs.observation import OBS_SIZE, entry

ERR = entry("goal_error").start

ENV = "TruckCrane/Slew-v0"


def _model(n_envs=8, seed=0, net=(32, 32)):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(make_sb3_vec_env(ENV, n_envs=n_envs, seed=seed), norm_obs=True, norm_reward=True)
    return PPO("MlpPolicy", venv, n_steps=32, batch_size=128, n_epochs=1, seed=seed, device="cpu",
               policy_kwargs=dict(net_arch=list(net), log_std_init=-3.0))


# ------------------------------------------------------------------------------------------------
# the demonstrator
# ------------------------------------------------------------------------------------------------
def test_braking_feedback_reaches_the_goal_fast_and_without_tipping():
    s, recs = evaluate(None, ENV, 6, 0, policy_factory=BrakingFeedback)
    assert s.success_rate == 1.0 and s.tip_over_rate == 0.0
    # within 15 % of the actuator-limited lower bound on every episode
    assert all(r.time <= 1.15 * r.lower_bound + 0.5 for r in recs), [(r.time, r.lower_bound) for r in recs]


def test_braking_feedback_law():
    env = gym.make(ENV)
    pol = BrakingFeedback(env, beta=0.8, approach_time=0.5, stop_fraction=0.4)
    lim = env.unwrapped.config.limits
    tol = env.unwrapped.config.tolerance.slew_angle
    obs = np.zeros((4, OBS_SIZE), dtype=np.float32)
    errors = np.array([math.pi, -0.1, 0.3 * tol, 2e-2])
    obs[:, ERR] = errors / math.pi
    obs[:, entry("theta2").start], obs[:, entry("eta1").start] = 0.7, 1.0  # boom at 40 deg, 10 m
    act, _ = pol.predict(obs)
    assert act[0, 0] == pytest.approx(1.0)  # far: full rate
    rate = math.sqrt(2 * 0.8 * lim.slew_accel * 0.1) / lim.slew_rate  # on the braking curve
    assert act[1, 0] == pytest.approx(-float(lim.command_for(rate)), rel=1e-5)
    assert act[2, 0] == 0.0  # inside the stop band: stick released
    assert act[3, 0] == pytest.approx(float(lim.command_for(2e-2 / 0.5 / lim.slew_rate)), rel=1e-5)  # proportional
    assert np.all(act[:, 1:] == 0.0)  # radius and height at the goal: luff, telescope, hoist held
    one, _ = pol.predict(obs[1])
    assert one.shape == (4,) and one[0] == act[1, 0]
    # a radius error is corrected by luffing (down to reach out), a height error by hoisting
    obs[:, ERR + 1] = 0.05  # 0.5 m short of the goal radius
    act, _ = pol.predict(obs)
    assert np.all(act[:, 1] < -0.1) and np.all(act[:, 2] == 0.0)
    obs[:, ERR + 1] = 0.0
    obs[:, ERR + 2] = 0.05  # 0.5 m below the goal height: haul in the rope
    act, _ = pol.predict(obs)
    assert np.all(act[:, 3] < -0.1) and np.all(act[:, 1] == 0.0)
    # nothing undefined comes out of a degenerate observation
    act, _ = pol.predict(np.zeros(OBS_SIZE, dtype=np.float32))
    assert np.all(np.isfinite(act))


@pytest.mark.parametrize("kwargs", [dict(beta=0.0), dict(beta=1.5), dict(approach_time=0.0),
                                    dict(approach_time=float("nan")), dict(stop_fraction=2.0)])
def test_braking_feedback_bad_arguments(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        BrakingFeedback(gym.make(ENV), **kwargs)


# ------------------------------------------------------------------------------------------------
# configuration
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("data,needle", [
    ({"expert": "nobody"}, "pretrain.expert"),
    ({"episodes": 0}, "pretrain.episodes"),
    ({"episodes": 2.5}, "pretrain.episodes"),
    ({"dagger_rounds": -1}, "pretrain.dagger_rounds"),
    ({"learning_rate": -1e-3}, "pretrain.learning_rate"),
    ({"learning_rate": float("inf")}, "pretrain.learning_rate"),
    ({"epochz": 3}, "unknown pretrain field"),
    ("episodes=3", "must be a mapping"),
])
def test_pretrain_config_refuses_bad_values(data, needle):
    with pytest.raises(ValueError, match=needle):
        PretrainConfig.from_mapping(data)


def test_the_shipped_pretrain_entry_survives_the_run_folder_and_rebuilds_its_demonstrator():
    """ppo.yml's behaviour-cloning callback entry, as train.py stores it in config.yml (YAML) and
    reads it on --resume: the same settings (copied by hand from the file) and the demonstrator
    they name, with its argument, on the environment."""
    import yaml

    from agents.runs import BEHAVIOUR_CLONING, HYPERPARAMS_DIR

    (entry,) = yaml.safe_load((HYPERPARAMS_DIR / "ppo.yml").read_text())[ENV]["callback"]
    stored = yaml.safe_load(yaml.safe_dump(PretrainConfig.from_mapping(entry[BEHAVIOUR_CLONING]).to_dict()))
    cfg = PretrainConfig.from_mapping(stored)
    assert (cfg.expert, cfg.expert_kwargs, cfg.episodes, cfg.dagger_rounds, cfg.dagger_episodes, cfg.epochs,
            cfg.value_warmup_rollouts) == ("feedback", {"beta": 0.6}, 512, 3, 256, 30, 10)
    assert cfg.noise_std.tolist() == [0.0, 0.1, 0.1, 0.1]
    assert (cfg.batch_size, cfg.learning_rate) == (1024, 1e-3)  # the defaults, not in the file
    expert = cfg.make_expert(gym.make(ENV))
    assert isinstance(expert, BrakingFeedback) and expert.name == "feedback"
    assert expert.beta == 0.6
    # a run folder written before the baselines had one name still resumes with its demonstrator
    old = PretrainConfig.from_mapping({**stored, "expert": "braking_feedback"})
    assert isinstance(old.make_expert(gym.make(ENV)), BrakingFeedback)


# ------------------------------------------------------------------------------------------------
# cloning
# ------------------------------------------------------------------------------------------------
def test_behaviour_cloning_copies_the_demonstrator():
    torch.manual_seed(0)
    model = _model()
    expert = BrakingFeedback(gym.make(ENV))
    norm = model.get_vec_normalize_env()
    # held-out demonstrator states (other seeds) to judge the copy on
    test_env = make_sb3_vec_env(ENV, n_envs=4, seed=123)
    obs_test, act_test, _ = collect(test_env, expert, 4)

    def error():
        x = torch.as_tensor(norm.normalize_obs(obs_test))
        with torch.no_grad():
            mean = model.policy.get_distribution(x).distribution.mean.numpy()
        return float(np.mean((mean - act_test) ** 2))

    stats = behaviour_clone(model, expert, PretrainConfig(episodes=24, dagger_rounds=1, dagger_episodes=8, epochs=8),
                            progress=False)
    assert [r["stage"] for r in stats["rounds"]] == ["demonstrator", "dagger 1 (learner before refit)"]
    demo = stats["rounds"][0]
    assert demo["success_rate"] == 1.0 and demo["episodes"] >= 24
    assert stats["rounds"][1]["samples"] > demo["samples"]  # DAgger adds the learner's states
    # the observation statistics come from the demonstrations
    assert norm.obs_rms.count == demo["samples"]
    assert np.all(np.isfinite(norm.obs_rms.mean)) and np.all(norm.obs_rms.var > 0)
    after = error()
    assert after < 0.02, after  # commands within ~0.14 rms of the demonstrator's on unseen episodes
    assert stats["rounds"][-1]["loss"] < 0.02


def test_pretrain_refuses_a_policy_without_a_gaussian_mean():
    from stable_baselines3 import SAC

    model = SAC("MlpPolicy", make_sb3_vec_env(ENV, n_envs=1, seed=0), device="cpu", learning_starts=10)
    with pytest.raises(ValueError, match="actor-critic"):
        behaviour_clone(model, BrakingFeedback(gym.make(ENV)), PretrainConfig(episodes=1), progress=False)


def test_value_warmup_trains_the_critic_and_leaves_the_actor_alone():
    model = _model(n_envs=4)
    rollout = 32 * 4
    actor = [p.detach().clone() for p in actor_parameters(model.policy)]
    critic = model.policy.value_net.weight.detach().clone()
    model.learn(2 * rollout, callback=value_warmup_callback(2))
    assert all(torch.equal(a, p) for a, p in zip(actor, actor_parameters(model.policy), strict=True))
    assert not torch.equal(critic, model.policy.value_net.weight)
    assert all(p.requires_grad for p in model.policy.parameters())  # released at the end
    # past the warm-up the actor learns
    model.learn(rollout, callback=value_warmup_callback(2), reset_num_timesteps=False)
    assert not all(torch.equal(a, p) for a, p in zip(actor, actor_parameters(model.policy), strict=True))


# ------------------------------------------------------------------------------------------------
# the callback of the configs (agents.callbacks.BehaviourCloning, the Zoo's callback: entry)
# ------------------------------------------------------------------------------------------------
def test_the_cloning_callback_clones_once_then_freezes_the_actor_for_its_warmup(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.callbacks import CLONED, BehaviourCloning

    # 10 s episodes: the learner's DAgger episodes, which never stop, end soon
    venv = VecNormalize(make_sb3_vec_env(ENV, n_envs=4, seed=0, time_limit=10.0), norm_obs=True, norm_reward=True)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=128, n_epochs=1, seed=0, device="cpu",
                policy_kwargs=dict(net_arch=[32, 32], log_std_init=-3.0))
    rollout = 32 * 4
    cloned: dict = {}

    class AfterCloning(BaseCallback):  # listed after it: sees the policy as the cloning left it
        def _on_training_start(self):
            cloned["actor"] = [p.detach().clone() for p in actor_parameters(self.model.policy)]
            cloned["critic"] = self.model.policy.value_net.weight.detach().clone()
            batch = self.model.get_env().get_attr("unwrapped")[0]
            cloned["time"] = batch.decode_observation(batch.observations())["time"]

        def _on_step(self):
            return True

    settings = dict(episodes=4, dagger_rounds=1, dagger_episodes=2, epochs=2, value_warmup_rollouts=1)
    cb = BehaviourCloning(progress=False, **settings)
    before = [p.detach().clone() for p in actor_parameters(model.policy)]
    model.learn(rollout, callback=[cb, AfterCloning()])
    assert cb.stats["rounds"][0]["episodes"] >= 4 and getattr(model, CLONED) is True
    assert not all(torch.equal(a, b) for a, b in zip(before, cloned["actor"], strict=True))  # it cloned
    # the rollouts start from freshly reset cranes, not from where the cloning left them
    assert np.all(cloned["time"] == 0.0)
    # the first rollout's update trained the critic alone
    assert all(torch.equal(a, p) for a, p in zip(cloned["actor"], actor_parameters(model.policy), strict=True))
    assert not torch.equal(cloned["critic"], model.policy.value_net.weight)
    # saved and loaded (a checkpoint, rl_zoo3 -i): no second cloning
    model.save(tmp_path / "m.zip")
    again = PPO.load(tmp_path / "m.zip", env=model.get_env(), device="cpu")
    cb2 = BehaviourCloning(progress=False, **settings)
    again.learn(rollout, callback=cb2, reset_num_timesteps=False)
    assert cb2.stats is None and getattr(again, CLONED) is True
    assert not all(torch.equal(a, p) for a, p in zip(cloned["actor"], actor_parameters(again.policy), strict=True))
    with pytest.raises(ValueError, match="unknown pretrain field"):
        BehaviourCloning(epizodes=3)


# ------------------------------------------------------------------------------------------------
# the demonstrations: collected in the compiled batch, cached on disk
# ------------------------------------------------------------------------------------------------
#: a few short episodes (5 s: the demonstrator does not finish, every crane ends at step 50)
FEW = dict(episodes=3, dagger_rounds=1, dagger_episodes=2, epochs=1, value_warmup_rollouts=0, collect_envs=4,
           noise=[0.0, 0.1, 0.1, 0.1])


def _zoo_like_model(seed=0):
    """PPO on what the Zoo trains on: a DummyVecEnv of single cranes made by gymnasium.make."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: Monitor(gym.make(ENV, time_limit=5.0)) for _ in range(2)]))
    return PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=seed, device="cpu",
               policy_kwargs=dict(net_arch=[16, 16]))


def test_demonstrations_are_read_back_from_the_cache_without_stepping_a_crane(tmp_path, monkeypatch, capsys):
    from agents.pretrain import cache_dir, collection_env, demonstrations, env_description
    from crane_env.envs import SB3VecEnv

    monkeypatch.setenv("CRANE_ENV_CACHE", str(tmp_path))
    env = env_description(ENV, {"time_limit": 5.0})
    assert env == {"id": ENV, "kwargs": {"time_limit": 5.0}}  # the task is the id's (registry)
    cfg = PretrainConfig(**FEW)
    venv = collection_env(env, cfg.collect_envs)
    expert = cfg.make_expert(venv.venv)
    obs, act, stats, source = demonstrations(venv, expert, cfg, 0, env=env)
    assert source.startswith("collected, cached in ") and stats["episodes"] >= 3
    (path,) = cache_dir().glob("*.npz")
    assert source.endswith(str(path)) and path.parent == tmp_path / "demos"
    assert obs.shape == (4 * 50, OBS_SIZE) and act.shape == (4 * 50, 4)  # 4 cranes until they end
    # the second collection is the file: the same arrays and statistics, no environment step
    monkeypatch.setattr(SB3VecEnv, "step_wait", lambda self: pytest.fail("stepped the cranes"))
    obs2, act2, stats2, source2 = demonstrations(venv, expert, cfg, 0, env=env)
    assert source2 == f"cache {path}"
    assert np.array_equal(obs2, obs) and np.array_equal(act2, act) and stats2 == stats
    monkeypatch.undo()
    monkeypatch.setenv("CRANE_ENV_CACHE", str(tmp_path))
    # another seed, other arguments of the environment or of the demonstrator: another key
    demonstrations(venv, expert, cfg, 1, env=env)
    other = PretrainConfig(**{**FEW, "expert_kwargs": {"beta": 0.6}})
    demonstrations(venv, other.make_expert(venv.venv), other, 0, env=env)
    assert len(list(cache_dir().glob("*.npz"))) == 3
    # a damaged file is ignored with one line and rewritten with the same data
    path.write_bytes(path.read_bytes()[:100])
    capsys.readouterr()
    obs3, act3, _, source3 = demonstrations(venv, expert, cfg, 0, env=env)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"behaviour cloning: ignoring the demonstration cache file {path} "
                                               "(unreadable"), err
    assert source3.startswith("collected, cached") and np.array_equal(obs3, obs) and np.array_equal(act3, act)
    assert demonstrations(venv, expert, cfg, 0, env=env)[3] == f"cache {path}"
    # CRANE_ENV_CACHE=off: no cache
    monkeypatch.setenv("CRANE_ENV_CACHE", "off")
    assert cache_dir() is None and demonstrations(venv, expert, cfg, 0, env=env)[3] == "collected"


def test_a_zoo_like_dummy_vec_env_clones_in_the_compiled_batch_and_a_cache_hit_clones_alike(tmp_path, monkeypatch):
    """The cloning callback on a DummyVecEnv of single cranes (the Zoo's) collects on crane_env's
    compiled batch of the same id and arguments (its spec); a second cloning reads the demonstrations
    from the cache and leaves the policy exactly as the first."""
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.callbacks import BehaviourCloning

    monkeypatch.setenv("CRANE_ENV_CACHE", str(tmp_path))
    runs = []

    class AfterCloning(BaseCallback):  # listed after it: sees the policy as the cloning left it
        def _on_training_start(self):
            runs[-1]["actor"] = [p.detach().clone() for p in actor_parameters(self.model.policy)]
            runs[-1]["obs_mean"] = self.model.get_vec_normalize_env().obs_rms.mean.copy()

        def _on_step(self):
            return True

    for _ in range(2):
        runs.append({})
        model = _zoo_like_model()
        cb = BehaviourCloning(progress=False, **FEW)
        model.learn(32, callback=[cb, AfterCloning()])
        assert cb.stats["collected_on"] == "4 cranes of SB3VecEnv"
        runs[-1]["stats"] = cb.stats
    first, second = runs
    assert first["stats"]["rounds"][0]["source"].startswith("collected, cached in ")
    assert second["stats"]["rounds"][0]["source"].startswith("cache ")
    assert np.array_equal(first["obs_mean"], second["obs_mean"])
    assert all(torch.equal(a, b) for a, b in zip(first["actor"], second["actor"], strict=True))
    assert [r["loss"] for r in first["stats"]["rounds"]] == [r["loss"] for r in second["stats"]["rounds"]]


def test_the_cloning_callback_finds_the_environment_of_a_vec_env(tmp_path):
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.pretrain import env_description, env_of

    zoo = DummyVecEnv([lambda: gym.make(ENV, time_limit=5.0, observation_noise=0.01)])
    assert env_of(zoo) == {"id": ENV, "kwargs": {"time_limit": 5.0, "observation_noise": 0.01}}
    assert env_of(make_sb3_vec_env(ENV, n_envs=2)) == {"id": ENV, "kwargs": {}}  # gymnasium.make_vec gave its spec
    assert env_description("TruckCrane/SlewSafeManoeuvre-v0") is None  # not a step-level id
    assert env_description("CartPole-v1") is None
    with pytest.raises(ValueError, match="collect_envs"):
        PretrainConfig(collect_envs=0)


@pytest.mark.parametrize("freeze", [False, True])
def test_the_observation_statistics_of_the_demonstrations_can_be_kept_through_ppo(tmp_path, monkeypatch, freeze):
    """With ``freeze_obs_normalization`` the rollouts no longer move VecNormalize's observation statistics
    (the cloned policy's inputs stay as it was cloned on), and the frozen statistics save and load with
    the model's VecNormalize; without it they move."""
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.callbacks import BehaviourCloning

    monkeypatch.setenv("CRANE_ENV_CACHE", "off")
    model = _model(n_envs=4)
    seen = {}

    class AfterCloning(BaseCallback):
        def _on_training_start(self):
            seen["mean"] = self.model.get_vec_normalize_env().obs_rms.mean.copy()

        def _on_step(self):
            return True

    cb = BehaviourCloning(progress=False, **{**FEW, "freeze_obs_normalization": freeze})
    model.learn(3 * 32 * 4, callback=[cb, AfterCloning()])
    norm = model.get_vec_normalize_env()
    assert np.array_equal(norm.obs_rms.mean, seen["mean"]) == freeze
    norm.save(tmp_path / "vecnormalize.pkl")
    loaded = VecNormalize.load(tmp_path / "vecnormalize.pkl", make_sb3_vec_env(ENV, n_envs=1))
    np.testing.assert_array_equal(loaded.obs_rms.mean, norm.obs_rms.mean)
    with pytest.raises(ValueError, match="freeze_obs_normalization"):
        PretrainConfig(freeze_obs_normalization="yes")
