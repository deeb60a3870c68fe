"""The rated load chart (crane_env.physics.rating) and python -m crane_env.chart.

The tipping load is checked against a moment balance written here from CraneParams' masses and
positions (docs/model.md, section 2), not from the model's code, and against the model's own tipping:
the largest load with which ``CraneModel.static_equilibrium`` (unilateral contact) still finds a rest
state with fewer than two supports lifted, searched here by bisection at every slew angle. The
dynamic rating runs one tiny search through the command line (a few seconds); the long sweeps are
the command's, not the tests'.
"""

from __future__ import annotations

import csv
import functools
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crane_env.chart import dynamic as dyn
from crane_env.chart.__main__ import main
from crane_env.physics import CraneParams
from crane_env.physics.equations import P_MQ, support_forces
from crane_env.physics.model import parameter_vector
from crane_env.physics.rating import (
    LOAD_SEARCH_MAX,
    LOAD_TOLERANCE,
    RATING_FACTOR,
    SECTORS,
    RatedChart,
    rate_pose,
    rated_chart,
    sector_bounds,
    sector_of,
    tipping_load,
    tipping_margin,
)
from crane_env.physics.statics import static_state

#: a crane without elastic tilt (bearing, ground, frame at their stiffest): rigid-body statics hold
RIGID = CraneParams(bearing_rigidity=1e11, ground_stiffness=1e10, outrigger_stiffness=1e10,
                    chassis_torsional_stiffness=1e12)


def hand_tipping_over_the_side(p: CraneParams, theta2: float, eta1: float) -> float:
    """Tipping load [kg] with the boom over the right side (theta1 = 90 deg): moment balance of every
    mass about the edge y = half span (S2-S3). The chassis and the cab are symmetric about y = 0;
    the upper bodies lie along the boom direction (+y here) at their offsets from the slewing axis."""
    hy = p.outrigger_half_span_y
    c = math.cos(theta2)
    upper = [  # (mass, offset along the boom direction from the slewing axis)
        (p.upper_mass, p.upper_cg_x),
        (p.counterweight_mass, p.counterweight_x),
        (p.boom_base_mass, p.boom_pivot_x + 0.5 * p.boom_base_length * c),
        (p.boom_tele_mass, p.boom_pivot_x + (eta1 - 0.5 * p.boom_tele_length) * c),
    ]
    lower = p.beam_rear_mass + p.beam_front_mass + p.beam_long_mass + p.driver_cab_mass
    restoring = lower * hy + sum(m * (hy - y) for m, y in upper)
    radius = p.boom_pivot_x + eta1 * c
    return restoring / (radius - hy)


@pytest.mark.parametrize(("theta2_deg", "eta1"), [(0.0, 8.5), (30.0, 14.0), (50.0, 20.0)])
def test_tipping_load_over_the_side_is_the_hand_moment_balance(theta2_deg, eta1):
    th2 = math.radians(theta2_deg)
    hand = hand_tipping_over_the_side(RIGID, th2, eta1)
    assert 100.0 < hand < LOAD_SEARCH_MAX
    assert tipping_load(RIGID, math.pi / 2, th2, eta1) == pytest.approx(hand, rel=1e-4)
    # the elastic crane (default stiffnesses) tips a little earlier: the bearing tilt carries the load out
    elastic = tipping_load(CraneParams(), math.pi / 2, th2, eta1)
    assert 0.9 * hand < elastic <= hand + LOAD_TOLERANCE


#: the softest ground CraneParams allows
SOFTEST = next(r for name, _, _, r, _ in CraneParams.field_table() if name == "ground_stiffness")[0]


def rest_state(p: CraneParams, u, load: float, contact: str = "unilateral"):
    """The static solver of ``CraneModel.static_equilibrium`` and the environments' resets for the
    crane ``p`` carrying ``load`` [kg]: (found, q, support forces [N])."""
    P = _vector(p, contact).copy()
    P[P_MQ] = load  # the statics do not depend on the damping the load changes
    q = np.zeros(5)
    loose = contact == "bilateral"  # the bilateral law only for its forces: no rest-state limits
    found = static_state(P, u, q, False, 1e-12, 40, np.inf, 0.5) if loose else static_state(P, u, q, False)
    F = np.zeros(4)
    support_forces(q, np.zeros(5), P, F)
    return found, q, F


@functools.lru_cache(maxsize=8)
def _vector(p: CraneParams, contact: str) -> np.ndarray:
    return parameter_vector(p, contact=contact)


def holds(p: CraneParams, u, load: float) -> bool:
    """The crane ``p`` has a rest state with ``load`` [kg] at u: the unilateral equilibrium with fewer
    than two supports lifted, within the rest-state validity (the model's own 'not tipped')."""
    found, q, _ = rest_state(p, u, load)
    return bool(found and np.sum(q[:4] <= 0.0) < 2)


