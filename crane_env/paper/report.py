"""The reproduction's Markdown: where every default comes from (the parameter table of
docs/model.md), the natural frequencies, the comparison with the paper, and report.md; and the
regeneration of the generated blocks of a document (``--update-doc``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._io import UserError, atomic_write_text
from ..physics.cases import CASE_NAMES, PaperCase, paper_cases
from ..physics.model import CraneModel
from ..physics.params import CraneParams
from ..physics.profiles import OPERATING_NAMES, Hold, OperatingProfile
from .cases import CASE_CHOICES, FIGURE_FILES, PAPER_FIGURES, REPORT_MARKER
from .runs import Run, _find, run_metrics, simulate_case, static_tilt_deg

_TUNED = "tuned by tools/tune_defaults.py toward the paper's Fig. 7"
SOURCES: dict[str, str] = {
    "outrigger_half_span_x": "assumed: base 4.2 m, middle of the design ranges (3.6-4.6 m)",
    "outrigger_half_span_y": f"{_TUNED} (prior 2.3 m); the design ranges: base 4.0-5.2 m",
    "outrigger_center_x": "assumed: the outrigger rectangle is the reference; the slewing axis is "
                          "0.9 m behind its centre (bearing_x)",
    "ground_stiffness": f"{_TUNED} (prior 15 MN/m); the design ranges: 1.5-40 MN/m, i.e. medium sand under "
                        "a pad",
    "outrigger_stiffness": "assumed: middle of the design ranges (50-300 MN/m)",
    "support_damping_ratio": "assumed: 5 %, the design ranges (3-10 %)",
    "tyre_stiffness": "the design ranges (0.8-1.2 MN/m per tyre), middle",
    "front_axle_x": "assumed: 3-axle truck chassis, 4.2 m from the front axle to the tandem centre",
    "rear_axle_x": "assumed: rear tandem centre 0.3 m behind the slewing axis",
    "tyre_half_track": "assumed: track 2.0 m",
    "tyres_front_per_side": "assumed: single front tyres",
    "tyres_rear_per_side": "assumed: two tyres per side at the rear (twin tyres, or a tandem with single "
                           "tyres lumped at its centre)",
    "chassis_torsional_stiffness": f"{_TUNED} (prior 3.5e7 N m/rad); the soft end of the design ranges "
                                   "(3e7-1.5e8 N m/rad): truck frames are torsionally soft",
    "beam_rear_mass": "assumed: rear outrigger box with its two outriggers",
    "beam_front_mass": "assumed: front outrigger box with its two outriggers",
    "beam_long_mass": "assumed: frame, axles, engine; lower assembly 11.5 t in all "
                      "(the design ranges: 10-14 t)",
    "beam_long_front_x": "assumed: frame 7.2 m long",
    "beam_long_rear_x": "assumed: frame 7.2 m long",
    "driver_cab_mass": "the design ranges: driver's cab ~1-2 t at the front",
    "driver_cab_x": "assumed: cab over the front axle",
    "driver_cab_z": "assumed",
    "bearing_x": "assumed: slewing ring over the rear part of the chassis",
    "bearing_height": "assumed: turntable on the frame, 1.3 m above the outrigger pads",
    "bearing_rigidity": "the paper: 5e7 N m/rad, its stiffest value (Figs. 6-8); the paper cases set "
                        "their own c_L",
    "bearing_damping_ratio": "assumed: 5 % of the tilt mode (Phi2, boom-elevation cylinder)",
    "upper_mass": "the design ranges: upper assembly without boom 3-5 t, middle",
    "upper_cg_x": "assumed: drives and cab slightly behind the slewing axis",
    "upper_cg_z": "assumed",
    "upper_gyration_radius": "assumed",
    "counterweight_mass": f"{_TUNED} (prior 3 t); the light end of the design ranges (2-4 t)",
    "counterweight_x": f"{_TUNED} (prior -2.0 m); the near end of the design ranges (1.5-2.5 m behind "
                       "the slewing axis)",
    "counterweight_z": "assumed",
    "counterweight_gyration_radius": "assumed",
    "boom_pivot_x": "assumed: boom foot 0.5 m behind the slewing axis",
    "boom_pivot_z": "assumed",
    "boom_base_mass": "the design ranges: boom 2-3.5 t; 2.8 t in all",
    "boom_base_length": "the design ranges: ~8.5 m retracted; with the paper's 12.342 m for one section "
                        "out, one section adds 3.842 m",
    "boom_tele_mass": "the design ranges: boom 2-3.5 t; 2.8 t in all",
    "boom_tele_length": "assumed: the telescopic sections lumped into one 7.5 m section",
    "boom_length_max": "the design ranges: up to ~20 m",
    "boom_angle_min": "assumed",
    "boom_angle_max": "assumed",
    "rope_length_min": "assumed",
    "rope_length_max": "assumed",
    "load_mass": "the paper: 3 t (slewing, boom raising)",
    "rated_capacity": "the paper: the AD-16's maximum lifting capacity m_q = 16 t (the crane's rating; the "
                      "model has no structural limit of its own)",
    "gravity": "standard",
}


def _fmt(v) -> str:
    if isinstance(v, float) and v != 0.0 and (abs(v) >= 1e5 or abs(v) < 1e-3):
        return f"{v:.4g}"
    return f"{v:g}" if isinstance(v, float) else str(v)


def parameter_table() -> str:
    """Markdown table of every CraneParams field: default, unit, ranges, meaning, source."""
    from ..physics.params import MODEL_RANGES

    rows = ["| parameter | default | unit | design range | allowed | what it is "
            "| source of the default |",
            "|---|---|---|---|---|---|---|"]
    for name, default, unit, (lo, hi), doc in CraneParams.field_table():
        mr = MODEL_RANGES.get(name)
        mr_s = f"{_fmt(mr[0])} - {_fmt(mr[1])}" if mr else ""
        rows.append(f"| `{name}` | {_fmt(default)} | {unit} | {mr_s} | {_fmt(lo)} - {_fmt(hi)} | {doc} | "
                    f"{SOURCES.get(name, '(not documented)')} |")
    return "\n".join(rows)


def _mode_label(model: CraneModel, q, mode) -> str:
    """Name a mode by where its strain energy sits: bearing tilt, or the support pattern."""
    d, x4 = mode[:4], mode[4]
    k = model.geometry.stiffness
    e_tilt = 0.5 * model.params.bearing_rigidity * x4**2
    e_sup = 0.5 * float(np.sum(k * d**2))
    patterns = {"heave": [1, 1, 1, 1], "pitch": [1, -1, -1, 1], "roll": [1, 1, -1, -1],
                "twist": [1, -1, 1, -1]}
    proj = {n: abs(float(np.dot(d, p))) / 2.0 for n, p in patterns.items()}
    name = max(proj, key=proj.get)
    share = e_tilt / (e_tilt + e_sup) if e_tilt + e_sup > 0 else 0.0
    if share > 0.5:
        return "bearing tilt xi4"
    return f"{name}" + (" + tilt" if share > 0.2 else "")


def frequency_table(base: CraneParams | None = None) -> str:
    """Linearised natural frequencies of the default crane at the paper cases' start poses."""
    rows = ["| supports, pose | c_L [N m/rad] | natural frequencies [Hz] (dominant motion) |",
            "|---|---|---|"]
    seen = set()
    for pc in paper_cases():
        key = (pc.supports, pc.c_L, pc.load_mass)
        if key in seen or pc.case not in ("slewing", "travel"):
            continue
        seen.add(key)
        model = CraneModel(pc.params(base), supports=pc.supports)
        u, _, _ = pc.profile.evaluate(0.0)
        q = model.static_equilibrium(u)
        f, modes = model.natural_frequencies(u, q)
        txt = ", ".join(f"{fi:.2f} ({_mode_label(model, q, modes[:, i])})" for i, fi in enumerate(f))
        pose = (f"{pc.supports}, theta1 = 0, theta2 = 45 deg, boom {u[2]:g} m, "
                f"{pc.load_mass / 1000:g} t")
        rows.append(f"| {pose} | {pc.c_L:.2g} | {txt} |")
    return "\n".join(rows)



