"""Throughput of two checkouts of crane_env measured at the same time, one pinned to each core.

    python benchmarks/ab_pinned.py --a ../old-checkout --b . --sessions 8 --json

On a shared 2-core machine the load moves within seconds, so runs one after the other (even
interleaved) differ by 1.5x between rounds. Here both checkouts run simultaneously, ``--a`` on one
core and ``--b`` on the other (``taskset``), so they see the same moment of the machine; the cores
are swapped every session, since the two cores of a virtual machine differ too, and the ratio of a
pair of sessions (geometric mean of B/A with A on core 0 and with A on core 1) cancels that. Which
checkout is launched first alternates every pair of sessions (A first, then B first), and in
``single`` and ``vec`` both processes wait after their warm-up until the other is ready too, so
their timed rounds start at the same moment. (Two runs with ``--a`` and ``--b`` swapped once both
found the ``--b`` checkout 14 % slower, in quantities whose code was the same in both checkouts as
well; A was then always launched first, and its timed rounds began before B's.) Each checkout
runs with its own ``.venv/bin/python`` and one numba thread (``NUMBA_NUM_THREADS=1``: code
efficiency per core):

* ``single``: ``env.step`` calls per second of ``TruckCrane/Slew-v0`` through ``gymnasium.make``
  (random actions in [-1, 1], resets included);
* ``vec``: environment steps per second of the batched environment, 256 cranes, ``gymnasium.make_vec``;
* ``model``: control periods per second of one crane in ``integrators.step_period``, as each
  checkout's own ``benchmarks/bench_model.py --skip-accuracy`` measures it (``steps_per_s_trials``).

Only the public API (``gymnasium.make`` of the registered id) is used for ``single`` and ``vec``, so
any commit since the environments were registered can be compared. The JSON has, per quantity, the
medians of A and B over all rounds, B/A per session and per core-swapped pair, and the geometric
mean of the pairs (``ratio``: above 1, B is faster). ``--out [PATH]`` appends the comparison as a
record (B's rates the figures, A's the anchors, B / A per pair the ratios, both commits, the host
and the date) to ``benchmarks/results/ab_pinned.json`` or PATH. Each checkout imports its own
crane_env (``PYTHONPATH``), whatever the interpreter has installed. Needs Linux ``taskset`` and 2
cores.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
from pathlib import Path

#: the code each checkout runs for ``single`` and ``vec`` (its own crane_env, its own Python)
PROBE = r"""
import json, sys, time
import numpy as np, gymnasium as gym
import crane_env  # noqa: F401  (registers the ids)
rounds = int(sys.argv[1])
env = gym.make("TruckCrane/Slew-v0"); env.reset(seed=0)
acts = np.random.default_rng(0).uniform(-1, 1, (3000, 4)).astype(np.float32)
vec = gym.make_vec("TruckCrane/Slew-v0", num_envs=256, vectorization_mode="vector_entry_point")
vec.reset(seed=0)
vacts = np.random.default_rng(1).uniform(-1, 1, (8, 256, 4)).astype(np.float32)
def single(n):
    t0 = time.perf_counter()
    for a in acts[:n]:
        _, _, te, tr, _ = env.step(a)
        if te or tr:
            env.reset()
    return n / (time.perf_counter() - t0)
def batched(n):
    t0 = time.perf_counter()
    for k in range(n):
        vec.step(vacts[k % 8])
    return n * 256 / (time.perf_counter() - t0)
single(300); batched(5)  # compile / load from the cache, warm up
print("ready", flush=True)
sys.stdin.readline()  # until the other checkout is warm too (ab_pinned's "go")
out = {"single": [], "vec": []}
for _ in range(rounds):
    out["single"].append(single(3000))
    out["vec"].append(batched(40))
