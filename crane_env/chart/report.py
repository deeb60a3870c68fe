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
from .table import RESOLUTION_T, RatedTable, boom_lengths, rated_table

#: the first line of summary.md: marks a folder as this command's output (it may be rewritten)
REPORT_MARKER = "<!-- written by python -m crane_env.chart -->"
STATIC_CSV = "static_chart.csv"
DYNAMIC_CSV = "dynamic_rating.csv"
STATIC_PNG = "rated_chart.png"
DYNAMIC_PNG = "dynamic_rating.png"
SUMMARY = "summary.md"
TABLE_CSV = "rated_chart.csv"
TABLE_MD = "rated_chart.md"
REPORT_FILES = (STATIC_CSV, DYNAMIC_CSV, STATIC_PNG, DYNAMIC_PNG, SUMMARY, TABLE_CSV, TABLE_MD)
#: a boom length's colour and marker in the static chart (tab10 and a marker each: lines that meet
#: stay told apart)
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*")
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
                    # the manufacturer's rated load: also capped by the structural rated capacity
                    "rated_capped_kg": round(float(chart.capped[k, i, j]), 3),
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


def wrapped(text: str, fig, fontsize: float, share: float = 1.0) -> str:
    """``text`` broken into lines that fit ``share`` of the figure's width at ``fontsize`` [pt] (an
    average character taken as 0.6 of the font size wide)."""
    import textwrap

    chars = max(int(share * fig.get_figwidth() * 72.0 / (0.6 * fontsize)) - 2, 20)
    return "\n".join(textwrap.wrap(text, chars)) or text


def static_plot(table: RatedTable):
    """The rated load chart (:func:`crane_env.chart.table.rated_table`): top, the rated load [t]
    (min(85 % of tipping, rated capacity), before rounding) against the load radius, one panel per
    sector, one line per boom length (its own colour and marker; the boom angle varies along a
    line), the rated capacity drawn as a line; below, each boom length's rated load less the fully
    extended boom's at the same radius [t] (where the lines above nearly meet: what the shorter,
    lighter boom gains). Returns the figure (constrained layout)."""
    plt = _plt()
    cap_t = table.params.rated_capacity / 1000.0
    fig, axes = plt.subplots(2, 4, figsize=(16, 7.5), sharex=True, sharey="row", layout="constrained",
                             height_ratios=(2.0, 1.0))
    colors = plt.cm.tab10(np.arange(table.eta1.size) % 10)
    rated = table.rated_kg / 1000.0
    longest = int(np.argmax(table.eta1))
    for k, sector in enumerate(SECTORS):
        ax, low = axes[0, k], axes[1, k]
        for j, e1 in enumerate(table.eta1):
            style = dict(color=colors[j], marker=MARKERS[j % len(MARKERS)], ms=4, lw=1.2, label=f"boom {e1:g} m")
            ax.plot(table.radius, rated[k, :, j], "-", **style)
            low.plot(table.radius, rated[k, :, j] - rated[k, :, longest], "-", **style)
        ax.axhline(cap_t, color="k", ls="--", lw=1.0, label=f"rated capacity {cap_t:g} t")
        ax.set_ylim(0.0, 1.08 * cap_t)
        ax.set_title(SECTOR_TITLES[sector])
        ax.grid(True, alpha=0.3)
        low.axhline(0.0, color="k", lw=0.6)
        low.set_xlabel("load radius [m]")
        low.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel(f"rated load [t]\n= min({RATING_FACTOR:.0%} of tipping, rated capacity)")
    axes[1, 0].set_ylabel(f"less the {table.eta1[longest]:g} m boom's [t]")
    axes[0, -1].legend(fontsize=8, loc="upper right")
    fig.suptitle(wrapped(f"Rated load chart on outriggers (from the model; one line per boom length, the boom angle "
                         f"varying along it; the table: {TABLE_MD})", fig, 12), fontsize=12)
    return fig


def _save(fig, path: Path) -> Path:
    plt = _plt()
    atomic_save(lambda p: fig.savefig(p, dpi=110), path)
    plt.close(fig)
    return path


def static_figure(table: RatedTable, path: Path) -> Path:
    """:func:`static_plot` saved to ``path``."""
    return _save(static_plot(table), path)


