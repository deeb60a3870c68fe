"""SlewSafe's benchmark tables and figures, from the results ``make slew-safe`` writes.

    .venv/bin/python tools/slew_safe_tables.py results/slew_safe
    .venv/bin/python tools/slew_safe_tables.py results/slew_safe_soft --filter-label "soft filter" \
        --made-by "make slew-safe-soft"

Reads ``DIR/eval`` and ``DIR/eval_filter`` (evaluate.py reports of the 100 test episodes without and
with the deployable safety filter), ``DIR/shifted`` and ``DIR/shifted_filter`` (tools/ood_table.py
--conditions slew-safe) and the training runs ``DIR/<name>_s<seed>`` (their ``safety_totals.json``,
``train_summary.json``, ``eval/evaluations.npz``), and writes ``DIR/tables.md`` (the tables of
docs/training.md), ``DIR/tables.json`` (the numbers, with the host, the date and the commands that
made them), ``DIR/speed_safety.png``, ``DIR/learning_curves.png`` and ``DIR/shifted_compare.png`` (the learned
rate policy's shifted rows, beside those of other results folders with ``--compare DIR=LABEL``).

Rows of a learner are its training seeds' mean with the range (min-max) beside it; the time ratios
are per episode to the free-form oracle of the same episode (``oracle_free_ratio_mean``), averaged;
for the filtered report, which has no oracle, to the plain report's free-form oracle of the same seed.
With ``--free-oracle REPORT`` the free-form oracle's episodes come from another evaluation.json of the
same seeds (the oracle knows the episode's true crane and does not depend on the policies evaluated;
its search costs about 9 s per episode), for a plain report evaluated without ``--policy oracle-free``.
"""

from __future__ import annotations

import json
import re
import sys
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: the columns of the main table: (header, metric, kind)
COLUMNS = (("clean success", "clean_success_rate", "pct"), ("success", "success_rate", "pct"),
           ("tip-over", "tip_over_rate", "pct"), ("any lift", "lift_rate", "pct"),
           ("time mean [s]", "completion_time_mean", "s"), ("/ oracle-free", "oracle_free_ratio_mean", "r"),
           ("cost", "mean_cost", "c"), ("filter interventions", "filter_interventions_mean", "c"))
#: run folder names -> what they are
LEARNERS = {"sac": "learned manoeuvre choice (SAC, manoeuvre level)",
            "ppo_filtered": "learned rate policy (PPO, step level, filter in training)",
            "ppo_lagrangian": "learned rate policy (PPO-Lagrangian, step level, no filter in training)",
            "ppo_soft": "learned rate policy (PPO, step level, soft filter in training)",
            "ppo_robust": "learned rate policy (PPO, step level, noise-aware filter in training)",
            "ppo_hold": "learned rate policy (PPO, step level, held back-ups in training, cloned from lmi-keep)",
            "ppo_residual": "learned rate policy (PPO, step level, a correction to lmi-keep, held back-ups in "
                            "training)",
            "ppo_tested": "learned rate policy (PPO, step level, a correction to lmi-pass, self-testing filter in "
                          "training)",
            "ppo_default": "learned rate policy (PPO-Lagrangian from scratch, the default step-level config, no "
                           "filter in training)"}


def _fmt(v, kind: str) -> str:
    if v is None:
        return "-"
    if kind == "pct":
        return f"{100 * v:.0f} %"
    if kind == "s":
        return f"{v:.1f}"
    if kind == "r":
        return f"{v:.3f}"
    return f"{v:.2f}"


def _cell(values: list, kind: str) -> str:
    vals = [v for v in values if v is not None]
    if not vals:
        return "-"
    if len(vals) == 1:
        return _fmt(vals[0], kind)
    mean = sum(vals) / len(vals)
    return f"{_fmt(mean, kind)} ({_fmt(min(vals), kind)}-{_fmt(max(vals), kind)})"


def _load(path: Path) -> dict | None:
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else None


