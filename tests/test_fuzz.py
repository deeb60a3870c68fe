"""Random crane data, environment arguments, reset options and actions through both environment
paths (``TruckCraneEnv`` and ``TruckCraneVectorEnv``), issue 9.

* ``test_valid_inputs_keep_observations_in_space_and_rewards_finite``: for every validated input
  the observations lie inside ``observation_space`` and the rewards are finite (a reset may refuse
  a crane whose every draw is infeasible, with its one-line message).
* ``test_fuzz_inputs_give_finite_outputs_or_clear_errors``: anything, valid or not: either finite
  outputs inside the space or a one-line ``ValueError``/``TypeError``/``RuntimeError``, never a raw
  ``ZeroDivisionError``, numba error, ``OverflowError`` or NaN.

Both are bounded (``max_examples``, a few steps each, about a minute together on a warm numba cache);
``HYPOTHESIS_PROFILE_FUZZ=fuzz-long`` runs many more examples.
"""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from crane_env.envs.crane import TruckCraneEnv
from crane_env.envs.registry import BUILTIN_TASKS
from crane_env.envs.setup import OPTION_KEYS, YIELD_OPTIONS
from crane_env.envs.vector import TruckCraneVectorEnv
from crane_env.physics.params import CraneParams

settings.register_profile("fuzz", max_examples=12, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile("fuzz-long", max_examples=300, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
PROFILE = settings.get_profile(os.environ.get("HYPOTHESIS_PROFILE_FUZZ", "fuzz"))

FIELDS = {f.name: f for f in dataclasses.fields(CraneParams)}
# the fields that change what the environments compute most (geometry, stiffness, masses, limits)
VARIED = ("outrigger_half_span_x", "outrigger_half_span_y", "outrigger_center_x", "ground_stiffness",
          "outrigger_stiffness", "bearing_rigidity", "bearing_x", "bearing_height", "upper_mass",
          "counterweight_mass", "counterweight_x", "boom_base_mass", "boom_base_length", "boom_tele_length",
          "boom_length_max", "boom_angle_min", "boom_angle_max", "rope_length_min", "rope_length_max",
          "load_mass", "gravity", "support_damping_ratio", "bearing_damping_ratio", "chassis_torsional_stiffness")
CLEAR = (ValueError, TypeError, RuntimeError)


def field_value(name):
    lo, hi = FIELDS[name].metadata["range"]
    if lo > 0 and hi / lo > 100:  # stiffness: log-uniform
        return st.floats(math.log(lo), math.log(hi)).map(math.exp).map(lambda v: min(max(v, lo), hi))
    return st.one_of(st.floats(lo, hi), st.sampled_from([lo, hi]))


@st.composite
def crane_data(draw):
    names = draw(st.lists(st.sampled_from(VARIED), max_size=4, unique=True))
    return {n: draw(field_value(n)) for n in names}


def ranges(lo, hi):
    return st.tuples(st.floats(lo, hi), st.floats(lo, hi)).map(sorted).map(tuple)


@st.composite
def env_arguments(draw):
    kw = {"task": draw(st.sampled_from([t.name for t in BUILTIN_TASKS]))}
    if draw(st.booleans()):
        kw["time_limit"] = draw(st.floats(0.1, 30.0))
    if draw(st.booleans()):
        kw["actuator_limits"] = {"slew_rate": draw(st.floats(1e-6, 2.0)), "slew_accel": draw(st.floats(1e-6, 2.0)),
                                 "command_deadband": draw(st.floats(0.0, 0.99))}
    if draw(st.booleans()):
        kw["goal_tolerance"] = {"slew_angle": draw(st.floats(1e-6, 1.0)), "rate_fraction": draw(st.floats(1e-6, 1.0))}
    if draw(st.booleans()):
        kw["progress_weight"] = draw(st.floats(0.0, 1e6))
        kw["tip_over_cost"] = draw(st.floats(0.0, 1e6))
    if draw(st.booleans()):
        kw["utilisation_range"] = draw(ranges(0.01, 2.0))
    if draw(st.booleans()):
        kw["ground_stiffness_range"] = draw(ranges(*FIELDS["ground_stiffness"].metadata["range"]))
    if draw(st.booleans()):
        kw["slew_angle_range"] = draw(ranges(-1000.0, 1000.0))
    return kw


@st.composite
def reset_options(draw, params: CraneParams):
    single = [k for k in OPTION_KEYS if k not in YIELD_OPTIONS]  # the yielding soil: all four or none
    names = draw(st.lists(st.sampled_from(single), max_size=3, unique=True))
    if draw(st.booleans()):
        names += list(YIELD_OPTIONS)
    values = {
        "load_mass": st.floats(0.0, 2e4), "utilisation": st.floats(0.01, 2.0),
        "bearing_rigidity": st.floats(*FIELDS["bearing_rigidity"].metadata["range"]),
        "ground_stiffness": st.floats(*FIELDS["ground_stiffness"].metadata["range"]),
        "start_angle": st.floats(-1000.0, 1000.0), "goal_angle": st.floats(-1000.0, 1000.0),
        "boom_angle": st.floats(params.boom_angle_min, params.boom_angle_max),
        "goal_boom_angle": st.floats(params.boom_angle_min, params.boom_angle_max),
        "boom_length": st.floats(params.boom_base_length, params.boom_length_max),
        "goal_boom_length": st.floats(params.boom_base_length, params.boom_length_max),
        "rope_length": st.floats(params.rope_length_min, params.rope_length_max),
        "goal_rope_length": st.floats(params.rope_length_min, params.rope_length_max),
        "yield_support": st.integers(-1, 3).map(float), "yield_onset": st.floats(0.0, 100.0),
        "yield_duration": st.floats(0.01, 10.0), "yield_fraction": st.floats(0.01, 1.0),
    }
    return {n: draw(values[n]) for n in names}


#: anything at all for the fuzz test: valid values, edge values, wrong types
JUNK = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-(10**400), 10**400), st.booleans(),
                 st.none(), st.text(max_size=3), st.just([None, 1]), st.just({"a": 1}), st.just(5),
                 st.tuples(st.floats(), st.floats()))


