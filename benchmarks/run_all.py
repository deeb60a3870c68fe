"""Run the benchmarks of the speed table, several runs each, and record them (``make bench``).

    python benchmarks/run_all.py [--runs 3] [--only bench_env,bench_model] [--results DIR]

Each run of each benchmark is a process of its own started with ``--out``, so that it appends its
record to ``DIR/<benchmark>.json`` (default ``benchmarks/results``); the runs are interleaved
(every benchmark once, then again), so that a change of the machine's load spreads over all of
them, and all of them carry one session id (``BENCH_SESSION``), which ``speed_table.py`` takes
as the set of runs to quote. :data:`PLAN` holds each benchmark's arguments: its own default
repeats, except where noted. Then ``benchmarks/speed_table.py`` renders the table (``make
bench`` runs both). A line on stderr after every run says how long it took and the load.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import subprocess
import sys
import time
from pathlib import Path

import _results

HERE = Path(__file__).resolve().parent
_SLEW_SAFE = ["--env", "TruckCrane/SlewSafe-v0"]
_TESTED = [*_SLEW_SAFE, "--config", str(HERE.parent / "agents" / "hyperparams" / "tested" / "ppo.yml")]
#: benchmark -> (arguments of its first run, arguments of the others)
PLAN = {
    # the accuracy against solve_ivp is deterministic: measured in the first run only
    "bench_model": ([], ["--skip-accuracy"]),
    "bench_env": ([], []),
    "bench_train": ([], []),
    # the human window's pace too where there is a display or an Xvfb to start
    "bench_render": (["--xvfb", "--repeats", "3"], ["--xvfb", "--repeats", "3"]),
    "bench_chart": (["--repeats", "3"], ["--repeats", "3"]),
    # SlewSafe's default step-level config, and its closed-loop rate recipe inside the safety filter
    "bench_train_slewsafe": (_SLEW_SAFE, _SLEW_SAFE),
    "bench_train_ppo_tested": (_TESTED, _TESTED),
}
#: benchmark -> its script, where they differ (one script, several configs)
SCRIPTS = {"bench_train_slewsafe": "bench_train", "bench_train_ppo_tested": "bench_train"}


def plan(runs: int, only: list[str], results: Path) -> list[tuple[int, str, list[str]]]:
    """(run index, benchmark, command line) in the order they run."""
    out = []
    for k in range(runs):
        for name in only:
            first, rest = PLAN[name]
            args = first if k == 0 else rest
            script = SCRIPTS.get(name, name)
            out.append((k, name, [sys.executable, str(HERE / f"{script}.py"), "--json", *args,
                                  "--out", str(results / f"{name}.json")]))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=3, help="runs of each benchmark (default %(default)s)")
    ap.add_argument("--only", default=",".join(PLAN), help="comma-separated benchmarks (default: all of "
                    f"{', '.join(PLAN)})")
    ap.add_argument("--results", type=Path, default=_results.RESULTS_DIR, help="the results folder")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error(f"--runs must be >= 1, got {args.runs}")
    only = [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = [n for n in only if n not in PLAN]
    if unknown or not only:
        ap.error(f"--only {args.only!r}: allowed {', '.join(PLAN)}")
    for name in only:
        try:
            _results.read(args.results / f"{name}.json")
        except _results.ResultsError as e:
            ap.error(str(e))
    session = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    env = {**os.environ, "BENCH_SESSION": session}
    steps = plan(args.runs, only, args.results)
    load, cores = _results.load_average(), os.cpu_count() or 1
    if load and load[0] > 0.75 * cores:
        print(f"run_all.py: load average {load[0]:.2f} on {cores} cores: the machine is busy, the figures will be "
              "low and noisy (the ratios to the anchors less so)", file=sys.stderr, flush=True)
    t_all = time.perf_counter()
    for i, (k, name, cmd) in enumerate(steps, 1):
        t0 = time.perf_counter()
        done = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL)
        load = _results.load_average()
        print(f"[{i}/{len(steps)}] {name} run {k + 1}/{args.runs}: {time.perf_counter() - t0:.0f} s"
              + (f", load average {load[0]:.2f}" if load else ""), file=sys.stderr, flush=True)
        if done.returncode != 0:
            print(f"run_all.py: {' '.join(cmd[1:])} failed (exit {done.returncode})", file=sys.stderr)
            return 2
    print(f"session {session}: {len(steps)} runs in {time.perf_counter() - t_all:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
