"""What the documented ranges of CraneParams allow: the figures of docs/model.md ("What the ranges
allow") and docs/rating.md ("The model's own tipping").

    .venv/bin/python tools/range_audit.py --out results/range_audit

Measures, for the default crane with one field (or a pair of the stiffness, damping and mass fields)
at the ends of its range:

* ``ends``: per field and end, the automatic RK4 substeps per 0.1 s (:attr:`CraneModel.rate_max`,
  the undamped count in brackets) and whether the crane stands at the paper's slewing pose (clipped
  to its own limits) or why it is refused (a cross-field rule, tipping, the substep cap, the
  rest-state validity);
* ``pairs``: the largest substep count over the pairs and the pairs refused by the cap;
* ``rated_rest``: on the softest ground and on the softest bearing, the largest support deflection
  and bearing tilt of the rest states with the chart's rated loads (every chart pose, every 5 deg of
  slew), against the rest-state validity;
* ``tipping``: at boom 45 deg, 12.342 m, per slew angle 0-180 deg, the tipping load of the bilateral
  edge construction (the centre of pressure of the bilateral support forces on an edge of the
  outrigger rectangle, what the chart used before) beside the model's own (the unilateral two-lift
  load, ``rating.tipping_load``), on the default and on the softest ground.

Writes ``OUT/audit.json`` and ``OUT/audit.md`` (with host and date); a non-empty OUT that is not a
previous report of this command is refused. Bad input is a one-line error and exit status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import itertools
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from crane_env._io import atomic_write_text, check_report_folder, command_line, run_main  # noqa: E402

PROG = "tools/range_audit.py"
FILES = ("audit.json", "audit.md")
MARKER = "<!-- tools/range_audit.py -->"
PAIR_FIELDS = ("ground_stiffness", "outrigger_stiffness", "chassis_torsional_stiffness", "bearing_rigidity",
               "tyre_stiffness", "support_damping_ratio", "bearing_damping_ratio", "beam_rear_mass",
               "beam_front_mass", "beam_long_mass", "driver_cab_mass", "upper_mass", "counterweight_mass",
               "boom_base_mass", "boom_tele_mass", "load_mass")
SLEWS_DEG = (0, 15, 30, 45, 60, 75, 90, 105, 120, 135, 150, 165, 180)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True, metavar="DIR", help="report folder")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    return ap


def _hold(u):
    from crane_env.physics import Hold, OperatingProfile
    from crane_env.physics.profiles import OPERATING_NAMES

    return OperatingProfile(**{n: Hold(float(v)) for n, v in zip(OPERATING_NAMES, u, strict=True)})


def _pose(p):
    from crane_env.physics.parameters import REFERENCE_U

    u = REFERENCE_U.copy()
    u[1] = min(max(u[1], p.boom_angle_min), p.boom_angle_max)
    u[2] = min(max(u[2], p.boom_base_length), p.boom_length_max)
    u[3] = min(max(u[3], p.rope_length_min), p.rope_length_max)
    return u


def _kind(msg: str) -> str:
    for words, kind in (("MAX_SUBSTEPS", "substep cap"), ("would sink", "sinks past the validity"),
                        ("would tilt", "tilts past the validity"), ("cannot hold the boom", "bearing gives way"),
                        ("tips over", "tips over"), ("outside the crane's range", "pose outside its range")):
        if words in msg:
            return kind
    return "cross-field rule"


def crane_outcome(changes: dict, simulate: bool = True) -> dict:
    """Substeps and the rest-state outcome of the default crane with ``changes``."""
    from crane_env.physics import CraneModel, CraneParams
    from crane_env.physics.model import crane_rates
    from crane_env.physics.substeps import substeps_per_period

    row = {"changes": changes}
    try:
        p = CraneParams().replace(**changes)
    except ValueError as e:
        return {**row, "outcome": _kind(str(e)), "message": str(e)}
    omega, rate = crane_rates(p)
    row.update(substeps=substeps_per_period(rate, 0.1), substeps_undamped=substeps_per_period(omega, 0.1),
               rate_max=rate, omega_max=omega)
    try:
        model = CraneModel(p)
        u = _pose(p)
        q = model.static_equilibrium(u)
    except ValueError as e:
        return {**row, "outcome": _kind(str(e)), "message": str(e)}
    row.update(outcome="stands", max_deflection=float(np.abs(q[:4]).max()), tilt=float(abs(q[4])))
    if simulate:
        res = model.simulate(_hold(u), 1.0)
        row["drift"] = float(np.abs(res.state[:, :5] - q).max())
        row["worst"] = res.summary().worst
    return row


def rated_rest(params) -> dict:
    """Largest |d_i| and |xi4| of the rest states with the rated loads of the chart of ``params``."""
    from crane_env.physics import equations as eq
    from crane_env.physics.model import parameter_vector
    from crane_env.physics.rating import rated_chart, sector_of
    from crane_env.physics.statics import static_state

    ch = rated_chart(params)
    P = parameter_vector(params)
    worst_d, worst_t, missing = 0.0, 0.0, 0
    for i, th2 in enumerate(ch.theta2):
        for j, e1 in enumerate(ch.eta1):
            for deg in range(0, 181, 5):
                th1 = math.radians(deg)
                P[eq.P_MQ] = ch.rated[int(sector_of(th1, params)), i, j]
                q = np.zeros(5)
                if not static_state(P, np.array([th1, th2, e1, 3.0, 0.0, 0.0]), q, False, 1e-12, 40, np.inf, 0.5) \
                        or np.sum(q[:4] <= 0.0) >= 2:
                    missing += 1
                    continue
                worst_d = max(worst_d, float(np.abs(q[:4]).max()))
                worst_t = max(worst_t, float(abs(q[4])))
    return {"max_deflection": worst_d, "max_tilt": worst_t, "no_rest_state": missing,
            "largest_rated": float(ch.rated[:3].max())}


def heaviest(params) -> dict:
    """The largest tipping load [kg] of the chart of ``params``, its pose, and the largest support
    deflection of the rest state with it there (the weakest slew angle of its sector)."""
    from crane_env.physics import CraneModel
    from crane_env.physics.rating import SECTORS, rated_chart

    ch = rated_chart(params)
    k, i, j = np.unravel_index(int(np.argmax(ch.tipping[:3])), ch.tipping[:3].shape)
    load = float(ch.tipping[k, i, j])
    model = CraneModel(params.replace(load_mass=load * (1.0 - 1e-4)))
    worst = 0.0
    lo, hi = {0: (0.0, 65.0), 1: (65.0, 140.0), 2: (140.0, 180.0)}[int(k)]
    for deg in np.linspace(lo, hi, 16):
        try:
            q = model.static_equilibrium(np.array([math.radians(deg), ch.theta2[i], ch.eta1[j], 3.0, 0.0, 0.0]))
        except ValueError:
            continue
        worst = max(worst, float(np.abs(q[:4]).max()))
    return {"tipping_kg": load, "sector": SECTORS[int(k)], "boom_angle_deg": float(np.degrees(ch.theta2[i])),
            "boom_length": float(ch.eta1[j]), "max_deflection_at_rest": worst}


def tyres() -> list[dict]:
    """On tyres with the travel case's load, at the ends of ``tyre_stiffness``: the largest support
    deflection at rest at the paper's pose."""
    from crane_env.physics import CraneModel, CraneParams
    from crane_env.physics.cases import LOAD_TRAVEL
    from crane_env.physics.parameters import REFERENCE_U

    rows = []
    for v in next(r for n, _, _, r, _ in CraneParams.field_table() if n == "tyre_stiffness"):
        q = CraneModel(CraneParams(tyre_stiffness=v, load_mass=LOAD_TRAVEL), supports="tyres").static_equilibrium(
            REFERENCE_U)
        rows.append({"tyre_stiffness": v, "load_mass": LOAD_TRAVEL, "max_deflection": float(np.abs(q[:4]).max())})
    return rows


