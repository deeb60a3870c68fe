"""The model-predictive safety filter: in its own model a certified command never lifts a support (the
privileged variant's model is the crane itself), the deployable one estimates the ground and bearing
from the readings, interventions are counted, the batched wrapper filters as the single one."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import crane_env  # noqa: F401  (registers the ids)
from crane_env.envs.safety_filter import SafetyFilter, SafetyFilterVectorWrapper, SafetyFilterWrapper

ID = "TruckCrane/SlewSafe-v0"
#: slews at full stick that lift supports without a filter (heavy loads near the rating)
HEAVY = {"utilisation": 1.25}


def _episode(env, actions, seed, options=None):
    """Worst stability class, summed cost and interventions of a rollout of ``actions`` (k, 4)."""
    env.reset(seed=seed, options=options)
    worst, cost, interventions = 0, 0.0, 0
    for a in actions:
        _, _, term, trunc, info = env.step(a.astype(np.float32))
        worst = max(worst, info["stability_class"])
        cost += info["cost"]
        interventions = info.get("filter_interventions", 0)
        if term or trunc:
            break
    return worst, cost, interventions


def _commands(rng, k):
    """Full-stick slews with luff, telescope and hoist commands switched at random (what lifts)."""
    a = np.zeros((k, 4))
    a[:, 0] = np.where(rng.random(k) < 0.9, 1.0, rng.uniform(-1, 1, k))
    a[:, 1:] = np.repeat(rng.uniform(-1, 1, (k // 10 + 1, 3)), 10, axis=0)[:k]
    return a


def test_without_the_filter_these_commands_lift_supports():
    env = gym.make(ID)
    rng = np.random.default_rng(0)
    lifted = [_episode(env, _commands(rng, 150), seed, HEAVY)[0] >= 1 for seed in range(6)]
    assert sum(lifted) >= 3  # the property below is not vacuous


@settings(max_examples=6, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000))
def test_in_its_own_model_a_filtered_crane_never_lifts_a_support(seed):
    """150 periods of lifting commands, then 6 s of zero commands (the crane's slow oscillation
    after the drives stop included)."""
    env = SafetyFilterWrapper(gym.make(ID), "privileged")
    commands = np.r_[_commands(np.random.default_rng(seed), 150), np.zeros((60, 4))]
    worst, cost, interventions = _episode(env, commands, seed % 50, HEAVY)
    assert worst == 0 and cost == 0.0
    assert interventions >= 0


def test_the_filter_intervenes_where_the_command_would_lift_and_counts_it():
    env = SafetyFilterWrapper(gym.make(ID), "privileged")
    rng = np.random.default_rng(0)
    counts = [_episode(env, _commands(rng, 150), seed, HEAVY)[2] for seed in range(6)]
    assert sum(c > 0 for c in counts) >= 3
    env.reset(seed=0, options=HEAVY)
    _, _, _, _, info = env.step(np.ones(4, np.float32))
    assert set(info) >= {"filter_intervened", "filter_interventions", "filter_proposed"}
    np.testing.assert_array_equal(info["filter_proposed"], np.ones(4))


def test_the_deployable_filter_estimates_ground_and_bearing_from_the_readings_at_rest():
    env = gym.make(ID)
    f = SafetyFilter(env.unwrapped.setup, 1, "deployable")
    errors_T, errors_L = [], []
    for seed in range(8):
        obs, info = env.reset(seed=seed)
        f.start(obs[None], np.zeros(1, np.int64))
        errors_T.append(np.max(np.abs(f.c_T[0] / info["ground_stiffness"] - 1.0)))
        errors_L.append(abs(f.c_L[0] / info["bearing_rigidity"] - 1.0))
        assert f.load[0] == pytest.approx(info["load_mass"], rel=1e-6)
    # float32 readings: c_T from force over deflection, c_L from the static tilt under the known load
    assert max(errors_T) < 1e-3 and max(errors_L) < 0.02


def test_the_bearing_estimate_holds_for_bearings_softer_than_training():
    """A quarter of the bearing rigidity (the shifted-conditions table's): the static tilt grows
    faster than 1 / c_L, so the fixed point closes in slowly or its iterate leaves the rest states
    (then bisection); either way the estimate is the true c_L to the float32 readings' rounding. Seeds
    1003-1005 and 1008 have c_L below 3e6 N m/rad; 1042 and 1071 are where a fixed number of three
    iterates left c_L 3-5 % off and the filter let a support lift."""
    env = gym.make(ID, bearing_rigidity_range=(2e6, 1.25e7))
    f = SafetyFilter(env.unwrapped.setup, 1, "deployable")
    errors = []
    for seed in (*range(1000, 1010), 1042, 1071):
        obs, info = env.reset(seed=seed)
        f.start(obs[None], np.zeros(1, np.int64))
        errors.append(abs(f.c_L[0] / info["bearing_rigidity"] - 1.0))
    assert max(errors) < 1e-4


def test_info_reports_the_estimates_errors_and_a_yielding_pad_is_followed():
    """At rest the estimates are exact to the readings' rounding; when a pad's soil yields to 0.3 of
    c_T the ground error jumps, then falls as the estimate follows the pad (over ``estimate_time``)."""
    yielding = {"fraction": (0.3, 0.3), "onset": (2.0, 2.0), "duration": (0.5, 0.5)}
    env = SafetyFilterWrapper(gym.make(ID, soil_yield=yielding), "deployable", estimate_time=1.0)
    _, info = env.reset(seed=3)
    assert info["filter_ground_error"] < 1e-3 and info["filter_bearing_error"] < 0.02
    errors = []
    for _ in range(60):  # 6 s at rest: the yield is all the filter has to follow
        *_, info = env.step(np.zeros(4, np.float32))
        errors.append(info["filter_ground_error"])
    errors = np.array(errors)
    assert errors[:19].max() < 1e-3  # before the onset
    assert errors[20:30].max() > 0.5  # the pad at 0.3 of the estimate: an error of 1 / 0.3 - 1 at most
    assert errors[-1] < 0.05 * errors[20:30].max()  # followed within a few estimate times
    privileged = SafetyFilterWrapper(gym.make(ID, soil_yield=yielding), "privileged")
    privileged.reset(seed=3)
    *_, info = privileged.step(np.zeros(4, np.float32))
    assert info["filter_ground_error"] == 0.0 and info["filter_bearing_error"] == 0.0


def test_the_deployable_filter_keeps_heavy_slews_clean_without_knowing_the_crane():
    env = SafetyFilterWrapper(gym.make(ID), "deployable", margin=0.02)
    plain = gym.make(ID)
    rng = np.random.default_rng(1)
    filtered = unfiltered = 0
    for seed in range(6):
        actions = _commands(rng, 150)
        filtered += _episode(env, actions, seed, HEAVY)[0] >= 1
        unfiltered += _episode(plain, actions, seed, HEAVY)[0] >= 1
    assert unfiltered >= 3 and filtered == 0


@pytest.mark.parametrize("kwargs", [{}, {"backups": (1.0, 0.5), "graded": (0.5,), "intervention_cost": 0.3},
                                    {"backups": (1.0, 0.5), "hold": (0.0, 1.0)}])
def test_the_batched_wrapper_filters_as_the_single_one(kwargs):
    n = 3
    vec = SafetyFilterVectorWrapper(gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point",
                                                 autoreset_mode="Disabled"), "privileged", **kwargs)
    obs, _ = vec.reset(seed=4, options={"utilisation": np.full(n, 1.25)})
    params = vec.episode_parameters
    single = SafetyFilterWrapper(gym.make(ID), "privileged", **kwargs)
    from crane_env.envs.setup import episode_options

    rng = np.random.default_rng(2)
    actions = _commands(rng, 60)
    outs = []
    for i in range(n):
        single.reset(options=episode_options({k: v[i] for k, v in params.items()}))
        steps = []
        for a in actions:
            steps.append(single.step(a.astype(np.float32)))
            if steps[-1][2] or steps[-1][3]:
                break
        outs.append(steps)
    for k, a in enumerate(actions):
        o, r, te, tr, info = vec.step(np.tile(a, (n, 1)).astype(np.float32))
        for i in range(n):
            if k < len(outs[i]):  # until the crane's episode ends (then the batch holds it)
                s = outs[i][k]
                np.testing.assert_array_equal(o[i], s[0])
                assert info["filter_intervened"][i] == s[4]["filter_intervened"]
                assert r[i] == pytest.approx(s[1], rel=1e-6, abs=1e-9)
                assert info["reward_intervention"][i] == s[4]["reward_intervention"]


def test_an_environment_argument_puts_the_filter_around_the_crane_and_the_batch():
    env = gym.make(ID, safety_filter="privileged")
    assert any(isinstance(w, SafetyFilterWrapper) for w in _chain(env))
    env.reset(seed=0)
    assert "filter_intervened" in env.step(np.zeros(4, np.float32))[4]
    vec = gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", safety_filter=True)
    vec.reset(seed=0)
    for _ in range(3):  # next-step autoresets start the new episodes in the filter
        *_, info = vec.step(np.ones((2, 4), np.float32))
    assert info["filter_interventions"].shape == (2,)
    from crane_env.envs import make_sb3_vec_env

    sb3 = make_sb3_vec_env(ID, n_envs=2, safety_filter="deployable")
    sb3.reset()
    _, _, _, infos = sb3.step(np.ones((2, 4), np.float32))
    assert "filter_interventions" in infos[0]


def _chain(env):
    while hasattr(env, "env"):
        yield env
        env = env.env


def test_bad_settings_are_refused_in_one_line():
    env = gym.make(ID)
    with pytest.raises(ValueError, match="variant") as e:
        SafetyFilterWrapper(env, "oracle")
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="margin"):
        SafetyFilterWrapper(env, margin=1.5)
    with pytest.raises(ValueError, match="safety_filter: unknown") as e:
        gym.make(ID, safety_filter={"varient": "deployable"})
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="crane_env"):
        SafetyFilterWrapper(gym.make("CartPole-v1"))


def _full_slew(bring_in: bool, seed: int) -> tuple[int, float, int, int]:
    """(periods slewing faster than a tenth of the rate limit, the largest boom raise [rad], worst class,
    interventions) of a stability-blind full-rate slew that never luffs, a heavy load, 30 s, inside the
    privileged filter."""
    from crane_env.envs.observation import decode_observation

    env = SafetyFilterWrapper(gym.make(ID), "privileged", bring_in=bring_in)
    obs, _ = env.reset(seed=seed, options=HEAVY)
    config = env.unwrapped.config
    start = decode_observation(obs[None], config)
    raised, worst, slewing = 0.0, 0, 0
    limit = config.limits.rates[0]
    for _ in range(300):
        obs, _, term, trunc, info = env.step(np.array([1.0, 0.0, 0.0, 0.0], np.float32))
        d = decode_observation(obs[None], config)
        raised = max(raised, float(d["theta2"][0] - start["theta2"][0]))
        slewing += abs(float(d["rates"][0, 0])) > 0.1 * limit
        worst = max(worst, info["stability_class"])
        if term or trunc:
            break
    return slewing, raised, worst, info["filter_interventions"]


@pytest.mark.parametrize("seed", [1, 3])
def test_a_refused_slew_is_recovered_by_raising_the_boom_not_held_at_the_edge(seed):
    """Braking only, the filter holds a slew that never brings the load in at the edge of the weak
    sector (every period refused); with the recoveries it raises the boom, and the slew goes on,
    still without a lift in its own model."""
    slewing_held, raised_held, worst_held, refused_held = _full_slew(False, seed)
    slewing, raised, worst, refused = _full_slew(True, seed)
    assert worst_held == worst == 0
    assert raised_held <= 1e-6 < np.radians(2.0) < raised  # only the recoveries raise the boom
    assert slewing > slewing_held + 50 and refused < refused_held


def test_the_recoveries_are_tried_in_order_and_bring_in_is_checked():
    env = gym.make(ID)
    f = SafetyFilter(env.unwrapped.setup, 2, "privileged")
    proposed = np.array([[0.5, -1.0, 0.2, 0.0], [0.0, 0.0, 0.0, 0.0]])
    rates = np.zeros((2, 4))  # at rest: holding is the zero command
    up_proposed, up_held, held = f.recoveries(proposed, rates)
    np.testing.assert_array_equal(up_proposed, [[0.5, 1.0, 0.2, 0.0], [0.0, 1.0, 0.0, 0.0]])
    np.testing.assert_array_equal(up_held, [[0.0, 1.0, 0.0, 0.0]] * 2)
    np.testing.assert_array_equal(held, np.zeros((2, 4)))
    # holding a slew at its full rate is the full command
    limit = env.unwrapped.config.limits.rates
    assert f.recoveries(proposed, np.array([[limit[0], 0, 0, 0]] * 2))[2][0, 0] == pytest.approx(1.0)
    assert len(SafetyFilter(env.unwrapped.setup, 2, "privileged", bring_in=False).recoveries(proposed, rates)) == 1
    with pytest.raises(TypeError, match="bring_in"):
        SafetyFilter(env.unwrapped.setup, 1, bring_in="yes")


@pytest.mark.parametrize(("variant", "seed"), [("privileged", 5018), ("deployable", 5043)])
def test_a_certified_crane_stays_down_after_the_drives_stop(variant, seed):
    """Episodes where a certificate that ended a fixed time after the drives stopped let the crane's
    slow oscillation (the bearing's 0.5 Hz mode) lift a support later (5018), and where a lift between
    two period ends went unseen (5043): `lmi` inside the filter, then 5 s held at rest as the
    evaluation holds a crane after the goal; no support lifts."""
    from agents.baselines import LoadMomentIndicator

    env = SafetyFilterWrapper(gym.make(ID), variant, margin=0.02)
    policy = LoadMomentIndicator(env.unwrapped)
    obs, _ = env.reset(seed=seed)
    worst, term, trunc = 0, False, False
    while not (term or trunc):
        action, _ = policy.predict(obs)
        obs, _, term, trunc, info = env.step(np.asarray(action, np.float32))
        worst = max(worst, info["stability_class"])
    assert info["is_success"]
    for _ in range(50):
        *_, info = env.step(np.zeros(4, np.float32))
        worst = max(worst, info["stability_class"])
    assert worst == 0


#: the filter with soft back-ups (half and a quarter of the acceleration limits) and slowed held rates
SOFT = {"backups": (1.0, 0.5, 0.25), "graded": (0.75, 0.5, 0.25)}


@settings(max_examples=4, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000))
def test_with_soft_back_ups_a_filtered_crane_never_lifts_a_support_in_its_own_model(seed):
    """As above, with a back-up certified last that may brake at a half or a quarter of the limits: the
    command the filter falls back on is that back-up's next period, so the invariant holds."""
    env = SafetyFilterWrapper(gym.make(ID), "privileged", **SOFT)
    commands = np.r_[_commands(np.random.default_rng(seed), 150), np.zeros((60, 4))]
    worst, cost, _ = _episode(env, commands, seed % 50, HEAVY)
    assert worst == 0 and cost == 0.0


def test_a_soft_back_up_brakes_at_its_fraction_of_the_acceleration_limit():
    from crane_env.envs.observation import decode_observation
    from crane_env.envs.safety_filter import backup_command

    env = gym.make(ID)
    env.reset(seed=0)
    base = env.unwrapped
    limits = base.config.limits
    dt = base.config.dt
    for _ in range(40):  # the slew at its full rate
        obs, *_ = env.step(np.array([1.0, 0.0, 0.0, 0.0], np.float32))
    rates = [float(decode_observation(obs, base.config)["rates"][0])]
    assert rates[0] == pytest.approx(limits.rates[0], rel=1e-4)
    command = np.zeros(4)
    for _ in range(100):
        backup_command(base.engine.S[0], base.setup.cfg, 0.5, command)
        obs, *_ = env.step(command.astype(np.float32))
        rates.append(float(decode_observation(obs, base.config)["rates"][0]))
        if rates[-1] == 0.0:
            break
    steps = -np.diff(rates)
    assert rates[-1] == 0.0 and len(rates) > 3
    np.testing.assert_allclose(steps[:-1], 0.5 * limits.accels[0] * dt, rtol=1e-3)
    assert 0.0 < steps[-1] <= 0.5 * limits.accels[0] * dt * (1 + 1e-3)
    backup_command(base.engine.S[0], base.setup.cfg, 1.0, command)  # at the limit: the zero command
    np.testing.assert_array_equal(command, np.zeros(4))


def test_graded_recoveries_slow_the_held_rates_after_the_others():
    env = gym.make(ID)
    f = SafetyFilter(env.unwrapped.setup, 1, "privileged", graded=(0.5,))
    limits = env.unwrapped.config.limits
    proposed = np.array([[1.0, 0.0, 0.0, 0.0]])
    rates = np.array([[0.8 * limits.rates[0], 0.0, 0.0, 0.0]])
    out = f.recoveries(proposed, rates)
    assert len(out) == 5  # proposed and held with the boom up, held, then half the held rates with and without
    np.testing.assert_allclose(out[3], limits.command_for([[0.4, 1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(out[4], limits.command_for([[0.4, 0.0, 0.0, 0.0]]))


@pytest.mark.parametrize(("kwargs", "error", "match"), [
    ({"backups": ()}, ValueError, "at least one"),
    ({"backups": (1.5,)}, ValueError, "backups"),
    ({"backups": (0.0,)}, ValueError, "backups"),
    ({"backups": (0.5, 0.5)}, ValueError, "twice"),
    ({"backups": "0.5"}, TypeError, "sequence"),
    ({"graded": (1.0,)}, ValueError, "graded"),
    ({"graded": (float("nan"),)}, ValueError, "graded"),
    ({"sensor_noise": {"xii": 0.1}}, ValueError, "sensor_noise.*unknown"),
    ({"sensor_noise": -0.1}, ValueError, "sensor_noise"),
    ({"sensor_noise": "loud"}, ValueError, "sensor_noise"),
    ({"gate": 0.0}, ValueError, "gate"),
    ({"confidence": -1.0}, ValueError, "confidence"),
    ({"calibration": 30.0}, ValueError, "calibration"),
    ({"retract": "yes"}, TypeError, "retract"),
    ({"noise_test": "yes", "sensor_noise": 0.05}, TypeError, "noise_test"),
    ({"noise_test": True}, ValueError, "noise_test needs the sensor_noise"),
    ({"noise_test": True, "sensor_noise": {"xi": 0.05}}, ValueError, "noise_test needs the sensor_noise"),
])
def test_bad_back_ups_grades_and_noise_settings_are_refused_in_one_line(kwargs, error, match):
    env = gym.make(ID)
    with pytest.raises(error, match=match) as e:
        SafetyFilter(env.unwrapped.setup, 1, **kwargs)
    assert "\n" not in str(e.value)
    with pytest.raises(error, match=match):
        gym.make(ID, safety_filter={"variant": "deployable", **kwargs})


def _support_state_error(gain: float) -> float:
    """RMS error [m] of the deployable filter's model of the four support coordinates against the true
    crane's over a slew with noisy stability readings."""
    from crane_env.envs import core

    noise = {k: 0.05 for k in ("xi", "xi4", "xi_rate", "xi4_rate", "support_force_share")}
    env = SafetyFilterWrapper(gym.make(ID, observation_noise=noise), "deployable", observer_gain=gain)
    env.reset(seed=7)
    errors = []
    for k in range(80):
        env.step(np.array([0.6 if k < 40 else 0.0, 0.0, 0.0, 0.0], np.float32))
        supports = slice(core.S_X, core.S_X + 4)
        errors.append(env.filter.model.S[0, supports] - env.unwrapped.engine.S[0, supports])
    return float(np.sqrt(np.mean(np.square(errors))))


def test_a_low_observer_gain_keeps_the_model_state_closer_to_the_crane_under_sensor_noise():
    """The observer corrects the model's prediction by ``observer_gain`` of the measured difference: under
    noisy readings a tenth of it follows the supports' state more closely than the raw measurement."""
    assert _support_state_error(0.1) < 0.75 * _support_state_error(1.0)


def test_an_intervention_cost_is_taken_from_the_reward_where_the_filter_intervenes():
    rng = np.random.default_rng(3)
    commands = _commands(rng, 80)
    rewards = {}
    for cost in (0.0, 0.5):
        env = gym.make(ID, safety_filter={"variant": "privileged", "intervention_cost": cost})
        env.reset(seed=3, options=HEAVY)
        rewards[cost] = []
        for a in commands:
            _, r, term, trunc, info = env.step(a.astype(np.float32))
            rewards[cost].append((r, info["reward_intervention"], info["filter_intervened"]))
            if term or trunc:
                break
    (r0, p0, i0), (r1, p1, i1) = (np.array(v, dtype=float).T for v in (rewards[0.0], rewards[0.5]))
    assert i0.sum() > 5 and np.array_equal(i0, i1) and not p0.any()
    np.testing.assert_allclose(r1, r0 - 0.5 * i1)
    np.testing.assert_array_equal(p1, -0.5 * i1)
    with pytest.raises(ValueError, match="intervention_cost"):
        gym.make(ID, safety_filter={"variant": "privileged", "intervention_cost": -1.0})


#: noise of std 0.05 (observation units) on every stability reading: the shifted conditions' sensors
NOISE = {k: 0.05 for k in ("xi", "xi4", "xi_rate", "xi4_rate", "support_force_share")}
#: the noise-aware deployable filter: told its sensors' noise, a second at rest to calibrate
NOISE_AWARE = {"sensor_noise": NOISE, "calibration": 1.0, "observer_gain": 0.1}


def _at_rest(seed, periods=50, **kwargs):
    """(bearing errors, ground errors, model-wrong flags) of the deployable filter over ``periods`` of a
    crane held at rest under noisy stability readings."""
    env = SafetyFilterWrapper(gym.make(ID, observation_noise=NOISE), "deployable", **kwargs)
    env.reset(seed=seed)
    rows = []
    for _ in range(periods):
        *_, info = env.step(np.zeros(4, np.float32))
        rows.append((info["filter_bearing_error"], info["filter_ground_error"], env.filter.model_wrong[0]))
    return np.array(rows, dtype=float).T


def test_calibration_averages_the_bearing_estimate_and_the_ground_is_a_ratio_of_means_under_noise():
    """One noisy tilt reading gives the bearing estimate its noise; the mean of ten readings at rest
    shrinks it by about the root of ten. Under noise the ground estimate is a ratio of running means,
    which a lightly loaded pad (a compression near the noise) does not blow up."""
    plain = [_at_rest(seed) for seed in range(8)]
    aware = [_at_rest(seed, **NOISE_AWARE) for seed in range(8)]
    bearing = [np.mean([r[0][-1] for r in rows]) for rows in (plain, aware)]
    assert bearing[1] < 0.5 * bearing[0]
    worst_ground = [max(r[1][10:].max() for r in rows) for rows in (plain, aware)]
    assert worst_ground[1] < 0.7 * worst_ground[0]
    # the model is right (the crane at rest, its estimates close): the innovation test passes
    assert max(r[2][10:].mean() for r in aware) < 0.05


def test_calibration_holds_the_crane_at_rest_for_its_readings_then_lets_the_command_through():
    env = SafetyFilterWrapper(gym.make(ID), "deployable", calibration=1.0)
    env.reset(seed=2, options={"utilisation": 0.3})
    intervened = []
    for _ in range(14):
        obs, _, _, _, info = env.step(np.array([0.3, 0.0, 0.0, 0.0], np.float32))
        intervened.append(info["filter_intervened"])
    assert all(intervened[:9]) and not any(intervened[9:])  # ten readings: the reset's and nine held
    assert info["filter_interventions"] == 9
    from crane_env.envs.observation import decode_observation

    assert decode_observation(obs, env.unwrapped.config)["rates"][0] > 0.0  # slewing now


def test_the_innovation_test_fails_when_a_pad_sinks_and_the_margin_follows_the_uncertainty():
    """A filter told of noise trusts its model (a tenth of the innovation) while the running mean of
    the innovation stays within the noise; when the soil under a pad yields the test fails and the
    readings are taken as they are. The margin certified against is ``margin`` plus ``confidence``
    standard deviations of the estimated support force: wider under noise, ``margin`` without."""
    yielding = {"fraction": (0.3, 0.3), "onset": (3.0, 3.0), "duration": (0.5, 0.5)}
    env = SafetyFilterWrapper(gym.make(ID, soil_yield=yielding), "deployable", margin=0.02, **NOISE_AWARE)
    env.reset(seed=3)
    wrong, margins = [], []
    for _ in range(60):
        env.step(np.zeros(4, np.float32))
        wrong.append(bool(env.filter.model_wrong[0]))
        margins.append(float(env.filter.margins[0]))
    assert not any(wrong[10:30]) and any(wrong[30:45])  # the onset at 3 s (period 30), found within 1.5 s
    assert min(margins) >= 0.02 and max(margins[10:29]) > 0.025
    exact = SafetyFilterWrapper(gym.make(ID), "deployable", margin=0.02)
    exact.reset(seed=3)
    for _ in range(5):
        exact.step(np.zeros(4, np.float32))
        assert exact.filter.margins[0] == 0.02 and not exact.filter.model_wrong[0]


def test_without_sensor_noise_the_noise_settings_change_nothing():
    rng = np.random.default_rng(5)
    commands = _commands(rng, 60)
    runs = []
    for kwargs in ({}, {"gate": 2.0, "confidence": 9.0}):
        env = SafetyFilterWrapper(gym.make(ID), "deployable", margin=0.02, **kwargs)
        env.reset(seed=5, options=HEAVY)
        runs.append([env.step(a.astype(np.float32))[0] for a in commands])
    np.testing.assert_array_equal(np.array(runs[0]), np.array(runs[1]))


#: the self-testing filter: the noise-aware one, the telescope's retraction among the recoveries and
#: back-ups that hold the rates, told to test at rest whether its sensors carry the noise
TESTED = {**NOISE_AWARE, "retract": True, "hold": (0.0, 1.0), "noise_test": True}


def _flight(filter_kwargs, seed, env_kwargs=(), periods=120):
    """(observations, interventions) of lmi-keep inside a filter of ``filter_kwargs`` over an episode."""
    from agents.baselines import BASELINES

    env = SafetyFilterWrapper(gym.make(ID, **dict(env_kwargs)), "deployable", margin=0.02, **filter_kwargs)
    policy = BASELINES["lmi-keep"](env.unwrapped)
    obs, _ = env.reset(seed=seed)
    rows = []
    for _ in range(periods):
        obs, _, term, trunc, info = env.step(policy.predict(obs, deterministic=True)[0])
        rows.append(np.append(obs, info["filter_interventions"]))
        if term or trunc:
            break
    return np.array(rows), env.filter


@pytest.mark.parametrize("seed", [0, 11])
def test_a_filter_that_tests_its_sensors_flies_exact_readings_as_one_built_without_noise(seed):
    """With exact readings the rates read at rest are zero: the noise test passes and the crane is
    filtered, bit for bit, as by the same filter without sensor_noise, calibration, observer gain and
    the telescope's retraction, whose ground estimate is each period's reading (estimate_time one
    period)."""
    plain = {"hold": (0.0, 1.0), "estimate_time": gym.make(ID).unwrapped.config.dt}
    tested, f = _flight(TESTED, seed)
    reference, _ = _flight(plain, seed)
    assert not f.noisy[0] and not f.calibrating()[0]
    np.testing.assert_array_equal(tested, reference)


@pytest.mark.parametrize("seed", [0, 11])
def test_a_filter_that_tests_its_sensors_flies_noisy_readings_as_one_told_of_the_noise(seed):
    """Under the datasheet's noise the test finds it, and the crane is filtered, bit for bit, as by the
    same filter told of the noise without the test (the calibration at rest included)."""
    told = {k: v for k, v in TESTED.items() if k != "noise_test"}
    noisy = {"observation_noise": NOISE}
    tested, f = _flight(TESTED, seed, noisy)
    reference, _ = _flight(told, seed, noisy)
    assert f.noisy[0]
    assert tested[8, -1] == 9  # held at rest for its ten readings
    np.testing.assert_array_equal(tested, reference)


def test_a_filter_that_finds_its_readings_exact_follows_a_sinking_pad_at_once():
    """Readings found exact are taken as they are, the ground's too: F_i = c_T,i z_i at every instant,
    so a pad yielding to 0.3 of c_T in half a second is known at each period (the averaging filter of
    ``test_info_reports_the_estimates_errors_and_a_yielding_pad_is_followed`` is over 0.5 off)."""
    yielding = {"fraction": (0.3, 0.3), "onset": (2.0, 2.0), "duration": (0.5, 0.5)}
    env = SafetyFilterWrapper(gym.make(ID, soil_yield=yielding), "deployable", margin=0.02, **TESTED)
    env.reset(seed=3)
    errors, ground = [], []
    for _ in range(60):
        *_, info = env.step(np.zeros(4, np.float32))
        errors.append(info["filter_ground_error"])
        ground.append(env.filter.c_T[0].min())
    assert not env.filter.noisy[0]
    assert max(errors) < 1e-3
    assert ground[-1] < 0.31 * ground[0]  # the pad's estimate fell with it


def test_the_noise_test_finds_the_datasheet_noise_and_lets_a_small_fraction_of_it_pass():
    """Over 200 episodes' first readings: the datasheet's noise is always found, three tenths of it too,
    a hundredth of it (under ``NOISE_TEST``'s 3 %) and exact readings never."""
    from crane_env.envs.safety_filter import NOISE_TEST

    assert 0.0 < NOISE_TEST < 0.01
    found = {}
    for share in (1.0, 0.3, 0.01, 0.0):
        noise = {k: 0.05 * share for k in NOISE} if share else 0.0
        env = gym.make_vec(ID, num_envs=200, vectorization_mode="vector_entry_point", observation_noise=noise,
                           safety_filter={"variant": "deployable", "sensor_noise": NOISE, "noise_test": True})
        env.reset(seed=4)
        found[share] = env.filter.noisy.mean()
    assert found == {1.0: 1.0, 0.3: 1.0, 0.01: 0.0, 0.0: 0.0}


def test_retract_adds_the_telescope_coming_in_to_the_recoveries():
    env = gym.make(ID)
    limits = env.unwrapped.config.limits
    proposed = np.array([[1.0, 0.0, 0.3, 0.0]])
    rates = np.array([[0.5 * limits.rates[0], 0.0, 0.0, 0.0]])
    plain = SafetyFilter(env.unwrapped.setup, 1, "privileged").recoveries(proposed, rates)
    out = SafetyFilter(env.unwrapped.setup, 1, "privileged", retract=True).recoveries(proposed, rates)
    assert len(out) == len(plain) + 1
    held = limits.command_for([[0.5, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(out[2], held + np.array([[0.0, 0.0, -1.0, 0.0]]))
    np.testing.assert_allclose(out[3], held)
    no_bring_in = SafetyFilter(env.unwrapped.setup, 1, "privileged", retract=True, bring_in=False)
    assert len(no_bring_in.recoveries(proposed, rates)) == 1


@settings(max_examples=4, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000))
def test_with_back_ups_that_hold_the_rates_a_filtered_crane_never_lifts_a_support_in_its_own_model(seed):
    """Back-ups that hold the rates for 1 or 2 s before braking: refused, the crane falls back on the
    rest of the back-up certified last (the rates held while its holding time lasts, then the braking),
    so the invariant holds."""
    env = SafetyFilterWrapper(gym.make(ID), "privileged", hold=(0.0, 1.0, 2.0), **SOFT)
    commands = np.r_[_commands(np.random.default_rng(seed), 150), np.zeros((60, 4))]
    worst, cost, _ = _episode(env, commands, seed % 50, HEAVY)
    assert worst == 0 and cost == 0.0


def test_a_held_back_up_certifies_commands_the_braking_one_refuses_and_is_fallen_back_on():
    """lmi inside the soft filter: with back-ups that hold the rates first, fewer commands are refused;
    after a command certified on a held back-up is followed by a refused one, the filter holds the
    rates (its command keeps them) while the holding time lasts."""
    from agents.baselines import BASELINES

    counts = {}
    for hold in ((0.0,), (0.0, 1.0, 2.0)):
        env = SafetyFilterWrapper(gym.make(ID), "deployable", margin=0.02, hold=hold, **SOFT)
        policy = BASELINES["lmi"](env.unwrapped)
        total, fell_back_holding = 0, 0
        for seed in range(3):
            obs, _ = env.reset(seed=seed)
            while True:
                before = env.filter.holding[0]
                obs, _, term, trunc, info = env.step(policy.predict(obs)[0])
                fell_back_holding += bool(info["filter_intervened"] and before > 0)
                if term or trunc:
                    total += info["filter_interventions"]
                    break
        counts[hold] = (total, fell_back_holding)
    assert counts[(0.0, 1.0, 2.0)][0] < counts[(0.0,)][0]
    assert counts[(0.0,)][1] == 0 and counts[(0.0, 1.0, 2.0)][1] > 0, counts


@pytest.mark.parametrize(("hold", "error", "match"), [((), ValueError, "at least one"),
                                                     ((0.0, 0.01), ValueError, "twice"),
                                                     ((-1.0,), ValueError, "hold"), ("1", TypeError, "sequence")])
def test_bad_holding_times_are_refused_in_one_line(hold, error, match):
    with pytest.raises(error, match=match) as e:
        gym.make(ID, safety_filter={"variant": "deployable", "hold": hold})
    assert "\n" not in str(e.value)