print(json.dumps(out))
"""


def _results_module():
    """The benchmarks' results records (``benchmarks/_results.py``, beside this script; imported by
    path so that this module also loads where benchmarks/ is not on the path)."""
    here = str(Path(__file__).resolve().parent)
    if here not in sys.path:
        sys.path.insert(0, here)
    import _results

    return _results


def _launch(checkout: Path, core: int, args: list[str]) -> subprocess.Popen:
    # the checkout's own crane_env first on the path: a script in benchmarks/ would otherwise import
    # whatever crane_env the interpreter has installed (an editable install of another checkout)
    path = os.pathsep.join(p for p in (str(checkout.resolve()), os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "PYTHONPATH": path}
    return subprocess.Popen(["taskset", "-c", str(core), str(checkout / ".venv" / "bin" / "python"), *args],
                            cwd=checkout, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)


def _both(a: Path, b: Path, a_core: int, a_first: bool, args: list[str], barrier: bool) -> tuple[dict, dict]:
    """Run ``args`` in both checkouts at once, A on ``a_core``, B on the other, the one launched
    first A if ``a_first``; their last JSON lines. With ``barrier``, ``args`` is a program that
    prints ``ready`` once warm and then waits for a line on its stdin: both get it when both are
    ready."""
    order = [("A", a, a_core), ("B", b, 1 - a_core)]
    if not a_first:
        order.reverse()
    procs = [(name, who, _launch(who, core, args)) for name, who, core in order]

    def failed(p, who):
        for _, _, q in procs:  # the other one may be waiting at the barrier
            q.kill()
        what = "the env probe" if args[0] == "-c" else args[0]
        sys.exit(f"ab_pinned.py: {what} failed in {who} (exit {p.wait()})")

    if barrier:
        for _, who, p in procs:
            if p.stdout.readline().strip() != "ready":
                failed(p, who)
        for _, _, p in procs:
            p.stdin.write("go\n")
            p.stdin.flush()
    out = {}
    for name, who, p in procs:
        stdout, _ = p.communicate()
        lines = [line for line in stdout.splitlines() if line.startswith("{")]
        if p.returncode != 0 or not lines:
            failed(p, who)
        out[name] = json.loads(lines[-1])
    return out["A"], out["B"]


def compare(a: Path, b: Path, sessions: int, rounds: int, progress=None) -> dict:
    series = {"single": ([], []), "vec": ([], []), "model": ([], [])}  # per session: (A trials, B trials)
    for s in range(sessions):
        a_core, a_first = s % 2, s % 4 < 2  # cores swapped every session, launch order every pair
        ra, rb = _both(a, b, a_core, a_first, ["-c", PROBE, str(rounds)], barrier=True)
        for key in ("single", "vec"):
            series[key][0].append(ra[key])
            series[key][1].append(rb[key])
        ma, mb = _both(a, b, a_core, a_first, ["benchmarks/bench_model.py", "--json", "--skip-accuracy",
                                               "--repeats", str(rounds)], barrier=False)
        series["model"][0].append(ma["steps_per_s_trials"])
        series["model"][1].append(mb["steps_per_s_trials"])
        if progress is not None:
            progress(s + 1)
    git = _results_module().git_info
    result = {"a": str(a), "b": str(b), "sessions": sessions, "rounds": rounds,
              "commits": {"a": git(a)["commit"], "b": git(b)["commit"]},
              "dirty": {"a": git(a)["dirty"], "b": git(b)["dirty"]}}
    for key, (sa, sb) in series.items():
        per_session = [statistics.median(y) / statistics.median(x) for x, y in zip(sa, sb, strict=True)]
        pairs = [math.sqrt(per_session[i] * per_session[i + 1]) for i in range(0, len(per_session) - 1, 2)]
        result[key] = {
            "a_median": statistics.median(v for x in sa for v in x),
            "b_median": statistics.median(v for y in sb for v in y),
            "ratio_per_session": [round(r, 4) for r in per_session],
            "ratio_per_pair": [round(r, 4) for r in pairs],
            "ratio": round(math.exp(statistics.fmean(math.log(r) for r in pairs)), 4) if pairs else None,
            "a_session_medians": [statistics.median(x) for x in sa],
            "b_session_medians": [statistics.median(y) for y in sb],
        }
    return result


#: the quantities of a comparison: (key, what is counted per second)
QUANTITIES = {"single": "`env.step` calls of `TruckCrane/Slew-v0` per second",
              "vec": "environment steps per second of the batched `TruckCrane/Slew-v0`, 256 cranes",
              "model": "control periods per second of one crane in `integrators.step_period`"}


def record_of(run, result: dict) -> dict:
    """The comparison as a results record (``benchmarks/_results.py``): checkout B's rates as the
    figures, checkout A's as the anchors (each a session's median, one number per session), B / A per
    core-swapped pair as the ratios; the commits of both in the details."""
    _results = _results_module()
    figures, anchors, ratios = {}, {}, {}
    for key, what in QUANTITIES.items():
        r = result[key]
        figures[f"b_{key}_per_s"] = _results.summary(r["b_session_medians"], f"checkout B: {what}", "1/s")
        anchors[f"a_{key}_per_s"] = _results.summary(r["a_session_medians"], f"checkout A: {what}", "1/s")
        ratios[f"{key}_b_over_a"] = {**_results.summary(r["ratio_per_pair"], f"B / A, {what}, per core-swapped "
                                                        "pair", "x"), "figure": f"b_{key}_per_s",
                                     "anchor": f"a_{key}_per_s"}
    details = {k: result[k] for k in ("a", "b", "sessions", "rounds", "commits", "dirty")}
    details["ratio"] = {key: result[key]["ratio"] for key in QUANTITIES}
    return run.record(figures, anchors, ratios, details)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--a", type=Path, required=True, help="checkout A (with its own .venv), e.g. the old code")
    ap.add_argument("--b", type=Path, required=True, help="checkout B, e.g. this one")
    ap.add_argument("--sessions", type=int, default=8,
                    help="sessions, cores swapped each, launch order each pair (a multiple of 4; default 8)")
    ap.add_argument("--rounds", type=int, default=10, help="timing rounds per session and quantity")
    ap.add_argument("--json", action="store_true", help="print only the JSON object")
    _results = _results_module()
    _results.add_out_argument(ap, "ab_pinned")
    args = ap.parse_args(argv)
    _results.check_out(ap, args.out)
    run = _results.Run("ab_pinned", sys.argv[1:] if argv is None else argv)
    if args.sessions < 4 or args.sessions % 4:
        ap.error(f"--sessions must be a multiple of 4 (core-swapped pairs, each launch order once), got "
                 f"{args.sessions}")
    if args.rounds < 1:
        ap.error(f"--rounds must be >= 1, got {args.rounds}")
    for flag, path in (("--a", args.a), ("--b", args.b)):
        if not (path / ".venv" / "bin" / "python").is_file() or not (path / "benchmarks" / "bench_model.py").is_file():
            ap.error(f"{flag} {path}: not a crane_env checkout with its own .venv (need .venv/bin/python and "
                     "benchmarks/bench_model.py)")
    if (os.cpu_count() or 1) < 2:
        ap.error("needs 2 cores (one per checkout)")
    done = None if args.json else (lambda s: print(f"session {s}/{args.sessions} done", file=sys.stderr))
    result = compare(args.a.resolve(), args.b.resolve(), args.sessions, args.rounds, done)
    if args.out is not None:
        _results.append(args.out, record_of(run, result))
    if not args.json:
        for key in ("single", "vec", "model"):
            r = result[key]
            print(f"{key}: A {r['a_median']:,.0f}/s, B {r['b_median']:,.0f}/s, B/A {r['ratio']} "
                  f"(core-swapped pairs {r['ratio_per_pair']})")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