def bilateral_edge_load(params, theta1, theta2, eta1) -> float:
    """The load [kg] at which the centre of pressure of the bilateral static support forces reaches
    an edge of the outrigger rectangle (the chart's construction before), bisection to 0.5 kg."""
    from crane_env.physics import equations as eq
    from crane_env.physics.model import parameter_vector
    from crane_env.physics.rating import tipping_margin
    from crane_env.physics.statics import static_state

    P = parameter_vector(params, contact="bilateral")
    u = np.array([theta1, theta2, eta1, 3.0, 0.0, 0.0])
    F = np.zeros(4)

    def margin(m):
        P[eq.P_MQ] = m
        q = np.zeros(5)
        if not static_state(P, u, q, False, 1e-12, 40, np.inf, 0.5):
            return -1.0
        eq.support_forces(q, np.zeros(5), P, F)
        return float(tipping_margin(F, params))

    lo, hi = 0.0, 1000.0
    while margin(hi) >= 0.0 and hi < 1e5:
        lo, hi = hi, 2.0 * hi
    while hi - lo > 0.5:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if margin(mid) >= 0.0 else (lo, mid)
    return lo


def chart_against_bilateral(params) -> dict:
    """Per sector, the chart's tipping loads over the bilateral edge construction's (the least over
    the sector's slew angles, every 5 deg and the boundaries): min, median, max of the ratio, and the
    count of entries moved by more than 1 % (chart poses at the search limit left out)."""
    from crane_env.physics.rating import LOAD_SEARCH_MAX, SECTORS, rated_chart, sector_bounds

    ch = rated_chart(params)
    a_r, a_f = sector_bounds(params)
    angles = np.r_[np.radians(np.arange(0.0, 181.0, 5.0)), a_r, a_f]
    spans = ((0.0, a_r), (a_r, a_f), (a_f, math.pi))
    ratios = [[], [], []]
    for i, th2 in enumerate(ch.theta2):
        for j, e1 in enumerate(ch.eta1):
            if (ch.tipping[:3, i, j] >= LOAD_SEARCH_MAX).any():
                continue
            edge = np.array([bilateral_edge_load(params, t, th2, e1) for t in angles])
            for k, (lo, hi) in enumerate(spans):
                inside = (angles >= lo - 1e-12) & (angles <= hi + 1e-12)
                ratios[k].append(float(ch.tipping[k, i, j] / edge[inside].min()))
    out = {}
    for k in range(3):
        r = np.array(ratios[k])
        out[SECTORS[k]] = {"min": float(r.min()), "median": float(np.median(r)), "max": float(r.max()),
                           "moved_over_1pct": int((np.abs(r - 1.0) > 0.01).sum()), "entries": int(r.size)}
    return out


