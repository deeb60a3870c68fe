"""The truck crane declared once (crane_env.physics.declared_crane): its generated five-DOF equations,
drive forces and energies reproduce the hand-written kernels they replaced (a recording), the
checked-in kernels are what the declaration generates, and the seven-DOF variant (the load on its
rope) passes a pendulum's checks: the rest state of the five-DOF model, the small-swing period
2 pi sqrt(L / g), energy conserved to the integrator's accuracy, and the conical pendulum of a
steady slew."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crane_env.physics import CraneModel, CraneParams
from crane_env.physics import equations as eq
from crane_env.physics.generated import truck_crane as generated
from crane_env.physics.profiles import Hold, OperatingProfile, SmoothRamp

MODELS = {(s, c): CraneModel(supports=s, contact=c) for s in ("outriggers", "tyres")
          for c in ("unilateral", "bilateral")}
POSE = np.array([0.3, 0.7, 12.342, 8.0, 0.0, 0.0])
Z6 = np.zeros(6)


def state(draw_values):
    return np.array(draw_values, dtype=float)


settle = st.floats(-0.02, 0.04)  # compressions [m]: lifted (negative) to deep in contact
small = st.floats(-0.3, 0.3)


#: M, f, the drive forces and the paper's energy terms of the hand-written five-DOF kernels the
#: generated ones replaced (the last commit with them: 3f7685d), at 300 seeded states of each model
#: (supports lifted, deep in contact and in the bilateral mode, any slew, luff, boom and rope)
HAND_WRITTEN = Path(__file__).parent / "data" / "hand_written_equations.npz"


@pytest.mark.parametrize("key", sorted(MODELS))
def test_the_generated_equations_are_the_hand_written_kernels(key):
    """The kernels generated from the declaration reproduce the hand-written Kane sums they replaced:
    M and f within 1e-12 of their largest entries, the drives' forces and the energy terms alike."""
    model = MODELS[key]
    with np.load(HAND_WRITTEN) as rec:
        r = {k.split("|")[-1]: rec[k] for k in rec.files if k.startswith(f"{key[0]}|{key[1]}|")}
        names = list(rec["energy_names"])
    assert len(r["q"]) == 300
    for i in range(len(r["q"])):
        args = [r[k][i] for k in ("q", "qd", "u", "ud", "udd")]
        M, f = model.mass_matrix_and_forces(*args)
        assert np.abs(M - r["M"][i]).max() <= 1e-12 * np.abs(r["M"][i]).max()
        assert np.abs(f - r["f"][i]).max() <= 1e-12 * np.abs(r["f"][i]).max()
        Q = model.drive_forces(r["q"][i], r["qd"][i], r["qdd"][i], r["u"][i], r["ud"][i], r["udd"][i])
        assert np.abs(Q - r["drives"][i]).max() <= 1e-12 * np.abs(r["drives"][i]).max()
        e = model.energy_terms(r["q"][i], r["qd"][i], r["u"][i], r["ud"][i])
        assert list(e) == names
        np.testing.assert_allclose(list(e.values()), r["energies"][i], rtol=1e-12,
                                   atol=1e-12 * np.abs(r["energies"][i]).max())


@settings(max_examples=40, deadline=None)
@given(d=st.lists(st.floats(0.0, 0.04), min_size=4, max_size=4), xi4=st.floats(-0.02, 0.02),
       qd=st.lists(small, min_size=5, max_size=5), th1=st.floats(-math.pi, math.pi), th2=st.floats(0.0, 1.3),
       ud=st.lists(small, min_size=6, max_size=6))