def _profile_text(profile: OperatingProfile) -> str:
    parts = []
    for name, c in zip(OPERATING_NAMES, profile.components(), strict=True):
        angle = name.startswith("theta")
        conv = math.degrees if angle else (lambda v: v)
        unit = "deg" if angle else "m"
        if isinstance(c, Hold) or c.distance == 0:
            v = c.value if isinstance(c, Hold) else c.start
            parts.append(f"{name} = {conv(v):.5g} {unit}")
        else:
            parts.append(f"{name} {conv(c.start):.5g} -> {conv(c.end):.5g} {unit}, peak rate "
                         f"{conv(c.peak_rate):.4g} {unit}/s, ramps {c.t_ramp:g} s, moving "
                         f"{c.t_start:g}-{c.t_end:.1f} s")
    return "; ".join(parts)


def _steering_axle(base: CraneParams | None, pc: PaperCase, load: float) -> str:
    model = CraneModel(pc.params(base).replace(load_mass=load), supports="tyres")
    u, _, _ = pc.profile.evaluate(0.0)
    try:
        q = model.static_equilibrium(u)
    except ValueError:
        return f"{load / 1000:g} t: no static equilibrium (the crane tips over the rear)"
    F = model.support_forces(q, np.zeros(5))
    front = F[1] + F[2]
    return f"{load / 1000:g} t: {front / 1e3:.1f} kN on the front axle at rest ({100 * front / F.sum():.1f} %)"


