"""agents.residual: the environment is stepped with the base law's command plus the scaled residual
(clipped), zero residuals fly the base law itself, the same sum commands outside the wrapper, and bad
arguments are refused with the allowed values."""

from __future__ import annotations

import numpy as np
import pytest

import crane_env  # noqa: F401
from agents.baselines import BASELINES
from agents.residual import ResidualPolicy, ResidualVecEnv, combine, make_base, residual_settings
from crane_env.envs.sb3 import make_sb3_vec_env

ID = "TruckCrane/SlewSafe-v0"


def _pair(n=3, seed=5):
    a, b = make_sb3_vec_env(ID, n_envs=n, seed=seed), make_sb3_vec_env(ID, n_envs=n, seed=seed)
    return a, b


def test_the_residual_is_added_to_the_base_law_and_clipped():
    plain, wrapped = _pair()
    res = ResidualVecEnv(wrapped, base="lmi-keep", scale=0.5)
    base = make_base("lmi-keep", plain.get_attr("setup", [0])[0])
    obs_p, obs_r = plain.reset(), res.reset()
    rng = np.random.default_rng(0)
    for k in range(40):
        r = np.zeros((3, 4), np.float32) if k < 10 else rng.uniform(-1, 1, (3, 4)).astype(np.float32)
        b, _ = base.predict(obs_p)
        sent = combine(b, r, 0.5)
        assert np.all(np.abs(sent) <= 1.0)
        obs_p, rew_p, done_p, _ = plain.step(sent)
        obs_r, rew_r, done_r, infos = res.step(r)
        np.testing.assert_array_equal(obs_r, obs_p)
        np.testing.assert_array_equal(rew_r, rew_p)
        np.testing.assert_array_equal(done_r, done_p)
        np.testing.assert_array_equal(infos[0]["residual_action"], r[0])
    assert combine(np.array([0.9, -0.9, 0.0, 0.2]), np.array([1.0, -1.0, 0.5, -0.4]), 0.5).tolist() == pytest.approx(
        [1.0, -1.0, 0.25, 0.0])
    plain.close()
    res.close()


def test_the_trained_sum_outside_the_wrapper_is_the_same_command():
    import gymnasium as gym

    env = gym.make(ID)
    obs, _ = env.reset(seed=3)

    class Constant:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.full(4, 0.2, np.float32), state

    base = BASELINES["lmi-keep"](env.unwrapped)
    policy = ResidualPolicy(env, Constant(), base="lmi-keep", scale=0.5)
    for _ in range(20):
        a, _ = policy.predict(obs)
        np.testing.assert_array_equal(a, combine(base.predict(obs)[0], np.full(4, 0.2), 0.5))
        obs, *_ = env.step(a)
    env.close()


def test_bad_arguments_are_refused():
    venv = make_sb3_vec_env(ID, n_envs=1, seed=0)
    with pytest.raises(ValueError, match="allowed: .*lmi-keep"):
        ResidualVecEnv(venv, base="no-such")
    for scale in (0.0, 3.0, True, "x"):
        with pytest.raises(ValueError, match=r"scale .* in \(0, 2\]"):
            ResidualVecEnv(venv, scale=scale)
    with pytest.raises(ValueError, match="u_target"):
        ResidualVecEnv(venv, base_kwargs={"u_target": -1.0})
    res = ResidualVecEnv(venv)
    with pytest.raises(RuntimeError, match="before reset"):
        res.step(np.zeros((1, 4), np.float32))
    res.reset()
    with pytest.raises(ValueError, match="finite"):
        res.step(np.full((1, 4), np.nan, np.float32))
    res.close()


def test_the_residual_entry_of_a_run_config():
    assert residual_settings(None) is None
    assert residual_settings([{"agents.lagrangian.LagrangianVecEnv": {"cost_limit": 1.0}}]) is None
    entry = [{"agents.lagrangian.LagrangianVecEnv": {}}, {"agents.residual.ResidualVecEnv": {"scale": 0.25}}]
    assert residual_settings(entry) == {"scale": 0.25}
    assert residual_settings(["agents.residual.ResidualVecEnv"]) == {}
