"""The swinging load against the load on the hook: the seven-DOF crane's checks and what the swing
changes in a slew, written for ``docs/model.md`` (section 14, "The load on its rope").

    python tools/sway_report.py [--out results/sway] [--figure docs/img/sway_bearing.png]

Runs, each on ``CraneModel(load="pendulum")`` beside ``CraneModel()`` (the five-DOF load on the hook):

* **checks**: the small-swing period on a rigid crane against 2 pi sqrt(L / g) (rope 3 and 8 m), and
  the steady swing of a slew at 0.1 and 0.2 rad/s against the conical pendulum (exact and first
  order);
* **the paper's slewing case** (180 deg at 0.0675 rad/s, load 3 t on a 3 m rope) at each bearing
  rigidity of the paper's Fig. 6 (c_L 0.5e7, 1e7, 5e7 N m/rad), and the same slew at the
  environments' slew-rate limit (0.25 rad/s): the peak swing, the peak lift of a support and the time
  lifted with the swing and on the hook, and the peak bearing tilt;
* **input shaping on the swing**: the fast slew unshaped and through ZV and ZVD shapers tuned to the
  swing's frequency (the lowest mode of the seven-DOF linearisation): residual swing, lift, time.

Writes ``OUT/sway.json`` (the figures, the host and the date), ``OUT/sway.md`` (the tables) and the
figure (the swing angles of the paper's slew at the three c_L, and the least ground deflection).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from crane_env.control.planning import UNSHAPED, zv_shaper, zvd_shaper  # noqa: E402
from crane_env.physics import CraneModel, CraneParams  # noqa: E402
from crane_env.physics import equations as eq  # noqa: E402
from crane_env.physics.cases import LOAD_PAPER, SLEW_RATE_PAPER, paper_profile  # noqa: E402
from crane_env.physics.profiles import Hold, OperatingProfile, ShapedRamp, SmoothRamp  # noqa: E402

C_L_PAPER = (0.5e7, 1.0e7, 5.0e7)
FAST_SLEW = 0.25  # rad/s, the environments' slew-rate limit (crane_env.envs.config.ActuatorLimits)
DAMPING = 0.005  # the swing's damping ratio (CraneModel's default)


def period_check(rope: float) -> dict:
    rigid = CraneModel(CraneParams(ground_stiffness=1e10, outrigger_stiffness=1e10, bearing_rigidity=1e11,
                                   chassis_torsional_stiffness=1e12), load="pendulum", swing_damping_ratio=0.0)
    u = np.array([0.3, 0.7, 12.342, rope, 0.0, 0.0])
    profile = OperatingProfile(theta1=Hold(u[0]), theta2=Hold(u[1]), eta1=Hold(u[2]), eta2=Hold(rope))
    x0 = np.r_[rigid.static_equilibrium(u), np.zeros(7)]
    x0[5] = 0.01
    r = rigid.simulate(profile, 30.0, x0=x0, sample_dt=0.005)
    s = r.swing[:, 0]
    up = r.t[1:][(s[:-1] < 0) & (s[1:] >= 0)]
    expected = 2 * math.pi * math.sqrt(rope / rigid.params.gravity)
    measured = float(np.diff(up).mean())
    return {"rope_m": rope, "period_s": measured, "pendulum_s": expected, "error": measured / expected - 1}


def energy_check(substeps: int) -> dict:
    """The total energy's drift over 20 s of free swing (0.05 / -0.03 rad) on the elastic crane with
    every damper off, at ``substeps`` RK4 substeps per 0.1 s, over the swing's energy."""
    u = np.array([0.3, 0.7, 12.342, 8.0, 0.0, 0.0])
    model = CraneModel(load="pendulum", swing_damping_ratio=0.0, substep=0.1 / substeps).without_damping()
    q0 = model.static_equilibrium(u)
    x0 = np.r_[q0, np.zeros(7)]
    x0[5], x0[6] = 0.05, -0.03
    profile = OperatingProfile(theta1=Hold(u[0]), theta2=Hold(u[1]), eta1=Hold(u[2]), eta2=Hold(u[3]))
    r = model.simulate(profile, 20.0, x0=x0, sample_dt=0.1)
    z6 = np.zeros(6)
    energy = np.array([model.total_energy(x[:7], x[7:], u, z6) for x in r.state])
    swing = energy[0] - model.total_energy(q0, np.zeros(7), u, z6)
    return {"substeps_per_0.1s": substeps, "drift_over_swing_energy": float((energy.max() - energy.min()) / swing)}


