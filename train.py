"""Train a Stable-Baselines3 policy on a crane_env task, on the CPU.

    python train.py --env TruckCrane/Slew-v0 --algo ppo --timesteps 300000 --seed 0 --out runs/ppo
    python train.py --resume runs/ppo          # continue an interrupted run to its step count

Hyperparameters come from ``agents/hyperparams/<algo>.yml`` (RL Baselines3 Zoo format, keyed by
environment id) or ``--config FILE``; command-line values override them. Everything a run needs
to be reproduced or resumed is written into ``--out``:

    config.yml               the exact configuration used (hyperparameters, seed, versions)
    model.zip                the final model
    vecnormalize.pkl         VecNormalize statistics (when normalize is on)
    checkpoints/             periodic checkpoints (written atomically) and latest.json
    best_model/              the best model of the periodic evaluation (+ its VecNormalize)
    tb/                      TensorBoard logs
    eval/                    evaluation history (evaluations.npz)
    pretrained/              the policy right after behaviour cloning (when the config clones)
    pretrain.json            behaviour-cloning statistics (demonstrator and DAgger rounds)

A config may warm-start the policy by behaviour cloning: its ``callback:`` entry names
``agents.callbacks.BehaviourCloning`` (see ``agents/pretrain.py``), an SB3 callback that RL Zoo
builds the same way (``python -m rl_zoo3.train ... -conf agents/hyperparams/ppo.yml`` runs the same
file). The policy first copies a demonstrator with DAgger, then the algorithm trains it on the
environment's reward. The cloning counts as training time. ``--env-kwargs`` sets environment
arguments in the Zoo's ``key:value`` syntax (recorded in config.yml as env_kwargs).

Bad input (unknown environment or algorithm, unreadable or malformed config, an output folder that
holds a different run) ends with a one-line error and exit status 2; nothing is overwritten. A run
that fails or is interrupted before its first checkpoint leaves nothing behind (the same command
starts it again); Ctrl-C later prints one line, exits with status 130 and leaves the run
resumable with --resume. Output that is not a terminal (a file, a pipe, a cluster job) gets a log
line on stderr every --log-interval seconds (default 60): steps, steps/s, episode return and success
(clean success and cost on SlewSafe), time left. The library behind this script: agents.runs (configs, run folders),
agents.callbacks (checkpoints, periodic evaluation), agents.pretrain (behaviour cloning).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

try:  # Ctrl-C while the libraries load (numba, torch): one line, nothing has been written
    from agents.io import ArgumentParser, UserError, atomic_write_text, run_main
    from agents.runs import ALGOS, EVAL_SEED_OFFSET, SCHEDULE_DEFAULTS, RunConfig
except KeyboardInterrupt:
    print("train.py: interrupted while starting; nothing was written", file=sys.stderr)
    sys.exit(130)


#: the defaults of the options that define a new run
DEFAULTS = {"env": "TruckCrane/Slew-v0", "algo": "ppo", "seed": 0}
#: the options that define a new run (refused with --resume, which reads them from the run's config.yml)
RUN_OPTIONS = ("out", "env", "algo", "timesteps", "seed", "n_envs", "config", "env_kwargs", "eval_freq",
               "eval_episodes", "checkpoint_freq")


def _seconds(text: str) -> float:
    value = float(text)  # argparse reports a ValueError as an invalid value
    if not (value >= 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r} must be a number of seconds >= 0")
    return value


def parse_args(argv=None):
    p = ArgumentParser(prog="train.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", help=f"Gymnasium id (default {DEFAULTS['env']})")
    p.add_argument("--algo", help=f"one of {', '.join(ALGOS)} (default {DEFAULTS['algo']})")
    p.add_argument("--timesteps", type=int, help="environment steps (default: n_timesteps of the config)")
    p.add_argument("--seed", type=int, help=f"seed of the run (default {DEFAULTS['seed']})")
    p.add_argument("--out", help="output folder (must be new or empty)")
    p.add_argument("--n-envs", type=int, help="parallel environments (default: n_envs of the config)")
    p.add_argument("--config", help="Zoo-format hyperparameter YAML (default agents/hyperparams/<algo>.yml)")
    p.add_argument("--env-kwargs", nargs="+", metavar="KEY:VALUE",
                   help="environment arguments in RL Zoo's syntax, e.g. \"ground_stiffness_range:(3e6, 4e6)\" "
                        "observation_noise:0.02 (replace the config's env_kwargs, as in rl_zoo3)")
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its latest checkpoint, as its "
                   "config.yml says (the options that define a run are refused beside it)")
    step, man = SCHEDULE_DEFAULTS["step"], SCHEDULE_DEFAULTS["manoeuvre"]
    p.add_argument("--eval-freq", type=int,
                   help=f"steps between evaluations (0: none; default {step[0]}, {man[0]} on a manoeuvre-level id)")
    p.add_argument("--eval-episodes", type=int,
                   help=f"episodes per evaluation, the same ones every time (default {step[1]}, {man[1]} on a "
                        "manoeuvre-level id)")
    p.add_argument("--checkpoint-freq", type=int,
                   help=f"steps between checkpoints (default {step[2]}, {man[2]} on a manoeuvre-level id)")
    p.add_argument("--threads", type=int, default=min(2, os.cpu_count() or 1),
                   help="torch CPU threads (default %(default)s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--log-interval", type=_seconds, metavar="SECONDS",
                   help="seconds between log lines on stderr: steps, steps/s, episode return and success (clean "
                        "success and cost on SlewSafe), time left (default 60 when stderr is not a terminal, "
                        "none on a terminal; 0: none)")
    args = p.parse_args(argv)
    if args.resume is None and args.out is None:
        p.error("--out DIR is required (or --resume DIR)")
    if args.resume is not None:  # the run continues as its config.yml says: nothing else may be asked
        ignored = [f"--{name.replace('_', '-')}" for name in RUN_OPTIONS if getattr(args, name) is not None]
        if ignored:
            p.error(f"--resume DIR continues the run that DIR/config.yml describes; {', '.join(ignored)} "
                    "cannot be given with it (start a new run with --out instead)")
    for name, value in DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, value)
    if args.threads < 1:
        p.error("--threads must be >= 1")
    return args


def train(args) -> Path:
    import torch

    from agents import runs
    from agents.callbacks import run_callbacks

    torch.set_num_threads(args.threads)
    if args.resume:
        out = Path(args.resume)
        cfg = runs.read_run_config(out, f"--resume {out}")
        ck = runs.read_latest(out, f"--resume {out}")
        if ck is not None and ck["steps"] >= cfg.total_timesteps and (out / "model.zip").exists():
            raise UserError(f"--resume {out}: the run has finished ({ck['steps']} of {cfg.total_timesteps} steps)")
    else:
        out = Path(args.out)
        env_kwargs = None if args.env_kwargs is None else runs.parse_key_values(args.env_kwargs, "--env-kwargs")
        cfg = runs.build_config(args.env, args.algo, config=args.config, timesteps=args.timesteps, seed=args.seed,
                                n_envs=args.n_envs, eval_freq=args.eval_freq, eval_episodes=args.eval_episodes,
                                checkpoint_freq=args.checkpoint_freq, threads=args.threads, env_kwargs=env_kwargs)
        runs.check_new_run_dir(out, cfg)
        ck = None
    # --resume of a run that never reached its first checkpoint starts it afresh from its config
    keep = (runs.CONFIG,) if args.resume else ()
    if ck is None:
        runs.clear_unstarted(out, keep)  # leftovers of an attempt that never reached its first checkpoint
    fresh_folder = not out.exists()
    what = f"--resume {out}" if args.resume else cfg.hyperparams_source
    try:
        return _learn(runs, run_callbacks, cfg, out, ck, what, progress=not args.no_progress,
                      log_every=args.log_interval)
    except BaseException:
        if not runs.started(out):  # nothing worth keeping: the same command starts afresh
            runs.clear_unstarted(out, keep)
            if fresh_folder and out.is_dir() and not any(out.iterdir()):
                out.rmdir()
        raise


def _learn(runs, run_callbacks, cfg: RunConfig, out: Path, ck, what: str, progress: bool,
           log_every: float | None = None) -> Path:
    cls = runs.algo_class(cfg.algo)
    norm = out / "checkpoints" / ck["vecnormalize"] if ck and ck.get("vecnormalize") else None
    venv = runs.wrap_normalize(runs.make_vec_env(cfg, cfg.n_envs, cfg.seed), cfg, training=True, stats=norm,
                               what=what)
    eval_env = None
    if cfg.eval_freq > 0:
        # the evaluation episodes run side by side in one compiled batch (one policy call per step
        # for up to 64 cranes: 1,000 episodes take about 3 s)
        n_eval = max(1, min(cfg.eval_episodes, 64))
        eval_env = runs.wrap_normalize(runs.make_vec_env(cfg, n_eval, cfg.seed + EVAL_SEED_OFFSET), cfg,
                                       training=False)
    prior = 0.0
    if ck is None:
        try:
            model = cls(cfg.policy, venv, seed=cfg.seed, device="cpu", tensorboard_log=str(out / "tb"),
                        policy_kwargs=runs.policy_kwargs(cfg), verbose=0, **runs.algo_kwargs(cfg))
        except (TypeError, ValueError, KeyError, AssertionError) as e:
            raise UserError(f"{cfg.hyperparams_source}: invalid hyperparameters for {cfg.algo}: {e}") from None
        runs.write_config(out, cfg)  # the run is known to start
        remaining, reset = cfg.total_timesteps, True
    else:
        model = runs.load_model(cls, out / "checkpoints" / ck["model"], what, env=venv,
                                tensorboard_log=str(out / "tb"))
        if cfg.pretrain:  # every checkpoint of such a run comes after the cloning (also one of an older version)
            from agents.callbacks import CLONED

            setattr(model, CLONED, True)
        remaining, reset = cfg.total_timesteps - model.num_timesteps, False
        prior = float(ck.get("train_seconds", 0.0))
        print(f"resuming {out} at {model.num_timesteps} of {cfg.total_timesteps} steps", file=sys.stderr)
    t0 = time.perf_counter()
    # behaviour cloning (the config's callback entry) runs inside learn, at its start: its time counts
    model.learn(total_timesteps=remaining, callback=run_callbacks(cfg, out, eval_env, prior, progress, log_every),
                progress_bar=progress, reset_num_timesteps=reset, tb_log_name=cfg.algo)
    elapsed = time.perf_counter() - t0
    runs.save_model(model, out)
    runs.save_checkpoint(model, out, model.num_timesteps, prior + elapsed)
    # train_seconds: this process; train_seconds_total: the whole run, interruptions included
    summary = {"out": str(out), "timesteps": int(model.num_timesteps), "train_seconds": elapsed,
               "train_seconds_total": prior + elapsed}
    atomic_write_text(out / "train_summary.json", json.dumps(summary))
    print(json.dumps(summary))
    venv.close()
    if eval_env is not None:
        eval_env.close()
    return out


def main(argv=None) -> int:
    args = parse_args(argv)
    out = Path(args.resume or args.out)

    def interrupted() -> str:
        from agents.runs import started

        if started(out):
            return f"interrupted; continue the run with: python train.py --resume {out}"
        return "interrupted before the first checkpoint; nothing was kept (run the same command again)"

    return run_main("train.py", lambda: train(args), interrupted)


if __name__ == "__main__":
    sys.exit(main())
