"""Evaluate trained crane_env policies and the baselines on the same seeded episodes; write a report.

    python evaluate.py --env TruckCrane/Slew-v0 --policy runs/ppo --policy paper --policy max-rate \\
        --episodes 100 --seed 0 --out results/eval            # DIR/report.md, figures, evaluation.json
    python evaluate.py --policy paper --policy shaped --episodes 20 --json   # metrics as JSON only

Policies (--policy, repeatable, at least one):

  paper      the paper's fixed profile (agents.baselines.PaperProfile: smooth start, 0.0675 rad/s)
  max-rate   the same profile shape at the actuator limits (LimitProfile)
  shaped     the limit profile through a ZVD shaper tuned to the dominant mode (ShapedLimitProfile)
  bring-in   slew at the limits while luffing up through the weak sector (BringInProfile, slew only)
  feedback   the closed-loop braking-curve law (BrakingFeedback; the default PPO config's demonstrator)
  lmi        the load-moment-indicator law (LoadMomentIndicator; slew tasks): the braking-curve slew,
             slowed and with the load brought in as the rated utilisation ahead rises
  lmi-keep   lmi set to run inside a safety filter (KeepBoomIndicator): the boom is not lowered
             while far from the goal, so the load the filter brought in stays in
  lmi-pass   lmi-keep that slows only towards 1.2 of the rating ahead (PassingIndicator), so
             the heaviest legal loads do not creep towards the weakest sector
  DIR        the output folder of a train.py run: the algorithm is read from DIR/config.yml and the
             model from DIR/best_model/best_model.zip (--which best), DIR/model.zip (--which final)
             or DIR/pretrained/model.zip (--which pretrained: the policy right after behaviour
             cloning, when the run's config has pretrain); the default, --which auto, takes the best
             model when the run has one, else the final one. DIR@WHICH picks the model of one
             policy (e.g. --policy runs/ppo@pretrained --policy runs/ppo@final). Observations
             are normalised with the VecNormalize statistics saved beside the model
             (best_model/, pretrained/ or the run folder's vecnormalize.pkl), frozen.
             A baseline name wins over a folder of that name: write ./paper for the folder.
  P+filter   any of these but the oracles inside the model-predictive safety filter
             (crane_env/envs/safety_filter.py; its arguments: --filter), beside the same policy
             without it (e.g. --policy feedback --policy feedback+filter)
  ZOO_DIR    a run folder of python -m rl_zoo3.train (e.g. logs/ppo/TruckCrane-Slew-v0_1, with
             ENV.zip, best_model.zip and ENV/{args.yml, config.yml, vecnormalize.pkl}): the
             algorithm and env id come from ENV/args.yml; --which auto and final take ENV.zip,
             best takes best_model.zip. The Zoo keeps one vecnormalize.pkl, written last with the
             final model, so it also normalises the best model (as rl_zoo3.enjoy --load-best does).

--env-kwargs KEY:VALUE ... sets the environment's arguments in RL Zoo's syntax (the value a Python
literal; dict(...) allowed), e.g. "ground_stiffness_range:(3e6, 4e6)" "bearing_rigidity_range:(2.5e6,
2.5e7)" observation_noise:0.05; the keys are TruckCraneEnv's arguments (an unknown key or a bad
value is a one-line error, exit status 2). They are recorded in report.md and evaluation.json.

The baseline names are the keys of agents.baselines.BASELINES, the same in python -m agents.evaluate.
Episode i (i = 0 .. N-1) starts from env.reset(seed=S + i) for every policy, so all policies face
the same cranes, loads and goals. Actions are deterministic.

--out DIR must be new, empty, or a previous evaluation report (it holds evaluation.json), which is
then rewritten; anything else is refused with a one-line error and exit status 2, as are unknown
environment ids or policy names and unreadable run folders. Nothing is written before all
policies have been evaluated. The progress bar goes to stderr; with --json, stdout holds only the
JSON object of the metrics keyed by policy name. The library behind this script: agents.policies
(policy resolution), agents.evaluate (the episodes and metrics), agents.report (figures, Markdown).
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import time
from pathlib import Path
from typing import Any

try:  # Ctrl-C while the libraries load (numba, torch): one line, nothing has been written
    from agents.evaluate import DEFAULT_SETTLE, METRIC_DEFINITIONS
    from agents.io import ArgumentParser, UserError, run_main
    from agents.policies import WHICH
except KeyboardInterrupt:
    print("evaluate.py: interrupted while starting; nothing was written", file=sys.stderr)
    sys.exit(130)

#: the largest --settle [s]: an hour of zero commands after each success
MAX_SETTLE = 3600.0


def parse_args(argv=None):
    p = ArgumentParser(prog="evaluate.py", description=__doc__, epilog=METRIC_DEFINITIONS,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="TruckCrane/Slew-v0", help="Gymnasium id (default %(default)s)")
    p.add_argument("--policy", action="append", required=True, metavar="P",
                   help="a baseline name or a train.py run folder (repeat for more policies)")
    p.add_argument("--episodes", type=int, default=100, help="episodes per policy (default %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="episode i uses seed S + i (default %(default)s)")
    p.add_argument("--out", metavar="DIR", help="report folder: report.md, PNG figures, evaluation.json")
    p.add_argument("--json", action="store_true", help="print only the metrics, as JSON keyed by policy")
    p.add_argument("--which", choices=WHICH, default="auto",
                   help="model of a run: best_model/best_model.zip, model.zip, or best if present "
                        "(default %(default)s)")
    p.add_argument("--settle", type=float, default=DEFAULT_SETTLE,
                   help="zero-command window after the stop for the residual oscillation [s] "
                        "(default %(default)s)")
    p.add_argument("--figure-episode", type=int, metavar="I",
                   help="episode of figures 1-2 (default: the first in which max-rate lifts a support)")
    p.add_argument("--video", action="store_true",
                   help="also write a video of the figure episode for every policy into DIR/videos, linked from "
                        "report.md (MP4 with imageio-ffmpeg: pip install crane_env[video]; else an animated GIF)")
    p.add_argument("--env-kwargs", nargs="+", metavar="KEY:VALUE",
                   help="environment arguments in RL Zoo's syntax, e.g. \"ground_stiffness_range:(3e6, 4e6)\" "
                        "observation_noise:0.02 (every policy runs on this environment; default: none)")
    p.add_argument("--filter", default="deployable", metavar="SPEC",
                   help="the safety filter of the P+filter policies: the environment's safety_filter argument as "
                        "a Python literal, e.g. \"dict(variant='deployable', margin=0.02)\" (default %(default)s)")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (default %(default)s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error("--episodes must be >= 1")
    if args.figure_episode is not None and not 0 <= args.figure_episode < args.episodes:
        p.error(f"--figure-episode must be in 0..{args.episodes - 1}")
    if args.threads < 1:
        p.error("--threads must be >= 1")
    if args.video and not args.out:
        p.error("--video needs --out DIR (the videos go to DIR/videos)")
    return args


def filtered_env_kwargs(args, env_kwargs: dict[str, Any], specs) -> dict[str, Any] | None:
    """The environment arguments of the policies given as P+filter (None: there are none): the
    --env-kwargs with the --filter spec as ``safety_filter``."""
    from agents.runs import check_env_kwargs, parse_expression

    if not any(s.details.get("safety_filter") for s in specs):
        return None
    if "safety_filter" in env_kwargs:
        raise UserError("--env-kwargs safety_filter already puts every policy inside the filter; drop it, or the "
                        "+filter of the policies")
    spec = args.filter if args.filter in ("deployable", "privileged") else parse_expression(args.filter, "--filter")
    return check_env_kwargs(args.env, {**env_kwargs, "safety_filter": spec}, "--filter")


def evaluate(args, argv: list[str]) -> dict[str, dict[str, Any]]:
    import gymnasium as gym
    import numpy as np
    from tqdm import tqdm

    import crane_env  # noqa: F401  (registers the ids)
    from agents.evaluate import (
        attach_oracle,
        attach_oracle_free,
        free_oracle_results,
        free_oracle_summary,
        prepare_oracles,
        run_episodes,
        summarize,
    )
    from agents.io import host, versions
    from agents.policies import resolve_policies
    from agents.report import check_report_dir, figure_episode, write_report
    from agents.runs import check_env_kwargs, check_episode_draws, evaluation_log, parse_key_values
    from agents.video import video_report
    from crane_env.envs.registry import ENVIRONMENTS

    if args.seed < 0:
        raise UserError(f"--seed must be >= 0, got {args.seed}")
    if not (math.isfinite(args.settle) and 0 < args.settle <= MAX_SETTLE):
        raise UserError(f"--settle must be a number of seconds in (0, {MAX_SETTLE:g}], got {args.settle}")
    if args.env not in ENVIRONMENTS:
        raise UserError(f"unknown environment id {args.env!r}; crane_env provides: {', '.join(ENVIRONMENTS)}")
    if ENVIRONMENTS[args.env].level == "manoeuvre":
        raise UserError(f"{args.env} is manoeuvre-level (one manoeuvre per episode): evaluate its runs on the "
                        f"step-level task, --env {ENVIRONMENTS[args.env].step_id}")
    env_kwargs = check_env_kwargs(args.env, parse_key_values(args.env_kwargs, "--env-kwargs"), "--env-kwargs")
    out = Path(args.out) if args.out else None
    if out is not None:
        check_report_dir(out)
    specs = resolve_policies(args.policy, args.which, args.env)
    for s in specs:  # the runs' learning curves go into the report: a damaged log is refused now
        if s.kind == "run" and out is not None:
            evaluation_log(Path(s.details["run"]), f"--policy {s.details['run']}")
    if any(s.kind == "run" for s in specs):
        import torch

        torch.set_num_threads(args.threads)
    env = gym.make(args.env, **env_kwargs)
    filter_kwargs = filtered_env_kwargs(args, env_kwargs, specs)
    filtered_env = gym.make(args.env, **filter_kwargs) if filter_kwargs is not None else None
    envs = [filtered_env if s.details.get("safety_filter") else env for s in specs]
    policies = [s.make(e) for s, e in zip(specs, envs, strict=True)]  # loads models: errors before any episode
    # every episode drawn once before any policy runs: a condition under which the task cannot draw
    # one of them (e.g. a load too heavy for the crane at some pose) is refused before the work
    with tqdm(total=args.episodes, file=sys.stderr, disable=args.no_progress, desc="drawing episodes",
              unit="ep", leave=False) as bar:
        check_episode_draws(env, range(args.seed, args.seed + args.episodes),
                            "--env-kwargs" if env_kwargs else f"--env {args.env}", progress=bar.update)
    t0 = time.perf_counter()
    results = {}
    if any(s.kind == "oracle" for s in specs):
        n_oracles = sum(s.kind == "oracle" for s in specs)
        with tqdm(total=n_oracles * args.episodes, file=sys.stderr, disable=args.no_progress,
                  desc="oracle planning", unit="ep") as bar:
            last = [0]  # episodes planned by the current oracle (each variant counts from 0)

            def tick(done, total):
                bar.update(done - last[0] if done >= last[0] else done)
                last[0] = done

            oracle = prepare_oracles(env, policies, args.episodes, args.seed, progress=tick)
    else:
        oracle = []
    with tqdm(total=len(specs) * args.episodes, file=sys.stderr, disable=args.no_progress,
              desc="episodes", unit="ep") as bar:
        for spec, policy, on in zip(specs, policies, envs, strict=True):
            bar.set_postfix_str(spec.name)
            results[spec.name] = run_episodes(on, policy, args.episodes, args.seed, args.settle,
                                              record=out is not None, on_episode=bar.update)
    env.close()
    if filtered_env is not None:
        filtered_env.close()
    seconds = time.perf_counter() - t0
    infeasible = attach_oracle(results, oracle) if oracle else None
    free = free_oracle_results(policies)
    if free:
        attach_oracle_free(results, free)
    metrics = {}
    for s in specs:
        m = summarize(results[s.name])
        m.oracle_infeasible = infeasible
        metrics[s.name] = {"source": s.source, **m.to_dict()}
    if oracle:
        metrics["oracle"]["oracle_compute_time_per_episode"] = float(np.mean([r.compute_time for r in oracle]))
    free_records = None
    if free:
        from agents.oracle_free import OracleFreePolicy
        from agents.policies import FREE_ORACLE

        generations = next(p.settings.generations for p in policies if isinstance(p, OracleFreePolicy))
        metrics[FREE_ORACLE].update(free_oracle_summary(free, generations))
        free_records = [{"index": i, "seed": args.seed + i, **r.record()} for i, r in enumerate(free)]
    if out is not None:
        fig_index, why = figure_episode(specs, results, args.figure_episode)
        meta = {"env_id": args.env, "env_kwargs": env_kwargs, "episodes": args.episodes, "seed": args.seed,
                "filter": None if filter_kwargs is None else filter_kwargs["safety_filter"],
                "seeds": [args.seed + i for i in range(args.episodes)], "settle_seconds": args.settle,
                "which": args.which, "policies": {s.name: {"kind": s.kind, "source": s.source, **s.details}
                                                  for s in specs},
                "command": "python evaluate.py " + shlex.join(argv),
                "written": time.strftime("%Y-%m-%d %H:%M:%S %z"), "seconds": seconds, "versions": versions(),
                "host": host()}
        if free_records is not None:
            meta["oracle_free_episodes"] = free_records
        videos = (video_report(out, args.env, specs, results, fig_index, not args.no_progress, env_kwargs=env_kwargs,
                               filtered_env_kwargs=filter_kwargs) if args.video else "")
        write_report(out, meta, specs, metrics, results, fig_index, why, videos)
    return metrics


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)

    def body() -> None:
        from agents.report import metrics_table

        metrics = evaluate(args, argv)
        print(json.dumps(metrics, indent=2) if args.json else metrics_table(metrics))
        if args.out:
            print(f"report: {Path(args.out) / 'report.md'}", file=sys.stderr)

    return run_main("evaluate.py", body, "interrupted; nothing was written")


if __name__ == "__main__":
    sys.exit(main())
