"""Files of ``python -m crane_env.chart``: CSV tables, PNG charts (matplotlib, Agg backend) and the
Markdown summary, each written atomically."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from crane_env._io import atomic_save, atomic_write_text
from crane_env.physics.rating import LOAD_SEARCH_MAX, RATING_FACTOR, SECTORS, RatedChart, sector_bounds

from .dynamic import DynamicRating

#: the first line of summary.md: marks a folder as this command's output (it may be rewritten)
REPORT_MARKER = "<!-- written by python -m crane_env.chart -->"
STATIC_CSV = "static_chart.csv"
DYNAMIC_CSV = "dynamic_rating.csv"
STATIC_PNG = "rated_chart.png"
DYNAMIC_PNG = "dynamic_rating.png"
SUMMARY = "summary.md"
REPORT_FILES = (STATIC_CSV, DYNAMIC_CSV, STATIC_PNG, DYNAMIC_PNG, SUMMARY)
SECTOR_TITLES = {"rear": "over the rear", "side": "over the side", "front": "over the front", "360": "360 deg"}


def static_rows(chart: RatedChart) -> list[dict]:
    """One dict per (boom angle, boom length, sector) of the static chart."""
    rows = []
    for i, th2 in enumerate(chart.theta2):
        for j, e1 in enumerate(chart.eta1):
            for k, sector in enumerate(SECTORS):
                tip = float(chart.tipping[k, i, j])
                rows.append({
                    "boom_angle_deg": round(math.degrees(th2), 6), "boom_length_m": round(float(e1), 6),
                    "radius_m": round(float(chart.radius[i, j]), 6), "sector": sector,
                    "first_lift_kg": round(float(chart.first_lift[k, i, j]), 3), "tipping_kg": round(tip, 3),
                    "rated_kg": round(float(chart.rated[k, i, j]), 3),
                    # the search's upper end: the model has no structural limit, the loads are "at least"
                    "at_search_limit": tip >= LOAD_SEARCH_MAX,
                })
    return rows


def _csv_text(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def write_csv(path: Path, rows: list[dict]) -> Path:
    return atomic_write_text(path, _csv_text(rows))


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def static_figure(chart: RatedChart, path: Path) -> Path:
    """Rated load (solid) and first-lift load (dotted) against the load radius, one panel per sector,
    one line per boom length (the boom angle varies along a line); loads at the search limit are left
    out."""
    plt = _plt()
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.6), sharey=True)
    colors = plt.cm.viridis(np.linspace(0.0, 0.9, chart.eta1.size))
    for k, (ax, sector) in enumerate(zip(axes, SECTORS, strict=True)):
        for j, e1 in enumerate(chart.eta1):
            r = chart.radius[:, j]
            ok = chart.tipping[k, :, j] < LOAD_SEARCH_MAX
            ax.plot(r[ok], chart.rated[k, ok, j] / 1000.0, "-", color=colors[j], label=f"boom {e1:.1f} m")
            if np.isfinite(chart.first_lift[k]).all():
                okf = ok & (chart.first_lift[k, :, j] < LOAD_SEARCH_MAX)
                ax.plot(r[okf], chart.first_lift[k, okf, j] / 1000.0, ":", color=colors[j], lw=1)
        ax.set_yscale("log")
        ax.set_title(SECTOR_TITLES[sector])
        ax.set_xlabel("load radius [m]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel(f"load [t]: rated = {RATING_FACTOR:.0%} of tipping (solid), first lift (dotted)")
    axes[-1].legend(fontsize=8)
    fig.suptitle("Rated load chart on outriggers (from the model)")
    fig.tight_layout()
    atomic_save(lambda p: fig.savefig(p, dpi=110), path)
    plt.close(fig)
    return path


def dynamic_figure(d: DynamicRating, path: Path) -> Path:
    """Dynamic rating against c_L, one panel per sector, one colour per boom pose; the static first-lift
    (dashed) and rated (dotted) loads at the same c_L for comparison."""
    plt = _plt()
    from matplotlib.ticker import NullFormatter
    n = len(d.sectors)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 4.6), sharey=True, squeeze=False)
    colors = plt.cm.tab10(np.arange(d.theta2.size) % 10)
    for j, (ax, sector) in enumerate(zip(axes[0], d.sectors, strict=True)):
        for k in range(d.theta2.size):
            label = f"{math.degrees(d.theta2[k]):.0f} deg, {d.eta1[k]:.1f} m (R {d.radius[k]:.1f} m)"
            c = colors[k]
            ax.plot(d.bearing_rigidity, d.dynamic[:, j, k] / 1000.0, "o-", color=c, label=f"dynamic, {label}")
            ax.plot(d.bearing_rigidity, d.first_lift[:, j, k] / 1000.0, "--", color=c, lw=1)
            ax.plot(d.bearing_rigidity, d.rated[:, j, k] / 1000.0, ":", color=c, lw=1)
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())  # the minor decade labels overlap
        ax.set_title(SECTOR_TITLES[sector])
        ax.set_xlabel("bearing rigidity c_L [N m/rad]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].set_ylabel("load [t]: dynamic (o), static first lift (--), rated (:)")
    axes[0, -1].legend(fontsize=7)
    fig.suptitle(f"Dynamic rating: largest load of a {d.policy} slew through the sector with no support lifted")
    fig.tight_layout()
    atomic_save(lambda p: fig.savefig(p, dpi=110), path)
    plt.close(fig)
    return path


def _md_table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def _kg(v: float, capped: bool | None = None) -> str:
    """A load [kg] for a table; ">=" where the search stopped at its upper end (``capped``, or the
    value itself at LOAD_SEARCH_MAX)."""
    if not math.isfinite(v):
        return "-"
    capped = v >= LOAD_SEARCH_MAX if capped is None else capped
    return f">= {v:,.0f}" if capped else f"{v:,.0f}"


def summary_text(chart: RatedChart, d: DynamicRating | None, command: str, seconds: float) -> str:
    p = chart.params
    a_r, a_f = sector_bounds(p)
    out = [REPORT_MARKER, "# Rated capacity of the crane on outriggers (from the model)", "",
           f"`{command}` ({seconds:.0f} s). Definitions, geometry and method: `docs/rating.md` of crane_env.", "",
           f"Crane: outrigger base {2 * p.outrigger_half_span_x:.2f} m x {2 * p.outrigger_half_span_y:.2f} m, "
           f"slewing axis at x = {p.bearing_x:.2f} m, counterweight {p.counterweight_mass:,.0f} kg, "
           f"c_L = {p.bearing_rigidity:.3g} N m/rad, c_T = {p.ground_stiffness:.3g} N/m (static chart). "
           f"Sectors (slew angle from the rear): rear |theta1| <= {math.degrees(a_r):.1f} deg, side up to "
           f"{math.degrees(a_f):.1f} deg, front beyond.", "",
           "## Static chart", "",
           f"![rated load chart]({STATIC_PNG})", "",
           f"Rated load = {RATING_FACTOR:.0%} of the tipping load (ASME B30.5 / SAE J765 outrigger rule); first "
           f"lift = the load at which a support first carries nothing. All grid poses: `{STATIC_CSV}`. "
           f"'>= {LOAD_SEARCH_MAX:,.0f}' is the search's upper end (the model has no structural limits). "
           "Loads in kg, longest and shortest boom:", ""]
    rows = []
    capped = chart.tipping >= LOAD_SEARCH_MAX
    for j in sorted({0, chart.eta1.size - 1}):
        for i in range(chart.theta2.size):
            rated = [_kg(chart.rated[k, i, j], bool(capped[k, i, j])) for k in range(4)]
            rows.append([f"{math.degrees(chart.theta2[i]):.0f}", f"{chart.eta1[j]:.1f}", f"{chart.radius[i, j]:.2f}"]
                        + rated + [_kg(chart.first_lift[3, i, j])])
    out.append(_md_table(["boom angle [deg]", "boom [m]", "radius [m]"] + [f"rated {s}" for s in SECTORS]
                         + ["first lift 360"], rows))
    above = chart.rated > chart.first_lift
    out += ["", f"The rated load exceeds the static first-lift load at {int(above.sum())} of {above.size} "
            f"(pose, sector) entries: the 85 % rule bounds tipping, not the lifting of one support.", ""]
    if d is not None:
        out += ["## Dynamic rating against the bearing rigidity", "",
                f"![dynamic rating]({DYNAMIC_PNG})", "",
                f"The largest load that a rest-to-rest `{d.policy}` slew through the sector carries with no support "
                f"lifted (manoeuvre plus {d.settle:g} s at rest), found by bracketing to {d.tolerance:g} kg in the "
                f"compiled batch of cranes: {d.rounds} rounds, {d.cranes_simulated} cranes, {d.compute_time:.0f} s. "
                f"Ground stiffness c_T = {d.ground_stiffness:.3g} N/m, rope {d.rope_length:g} m. "
                f"Rounds in which a lighter load lifted while a heavier did not: {d.non_monotone}. "
                f"All rows: `{DYNAMIC_CSV}`.", ""]
        rows = []
        for r in d.rows():
            rows.append([f"{r['bearing_rigidity_Nm_per_rad']:.3g}", r["sector"], f"{r['boom_angle_deg']:.0f}",
                         f"{r['boom_length_m']:.1f}", f"{r['radius_m']:.2f}",
                         _kg(r["dynamic_rating_kg"]) + (" (static limit)" if r["at_static_limit"] else ""),
                         _kg(r["static_first_lift_kg"]), _kg(r["rated_kg"]),
                         f"{r['dynamic_over_first_lift']:.3f}", f"{r['slew_time_s']:.1f}"])
        out.append(_md_table(["c_L [N m/rad]", "sector", "boom angle [deg]", "boom [m]", "radius [m]",
                              "dynamic [kg]", "first lift [kg]", "rated [kg]", "dynamic / first lift",
                              "slew [s]"], rows))
        ratio = d.dynamic / np.where(d.first_lift > 0, d.first_lift, np.nan)
        over = d.rated > d.dynamic
        span = (float(d.dynamic.min()), float(d.dynamic.max()))
        out += ["", f"Dynamic / static first lift: {np.nanmin(ratio):.3f} to {np.nanmax(ratio):.3f}. The rated load "
                f"exceeds the dynamic rating in {int(over.sum())} of {over.size} cases: a load the chart allows "
                f"lifts a support in a full-rate slew there. Dynamic ratings from {span[0]:,.0f} to "
                f"{span[1]:,.0f} kg over c_L = {d.bearing_rigidity.min():.3g} to "
                f"{d.bearing_rigidity.max():.3g} N m/rad.", ""]
    return "\n".join(out) + "\n"


def write_report(out: Path, chart: RatedChart, d: DynamicRating | None, command: str, seconds: float) -> list[Path]:
    """Every file of the report into the folder ``out`` (created)."""
    out.mkdir(parents=True, exist_ok=True)
    files = [write_csv(out / STATIC_CSV, static_rows(chart)), static_figure(chart, out / STATIC_PNG)]
    if d is not None:
        files += [write_csv(out / DYNAMIC_CSV, d.rows()), dynamic_figure(d, out / DYNAMIC_PNG)]
    files.append(atomic_write_text(out / SUMMARY, summary_text(chart, d, command, seconds)))
    return files
