"""The evaluation report of ``evaluate.py``: the metrics table, figures (matplotlib, Agg backend)
and Markdown, the figure episode's data as CSV, and evaluation.json, which marks a folder as a
report (``check_report_dir`` lets a report be rewritten and refuses anything else)."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .evaluate import METRIC_DEFINITIONS, Episode
from .io import atomic_save, atomic_write_text, check_out_dir
from .policies import PolicySpec

#: evaluation.json marks a folder as an evaluation report (and holds the metrics and episodes)
MARKER = "evaluation.json"
REPORT_KIND = "crane_env evaluation report"
FIG_XI = "xi_vs_time.png"
FIG_MOTION = "slew_radius_vs_time.png"
FIG_TIMES = "completion_time.png"
FIG_SAFETY = "speed_safety.png"
FIG_LEARNING = "learning_curves.png"
TRACE_CSV = "figure_episode.csv"
SUPPORTS = ("S0 rear left", "S1 front left", "S2 front right", "S3 rear right")
#: the baselines the figures are drawn for first
PAPER, MAX_RATE = "paper", "max-rate"


def figure_episode(specs: list[PolicySpec], results: dict[str, list[Episode]], forced: int | None):
    """(episode index, why): the first episode in which max-rate lifts a support, else the first in
    which any policy does, else episode 0; --figure-episode overrides."""
    if forced is not None:
        return forced, "chosen with --figure-episode"
    n = len(next(iter(results.values())))
    order = sorted(specs, key=lambda s: s.baseline != MAX_RATE)  # max-rate first, then as given
    for s in order:
        for i in range(n):
            if results[s.name][i].lifted:
                return i, f"the first episode in which {s.name} lifts a support"
    return 0, "no policy lifts a support in any episode: the first episode"



# ------------------------------------------------------------------------------------------------
# figures and report
# ------------------------------------------------------------------------------------------------
def _shade(ax, tr) -> None:
    cls = tr["stability_class"]
    xt = ax.get_xaxis_transform()
    if (cls == 1).any():
        ax.fill_between(tr["t"], 0, 1, where=cls == 1, transform=xt, color="tab:red", alpha=0.15, step="mid",
                        lw=0, label="conditionally stable")
    if (cls == 2).any():
        ax.fill_between(tr["t"], 0, 1, where=cls == 2, transform=xt, color="black", alpha=0.3, step="mid",
                        lw=0, label="unstable")
    if tr["settling"].any():
        t0 = tr["t"][~tr["settling"]][-1]
        ax.axvline(t0, color="0.3", ls="--", lw=0.8, label="stop (success), then zero commands")


def plot_xi(path: Path, pair: list[tuple[str, Episode]], why: str):
    import matplotlib.pyplot as plt

    cols = len(pair)
    fig, axes = plt.subplots(2, cols, figsize=(6.0 * cols, 6.5), sharex="col", sharey="row", squeeze=False,
                             layout="constrained")
    for c, (name, ep) in enumerate(pair):
        tr = ep.trace
        ax = axes[0, c]
        for i in range(4):
            ax.plot(tr["t"], tr["xi"][:, i] * 1e3, lw=1.0, label=f"xi{i} ({SUPPORTS[i]})")
        ax.axhline(0.0, color="k", lw=0.6)
        _shade(ax, tr)
        ax.set_title(wrapped(f"{name}: episode {ep.index} (seed {ep.seed})", fig, 10, 1 / cols), fontsize=10)
        ax.set_ylabel("ground deflection xi0..xi3 [mm]")
        ax = axes[1, c]
        ax.plot(tr["t"], tr["xi4"] * 1e3, color="tab:purple", lw=1.0, label="xi4")
        _shade(ax, tr)
        ax.set_ylabel("bearing tilt xi4 [mrad]")
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=7, loc="best")
    axes[1, 0].legend(fontsize=7, loc="best")
    fig.suptitle(wrapped(f"Ground deflections and bearing tilt ({why}); <= 0 mm: support lifted", fig, 9), fontsize=9)
    return _save(fig, path)


def plot_motion(path: Path, runs: list[tuple[str, Episode]]):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(8.0, 6.0), sharex=True, layout="constrained")
    for name, ep in runs:
        tr = ep.trace
        k = ~tr["settling"]  # the episode only, not the zero-command window after the stop
        line, = axes[0].plot(tr["t"][k], np.degrees(tr["theta1"][k]), lw=1.2, label=name)
        axes[1].plot(tr["t"][k], tr["radius"][k], lw=1.2, color=line.get_color())
        if ep.completion_time is not None:
            for ax in axes:
                ax.axvline(ep.completion_time, color=line.get_color(), ls=":", lw=0.8)
    ep0 = runs[0][1]
    axes[0].set_ylabel("slew angle theta1 [deg]")
    axes[1].set_ylabel("load radius [m]")
    axes[1].set_xlabel("time [s]")
    axes[0].legend(fontsize=8)
    axes[0].set_title(wrapped(f"Episode {ep0.index} (seed {ep0.seed}); dotted: time of success", fig, 9), fontsize=9)
    return _save(fig, path)


def plot_times(path: Path, results: dict[str, list[Episode]]):
    import matplotlib.pyplot as plt

    names = list(results)
    data = [[e.completion_time for e in eps if e.completion_time is not None] for eps in results.values()]
    bound = [e.lower_bound for e in next(iter(results.values()))]
    labels = [f"{n}\n({len(d)} of {len(results[n])})" for n, d in zip(names, data, strict=True)]
    fig, ax = plt.subplots(figsize=(1.6 * (len(names) + 1) + 2.0, 4.5), layout="constrained")
    pos = np.arange(1, len(names) + 2)
    series = [*data, bound]
    for p, d in zip(pos, series, strict=True):
        if d:
            ax.boxplot([d], positions=[p], widths=0.5, whis=(5, 95), showmeans=True)
    ax.set_xticks(pos, [*labels, "lower bound\n(all)"], fontsize=8)
    ax.set_xlim(0.4, pos[-1] + 0.6)
    ax.set_ylabel("completion time [s]")
    ax.set_title(wrapped("Completion time of the successful episodes (box: quartiles, whiskers: 5-95 %, "
                         "triangle: mean)", fig, 9), fontsize=9)
    return _save(fig, path)


def plot_speed_safety(path: Path, results: dict[str, list[Episode]]):
    """Speed-safety front: per policy, mean completion time of its successful episodes against the
    share of its episodes in which a support lifted (tip-overs marked)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5), layout="constrained")
    for name, eps in results.items():
        times = [e.completion_time for e in eps if e.completion_time is not None]
        if not times:
            continue
        lift = float(np.mean([e.lifted for e in eps]))
        tip = float(np.mean([e.tipped for e in eps]))
        # a legend, not labels beside the points: policies of one config (training seeds) sit on top
        # of each other
        ax.scatter([np.mean(times)], [100 * lift], s=60, marker="X" if tip > 0 else "o", alpha=0.8,
                   label=f"{name}" + (f" (tips {100 * tip:.0f} %)" if tip > 0 else ""))
    ax.set_xlabel("mean completion time of the successful episodes [s]")
    ax.set_ylabel("episodes with a support lifted [%]")
    ax.set_title(wrapped("Speed against safety (lower left is better; X: the policy tips cranes)", fig, 9), fontsize=9)
    if ax.collections:  # a legend only when some policy has a point (a successful episode)
        ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_learning_curves(path: Path, logs: dict[str, dict[str, np.ndarray]]):
    """The periodic evaluations of the evaluated runs (:func:`agents.runs.evaluation_log`) against
    training steps: the share of successful evaluation episodes (the task's ``is_success``) and the
    mean return, each run a thin line, and with several runs their mean and min-max band over the
    evaluation points they share."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True, layout="constrained")
    series = {"returns": [], "successes": []}
    for name, log in logs.items():
        t = log["timesteps"]
        for ax, key in zip(axes, ("successes", "returns"), strict=True):
            if log[key] is None:
                continue
            y = log[key].mean(axis=1) * (100.0 if key == "successes" else 1.0)
            ax.plot(t, y, lw=0.9, alpha=0.7, label=name)
            series[key].append((t, y))
    for ax, key in zip(axes, ("successes", "returns"), strict=True):
        runs = series[key]
        if len(runs) >= 2:
            common = sorted(set.intersection(*(set(t.tolist()) for t, _ in runs)))
            if common:
                ys = np.array([[y[list(t).index(c)] for c in common] for t, y in runs])
                ax.fill_between(common, ys.min(axis=0), ys.max(axis=0), color="k", alpha=0.12,
                                label=f"min-max of {len(runs)} runs")
                ax.plot(common, ys.mean(axis=0), color="k", lw=2, label=f"mean of {len(runs)} runs")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("successful evaluation episodes [%]")
    axes[1].set_ylabel("mean evaluation return")
    axes[1].set_xlabel("training steps")
    axes[0].legend(fontsize=7, loc="lower right")
    axes[0].set_title(wrapped("Learning curves: the runs' periodic evaluations (validation seeds)", fig, 9), fontsize=9)
    return _save(fig, path)


def wrapped(text: str, fig, fontsize: float, share: float = 1.0) -> str:
    """``text`` broken into lines that fit ``share`` of the figure's width at ``fontsize`` [pt] (an
    average character is taken as 0.6 of the font size wide)."""
    import textwrap

    chars = max(int(share * fig.get_figwidth() * 72.0 / (0.6 * fontsize)) - 2, 20)
    return "\n".join(textwrap.wrap(text, chars)) or text


def _save(fig, path: Path):
    """Save ``fig`` (every figure here has a constrained layout: titles, labels and legends inside
    it) and close it; returns the figure, which can still be drawn."""
    import matplotlib.pyplot as plt

    atomic_save(lambda p: fig.savefig(p, dpi=110), path)
    plt.close(fig)
    return fig


def _fmt(v, kind: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if kind == "pct":
        return f"{100 * v:.0f} %" if v == 0 or v >= 0.01 else f"{100 * v:.2f} %"
    if kind == "s":
        return f"{v:.1f}"
    if kind == "x":
        return f"{v:.2f}"
    if kind == "mm":
        return f"{v * 1e3:.2f}"
    if kind == "mrad":
        return f"{v * 1e3:.3f}" if abs(v) < 1e-3 else f"{v * 1e3:.2f}"
    return str(v)


TABLE = (("success", "success_rate", "pct"), ("clean success", "clean_success_rate", "pct"),
         ("tip-over", "tip_over_rate", "pct"),
         ("any lift", "lift_rate", "pct"), ("time cond. stable", "conditionally_stable_share", "pct"),
         ("completion mean [s]", "completion_time_mean", "s"), ("completion p95 [s]", "completion_time_p95", "s"),
         ("/ bound", "bound_ratio_mean", "x"), ("/ oracle", "oracle_ratio_mean", "x"),
         ("/ oracle-free", "oracle_free_ratio_mean", "x"),
         ("cost (lifted periods)", "mean_cost", "x"), ("min xi mean [mm]", "min_xi_mean", "mm"),
         ("min xi worst [mm]", "min_xi_min", "mm"), ("max abs(xi4) mean [mrad]", "max_abs_xi4_mean", "mrad"),
         ("max abs(xi4) worst [mrad]", "max_abs_xi4_max", "mrad"),
         ("residual xi4 mean [mrad]", "residual_xi4_mean", "mrad"),
         ("residual xi4 p95 [mrad]", "residual_xi4_p95", "mrad"))


#: the columns of the safety filter's policies (shown when one of the policies is filtered)
FILTER_TABLE = (("filter interventions", "filter_interventions_mean", "x"),
                ("filter c_T error", "filter_ground_error_mean", "pct"),
                ("filter c_L error", "filter_bearing_error_mean", "pct"))


def metrics_table(metrics: dict[str, dict[str, Any]]) -> str:
    table = TABLE
    if any(m.get("filter_interventions_mean") is not None for m in metrics.values()):
        table = TABLE + FILTER_TABLE
    head = "| policy | " + " | ".join(h for h, _, _ in table) + " |"
    rule = "|---|" + "---:|" * len(table)
    rows = ["| " + name + " | " + " | ".join(_fmt(m.get(k), f) for _, k, f in table) + " |"
            for name, m in metrics.items()]
    return "\n".join([head, rule, *rows])


def report_md(meta: dict[str, Any], specs: list[PolicySpec], metrics: dict[str, dict[str, Any]],
              fig: dict[str, Any]) -> str:
    n, s = meta["episodes"], meta["seed"]
    lines = [
        f"# Evaluation on {meta['env_id']}",
        "",
        "Produced by",
        "",
        f"    {meta['command']}",
        "",
        f"{n} episodes: episode i starts from `env.reset(seed={s} + i)`, seeds {s}..{s + n - 1}, the same "
        f"episodes for every policy; deterministic actions. Written {meta['written']}, "
        f"evaluation took {meta['seconds']:.0f} s.",
        "",
        "Environment arguments: " + (", ".join(f"`{k}={v!r}`" for k, v in meta["env_kwargs"].items())
                                     if meta.get("env_kwargs") else "none (the registered defaults)") + ".",
        "",
        *([f"The policies ending in `+filter` run inside the safety filter `safety_filter={meta['filter']!r}` "
           "(`crane_env/envs/safety_filter.py`).", ""] if meta.get("filter") is not None else []),
        "## Policies",
        "",
        "| policy | what |",
        "|---|---|",
    ]
    for p in specs:
        what = p.source
        if p.kind == "run":
            d = p.details
            norm = f", observations normalised with `{d['vecnormalize']}`" if d["vecnormalize"] else ""
            what = f"{d['algo']} run `{d['run']}`: {d['which']} model `{d['model']}` ({d['timesteps']} steps){norm}"
            if d.get("safety_filter"):
                what += ", inside the safety filter"
        lines.append(f"| {p.name} | {what} |")
    lines += ["", "## Metrics", "", metrics_table(metrics), "",
              f"Full metrics and every episode: [`{MARKER}`]({MARKER}).", ""]
    lines += free_oracle_md(metrics.get("oracle-free"), meta.get("oracle_free_episodes"))
    lines += [
              "## Definitions", "", "```", METRIC_DEFINITIONS, "```", "",
              "## Figures", "",
              f"Figures 1 and 2 show episode {fig['index']} (seed {fig['seed']}): {fig['why']}. "
              f"Their data: [`{TRACE_CSV}`]({TRACE_CSV}).", "",
              f"**Figure 1.** Ground deflections xi0..xi3 and bearing tilt xi4 against time, "
              f"{fig['pair']} (after the paper's Figs. 6-7). Shaded: a support lifted (conditionally "
              "stable); dashed: the stop, after which the crane is held with zero commands for the "
              "residual-oscillation window.", "",
              f"![xi against time]({FIG_XI})", "",
              "**Figure 2.** Slew angle and load radius against time, every policy, same episode.", "",
              f"![slew angle and radius]({FIG_MOTION})", "",
              "**Figure 3.** Completion time of the successful episodes per policy, with the "
              "actuator-limited lower bound of all episodes.", "",
              f"![completion time]({FIG_TIMES})", "",
              "**Figure 4.** Speed against safety: each policy's mean completion time against the share "
              "of its episodes with a support lifted.", "",
              f"![speed against safety]({FIG_SAFETY})", ""]
    if fig.get("learning"):
        lines += ["**Figure 5.** Learning curves of the evaluated runs: their periodic evaluations during "
                  "training (each run's own validation seeds, never these test seeds) against training "
                  "steps; with several runs, their mean and min-max band.", "",
                  f"![learning curves]({FIG_LEARNING})", "", learning_table(fig["learning"]), ""]
    v = meta["versions"]
    lines.append("Versions: " + ", ".join(f"{k} {val}" for k, val in v.items()) + ".")
    return "\n".join(lines) + "\n"


def free_oracle_md(m: dict[str, Any] | None, episodes: list[dict] | None) -> list[str]:
    """report.md's section on the free-form oracle (``oracle-free``'s extra metrics and its episodes)."""
    if not m or not episodes:
        return []
    conv = m.get("mean_time_during_search") or {}
    lines = ["## The free-form oracle against the family", "",
             "Per episode the family oracle's time over the free-form oracle's (`agents.oracle_free`: "
             "what the oracle's hand-written manoeuvre family costs): mean "
             f"{_fmt(m['family_over_free_mean'], 'x')}, min {_fmt(m['family_over_free_min'], 'x')}, max "
             f"{_fmt(m['family_over_free_max'], 'x')}; the free-form plan is faster in {m['free_form_won']} of "
             f"{len(episodes)} episodes. Search: {m['family_compute_time_per_episode']:.1f} s per episode for the "
             f"family, then {m['oracle_free_compute_time_per_episode']:.1f} s for the free form.", ""]
    if conv:
        lines += ["| mean best time [s] | " + " | ".join(k.replace("_", " ") for k in conv) + " |",
                  "|---|" + "---:|" * len(conv),
                  "| | " + " | ".join(_fmt(v, "s") if v is None else f"{v:.2f}" for v in conv.values()) + " |", ""]
    lines += ["| episode | seed | family [s] | free-form [s] | family / free-form | winner |",
              "|---:|---:|---:|---:|---:|---|"]
    lines += [f"| {e['index']} | {e['seed']} | {_fmt(e['family_time'], 's')} | {_fmt(e['time'], 's')} | "
              f"{_fmt(e['family_over_free'], 'x')} | {e['winner']} |" for e in episodes]
    return lines + [""]


def trace_csv(runs: list[tuple[str, Episode]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["policy", "t_s", "xi0_m", "xi1_m", "xi2_m", "xi3_m", "xi4_rad", "stability_class",
                "theta1_rad", "theta2_rad", "radius_m", "rate_theta1", "rate_theta2", "rate_eta1",
                "rate_eta2", "after_stop"])
    for name, ep in runs:
        tr = ep.trace
        for k in range(tr["t"].size):
            w.writerow([name, f"{tr['t'][k]:.1f}", *(f"{x:.6g}" for x in tr["xi"][k]), f"{tr['xi4'][k]:.6g}",
                        int(tr["stability_class"][k]), f"{tr['theta1'][k]:.6g}", f"{tr['theta2'][k]:.6g}",
                        f"{tr['radius'][k]:.6g}", *(f"{x:.6g}" for x in tr["rates"][k]),
                        int(tr["settling"][k])])
    return buf.getvalue()


def check_report_dir(out: Path) -> None:
    """Accept a new or empty folder or a previous report; refuse anything else (before any work)."""

    def refuse(out: Path) -> str | None:
        try:
            data = json.loads((out / MARKER).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            data = None
        if isinstance(data, dict) and data.get("kind") == REPORT_KIND:
            return None
        if (out / "config.yml").exists():
            return f"--out {out} holds a train.py run, not an evaluation report; choose another folder"
        return f"--out {out} is not empty and holds no evaluation report ({MARKER}); choose another folder"

    check_out_dir(out, "--out", refuse)


def learning_table(logs: dict[str, dict[str, np.ndarray]]) -> str:
    """Per run: evaluations, steps of the last one, its success share and mean return, and the best."""
    rows = ["| run | evaluations | last at step | success (last) | return (last) | best return (at step) |",
            "|---|---:|---:|---:|---:|---:|"]
    for name, log in logs.items():
        ret = log["returns"].mean(axis=1)
        suc = "-" if log["successes"] is None else f"{100 * log['successes'][-1].mean():.0f} %"
        b = int(np.argmax(ret))
        rows.append(f"| {name} | {ret.size} | {int(log['timesteps'][-1])} | {suc} | {ret[-1]:.3f} | "
                    f"{ret[b]:.3f} ({int(log['timesteps'][b])}) |")
    return "\n".join(rows)


def write_report(out: Path, meta, specs, metrics, results, fig_index: int, why: str, extra_md: str = "") -> None:
    """Everything of the report folder; ``extra_md``: Markdown appended to report.md (the videos'
    section of :func:`agents.video.video_section`). Runs with a periodic evaluation log add the
    learning curves (Figure 5)."""
    import matplotlib

    from .runs import evaluation_log

    matplotlib.use("Agg")
    out.mkdir(parents=True, exist_ok=True)
    names = [s.name for s in specs]
    paper = next((s.name for s in specs if s.baseline == PAPER), None)
    learned = next((s.name for s in specs if s.kind == "run"), None) or next(
        (s.name for s in specs if s.name != paper), None)
    pair = [n for n in (learned, paper) if n is not None]
    pair_text = " beside ".join(pair) if len(pair) == 2 else pair[0]
    runs = [(n, results[n][fig_index]) for n in names]
    ep = runs[0][1]
    fig = {"index": fig_index, "seed": ep.seed, "why": why, "pair": pair_text}
    logs, seen = {}, set()
    for s in specs:  # one curve per run folder (DIR and DIR@pretrained are one run)
        if s.kind == "run" and s.details["run"] not in seen:
            seen.add(s.details["run"])
            log = evaluation_log(Path(s.details["run"]))
            if log is not None:
                logs[s.name.split("@")[0]] = log
    doc = {"kind": REPORT_KIND, **meta, "figure_episode": fig, "metric_definitions": METRIC_DEFINITIONS,
           "metrics": metrics, "episodes_by_policy": {n: [e.record() for e in results[n]] for n in names}}
    atomic_write_text(out / MARKER, json.dumps(doc, indent=1) + "\n")
    plot_xi(out / FIG_XI, [(n, results[n][fig_index]) for n in pair], why)
    plot_motion(out / FIG_MOTION, runs)
    plot_times(out / FIG_TIMES, results)
    plot_speed_safety(out / FIG_SAFETY, results)
    if logs:
        plot_learning_curves(out / FIG_LEARNING, logs)
        fig["learning"] = logs
    atomic_write_text(out / TRACE_CSV, trace_csv(runs))
    atomic_write_text(out / "report.md", report_md(meta, specs, metrics, fig) + extra_md)

