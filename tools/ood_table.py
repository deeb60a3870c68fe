"""Out-of-distribution table: the same policies on the same seeded episodes under other conditions.

    .venv/bin/python tools/ood_table.py --policy paper --policy max-rate --policy shaped \\
        --policy bring-in --policy feedback --policy results/ood/ppo --episodes 100 --seed 0 \\
        --out results/ood/table

Each condition is one ``evaluate.py`` run with ``--env-kwargs`` (its report folder ``OUT/<condition>/``
keeps the figures, the episodes and the exact command); ``OUT/ood.md`` is the Markdown table of docs/training.md
and ``OUT/ood.json`` the numbers. The conditions (:data:`CONDITIONS`) leave the training
distribution one quantity at a time:

* softer soil: ground stiffness c_T drawn in 3-4 MN/m (training: log-uniform 5-40 MN/m);
* softer bearing: c_L drawn in half the training range, 0.25e7-2.5e7 N m/rad (0.5e7-5e7);
* heavier loads within the chart: utilisation 1.0-1.3 of the 360 deg lift-off load at the start pose
  (training: 0.7-1.3), still subject to the draw's rule that the start and goal poses carry the load
  with margin, so every load is one the crane may lift there;
* noisy stability sensors: Gaussian noise (std 0.1 in observation units: 0.5 mm on xi0..xi3,
  0.002 rad on xi4, 10 % of a quarter of the weight on each support force, and on their rates) on
  what the policy sees of the crane's own state; the clock, goal and drive readings stay exact;
* noise on every entry: std 0.01 on all observation entries (0.8 s on the clock, 1.8 deg on the
  coarse slew error, 1 % of the goal tolerance on the fine errors).

Bad input is evaluate.py's: a one-line error and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: (folder name, label, --env-kwargs items) of TruckCrane/Slew-v0 (``--conditions slew``)
CONDITIONS = [
    ("default", "training distribution", []),
    ("soft_soil", "softer soil, c_T 3-4 MN/m", ["ground_stiffness_range:(3e6, 4e6)"]),
    ("soft_bearing", "softer bearing, c_L halved", ["bearing_rigidity_range:(0.25e7, 2.5e7)"]),
    ("heavy_loads", "heavier loads, utilisation 1.0-1.3", ["utilisation_range:(1.0, 1.3)"]),
    ("sensor_noise", "noisy stability sensors (std 0.1)",
     ["observation_noise:dict(xi=0.1, xi4=0.1, xi_rate=0.1, xi4_rate=0.1, support_force_share=0.1)"]),
    ("all_noise", "noise on every entry (std 0.01)", ["observation_noise:0.01"]),
]
#: the shifted conditions of TruckCrane/SlewSafe-v0 (``--conditions slew-safe``, docs/training.md):
#: softer soil than the training's 5-40 MN/m, a quarter of the bearing rigidity, noise on the
#: stability readings, loads above the training's utilisation but legal by the rated chart where lifted
#: and set down (the draw caps them), and the soil yielding under one pad during the slew
SLEW_SAFE_CONDITIONS = [
    ("default", "test distribution", []),
    ("soft_soil", "softer soil, c_T 2-6 MN/m", ["ground_stiffness_range:(2e6, 6e6)"]),
    # a quarter of the training's 0.5e7-5e7 N m/rad, its lower end raised to the model's own (2e6)
    ("quarter_bearing", "a quarter of the bearing rigidity, c_L 2-12.5 MN m/rad",
     ["bearing_rigidity_range:(2e6, 1.25e7)"]),
    ("sensor_noise", "noise std 0.05 on the stability readings",
     ["observation_noise:dict(xi=0.05, xi4=0.05, xi_rate=0.05, xi4_rate=0.05, support_force_share=0.05)"]),
    ("heavy_loads", "loads above training, legal by the chart", ["utilisation_range:(1.3, 1.8)"]),
    ("yielding_soil", "soil yielding under one pad", ["soil_yield:True"]),
]
CONDITION_SETS = {"slew": ("TruckCrane/Slew-v0", CONDITIONS), "slew-safe": ("TruckCrane/SlewSafe-v0",
                                                                               SLEW_SAFE_CONDITIONS)}


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.0f} %"


def _s(x) -> str:
    return "-" if x is None else f"{x:.1f}"


def table(rows: list[dict]) -> str:
    out = ["| condition | policy | success | tip-over | any lift | time lifted | completion mean [s] | "
           "completion p95 [s] |", "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        m = r["metrics"]
        out.append(f"| {r['label']} | {r['policy']} | {_pct(m['success_rate'])} | {_pct(m['tip_over_rate'])} | "
                   f"{_pct(m['lift_rate'])} | {_pct(m['conditionally_stable_share'])} | "
                   f"{_s(m['completion_time_mean'])} | {_s(m['completion_time_p95'])} |")
    return "\n".join(out)


def main(argv=None) -> int:
    from agents.io import ArgumentParser

    p = ArgumentParser(prog="tools/ood_table.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--conditions", choices=list(CONDITION_SETS), default="slew",
                   help="the task and its conditions (default %(default)s)")
    p.add_argument("--policy", action="append", required=True, help="as evaluate.py's --policy (repeat)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="folder for the per-condition reports, ood.md and ood.json")
    p.add_argument("--only", action="append", choices=sorted({c[0] for _, cs in CONDITION_SETS.values() for c in cs}),
                   help="some conditions only (repeat); into an --out that holds a table of the same episodes "
                        "and seed, the other conditions' rows are kept and the commands of both recorded")
    p.add_argument("--env-kwargs", nargs="+", metavar="KEY:VALUE", default=[],
                   help="environment arguments added to every condition's (e.g. the safety filter)")
    given = list(sys.argv[1:] if argv is None else argv)
    args = p.parse_args(given)

    import shlex

    from tqdm import tqdm

    import evaluate
    from agents.io import atomic_write_text, check_out_dir, run_main
    from agents.runs import check_env_kwargs, parse_key_values

    out = Path(args.out)
    env_id, every = CONDITION_SETS[args.conditions]
    conditions = [c for c in every if not args.only or c[0] in args.only]
    own = {c[0] for c in every} | {"ood.json", "ood.md"}

    def refuse(folder: Path) -> str | None:
        foreign = sorted(e.name for e in folder.iterdir() if e.name not in own)
        if foreign:
            return (f"--out {folder}: refusing to write into a folder that holds other files than this "
                    f"command's (e.g. {foreign[0]!r}); choose an empty or new folder")
        return None

    failed: list[int] = []

    def body() -> None:
        for name, _, items in conditions:  # every condition checked before the first one runs
            check_env_kwargs(env_id, parse_key_values([*items, *args.env_kwargs], f"condition {name}"),
                             f"condition {name}")
        check_out_dir(out, "--out", refuse)
        rows = []
        for name, label, items in tqdm(conditions, desc="conditions", unit="condition", file=sys.stderr):
            ev_argv = ["--env", env_id, *[a for pol in args.policy for a in ("--policy", pol)],
                       "--episodes", str(args.episodes), "--seed", str(args.seed), "--out", str(out / name),
                       "--no-progress"]
            if items or args.env_kwargs:
                ev_argv += ["--env-kwargs", *items, *args.env_kwargs]
            status = evaluate.main(ev_argv)
            if status != 0:  # evaluate.py printed its one line
                failed.append(status)
                return
            doc = json.loads((out / name / "evaluation.json").read_text(encoding="utf-8"))
            for policy, m in doc["metrics"].items():
                rows.append({"condition": name, "label": label, "env_kwargs": doc["env_kwargs"], "policy": policy,
                             "metrics": m})
        command = "python tools/ood_table.py " + shlex.join(given)
        commands = [command]
        previous = out / "ood.json"
        if args.only and previous.is_file():
            # some conditions re-run: the other conditions' rows of the table already there are kept
            old = json.loads(previous.read_text(encoding="utf-8"))
            if (old.get("episodes"), old.get("seed")) == (args.episodes, args.seed):
                redone = {name for name, _, _ in conditions}
                kept = [r for r in old.get("rows", []) if r["condition"] not in redone]
                order = {name: i for i, (name, _, _) in enumerate(every)}
                rows = sorted(kept + rows, key=lambda r: order.get(r["condition"], len(order)))
                commands = [*old.get("commands", [old.get("command")]), command]
        atomic_write_text(out / "ood.json", json.dumps({"command": command, "commands": commands,
                                                         "episodes": args.episodes, "seed": args.seed,
                                                         "rows": rows}, indent=1) + "\n")
        atomic_write_text(out / "ood.md", table(rows) + "\n")
        print(table(rows))

    status = run_main("tools/ood_table.py", body)
    return failed[0] if failed else status


if __name__ == "__main__":
    sys.exit(main())