def explanations(runs: Sequence[Run], base: CraneParams | None = None) -> dict[str, str]:
    """Why each figure that is not matched is not, with the model's numbers."""
    out = {}
    by_key = {}
    for r in runs:
        for f in r.metrics["paper"] or []:
            by_key[f["key"]] = (f, r)
    s5 = _find(runs, "slewing", 5.0e7)
    s1 = _find(runs, "slewing", 1.0e7)
    for key, (f, r) in by_key.items():
        if f["verdict"] == "matched":
            continue
        m = r.metrics
        if key.startswith("fig7"):
            out[key] = (
                f"At c_L = 5e7 the model's S0 comes within {1e3 * s5.metrics['xi0_min']:.3f} mm of lift-off "
                f"(paper {0.12:.2f} mm) and at 1e7 lifts {-1e3 * s1.metrics['xi0_min']:.2f} mm (paper 2.79 mm); "
                "the amplitude ratio is "
                f"{s1.metrics['xi0_amplitude_ratio']:.3f} (paper 1.36). c_L moves the supports only through "
                "the tilt of the upper assembly (about 13 kN m more overturning moment at 1e7: the tip moves out by "
                "its height times the extra tilt), so the paper's "
                "2.9 mm difference needs S0 right at its lift-off threshold at 5e7 and a soft frame "
                "twist that lets the lifted corner rise; tools/tune_defaults.py ends at the bounds of "
                "the design ranges (k_t = 3e7 N m/rad, counterweight 2 t at 1.5 m) and cannot keep both a "
                "0.12 mm margin at 5e7 and a 2.79 mm lift at 1e7.")
        elif key == "fig8":
            st0 = static_tilt_deg(r.pc, base, 0.0)
            st1 = static_tilt_deg(r.pc, base, r.pc.profile.t_end)
            out[key] = (
                f"Raising the boom shortens the radius: the static tilt falls from {st0:.3f} to {st1:.3f} deg "
                f"during the case, so every excess over slewing ({s5.metrics['max_abs_xi4_deg']:.3f} deg) is "
                f"dynamic: the raising acceleration at the start lifts xi4 to {m['max_abs_xi4_deg']:.3f} deg "
                f"(+{100 * (m['xi4_ratio_to_slewing'] - 1):.0f} %, paper +67 %). The paper does not print its "
                "profile; the peak grows with the raising acceleration (0.126 rad/s^2 here), so the figure "
                "measures the paper's profile more than the crane.")
        elif f["quantity"] == "max_abs_xi4_deg":
            st = static_tilt_deg(r.pc, base, r.pc.profile.t_end)
            c = m["c_L_to_match_paper"]
            text = (
                f"The bearing tilt is mostly static, xi4 = M / c_L: at the case's end pose the bearing "
                f"moment is {r.pc.c_L * math.radians(st) / 1e3:.0f} kN m (static tilt {st:.3f} deg; dynamic peak "
                f"{m['max_abs_xi4_deg']:.3f} deg). {f['value']} deg at c_L = 5e7 would need about "
                f"{r.pc.c_L * math.radians(f['value']) / 1e3:.0f} kN m, "
                "far more than the paper's load on this crane gives. ")
            if c is not None:
                text += (f"The model reaches {f['value']} deg at c_L = {c:.3g} N m/rad, inside the paper's range "
                         "(0.5e7-5e7): the paper states c_L only for slewing and boom raising, so its figure "
                         "is consistent with a softer bearing in this case. ")
            else:
                text += "No c_L in the paper's range (0.5e7-5e7 N m/rad) gives the paper's value. "
            if r.pc.case == "travel":
                on_out = _outrigger_tilt(r.pc, base)
                text += (
                    f"On flat ground at constant speed nothing excites the bearing: the start and stop "
                    f"of travel add only {m['max_abs_xi4_deg'] - m['xi4_start_deg']:.3f} deg to the static "
                    f"{m['xi4_start_deg']:.3f} deg, and the static tilt on tyres differs from that on "
                    f"outriggers at the same pose ({on_out:.3f} deg) only through the chassis pitch. The "
                    "paper's 1.89 deg, its largest figure, cannot come from travel on flat ground at "
                    "the same c_L as the other cases; with the chosen 1 t it is this model's smallest.")
            out[key] = text
    return out