def conical_check(rate: float) -> dict:
    model = CraneModel(load="pendulum", swing_damping_ratio=0.2)
    th2, e1, rope = 0.7, 12.342, 8.0
    profile = OperatingProfile(theta1=SmoothRamp(0.0, 100.0, rate, t_ramp=2.0), theta2=Hold(th2), eta1=Hold(e1),
                               eta2=Hold(rope))
    r = model.simulate(profile, 60.0, sample_dt=0.05)
    phi = float(-r.swing[r.t > 40.0, 1].mean())
    g = model.params.gravity
    radius = float(model.P[eq.P_AX] + e1 * math.cos(th2))
    first = math.atan(rate * rate * radius / g)
    exact = first
    for _ in range(50):
        exact = math.atan(rate * rate * (radius + rope * math.sin(exact)) / g)
    return {"rate_rad_s": rate, "radius_m": radius, "outward_deg": math.degrees(phi),
            "conical_deg": math.degrees(exact), "first_order_deg": math.degrees(first),
            "error_conical": phi / exact - 1, "error_first_order": phi / first - 1}


def slew(c_L: float, rate: float) -> dict:
    """The paper's slewing case (its profile, at ``rate``) on both models at bearing rigidity c_L."""
    profile, t_end = paper_profile("slewing")
    if rate != SLEW_RATE_PAPER:
        profile = OperatingProfile(theta1=SmoothRamp(0.0, math.pi, rate, t_ramp=2.0, t_start=1.0),
                                   theta2=profile.theta2, eta1=profile.eta1, eta2=profile.eta2)
        t_end = profile.t_end + 8.0
    params = CraneParams().replace(bearing_rigidity=c_L, load_mass=LOAD_PAPER)
    out = {"c_L": c_L, "rate_rad_s": rate, "t_end_s": t_end}
    runs = {}
    for load in ("hook", "pendulum"):
        model = CraneModel(params, load=load, swing_damping_ratio=DAMPING)
        r = model.simulate(profile, t_end, sample_dt=0.02)
        summary = r.summary()
        weight = params.total_mass * params.gravity
        out[load] = {"least_support_share": float(r.forces.min() / (weight / 4)), "worst": summary.worst,
                     "peak_lift_mm": float(1e3 * max(0.0, -min(summary.min_xi))),
                     "lifted_s": float(summary.time_conditionally_stable),
                     "peak_tilt_mrad": float(1e3 * np.abs(r.xi4).max()),
                     "peak_swing_deg": float(np.degrees(np.abs(r.swing).max())),
                     "peak_outward_deg": float(np.degrees(max(0.0, -r.swing[:, 1].min()))),
                     "peak_along_deg": float(np.degrees(np.abs(r.swing[:, 0]).max())),
                     "peak_behind_deg": float(np.degrees(max(0.0, -r.swing[:, 0].min())))}
        runs[load] = r
    return out, runs