def two_lift_load(p: CraneParams, theta1, theta2, eta1, hi) -> float:
    """The model's own tipping load [kg] at one slew angle: the largest load that :func:`holds`, by
    bisection to 1 kg from [0, hi]."""
    u = np.array([theta1, theta2, eta1, 3.0, 0.0, 0.0])
    lo = 0.0
    assert holds(p, u, lo) and not holds(p, u, hi)
    while hi - lo > 1.0:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if holds(p, u, mid) else (lo, mid)
    return lo


@pytest.mark.parametrize("ground", [None, SOFTEST])
def test_chart_tipping_is_the_models_own_two_lift_load_from_0_to_180_deg(ground):
    """Everywhere the chart rates (17 boom angles x 7 boom lengths, the three sectors), on the default
    and on the softest ground: 1 % less than the chart's tipping load has a rest state at every slew
    angle of the sector (every 2.5 deg, between the chart's own check angles, and the boundaries),
    and 1 % more has none at one of them: the chart is the least two-lift load within 1 %."""
    p = CraneParams() if ground is None else CraneParams(ground_stiffness=ground)
    ch = rated_chart(p)
    a_r, a_f = sector_bounds(p)
    angles = np.r_[np.radians(np.arange(1.25, 180.0, 2.5)), a_r, a_f]
    rated = 0
    for i, th2 in enumerate(ch.theta2):
        for j, e1 in enumerate(ch.eta1):
            for k, (lo, hi) in enumerate(((0.0, a_r), (a_r, a_f), (a_f, math.pi))):
                tip = ch.tipping[k, i, j]
                if tip >= LOAD_SEARCH_MAX / 1.01:
                    continue  # at the chart's search limit
                inside = angles[(angles >= lo - 1e-12) & (angles <= hi + 1e-12)]
                poses = [np.array([t, th2, e1, 3.0, 0.0, 0.0]) for t in inside]
                assert all(holds(p, u, 0.99 * tip) for u in poses), (SECTORS[k], th2, e1, tip)
                assert not all(holds(p, u, 1.01 * tip) for u in poses), (SECTORS[k], th2, e1, tip)
                rated += 1
    assert rated >= 300


def test_rated_load_of_a_pose_is_85_percent_of_its_tipping_load():
    r = rate_pose(CraneParams(), math.radians(45.0), 12.342)
    assert (r.tipping > 0).all()
    np.testing.assert_array_equal(r.rated, RATING_FACTOR * r.tipping)
    assert r.tipping[3] == r.tipping[:3].min()


def bilateral_edge_load(p: CraneParams, theta1, theta2, eta1) -> float:
    """The construction the chart used before: the load at which the centre of pressure of the
    bilateral support forces reaches an edge of the outrigger rectangle (bisection to 1 kg)."""
    u = np.array([theta1, theta2, eta1, 3.0, 0.0, 0.0])
    lo, hi = 0.0, 2e4
    while hi - lo > 1.0:
        mid = 0.5 * (lo + hi)
        found, _, F = rest_state(p, u, mid, "bilateral")
        lo, hi = (mid, hi) if found and float(tipping_margin(F, p)) >= 0.0 else (lo, mid)
    return lo


def test_on_three_supports_the_crane_tips_earlier_than_the_bilateral_edge_law_says():
    """The audit's case: boom 45 deg, 12.342 m. Over the side (90 deg) the two laws agree within 1 %;
    at the diagonal (135 deg) a support lifts first, the crane tilts further on three and tips about
    6 % below the bilateral edge load (10,636 kg against the model's 10,048 kg)."""
    p = CraneParams()
    th2, e1 = math.radians(45.0), 12.342
    for deg, gap in ((90.0, (0.0, 0.01)), (135.0, (0.05, 0.07))):
        th1 = math.radians(deg)
        own = two_lift_load(p, th1, th2, e1, 2e4)
        assert tipping_load(p, th1, th2, e1) == pytest.approx(own, rel=2e-3)
        assert gap[0] <= bilateral_edge_load(p, th1, th2, e1) / own - 1.0 <= gap[1]


@pytest.fixture(scope="module")
def chart():
    return RatedChart(CraneParams(), n_theta2=3, n_eta1=2)


def test_rated_load_is_85_percent_of_tipping_and_360_is_the_weakest_sector(chart):
    assert RATING_FACTOR == 0.85
    np.testing.assert_array_equal(chart.rated, 0.85 * chart.tipping)
    np.testing.assert_array_equal(chart.tipping[3], chart.tipping[:3].min(axis=0))
    np.testing.assert_array_equal(chart.first_lift[3], chart.first_lift[:3].min(axis=0))
    assert (chart.tipping > 0).all()