def _outrigger_tilt(pc: PaperCase, base: CraneParams | None) -> float:
    model = CraneModel(pc.params(base), supports="outriggers")
    u, _, _ = pc.profile.evaluate(0.0)
    return float(np.degrees(model.static_equilibrium(u)[4]))


def _value_text(v, unit) -> str:
    if v is None:
        return "-"
    if isinstance(v, dict):
        return ", ".join(f"{k}: {x:.3f}" for k, x in v.items()) + f" {unit}"
    if unit == "m":
        return f"{1e3 * v:+.3f} mm"
    return f"{v:.3f} {unit}" if unit != "-" else f"{v:.3f}"


def comparison_table(runs: Sequence[Run]) -> str:
    rows = ["| figure | case | c_L [N m/rad] | paper | model | verdict |", "|---|---|---|---|---|---|"]
    for fig in PAPER_FIGURES:
        for r in runs:
            for f in r.metrics["paper"] or []:
                if f["key"] != fig.key:
                    continue
                paper = (fig.text if fig.value is None else
                         f"{fig.relation + ' ' if fig.relation != '=' else ''}"
                         f"{_value_text(fig.value, fig.unit)} ({fig.text})")
                c_L = "all three" if fig.relation == "trend" else f"{r.pc.c_L:.2g}"
                rows.append(f"| {fig.figure} | {fig.case} | {c_L} | {paper} | "
                            f"{_value_text(f['model'], fig.unit)} | {f['verdict']} |")
    return "\n".join(rows)