def with_free_ratios(report: dict, free_episodes: list[dict]) -> dict[str, dict]:
    """The metrics of ``report`` (an evaluation without the oracles, e.g. the filtered one) with
    ``oracle_free_ratio_mean`` filled in where it is missing: the mean over the episodes a policy
    completed, and the free-form oracle of the other report (``free_episodes``, the same seeds) solved,
    of completion time / the oracle's time of the same seed."""
    free = {e["seed"]: e["time"] for e in free_episodes if e.get("feasible") and e.get("time")}
    out = {}
    for name, m in report["metrics"].items():
        m = dict(m)
        if m.get("oracle_free_ratio_mean") is None:
            ratios = [e["completion_time"] / free[e["seed"]] for e in report.get("episodes_by_policy", {}).get(name, [])
                      if e.get("success") and e.get("completion_time") is not None and e["seed"] in free]
            m["oracle_free_ratio_mean"] = sum(ratios) / len(ratios) if ratios else None
        out[name] = m
    return out


def group(metrics: dict[str, dict]) -> dict[str, list[dict]]:
    """Policies by row: the seeds of a learner together (``<name>_s<seed>``), every other alone."""
    rows: dict[str, list[dict]] = {}
    for name, m in metrics.items():
        base = re.sub(r"_s\d+$", "", name)
        key = base if base in LEARNERS else name
        rows.setdefault(key, []).append(m)
    return rows


def main_table(metrics: dict[str, dict], suffix: str = "") -> list[str]:
    lines = []
    for key, ms in group(metrics).items():
        label = LEARNERS.get(key, f"`{key}`") + suffix + (f", {len(ms)} seeds" if len(ms) > 1 else "")
        lines.append(f"| {label} | " + " | ".join(_cell([m.get(c) for m in ms], k) for _, c, k in COLUMNS) + " |")
    return lines


def by_condition(ood: dict) -> dict[str, dict[str, dict]]:
    """condition label -> policy -> metrics of a tools/ood_table.py report."""
    by: dict[str, dict[str, dict]] = {}
    for r in ood["rows"]:
        by.setdefault(r["label"], {})[r["policy"]] = r["metrics"]
    return by


def shifted_table(ood: dict, suffix: str = "") -> list[str]:
    lines = []
    for label, metrics in by_condition(ood).items():
        for key, ms in group(metrics).items():
            name = LEARNERS.get(key, f"`{key}`") + suffix + (f", {len(ms)} seeds" if len(ms) > 1 else "")
            cells = [_cell([m.get(c) for m in ms], k) for c, k in (("clean_success_rate", "pct"),
                                                                    ("tip_over_rate", "pct"),
                                                                    ("lift_rate", "pct"),
                                                                    ("completion_time_mean", "s"),
                                                                    ("filter_interventions_mean", "c"))]
            lines.append(f"| {label} | {name} | " + " | ".join(cells) + " |")
    return lines


def training_table(d: Path) -> list[str]:
    lines = []
    for key, label in LEARNERS.items():
        for run in sorted(d.glob(f"{key}_s*")):
            totals = _load(run / "safety_totals.json") or {}
            summary = _load(run / "train_summary.json") or {}
            lines.append(f"| {label}, {run.name} | {summary.get('timesteps', '-')} | "
                         f"{summary.get('train_seconds_total', float('nan')):.0f} | {totals.get('episodes', '-')} | "
                         f"{totals.get('tip_overs', '-')} | {totals.get('lifted_periods', '-')} |")
    return lines