def dynamic_plot(d: DynamicRating):
    """Dynamic rating against c_L, one panel per sector, one colour per boom pose; the static first-lift
    (dashed) and rated (dotted) loads at the same c_L for comparison. The legend names the three line
    styles and the poses' colours. Returns the figure (constrained layout)."""
    plt = _plt()
    from matplotlib.lines import Line2D
    from matplotlib.ticker import NullFormatter

    n = len(d.sectors)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n + 1.0, 4.8), sharey=True, squeeze=False, layout="constrained")
    colors = plt.cm.tab10(np.arange(d.theta2.size) % 10)
    for j, (ax, sector) in enumerate(zip(axes[0], d.sectors, strict=True)):
        for k in range(d.theta2.size):
            c = colors[k]
            ax.plot(d.bearing_rigidity, d.dynamic[:, j, k] / 1000.0, "o-", color=c)
            ax.plot(d.bearing_rigidity, d.first_lift[:, j, k] / 1000.0, "--", color=c, lw=1)
            ax.plot(d.bearing_rigidity, d.rated[:, j, k] / 1000.0, ":", color=c, lw=1)
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())  # the minor decade labels overlap
        ax.set_title(SECTOR_TITLES[sector])
        ax.set_xlabel("bearing rigidity c_L [N m/rad]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].set_ylabel("load [t]")
    styles = [Line2D([], [], color="0.3", ls="-", marker="o", label="dynamic rating"),
              Line2D([], [], color="0.3", ls="--", lw=1, label="static first lift"),
              Line2D([], [], color="0.3", ls=":", lw=1, label="rated (static)")]
    poses = [Line2D([], [], color=colors[k], lw=3,
                    label=f"{math.degrees(d.theta2[k]):.0f} deg, {d.eta1[k]:.1f} m (R {d.radius[k]:.1f} m)")
             for k in range(d.theta2.size)]
    axes[0, -1].legend(handles=styles + poses, fontsize=7)
    fig.suptitle(wrapped(f"Dynamic rating: largest load of a {d.policy} slew through the sector with no support "
                         "lifted", fig, 12), fontsize=12)
    return fig


def dynamic_figure(d: DynamicRating, path: Path) -> Path:
    """:func:`dynamic_plot` saved to ``path``."""
    return _save(dynamic_plot(d), path)


def _t(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.1f}"


def table_csv(t: RatedTable) -> str:
    """The manufacturer's chart as CSV: columns ``sector``, ``radius_m`` and one per boom length
    (its length in m), entries in t (empty: out of reach)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["sector", "radius_m", *[f"{e:g}" for e in t.eta1]])
    for k, sector in enumerate(SECTORS):
        for i, r in enumerate(t.radius):
            w.writerow([sector, f"{r:g}", *[_t(v) for v in t.rated_t[k, i]]])
    return buf.getvalue()


def table_markdown(t: RatedTable, command: str) -> str:
    """The manufacturer's chart as Markdown, one table per sector."""
    p = t.params
    out = [REPORT_MARKER, "# Rated load chart on outriggers (from the model)", "",
           f"`{command}`. Rated load in t at a load radius (rows, m from the slewing axis) with a boom length "
           f"(columns, m): min({RATING_FACTOR:.0%} of the tipping load of the sector, the rated capacity "
           f"{p.rated_capacity / 1000.0:g} t), rounded down to {RESOLUTION_T:g} t; '-': the boom length does not "
           f"reach the radius within the boom angles {math.degrees(p.boom_angle_min):g}-"
           f"{math.degrees(p.boom_angle_max):g} deg. Counterweight {p.counterweight_mass:,.0f} kg, outrigger base "
           f"{2 * p.outrigger_half_span_x:.2f} m x {2 * p.outrigger_half_span_y:.2f} m, hook load hanging from the "
           f"boom tip. Definitions: `docs/rating.md` of crane_env; the same numbers: `{TABLE_CSV}`.", ""]
    for k, sector in enumerate(SECTORS):
        rows = [[f"{r:g}", *[_t(v) or "-" for v in t.rated_t[k, i]]] for i, r in enumerate(t.radius)]
        out += [f"## {SECTOR_TITLES[sector]}", "",
                _md_table(["radius [m]", *[f"{e:g} m" for e in t.eta1]], rows), ""]
    return "\n".join(out)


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
           f"The chart in the manufacturer's form (rated load in t per radius and boom length, per sector): "
           f"[`{TABLE_MD}`]({TABLE_MD}), `{TABLE_CSV}`. Rated load = min({RATING_FACTOR:.0%} of the tipping load "
           f"(ASME B30.5 / SAE J765 outrigger rule), the rated capacity {p.rated_capacity:,.0f} kg); the table "
           f"below gives the {RATING_FACTOR:.0%} rule alone (what the environments' load-moment indicator reads); "
           f"first lift = the load at which a support first carries nothing. All grid poses: `{STATIC_CSV}`. "
           f"'>= {LOAD_SEARCH_MAX:,.0f}' is the search's upper end (the model has no structural limits of its "
           "own). Loads in kg, longest and shortest boom:", ""]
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
    """Every file of the report into the folder ``out`` (created); the manufacturer's chart
    (:func:`crane_env.chart.table.rated_table`) over the static chart's number of boom lengths."""
    out.mkdir(parents=True, exist_ok=True)
    table = rated_table(chart.params, eta1=boom_lengths(chart.params, chart.eta1.size))
    files = [atomic_write_text(out / TABLE_CSV, table_csv(table)),
             atomic_write_text(out / TABLE_MD, table_markdown(table, command)),
             write_csv(out / STATIC_CSV, static_rows(chart)), static_figure(table, out / STATIC_PNG)]
    if d is not None:
        files += [write_csv(out / DYNAMIC_CSV, d.rows()), dynamic_figure(d, out / DYNAMIC_PNG)]
    files.append(atomic_write_text(out / SUMMARY, summary_text(chart, d, command, seconds)))
    return files
