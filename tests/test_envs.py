"""The Gymnasium environments: API checks, determinism, pickling, batching, termination, SB3."""

from __future__ import annotations

import copy
import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from gymnasium.utils.passive_env_checker import env_render_passive_checker
from gymnasium.vector import AutoresetMode

import crane_env  # noqa: F401  (registers the ids)
from crane_env.envs import ENV_IDS, OBSERVATION_LAYOUT, TruckCraneEnv, TruckCraneVectorEnv
from crane_env.envs.observation import OBS_SIZE, entry
from crane_env.envs.render import LIFTED_RGB
from crane_env.envs.setup import CraneSetup, episode_options
from crane_env.physics import CraneModel, CraneParams
from crane_env.physics.capacity import min_force_360

ALL_IDS = list(ENV_IDS)
# slew over the weak front-left sector with the boom luffed down and telescoped out: tips quickly
TIP_OPTIONS = {"utilisation": 0.7, "boom_angle": math.radians(60.0), "boom_length": 12.0,
               "start_angle": math.radians(135.0), "goal_angle": math.radians(145.0)}
TIP_ACTION = np.array([0.0, -1.0, 1.0, 0.0], dtype=np.float32)


def rollout(env, actions, seed):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, reward, term, trunc, info = env.step(a)
        out.append(np.r_[obs, reward, term, trunc, info["support_forces"]])
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_gymnasium_and_sb3_checkers_pass_without_warnings(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for mode in (None, "rgb_array"):
            env = gym.make(env_id, render_mode=mode)
            # Gymnasium's render check would also open render_mode="human", which needs a display
            # (tests/test_render.py checks its one-line refusal without one); rgb_array is checked here
            gym_check_env(env.unwrapped, skip_render_check=True)
            if mode is not None:
                env.reset(seed=0)
                env_render_passive_checker(env.unwrapped)
            sb3_check_env(env.unwrapped)
            env.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_spaces_and_info_values(env_id):
    env = gym.make(env_id)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    size = 44 if env_id == "TruckCrane/SlewSafe-v0" else 42  # + the load-moment indicator's 2
    assert env.observation_space.shape == (size,) and env.observation_space.dtype == np.float32
    assert sum(e.length for e in OBSERVATION_LAYOUT) == 42
    obs, info = env.reset(seed=1)
    base = env.unwrapped
    crane = CraneParams().replace(load_mass=info["load_mass"], bearing_rigidity=info["bearing_rigidity"],
                                  ground_stiffness=info["ground_stiffness"])
    model = CraneModel(crane)
    weight = crane.total_mass * crane.gravity
    q = base.state[:5]
    # at rest in the static equilibrium: the forces carry the weight, nothing has happened yet
    assert info["stability"] == info["worst_stability"] == "stable" and info["stability_class"] == 0
    assert info["support_forces"].sum() == pytest.approx(weight, rel=1e-9)
    np.testing.assert_allclose(info["support_forces"], model.support_forces(q, np.zeros(5)), rtol=1e-9)
    np.testing.assert_allclose(info["min_xi"], model.ground_deflection(q), rtol=1e-12)
    assert np.all(info["min_xi"] > 0) and info["max_tilt"] == pytest.approx(abs(q[4]), rel=1e-12)
    assert info["time"] == 0.0 and not info["is_success"] and not info["diverged"]
    assert [info[k] for k in ("reward_time", "reward_progress", "reward_stability", "reward_success")] == [0.0] * 4
    min_xi = info["min_xi"]
    for k in range(3):
        obs, reward, term, trunc, info = env.step(np.zeros(4, dtype=np.float32))
        x = base.state
        assert info["time"] == pytest.approx(0.1 * (k + 1), abs=1e-12) and not (term or trunc)
        assert info["reward_time"] == -0.1 and info["reward_progress"] == 0.0 and reward == -0.1
        assert info["reward_stability"] == 0.0 and info["reward_success"] == 0.0
        np.testing.assert_allclose(info["support_forces"], model.support_forces(x[:5], x[5:]), rtol=1e-9)
        assert np.all(info["min_xi"] <= np.minimum(min_xi, model.ground_deflection(x[:5])) + 1e-15)
        assert info["max_tilt"] >= abs(x[4]) and info["support_forces"].shape == (4,)
        min_xi = info["min_xi"]


def test_same_seed_same_actions_give_identical_observations():
    actions = np.random.default_rng(0).uniform(-1, 1, (150, 4)).astype(np.float32)
    a = rollout(gym.make("TruckCrane/Slew-v0"), actions, seed=7)
    b = rollout(gym.make("TruckCrane/Slew-v0"), actions, seed=7)
    c = rollout(gym.make("TruckCrane/Slew-v0"), actions, seed=8)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], c[0])