def measure(progress=None) -> dict:
    from crane_env.physics import CraneParams
    from crane_env.physics.params import CROSS_FIELD_RULES
    from crane_env.physics.rating import sector_bounds, tipping_load
    from crane_env.physics.substeps import MAX_SUBSTEPS

    t0 = time.perf_counter()
    fields = {f.name: f for f in dataclasses.fields(CraneParams)}
    todo = len(fields) * 2 + 1 + 2 + 2 + 2
    done = 0

    def tick():
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, todo)

    ends = []
    for name, f in fields.items():
        for which, v in zip(("lo", "hi"), f.metadata["range"], strict=True):
            ends.append({"field": name, "end": which, "value": v, **crane_outcome({name: v})})
            tick()
    pairs = []
    for a, b in itertools.combinations(PAIR_FIELDS, 2):
        for va, vb in itertools.product(fields[a].metadata["range"], fields[b].metadata["range"]):
            pairs.append(crane_outcome({a: va, b: vb}, simulate=False))
    tick()
    soft_ground = fields["ground_stiffness"].metadata["range"][0]
    soft_bearing = fields["bearing_rigidity"].metadata["range"][0]
    rested = {}
    for label, p in (("softest ground", CraneParams(ground_stiffness=soft_ground)),
                     ("softest bearing", CraneParams(bearing_rigidity=soft_bearing))):
        rested[label] = rated_rest(p)
        tick()
    th2, e1 = math.radians(45.0), 12.342
    tipping = {}
    for label, p in (("default ground", CraneParams()), ("softest ground", CraneParams(ground_stiffness=soft_ground))):
        a_r, a_f = sector_bounds(p)
        rows = []
        for deg in sorted({*SLEWS_DEG, round(math.degrees(a_r), 1), round(math.degrees(a_f), 1)}):
            th1 = math.radians(deg)
            bil = bilateral_edge_load(p, th1, th2, e1)
            own = tipping_load(p, th1, th2, e1)
            rows.append({"slew_deg": deg, "bilateral_edge_kg": bil, "two_lift_kg": own, "gap": bil / own - 1.0})
        tipping[label] = {"ground_stiffness": p.ground_stiffness, "rows": rows}
        tick()
    against = {}
    for label, p in (("default ground", CraneParams()), ("softest ground", CraneParams(ground_stiffness=soft_ground))):
        against[label] = chart_against_bilateral(p)
        tick()
    stood = [r for r in pairs if r["outcome"] == "stands"]
    stiffest = crane_outcome(dict(ground_stiffness=1e10, outrigger_stiffness=1e10, chassis_torsional_stiffness=1e12,
                                  bearing_rigidity=1e11, tyre_stiffness=1e8, beam_rear_mass=10.0, beam_front_mass=10.0,
                                  beam_long_mass=100.0, driver_cab_mass=0.0), simulate=False)
    return {
        "max_substeps": MAX_SUBSTEPS, "cross_field_rules": list(CROSS_FIELD_RULES), "ends": ends,
        "pairs": {"count": len(pairs), "stand": len(stood),
                  "max_substeps": max(r["substeps"] for r in pairs if "substeps" in r),
                  "capped": [{**r["changes"], "substeps": r["substeps"]} for r in pairs
                             if r["outcome"] == "substep cap"],
                  "refused": {k: sum(r["outcome"] == k for r in pairs) for k in sorted({r["outcome"] for r in pairs})}},
        "rated_rest": rested, "tipping": tipping, "stiffest_lightest": stiffest, "chart_vs_bilateral": against,
        "heaviest_on_softest_ground": heaviest(CraneParams(ground_stiffness=soft_ground)),
        "tyres": tyres(),
        "seconds": time.perf_counter() - t0,
    }


