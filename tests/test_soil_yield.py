"""The yielding soil (``soil_yield``): off, it changes nothing; on, the ground stiffness under one support
falls as documented (``crane_env.envs.config.ground_stiffness_at``) and the pad sinks."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401  (registers the ids)
from crane_env.envs.config import SoilYield, ground_stiffness_at
from crane_env.envs.setup import episode_options
from crane_env.physics import equations as eq

ID = "TruckCrane/SlewSafe-v0"
FIXED = {"probability": 1.0, "fraction": (0.3, 0.3), "onset": (1.0, 1.0), "duration": (2.0, 2.0)}


def _stiffness(env) -> np.ndarray:
    """(4,) the ground stiffness under each support in the environment's parameter vector."""
    P = env.unwrapped.parameter_vector
    k, frac = P[eq.P_K : eq.P_K + 4], P[eq.P_FRAC : eq.P_FRAC + 4]
    c_sup = env.unwrapped.setup.params.outrigger_stiffness
    assert np.allclose(frac, 1.0 - k / c_sup)  # the outrigger's share of the compression
    return k * c_sup / (c_sup - k)  # the series pair: 1/k = 1/c_T + 1/c_S


def test_off_draws_and_steps_exactly_as_without_it():
    a, b = gym.make(ID), gym.make(ID, soil_yield=None)
    for seed in (0, 5):
        oa, ia = a.reset(seed=seed)
        ob, ib = b.reset(seed=seed)
        np.testing.assert_array_equal(oa, ob)
        assert ia["yield_support"] == -1.0
        for _ in range(30):
            step_a, step_b = a.step(np.ones(4, np.float32)), b.step(np.ones(4, np.float32))
            np.testing.assert_array_equal(step_a[0], step_b[0])
        np.testing.assert_allclose(_stiffness(a), ia["ground_stiffness"], rtol=1e-9)


def test_on_the_stiffness_under_one_support_falls_as_documented_and_the_pad_sinks():
    env = gym.make(ID, soil_yield=FIXED)
    plain = gym.make(ID)
    obs, info = env.reset(seed=3)
    plain.reset(seed=3)
    i = int(info["yield_support"])
    assert 0 <= i <= 3 and info["yield_fraction"] == 0.3 and info["yield_onset"] == 1.0
    c_T = info["ground_stiffness"]
    xi = []
    for k in range(45):  # at rest: zero commands
        obs, *_ = env.step(np.zeros(4, np.float32))
        plain.step(np.zeros(4, np.float32))
        want = ground_stiffness_at((k + 0.5) * 0.1, c_T, i, 1.0, 2.0, 0.3)
        np.testing.assert_allclose(_stiffness(env), want, rtol=1e-9)
        xi.append(env.unwrapped.decode_observation(obs)["xi"][i])
    assert want[i] == pytest.approx(0.3 * c_T) and np.all(np.delete(want, i) == c_T)
    # the pad sinks: its ground deflection grows by about 1/0.3 once the crane has settled again
    assert xi[-1] > 2.0 * xi[5]
    # the same episode rebuilt from its parameters (an oracle's replay) has the same yield
    again = gym.make(ID)
    again.reset(options=episode_options(env.unwrapped.episode_parameters))
    for _ in range(45):
        again.step(np.zeros(4, np.float32))
    np.testing.assert_allclose(_stiffness(again), want, rtol=1e-9)


def test_the_batch_draws_yields_with_the_probability_and_ranges():
    vec = gym.make_vec(ID, num_envs=64, vectorization_mode="vector_entry_point",
                       soil_yield={"probability": 0.5, "fraction": (0.2, 0.5), "onset": (1.0, 12.0),
                                   "duration": (0.5, 3.0)})
    vec.reset(seed=1)
    d = vec.unwrapped.episode_parameters
    on = d["yield_support"] >= 0
    assert 16 < on.sum() < 48
    assert np.all((d["yield_fraction"][on] >= 0.2) & (d["yield_fraction"][on] <= 0.5))
    assert np.all((d["yield_onset"][on] >= 1.0) & (d["yield_onset"][on] <= 12.0))
    assert set(np.unique(d["yield_support"][on])) <= {0.0, 1.0, 2.0, 3.0}


@pytest.mark.parametrize("bad,match", [
    ({"probability": 2.0}, "probability"), ({"fraction": (0.0, 0.5)}, "fraction"), ({"nope": 1}, "unknown field"),
    ("yes", "soil_yield must be"), ({"duration": (0.0, 1.0)}, "duration"),
])
def test_bad_soil_yield_arguments_get_one_line(bad, match):
    with pytest.raises((ValueError, TypeError), match=match) as e:
        gym.make(ID, soil_yield=bad)
    assert "\n" not in str(e.value)
    assert SoilYield.of(True) == SoilYield()
