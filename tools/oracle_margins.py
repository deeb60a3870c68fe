"""What a reserve of support force costs on SlewSafe: the clean oracle with a margin, over many episodes.

    .venv/bin/python tools/oracle_margins.py --episodes 128 --seed 20000 --margins 0 0.03 0.06 \\
        --out results/oracle_margins

Draws ``--episodes`` episodes of ``TruckCrane/SlewSafe-v0`` (one batched reset with ``--seed``, the
same episodes every run) and, for each margin m, searches every episode with the clean oracle whose
smallest support force must stay at or above m times a quarter of the crane's weight
(:func:`agents.oracle.plan_episodes` with ``margin=m``; m = 0 is ``--policy oracle`` of evaluate.py).
A policy that chooses its manoeuvre from what it observes errs; a margin is what keeps its errors
clean, so this measures the task itself:

* how many episodes still have a manoeuvre with that margin (``feasible``), and which have a clean
  manoeuvre but none with the largest margin (``thin``: there a policy must be as precise as the
  oracle);
* what the margin costs in time: the mean over the episodes feasible at both of the time with the
  margin over the time without (``time_ratio``).

The oracle's search is stochastic (CMA-ES): "infeasible" means that its search (``--effort``) found no
such manoeuvre, and a larger effort can find a few more. Writes ``OUT/margins.json`` (per episode and
margin: feasible, time, smallest support share of the best manoeuvre), ``OUT/margins.md`` (the table
of docs/training.md) and ``OUT/margins.png``; a non-empty OUT that is not a previous report of this
command is refused. Bad input is a one-line error and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from crane_env._io import (  # noqa: E402
    ArgumentParser,
    UserError,
    atomic_save,
    atomic_write_text,
    check_report_folder,
    command_line,
    run_main,
)

PROG = "tools/oracle_margins.py"
FILES = ("margins.json", "margins.md", "margins.png")
MARKER = "<!-- tools/oracle_margins.py -->"
#: search effort per episode: initial design, CMA-ES population and generations
#: (None: OracleSettings' defaults, evaluate.py's oracle)
EFFORTS = {"default": None, "high": (64, 16, 20)}
MAX_EPISODES = 4096


def _parser() -> ArgumentParser:
    ap = ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=128, help=f"episodes drawn (1-{MAX_EPISODES}; default 128)")
    ap.add_argument("--seed", type=int, default=20000,
                    help="seed of the batched reset (default 20000; the test episodes are seeds 1000-1099)")
    ap.add_argument("--margins", type=float, nargs="+", default=[0.0, 0.03, 0.06],
                    help="margins, shares of W/4 in [0, 1) (default 0 0.03 0.06; 0 is always included)")
    ap.add_argument("--effort", choices=sorted(EFFORTS), default="default",
                    help="oracle search per episode: default (evaluate.py's, 24 + 12 x 10 manoeuvres) or high "
                         "(64 + 16 x 20)")
    ap.add_argument("--out", type=Path, required=True, metavar="DIR", help="report folder")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    return ap


def measure(episodes: int, seed: int, margins: list[float], effort: str = "default", progress=None) -> dict:
    """The measurement (module doc) as a JSON-ready dict; ``progress(done, total)`` in episodes searched."""
    from agents.oracle import OracleSettings, check_margin, plan_episodes
    from crane_env.envs import TruckCraneVectorEnv

    margins = sorted({0.0, *(check_margin(m, "clean") for m in margins)})
    effort_of = EFFORTS[effort]
    settings = OracleSettings() if effort_of is None else OracleSettings(*effort_of)
    vec = TruckCraneVectorEnv(num_envs=episodes, task="slew_safe", autoreset_mode="Disabled")
    vec.reset(seed=seed)
    drawn = vec.episode_parameters
    eps = [{k: v[i] for k, v in drawn.items()} for i in range(episodes)]
    per = {}
    done = 0
    t0 = time.perf_counter()
    for m in margins:
        def tick(d, total, base=done):
            if progress is not None:
                progress(base + d, episodes * len(margins))
        res = plan_episodes(vec.setup, eps, "clean", settings, seed=seed, progress=tick, margin=m)
        per[m] = res
        done += episodes
    base = np.array([r.time for r in per[0.0]])
    rows = []
    for m in margins:
        t = np.array([r.time for r in per[m]])
        both = np.isfinite(t) & np.isfinite(base)
        rows.append({"margin": m, "feasible": int(np.isfinite(t).sum()),
                     "time_mean": float(np.nanmean(t)) if np.isfinite(t).any() else None,
                     "time_ratio": float(np.mean(t[both] / base[both])) if both.any() else None,
                     "compared": int(both.sum())})
    top = np.array([r.time for r in per[margins[-1]]])
    thin = [i for i in range(episodes) if np.isfinite(base[i]) and not np.isfinite(top[i])]
    return {"episodes": episodes, "seed": seed, "effort": effort, "evaluations": settings.evaluations,
            "margins": margins, "rows": rows, "thin": thin,
            "infeasible": [i for i in range(episodes) if not np.isfinite(base[i])],
            "per_episode": {str(m): [r.record() for r in per[m]] for m in margins},
            "seconds": time.perf_counter() - t0}


def table(doc: dict) -> str:
    n = doc["episodes"]
    lines = ["| margin [share of W/4] | episodes with such a manoeuvre | mean time [s] | time / no-margin oracle |",
             "|---:|---:|---:|---:|"]
    for r in doc["rows"]:
        t = "-" if r["time_mean"] is None else f"{r['time_mean']:.1f}"
        q = "-" if r["time_ratio"] is None else f"{r['time_ratio']:.3f} (over {r['compared']})"
        lines.append(f"| {r['margin']:.3f} | {r['feasible']} of {n} ({100 * r['feasible'] / n:.1f} %) | {t} | {q} |")
    return "\n".join(lines)


def write(out: Path, doc: dict, command: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    n = doc["episodes"]
    atomic_write_text(out / "margins.json", json.dumps({**doc, "command": command}, indent=1))
    top = doc["margins"][-1]
    none = ", ".join(map(str, doc["infeasible"])) or "none"
    text = [MARKER, f"# The clean oracle with a margin: {n} SlewSafe episodes (batched reset, seed {doc['seed']})", "",
            f"`{command}` ({doc['evaluations']} manoeuvres searched per episode and margin, "
            f"{doc['seconds']:.0f} s)", "", table(doc), "",
            f"No clean manoeuvre found: {len(doc['infeasible'])} episodes ({none}). "
            f"Clean, but none with the margin {top:g} (thin): {len(doc['thin'])} episodes "
            f"({100 * len(doc['thin']) / n:.1f} %).", ""]
    atomic_write_text(out / "margins.md", "\n".join(text))
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    ms = [r["margin"] for r in doc["rows"]]
    ax[0].plot(ms, [100 * r["feasible"] / n for r in doc["rows"]], "o-")
    ax[0].set_xlabel("margin [share of W/4]")
    ax[0].set_ylabel("episodes with such a manoeuvre [%]")
    ax[1].plot(ms, [np.nan if r["time_ratio"] is None else r["time_ratio"] for r in doc["rows"]], "o-")
    ax[1].set_xlabel("margin [share of W/4]")
    ax[1].set_ylabel("time / no-margin oracle")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(f"SlewSafe: the clean oracle with a margin ({n} episodes)")
    fig.tight_layout()
    atomic_save(lambda p: fig.savefig(p, format="png", dpi=110), out / "margins.png")
    plt.close(fig)


def _run(args, argv) -> None:
    from tqdm import tqdm

    from agents.oracle import check_margin

    if not 1 <= args.episodes <= MAX_EPISODES:
        raise UserError(f"--episodes {args.episodes}: allowed 1-{MAX_EPISODES}")
    if not 0 <= args.seed < 2**32:
        raise UserError(f"--seed {args.seed}: allowed 0 to 2**32 - 1")
    for m in args.margins:
        try:
            check_margin(m, "clean")
        except ValueError as e:
            raise UserError(f"--margins: {e}") from None
    twice = sorted({m for m in args.margins if args.margins.count(m) > 1})
    if twice:
        raise UserError(f"--margins: {', '.join(f'{m:g}' for m in twice)} given twice; give each margin once")
    check_report_folder(args.out, FILES, "margins.md", MARKER, what="oracle-margins report")
    with tqdm(total=1, desc="oracle searches", unit="episode", file=sys.stderr, disable=args.quiet) as bar:
        def tick(done, total):
            bar.total = total
            bar.update(done - bar.n)
        doc = measure(args.episodes, args.seed, args.margins, args.effort, progress=tick)
    command = command_line(PROG, argv)
    write(args.out, doc, command)
    if not args.quiet:
        print(table(doc), file=sys.stderr)
        print(f"wrote {args.out / 'margins.md'}", file=sys.stderr)


def main(argv=None) -> int:
    args = _parser().parse_args(None if argv is None else list(argv))
    return run_main(PROG, lambda: _run(args, argv))


if __name__ == "__main__":
    sys.exit(main())