def report(doc: dict, command: str) -> str:
    lines = [MARKER, "# What the ranges of CraneParams allow", "",
             f"`{command}` on {doc['host']}, {doc['date']} ({doc['seconds']:.0f} s).", "",
             "## Every field at either end of its range (the others default)", "",
             f"Substeps per 0.1 s of the automatic RK4 substep (damped rate; undamped in brackets), cap "
             f"MAX_SUBSTEPS = {doc['max_substeps']}; the rest state at the paper's slewing pose (clipped "
             "to the crane's limits) and 1 s at rest.", "",
             "| field | end | value | substeps | rate_max / omega_max [1/s] | outcome |",
             "|---|---|---:|---:|---:|---|"]
    for r in doc["ends"]:
        n = f"{r['substeps']} ({r['substeps_undamped']})" if "substeps" in r else "-"
        out = r["outcome"]
        if out == "stands":
            out += f": max d {r['max_deflection']:.3f} m, tilt {r['tilt']:.3f} rad, drift {r['drift']:.0e} m"
        rates = f"{r['rate_max']:.4g} / {r['omega_max']:.4g}" if "rate_max" in r else "-"
        lines.append(f"| `{r['field']}` | {r['end']} | {r['value']:.4g} | {n} | {rates} | {out} |")
    pr = doc["pairs"]
    lines += ["", "## Pairs of the stiffness, damping and mass fields at their ends", "",
              f"{pr['count']} cranes: {pr['stand']} stand; refused: "
              + ", ".join(f"{k} {v}" for k, v in pr["refused"].items() if k != "stands")
              + f". Most substeps per 0.1 s: {pr['max_substeps']:,}. Over the cap: "
              + "; ".join(", ".join(f"{k} = {v:g}" for k, v in c.items()) for c in pr["capped"]) + ". "
              + "All five stiffnesses at their maximum on the lightest chassis: "
              f"{doc['stiffest_lightest']['substeps']:,} substeps per 0.1 s.", "",
              "## Rest states with the rated loads", "",
              "Every chart pose, slew angles every 5 deg, the rated load of the sector; the rest-state validity "
              "is 0.25 m and 0.25 rad.", "",
              "| crane | largest rated load [kg] | max support deflection [m] | max bearing tilt [rad] "
              "| no rest state |",
              "|---|---:|---:|---:|---:|"]
    for label, r in doc["rated_rest"].items():
        lines.append(f"| {label} | {r['largest_rated']:,.0f} | {r['max_deflection']:.3f} | {r['max_tilt']:.3f} | "
                     f"{r['no_rest_state']} |")
    h = doc["heaviest_on_softest_ground"]
    lines += ["", "Heaviest tipping load of the chart on the softest ground: "
              f"{h['tipping_kg']:,.0f} kg ({h['sector']}, boom {h['boom_angle_deg']:.0f} deg, "
              f"{h['boom_length']:.2f} m); at rest with it, over its sector, the supports deflect at most "
              f"{h['max_deflection_at_rest']:.3f} m."]
    lines += ["", "On tyres with the travel case's load: " + "; ".join(
        f"tyre_stiffness = {r['tyre_stiffness']:.3g} N/m, {r['load_mass']:g} kg: max deflection "
        f"{r['max_deflection']:.3f} m" for r in doc["tyres"]) + "."]
    lines += ["", "## Tipping load per slew angle: the bilateral edge construction and the model's own", "",
              "Boom 45 deg, 12.342 m. Bilateral edge: the centre of pressure of the bilateral support forces on "
              "an edge of the outrigger rectangle. Two-lift: the largest load with fewer than two supports "
              "lifted in the unilateral static equilibrium (`rating.tipping_load`).", ""]
    labels = list(doc["tipping"])
    head = " | ".join(f"{lab} ({doc['tipping'][lab]['ground_stiffness']:.3g} N/m): bilateral / two-lift [kg], gap"
                      for lab in labels)
    lines += [f"| slew [deg] | {head} |", "|---:|" + "---:|" * len(labels)]
    for k, row in enumerate(doc["tipping"][labels[0]]["rows"]):
        cells = []
        for lab in labels:
            r = doc["tipping"][lab]["rows"][k]
            cells.append(f"{r['bilateral_edge_kg']:,.0f} / {r['two_lift_kg']:,.0f}, {100 * r['gap']:+.1f} %")
        lines.append(f"| {row['slew_deg']:g} | " + " | ".join(cells) + " |")
    lines += ["", "## The chart's tipping loads over the bilateral edge construction's", "",
              "Per sector, over the chart's poses (below the search limit): the chart's tipping load over the least "
              "bilateral edge load of the sector's slew angles (every 5 deg and the boundaries).", "",
              "| ground | sector | min | median | max | moved by more than 1 % |", "|---|---|---:|---:|---:|---:|"]
    for label, per in doc["chart_vs_bilateral"].items():
        for sector, r in per.items():
            lines.append(f"| {label} | {sector} | {r['min']:.4f} | {r['median']:.4f} | {r['max']:.4f} | "
                         f"{r['moved_over_1pct']} of {r['entries']} |")
    return "\n".join(lines) + "\n"


def _run(args, argv) -> None:
    from tqdm import tqdm

    check_report_folder(args.out, FILES, "audit.md", MARKER, what="range-audit report")
    with tqdm(total=1, desc="range audit", unit="step", file=sys.stderr, disable=args.quiet) as bar:
        def tick(done, total):
            bar.total = total
            bar.update(done - bar.n)
        doc = measure(progress=tick)
    doc["host"] = f"{platform.node()} ({platform.processor() or platform.machine()})"
    doc["date"] = datetime.datetime.now().astimezone().isoformat(timespec="minutes")
    command = command_line(PROG, argv)
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "audit.json", json.dumps({**doc, "command": command}, indent=1, default=float))
    atomic_write_text(args.out / "audit.md", report(doc, command))
    if not args.quiet:
        print(f"wrote {args.out / 'audit.md'}", file=sys.stderr)


def main(argv=None) -> int:
    args = _parser().parse_args(None if argv is None else list(argv))
    return run_main(PROG, lambda: _run(args, argv))


if __name__ == "__main__":
    sys.exit(main())
