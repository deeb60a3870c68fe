"""The Lagrangian learner (agents/lagrangian.py): the dual step on a scripted cost (exact numbers), the
reward the learner sees, episode costs kept per environment across autoresets, what is logged, the
multiplier saved with the model and taken back by a resumed run, and the shipped
``TruckCrane/SlewSafe-v0`` entry in a tiny train.py run and a tiny RL Zoo run.

The scripted environment's costs and episode ends are fixed, so every multiplier below is known by
hand: budget 1, start 0.5, step size 0.1.
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import train  # noqa: E402  (top-level script of the repository)
from agents import callbacks, runs  # noqa: E402
from agents.io import UserError  # noqa: E402
from agents.lagrangian import STATE_ATTR, LagrangianCallback, LagrangianVecEnv  # noqa: E402

ENV = "TruckCrane/SlewSafe-v0"


class Scripted(VecEnv):
    """Environments whose rewards, costs and episode ends are functions of the global step ``g``
    (counted from creation, not reset) and the environment ``i``: episodes of ``lengths[i]`` steps
    that terminate (no time-out, so PPO stores the rewards unchanged), ``info["cost"] = cost(g, i)``,
    reward ``reward(g, i)``, and ``worst_stability`` "unstable" at the end of an episode for which
    ``tip(g, i)``."""

    def __init__(self, lengths, cost, reward=lambda g, i: 1.0 + i + 0.25 * g, tip=lambda g, i: False, extra=None):
        n = len(lengths)
        box = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        super().__init__(n, box, box)
        self.lengths, self.cost, self.reward, self.tip, self.extra = list(lengths), cost, reward, tip, extra or {}
        self.g, self.t = 0, np.zeros(n, int)

    def reset(self):
        self.t[:] = 0
        return np.zeros((self.num_envs, 1), np.float32)

    def step_async(self, actions):
        pass

    def step_wait(self):
        g = self.g
        self.t += 1
        dones = self.t >= np.array(self.lengths)
        infos = []
        for i in range(self.num_envs):
            info = {"cost": self.cost(g, i), "stability": "stable", "worst_stability": "stable", **self.extra}
            if dones[i]:
                info["terminal_observation"] = np.full(1, float(self.t[i]), np.float32)
                if self.tip(g, i):
                    info["stability"] = info["worst_stability"] = "unstable"
                self.t[i] = 0
            infos.append(info)
        rewards = np.array([self.reward(g, i) for i in range(self.num_envs)], np.float32)
        self.g += 1
        return self.t[:, None].astype(np.float32), rewards, dones, infos

    def close(self):
        pass

    def get_attr(self, attr_name, indices=None):
        return [getattr(self, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name, value, indices=None):
        setattr(self, attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return [getattr(self, method_name)(*args, **kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(self._get_indices(indices))


def _phase_cost(g, i):
    """Rollouts 0 and 1 (global steps 0-7): env 0 costs 1 per step, env 1 0.5 (episodes of 4 steps: 4
    and 2, mean 3); nothing afterwards."""
    return (1.0 if i == 0 else 0.5) if g < 8 else 0.0


#: lam after each of 12 rollouts: +0.1 * (3 - 1) twice, then -0.1 * (0 - 1)... down to 0 and held there
LAMBDAS = [0.7, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.0, 0.0]


class RolloutRewards(BaseCallback):
    """At every rollout end (before the dual step, which comes after it in the list): the rewards PPO
    stored, the multiplier they were computed with, and the costs the script gave."""

    def __init__(self):
        super().__init__()
        self.seen = []

    def _on_rollout_end(self):
        from agents.lagrangian import find_lagrangian

        self.seen.append((self.model.rollout_buffer.rewards.copy(), find_lagrangian(self.training_env).multiplier))

    def _on_step(self):
        return True


def _ppo(venv, tmp_path=None):
    model = PPO("MlpPolicy", venv, n_steps=4, batch_size=8, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [4]})
    if tmp_path is not None:
        model.set_logger(configure(str(tmp_path), ["csv"]))
    return model


def _csv(folder: Path) -> list[dict[str, str]]:
    with open(folder / "progress.csv", newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("rescale", [True, False])
def test_the_multiplier_rises_above_the_budget_falls_below_it_to_zero_and_the_learner_sees_r_minus_lambda_c(
        tmp_path, rescale):
    venv = LagrangianVecEnv(Scripted([4, 4], _phase_cost), cost_limit=1.0, multiplier_init=0.5, multiplier_lr=0.1,
                            rescale=rescale)
    model = _ppo(venv, tmp_path)
    seen = RolloutRewards()
    model.learn(12 * 4 * 2, callback=CallbackList([seen, LagrangianCallback()]))
    assert venv.multiplier == pytest.approx(0.0, abs=1e-12) and venv.multiplier >= 0.0
    rows = _csv(tmp_path)
    assert [float(r["lagrangian/multiplier"]) for r in rows] == pytest.approx(LAMBDAS, abs=1e-12)
    assert all(float(r["lagrangian/multiplier"]) >= 0.0 for r in rows)
    assert [float(r["lagrangian/episode_cost"]) for r in rows] == [3.0, 3.0] + [0.0] * 10
    # the rewards of rollout k were computed with the multiplier of rollout k (0.5, then LAMBDAS)
    for k, (stored, lam) in enumerate(seen.seen):
        assert lam == pytest.approx(([0.5] + LAMBDAS)[k], abs=1e-12)
        g = 4 * k + np.arange(4)[:, None]
        i = np.arange(2)[None, :]
        r = 1.0 + i + 0.25 * g
        c = np.vectorize(_phase_cost)(g, i)
        want = (r - lam * c) / (1.0 + lam) if rescale else r - lam * c
        np.testing.assert_allclose(stored, want, rtol=1e-6)
    assert seen.seen[0][0][0, 0] == pytest.approx((1.0 - 0.5) / 1.5 if rescale else 0.5)  # by hand: g 0, env 0


def test_the_training_totals_are_logged(tmp_path):
    """Tip-overs (env 0's first two episodes end unstable), lifted periods summed over training, the
    cost rate (total cost over total steps) and the budget reach SB3's logger."""
    venv = LagrangianVecEnv(Scripted([4, 4], _phase_cost, tip=lambda g, i: i == 0 and g < 8), cost_limit=1.0,
                            multiplier_init=0.5, multiplier_lr=0.1)
    model = _ppo(venv, tmp_path)
    model.learn(3 * 4 * 2, callback=LagrangianCallback())
    rows = _csv(tmp_path)
    get = lambda key: [float(r[key]) for r in rows]  # noqa: E731
    assert get("lagrangian/total_cost") == [6.0, 12.0, 12.0]
    assert get("lagrangian/total_tipovers") == [1.0, 2.0, 2.0]
    assert get("lagrangian/total_episodes") == [2.0, 4.0, 6.0]
    assert get("lagrangian/cost_rate") == pytest.approx([6 / 8, 12 / 16, 12 / 24])
    assert get("lagrangian/budget") == [1.0] * 3


def test_a_monitor_inside_reports_the_environments_own_return_and_normalisation_sees_the_lagrangian_reward():
    inner = VecMonitor(Scripted([2], lambda g, i: 1.0, reward=lambda g, i: 3.0))
    lag = LagrangianVecEnv(inner, multiplier_init=2.0, rescale=False)
    norm = VecNormalize(lag, norm_obs=False, norm_reward=True)
    norm.reset()
    norm.step(np.zeros((1, 1)))
    _, _, dones, infos = norm.step(np.zeros((1, 1)))
    assert dones[0] and infos[0]["episode"]["r"] == 6.0  # the environment's return, not 2 x (3 - 2)
    assert norm.get_original_reward()[0] == pytest.approx(1.0)  # what VecNormalize scaled: 3 - 2 x 1


def test_zero_multiplier_and_zero_cost_leave_the_step_alone():
    inner = Scripted([3, 2], lambda g, i: 0.0)
    lag = LagrangianVecEnv(Scripted([3, 2], lambda g, i: 0.0), multiplier_init=0.0)
    assert np.array_equal(lag.reset(), inner.reset())
    for _ in range(5):
        a = inner.step(np.zeros((2, 1)))
        b = lag.step(np.zeros((2, 1)))
        np.testing.assert_array_equal(b[0], a[0])
        np.testing.assert_array_equal(b[1], a[1])
        assert b[1].dtype == a[1].dtype == np.float32
        np.testing.assert_array_equal(b[2], a[2])
        assert [sorted(x) for x in b[3]] == [sorted(x) for x in a[3]]
    assert lag.episode_costs == (0.0, 0.0, 0.0) and lag.multiplier == 0.0


def test_infos_pass_through_unchanged():
    lag = LagrangianVecEnv(Scripted([2], lambda g, i: 1.0, extra={"is_success": True}))
    lag.reset()
    _, _, _, infos = lag.step(np.zeros((1, 1)))
    assert infos == [{"cost": 1.0, "stability": "stable", "worst_stability": "stable", "is_success": True}]


def test_episode_costs_are_summed_per_environment_across_autoresets():
    """env 0: episodes of 3 steps, cost g (the global step); env 1: episodes of 2 steps, cost 10. Over
    steps 0-5 the episodes end as: env 1 at g=1 (20), env 0 at g=2 (0+1+2), env 1 at g=3 (20), env 0
    and env 1 at g=5 (3+4+5, 20)."""
    lag = LagrangianVecEnv(Scripted([3, 2], lambda g, i: float(g) if i == 0 else 10.0))
    lag.reset()
    for _ in range(6):
        _, _, dones, infos = lag.step(np.zeros((2, 1)))
    assert all(dones) and all("terminal_observation" in info for info in infos)
    assert lag.episode_costs == (20.0, 3.0, 20.0, 12.0, 20.0)
    np.testing.assert_array_equal(lag.running_costs, [0.0, 0.0])
    lag.step(np.zeros((2, 1)))
    np.testing.assert_array_equal(lag.running_costs, [6.0, 10.0])
    lag.reset()  # episodes cut short by a reset are not completed ones
    np.testing.assert_array_equal(lag.running_costs, [0.0, 0.0])
    assert len(lag.episode_costs) == 5
    assert lag.update_multiplier() == pytest.approx(15.0) and lag.episode_costs == ()
    assert lag.multiplier == pytest.approx(1.0 + 0.035 * (15.0 - 1.0))
    assert lag.update_multiplier() is None and lag.multiplier == pytest.approx(1.49)  # nothing measured


@pytest.mark.parametrize("kwargs,needle", [
    ({"cost_limit": -1.0}, "cost_limit must be a finite number >= 0"),
    ({"cost_limit": math.nan}, "cost_limit must be a finite number >= 0"),
    ({"multiplier_init": -0.1}, "multiplier_init must be"),
    ({"multiplier_lr": "fast"}, "multiplier_lr must be"),
    ({"rescale": "yes"}, "rescale must be true or false"),
    ({"cost_key": ""}, "cost_key must be"),
])
def test_bad_arguments_are_refused(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        LagrangianVecEnv(Scripted([2], lambda g, i: 0.0), **kwargs)


@pytest.mark.parametrize("cost,needle", [(None, "has no 'cost' entry"), (math.inf, "non-finite cost")])
def test_a_step_without_a_finite_cost_is_refused(cost, needle):
    lag = LagrangianVecEnv(Scripted([2], lambda g, i: cost))
    lag.reset()
    with pytest.raises(ValueError, match=needle):
        lag.step(np.zeros((1, 1)))


def test_the_callback_without_the_wrapper_is_refused_at_the_start_of_training():
    model = _ppo(Scripted([2], lambda g, i: 0.0))
    with pytest.raises(ValueError, match="needs a LagrangianVecEnv"):
        model.learn(8, callback=LagrangianCallback())


def test_the_multiplier_and_the_totals_are_saved_with_the_model_and_taken_back(tmp_path):
    venv = LagrangianVecEnv(Scripted([4, 4], _phase_cost), cost_limit=1.0, multiplier_init=0.5, multiplier_lr=0.1)
    model = _ppo(venv)
    model.learn(2 * 4 * 2, callback=LagrangianCallback())
    assert venv.multiplier == pytest.approx(0.9)
    model.save(tmp_path / "m.zip")
    # a fresh environment (the multiplier back at its start) and the saved model
    fresh = LagrangianVecEnv(Scripted([4, 4], lambda g, i: 0.0), cost_limit=1.0, multiplier_init=0.5,
                             multiplier_lr=0.1)
    loaded = PPO.load(tmp_path / "m.zip", env=fresh, device="cpu")
    saved = getattr(loaded, STATE_ATTR)
    assert (saved["multiplier"], saved["cost_limit"], saved["total_steps"]) == (pytest.approx(0.9), 1.0, 16)
    seen = RolloutRewards()
    loaded.learn(4 * 2, callback=CallbackList([seen, LagrangianCallback()]), reset_num_timesteps=False)
    assert seen.seen[0][1] == pytest.approx(0.9)  # the first rollout after loading trained with the saved one
    assert fresh.multiplier == pytest.approx(0.8)  # then one step down (no cost)
    assert fresh.state["total_steps"] == 24 and fresh.state["total_cost"] == 12.0


def test_a_changed_budget_applies_to_a_continued_run(tmp_path):
    venv = LagrangianVecEnv(Scripted([4, 4], _phase_cost), cost_limit=1.0, multiplier_init=0.5, multiplier_lr=0.1)
    model = _ppo(venv)
    model.learn(4 * 2, callback=LagrangianCallback())
    model.save(tmp_path / "m.zip")
    fresh = LagrangianVecEnv(Scripted([4, 4], _phase_cost), cost_limit=5.0, multiplier_init=0.5, multiplier_lr=0.1)
    PPO.load(tmp_path / "m.zip", env=fresh, device="cpu").learn(8, callback=LagrangianCallback(),
                                                               reset_num_timesteps=False)
    assert fresh.cost_limit == 5.0 and fresh.multiplier == pytest.approx(0.7 + 0.1 * (3.0 - 5.0))


# ------------------------------------------------------------------------------------------------
# the shipped entry: train.py and the Zoo read it from agents/hyperparams/ppo.yml
# ------------------------------------------------------------------------------------------------
#: the shipped entry's run made tiny: rollouts of 16 steps on 2 cranes, episodes of at most 1 s
TINY = {"n_envs": 2, "n_steps": 16, "batch_size": 32}
SHORT = {"conditional_stability_cost": 0.0, "time_limit": 1.0}


def _entry() -> dict:
    return yaml.safe_load((runs.HYPERPARAMS_DIR / "ppo.yml").read_text())[ENV]


def test_the_shipped_entry_builds_a_lagrangian_vec_env_inside_vecnormalize():
    cfg = runs.build_config(ENV, "ppo")
    assert cfg.vec_env_wrapper == [{"agents.lagrangian.LagrangianVecEnv": {
        "cost_limit": 1.0, "multiplier_init": 1.0, "multiplier_lr": 0.035}}]
    assert cfg.callback == [{"agents.lagrangian.LagrangianCallback": {}}]
    assert cfg.env_kwargs == {"conditional_stability_cost": 0.0}
    venv = runs.wrap_normalize(runs.make_vec_env(cfg, 2, 0), cfg, training=True)
    try:
        assert isinstance(venv, VecNormalize) and isinstance(venv.venv, LagrangianVecEnv)
        assert isinstance(venv.venv.venv, VecMonitor)
        assert (venv.venv.cost_limit, venv.venv.multiplier) == (1.0, 1.0)
    finally:
        venv.close()


def _config(tmp_path: Path, **changes) -> Path:
    entry = {**_entry(), **TINY, "env_kwargs": SHORT, **changes}
    path = tmp_path / "lag.yml"
    path.write_text(yaml.safe_dump({ENV: entry}))
    return path


@pytest.mark.parametrize("change,needle", [
    ({"vec_env_wrapper": [{"agents.lagrangian.LagrangianVecEnv": {"cost_limit": -1}}]},
     "vec_env_wrapper agents.lagrangian.LagrangianVecEnv: LagrangianVecEnv: cost_limit must be"),
    ({"vec_env_wrapper": [{"agents.lagrangian.LagrangianVecEnv": {"budget": 1}}]}, "unexpected keyword"),
    ({"vec_env_wrapper": "agents.lagrangian.NoSuchWrapper"}, "is not an SB3 VecEnvWrapper class"),
    ({"callback": None}, "vec_env_wrapper is given without its callback agents.lagrangian.LagrangianCallback"),
    ({"vec_env_wrapper": None}, "callback is given without its vec_env_wrapper agents.lagrangian.LagrangianVecEnv"),
])
def test_bad_wrapper_entries_are_one_line_exit_2_and_nothing_is_written(tmp_path, capsys, change, needle):
    config = _config(tmp_path, **change)
    out = tmp_path / "out"
    assert train.main(["--env", ENV, "--config", str(config), "--out", str(out), "--no-progress"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and needle in err[0], err
    assert not out.exists()
    with pytest.raises(UserError, match="vec_env_wrapper"):
        runs.build_config(ENV, "ppo", config=_config(tmp_path, vec_env_wrapper=[{"a": 1, "b": 2}]))


class Interrupted(Exception):
    """Stands for a killed training process."""


def test_a_tiny_train_py_run_logs_the_lagrangian_and_its_resume_continues_from_the_saved_multiplier(
        tmp_path, monkeypatch):
    """Rollouts of 32 steps, a checkpoint at 64 (after the first dual step), the process stopped at 70,
    resumed to 96: the resumed run continues from the checkpoint's multiplier and totals."""
    out = tmp_path / "run"
    original = callbacks.run_callbacks

    class Stop(BaseCallback):
        def _on_step(self):
            if self.num_timesteps >= 70:
                raise Interrupted
            return True

    monkeypatch.setattr(callbacks, "run_callbacks", lambda *a, **k: CallbackList([original(*a, **k), Stop()]))
    argv = ["--env", ENV, "--config", str(_config(tmp_path)), "--timesteps", "96", "--out", str(out),
            "--eval-freq", "0", "--checkpoint-freq", "64", "--threads", "1", "--no-progress"]
    with pytest.raises(Interrupted):
        train.main(argv)
    monkeypatch.setattr(callbacks, "run_callbacks", original)
    ck = json.loads((out / "checkpoints" / "latest.json").read_text())
    assert ck["steps"] == 64
    at_64 = getattr(PPO.load(out / "checkpoints" / ck["model"], device="cpu"), STATE_ATTR)
    assert at_64["total_steps"] == 64 and at_64["multiplier"] != 1.0  # a dual step was taken at 32
    assert train.main(["--resume", str(out), "--no-progress"]) == 0
    final = getattr(PPO.load(out / "model.zip", device="cpu"), STATE_ATTR)
    assert final["total_steps"] == 96 and final["total_cost"] >= at_64["total_cost"]
    assert final["total_episodes"] > at_64["total_episodes"]
    # the resumed process's one dual step (at 96) started from the checkpoint's multiplier
    rows = _tb_scalars(out / "tb")
    (jc,) = [v for s, v in rows["lagrangian/episode_cost"] if s == 96]
    assert final["multiplier"] == pytest.approx(max(0.0, at_64["multiplier"] + 0.035 * (jc - 1.0)), rel=1e-6)
    assert {"lagrangian/multiplier", "lagrangian/total_tipovers", "lagrangian/cost_rate",
            "lagrangian/total_cost", "rollout/ep_rew_mean"} <= set(rows)
    cfg = yaml.safe_load((out / "config.yml").read_text())
    assert cfg["vec_env_wrapper"] == _entry()["vec_env_wrapper"]


def _tb_scalars(folder: Path) -> dict[str, list[tuple[int, float]]]:
    """Every scalar of every TensorBoard event file below ``folder``: {tag: [(step, value)]}."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out: dict[str, list[tuple[int, float]]] = {}
    for path in sorted(folder.rglob("events.out.tfevents.*")):
        ea = EventAccumulator(str(path))
        ea.Reload()
        for tag in ea.Tags()["scalars"]:
            out.setdefault(tag, []).extend((e.step, e.value) for e in ea.Scalars(tag))
    return out


def test_the_zoo_trains_the_shipped_entry_with_the_lagrangian(tmp_path):
    """``python -m rl_zoo3.train`` on the unchanged file (only the run's size on the Zoo's command line,
    as in tests/test_zoo.py), with a periodic evaluation (its environment wrapped the same way)."""
    pytest.importorskip("rl_zoo3")
    small = [f"{k}:{v}" for k, v in TINY.items()]
    short = [f"{k}:{v}" for k, v in SHORT.items()]
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV, "--gym-packages", "crane_env",
           "-conf", str(runs.HYPERPARAMS_DIR / "ppo.yml"), "-n", "64", "-f", str(tmp_path / "logs"), "--seed", "0",
           "--num-threads", "1", "--eval-freq", "32", "--eval-episodes", "1", "--verbose", "0",
           "-tb", str(tmp_path / "tb"), "--env-kwargs", *short, "--hyperparams", *small]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    name = ENV.replace("/", "-")
    run = tmp_path / "logs" / "ppo" / f"{name}_1"
    state = getattr(PPO.load(run / f"{name}.zip", device="cpu"), STATE_ATTR)
    assert state["total_steps"] == 64 and state["cost_limit"] == 1.0
    rows = _tb_scalars(tmp_path / "tb")
    lam = dict(rows["lagrangian/multiplier"])
    jc = dict(rows["lagrangian/episode_cost"])
    assert sorted(lam) == [32, 64] and jc  # episodes of 10 steps end in every rollout
    before = {32: 1.0, 64: lam[32]}
    for step, value in lam.items():
        assert value == pytest.approx(max(0.0, before[step] + 0.035 * (jc[step] - 1.0)), rel=1e-6)
    assert state["multiplier"] == pytest.approx(lam[64], rel=1e-6)