def shaped_slews(c_L: float = 5.0e7, rate: float = FAST_SLEW) -> list[dict]:
    """The paper's slew at ``rate`` unshaped and through ZV and ZVD shapers tuned to the swing's
    frequency (the lowest mode of the seven-DOF crane's linearisation at the start pose, with the
    swing's damping ratio): the residual swing after the slew, the peak lift, the slew's time."""
    params = CraneParams().replace(bearing_rigidity=c_L, load_mass=LOAD_PAPER)
    model = CraneModel(params, load="pendulum", swing_damping_ratio=DAMPING)
    base, _ = paper_profile("slewing")
    u0 = base.evaluate(0.0)[0]
    freqs, _ = model.natural_frequencies(u0)
    swing_hz = float(freqs[0])
    ramp = SmoothRamp(0.0, math.pi, rate, t_ramp=2.0, t_start=1.0)
    out = []
    for name, shaper in (("unshaped", UNSHAPED), ("ZV", zv_shaper(swing_hz, DAMPING)),
                         ("ZVD", zvd_shaper(swing_hz, DAMPING))):
        slew_profile = ShapedRamp(ramp, shaper.amplitudes, shaper.times) if shaper is not UNSHAPED else ramp
        profile = OperatingProfile(theta1=slew_profile, theta2=base.theta2, eta1=base.eta1, eta2=base.eta2)
        stop = profile.t_end
        r = model.simulate(profile, stop + 10.0, sample_dt=0.02)
        after = r.t >= stop
        summary = r.summary()
        out.append({"shaper": name, "swing_hz": swing_hz, "rate_rad_s": rate, "c_L": c_L, "slew_s": stop - 1.0,
                    "peak_swing_deg": float(np.degrees(np.abs(r.swing).max())),
                    "residual_swing_deg": float(np.degrees(np.abs(r.swing[after]).max())),
                    "residual_along_deg": float(np.degrees(np.abs(r.swing[after, 0]).max())),
                    "residual_radial_deg": float(np.degrees(np.abs(r.swing[after, 1]).max())),
                    "peak_lift_mm": float(1e3 * max(0.0, -min(summary.min_xi))),
                    "lifted_s": float(summary.time_conditionally_stable)})
    return out