def test_the_declared_energies_are_the_papers_terms(d, xi4, qd, th1, th2, ud):
    """The declaration's kinetic energy is Ek1 + ... + Ek6, and its potential energy differs from
    Ep1 + ... + Ep8 by a constant (another zero of the height): the same between any two states."""
    model = MODELS[("outriggers", "unilateral")]
    u = np.array([th1, th2, 12.342, 5.0, 0.1, -0.1])
    q, qd, ud = state([*d, xi4]), state(qd), state(ud)
    out, ref = np.zeros(2), np.zeros(2)
    generated.equations_energy(q, qd, u, ud, model.P, out)
    e = model.energy_terms(q, qd, u, ud)
    q0 = np.array([0.01, 0.01, 0.01, 0.01, 0.0])  # a reference state (any one: the zero of V is arbitrary)
    generated.equations_energy(q0, np.zeros(5), u, Z6, model.P, ref)
    e0 = model.energy_terms(q0, np.zeros(5), u, Z6)
    kinetic = sum(e[f"Ek{i}"] for i in range(1, 7))
    potential = sum(e[f"Ep{i}"] for i in range(1, 9)) - sum(e0[f"Ep{i}"] for i in range(1, 9))
    assert out[0] == pytest.approx(kinetic, rel=1e-9, abs=1e-6)
    assert out[1] - ref[1] == pytest.approx(potential, rel=1e-9, abs=1e-6)


def test_the_checked_in_kernels_are_what_the_declaration_generates():
    """Regenerating the kernels from the declaration gives the checked-in text (a change to the
    declaration must come with ``python -m crane_env.physics.declared_crane``)."""
    pytest.importorskip("sympy")
    from crane_env.physics.declared_crane import main

    assert main(["--check"]) == 0


# --- the seven-DOF variant: the load on its rope ---------------------------------------------------
SWAY = CraneModel(load="pendulum", swing_damping_ratio=0.0)


@settings(max_examples=30, deadline=None)
@given(d=st.lists(settle, min_size=4, max_size=4), xi4=st.floats(-0.02, 0.02),
       qd=st.lists(small, min_size=5, max_size=5), th1=st.floats(-math.pi, math.pi), th2=st.floats(0.0, 1.3),
       e2=st.floats(1.0, 12.0),
       ud=st.lists(small, min_size=6, max_size=6), udd=st.lists(small, min_size=6, max_size=6))
def test_a_load_hanging_plumb_and_still_is_the_five_dof_load(d, xi4, qd, th1, th2, e2, ud, udd):
    """With no swing and no swing rate, the seven-DOF equations' rows and columns of the five-DOF
    coordinates are the five-DOF model's: the load on a still, plumb rope is the load on the hook."""
    q = state([*d, xi4, 0.0, 0.0])
    qd = state([*qd, 0.0, 0.0])
    u = np.array([th1, th2, 12.342, e2, 0.0, 0.0])
    M, f = SWAY.mass_matrix_and_forces(q, qd, u, state(ud), state(udd))
    Mh, fh = MODELS[("outriggers", "unilateral")].mass_matrix_and_forces(q[:5], qd[:5], u, state(ud), state(udd))
    assert np.abs(M[:5, :5] - Mh).max() <= 1e-9 * np.abs(Mh).max()
    assert np.abs(f[:5] - fh).max() <= 1e-9 * np.abs(fh).max()


def test_the_rest_state_is_the_five_dof_one_with_the_load_plumb():
    q = SWAY.static_equilibrium(POSE)
    np.testing.assert_array_equal(q[:5], MODELS[("outriggers", "unilateral")].static_equilibrium(POSE))
    assert q[5] == q[6] == 0.0
    _, f = SWAY.mass_matrix_and_forces(q, np.zeros(7), POSE, Z6, Z6)
    assert np.abs(f).max() < 1e-6 * SWAY.params.total_mass * 9.81


def held(rope: float) -> OperatingProfile:
    return OperatingProfile(theta1=Hold(POSE[0]), theta2=Hold(POSE[1]), eta1=Hold(POSE[2]), eta2=Hold(rope))


