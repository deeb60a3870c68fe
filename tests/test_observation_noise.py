"""The environments' ``observation_noise`` argument: sensor noise on what the policy sees, seeded by the
environment's seed, that leaves the crane itself (draws, state, rewards, info) untouched."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401  (registers the ids)
from crane_env.envs.observation import OBS_SIZE

ENV = "TruckCrane/Slew-v0"
STD = 0.05
STEPS = 60


def _rollout(seed: int, **kwargs):
    env = gym.make(ENV, **kwargs)
    obs, info = env.reset(seed=seed)
    rows, rest = [obs], [info["load_mass"], info["bearing_rigidity"]]
    rng = np.random.default_rng(1)
    for _ in range(STEPS):
        obs, reward, term, trunc, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        rows.append(obs)
        rest += [reward, term, trunc, info["stability_class"], *info["min_xi"], *info["support_forces"]]
        if term or trunc:
            break
    env.close()
    return np.array(rows), np.array(rest, dtype=float)


def test_noise_changes_only_what_the_policy_sees_with_the_asked_std_and_is_seeded():
    clean, clean_rest = _rollout(3)
    noisy, noisy_rest = _rollout(3, observation_noise=STD)
    again, _ = _rollout(3, observation_noise=STD)
    other, _ = _rollout(4, observation_noise=STD)
    # the crane is the same crane (same draws, rewards, info) ...
    np.testing.assert_array_equal(noisy_rest, clean_rest)
    # ... seen through noise of the asked std (entries far from the clip bound, 2,400+ draws: the
    # sample std is within 10 % of 0.05 with overwhelming probability), reproducible from the seed
    diff = (noisy - clean)[np.abs(clean) < 50.0]
    assert diff.size > 2000 and abs(diff.std() / STD - 1.0) < 0.1 and abs(diff.mean()) < 0.01
    np.testing.assert_array_equal(again, noisy)
    assert not np.array_equal(other[0], noisy[0])
    space = gym.make(ENV).observation_space
    assert all(space.contains(o) for o in noisy)  # clipped to the observation space


def test_zero_noise_draws_nothing_and_per_entry_noise_touches_only_its_entries():
    clean, rest = _rollout(5)
    zero, zero_rest = _rollout(5, observation_noise=0.0)
    np.testing.assert_array_equal(zero, clean)
    np.testing.assert_array_equal(zero_rest, rest)
    std = np.zeros(OBS_SIZE)
    std[:5] = 0.1  # xi0..xi4 only
    part, _ = _rollout(5, observation_noise=std.tolist())
    np.testing.assert_array_equal(part[:, 5:], clean[:, 5:])
    assert np.all(part[:, :5] != clean[:, :5])
    # by entry name (OBSERVATION_LAYOUT): the same entries, the same numbers
    named, _ = _rollout(5, observation_noise={"xi": 0.1, "xi4": 0.1})
    np.testing.assert_array_equal(named, part)


def test_the_batched_env_draws_the_same_cranes_with_noise_and_noisy_final_observations():
    def run(noise):
        vec = gym.make_vec(ENV, num_envs=4, vectorization_mode="vector_entry_point", observation_noise=noise,
                           autoreset_mode=gym.vector.AutoresetMode.SAME_STEP, time_limit=2.0)
        obs, _ = vec.reset(seed=11)
        frames, finals = [obs], []
        for _ in range(25):  # past the 2 s time limit: every crane ends once and is reset
            obs, reward, term, trunc, info = vec.step(np.full((4, 4), 0.5, dtype=np.float32))
            frames.append(obs)
            if "final_obs" in info:
                finals += [o for o, d in zip(info["final_obs"], info["_final_obs"], strict=True) if d]
        vec.close()
        return np.array(frames), np.array(finals)

    clean, clean_final = run(0.0)
    noisy, noisy_final = run(STD)
    assert clean_final.shape == noisy_final.shape == (4, OBS_SIZE)
    d = np.concatenate([(noisy - clean).ravel(), (noisy_final - clean_final).ravel()])
    assert abs(d.std() / STD - 1.0) < 0.1  # the same cranes (after the autoreset too), seen with noise


@pytest.mark.parametrize("value,needle", [
    (-0.1, "observation_noise = -0.1 is outside"),
    ("loud", "observation_noise must be a number"),
    ([0.1, 0.2], f"observation_noise must be a number or {OBS_SIZE} numbers"),
    (float("nan"), "not finite"),
    ({"xi": 0.1, "clock": 0.1}, r"unknown observation entries \['clock'\]"),
    ({"xi": -1}, r"observation_noise\['xi'\] = -1 is outside"),
])
def test_bad_noise_is_refused_naming_the_argument(value, needle):
    with pytest.raises(ValueError, match=needle):
        gym.make(ENV, observation_noise=value)
    with pytest.raises(ValueError, match=needle):
        gym.make_vec(ENV, num_envs=2, vectorization_mode="vector_entry_point", observation_noise=value)