def test_randomisation_draws_from_np_random_and_options_fix_values():
    env = gym.make("TruckCrane/Slew-v0")
    _, i1 = env.reset(seed=3)
    _, i2 = env.reset(seed=3)
    _, i3 = env.reset()
    assert i1["load_mass"] == i2["load_mass"] and i1["load_mass"] != i3["load_mass"]
    opts = {"load_mass": 2000.0, "bearing_rigidity": 1e7, "ground_stiffness": 2e7,
            "goal_angle": math.radians(170.0), "start_angle": 0.0}
    _, info = env.reset(seed=4, options=opts)
    assert info["load_mass"] == 2000.0 and info["bearing_rigidity"] == 1e7
    assert info["ground_stiffness"] == 2e7 and info["u_goal"][0] == pytest.approx(math.radians(170.0))
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"colour": 1})


def test_pickled_env_continues_identically():
    env = gym.make("TruckCrane/Slew-v0")
    env.reset(seed=11)
    rng = np.random.default_rng(1)
    for a in rng.uniform(-1, 1, (20, 4)):
        env.step(a)
    clone = pickle.loads(pickle.dumps(env))
    for a in rng.uniform(-1, 1, (20, 4)):
        r1, r2 = env.step(a), clone.step(a)
        np.testing.assert_array_equal(r1[0], r2[0])
        assert r1[1:4] == r2[1:4]
    clone.reset(seed=2)  # its np_random came along too


def _kernel_argument_types(obj, seen=None) -> dict[str, str]:
    """numba's type (dtype, layout, read-only flag) of every array an env holds, through its setup."""
    import numba

    seen = set() if seen is None else seen
    types = {}
    for name, value in vars(obj).items():
        if isinstance(value, np.ndarray):
            types[name] = str(numba.typeof(value))
        elif hasattr(value, "__dict__") and id(value) not in seen and type(value).__module__.startswith("crane_env"):
            seen.add(id(value))
            types.update({f"{name}.{k}": v for k, v in _kernel_argument_types(value, seen).items()})
    return types


@pytest.mark.parametrize("make", [lambda: gym.make("TruckCrane/SlewSafe-v0").unwrapped,
                                  lambda: TruckCraneVectorEnv(num_envs=3, task="slew_safe")],
                         ids=["single", "batched"])
def test_pickled_env_hands_the_kernels_the_same_argument_types(make):
    """A pickled or deep-copied env must not compile the kernels again: pickle
    drops the read-only flag, and a read-only table is a different numba signature (it once cost
    every pickled batched env a minute of compiling)."""
    env = make()
    env.reset(seed=0)
    before = _kernel_argument_types(env)
    assert any("readonly" in t for t in before.values())  # the capacity table, at least
    assert _kernel_argument_types(pickle.loads(pickle.dumps(env))) == before
    assert _kernel_argument_types(copy.deepcopy(env)) == before


