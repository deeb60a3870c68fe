"""Bad input is refused loudly: a ValueError naming the quantity and its allowed range, or
SimulationDiverged saying when and which coordinate, never a silent NaN."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from crane_env.physics import (
    CraneModel,
    CraneParams,
    Hold,
    OperatingProfile,
    SimulationDiverged,
    SmoothRamp,
)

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