@pytest.mark.parametrize("rope", [3.0, 8.0])
def test_the_small_swing_period_is_the_pendulums(rope):
    """On a rigid crane (ground, outriggers and bearing at the top of their ranges) the load swings
    with the period 2 pi sqrt(L / g) within 0.5 %, in both swing directions."""
    rigid = CraneModel(CraneParams(ground_stiffness=1e10, outrigger_stiffness=1e10, bearing_rigidity=1e11,
                                   chassis_torsional_stiffness=1e12), load="pendulum", swing_damping_ratio=0.0)
    u = np.r_[POSE[:3], rope, 0.0, 0.0]
    x0 = np.r_[rigid.static_equilibrium(u), np.zeros(7)]
    x0[5], x0[6] = 0.01, -0.01
    r = rigid.simulate(held(rope), 25.0, x0=x0, sample_dt=0.005)
    expected = 2 * math.pi * math.sqrt(rope / rigid.params.gravity)
    for k in (0, 1):
        s = r.swing[:, k]
        up = r.t[1:][(s[:-1] < 0) & (s[1:] >= 0)]
        assert len(up) >= 3
        assert np.diff(up).mean() == pytest.approx(expected, rel=5e-3)


def test_without_damping_the_energy_is_conserved_to_the_integrators_accuracy():
    """A swing of 0.05 / -0.03 rad on the elastic crane, dampers off: the total energy drifts by less
    than 1e-3 of the swing's energy at the model's substep, and by 12 times less at half of it (the
    drift is RK4's error, not the equations')."""
    drifts = []
    for substep in (None, SWAY.substep / 2):
        model = CraneModel(load="pendulum", swing_damping_ratio=0.0, substep=substep).without_damping()
        q0 = model.static_equilibrium(POSE)
        x0 = np.r_[q0, np.zeros(7)]
        x0[5], x0[6] = 0.05, -0.03
        r = model.simulate(held(POSE[3]), 20.0, x0=x0, sample_dt=0.1)
        energy = np.array([model.total_energy(x[:7], x[7:], POSE, Z6) for x in r.state])
        swing = energy[0] - model.total_energy(q0, np.zeros(7), POSE, Z6)
        drifts.append((energy.max() - energy.min()) / swing)
    assert drifts[0] < 1e-3
    assert drifts[1] < drifts[0] / 12


def test_with_damping_the_swing_decays():
    model = CraneModel(load="pendulum", swing_damping_ratio=0.05)
    x0 = np.r_[model.static_equilibrium(POSE), np.zeros(7)]
    x0[5] = 0.05
    r = model.simulate(held(POSE[3]), 30.0, x0=x0, sample_dt=0.1)
    assert np.abs(r.swing[r.t > 25]).max() < 0.3 * 0.05


@pytest.mark.parametrize("rate", [0.1, 0.2])
def test_a_steady_slew_swings_the_load_out_to_the_conical_pendulum(rate):
    """Slewing at a steady rate omega, the load settles outward (phi_r < 0) at the conical pendulum's
    angle, tan phi = omega^2 (R + L sin phi) / g with R the boom tip's radius (within 1.5 %); at 0.1
    rad/s the first-order tan phi = omega^2 R / g holds within 2 %; no swing along the slew."""
    model = CraneModel(load="pendulum", swing_damping_ratio=0.2)
    th2, e1, rope = POSE[1], POSE[2], POSE[3]
    profile = OperatingProfile(theta1=SmoothRamp(0.0, 100.0, rate, t_ramp=2.0), theta2=Hold(th2), eta1=Hold(e1),
                               eta2=Hold(rope))
    r = model.simulate(profile, 60.0, sample_dt=0.05)
    late = r.t > 40.0
    phi = -r.swing[late, 1].mean()
    radius = model.P[eq.P_AX] + e1 * math.cos(th2)
    g = model.params.gravity
    exact = math.atan(rate * rate * radius / g)
    for _ in range(50):
        exact = math.atan(rate * rate * (radius + rope * math.sin(exact)) / g)
    assert phi == pytest.approx(exact, rel=1.5e-2)
    if rate <= 0.1:
        assert phi == pytest.approx(math.atan(rate * rate * radius / g), rel=2e-2)
    assert abs(r.swing[late, 0].mean()) < 0.01 * phi


