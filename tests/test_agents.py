"""The baseline controllers: SB3-like predict, they finish easy episodes, plans and the lower bound."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401  (registers the ids)
from agents.baselines import (
    BASELINES,
    BringInProfile,
    LimitProfile,
    PaperProfile,
    dominant_mode,
    lower_bound_time,
)
from agents.evaluate import evaluate, run_episode
from crane_env.control.planning import min_move_time, plan_rates, ramp_time, zv_shaper, zvd_shaper
from crane_env.envs import TruckCraneVectorEnv
from crane_env.physics import CraneModel, CraneParams, Hold, OperatingProfile
from crane_env.physics.cases import SLEW_RATE_PAPER
from crane_env.physics.profiles import SmoothRamp

#: an easy slew: light load, far from lifting anywhere
EASY = {"utilisation": 0.5, "start_angle": 0.0, "goal_angle": math.radians(160.0),
        "bearing_rigidity": 3e7, "ground_stiffness": 2e7}


@pytest.fixture(scope="module")
def env():
    e = gym.make("TruckCrane/Slew-v0")
    yield e
    e.close()


def episode(env, policy, options, seed=0):
    obs, info = env.reset(seed=seed, options=options)
    bound = lower_bound_time(env, obs)
    state = None
    while True:
        action, state = policy.predict(obs, state=state, deterministic=True)
        assert action.shape == (4,) and action.dtype == np.float32
        obs, _, term, trunc, info = env.step(action)
        if term or trunc:
            return info, bound


@pytest.mark.parametrize("name", list(BASELINES))
def test_each_baseline_finishes_an_easy_episode(env, name):
    policy = BASELINES[name](env)
    info, bound = episode(env, policy, EASY)
    assert info["is_success"] and info["stability"] != "unstable"
    assert bound <= info["time"] + 1e-9


def test_paper_profile_takes_the_papers_time_and_the_limit_profile_is_faster(env):
    info, bound = episode(env, PaperProfile(env), EASY)
    ramp = SmoothRamp(0.0, math.radians(160.0), SLEW_RATE_PAPER, t_ramp=2.0)
    assert info["time"] == pytest.approx(ramp.t_end, abs=0.25)
    fast, _ = episode(env, LimitProfile(env), EASY)
    limits = env.unwrapped.config.limits
    t_ramp = ramp_time(limits.slew_rate, limits.slew_accel)
    assert fast["time"] == pytest.approx(SmoothRamp(0, math.radians(160), limits.slew_rate, t_ramp).t_end,
                                         abs=0.25)
    assert bound < fast["time"] < info["time"] / 2.5
    assert bound == pytest.approx(min_move_time(math.radians(160.0), limits.slew_rate, limits.slew_accel),
                                  rel=1e-5)


def test_predict_takes_a_batch_and_passes_state_through():
    venv = TruckCraneVectorEnv(num_envs=3)
    obs, _ = venv.reset(seed=0)
    for make in BASELINES.values():
        policy = make(venv)
        actions, state = policy.predict(obs, state="s", episode_start=np.ones(3, bool))
        assert actions.shape == (3, 4) and state == "s"
        single, _ = policy.predict(obs[1])
        np.testing.assert_array_equal(single, actions[1])


def test_baselines_on_the_single_operation_tasks():
    for env_id, drive in (("TruckCrane/Luff-v0", 1), ("TruckCrane/Telescope-v0", 2), ("TruckCrane/Hoist-v0", 3)):
        e = gym.make(env_id)
        info, bound = episode(e, LimitProfile(e), {"utilisation": 0.5})
        assert info["is_success"], env_id
        obs, _ = e.reset(seed=0, options={"utilisation": 0.5})
        a, _ = PaperProfile(e).predict(obs)
        assert np.flatnonzero(a).tolist() in ([], [drive])


def test_bring_in_raises_the_boom_through_the_slew_and_returns(env):
    policy = BringInProfile(env)
    obs, info = env.reset(seed=0, options=dict(EASY, utilisation=1.15, goal_angle=math.radians(185.0)))
    th2_start = info["u_start"][1]
    peak = th2_start
    while True:
        action, _ = policy.predict(obs)
        obs, _, term, trunc, step_info = env.step(action)
        peak = max(peak, env.unwrapped.operating_values[0][1])
        if term or trunc:
            break
    assert step_info["is_success"] and peak > th2_start + math.radians(3.0)
    assert env.unwrapped.operating_values[0][1] == pytest.approx(th2_start, abs=1e-3)


def test_plans_cover_their_distance_within_the_acceleration_limit():
    dt = 0.1
    for dist, rate, accel in ((math.pi, 0.25, 0.1), (-0.3, 0.06, 0.03), (0.01, 0.25, 0.1)):
        for shaper in (None, zvd_shaper(1.2, 0.04), zv_shaper(3.5)):
            kwargs = {} if shaper is None else {"shaper": shaper}
            v = plan_rates(dist, rate, ramp_time(rate, accel), dt, **kwargs)
            assert v[0] == 0.0 and v[-1] == 0.0
            assert np.sum(0.5 * (v[1:] + v[:-1])) * dt == pytest.approx(dist, rel=1e-12)
            assert np.max(np.abs(np.diff(v))) <= accel * dt * (1 + 1e-9)
            assert np.max(np.abs(v)) <= rate * (1 + 1e-9)


def test_shapers_cancel_their_mode():
    for make, n in ((zv_shaper, 2), (zvd_shaper, 3)):
        f, zeta = 1.3, 0.05
        s = make(f, zeta)
        assert len(s.amplitudes) == n and sum(s.amplitudes) == pytest.approx(1.0)
        w = 2 * math.pi * f
        wd = w * math.sqrt(1 - zeta**2)
        t_end = s.times[-1]
        residual = sum(a * np.exp(zeta * w * (t - t_end)) * np.exp(1j * wd * t)
                       for a, t in zip(s.amplitudes, s.times, strict=True))
        assert abs(residual) < 1e-12


def test_min_move_time_is_bang_coast_bang():
    v, a = 0.25, 0.1
    assert min_move_time(math.pi, v, a) == pytest.approx(math.pi / v + v / a)
    assert min_move_time(0.1, v, a) == pytest.approx(2 * math.sqrt(0.1 / a))
    assert min_move_time(v * v / a, v, a) == pytest.approx(2 * v / a)
    np.testing.assert_allclose(min_move_time(np.array([0.0, -math.pi]), v, a), [0.0, math.pi / v + v / a])
    # the farthest a rest-to-rest move gets in time T (full acceleration, cruise, full braking)
    def reach(T):
        return v * (T - v / a) if T >= 2 * v / a else a * T * T / 4

    for dist in (0.05, 0.625, 1.0, 3.5):
        T = min_move_time(dist, v, a)
        assert reach(T) == pytest.approx(dist) and reach(0.99 * T) < dist


def test_dominant_mode_is_the_oscillation_a_slew_start_excites_in_a_simulation():
    """A short, sharp slew step (20 mrad in 0.16 s) then rest: the supports ring at the dominant mode's
    frequency (strongest spectral peak over the four supports, free vibration after the step)."""
    p = CraneParams()
    u = (0.0, math.radians(45.0), 12.342, 3.0)
    f, zeta = dominant_mode(p, 3000.0, u)
    model = CraneModel(p.replace(load_mass=3000.0))
    prof = OperatingProfile(theta1=SmoothRamp(0.0, 0.02, 0.25, t_ramp=0.08), theta2=Hold(u[1]), eta1=Hold(u[2]),
                            eta2=Hold(u[3]))
    res = model.simulate(prof, 6.0)
    free = res.t > 0.3
    t = res.t[free]
    best_peak, best_f = 0.0, None
    for i in range(4):
        y = res.d[free, i]
        y = y - np.polyval(np.polyfit(t, y, 2), t)
        spectrum = np.abs(np.fft.rfft(y * np.hanning(y.size), 1 << 16))
        freqs = np.fft.rfftfreq(1 << 16, t[1] - t[0])
        spectrum[freqs < 0.5] = 0.0
        if spectrum.max() > best_peak:
            best_peak, best_f = spectrum.max(), freqs[np.argmax(spectrum)]
    # the linearised mode is within 5 % of the ringing; the neighbouring modes are far from it
    assert best_f == pytest.approx(f, rel=0.05)
    modes, _ = model.natural_frequencies(np.array([*u, 0.0, 0.0]))
    others = np.delete(modes, np.argmin(np.abs(modes - f)))
    assert np.min(np.abs(others - best_f)) > 0.3 * f
    assert 0.005 < zeta < 0.1


def test_one_evaluation_loop_runs_baselines_and_sb3_models():
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    summary, records = evaluate(None, episodes=2, seed=3, policy_factory=BASELINES["limit_profile"])
    assert summary.episodes == 2 and len(records) == 2 and summary.mean_lower_bound > 0
    env = gym.make("TruckCrane/Slew-v0", time_limit=3.0)
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=16, seed=0, device="cpu")
    rec = run_episode(env, model, seed=0)
    assert rec.time == pytest.approx(3.0) and not rec.success


def test_the_hold_reference_keeps_every_drive_at_rest_and_a_yielding_pad_still_lifts_supports():
    """``--policy hold`` (not a baseline: it finishes no task) commands zero, one crane or a batch; on
    soil that yields under a pad it shows what the disturbance does to a crane that does nothing."""
    from agents.policies import resolve_policies

    (spec,) = resolve_policies(["hold"], "final", "TruckCrane/SlewSafe-v0")
    assert spec.name == "hold" and "hold" not in BASELINES
    yielding = {"fraction": (0.2, 0.2), "onset": (1.0, 1.0), "duration": (0.5, 0.5)}
    env = gym.make("TruckCrane/SlewSafe-v0", soil_yield=yielding, time_limit=8.0)
    policy = spec.make(env)
    batch, _ = policy.predict(np.zeros((3, env.observation_space.shape[0]), np.float32))
    assert batch.shape == (3, 4) and not batch.any()
    lifted = 0
    for seed in range(6):
        rec = run_episode(env, policy, seed=seed)
        assert not rec.success
        lifted += rec.cost > 0
    assert lifted >= 1