def test_actions_are_clipped_and_nan_raises():
    env = gym.make("TruckCrane/Slew-v0")
    env.reset(seed=5)
    big = env.step(np.array([5.0, -3.0, 2.0, -9.0]))
    env.reset(seed=5)
    unit = env.step(np.array([1.0, -1.0, 1.0, -1.0]))
    np.testing.assert_array_equal(big[0], unit[0])
    for bad in (np.array([np.nan, 0, 0, 0]), np.array([0, np.inf, 0, 0]), np.zeros(3),
                np.array([0, 0, -np.inf, 0], np.float32), np.array([1e308, 1e308, np.nan, 0])):
        with pytest.raises(ValueError):
            env.step(bad)
    # huge finite actions whose sum overflows to inf (the fast check's sum) are still actions: clipped
    env.reset(seed=5)
    huge = env.step(np.array([1e308, 1e308, 1e308, 1e308]))
    env.reset(seed=5)
    ones = env.step(np.ones(4))
    np.testing.assert_array_equal(huge[0], ones[0])


def test_position_limits_are_never_passed_and_rates_follow_the_acceleration_limit():
    env = gym.make("TruckCrane/Hoist-v0")
    env.reset(seed=0, options={"utilisation": 0.3, "boom_angle": math.radians(70.0), "rope_length": 2.0})
    base = env.unwrapped
    lo, hi = base.config.position_limits
    amax, dt = base.config.limits.accels, base.config.dt
    u_prev, ud_prev = base.operating_values
    for k in range(400):
        cmd = np.array([0.0, 1.0, 1.0, -1.0]) if k < 250 else np.array([0.0, -1.0, -1.0, 1.0])
        _, _, term, _, info = env.step(cmd)
        u, ud = base.operating_values
        assert np.all(u[1:4] >= lo[1:4] - 1e-12) and np.all(u[1:4] <= hi[1:4] + 1e-12)
        assert np.all(np.abs(ud[:4] - ud_prev[:4]) <= amax * dt * (1 + 1e-9))
        ud_prev = ud
        if term:
            break
    # with the boom up, fully extended and the hook at the tip it ends at the limits, at rest
    env.reset(seed=0, options={"utilisation": 0.3, "boom_angle": math.radians(70.0), "rope_length": 2.0})
    for _ in range(600):
        env.step(np.array([0.0, 1.0, 1.0, -1.0]))
    u, ud = base.operating_values
    assert u[1] == pytest.approx(hi[1], abs=2e-3) and u[2] == pytest.approx(hi[2], abs=2e-3)
    assert u[3] == pytest.approx(lo[3], abs=2e-3) and np.all(np.abs(ud[1:4]) < 1e-9)


def test_driving_the_crane_over_the_weak_sector_tips_it():
    env = gym.make("TruckCrane/Slew-v0")
    env.reset(seed=0, options=TIP_OPTIONS)
    total = 0.0
    for _ in range(400):
        obs, reward, term, trunc, info = env.step(TIP_ACTION)
        total += reward
        if term or trunc:
            break
    assert term and not trunc
    assert info["stability"] == "unstable" and info["stability_class"] == 2
    assert info["reward_stability"] == -env.unwrapped.config.rewards.tip_over_cost
    assert np.sum(info["min_xi"] <= 0) >= 2 and not info["is_success"]
    assert np.all(np.isfinite(obs))


def test_diverged_integration_counts_as_tip_over_with_finite_observation():
    env = gym.make("TruckCrane/Slew-v0")
    env.reset(seed=0)
    env.unwrapped.engine.X[0, 5:9] = [-50.0, 40.0, -50.0, 40.0]  # a violent kick: the state leaves the model
    obs, reward, term, trunc, info = env.step(np.zeros(4))
    assert info["diverged"] and info["stability"] == "unstable" and term
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)


def test_success_terminates_with_bonus_when_the_goal_is_reached():
    env = gym.make("TruckCrane/Slew-v0", slew_angle_range=(0.3, 0.3))
    obs, info = env.reset(seed=0, options={"start_angle": 0.0, "goal_angle": 0.02, "utilisation": 0.5})
    for _ in range(200):
        err = env.unwrapped.decode_observation(obs)["goal_error"][0]
        slew = env.unwrapped.config.limits.command_for(np.clip(err / 0.25, -0.05, 0.05))
        obs, reward, term, trunc, info = env.step(np.array([slew, 0, 0, 0]))
        if term:
            break
    assert term and info["is_success"]
    assert info["reward_success"] == env.unwrapped.config.rewards.success_bonus


