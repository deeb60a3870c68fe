"""Training seeds side by side: one row per run of an evaluation report, then their mean and spread.

    .venv/bin/python tools/seed_table.py results/slew_safe/eval --runs sac_s0 sac_s1 sac_s2

reads ``evaluation.json`` of an ``evaluate.py --out`` folder and prints the Markdown table of
docs/training.md: for each run (a policy name of the report), clean success, success, tip-over, any
lift, mean completion time, its ratio to the oracle (when the report has one) and to the bring-in
baseline (when it has one: the same episodes' mean times), and the runs' mean with the min-max spread
over the seeds. Bad input is a one-line error and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

#: (column, metric key, kind)
COLUMNS = (("clean success", "clean_success_rate", "pct"), ("success", "success_rate", "pct"),
           ("tip-over", "tip_over_rate", "pct"), ("any lift", "lift_rate", "pct"),
           ("time mean [s]", "completion_time_mean", "s"), ("/ oracle", "oracle_ratio_mean", "x"))


def _fmt(v, kind: str) -> str:
    if v is None:
        return "-"
    return f"{100 * v:.0f} %" if kind == "pct" else f"{v:.1f}" if kind == "s" else f"{v:.2f}"


def table(doc: dict, runs: list[str]) -> str:
    metrics = doc["metrics"]
    missing = [r for r in runs if r not in metrics]
    if missing:
        raise ValueError(f"no policy {', '.join(missing)} in the report; it has: {', '.join(metrics)}")
    bring_in = (metrics.get("bring-in") or {}).get("completion_time_mean")
    cols = [*COLUMNS, ("/ bring-in", None, "x")] if bring_in else list(COLUMNS)
    head = "| run | " + " | ".join(c for c, _, _ in cols) + " |"
    rule = "|---|" + "---:|" * len(cols)

    def values(m):
        out = [m.get(k) for _, k, _ in COLUMNS]
        if bring_in:
            t = m.get("completion_time_mean")
            out.append(None if t is None else t / bring_in)
        return out

    rows = [values(metrics[r]) for r in runs]
    lines = [head, rule]
    for r, v in zip(runs, rows, strict=True):
        lines.append(f"| {r} | " + " | ".join(_fmt(x, k) for x, (_, _, k) in zip(v, cols, strict=True)) + " |")
    spread = []
    for j, (_, _, kind) in enumerate(cols):
        xs = [row[j] for row in rows if row[j] is not None]
        if not xs:
            spread.append("-")
            continue
        mean = sum(xs) / len(xs)
        spread.append(f"{_fmt(mean, kind)} ({_fmt(min(xs), kind)}-{_fmt(max(xs), kind)})")
    lines.append(f"| mean of {len(runs)} (min-max) | " + " | ".join(spread) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    from crane_env._io import ArgumentParser, UserError, run_main

    p = ArgumentParser(prog="seed_table.py", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("report", help="an evaluate.py --out folder (with evaluation.json)")
    p.add_argument("--runs", nargs="+", required=True, help="the runs' policy names in the report")
    args = p.parse_args(argv)
    twice = sorted({r for r in args.runs if args.runs.count(r) > 1})
    if twice:
        p.error(f"--runs: {', '.join(twice)} given twice; give each run once")
    path = Path(args.report) / "evaluation.json"

    def body() -> None:
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            if not (isinstance(doc, dict) and isinstance(doc.get("metrics"), dict)
                    and all(isinstance(m, dict) for m in doc["metrics"].values())):
                raise ValueError("not an evaluate.py report (no metrics keyed by policy)")
            text = table(doc, args.runs)
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
            raise UserError(f"{path}: {str(e) or type(e).__name__}") from None
        print(text)

    return run_main("seed_table.py", body)


if __name__ == "__main__":
    sys.exit(main())