def assert_clear(err: BaseException) -> None:
    assert isinstance(err, CLEAR), f"raw {type(err).__name__}: {err}"
    msg = str(err)
    assert msg and "\n" not in msg, f"not a one-line message: {msg!r}"


def refused(err, strict) -> None:
    """A clear error; for a valid input only the draw's own refusal (every draw infeasible)."""
    assert_clear(err)
    if strict:
        assert "no feasible episode" in str(err), str(err)


def _or_refused(call, strict):
    """``call()``, or None when it refuses clearly (a draw with no feasible episode, a bad action)."""
    try:
        return call()
    except CLEAR as err:
        refused(err, strict)
        return None


def check_rollout(env, options, actions, seed, strict):
    """Reset ``env`` (single or batched) with ``options`` and step it through ``actions`` (one crane's
    action is given to every crane of a batch): every output in its space and finite, or a clear
    refusal, which ends the rollout."""
    batched = isinstance(env, TruckCraneVectorEnv)
    if _or_refused(lambda: env.reset(seed=seed, options=options), strict) is None:
        return
    for a in actions:
        if batched and isinstance(a, np.ndarray) and a.shape == (4,) and a.dtype.kind == "f":
            a = np.broadcast_to(a, (env.num_envs, 4))
        out = _or_refused(lambda a=a: env.step(a), strict)  # an autoreset's draw, or a bad action
        if out is None:
            return
        obs, reward, term, trunc, info = out
        assert env.observation_space.contains(obs), obs
        assert np.all(np.isfinite(reward)), reward
        assert np.all(np.isfinite(info["support_forces"])) and np.all(np.isfinite(info["min_xi"]))
        if not batched and (term or trunc) and _or_refused(env.reset, strict) is None:
            return


actions_valid = st.lists(st.lists(st.floats(-1.5, 1.5), min_size=4, max_size=4).map(np.array),
                         min_size=1, max_size=6)


@pytest.mark.filterwarnings("ignore")
@settings(PROFILE)
@given(crane=crane_data(), kwargs=env_arguments(), data=st.data(), actions=actions_valid,
       seed=st.integers(0, 2**31 - 1), num_envs=st.integers(1, 3))
def test_valid_inputs_keep_observations_in_space_and_rewards_finite(crane, kwargs, data, actions, seed, num_envs):
    try:
        params = CraneParams(**crane)
    except ValueError as err:  # inconsistent fields (e.g. boom_length_max < boom_base_length)
        assert_clear(err)
        assume(False)
    try:
        env = TruckCraneEnv(params=params, **kwargs)
    except CLEAR as err:  # e.g. no static solution for the capacity table's nominal crane
        assert_clear(err)
        assume(False)
    options = data.draw(reset_options(params))
    check_rollout(env, options, actions, seed, strict=True)
    vec = TruckCraneVectorEnv(num_envs=num_envs, params=params, **kwargs)
    per_crane = {k: np.full(num_envs, v) for k, v in options.items()}
    check_rollout(vec, per_crane, actions, seed, strict=True)


@pytest.mark.filterwarnings("ignore")
@settings(PROFILE)
@given(data=st.data(), seed=st.integers(0, 2**31 - 1))
def test_fuzz_inputs_give_finite_outputs_or_clear_errors(data, seed):
    crane = data.draw(crane_data())
    if data.draw(st.booleans()):
        crane[data.draw(st.sampled_from(sorted(FIELDS)))] = data.draw(JUNK)
    try:
        params = CraneParams(**crane)
    except BaseException as err:  # noqa: B036
        assert_clear(err)
        return
    kwargs = data.draw(env_arguments())
    if data.draw(st.booleans()):
        key = data.draw(st.sampled_from(["time_limit", "actuator_limits", "goal_tolerance", "time_cost",
                                         "utilisation_range", "load_mass_range", "task_distribution",
                                         "slew_angle_range", "task", "render_mode"]))
        kwargs[key] = data.draw(JUNK)
    options = data.draw(reset_options(params))
    if data.draw(st.booleans()):
        options[data.draw(st.sampled_from(OPTION_KEYS))] = data.draw(JUNK)
    actions = data.draw(st.lists(st.one_of(
        st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=4, max_size=4).map(np.array),
        st.lists(st.floats(-1, 1), min_size=4, max_size=4).map(np.array),
        JUNK), min_size=1, max_size=5))
    num_envs = data.draw(st.one_of(st.integers(1, 3), JUNK))
    for make in (lambda: TruckCraneEnv(params=params, **kwargs),
                 lambda: TruckCraneVectorEnv(num_envs=num_envs, params=params, **kwargs)):
        try:
            env = make()
        except BaseException as err:  # noqa: B036
            assert_clear(err)
            continue
        try:
            check_rollout(env, options, actions, seed, strict=False)
        except AssertionError:
            raise
        except BaseException as err:  # noqa: B036
            assert_clear(err)