def test_joystick_deadband_holds_still_and_command_for_inverts_the_law():
    env = gym.make("TruckCrane/Slew-v0")
    env.reset(seed=3)
    limits = env.unwrapped.config.limits
    db = limits.command_deadband
    assert 0 < db < 1
    for _ in range(20):  # commands inside the deadband: no drive moves
        env.step(np.array([0.99 * db, -0.99 * db, 0.9 * db, -0.5 * db], dtype=np.float32))
    _, ud = env.unwrapped.operating_values
    assert np.all(ud[:4] == 0.0)
    # beyond it the target rate is linear in the stick; command_for asks for a rate fraction
    for f in (0.05, 0.3, -0.7):
        env.reset(seed=3)
        for _ in range(60):  # long enough to reach the target at the acceleration limits
            env.step(np.full(4, limits.command_for(f), dtype=np.float32))
        _, ud = env.unwrapped.operating_values
        np.testing.assert_allclose(ud[:2], f * limits.rates[:2], rtol=1e-6)
    assert limits.command_for(0.0) == 0.0 and limits.command_for(1.0) == pytest.approx(1.0)


def test_decode_observation_gives_back_the_physical_state():
    """Every decoded quantity against the crane's own state, the model and hand kinematics."""
    env = gym.make("TruckCrane/PickAndPlace-v0")
    obs, info = env.reset(seed=2)
    for _ in range(30):
        obs, *_ = env.step(np.array([0.5, 0.3, 0.2, -0.4]))
    base = env.unwrapped
    d = base.decode_observation(obs)
    assert set(d) == {e.name for e in OBSERVATION_LAYOUT}
    p = CraneParams()
    crane = p.replace(load_mass=info["load_mass"], bearing_rigidity=info["bearing_rigidity"],
                      ground_stiffness=info["ground_stiffness"])
    model = CraneModel(crane)
    x = base.state
    u, ud = base.operating_values
    u_start, u_goal = info["u_start"], info["u_goal"]

    def radius(v):
        return p.boom_pivot_x + v[2] * math.cos(v[1])

    def height(v):
        return p.bearing_height + p.boom_pivot_z + v[2] * math.sin(v[1]) - v[3]

    close = {"rtol": 1e-5, "atol": 1e-7}
    np.testing.assert_allclose(d["xi"], model.ground_deflection(x[:5]), **close)
    np.testing.assert_allclose(d["xi4"], x[4], **close)
    share = crane.outrigger_stiffness / (crane.ground_stiffness + crane.outrigger_stiffness)
    np.testing.assert_allclose(d["xi_rate"], share * x[5:9], **close)  # all four in contact
    np.testing.assert_allclose(d["xi4_rate"], x[9], **close)
    forces = model.support_forces(x[:5], x[5:])
    np.testing.assert_allclose(d["support_force_share"], forces / (crane.total_mass * crane.gravity / 4), **close)
    assert math.isclose(math.cos(d["theta1"] - u[0]), 1.0, abs_tol=1e-9)
    np.testing.assert_allclose([d["theta2"], d["eta1"], d["eta2"]], u[1:4], **close)
    np.testing.assert_allclose(d["rates"], ud[:4], **close)
    err = [u_goal[0] - u[0], radius(u_goal) - radius(u), height(u_goal) - height(u)]
    np.testing.assert_allclose(d["goal_error"], err, **close)
    np.testing.assert_allclose([d["radius"], d["hook_height"]], [radius(u), height(u)], **close)
    np.testing.assert_allclose(d["load_mass"], info["load_mass"], **close)
    task = [u_goal[0] - u_start[0], radius(u_goal) - radius(u_start), height(u_goal) - height(u_start)]
    np.testing.assert_allclose(d["task"], task, **close)
    assert d["time"] == pytest.approx(3.0)
    tol = np.array([math.radians(0.5), 0.1, 0.1])
    np.testing.assert_allclose(d["goal_error_fine"], np.clip(np.array(err) / tol, -10, 10), **close)
    stop = err[0] - ud[0] * abs(ud[0]) / (2 * 0.1)
    np.testing.assert_allclose(d["stopping_error"], np.clip(stop, -10 * tol[0], 10 * tol[0]), **close)
    np.testing.assert_allclose(d["rates_fine"], np.clip(ud[:4] / (0.01 * np.array([0.25, 0.06, 0.25, 0.4])), -10, 10),
                               **close)
    assert 0.0 < d["utilisation"] < 2.0