def figure(path: Path, runs: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 8.5), sharex=True)
    colors = dict(zip(C_L_PAPER, ("tab:red", "tab:orange", "tab:blue"), strict=True))
    for c_L, pair in runs.items():
        r = pair["pendulum"]
        label = f"c_L = {c_L:.1e} N m/rad"
        axes[0].plot(r.t, np.degrees(r.swing[:, 0]), color=colors[c_L], label=label)
        axes[1].plot(r.t, np.degrees(r.swing[:, 1]), color=colors[c_L], label=label)
        axes[2].plot(r.t, 1e3 * r.xi.min(axis=1), color=colors[c_L], label=f"{label}, load swinging")
        axes[2].plot(pair["hook"].t, 1e3 * pair["hook"].xi.min(axis=1), color=colors[c_L], ls="--", lw=1,
                     label=f"{label}, on the hook")
    axes[0].set_ylabel("phi_t, along the slew [deg]")
    axes[1].set_ylabel("phi_r, radial [deg]\n(negative: outward)")
    axes[2].axhline(0.0, color="k", lw=0.6)
    axes[2].set_ylabel("least ground deflection [mm]\n(negative: a support lifted)")
    axes[2].set_xlabel("t [s]")
    axes[0].set_title("The paper's slew (180 deg at 0.0675 rad/s, 3 t on a 3 m rope), load on its rope")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[2].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def tables(doc: dict) -> str:
    lines = ["| rope [m] | period [s] | 2 pi sqrt(L/g) [s] | error |", "|---:|---:|---:|---:|"]
    lines += [f"| {c['rope_m']:g} | {c['period_s']:.4f} | {c['pendulum_s']:.4f} | {100 * c['error']:+.2f} % |"
              for c in doc["period"]]
    lines += ["", "| slew rate [rad/s] | tip radius [m] | outward swing [deg] | conical pendulum [deg] | error | "
              "first order [deg] | error |", "|---:|---:|---:|---:|---:|---:|---:|"]
    lines += [f"| {c['rate_rad_s']:g} | {c['radius_m']:.2f} | {c['outward_deg']:.3f} | {c['conical_deg']:.3f} | "
              f"{100 * c['error_conical']:+.1f} % | {c['first_order_deg']:.3f} | "
              f"{100 * c['error_first_order']:+.1f} % |"
              for c in doc["conical"]]
    lines += ["", "| slew rate [rad/s] | c_L [N m/rad] | peak swing along / outward [deg] | peak lift of a support "
              "[mm]: swinging / hook | time lifted [s]: swinging / hook | peak tilt xi4 [mrad]: swinging / hook |",
              "|---:|---:|---:|---:|---:|---:|"]
    for s in doc["slew"]:
        p, h = s["pendulum"], s["hook"]
        lines.append(f"| {s['rate_rad_s']:g} | {s['c_L']:.1e} | {p['peak_along_deg']:.2f} / "
                     f"{p['peak_outward_deg']:.2f} | {p['peak_lift_mm']:.1f} / {h['peak_lift_mm']:.1f} | "
                     f"{p['lifted_s']:.1f} / {h['lifted_s']:.1f} | "
                     f"{p['peak_tilt_mrad']:.1f} / {h['peak_tilt_mrad']:.1f} |")
    lines += ["", "| slew, 0.25 rad/s, c_L 5e7 | slew time [s] | peak swing [deg] | residual swing after the slew, "
              "along / radial [deg] | peak lift of a support [mm] | time lifted [s] |",
              "|---|---:|---:|---:|---:|---:|"]
    lines += [f"| {s['shaper']} ({s['swing_hz']:.3f} Hz) | {s['slew_s']:.1f} | {s['peak_swing_deg']:.2f} | "
              f"{s['residual_along_deg']:.2f} / {s['residual_radial_deg']:.2f} | {s['peak_lift_mm']:.1f} | "
              f"{s['lifted_s']:.1f} |" for s in doc["shaped"]]
    lines += ["", "| substeps per 0.1 s | energy drift / swing energy (no damping, 20 s) |", "|---:|---:|"]
    lines += [f"| {e['substeps_per_0.1s']} | {e['drift_over_swing_energy']:.1e} |" for e in doc["energy"]]
    lines += ["", f"Peak swing behind at the paper's slew's start (c_L 5e7): "
              f"{next(s for s in doc['slew'] if s['c_L'] == 5.0e7)['pendulum']['peak_behind_deg']:.2f} deg; "
              f"conical pendulum at {FAST_SLEW:g} rad/s, first order: {doc['conical_at_fast_slew_deg']:.2f} deg."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "sway", help="directory of sway.json, sway.md")
    parser.add_argument("--figure", type=Path, default=ROOT / "docs" / "img" / "sway_bearing.png",
                        help="the figure's path (PNG)")
    args = parser.parse_args(argv)
    if args.figure.suffix.lower() != ".png":
        parser.error(f"--figure {args.figure}: a .png path expected")
    try:  # before minutes of simulation: a folder that can be written
        args.out.mkdir(parents=True, exist_ok=True)
        probe = args.out / ".write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        parser.error(f"--out {args.out}: not a folder that can be written ({e.strerror or e})")
    started = time.time()
    doc = {"written": time.strftime("%Y-%m-%d %H:%M:%S %z"),
           "host": f"{platform.node()} ({platform.processor() or platform.machine()})",
           "command": "python tools/sway_report.py", "swing_damping_ratio": DAMPING}
    print("small-swing period on a rigid crane ...", flush=True)
    doc["period"] = [period_check(rope) for rope in (3.0, 8.0)]
    print("steady slews against the conical pendulum ...", flush=True)
    doc["conical"] = [conical_check(rate) for rate in (0.1, 0.2)]
    print("energy without damping at 8, 16, 32 substeps ...", flush=True)
    doc["energy"] = [energy_check(n) for n in (8, 16, 32)]
    g, radius = CraneParams().gravity, doc["conical"][0]["radius_m"]
    doc["conical_at_fast_slew_deg"] = math.degrees(math.atan(FAST_SLEW ** 2 * radius / g))
    doc["slew"] = []
    runs = {}
    for rate in (SLEW_RATE_PAPER, FAST_SLEW):
        for c_L in C_L_PAPER:
            print(f"slew at {rate:g} rad/s, c_L = {c_L:.1e} N m/rad ...", flush=True)
            row, pair = slew(c_L, rate)
            doc["slew"].append(row)
            if rate == SLEW_RATE_PAPER:
                runs[c_L] = pair
    print("the fast slew through input shapers tuned to the swing ...", flush=True)
    doc["shaped"] = shaped_slews()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "sway.json").write_text(json.dumps(doc, indent=2) + "\n")
    (args.out / "sway.md").write_text(f"<!-- {doc['command']}, {doc['host']}, {doc['written']} -->\n\n" + tables(doc))
    figure(args.figure, runs)
    print(tables(doc))
    print(f"wrote {args.out / 'sway.json'}, {args.out / 'sway.md'} and {args.figure} in {time.time() - started:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