def test_the_pendulum_model_refuses_what_it_does_not_have():
    with pytest.raises(ValueError, match="load = 'rope'; allowed: 'hook', 'pendulum'"):
        CraneModel(load="rope")
    with pytest.raises(ValueError, match="swing_damping_ratio"):
        CraneModel(load="pendulum", swing_damping_ratio=0.5)
    with pytest.raises(ValueError, match="energy_terms is the five-DOF model's"):
        SWAY.energy_terms(np.zeros(7), np.zeros(7), POSE, Z6)
    with pytest.raises(ValueError, match="x0 must be 14 finite values"):
        SWAY.simulate(held(8.0), 1.0, x0=np.zeros(10))
    r = MODELS[("outriggers", "unilateral")].simulate(held(8.0), 0.5)
    assert r.state.shape[1] == 10 and np.all(r.swing == 0.0)


def test_the_sway_report_writes_its_checks(tmp_path):
    """tools/sway_report.py (make sway): the checks and the slews into sway.json and sway.md, the
    figure beside them; its period and conical-pendulum figures are the tests' own."""
    import importlib.util
    import json
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("sway_report", Path(__file__).parents[1] / "tools" / "sway_report.py")
    report = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(report)
    assert report.main(["--out", str(tmp_path), "--figure", str(tmp_path / "sway.png")]) == 0
    doc = json.loads((tmp_path / "sway.json").read_text())
    assert {"written", "host", "period", "conical", "slew"} <= set(doc)
    assert all(abs(c["error"]) < 5e-3 for c in doc["period"])
    assert all(abs(c["error_conical"]) < 1.5e-2 for c in doc["conical"])
    assert len(doc["slew"]) == 6 and all({"hook", "pendulum"} <= set(s) for s in doc["slew"])
    assert (tmp_path / "sway.png").stat().st_size > 10_000
    assert "| rope [m] |" in (tmp_path / "sway.md").read_text()
    with pytest.raises(SystemExit):
        report.main(["--figure", str(tmp_path / "sway.svg")])


# --- input shaping on the swing ---------------------------------------------------------------------
def test_a_shaped_ramp_moves_as_its_shares_of_the_ramp():
    """ShapedRamp: the ramp split into the shaper's delayed shares; it ends where the ramp ends, its
    rate integrates to its value, the scalar and the array paths agree, and bad shapers are refused."""
    from crane_env.control.planning import zvd_shaper
    from crane_env.physics import ShapedRamp

    ramp = SmoothRamp(0.0, math.pi, 0.25, t_ramp=2.0, t_start=1.0)
    zvd = zvd_shaper(0.3, 0.01)
    shaped = ShapedRamp(ramp, zvd.amplitudes, zvd.times)
    assert shaped.t_end == pytest.approx(ramp.t_end + zvd.times[-1])
    t = np.linspace(0.0, shaped.t_end + 1.0, 20001)
    x, v, a = shaped(t)
    assert x[-1] == pytest.approx(math.pi, abs=1e-12) and x[0] == 0.0
    assert np.abs(v).max() <= 0.25 + 1e-12
    np.testing.assert_allclose(np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t)), x[1:], atol=1e-6)
    for tt in (0.5, 3.3, 9.0, shaped.t_end + 0.5):
        np.testing.assert_allclose(shaped(tt), [c[0] for c in shaped(np.array([tt]))], rtol=1e-12)
    with pytest.raises(ValueError, match="must sum to 1"):
        ShapedRamp(ramp, (0.5, 0.4), (0.0, 1.0))
    with pytest.raises(ValueError, match="as many times as amplitudes"):
        ShapedRamp(ramp, (0.5, 0.5), (0.0,))
    with pytest.raises(ValueError, match="start at 0 and not decrease"):
        ShapedRamp(ramp, (0.5, 0.5), (1.0, 0.5))