def test_fine_observation_entries_are_the_goal_errors_in_tolerances_and_the_braking_point():
    env = gym.make("TruckCrane/Slew-v0")
    base = env.unwrapped
    tol = base.config.tolerance
    lim = base.config.limits
    from agents.baselines import BrakingFeedback

    policy = BrakingFeedback(env)
    obs, _ = env.reset(seed=4)
    seen_unclipped = False
    for k in range(400):
        # the braking-curve law to the goal, with a short luff at the start for a radius error
        action, _ = policy.predict(obs)
        if k < 5:
            action[1] = 0.3
        obs, _, term, trunc, _ = env.step(action)
        d = base.decode_observation(obs)
        e = d["goal_error"]
        fine = np.clip(e / np.array([tol.slew_angle, tol.radius, tol.hook_height]), -10, 10)
        np.testing.assert_allclose(d["goal_error_fine"], fine, rtol=2e-4, atol=2e-4)
        v = d["rates"][0]
        stop = e[0] - v * abs(v) / (2 * lim.slew_accel)
        assert d["stopping_error"] == pytest.approx(np.clip(stop, -10 * tol.slew_angle, 10 * tol.slew_angle),
                                                    rel=1e-4, abs=1e-6)
        np.testing.assert_allclose(d["rates_fine"], np.clip(d["rates"] / (tol.rate_fraction * lim.rates), -10, 10),
                                   rtol=1e-4, atol=1e-4)
        seen_unclipped |= bool(np.all(np.abs(obs[entry("goal_error_fine").start:]) < 10))
        assert env.observation_space.contains(obs)
        if term or trunc:
            break
    assert seen_unclipped  # the fine entries were read in their resolving range, not only clipped
    # |rates_fine| <= 1 is exactly the goal's "stopped"
    _, ud = base.operating_values
    stopped = np.all(np.abs(ud[:4]) <= tol.rate_fraction * lim.rates)
    assert stopped == bool(np.all(np.abs(obs[entry("rates_fine").start:entry("rates_fine").start + 4]) <= 1.0))


def test_compiled_reset_matches_the_physics_model():
    env = gym.make("TruckCrane/Slew-v0")
    for seed in range(3):
        _, info = env.reset(seed=seed)
        base = env.unwrapped
        crane = CraneParams().replace(load_mass=info["load_mass"], bearing_rigidity=info["bearing_rigidity"],
                                      ground_stiffness=info["ground_stiffness"])
        model = CraneModel(crane)
        np.testing.assert_allclose(base.parameter_vector, model.P, rtol=1e-12, atol=0)
        q = model.static_equilibrium(info["u_start"])
        np.testing.assert_allclose(base.state[:5], q, rtol=1e-9, atol=1e-13)
        assert base.substeps_per_period >= model.substeps_per_period