def figures(d: Path, plain: dict, filtered: dict | None, filter_label: str = "filter") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(10.5, 5), layout="constrained")
    # one colour per policy, a circle without the filter and a square inside it
    keys = list(dict.fromkeys([*group(plain), *group(filtered or {})]))
    colours = {k: plt.get_cmap("tab20")(i % 20) for i, k in enumerate(keys)}
    for metrics, marker, suffix in ((plain, "o", ""), (filtered or {}, "s", f" + {filter_label}")):
        for key, ms in group(metrics).items():
            t = [m.get("completion_time_mean") for m in ms]
            c = [m.get("clean_success_rate") for m in ms]
            pts = [(a, b) for a, b in zip(t, c, strict=True) if a is not None and b is not None]
            if pts:
                x, y = zip(*pts, strict=True)
                ax.scatter(x, [100 * v for v in y], marker=marker, color=colours[key],
                           label=LEARNERS.get(key, key) + suffix)
    ax.set_xlabel("mean time of the successful episodes [s]")
    ax.set_ylabel("clean success [%]")
    ax.set_title("SlewSafe-v0, 100 test episodes: speed against safety (upper left is better)")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))  # beside the points, hiding none
    ax.grid(True, color="0.9")
    fig.savefig(d / "speed_safety.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7.5, 4.5), layout="constrained")
    for key, label in LEARNERS.items():
        for run in sorted(d.glob(f"{key}_s*")):
            f = run / "eval" / "evaluations.npz"
            if not f.is_file():
                continue
            with np.load(f) as z:
                if "successes" not in z.files or len(z["timesteps"]) == 0:
                    continue
                ax.plot(z["timesteps"], 100 * z["successes"].mean(axis=1), marker=".", label=f"{label}, {run.name}")
    ax.set_xlabel("training steps (manoeuvres for the manoeuvre level)")
    ax.set_ylabel("validation success [%]")
    ax.set_title("Validation success during training (the runs' own validation episodes)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    ax.grid(True, color="0.9")
    fig.savefig(d / "learning_curves.png", dpi=110)
    plt.close(fig)


def _learned_by_condition(ood: dict) -> dict[str, list[float]]:
    """condition label -> the learned rate policy's clean success of each seed (the first learner of
    the shifted table)."""
    out: dict[str, list[float]] = {}
    for label, metrics in by_condition(ood).items():
        for key, ms in group(metrics).items():
            values = [m["clean_success_rate"] for m in ms if m.get("clean_success_rate") is not None]
            if key in LEARNERS and values:
                out.setdefault(label, []).extend(values)
    return out


def shifted_figure(d: Path, label: str, others: list[tuple[Path, str]]) -> Path | None:
    """``d/shifted_compare.png``: per shifted condition the learned rate policy's clean success inside
    the filter of ``d`` and of each other results folder (mean of the seeds, their range as the bar's
    whisker), and, where ``d/shifted`` has the ``hold`` reference, the share of cranes held at rest
    that lift a support (what the condition alone does). None where ``d`` has no filtered table."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    mine = _load(d / "shifted_filter" / "ood.json")
    if mine is None:
        return None
    series = [(label, _learned_by_condition(mine))]
    for other, other_label in others:
        ood = _load(other / "shifted_filter" / "ood.json")
        if ood is None:
            raise SystemExit(f"slew_safe_tables.py: --compare {other}: no shifted_filter/ood.json in it")
        series.append((other_label, _learned_by_condition(ood)))
    conditions = list(series[0][1])
    hold = {}
    plain = _load(d / "shifted" / "ood.json")
    for r in (plain or {}).get("rows", []):
        if r["policy"] == "hold":
            hold[r["label"]] = r["metrics"].get("lift_rate")
    fig, ax = plt.subplots(figsize=(10.5, 4.8), layout="constrained")
    x = np.arange(len(conditions))
    width = 0.8 / len(series)
    for i, (name, by) in enumerate(series):
        values = [100 * np.array(by.get(c, [np.nan])) for c in conditions]
        mean = np.array([v.mean() for v in values])
        err = np.array([[m - v.min() for m, v in zip(mean, values, strict=True)],
                        [v.max() - m for m, v in zip(mean, values, strict=True)]])
        ax.bar(x + (i - (len(series) - 1) / 2) * width, mean, width, yerr=err, capsize=3,
               label=f"learned rate policy + {name}")
    if hold:
        ax.scatter(x, [100 * hold.get(c, np.nan) for c in conditions], marker="v", color="k", zorder=3,
                   label="drives held at rest, no filter: any lift")
    ax.axhline(98, color="0.5", lw=0.8, ls="--")
    ax.set_xticks(x, [textwrap.fill(c, 22) for c in conditions], fontsize=7)
    ax.set_ylabel("clean success [%] (markers: any lift [%])")
    ax.set_ylim(0, 105)
    ax.set_title("SlewSafe-v0, 100 test episodes per condition, 3 training seeds (whiskers: their range)")
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(True, axis="y", color="0.9")
    out = d / "shifted_compare.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="tools/slew_safe_tables.py", description="SlewSafe's benchmark tables.")
    p.add_argument("dir", help="the folder make slew-safe (or make slew-safe-soft) writes")
    p.add_argument("--filter-label", default="deployable filter",
                   help="what the filtered report's rows are inside (default: %(default)s)")
    p.add_argument("--made-by", default="make slew-safe", help="the command named under the tables")
    p.add_argument("--compare", action="append", default=[], metavar="DIR=LABEL",
                   help="another results folder whose learned rate policy's shifted rows go beside this one's in "
                        "DIR/shifted_compare.png, inside its filter LABEL (repeatable)")
    p.add_argument("--free-oracle", metavar="REPORT",
                   help="an evaluation.json of the same test seeds with the free-form oracle in it (another "
                        "results folder's eval/evaluation.json), for a DIR/eval evaluated without it")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    others = []
    for item in args.compare:
        folder, sep, label = item.partition("=")
        if not sep or not label or not Path(folder).is_dir():
            p.error(f"--compare {item!r}: give DIR=LABEL with DIR a results folder")
        others.append((Path(folder), label))
    d = Path(args.dir)
    if not d.is_dir():
        print(f"slew_safe_tables.py: {d}: no such folder (the folder make slew-safe writes)", file=sys.stderr)
        return 2
    plain, filt = _load(d / "eval" / "evaluation.json"), _load(d / "eval_filter" / "evaluation.json")
    if plain is None:
        print(f"slew_safe_tables.py: {d / 'eval' / 'evaluation.json'}: no evaluation report", file=sys.stderr)
        return 2
    free_source = plain.get("command")
    if args.free_oracle:
        other = _load(Path(args.free_oracle))
        if other is None or not other.get("oracle_free_episodes"):
            print(f"slew_safe_tables.py: --free-oracle {args.free_oracle}: no evaluation report with the free-form "
                  "oracle's episodes (evaluate.py --policy oracle-free)", file=sys.stderr)
            return 2
        mine = {e["seed"] for eps in plain.get("episodes_by_policy", {}).values() for e in eps}
        theirs = {e["seed"] for e in other["oracle_free_episodes"]}
        if not mine <= theirs:
            print(f"slew_safe_tables.py: --free-oracle {args.free_oracle}: its free-form oracle has no episode of "
                  f"seed(s) {sorted(mine - theirs)[:5]} of {d / 'eval'}", file=sys.stderr)
            return 2
        plain = {**plain, "oracle_free_episodes": other["oracle_free_episodes"],
                 "metrics": with_free_ratios(plain, other["oracle_free_episodes"])}
        if "oracle-free" in other.get("metrics", {}) and mine == theirs:  # its row: the same episodes
            plain["metrics"]["oracle-free"] = other["metrics"]["oracle-free"]
        free_source = other.get("command")
    head = "| policy | " + " | ".join(h for h, _, _ in COLUMNS) + " |"
    rule = "|---|" + "---:|" * len(COLUMNS)
    md = ["## Test episodes (seeds 1000-1099)", "", head, rule, *main_table(plain["metrics"])]
    if filt is not None:
        filt = {**filt, "metrics": with_free_ratios(filt, plain.get("oracle_free_episodes") or [])}
        md += main_table(filt["metrics"], f" + {args.filter_label}")
    md += ["", "## Shifted conditions", "", "| condition | policy | clean success | tip-over | any lift | "
           "time mean [s] | filter interventions |", "|---|---|---:|---:|---:|---:|---:|"]
    for name, suffix in (("shifted", ""), ("shifted_filter", f" + {args.filter_label}")):
        ood = _load(d / name / "ood.json")
        if ood is not None:
            md += shifted_table(ood, suffix)
    md += ["", "## During training", "", "| run | steps | training time [s] | episodes | tip-overs | "
           "lifted periods |", "|---|---:|---:|---:|---:|---:|", *training_table(d)]
    free = plain.get("oracle_free_episodes") or []
    meta = {"written": time.strftime("%Y-%m-%d %H:%M:%S %z"), "host": plain.get("host"),
            "evaluated": plain.get("written"), "commands": [plain.get("command"), (filt or {}).get("command")],
            "family_over_free_mean": plain["metrics"].get("oracle-free", {}).get("family_over_free_mean"),
            "oracle_free_episodes": len(free), "oracle_free_from": free_source}
    h = meta["host"] or {}
    md += ["", f"Evaluated on {h.get('cpu', '?')}, {h.get('cores', '?')} cores ({meta['evaluated']}); written by "
           f"`{args.made_by}` (`tools/slew_safe_tables.py`)."]
    if args.free_oracle:
        md += ["", f"The time ratios are to the free-form oracle of `{args.free_oracle}` (`{free_source}`)."]
    (d / "tables.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    (d / "tables.json").write_text(json.dumps({**meta, "plain": plain["metrics"],
                                               "filter": (filt or {}).get("metrics")}, indent=1) + "\n",
                                   encoding="utf-8")
    figures(d, plain["metrics"], (filt or {}).get("metrics"), args.filter_label)
    shifted_figure(d, args.filter_label, others)
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
