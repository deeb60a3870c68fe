"""Bad input is refused loudly: a ValueError naming the quantity and its allowed range, or
SimulationDiverged saying when and which coordinate, never a silent NaN."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

import crane_env.physics.model
from crane_env.envs import core as C
from crane_env.envs.config import ActuatorLimits, GoalTolerance, RewardWeights
from crane_env.envs.core import build_cranes, build_cranes_serial
from crane_env.envs.crane import TruckCraneEnv
from crane_env.envs.engine import check_actions
from crane_env.envs.info import B_DONE
from crane_env.envs.vector import TruckCraneVectorEnv
from crane_env.physics import (
    CraneModel,
    CraneParams,
    Hold,
    OperatingProfile,
    SimulationDiverged,
    SmoothRamp,
)
from crane_env.physics.equations import N_X
from crane_env.physics.validation import InputTypeError, number

DEG = math.pi / 180.0
U_REF = np.array([0.0, 45 * DEG, 12.342, 3.0, 0.0, 0.0])
FIELDS = {f.name: f for f in dataclasses.fields(CraneParams)}
INT_FIELDS = [n for n, f in FIELDS.items() if f.type in ("int", int)]
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def numbers_in(message: str) -> list[float]:
    return [float(m) for m in _NUMBER.findall(message)]


def assert_names_range(message: str, name: str, lo: float, hi: float) -> None:
    """The message names the quantity and both ends of its allowed range."""
    assert name in message, message
    nums = numbers_in(message)
    for bound in (lo, hi):
        assert any(math.isclose(v, bound, rel_tol=1e-5, abs_tol=1e-12) for v in nums), (
            f"allowed bound {bound} not in message: {message!r}")


def field_range(name):
    return FIELDS[name].metadata["range"]


# ------------------------------------------------------------------------------------------------
# CraneParams
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(FIELDS))
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
def test_params_non_finite_value_names_field_and_range(name, value):
    lo, hi = field_range(name)
    with pytest.raises(ValueError) as err:
        CraneParams(**{name: value})
    assert_names_range(str(err.value), name, lo, hi)


@pytest.mark.parametrize("name", list(FIELDS))
@pytest.mark.parametrize("side", ["below", "above"])
def test_params_out_of_range_value_names_field_and_range(name, side):
    lo, hi = field_range(name)
    span = max(1.0, abs(lo) if side == "below" else abs(hi))
    value = lo - span if side == "below" else hi + span
    if name in INT_FIELDS:
        value = int(value)
    with pytest.raises(ValueError) as err:
        CraneParams(**{name: value})
    assert_names_range(str(err.value), name, lo, hi)


@pytest.mark.parametrize("value", ["1.0", None, True, [1.0], 2e7 + 1j, np.complex128(2e7 + 1j)],
                         ids=["str", "None", "bool", "list", "complex", "numpy-complex"])
def test_params_wrong_type_names_field_and_range(value):
    name = "ground_stiffness"
    lo, hi = field_range(name)
    with pytest.raises(ValueError) as err:
        CraneParams(**{name: value})
    assert_names_range(str(err.value), name, lo, hi)


@pytest.mark.parametrize("value", [1.5])
def test_params_fractional_tyre_count_names_field_and_range(value):
    lo, hi = field_range("tyres_rear_per_side")
    with pytest.raises(ValueError) as err:
        CraneParams(tyres_rear_per_side=value)
    assert_names_range(str(err.value), "tyres_rear_per_side", lo, hi)


def test_params_accept_numpy_numbers():
    """Valid values arrive as numpy scalars from arrays and random generators."""
    p = CraneParams(ground_stiffness=np.float64(2e7), load_mass=np.float32(2500.0),
                    tyres_rear_per_side=np.int64(2), tyres_front_per_side=np.int32(1))
    assert p.ground_stiffness == 2e7 and p.load_mass == 2500.0 and p.tyres_rear_per_side == 2


@pytest.mark.parametrize("changes,names", [
    (dict(boom_base_length=10.0, boom_length_max=9.0), ("boom_length_max", "boom_base_length")),
    (dict(boom_base_length=8.0, boom_tele_length=9.0), ("boom_tele_length", "boom_base_length")),
    (dict(boom_angle_min=0.5, boom_angle_max=0.4), ("boom_angle_max", "boom_angle_min")),
    (dict(boom_angle_min=0.5, boom_angle_max=0.5), ("boom_angle_max", "boom_angle_min")),
    (dict(rope_length_min=5.0, rope_length_max=4.0), ("rope_length_max", "rope_length_min")),
    (dict(rope_length_min=5.0, rope_length_max=5.0), ("rope_length_max", "rope_length_min")),
    (dict(beam_long_front_x=0.0, beam_long_rear_x=0.0), ("beam_long_rear_x", "beam_long_front_x")),
])
def test_params_inconsistent_values_name_both_fields(changes, names):
    with pytest.raises(ValueError) as err:
        CraneParams(**changes)
    for n in names:
        assert n in str(err.value)


def test_params_replace_validates_and_rejects_unknown_fields():
    with pytest.raises(ValueError, match="bearing_rigidity"):
        CraneParams().replace(bearing_rigidity=-1.0)
    with pytest.raises(ValueError, match="boom_lenght"):
        CraneParams().replace(boom_lenght=12.0)


# ------------------------------------------------------------------------------------------------
# operating values outside the crane's limits
# ------------------------------------------------------------------------------------------------
P = CraneParams()
LIMITS = [  # (index, profile field, quantity named, lo, hi)
    (1, "theta2", "theta2", P.boom_angle_min, P.boom_angle_max),
    (2, "eta1", "eta1", P.boom_base_length, P.boom_length_max),
    (3, "eta2", "eta2", P.rope_length_min, P.rope_length_max),
]
OUTSIDE = []
for _idx, _field, _name, _lo, _hi in LIMITS:
    OUTSIDE.append((_idx, _field, _name, _lo, _hi, _lo - 0.05 * max(1.0, abs(_lo))))
    OUTSIDE.append((_idx, _field, _name, _lo, _hi, _hi + 0.05 * max(1.0, abs(_hi))))


@pytest.mark.parametrize("idx,field,name,lo,hi,bad", OUTSIDE)
def test_static_equilibrium_outside_limits_names_quantity(idx, field, name, lo, hi, bad):
    u = U_REF.copy()
    u[idx] = bad
    with pytest.raises(ValueError) as err:
        CraneModel(P).static_equilibrium(u)
    assert_names_range(str(err.value), name, lo, hi)


@pytest.mark.parametrize("idx,field,name,lo,hi,bad", OUTSIDE)
def test_profile_leaving_limits_names_quantity(idx, field, name, lo, hi, bad):
    """The profile starts inside the limits and ramps out of them during the run."""
    start = float(U_REF[idx])
    prof = OperatingProfile(**{field: SmoothRamp(start, bad, max_rate=1.0, t_ramp=0.5)})
    with pytest.raises(ValueError) as err:
        CraneModel(P).simulate(prof, prof.t_end + 0.5)
    assert_names_range(str(err.value), name, lo, hi)


@pytest.mark.parametrize("idx", range(6))
def test_static_equilibrium_non_finite_operating_value(idx):
    u = U_REF.copy()
    u[idx] = math.nan
    with pytest.raises(ValueError):
        CraneModel(P).static_equilibrium(u)


@pytest.mark.parametrize("u", [np.zeros(5), np.zeros(7), np.zeros((2, 6))])
def test_static_equilibrium_wrong_shape(u):
    with pytest.raises(ValueError):
        CraneModel(P).static_equilibrium(u)


@pytest.mark.parametrize("kwargs", [
    dict(start=math.nan, end=1.0, max_rate=0.1), dict(start=0.0, end=math.inf, max_rate=0.1),
    dict(start=0.0, end=1.0, max_rate=0.0), dict(start=0.0, end=1.0, max_rate=-0.1),
    dict(start=0.0, end=1.0, max_rate=math.nan), dict(start=0.0, end=1.0, max_rate=0.1, t_ramp=0.0),
    dict(start=0.0, end=1.0, max_rate=0.1, t_start=-1.0),
])
def test_smooth_ramp_rejects_bad_settings(kwargs):
    with pytest.raises(ValueError, match="SmoothRamp"):
        SmoothRamp(**kwargs)


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_hold_rejects_non_finite(value):
    with pytest.raises(ValueError, match="Hold"):
        Hold(value)


# ------------------------------------------------------------------------------------------------
# CraneModel and simulate arguments
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("supports", ["wheels", "", None, 3])
def test_model_bad_supports(supports):
    with pytest.raises(ValueError, match="supports"):
        CraneModel(supports=supports)


@pytest.mark.parametrize("contact", ["sticky", "", None, 1])
def test_model_bad_contact(contact):
    with pytest.raises(ValueError, match="contact"):
        CraneModel(contact=contact)


@pytest.mark.parametrize("substep", [0.0, -0.01, math.nan, math.inf, 0.06, 1e-6, "0.01", True])
def test_model_bad_substep(substep):
    with pytest.raises(ValueError, match="substep"):
        CraneModel(substep=substep)


@pytest.mark.parametrize("params", ["default", {"load_mass": 3000.0}, 1.0])
def test_model_bad_params(params):
    with pytest.raises(ValueError, match="CraneParams"):
        CraneModel(params)


@pytest.mark.parametrize("t_end", [0.0, -1.0, math.nan, math.inf, 1e5, "10", None])
def test_simulate_bad_t_end(t_end):
    with pytest.raises(ValueError, match="t_end"):
        CraneModel().simulate(OperatingProfile(), t_end)


def test_simulate_bad_method_profile_and_initial_state():
    model = CraneModel()
    with pytest.raises(ValueError, match="method"):
        model.simulate(OperatingProfile(), 0.5, method="euler")
    with pytest.raises(ValueError, match="profile"):
        model.simulate("slewing", 0.5)
    with pytest.raises(ValueError, match="x0"):
        model.simulate(OperatingProfile(), 0.5, x0=np.zeros(9))
    with pytest.raises(ValueError, match="x0"):
        model.simulate(OperatingProfile(), 0.5, x0=np.r_[np.full(9, 1e-3), math.nan])


# ------------------------------------------------------------------------------------------------
# tipping and divergence
# ------------------------------------------------------------------------------------------------
def _tipping_load(params: CraneParams, u) -> float:
    """Largest load [kg] with a static equilibrium at u (bisection on the static solver)."""
    lo, hi = 0.0, 1.0e5
    assert _has_equilibrium(params.replace(load_mass=lo), u)
    assert not _has_equilibrium(params.replace(load_mass=hi), u)
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _has_equilibrium(params.replace(load_mass=mid), u) else (lo, mid)
    return lo


def _has_equilibrium(params, u) -> bool:
    try:
        CraneModel(params).static_equilibrium(u)
    except ValueError:
        return False
    return True


@pytest.fixture(scope="module")
def tipping_load() -> float:
    return _tipping_load(P, U_REF)


def test_no_static_equilibrium_when_the_crane_tips(tipping_load):
    """Above the tipping load two supports would have to pull: ValueError, also from simulate."""
    params = P.replace(load_mass=min(1.0e5, 1.5 * tipping_load))
    with pytest.raises(ValueError, match="static equilibrium"):
        CraneModel(params).static_equilibrium(U_REF)
    prof = OperatingProfile(theta2=Hold(U_REF[1]))
    with pytest.raises(ValueError, match="static equilibrium"):
        CraneModel(params).simulate(prof, 1.0)
    # just below it the crane stands, leaning on the rear supports
    model = CraneModel(P.replace(load_mass=0.98 * tipping_load))
    q = model.static_equilibrium(U_REF)
    F = model.support_forces(q, np.zeros(5))
    assert F.sum() == pytest.approx(model.params.total_mass * model.params.gravity, rel=1e-9)
    assert min(F[0], F[3]) > max(F[1], F[2])


def _diverged_time(message: str) -> float:
    m = re.search(r"t\s*=\s*([-+]?\d+\.?\d*(?:[eE][-+]?\d+)?)", message)
    assert m, f"no time in {message!r}"
    return float(m.group(1))


def test_lowering_the_boom_with_a_near_tipping_load_tips_the_crane(tipping_load):
    """Unilateral contact, 90 % of the tipping load at 45 deg; lowering the boom lengthens the
    load's reach until the front lifts and the crane falls over the rear supports: the run stops
    with SimulationDiverged naming the time and the lifting front supports (S1, S2)."""
    params = P.replace(load_mass=0.9 * tipping_load)
    low = max(params.boom_angle_min, 5 * DEG)
    prof = OperatingProfile(theta2=SmoothRamp(U_REF[1], low, 0.3, t_ramp=1.0, t_start=0.5))
    with pytest.raises(SimulationDiverged) as err:
        CraneModel(params).simulate(prof, prof.t_end + 5.0, method="fixed")
    msg = str(err.value)
    t = _diverged_time(msg)
    assert 0.5 < t <= prof.t_end + 5.0
    assert re.search(r"\bd[12]\b", msg), f"the lifting front support is not named: {msg!r}"


@pytest.mark.parametrize("method", ["fixed", "reference"])
def test_absurd_slew_acceleration_diverges_with_time_and_coordinate(method):
    prof = OperatingProfile(theta1=SmoothRamp(0.0, 20.0, 200.0, t_ramp=0.05))
    with pytest.raises(SimulationDiverged) as err:
        CraneModel().simulate(prof, 1.0, method=method)
    msg = str(err.value)
    t = _diverged_time(msg)
    assert 0.0 < t <= 1.0
    assert re.search(r"\bd[0-3]\b|\bxi4\b(?!\|)", msg), f"no coordinate named: {msg!r}"


def test_a_run_never_returns_nan():
    """A hard but survivable operation: either finite histories or an exception, never NaN."""
    prof = OperatingProfile(theta1=SmoothRamp(0.0, 1.0, 1.0, t_ramp=0.3))
    try:
        res = CraneModel().simulate(prof, 3.0)
    except SimulationDiverged:
        return
    assert np.all(np.isfinite(res.state)) and np.all(np.isfinite(res.forces))


# ------------------------------------------------------------------------------------------------
# issue 9: one rule for every value that enters (crane_env.physics.validation)
# ------------------------------------------------------------------------------------------------


def one_line_error(excinfo, *names):
    """The error is one line and names every given quantity."""
    msg = str(excinfo.value)
    assert "\n" not in msg, msg
    for n in names:
        assert n in msg, msg
    return msg


def _rollout_is_sane(env, options=None, steps=5, seed=0):
    obs, _ = env.reset(seed=seed, options=options)
    assert env.observation_space.contains(obs), obs
    for k in range(steps):
        obs, reward, term, trunc, _ = env.step(np.full(4, 0.8 if k % 2 else -0.8, dtype=np.float32))
        assert env.observation_space.contains(obs), obs
        assert math.isfinite(reward)
        if term or trunc:
            break
    return env


@pytest.mark.parametrize("value,expect", [
    (np.int64(5), 5.0), (np.float32(0.5), 0.5), (3, 3.0), (np.uint8(2), 2.0),
])
def test_helper_accepts_numpy_scalars_inside_the_range(value, expect):
    assert number("x", value, 0, 10) == expect
    assert type(number("x", value, 0, 10)) is float


@pytest.mark.parametrize("value", [True, np.bool_(False), "1", None, 1j, [1.0], {}])
def test_helper_refuses_non_numbers_as_type_errors(value):
    with pytest.raises(TypeError) as err:
        number("speed", value, 0, 10, unit="m/s")
    assert isinstance(err.value, InputTypeError) and isinstance(err.value, ValueError)
    one_line_error(err, "speed", "[0, 10] m/s")


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 10**400, -(10**400)])
def test_helper_refuses_non_finite_and_overflowing(value):
    with pytest.raises(ValueError) as err:
        number("speed", value, 0, 10)
    one_line_error(err, "speed", "not finite")


@pytest.mark.parametrize("name", list(FIELDS))
def test_params_overflowing_integer_names_field_and_range(name):
    """Issue 9 item 7: CraneParams(x=10**400) raised OverflowError for every field."""
    lo, hi = field_range(name)
    with pytest.raises(ValueError) as err:
        CraneParams(**{name: 10**400})
    one_line_error(err, name)
    assert_names_range(str(err.value), name, lo, hi)


@pytest.mark.parametrize("name", list(FIELDS))
def test_params_booleans_are_not_numbers(name):
    with pytest.raises(TypeError) as err:
        CraneParams(**{name: True})
    one_line_error(err, name)


def test_params_without_gravity_refused_with_the_reason():
    """Issue 9 item 2: gravity=0 divided by zero in the environments (the weight scales the forces)."""
    with pytest.raises(ValueError) as err:
        CraneParams(gravity=0.0)
    one_line_error(err, "gravity", "0.1")
    assert CraneParams(gravity=1.62).gravity == 1.62  # the moon is fine


def test_tyre_axles_must_be_apart():
    """Issue 9 item 3: front_axle_x = rear_axle_x = 0 divided by zero in model.py."""
    with pytest.raises(ValueError) as err:
        CraneParams(front_axle_x=0.0, rear_axle_x=0.0)
    one_line_error(err, "rear_axle_x", "front_axle_x")
    model = CraneModel(CraneParams(front_axle_x=-0.5, rear_axle_x=0.5), supports="tyres")
    assert np.all(np.isfinite(model.P))


def test_boom_that_does_not_telescope_resets_and_steps():
    """Issue 9 item 2: boom_length_max = boom_base_length divided by zero in the capacity lookup."""
    env = TruckCraneEnv(params=CraneParams(boom_length_max=8.5))
    _rollout_is_sane(env)
    assert env.operating_values[0][2] == 8.5
    vec = TruckCraneVectorEnv(num_envs=2, task="telescope", params=CraneParams(boom_length_max=8.5))
    obs, _ = vec.reset(seed=1)
    assert vec.observation_space.contains(obs)


@pytest.mark.parametrize("time_limit", [0.05, 0.0, -1.0, math.inf, True, "80"])
def test_time_limit_below_one_control_period_refused(time_limit):
    """Issue 9 item 2: time_limit=0.05 gave 0 control periods and a division by zero."""
    with pytest.raises(ValueError) as err:
        TruckCraneEnv(time_limit=time_limit)
    one_line_error(err, "time_limit")


def test_time_limit_of_one_period_truncates_after_one_step():
    env = TruckCraneEnv(time_limit=0.1)
    env.reset(seed=0)
    obs, reward, term, trunc, _ = env.step(np.zeros(4))
    assert trunc and not term and math.isfinite(reward) and env.observation_space.contains(obs)


def test_step_before_reset_refused_in_both_envs():
    """Issue 9 item 2: the single env divided by zero substeps; now it says what the batched one says."""
    with pytest.raises(RuntimeError, match=r"reset\(\)"):
        TruckCraneEnv().step(np.zeros(4))
    with pytest.raises(RuntimeError, match=r"reset\(\)"):
        TruckCraneVectorEnv(num_envs=2).step(np.zeros((2, 4)))


def test_far_goal_angle_keeps_observation_inside_space():
    """The task entry ((goal - start) / pi) is clipped like the other coarse entries."""
    from crane_env.envs.observation import OBS_CLIP, entry

    env = TruckCraneEnv()
    _rollout_is_sane(env, options={"goal_angle": 1000.0})
    obs, _ = env.reset(seed=0, options={"goal_angle": -1000.0})
    assert obs[entry("task").start] == -OBS_CLIP


@pytest.mark.parametrize("name,value", [("goal_angle", 1e300), ("goal_angle", 1e308), ("start_angle", 1e17),
                                        ("goal_angle", math.nan), ("start_angle", -math.inf)])
def test_absurd_slew_angles_refused(name, value):
    """Issue 9 items 4 and 8: inf observations, NaN rewards, a goal collapsed onto the start."""
    with pytest.raises(ValueError) as err:
        TruckCraneEnv().reset(seed=0, options={name: value})
    one_line_error(err, name)


@pytest.mark.parametrize("cls,field,value", [
    (ActuatorLimits, "slew_rate", 1e-310), (ActuatorLimits, "hoist_accel", 0.0),
    (ActuatorLimits, "slew_rate", True), (ActuatorLimits, "command_deadband", 1.0),
    (RewardWeights, "progress", 1e300), (RewardWeights, "time_cost", True), (RewardWeights, "success_bonus", -1),
    (GoalTolerance, "rate_fraction", 1e-310), (GoalTolerance, "radius", False), (GoalTolerance, "radius", 0.0),
])
def test_env_constants_refused(cls, field, value):
    """Issue 9 items 4 and 8: ActuatorLimits(slew_rate=1e-310) gave a NaN reward; bools passed."""
    with pytest.raises(ValueError) as err:
        cls(**{field: value})
    one_line_error(err, field)


def test_env_constants_accept_numpy_scalars():
    a = ActuatorLimits(slew_rate=np.float32(0.2), hoist_rate=np.int64(1))
    assert a.slew_rate == pytest.approx(0.2) and a.hoist_rate == 1.0
    assert RewardWeights(time_cost=np.int64(2)).time_cost == 2.0


@pytest.mark.parametrize("kwargs,name", [
    (dict(utilisation_range=5), "utilisation_range"),
    (dict(utilisation_range=[None, 1]), "utilisation_range"),
    (dict(load_mass_range="heavy"), "load_mass_range"),
    (dict(ground_stiffness_range=(2e7, 1e7)), "ground_stiffness_range"),
    (dict(utilisation_range=(0.0, 1.0)), "utilisation_range"),
    (dict(task_distribution={"utilisation": 5}), "utilisation"),
    (dict(task_distribution={"min_support_share": "a"}), "min_support_share"),
    (dict(task_distribution={"min_support_share": math.nan}), "min_support_share"),
    (dict(task_distribution={"boom_length_fraction": (0.0, 2.0)}), "boom_length_fraction"),
    (dict(task_distribution={"bearing_rigidity": (1.0, 2.0)}), "bearing_rigidity"),
    (dict(task_distribution={"colour": (1.0, 2.0)}), "colour"),
    (dict(task_distribution=[1, 2]), "task_distribution"),
    (dict(actuator_limits={"slew_rat": 0.2}), "slew_rat"),
    (dict(actuator_limits=0.2), "actuator_limits"),
    (dict(goal_tolerance="tight"), "goal_tolerance"),
    (dict(params={"load_mass": 1.0}), "params"),
    (dict(task=3), "task"),
])
def test_env_arguments_refused_with_one_line(kwargs, name):
    """Issue 9 item 7: raw TypeErrors, numba typing errors and NaN accepted."""
    with pytest.raises(ValueError) as err:
        TruckCraneEnv(**kwargs)
    one_line_error(err, name)


@pytest.mark.parametrize("name", ["time_cost", "progress_weight", "conditional_stability_cost", "tip_over_cost",
                                  "success_bonus"])
@pytest.mark.parametrize("value", [True, math.nan, -1.0, 1e300, "1"])
def test_reward_arguments_named_as_given(name, value):
    with pytest.raises(ValueError) as err:
        TruckCraneEnv(**{name: value})
    one_line_error(err, name)


def test_actuator_limits_and_goal_tolerance_as_dicts():
    env = TruckCraneEnv(actuator_limits={"slew_rate": 0.2}, goal_tolerance={"radius": 0.2})
    assert env.config.limits.slew_rate == 0.2 and env.config.tolerance.radius == 0.2
    _rollout_is_sane(env)


@pytest.mark.parametrize("options,name", [
    ({"load_mass": {"a": 1}}, "load_mass"), ({"load_mass": True}, "load_mass"), ({"utilisation": -1}, "utilisation"),
    ({"utilisation": 0}, "utilisation"), ({"load_mass": -1.0}, "load_mass"),
    ({"ground_stiffness": 1.0}, "ground_stiffness"),
    ({"bearing_rigidity": "stiff"}, "bearing_rigidity"), ({"boom_angle": 3.0}, "boom_angle"),
    ({"rope_length": [1.0, 2.0]}, "rope_length"), ("load_mass", "reset options"), ({"colour": 1}, "colour"),
])
def test_reset_options_refused_with_one_line(options, name):
    """Issue 9 items 7 and 8: a dict option raised a raw TypeError; utilisation <= 0 became 200 kg."""
    env = TruckCraneEnv()
    with pytest.raises(ValueError) as err:
        env.reset(seed=0, options=options)
    one_line_error(err, name)


def test_vector_reset_options_and_mask_refused():
    vec = TruckCraneVectorEnv(num_envs=2)
    with pytest.raises(ValueError) as err:
        vec.reset(seed=0, options={"load_mass": {}})
    one_line_error(err, "load_mass")
    with pytest.raises(ValueError) as err:
        vec.reset(seed=0, options={"load_mass": [1000.0, 2000.0, 3000.0]})
    one_line_error(err, "load_mass", "(2,)")
    vec.reset(seed=0, options={"load_mass": np.array([1000.0, 2000.0])})
    with pytest.raises(TypeError) as err:
        vec.reset(options={"reset_mask": [1, 0]})
    one_line_error(err, "reset_mask")


@pytest.mark.parametrize("kwargs,name", [
    (dict(num_envs=True), "num_envs"), (dict(num_envs=0), "num_envs"), (dict(num_envs=2.5), "num_envs"),
    (dict(num_envs=2, max_episode_steps=1.5), "max_episode_steps"),
    (dict(num_envs=2, max_episode_steps=0), "max_episode_steps"),
    (dict(num_envs=2, max_episode_steps=True), "max_episode_steps"),
])
def test_vector_arguments_refused(kwargs, name):
    with pytest.raises(ValueError) as err:
        TruckCraneVectorEnv(**kwargs)
    one_line_error(err, name)


@pytest.mark.parametrize("action", ["abcd", ["a", "b", "c", "d"], [True, False, True, False], None,
                                    {"slew": 1.0}, [[1.0], [1.0, 2.0]]])
def test_actions_that_are_not_numbers_refused(action):
    """Issue 9 item 8: string actions."""
    with pytest.raises(ValueError) as err:
        check_actions(action)
    one_line_error(err, "action")


def test_actions_accept_lists_and_other_dtypes():
    assert check_actions([0.5, 0, 1, -1]).dtype == np.float64
    assert check_actions(np.zeros(4, dtype=np.int32)).dtype == np.float64


def test_equal_ends_of_a_log_uniform_range_reset():
    """Issue 9 item 8: ground_stiffness_range=(1e10, 1e10) was refused at reset by round-off."""
    softest = FIELDS["bearing_rigidity"].metadata["range"][0]  # the softest bearing CraneParams allows
    env = TruckCraneEnv(ground_stiffness_range=(1e10, 1e10), bearing_rigidity_range=(softest, softest))
    _rollout_is_sane(env, steps=2)
    assert env.episode_parameters["ground_stiffness"] == 1e10
    assert env.episode_parameters["bearing_rigidity"] == softest


@pytest.mark.parametrize("changes", [dict(boom_angle_max=0.4), dict(boom_angle_min=1.2),
                                     dict(rope_length_max=1.5), dict(rope_length_min=7.0),
                                     dict(boom_angle_min=0.30, boom_angle_max=0.31)])
def test_default_draws_respect_the_crane_limits(changes):
    """Issue 9 item 8: CraneParams(boom_angle_max=0.4) could not be reset (draws of 30-60 deg)."""
    p = CraneParams(**changes)
    env = TruckCraneEnv(params=p, task="pick_and_place")
    for seed in range(3):
        _rollout_is_sane(env, seed=seed, steps=2)
        ep = env.episode_parameters
        for u in (ep["u_start"], ep["u_goal"]):
            assert p.boom_angle_min <= u[1] <= p.boom_angle_max
            assert p.rope_length_min <= u[3] <= p.rope_length_max


def test_numpy_scalars_inside_the_range_are_accepted_by_simulate():
    """Issue 9 item 9: t_end=np.int64 and substep=np.float32 were 'outside the allowed range'."""
    res = CraneModel(substep=np.float32(0.01)).simulate(OperatingProfile(), np.int64(1))
    assert res.t[-1] == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize("sample_dt", [math.inf, 0.0, -0.1, True, "0.1", math.nan])
def test_simulate_bad_sample_dt(sample_dt):
    """Issue 9 items 7 and 8: sample_dt=inf raised OverflowError, sample_dt <= 0 was accepted."""
    with pytest.raises(ValueError) as err:
        CraneModel().simulate(OperatingProfile(), 0.5, sample_dt=sample_dt)
    one_line_error(err, "sample_dt")


def test_simulate_refuses_a_run_too_long_for_memory_before_allocating():
    """Issue 9 item 7: substep=1e-5 for 3600 s asked for 5.4 GiB at once."""
    with pytest.raises(ValueError) as err:
        CraneModel(substep=1e-5).simulate(OperatingProfile(), 3600)
    one_line_error(err, "t_end", "substep")


@pytest.mark.parametrize("make", [lambda: SmoothRamp("a", 1.0, 1.0), lambda: SmoothRamp(0.0, 1.0, True),
                                  lambda: SmoothRamp(0.0, 10**400, 1.0), lambda: Hold("x"),
                                  lambda: OperatingProfile(theta1=0.5)])
def test_profiles_refuse_non_numbers(make):
    """Issue 9 item 7: SmoothRamp("a") raised a raw TypeError."""
    with pytest.raises(ValueError) as err:
        make()
    msg = one_line_error(err)
    assert "SmoothRamp" in msg or "Hold" in msg or "OperatingProfile" in msg


# ------------------------------------------------------------------------------------------------
# issue 9, last paragraph: small batches step in one thread, bit for bit as the parallel kernels
# ------------------------------------------------------------------------------------------------
def test_serial_and_parallel_kernels_agree_bit_for_bit():
    from crane_env.envs.engine import CraneEngine
    from crane_env.envs.setup import make_setup

    n = 20
    setup = make_setup("pick_and_place")
    eng = CraneEngine(setup, n)
    eng.reset_rows(np.random.default_rng(5), np.arange(n), {})
    rng = np.random.default_rng(0)
    state = [eng.S.copy(), eng.OBS.copy()]
    twin = [a.copy() for a in state]
    active = np.ones(n, dtype=np.bool_)
    active[3] = False
    for _ in range(30):
        a = rng.uniform(-1, 1, (n, 4))
        returns = []
        for kernel, (S, O) in ((C.step_many, state), (C.step_many_serial, twin)):
            returns.append(kernel(S, a, setup.cfg, setup.cap, setup.chart_array, O, active))
        (F1, B1, K1, d1), (F2, B2, K2, d2) = returns
        assert np.array_equal(F1, F2, equal_nan=True) and np.array_equal(B1, B2) and np.array_equal(K1, K2)
        assert d1 == d2 == int(B1[B_DONE].sum())
    for a, b in zip(state, twin, strict=True):
        assert np.array_equal(a, b, equal_nan=True)
    # the reset kernels
    draws = setup.draw(np.random.default_rng(1), n)
    outs = []
    for kernel in (build_cranes, build_cranes_serial):
        P, X, E, ok = np.zeros((n, eng.P.shape[1])), np.zeros((n, N_X)), np.zeros((n, C.EP_SIZE)), np.zeros(n, bool)
        p = setup.params
        kernel(setup.P_base, p.outrigger_stiffness, p.support_damping_ratio, p.bearing_damping_ratio,
               p.total_mass - p.load_mass, p.gravity, crane_env.physics.model.REFERENCE_U, draws.load, draws.c_L,
               draws.c_T, setup.substeps(draws.c_T, draws.c_L, draws.load), draws.u_start, draws.u_goal,
               setup.distribution.min_support_share, draws.soil, P, X, E, ok)
        outs.append((P, X, E, ok))
    for a, b in zip(*outs, strict=True):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("mode", ["NextStep", "SameStep", "Disabled"])
def test_batched_nan_or_inf_actions_refused_and_nothing_changes(mode):
    """The batched env leaves the finiteness check of float actions to its kernel (no crane is
    stepped then): the error is the single environment's, and neither the cranes, the autoreset
    bookkeeping nor the random generator have moved; a step pending a NEXT_STEP autoreset is refused
    before the reset."""
    venv = TruckCraneVectorEnv(num_envs=2, autoreset_mode=mode, max_episode_steps=3)
    venv.reset(seed=3)
    single = TruckCraneEnv()
    single.reset(seed=3)
    for k in range(4):  # the last one is the step after the time limit: NEXT_STEP would reset both
        def state():  # every crane's rows (state, episode, outputs), observations, autoreset bookkeeping
            return {"S": venv.engine.S.copy(), "OBS": venv.observations(), "autoreset": venv._autoreset.copy()}

        before = state()
        rng_state = venv.np_random.bit_generator.state
        if k == 3:
            assert venv._ended == (mode != "SameStep")  # NEXT_STEP: this step would reset both cranes
        for bad in (np.array([[0.0, np.nan, 0, 0], [0, 0, 0, 0]]),
                    np.array([[0, 0, 0, 0], [0, 0, 0, np.inf]], np.float32),
                    [[0.0, 0, 0, 0], [float("-inf"), 0, 0, 0]]):
            with pytest.raises(ValueError) as err:
                venv.step(bad)
            msg = one_line_error(err, "NaN or inf")
            with pytest.raises(ValueError) as single_err:
                single.step(np.asarray(bad)[1 if np.isfinite(np.asarray(bad)[0]).all() else 0])
            assert msg.split(":")[0] == str(single_err.value).split(":")[0]
        for name, value in state().items():
            np.testing.assert_array_equal(value, before[name], err_msg=name)
        assert venv.np_random.bit_generator.state == rng_state
        _, _, _, trunc, _ = venv.step(np.zeros((2, 4), np.float32))
        assert trunc.all() == (k == 2 or (k == 3 and mode == "Disabled"))
    if mode == "Disabled":
        with pytest.raises(ValueError) as err:
            venv.advance(np.full((2, 4), np.nan))
        one_line_error(err, "NaN or inf")


def test_draws_outside_the_cranes_range_are_refused_by_name(monkeypatch):
    """The draw's last guard (not reachable through reset options, which are checked first): a
    drawn pose outside the crane's range is refused, naming the quantity and the range."""
    from crane_env.envs.config import EnvConfig

    env = TruckCraneEnv()
    env.reset(seed=0)
    setup = env.setup
    lo, hi = setup.config.position_limits
    hi = hi.copy()
    hi[2] = lo[2] + 0.01  # boom lengths are drawn from the distribution's fractions of the full range
    monkeypatch.setattr(EnvConfig, "position_limits", property(lambda self: (lo, hi)))
    with pytest.raises(ValueError, match=r"^start boom length outside the crane's range \[.*\]$"):
        setup.draw(np.random.default_rng(0), 16)