def test_capacity_table_is_the_lift_off_load():
    setup = CraneSetup()
    P = CraneModel(setup.params, contact="bilateral").P.copy()
    th2, e1 = math.radians(45.0), 12.342
    m = setup.capacity(th2, e1)
    weight = (setup.params.total_mass - setup.params.load_mass + m) * setup.params.gravity
    assert 1000 < m < 20000
    assert abs(min_force_360(P, th2, e1, 3.0, m)) < 1e-3 * weight / 4
    # the unilateral crane at 110 % of it has a support lifted at some slew angle
    model = CraneModel(setup.params.replace(load_mass=1.1 * m))
    lifted = []
    for th1 in np.radians(np.arange(0, 360, 15)):
        u = np.array([th1, th2, e1, 3.0, 0.0, 0.0])
        lifted.append(model.ground_deflection(model.static_equilibrium(u)).min() <= 0)
    assert any(lifted)


def test_render_rgb_array_colours_lifted_supports():
    env = gym.make("TruckCrane/Slew-v0", render_mode="rgb_array")
    env.reset(seed=0, options=TIP_OPTIONS)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    red = np.array(LIFTED_RGB, dtype=np.uint8)
    assert not np.all(frame == red, axis=-1).any()
    for _ in range(400):
        *_, term, _, _ = env.step(TIP_ACTION)
        if term:
            break
    assert np.all(env.render() == red, axis=-1).any()