def test_input_shaping_on_the_swing_frequency_leaves_the_load_nearly_still():
    """The fast slew (0.25 rad/s, 180 deg) through a ZVD shaper tuned to the seven-DOF crane's
    lowest mode (the swing) swings the load less than a third as much, during the slew and after it,
    and lifts a support less, than the unshaped slew."""
    from crane_env.control.planning import zvd_shaper
    from crane_env.physics import ShapedRamp

    model = CraneModel(load="pendulum")
    u0 = np.array([0.0, math.radians(45.0), 12.342, 3.0, 0.0, 0.0])
    swing_hz = model.natural_frequencies(u0)[0][0]
    assert swing_hz == pytest.approx(math.sqrt(model.params.gravity / 3.0) / (2 * math.pi), rel=0.03)
    ramp = SmoothRamp(0.0, math.pi, 0.25, t_ramp=2.0, t_start=1.0)
    zvd = zvd_shaper(swing_hz, model.swing_damping_ratio)
    results = []
    for slew in (ramp, ShapedRamp(ramp, zvd.amplitudes, zvd.times)):
        profile = OperatingProfile(theta1=slew, theta2=Hold(u0[1]), eta1=Hold(u0[2]), eta2=Hold(u0[3]))
        r = model.simulate(profile, profile.t_end + 10.0, sample_dt=0.05)
        after = r.t >= profile.t_end
        results.append((np.abs(r.swing).max(), np.abs(r.swing[after]).max(), -min(r.summary().min_xi)))
    (peak, residual, lift), (peak_s, residual_s, lift_s) = results
    assert peak_s < peak / 3 and residual_s < residual / 3 and lift_s < lift


def test_the_environments_step_is_the_models_integration_reordered():
    """sway.step_period (the environments' order: the five-DOF state, then the swing) advances a
    period exactly as sway.integrate_table (the model's order: q, then the rates) over the same
    stage table, and its diagnostics are those of the states it passed through."""
    from crane_env.physics import sway
    from crane_env.physics.integrators import D_FORCE, D_MIN_XI, DIAG_SIZE, constant_acceleration_table

    model = CraneModel(load="pendulum")
    q = model.static_equilibrium(POSE)
    z0 = np.r_[q, np.zeros(7)]
    z0[5:7] = (0.03, -0.02)
    z0[7:14] = (1e-3, -2e-3, 1e-3, 0.0, 1e-4, 0.01, -0.02)
    ud0, udd = np.array([0.1, 0.02, 0.0, 0.0, 0.0, 0.0]), np.array([0.2, -0.1, 0.0, 0.0, 0.0, 0.0])
    n_sub, h = model.substeps_per_period, model.substep
    table = np.empty((2 * n_sub + 1, 18))
    constant_acceleration_table(POSE, ud0, udd, h, n_sub, table)
    Z = np.empty((n_sub + 1, 14))
    status, _ = sway.integrate_table(z0, table, model.sway_parameters, h, n_sub, Z)
    x = np.r_[z0[0:5], z0[7:12], z0[5:7], z0[12:14]]
    diag = np.empty(DIAG_SIZE)
    st, _ = sway.step_period(x, POSE, ud0, udd, model.P, model.swing_damping_ratio, h, n_sub, sway.make_work(), diag)
    assert status == st == 0
    z = Z[-1]
    np.testing.assert_array_equal(x, np.r_[z[0:5], z[7:12], z[5:7], z[12:14]])
    xi = np.array([model.ground_deflection(r[:5]) for r in Z[1:]])
    np.testing.assert_array_equal(diag[D_MIN_XI : D_MIN_XI + 4], xi.min(axis=0))
    np.testing.assert_allclose(diag[D_FORCE : D_FORCE + 4], model.support_forces(z[:7], z[7:]), rtol=1e-12)
