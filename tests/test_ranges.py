"""What the documented ranges of ``CraneParams`` promise (docs/model.md, "What the ranges allow").

* Every field at either end of its range, the others at their defaults: the crane stands at the
  paper's slewing pose (clipped to the crane's own limits) and stays at rest under RK4 with the
  automatic substep, below the substep cap; or it is refused with a one-line ValueError of a
  documented kind (``REFUSED_ENDS``: a cross-field rule, or a crane that tips over).
* The stiffness, damping and mass fields in pairs at their ends: the same, and only the one pair of
  ``CAPPED_PAIRS`` exceeds the substep cap.
* The damping ratios at the top of their range are stable: the automatic substep follows the
  fastest eigenvalue of the linearisation (RK4's amplification <= 1 for every mode), and the
  reference solver agrees that the crane at rest stays at rest.
* Valid rest states only: a crane that would sink past the rest-state validity, or whose bearing
  cannot hold its boom, is refused with the reason; the environments never fly it.

Fast: about 350 short runs of a crane at rest (1 s each), a few reference runs.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from crane_env.physics import CraneModel, CraneParams, Hold, OperatingProfile
from crane_env.physics.model import crane_rates
from crane_env.physics.parameters import REFERENCE_U
from crane_env.physics.params import CROSS_FIELD_RULES, MIN_GRAVITY, MIN_WHEELBASE
from crane_env.physics.profiles import OPERATING_NAMES
from crane_env.physics.statics import MAX_STATIC_DEFLECTION, MAX_STATIC_TILT
from crane_env.physics.substeps import MAX_SUBSTEPS, STABILITY_MARGIN, crane_substeps, substep_table, substeps_for

DEFAULT = CraneParams()
FIELDS = {f.name: f for f in dataclasses.fields(CraneParams)}
PERIOD = 0.1

#: range ends refused on their own (others default), with the words their one-line error must contain
REFUSED_ENDS = {
    # cross-field rules (CROSS_FIELD_RULES): the other field's default is on the wrong side
    ("boom_base_length", "lo"): "boom_tele_length",
    ("boom_base_length", "hi"): "boom_length_max",
    ("boom_tele_length", "hi"): "boom_base_length",
    ("boom_length_max", "lo"): "boom_base_length",
    ("boom_angle_min", "hi"): "boom_angle_max",
    ("boom_angle_max", "lo"): "boom_angle_min",
    ("rope_length_max", "lo"): "rope_length_min",
    # physics: with the paper's 3 t at 8.7 m over the rear the crane tips over
    ("outrigger_half_span_x", "lo"): "tips over",
    ("outrigger_center_x", "lo"): "tips over",
    ("beam_long_mass", "lo"): "tips over",
    ("beam_long_rear_x", "hi"): "tips over",
    ("bearing_x", "hi"): "tips over",
    ("boom_pivot_x", "hi"): "tips over",
    ("boom_base_mass", "hi"): "tips over",
    ("boom_tele_mass", "hi"): "tips over",
    ("load_mass", "hi"): "tips over",
}
#: the pairs of STIFF_AND_MASS fields at their ends whose crane needs more substeps than the cap
CAPPED_PAIRS = {(("chassis_torsional_stiffness", "hi"), ("driver_cab_mass", "lo")),
                (("bearing_rigidity", "hi"), ("bearing_damping_ratio", "hi"))}
STIFF_AND_MASS = ("ground_stiffness", "outrigger_stiffness", "chassis_torsional_stiffness", "bearing_rigidity",
                  "tyre_stiffness", "support_damping_ratio", "bearing_damping_ratio", "beam_rear_mass",
                  "beam_front_mass", "beam_long_mass", "driver_cab_mass", "upper_mass", "counterweight_mass",
                  "boom_base_mass", "boom_tele_mass", "load_mass")


def end(name: str, which: str):
    lo, hi = FIELDS[name].metadata["range"]
    return lo if which == "lo" else hi


def hold(u) -> OperatingProfile:
    return OperatingProfile(**{n: Hold(float(v)) for n, v in zip(OPERATING_NAMES, u, strict=True)})


def pose_of(p: CraneParams) -> np.ndarray:
    """The paper's slewing pose, clipped to the crane's own limits."""
    u = REFERENCE_U.copy()
    u[1] = min(max(u[1], p.boom_angle_min), p.boom_angle_max)
    u[2] = min(max(u[2], p.boom_base_length), p.boom_length_max)
    u[3] = min(max(u[3], p.rope_length_min), p.rope_length_max)
    return u


def one_line(err) -> str:
    msg = str(err.value)
    assert msg and "\n" not in msg, msg
    return msg


def stands_and_stays(changes: dict) -> str:
    """'ok' when the crane of ``changes`` stays at rest for 1 s (checked here), else the one-line
    message of the ValueError that refused it."""
    try:
        p = DEFAULT.replace(**changes)
        model = CraneModel(p)
        u = pose_of(p)
        q = model.static_equilibrium(u)
    except ValueError as err:
        msg = str(err)
        assert msg and "\n" not in msg, msg
        return msg
    assert model.substeps_per_period <= MAX_SUBSTEPS
    assert np.abs(q[:4]).max() <= MAX_STATIC_DEFLECTION and abs(q[4]) <= MAX_STATIC_TILT
    res = model.simulate(hold(u), 1.0)
    scale = max(np.abs(q[:4]).max(), 1e-3)
    assert np.abs(res.state[:, :5] - q).max() < 1e-9 * scale + 1e-12, changes
    assert np.abs(res.state[:, 5:]).max() < 1e-8, changes
    assert res.summary().worst != "unstable", changes  # no false tip-over
    return "ok"


@pytest.mark.parametrize("which", ["lo", "hi"])
@pytest.mark.parametrize("name", list(FIELDS))
def test_every_range_end_stands_at_rest_or_is_refused_for_a_stated_reason(name, which):
    outcome = stands_and_stays({name: end(name, which)})
    expected = REFUSED_ENDS.get((name, which))
    if expected is None:
        assert outcome == "ok", outcome
    else:
        assert expected in outcome, outcome


@pytest.mark.parametrize("which", ["lo", "hi"])
def test_tyre_stiffness_ends_travel_at_rest(which):
    """On tyres, with the travel case's 1 t over the rear: the softest tyres sink less than the
    rest-state validity, and the crane stays at rest (tyres at 1e5 N/m sank past it)."""
    from crane_env.physics.cases import LOAD_TRAVEL

    p = DEFAULT.replace(tyre_stiffness=end("tyre_stiffness", which), load_mass=LOAD_TRAVEL)
    model = CraneModel(p, supports="tyres")
    q = model.static_equilibrium(REFERENCE_U)
    assert np.abs(q[:4]).max() <= MAX_STATIC_DEFLECTION
    res = model.simulate(hold(REFERENCE_U), 1.0)
    assert np.abs(res.state[:, 5:]).max() < 1e-8 and res.summary().worst == "stable"


def test_refused_ends_are_cross_field_rules_or_tipping():
    rules = " ".join(CROSS_FIELD_RULES)
    for (name, _), words in REFUSED_ENDS.items():
        assert words == "tips over" or (name in rules and words in rules), (name, words)


def _pairs():
    for a, b in itertools.combinations(STIFF_AND_MASS, 2):
        for wa, wb in itertools.product(("lo", "hi"), repeat=2):
            yield (a, wa), (b, wb)


def test_stiffness_damping_and_mass_pairs_at_their_ends():
    capped, stood = set(), 0
    for (a, wa), (b, wb) in _pairs():
        outcome = stands_and_stays({a: end(a, wa), b: end(b, wb)})
        if outcome == "ok":
            stood += 1
        elif "MAX_SUBSTEPS" in outcome:
            assert "bearing_rigidity" in outcome and "explicit substep" in outcome, outcome
            capped.add(((a, wa), (b, wb)))
        else:  # tipping, or a heavy crane on the softest supports (rest-state validity)
            assert any(w in outcome for w in ("tips over", "cannot hold the boom", "would sink")), outcome
    assert capped == CAPPED_PAIRS
    assert stood > 300


@pytest.mark.parametrize("zeta", [0.4, 0.5])
def test_documented_support_damping_is_stable_at_rest(zeta):
    """The audit's case: zeta 0.5, boom 0.698 rad x 14.25 m, at rest; the undamped substep (8 per
    0.1 s) reached 0.154 m/s in 2 s, the reference solver stayed at rest."""
    p = DEFAULT.replace(support_damping_ratio=zeta)
    model = CraneModel(p)
    u = np.array([1.0, 0.698, 14.25, 3.0, 0.0, 0.0])
    q = model.static_equilibrium(u)
    fixed = model.simulate(hold(u), 2.0)
    ref = model.simulate(hold(u), 2.0, method="reference")
    for res in (fixed, ref):
        assert np.abs(res.state[:, 5:]).max() < 1e-9
        assert np.abs(res.state[:, :5] - q).max() < 1e-9
    # the overdamped frame-twist mode sets the substep: more than the undamped frequency asks for
    assert model.rate_max > 1.5 * model.omega_max
    assert model.substeps_per_period == math.ceil(PERIOD * model.rate_max / STABILITY_MARGIN)


@pytest.mark.parametrize("changes", [
    {}, dict(support_damping_ratio=0.5), dict(support_damping_ratio=0.5, bearing_damping_ratio=0.5),
    dict(support_damping_ratio=0.0, bearing_damping_ratio=0.0), dict(bearing_damping_ratio=0.5),
    dict(ground_stiffness=4e7, outrigger_stiffness=3e8, support_damping_ratio=0.5),
    dict(ground_stiffness=1.5e6, support_damping_ratio=0.5), dict(outrigger_stiffness=1e6, support_damping_ratio=0.5),
    dict(bearing_rigidity=1e11), dict(bearing_rigidity=1e11, bearing_damping_ratio=0.3),
    dict(bearing_rigidity=2e6, bearing_damping_ratio=0.5)])
def test_automatic_substep_is_inside_rk4s_stability_region_for_every_mode(changes):
    """At the static state of poses over the range (gravity and contact included: ``linearize``),
    every eigenvalue lambda of the linearised first-order equations gives |R(lambda h)| <= 1 for
    RK4's R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24, and |lambda| h stays inside the half-disc of radius
    2.62 that RK4's region holds (rate_max, found without a static solve, covers the poses: at the
    boom's corners a stiff bearing's tilt mode is fastest)."""
    p = DEFAULT.replace(**changes)
    model = CraneModel(p)
    h = model.substep
    checked = 0
    for u in ([0.0, 0.785, 12.342, 3.0, 0, 0], [1.0, 0.698, 14.25, 3.0, 0, 0], [2.5, 0.6, 14.0, 3.0, 0, 0],
              [-2.0, 1.2, 8.5, 3.0, 0, 0], [2.0, p.boom_angle_max, 8.5, 3.0, 0, 0], [2.0, 0.0, 8.5, 3.0, 0, 0]):
        u = np.array(u, float)
        try:
            q = model.static_equilibrium(u)
        except ValueError:  # a soft bearing does not hold every pose with 3 t
            continue
        checked += 1
        M, C, K = model.linearize(q, u)
        A = np.block([[np.zeros((5, 5)), np.eye(5)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
        lam = np.linalg.eigvals(A)
        z = lam * h
        assert np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24).max() <= 1.0 + 1e-9, (changes, u)
        assert np.abs(lam).max() * h <= 2.6, (changes, u)
    assert checked >= 3
    omega_max, rate_max = crane_rates(p)
    assert (omega_max, rate_max) == (model.omega_max, model.rate_max)
    assert rate_max >= omega_max


def test_default_crane_keeps_its_substep():
    model = CraneModel()
    assert model.rate_max == model.omega_max  # every mode underdamped
    assert model.substeps_per_period == 8


def test_substep_cap_refuses_a_crane_that_needs_more_with_the_reason():
    stiff = DEFAULT.replace(ground_stiffness=1e10, outrigger_stiffness=1e10, chassis_torsional_stiffness=1e12,
                            bearing_rigidity=1e11, beam_rear_mass=10.0, beam_front_mass=10.0,
                            beam_long_mass=100.0, driver_cab_mass=0.0)
    for build in (lambda: CraneModel(stiff), lambda: crane_substeps(stiff, PERIOD),
                  lambda: substep_table(stiff, PERIOD, (1e10, 1e10), (1e11, 1e11), (0.0, 3000.0))):
        with pytest.raises(ValueError) as err:
            build()
        msg = one_line(err)
        for words in ("14,227", "MAX_SUBSTEPS = 1,024", "chassis_torsional_stiffness", "explicit substep"):
            assert words in msg, msg
    # an explicit substep is the caller's choice: statics and short runs still work
    model = CraneModel(stiff, substep=1e-5)
    assert model.substeps_per_period == 10_000
    q = model.static_equilibrium(np.array([0.0, 1.2, 8.5, 3.0, 0.0, 0.0]))
    assert np.isfinite(q).all()


def test_substep_table_never_gives_fewer_substeps_than_the_crane_needs():
    """Between two nodes of ground stiffness the table takes the larger count: with the damped rate
    as with the undamped frequency, no crane inside the ranges needs more."""
    p = DEFAULT.replace(support_damping_ratio=0.5)
    table = substep_table(p, PERIOD, (1.5e6, 1e9), (2e6, 1e9), (0.0, 2e4))
    rng = np.random.default_rng(3)
    c_T = np.exp(rng.uniform(math.log(1.5e6), math.log(1e9), 24))
    c_L = np.exp(rng.uniform(math.log(2e6), math.log(1e9), 24))
    load = rng.uniform(0.0, 2e4, 24)
    n = substeps_for(table, p, PERIOD, c_T, c_L, load)
    for i in range(24):
        need = crane_substeps(p.replace(ground_stiffness=c_T[i], bearing_rigidity=c_L[i], load_mass=load[i]), PERIOD)
        assert n[i] >= need


def test_soft_ground_sinks_no_further_than_the_rest_state_validity():
    """The audit's case: ground 1e5 N/m (then the range's end) gave compressions of 1.07 m and a crane
    at rest "diverged at t = 0.02 s". The range now starts where the default crane with a 90 t load
    (its heaviest tipping load on that ground: boom 80 deg, 8.5 m, over the front) stands within the
    validity."""
    with pytest.raises(ValueError) as err:
        CraneParams(ground_stiffness=1e5)
    assert "ground_stiffness" in one_line(err)
    lo = FIELDS["ground_stiffness"].metadata["range"][0]
    heaviest = DEFAULT.replace(ground_stiffness=lo, load_mass=9e4)
    u = np.array([0.0, heaviest.boom_angle_max, heaviest.boom_base_length, 3.0, 0.0, 0.0])
    u[0] = math.pi  # the boom over the front, its tip near the outrigger centre
    q = CraneModel(heaviest).static_equilibrium(u)
    assert 0.1 < np.abs(q[:4]).max() <= MAX_STATIC_DEFLECTION
    # a crane too heavy for that ground: refused with the reason, before any integration
    heavy = DEFAULT.replace(ground_stiffness=lo, beam_long_mass=1e5, upper_mass=5e4)
    model = CraneModel(heavy)
    for call in (lambda: model.static_equilibrium(REFERENCE_U), lambda: model.simulate(hold(REFERENCE_U), 1.0)):
        with pytest.raises(ValueError) as err:
            call()
        msg = one_line(err)
        assert "sink" in msg and "MAX_STATIC_DEFLECTION" in msg and "ground_stiffness >=" in msg, msg


def test_a_bearing_that_cannot_hold_the_boom_is_named():
    lo = FIELDS["bearing_rigidity"].metadata["range"][0]
    with pytest.raises(ValueError) as err:
        CraneModel(DEFAULT.replace(bearing_rigidity=lo, load_mass=6000.0)).static_equilibrium(REFERENCE_U)
    msg = one_line(err)
    assert "bearing_rigidity" in msg and "cannot hold the boom" in msg, msg


def test_ranges_state_the_old_cross_field_rules():
    """gravity = 0 and a zero wheelbase were refused by rules the ranges did not state."""
    assert FIELDS["gravity"].metadata["range"][0] == MIN_GRAVITY
    assert stands_and_stays({"gravity": MIN_GRAVITY}) == "ok"
    assert any("MIN_WHEELBASE" in rule for rule in CROSS_FIELD_RULES)
    for name in ("front_axle_x", "rear_axle_x"):
        assert f"at least {MIN_WHEELBASE:g} m" in FIELDS[name].metadata["doc"]
    with pytest.raises(ValueError) as err:
        CraneParams(front_axle_x=0.0, rear_axle_x=0.5)
    assert "front_axle_x" in one_line(err)


@pytest.mark.parametrize("soil", [None, "lo"])
def test_slew_safe_at_the_ends_of_the_soil_range_starts_at_rest(soil):
    """The audit's environment case: with ground_stiffness_range=(1e5, 1e5) every SlewSafe episode was
    a tip-over at step 1 with all four supports on the ground. At the range's soft end now every
    episode starts in a valid rest state and a zero command keeps it there."""
    import gymnasium as gym

    import crane_env  # noqa: F401  (registers the ids)

    c_T = FIELDS["ground_stiffness"].metadata["range"][0] if soil else DEFAULT.ground_stiffness
    env = gym.make("TruckCrane/SlewSafe-v0", ground_stiffness_range=(c_T, c_T))
    for seed in range(6):
        _, info = env.reset(seed=seed)
        assert info["ground_stiffness"] == c_T
        for _ in range(3):
            _, _, term, trunc, info = env.step(np.zeros(4, np.float32))
            assert not term and not info["diverged"], (seed, info)
    env.close()