def runs_table(runs: Sequence[Run]) -> str:
    rows = ["| case | c_L [N m/rad] | load [t] | supports | max abs xi4 [deg] | min xi0..xi3 [mm] | "
            "xi0 peak-to-peak [mm] | worst stability | c_L reaching the paper's xi4 |",
            "|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        m = r.metrics
        c = m["c_L_to_match_paper"]
        rows.append(
            f"| {m['case']} | {m['c_L']:.2g} | {m['load_mass'] / 1000:g} | {m['supports']} | "
            f"{m['max_abs_xi4_deg']:.3f} | {', '.join(f'{1e3 * v:+.2f}' for v in m['min_xi'])} | "
            f"{1e3 * m['xi0_amplitude']:.2f} | {m['worst_stability']} | {'-' if c is None else f'{c:.3g}'} |")
    return "\n".join(rows)


def bilateral_aside(base: CraneParams | None = None) -> str:
    """Fig. 7 in the paper's bilateral reading (linear support springs that may pull)."""
    vals = {}
    for pc in paper_cases():
        if pc.case == "slewing" and pc.c_L in (1.0e7, 5.0e7):
            vals[pc.c_L] = run_metrics(pc, simulate_case(pc, base, contact="bilateral"))
    a, b = vals[1.0e7], vals[5.0e7]
    return (f"With `contact=\"bilateral\"` (support springs that may pull, negative xi read as lift-off) "
            f"the same slewing runs give xi0,min = {1e3 * a['xi0_min']:+.3f} mm at 1e7 and "
            f"{1e3 * b['xi0_min']:+.3f} mm at 5e7, amplitude ratio "
            f"{a['xi0_amplitude'] / b['xi0_amplitude']:.3f}: without the unilateral contact the lifted "
            "corner is held down and c_L matters far less, so the paper's Fig. 7 fits the unilateral "
            "reading (the default) better.")


def _substeps(runs: Sequence[Run]) -> str:
    hs = sorted({round(float(r.res.t[1] - r.res.t[0]), 6) for r in runs})
    return ", ".join(f"{h:.4g}" for h in hs) + " s"


def write_report(runs: Sequence[Run], out: Path, base: CraneParams | None, seconds: float,
                 aside: str | None) -> Path:
    p = base if base is not None else CraneParams()
    lines = [
        "# The paper's numerical example reproduced with crane_env",
        "",
        REPORT_MARKER,
        "",
        "Source: Mijailovic & Selmic, *Influence of angular ball bearing deformation on truck-crane dynamic "
        "stability*, section 4 (AD-16, 16 t). Model: `crane_env.physics.CraneModel` with the default crane "
        "data (`CraneParams()`, table and sources in `docs/model.md`), unilateral support contact, "
        f"fixed-step RK4 (substep {_substeps(runs)}) from the static equilibrium at each case's initial "
        "operating values. "
        f"{len(runs)} runs in {seconds:.1f} s.",
        "",
        "## The paper's figures beside this model's",
        "",
        "Verdicts: `=` figures match within the stated tolerance (xi4 in degrees: 15 %; ratios: 0.05 "
        "(Fig. 7) / 0.10 (Fig. 8); xi0,min: 0.1 mm at 5e7, 0.3 mm at 1e7); `<` and trends as stated.",
        "",
        comparison_table(runs),
        "",
        "## All runs",
        "",
        "Every operation also runs at c_L = 5e7 N m/rad so the operations compare at equal rigidity. The "
        "last column is the c_L in the paper's range (0.5e7-5e7) at which this model's max |xi4| equals "
        "the paper's figure for that case.",
        "",
        runs_table(runs),
        "",
        "## Choices made for each case",
        "",
        "The paper prints no operating profiles (\"known functions ... which correspond to real "
        "exploitation conditions\"). Each is a smooth start / constant rate / smooth stop "
        "(`profiles.SmoothRamp`, half-cosine rate ramps) and is *the paper's fixed profile* for that "
        "operation (`crane_env.physics.cases`).",
        "",
    ]
    travel = next(r for r in runs if r.pc.case == "travel")
    for case in CASE_NAMES:
        r = next(r for r in runs if r.pc.case == case)
        c_Ls = ", ".join(f"{x.pc.c_L:.2g}" for x in runs if x.pc.case == case)
        lines += [f"### {case}", "", CASE_CHOICES[case], "",
                  f"- profile: {_profile_text(r.pc.profile)}",
                  f"- load {r.pc.load_mass / 1000:g} t, supports: {r.pc.supports}, c_L = {c_Ls} N m/rad, "
                  f"run {r.pc.t_end:.1f} s (8 s after the operation stops)", ""]
        if case == "travel":
            lines += ["- steering-axle load with the boom over the rear: "
                      + "; ".join(_steering_axle(base, travel.pc, load) for load in (1000.0, 2000.0, 3000.0))
                      + f". During the chosen run the smallest front tyre force is "
                      f"{min(travel.metrics['min_force'][1:3]) / 1e3:.1f} kN per side (worst class: "
                      f"{travel.metrics['worst_stability']}).", ""]
    slew = sorted((r for r in runs if r.pc.case == "slewing"), key=lambda r: r.pc.c_L)
    lines += ["## Notes on the matched figures", "",
              "- **Fig. 6**: the paper also sees xi4 oscillate at the lower c_L (curves I, II). Here the "
              "swing of xi4 during slewing is "
              + ", ".join(f"{r.metrics['xi4_swing_deg']:.3f} deg at {r.pc.c_L:.2g}" for r in slew)
              + ": slewing hardly excites the tilt, because the slew acts about the vertical and "
              "the tilt lies in the boom plane; only the small centrifugal and Coriolis terms of a "
              "0.0675 1/s slew couple them. The tilt itself is static, xi4 ~ M / c_L.",
              "- **Fig. 7**: S0 (rear left) reaches its minimum with the boom over the right front "
              "quarter. With the torsionally soft frame the rear beam, nearer the slewing ring, takes "
              "most of the side moment, so S0 lifts before S1; once lifted, its height is set by the "
              "frame twist, which makes it sensitive to the ~13 kN m of extra overturning moment that "
              "the larger tilt at c_L = 1e7 gives.", ""]
    lines += ["## Figures not matched, and why", ""]
    expl = explanations(runs, base)
    if not expl:
        lines.append("Every figure is matched.")
    for key, text in expl.items():
        fig = next(f for f in PAPER_FIGURES if f.key == key)
        lines += [f"- **{fig.figure} ({fig.case}, {key})**: {text}", ""]
    if aside:
        lines += ["## The paper's bilateral reading", "", aside, ""]
    lines += ["## Figures", ""]
    lines += [f"- [{name}]({name})" for name in FIGURE_FILES.values()]
    lines += ["", "## Crane data used", "",
              "The defaults of `CraneParams` (see `docs/model.md` for every source); the ones tuned toward "
              "Fig. 7 by `tools/tune_defaults.py`: "
              + ", ".join(f"`{n}` = {_fmt(getattr(p, n))}" for n in
                          ("ground_stiffness", "counterweight_mass", "counterweight_x",
                           "outrigger_half_span_y", "chassis_torsional_stiffness")) + ".", ""]
    return atomic_write_text(out / "report.md", "\n".join(lines))



def update_doc(path: Path, blocks: dict[str, str]) -> None:
    """Replace each ``<!-- BEGIN GENERATED: name -->`` ... ``<!-- END GENERATED: name -->`` block."""
    text = path.read_text(encoding="utf-8")
    for name, body in blocks.items():
        begin, end = f"<!-- BEGIN GENERATED: {name} -->", f"<!-- END GENERATED: {name} -->"
        i, j = text.find(begin), text.find(end)
        if i < 0 or j < i:
            raise UserError(f"--update-doc {path}: no block {begin} ... {end}")
        text = text[: i + len(begin)] + "\n" + body.rstrip() + "\n" + text[j:]
    atomic_write_text(path, text)