def test_first_lift_never_exceeds_tipping(chart):
    assert (chart.first_lift <= chart.tipping + LOAD_TOLERANCE).all()
    assert (chart.first_lift < chart.tipping).any()


def test_chart_grid_and_lookup_match_rate_pose(chart):
    p = chart.params
    a_r, a_f = sector_bounds(p)
    interior = {0: 0.3 * a_r, 1: 0.5 * (a_r + a_f), 2: 0.5 * (a_f + math.pi)}
    for i, th2 in enumerate(chart.theta2):
        for j, e1 in enumerate(chart.eta1):
            r = rate_pose(p, th2, e1)  # one pose alone: the batched searches change no bit
            np.testing.assert_array_equal(r.first_lift, chart.first_lift[:, i, j])
            np.testing.assert_array_equal(r.tipping, chart.tipping[:, i, j])
            for k, th1 in interior.items():
                for sign in (1.0, -1.0):
                    # the chart's lookup: 85 % of the tipping load, capped by the rated capacity
                    want = min(RATING_FACTOR * r.tipping[k], p.rated_capacity)
                    assert chart(sign * th1, th2, e1) == pytest.approx(want, rel=1e-12)


def test_tipping_only_chart_has_the_same_rated_table(chart):
    tip_only = RatedChart(chart.params, n_theta2=3, n_eta1=2, first_lift=False)
    np.testing.assert_array_equal(tip_only.array, chart.array)
    assert np.isnan(tip_only.first_lift).all()


def test_sector_boundaries_are_the_lines_through_the_pads():
    p = CraneParams()
    a_r, a_f = sector_bounds(p)
    # the pads at (cx +- hx, +- hy), seen from the slewing axis at x = bearing_x
    assert a_r == pytest.approx(math.atan2(p.outrigger_half_span_y,
                                           p.outrigger_center_x + p.outrigger_half_span_x - p.bearing_x))
    assert a_f == pytest.approx(math.atan2(p.outrigger_half_span_y,
                                           p.outrigger_center_x - p.outrigger_half_span_x - p.bearing_x))
    eps = 1e-9
    angles = [0.0, a_r, a_r + eps, -a_r - eps, a_f - eps, a_f, -a_f, math.pi, 2 * math.pi + 0.1, -2 * math.pi + a_f]
    expected = [0, 0, 1, 1, 1, 2, 2, 2, 0, 2]
    assert sector_of(angles, p).tolist() == expected


def test_compiled_lookup_uses_the_same_sectors(chart):
    p = chart.params
    a_r, a_f = sector_bounds(p)
    th1 = np.array([a_r - 1e-6, a_r + 1e-6, a_f - 1e-6, a_f + 1e-6, -a_r + 1e-6, -a_f - 1e-6])
    th2, e1 = chart.theta2[1], chart.eta1[0]
    got = chart(th1, np.full(th1.size, th2), np.full(th1.size, e1))
    want = chart.capped[sector_of(th1, p), 1, 0]
    np.testing.assert_allclose(got, want, rtol=1e-12)


@settings(max_examples=12, deadline=None)
@given(th1=st.floats(-math.pi, math.pi), th2=st.floats(0.0, 1.0), e1=st.floats(8.5, 19.0),
       extra=st.floats(0.5, 6.0))
def test_tipping_load_falls_as_the_boom_extends(th1, th2, e1, extra):
    p = CraneParams()
    short = tipping_load(p, th1, th2, e1)
    long = tipping_load(p, th1, th2, min(e1 + extra, p.boom_length_max))
    assert long <= short + LOAD_TOLERANCE


# --- the dynamic rating's inputs ------------------------------------------------------------------

@pytest.mark.parametrize(("kwargs", "match"), [
    ({"bearing_rigidity": [1e3]}, "bearing_rigidity"),
    ({"sectors": ["top"]}, "sector"),
    ({"sectors": ["rear", "rear"]}, "at most once"),
    ({"theta2": [2.0]}, "theta2"),
    ({"theta2": [0.5, 0.6], "eta1": [10.0]}, "one value per pose"),
    ({"points": 0}, "points"),
    ({"tolerance": 0.0}, "tolerance"),
    ({"policy": "nope"}, "policy"),
])
def test_dynamic_rating_inputs_are_checked(kwargs, match):
    with pytest.raises(ValueError, match=match):
        dyn.check_inputs(**kwargs)


def test_sector_slews_sweep_each_sector():
    p = CraneParams()
    a_r, a_f = sector_bounds(p)
    for s in SECTORS:
        start, goal = dyn.sector_slew(p, s)
        mid = np.linspace(start, goal, 101)[1:-1]
        if s != "360":
            assert set(sector_of(mid, p).tolist()) == {SECTORS.index(s)}
        else:
            assert goal - start == pytest.approx(2 * math.pi)


