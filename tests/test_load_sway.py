"""``load_sway=True``: every task with the load swinging on its rope (the seven-DOF crane of
crane_env.physics.sway). Off by default; on, the observation gains the swing last, the start is the
same crane with the load still and plumb, a slew swings the load, and the batched environment steps
as the single one."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import crane_env  # noqa: F401
from crane_env.envs.observation import OBS_SIZE, decode_observation, observation_entries
from crane_env.physics import CraneModel, CraneParams

SLEW = np.array([1.0, 0.0, 0.0, 0.0], np.float32)


@pytest.mark.parametrize("env_id, base", [("TruckCrane/Slew-v0", OBS_SIZE), ("TruckCrane/SlewSafe-v0", OBS_SIZE + 2)])
def test_the_swing_is_observed_last_and_only_with_load_sway(env_id, base):
    plain = gym.make(env_id)
    sway = gym.make(env_id, load_sway=True)
    assert plain.observation_space.shape == (base,)
    assert sway.observation_space.shape == (base + 4,)
    names = [e.name for e in observation_entries(base > OBS_SIZE, True)]
    assert names[-2:] == ["swing", "swing_rate"]
    o_plain, _ = plain.reset(seed=11)
    o_sway, _ = sway.reset(seed=11)
    # the same crane, load and goal: every entry before the swing is the hook's, and the load hangs still
    np.testing.assert_array_equal(o_sway[:base], o_plain)
    np.testing.assert_array_equal(o_sway[base:], 0.0)
    d = decode_observation(o_sway, sway.unwrapped.config)
    assert d["swing"].shape == (2,) and d["swing_rate"].shape == (2,)
    assert "swing" not in decode_observation(o_plain, plain.unwrapped.config)


def test_the_environment_checker_passes_with_load_sway():
    env = gym.make("TruckCrane/SlewSafe-v0", load_sway=True)
    check_env(env.unwrapped, skip_render_check=True)


def test_a_slew_swings_the_load_behind_then_ahead_and_unloads_a_support_more():
    """Full slew command for 4 s then zero: the load lags (phi_t < 0) as the slew speeds up, swings
    ahead as it brakes, and the least ground deflection over the run is lower than on the hook (the
    swing adds to the load's moment)."""
    runs = {}
    for sway in (False, True):
        env = gym.make("TruckCrane/SlewSafe-v0", load_sway=sway)
        obs, _ = env.reset(seed=5)
        swing, least = [], np.inf
        for k in range(70):
            obs, _, terminated, truncated, info = env.step(SLEW if k < 40 else 0.0 * SLEW)
            d = decode_observation(obs, env.unwrapped.config)
            least = min(least, float(d["xi"].min()))
            if sway:
                swing.append(d["swing"][0])
            if terminated or truncated:
                break
        runs[sway] = (np.array(swing), least)
    swing, least = runs[True]
    assert swing[:15].min() < -np.radians(1.0)  # behind while the slew speeds up
    assert swing.max() > np.radians(1.0)  # ahead after the brake
    assert least < runs[False][1]


def test_every_kernel_steps_the_swinging_load_alike():
    """The batched environment with the load on its rope: the serial, the parallel and the block
    kernel (the seven-DOF crane's blocks of eight lanes, the last one short) give the same
    observations, rewards, flags and costs bit for bit."""
    n = 11
    out = []
    for kernel in ("serial", "parallel", "blocks"):
        vec = gym.make_vec("TruckCrane/SlewSafe-v0", num_envs=n, vectorization_mode="vector_entry_point",
                           load_sway=True)
        vec.unwrapped.engine.kernel = kernel
        obs, _ = vec.reset(seed=40)
        rng = np.random.default_rng(0)
        rows = []
        for _ in range(40):
            obs, reward, term, trunc, info = vec.step(rng.uniform(-1, 1, (n, 4)).astype(np.float32))
            rows.append((obs, reward, term, trunc, info["cost"]))
        out.append(rows)
    first = out[0]
    assert first[0][0].shape == (n, OBS_SIZE + 2 + 4) and np.isfinite(first[-1][0]).all()
    assert max(np.abs(o[:, -4:]).max() for o, *_ in first) > 0.0
    for other in out[1:]:
        for a, b in zip(first, other, strict=True):
            for x, y in zip(a, b, strict=True):
                np.testing.assert_array_equal(x, y)
    big = gym.make_vec("TruckCrane/Slew-v0", num_envs=512, vectorization_mode="vector_entry_point", load_sway=True)
    assert big.unwrapped.engine.kernel == "parallel"  # the seven-DOF blocks do not vectorise (engine)


def test_load_sway_refusals():
    with pytest.raises(TypeError, match="load_sway = 'yes' must be True or False"):
        gym.make("TruckCrane/Slew-v0", load_sway="yes")
    with pytest.raises(ValueError, match="swing_damping_ratio"):
        gym.make("TruckCrane/Slew-v0", load_sway=True, swing_damping_ratio=0.5)
    with pytest.raises(ValueError, match="load_sway=True needs loads above 0 kg"):
        gym.make("TruckCrane/SlewSafe-v0", load_sway=True, load_mass_range=(0.0, 1000.0))
    with pytest.raises(ValueError, match=r"reset option load_mass = 0 kg is outside the allowed range \(0, "):
        gym.make("TruckCrane/SlewSafe-v0", load_sway=True).reset(seed=0, options={"load_mass": 0.0})
    with pytest.raises(ValueError, match="load = 'pendulum' needs params.load_mass > 0 kg"):
        CraneModel(CraneParams(load_mass=0.0), load="pendulum")
    noisy = gym.make("TruckCrane/Slew-v0", load_sway=True, observation_noise={"swing": 0.1})
    o, _ = noisy.reset(seed=1)
    assert np.abs(o[-4:-2]).max() > 0.0 and np.all(o[-2:] == 0.0)


def test_the_shaped_baseline_is_tuned_to_the_swing_with_load_sway():
    """ShapedLimitProfile's ZVD: on the hook tuned to the crane's dominant mode (a few Hz), with the
    load on its rope to the swing, the pendulum's sqrt(g / L) / (2 pi) within 3 %."""
    import math

    from agents.baselines import BASELINES

    for sway in (False, True):
        env = gym.make("TruckCrane/SlewSafe-v0", load_sway=sway)
        obs, _ = env.reset(seed=2)
        shaped = BASELINES["shaped"](env)
        d = decode_observation(obs, env.unwrapped.config)
        shaper = shaped.shaper(d)
        period = 2.0 * (shaper.times[1] - shaper.times[0])  # ZVD: impulses half a damped period apart
        pendulum = 2 * math.pi * math.sqrt(float(d["eta2"]) / env.unwrapped.setup.params.gravity)
        if sway:
            assert period == pytest.approx(pendulum, rel=0.03)
        else:
            assert period < 0.2 * pendulum


def test_a_manoeuvre_run_trained_with_the_swing_is_evaluated_with_it(tmp_path, capsys):
    """train.py on the manoeuvre-level id with load_sway, then evaluate.py on the step-level task with
    it: the run's observation statistics (48 entries) load beside the swinging environment."""
    import json
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    import evaluate as ev
    import train

    env_id = "TruckCrane/SlewSafeManoeuvre-v0"
    cfg = tmp_path / "sac.yml"
    cfg.write_text(f"""{env_id}:
  n_timesteps: 16
  policy: MlpPolicy
  n_envs: 4
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_starts: 8
  batch_size: 8
  gamma: 0.0
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[8, 8])"
  env_kwargs: {{time_limit: 30.0, load_sway: true}}
""")
    out = tmp_path / "run"
    assert train.main(["--env", env_id, "--algo", "sac", "--config", str(cfg), "--out", str(out),
                       "--no-progress"]) == 0
    capsys.readouterr()
    rep = tmp_path / "rep"
    assert ev.main(["--env", "TruckCrane/SlewSafe-v0", "--policy", str(out), "--episodes", "2", "--seed", "1000",
                    "--out", str(rep), "--no-progress", "--env-kwargs", "time_limit:30.0", "load_sway:True"]) == 0
    doc = json.loads((rep / "evaluation.json").read_text())
    assert doc["metrics"]["run"]["episodes"] == 2
    assert doc["env_kwargs"]["load_sway"] is True


def _filtered_swinging_slew(variant, seed, options=None):
    """A full-stick slew of the swinging crane inside the filter for 15 s, then 10 s of zero commands:
    (worst stability class, lifted periods, interventions, the largest swing [rad])."""
    from crane_env.envs.safety_filter import SafetyFilterWrapper

    env = SafetyFilterWrapper(gym.make("TruckCrane/SlewSafe-v0", load_sway=True, time_limit=60.0), variant)
    env.reset(seed=seed, options=options)
    worst, cost, swing = 0, 0.0, 0.0
    for k in range(250):
        a = np.array([1.0, 0.0, 0.0, 0.0] if k < 150 else [0.0] * 4, np.float32)
        _, _, term, trunc, info = env.step(a)
        worst, cost = max(worst, info["stability_class"]), cost + info["cost"]
        swing = max(swing, float(np.abs(env.unwrapped.engine.SWING[0, :2]).max()))
        if term or trunc:
            break
    return worst, cost, info["filter_interventions"], swing


@pytest.mark.parametrize("seed", [0, 3])
def test_the_safety_filter_certifies_the_swinging_crane(seed):
    """With the load on its rope the filter certifies on the seven-DOF model (its terminal set bounds
    the swing's modes): the privileged filter, whose model is the crane itself, never lets a support
    lift, where the same slews unfiltered lift supports; the deployable filter takes the swing from
    the readings and keeps these cranes down too."""
    heavy = {"utilisation": 1.25}
    bare = gym.make("TruckCrane/SlewSafe-v0", load_sway=True)
    bare.reset(seed=seed, options=heavy)
    lifted = 0.0
    for _ in range(150):
        _, _, term, trunc, info = bare.step(np.array([1.0, 0.0, 0.0, 0.0], np.float32))
        lifted += info["cost"]
        if term or trunc:
            break
    assert lifted > 0.0  # the property below is not vacuous
    for variant in ("privileged", "deployable"):
        worst, cost, interventions, swing = _filtered_swinging_slew(variant, seed, heavy)
        assert worst == 0 and cost == 0.0
        assert interventions > 0 and swing > 0.005  # the filter acted, and the load swung