@pytest.mark.parametrize("env_id", ["TruckCrane/Slew-v0", "TruckCrane/PickAndPlace-v0"])
def test_make_vec_uses_the_batched_env_with_next_step_autoreset(env_id):
    envs = gym.make_vec(env_id, num_envs=3)
    assert isinstance(envs.unwrapped, TruckCraneVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = envs.reset(seed=0)
    assert obs.shape == (3, OBS_SIZE) and envs.observation_space.contains(obs)
    obs, reward, term, trunc, info = envs.step(envs.action_space.sample())
    assert reward.shape == (3,) and info["support_forces"].shape == (3, 4)
    assert list(info["stability"]) == ["stable"] * 3


def crane_episode(venv, i: int) -> dict:
    """Reset options that rebuild crane i's episode of a batched environment in another one."""
    return episode_options({k: v[i] for k, v in venv.episode_parameters.items()})


def test_batched_env_steps_like_the_single_env_and_autoresets_next_step():
    single = gym.make("TruckCrane/Slew-v0").unwrapped
    venv = TruckCraneVectorEnv(num_envs=2)
    obs, _ = venv.reset(seed=0, options={k: np.array([v, v]) for k, v in TIP_OPTIONS.items()})
    # same draws are not promised across env kinds: the single env reset to crane 0's episode
    s_obs, _ = single.reset(seed=0, options=crane_episode(venv, 0))
    np.testing.assert_array_equal(obs[0], s_obs)
    done_at = None
    for k in range(400):
        actions = np.stack([TIP_ACTION, np.zeros(4, np.float32)])
        obs, reward, term, trunc, info = venv.step(actions)
        if done_at is None:
            s = single.step(TIP_ACTION)
            np.testing.assert_array_equal(obs[0], s[0])
            assert reward[0] == s[1] and term[0] == s[2]
        if term[0] and done_at is None:
            done_at = k
            assert info["stability"][0] == "unstable"
        elif done_at is not None:
            # next step: crane 0 was reset (reward 0, fresh start), crane 1 went on
            assert reward[0] == 0.0 and not term[0] and info["time"][0] == 0.0
            assert info["stability"][0] == "stable" and info["time"][1] == pytest.approx(0.1 * (k + 1))
            break
    assert done_at is not None


def test_batched_env_returns_the_single_envs_info_in_fresh_arrays():
    """Every info entry of a batched step equals the single env's for the same crane (values, dtype
    kind), and nothing returned is overwritten by later steps (the arrays are the caller's)."""
    single = gym.make("TruckCrane/Slew-v0").unwrapped
    venv = TruckCraneVectorEnv(num_envs=2)
    venv.reset(seed=0, options={k: np.array([v, v]) for k, v in TIP_OPTIONS.items()})
    single.reset(seed=0, options=crane_episode(venv, 0))
    kept = []  # (what a step returned, a deep copy taken right then)
    for _ in range(400):
        step = venv.step(np.stack([TIP_ACTION, np.zeros(4, np.float32)]))
        s_obs, s_reward, s_term, s_trunc, s_info = single.step(TIP_ACTION)
        obs, reward, term, trunc, info = step
        assert set(info) == set(s_info) | {"_" + key for key in s_info}
        for key, value in s_info.items():
            np.testing.assert_array_equal(np.asarray(info[key])[0], value, err_msg=key)
            assert np.asarray(info[key]).dtype.kind == np.asarray(value).dtype.kind or key in ("stability",
                                                                                            "worst_stability")
            assert info["_" + key].all()
        kept.append((step, (obs.copy(), reward.copy(), term.copy(), trunc.copy(),
                            {k: np.array(v, copy=True) for k, v in info.items()})))
        if s_term:
            break
    assert s_term and s_info["stability"] == "unstable", "the tipping action should tip crane 0"
    for (obs, reward, term, trunc, info), (obs0, reward0, term0, trunc0, info0) in kept:
        np.testing.assert_array_equal(obs, obs0)
        np.testing.assert_array_equal(reward, reward0)
        np.testing.assert_array_equal(term, term0)
        np.testing.assert_array_equal(trunc, trunc0)
        for key in info0:
            np.testing.assert_array_equal(info[key], info0[key], err_msg=key)


def test_batched_env_same_step_autoreset_reports_final_observation():
    venv = TruckCraneVectorEnv(num_envs=2, autoreset_mode="SameStep")
    venv.reset(seed=0, options={k: np.array([v, v]) for k, v in TIP_OPTIONS.items()})
    for _ in range(400):
        obs, reward, term, trunc, info = venv.step(np.stack([TIP_ACTION, TIP_ACTION]))
        if term.any():
            break
    i = int(np.argmax(term))
    np.testing.assert_array_equal(info["_final_obs"], term | trunc)
    assert info["final_info"]["stability"][i] == "unstable"
    assert info["time"][i] == 0.0 and not np.array_equal(info["final_obs"][i], obs[i])
    with pytest.raises(ValueError):
        venv.step(np.full((2, 4), np.nan))


def test_batched_env_partial_reset_when_autoreset_is_disabled():
    venv = TruckCraneVectorEnv(num_envs=3, autoreset_mode=AutoresetMode.DISABLED)
    obs0, _ = venv.reset(seed=1)
    for _ in range(5):
        venv.step(np.ones((3, 4)))
    obs, info = venv.reset(options={"reset_mask": np.array([False, True, False])})
    assert info["time"].tolist() == [0.5, 0.0, 0.5]
    assert pickle.loads(pickle.dumps(venv)).num_envs == 3


def test_batched_env_state_rows_survive_pickling_and_a_stiffer_crane():
    """The cranes' state is one array (the engine's rows) with X, U, ... as views of it: a pickled copy steps
    as the original, and a partial reset to a crane that needs more substeps (a stiffer one) keeps
    the other cranes' state bit for bit, in rows of the same length (the work array does not depend
    on the substep count)."""
    params = CraneParams(chassis_torsional_stiffness=1e12, outrigger_stiffness=1e10, ground_stiffness=1e10,
                         bearing_rigidity=1e11)
    soft = {"bearing_rigidity": 1e7, "ground_stiffness": 1e8}
    venvs = [TruckCraneVectorEnv(num_envs=2, params=params) for _ in range(2)]
    for venv in venvs:
        venv.reset(seed=1, options=soft)
    action = np.array([[0.5, 0.2, -0.3, 0.1], [-0.4, 0.0, 0.6, 0.0]], np.float32)
    for venv in venvs:
        venv.step(action)
    clone = pickle.loads(pickle.dumps(venvs[0]))
    a, b = venvs[0].step(action), clone.step(action)
    for x, y in zip(a[:4], b[:4], strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(clone.engine.X, venvs[0].engine.X)
    assert not np.shares_memory(clone.engine.S, venvs[0].engine.S) and np.shares_memory(clone.engine.X,
                                                                                         clone.engine.S)
    venvs[1].step(action)
    work = venvs[0].engine.S.shape[1]
    venvs[0].reset(options={"reset_mask": np.array([False, True]), "bearing_rigidity": 1e11,
                            "ground_stiffness": 1e10})
    assert venvs[0].engine.S.shape[1] == work
    for _ in range(2):
        (obs0, r0, _, _, info0), (obs1, r1, _, _, info1) = (venv.step(action) for venv in venvs)
        np.testing.assert_array_equal(obs0[0], obs1[0])
        assert r0[0] == r1[0] and info0["time"][0] == info1["time"][0]
        np.testing.assert_array_equal(info0["min_xi"][0], info1["min_xi"][0])


def test_sb3_vec_env_adapter_trains_ppo():
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnv

    from crane_env.envs import make_sb3_vec_env

    torch.set_num_threads(1)
    venv = make_sb3_vec_env("TruckCrane/Slew-v0", n_envs=4, seed=0)
    assert isinstance(venv, VecEnv)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    obs = venv.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (4, 4)
    # done cranes: reset observation returned, the last one in the info
    inner = venv.venv.venv
    inner.reset(seed=0, options={k: np.full(4, v) for k, v in TIP_OPTIONS.items()})
    for _ in range(400):
        obs, rewards, dones, infos = venv.step(np.tile(TIP_ACTION, (4, 1)))
        if dones.any():
            break
    i = int(np.argmax(dones))
    assert "terminal_observation" in infos[i] and infos[i]["stability"] == "unstable"
    assert not infos[i]["TimeLimit.truncated"] and "episode" in infos[i]


def test_sb3_infos_are_each_cranes_own_the_ended_episodes_last_the_others_this_steps():
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode

    from crane_env.envs import make_sb3_vec_env

    options = {k: np.full(4, v) for k, v in TIP_OPTIONS.items()}
    venv = make_sb3_vec_env("TruckCrane/Slew-v0", n_envs=4, monitor=False)
    raw = gym.make_vec("TruckCrane/Slew-v0", num_envs=4, vectorization_mode="vector_entry_point",
                       autoreset_mode=AutoresetMode.SAME_STEP)
    venv.venv.reset(seed=0, options=options)
    raw.reset(seed=0, options=options)
    actions = np.stack([TIP_ACTION, TIP_ACTION, np.zeros(4, np.float32), np.zeros(4, np.float32)])
    for _ in range(400):  # the first two cranes tip, the others stand still
        obs, _, dones, infos = venv.step(actions)
        raw_obs, _, term, trunc, info = raw.step(actions)
        np.testing.assert_array_equal(obs, raw_obs)
        if dones.any():
            break
    assert dones[:2].all() and not dones[2:].any()
    for i in range(4):
        source = info["final_info"] if dones[i] else info
        assert set(infos[i]) - {"terminal_observation", "TimeLimit.truncated"} == set(venv.venv.sb3_info_keys)
        for k in venv.venv.sb3_info_keys:
            np.testing.assert_array_equal(np.asarray(infos[i][k]), np.asarray(source[k][i]), err_msg=k)
        assert ("terminal_observation" in infos[i]) == bool(dones[i])
    assert infos[0]["stability"] == "unstable" and infos[2]["stability"] == "stable"
    np.testing.assert_array_equal(infos[0]["terminal_observation"], info["final_obs"][0])


def test_env_class_rejects_bad_arguments():
    with pytest.raises(ValueError, match="task"):
        TruckCraneEnv(task="dance")
    with pytest.raises(ValueError, match="render_mode"):
        TruckCraneEnv(render_mode="ascii")
    with pytest.raises(ValueError):
        TruckCraneEnv(time_cost=-1.0)
    with pytest.raises(ValueError):
        TruckCraneEnv(utilisation_range=(1.5, 0.5))