# --- the command line ---------------------------------------------------------------------------

def test_cli_help():
    out = subprocess.run([sys.executable, "-m", "crane_env.chart", "--help"], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0
    assert "--out DIR" in out.stdout and "--bearing-rigidity" in out.stdout


def test_cli_tiny_run_writes_the_report(tmp_path):
    out = tmp_path / "chart"
    args = ["--out", str(out), "--grid", "3x2", "--bearing-rigidity", "2e7", "--sectors", "side",
            "--boom-angle", "40", "--boom-length", "12", "--tolerance", "300", "--quiet"]
    assert main(args) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["static_chart.csv", "dynamic_rating.csv", "rated_chart.png", "dynamic_rating.png", "summary.md",
         "rated_chart.csv", "rated_chart.md"])
    static = list(csv.DictReader((out / "static_chart.csv").open()))
    assert len(static) == 3 * 2 * 4
    for row in static:
        assert float(row["rated_kg"]) == pytest.approx(0.85 * float(row["tipping_kg"]), rel=1e-5)
    (row,) = list(csv.DictReader((out / "dynamic_rating.csv").open()))
    dynamic, first = float(row["dynamic_rating_kg"]), float(row["static_first_lift_kg"])
    assert 0.0 < dynamic <= first
    if row["at_static_limit"] == "False":
        assert float(row["lifts_at_kg"]) - dynamic <= 300.0
    summary = (out / "summary.md").read_text()
    assert "rated_chart.png" in summary and "dynamic_rating.png" in summary
    # a previous report may be rewritten; the static chart alone drops the stale dynamic files
    assert main(["--out", str(out), "--grid", "2x2", "--no-dynamic", "--quiet"]) == 0
    assert not (out / "dynamic_rating.csv").exists()


@pytest.mark.parametrize(("args", "match"), [
    (["--grid", "1x7"], "--grid"),
    (["--param", "nosuch=1"], "--param"),
    (["--param", "counterweight_mass=-5"], "counterweight_mass"),
    (["--bearing-rigidity", "abc"], "--bearing-rigidity"),
    (["--bearing-rigidity", "1e3"], "bearing_rigidity"),
    (["--boom-angle", "95"], "--boom-angle"),
    (["--boom-length", "30"], "--boom-length"),
    (["--sectors", "top"], "sector"),
    (["--tolerance", "0"], "tolerance"),
])
def test_cli_bad_arguments_are_one_line_and_exit_2(tmp_path, capsys, args, match):
    assert main(["--out", str(tmp_path / "x"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err and err.startswith("python -m crane_env.chart: error:")
    assert not (tmp_path / "x").exists()


def test_cli_refuses_a_foreign_folder(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["--out", str(tmp_path), "--no-dynamic"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "refusing to overwrite" in err
    assert (tmp_path / "notes.txt").read_text() == "mine"


#: the chart's tipping and first-lift loads [kg] (sector, boom angle, boom length) of the default crane,
#: of a soft bearing (0.5e7 N m/rad) and soft ground (3 MN/m), recorded with the hand-written Kane sums
#: (the last commit with them) that the kernels generated from the crane's declaration replaced
RECORDED_CHART = Path(__file__).parent / "data" / "rated_chart_hand_written.npz"


@pytest.mark.parametrize("case", ["default", "soft_bearing", "soft_ground"])
def test_the_chart_is_the_one_the_hand_written_equations_gave(case):
    """Every tipping (and first-lift) load within 1e-7 of the recording: the searches stop within
    LOAD_TOLERANCE (0.5 kg), and where they stop moves with the last bits of the equations, so the
    loads agree far inside it but not to the last bit; the rated loads rounded down to 0.1 t, as the
    chart prints them, are the same."""
    recorded = np.load(RECORDED_CHART)
    params = {"default": CraneParams(), "soft_bearing": CraneParams(bearing_rigidity=0.5e7),
              "soft_ground": CraneParams(ground_stiffness=3e6)}[case]
    chart = RatedChart(params, first_lift=case == "default")
    kinds = ("tipping", "first_lift") if case == "default" else ("tipping",)
    for kind in kinds:
        want, got = recorded[f"{case}_{kind}"], getattr(chart, kind)
        assert np.array_equal(np.isfinite(want), np.isfinite(got))
        ok = np.isfinite(want)
        np.testing.assert_allclose(got[ok], want[ok], rtol=1e-7, atol=0.0)
    np.testing.assert_array_equal(np.floor(RATING_FACTOR * chart.tipping / 100.0),
                                  np.floor(RATING_FACTOR * recorded[f"{case}_tipping"] / 100.0))
