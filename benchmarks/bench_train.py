"""End-to-end training throughput of a PPO config (default: the default one, ``agents/hyperparams/ppo.yml``).

    python benchmarks/bench_train.py --json
    python benchmarks/bench_train.py --env TruckCrane/SlewSafe-v0 --json
    python benchmarks/bench_train.py --env TruckCrane/SlewSafe-v0 --config agents/hyperparams/tested/ppo.yml --json

The second is SlewSafe's default step-level config (``ppo.yml``'s ``TruckCrane/SlewSafe-v0`` entry:
PPO-Lagrangian on 256 cranes, no filter), recorded as the benchmark ``bench_train_slewsafe``
(``bench_train_<id>`` for the default config of another id than ``TruckCrane/Slew-v0``); the third
SlewSafe's closed-loop rate recipe inside the self-testing safety filter (its environment arguments
included; a fresh residual learner's near-zero corrections leave the cranes to its base law,
``lmi-pass``, so the cranes are driven as in training), recorded as ``bench_train_ppo_tested``
(``bench_train_<algo>`` for a ``--config`` file ``<algo>.yml``, ``bench_train_<algo>_<folder>`` for one
in a folder of variants such as ``agents/hyperparams/tested/``).

The model is built exactly as ``train.py`` builds it (``agents.runs.build_config``,
``make_vec_env``, ``wrap_normalize``, ``algo_kwargs``, ``policy_kwargs``: the config's 64 batched
cranes, VecNormalize, gSDE, torch on ``--threads`` CPU threads), without the behaviour cloning,
the checkpoints and the periodic evaluation (which are not the training loop's throughput). One
rollout and update warm up; then ``--repeats`` rounds each time ``--rollouts`` rollouts and updates,
with a timer around the crane batch's ``step`` (below VecNormalize) and callbacks at the rollout's
start and end.

The anchor, timed in the same rounds right after the crane: the same algorithm, hyperparameters,
policy network and normalisation on Gymnasium's ``Pendulum-v1``, as many environments in SB3's
``DummyVecEnv`` (``anchor_env_steps_per_s``): what the host gives torch and Stable-Baselines3 at
this config. ``ratio_to_anchor``: the median of the per-round ratios of the crane's end-to-end
steps per second to the anchor's.

Prints one JSON object (medians over the rounds; ``*_trials``: every round's; ``--out [PATH]``
appends the run's record, these figures with the host and date, to
``benchmarks/results/bench_train.json`` or PATH, ``benchmarks/_results.py``):

* ``env_steps_per_s``: environment steps per second of wall-clock training (rollouts and updates);
* ``rollout_env_steps_per_s``: the same over the rollout phase only (environment plus the policy's
  forward passes);
* ``env_only_steps_per_s``: environment steps per second inside the crane batch's ``step``;
* ``learner_samples_per_s``: samples per second that the PPO update processes
  (``n_epochs x n_steps x n_envs`` per update), ``learner_steps_per_s`` its gradient steps
  (minibatches of ``batch_size``) per second;
* ``env_share``: the share of the wall-clock training time spent inside the environment,
  ``rollout_share`` the share spent collecting rollouts (environment and policy).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import _results

#: the shipped RL Zoo files, one per algorithm (folders beside them hold variants)
HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "agents" / "hyperparams"
#: the id whose default config is the plain ``bench_train``
DEFAULT_ENV = "TruckCrane/Slew-v0"


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--env", default=DEFAULT_ENV)
    p.add_argument("--rollouts", type=int, default=2, help="timed rollouts and updates per round (default %(default)s)")
    p.add_argument("--repeats", type=int, default=3, help="rounds of crane and anchor (default %(default)s)")
    p.add_argument("--threads", type=int, default=2, help="torch CPU threads, as train.py (default %(default)s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--config", metavar="YML", help="an RL Zoo hyperparameter file with an entry for --env "
                   "(default: agents/hyperparams/ppo.yml)")
    p.add_argument("--warm-start", metavar="RUN", help="a train.py run folder of this config: its cloned policy "
                   "(RUN/pretrained: weights and VecNormalize statistics) drives the cranes, as after the cloning "
                   "of a training run, instead of a fresh policy's near-zero commands")
    _results.add_out_argument(p, "bench_train")
    a = p.parse_args(argv)
    if a.warm_start is not None and not (Path(a.warm_start) / "pretrained" / "model.zip").is_file():
        p.error(f"--warm-start {a.warm_start}: no pretrained/model.zip in it (a train.py run whose config clones)")
    if a.rollouts < 1 or a.repeats < 1 or a.threads < 1:
        p.error("--rollouts, --repeats and --threads must be >= 1")
    if a.config is not None and not Path(a.config).is_file():
        p.error(f"--config {a.config}: no such file")
    if a.out == str(_results.default_path("bench_train")):  # --out without a path: this config's file
        a.out = str(_results.default_path(benchmark_name(a.config, a.warm_start, a.env)))
    _results.check_out(p, a.out)
    return a


def benchmark_name(config: str | None, warm_start: str | None = None, env_id: str = DEFAULT_ENV) -> str:
    """``bench_train`` for the default config, ``bench_train_<env>`` for the default config of another
    id (``TruckCrane/SlewSafe-v0``: ``bench_train_slewsafe``), ``bench_train_<algo>`` for a ``--config``
    file ``<algo>.yml`` in ``agents/hyperparams/``, ``bench_train_<algo>_<folder>`` for one in a folder
    of variants (``agents/hyperparams/filtered/ppo.yml``: ``bench_train_ppo_filtered``); ``_warm``
    after it with ``--warm-start``."""
    warm = "_warm" if warm_start is not None else ""
    if config is None:
        if env_id == DEFAULT_ENV:
            return "bench_train" + warm
        slug = env_id.rsplit("/", 1)[-1].rsplit("-v", 1)[0].lower()
        return f"bench_train_{slug}{warm}"
    path = Path(config)
    if path.resolve().parent == HYPERPARAMS_DIR.resolve():
        return f"bench_train_{path.stem}{warm}"
    return f"bench_train_{path.stem}_{path.parent.name}{warm}"


def measure(env_id: str, rollouts: int, threads: int, seed: int, repeats: int = 1, config: str | None = None,
            warm_start: str | None = None) -> dict:
    import gymnasium as gym
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnvWrapper, VecMonitor

    from agents import runs

    class TimedVecEnv(VecEnvWrapper):
        """Seconds spent inside the wrapped VecEnv's step."""

        def __init__(self, venv):
            super().__init__(venv)
            self.seconds = 0.0
            self.steps = 0

        def reset(self):
            return self.venv.reset()

        def step_async(self, actions):
            self._t0 = time.perf_counter()
            self.venv.step_async(actions)

        def step_wait(self):
            out = self.venv.step_wait()
            self.seconds += time.perf_counter() - self._t0
            self.steps += self.num_envs
            return out

    class RolloutTimer(BaseCallback):
        def __init__(self):
            super().__init__()
            self.seconds = 0.0

        def _on_rollout_start(self) -> None:
            self._t0 = time.perf_counter()

        def _on_rollout_end(self) -> None:
            self.seconds += time.perf_counter() - self._t0

        def _on_step(self) -> bool:
            return True

    torch.set_num_threads(threads)
    cfg = runs.build_config(env_id, "ppo", config=config, seed=seed, eval_freq=0, threads=threads)
    n_steps = int(cfg.algo_kwargs.get("n_steps", 2048))
    per_rollout = n_steps * cfg.n_envs
    cls = runs.algo_class(cfg.algo)

    def model_on(base, warm=None):
        timed = TimedVecEnv(base)
        venv = runs.wrap_normalize(timed, cfg, training=True)
        model = cls(cfg.policy, venv, seed=cfg.seed, device="cpu", policy_kwargs=runs.policy_kwargs(cfg),
                    verbose=0, **runs.algo_kwargs(cfg))
        if warm is not None:  # the run's clone drives the cranes, as after a training run's cloning
            from agents.policies import run_files

            model_file, stats, _ = run_files(Path(warm), "pretrained")
            model.policy.load_state_dict(runs.load_model(cls, model_file, "--warm-start").policy.state_dict())
            if stats.is_file() and hasattr(venv, "obs_rms"):
                saved = runs.load_vecnormalize(stats, timed, "--warm-start")
                venv.obs_rms, venv.ret_rms = saved.obs_rms, saved.ret_rms
        model.learn(total_timesteps=per_rollout)  # warm-up: one rollout and one update
        return model, timed, venv

    def timed_round(model, timed) -> dict:
        timed.seconds, timed.steps = 0.0, 0
        timer = RolloutTimer()
        t0 = time.perf_counter()
        model.learn(total_timesteps=rollouts * per_rollout, callback=timer, reset_num_timesteps=False)
        wall = time.perf_counter() - t0
        return {"wall": wall, "rollout": timer.seconds, "env": timed.seconds, "steps": timed.steps}

    crane = model_on(runs.make_vec_env(cfg, cfg.n_envs, cfg.seed), warm_start)
    pendulums = DummyVecEnv([lambda: gym.make("Pendulum-v1") for _ in range(cfg.n_envs)])
    pendulums.seed(cfg.seed)
    anchor = model_on(VecMonitor(pendulums))
    rounds, anchor_rounds = [], []
    for _ in range(repeats):
        rounds.append(timed_round(*crane[:2]))
        anchor_rounds.append(timed_round(*anchor[:2]))
    crane[2].close()
    anchor[2].close()
    n_epochs = int(cfg.algo_kwargs.get("n_epochs", 10))
    batch = int(cfg.algo_kwargs.get("batch_size", 64))
    samples = rollouts * n_epochs * per_rollout
    grad_steps = rollouts * n_epochs * -(-per_rollout // batch)
    trials = {
        "env_steps_per_s": [r["steps"] / r["wall"] for r in rounds],
        "rollout_env_steps_per_s": [r["steps"] / r["rollout"] for r in rounds],
        "env_only_steps_per_s": [r["steps"] / r["env"] for r in rounds],
        "learner_samples_per_s": [samples / (r["wall"] - r["rollout"]) for r in rounds],
        "learner_steps_per_s": [grad_steps / (r["wall"] - r["rollout"]) for r in rounds],
        "env_share": [r["env"] / r["wall"] for r in rounds],
        "rollout_share": [r["rollout"] / r["wall"] for r in rounds],
        "anchor_env_steps_per_s": [r["steps"] / r["wall"] for r in anchor_rounds],
    }
    trials["ratio_to_anchor"] = [c / a for c, a in zip(trials["env_steps_per_s"], trials["anchor_env_steps_per_s"],
                                                        strict=True)]
    digits = {"learner_steps_per_s": 2, "env_share": 3, "rollout_share": 3, "ratio_to_anchor": 3}
    out = {}
    for key, values in trials.items():
        d = digits.get(key)
        out[key] = round(statistics.median(values), d)
        out[key + "_trials"] = [round(v, d) for v in values]
    out.update({
        "timed_env_steps": rounds[0]["steps"],
        "wall_s": round(sum(r["wall"] for r in rounds), 2),
        "anchor": f"Pendulum-v1 x {cfg.n_envs}, DummyVecEnv",
        "rollouts": rollouts,
        "repeats": repeats,
        "n_envs": cfg.n_envs,
        "n_steps": n_steps,
        "threads": threads,
        "config": cfg.hyperparams_source,
        "env_id": env_id,
        "env_kwargs": {k: repr(v) for k, v in cfg.env_kwargs.items()},
        "warm_start": None if warm_start is None else str(warm_start),
    })
    return out


def _what(out: dict) -> str:
    """The config measured, for the labels: the default one, or the file and the environment id."""
    source = Path(str(out["config"])).resolve()
    try:
        name = source.relative_to(HYPERPARAMS_DIR.resolve()).as_posix()
    except ValueError:
        name = source.name
    if name == "ppo.yml":
        env_id = out.get("env_id", DEFAULT_ENV)
        return "default config" if env_id == DEFAULT_ENV else f"default config of `{env_id}`"
    return f"`{name}` on `{out.get('env_id')}`"


def to_record(out: dict) -> tuple[dict, dict, dict]:
    """(figures, anchors, ratios) of a run's output, as ``_results`` records them."""
    S = _results.summary
    t = {k.removesuffix("_trials"): v for k, v in out.items() if k.endswith("_trials")}
    n = out["n_envs"]
    warm = ", a run's clone driving them" if out.get("warm_start") else ""
    figures = {
        "env_steps_per_s": S(t["env_steps_per_s"], f"PPO training, {_what(out)} ({n} cranes{warm}), environment "
                             "steps per second end to end", "1/s"),
        "rollout_env_steps_per_s": S(t["rollout_env_steps_per_s"], "the same over the rollouts only "
                                     "(environment and policy)", "1/s"),
        "env_only_steps_per_s": S(t["env_only_steps_per_s"], "the same inside the crane batch's `step`", "1/s"),
        "learner_samples_per_s": S(t["learner_samples_per_s"], "PPO update, samples per second", "1/s"),
        "learner_steps_per_s": S(t["learner_steps_per_s"], "PPO update, gradient steps per second", "1/s"),
        "env_share": S(t["env_share"], "share of the training time inside the environment", "share"),
        "rollout_share": S(t["rollout_share"], "share of the training time in the rollouts", "share"),
    }
    anchors = {"anchor_env_steps_per_s": S(t["anchor_env_steps_per_s"], f"the same PPO config on `Pendulum-v1` "
                                           f"x {n} (`DummyVecEnv`), environment steps per second", "1/s")}
    ratios = {"ratio_to_anchor": _results.ratio(t["env_steps_per_s"], t["anchor_env_steps_per_s"], "env_steps_per_s",
                                                "anchor_env_steps_per_s", "crane training over Pendulum training")}
    return figures, anchors, ratios


def main(argv=None) -> int:
    args = parse_args(argv)
    run = _results.Run(benchmark_name(args.config, args.warm_start, args.env), sys.argv[1:] if argv is None else argv,
                       script="bench_train")
    out = measure(args.env, args.rollouts, args.threads, args.seed, args.repeats, args.config, args.warm_start)
    if args.out is not None:
        _results.append(args.out, run.record(*to_record(out), details=out))
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{args.env}, PPO {_what(out)} ({out['n_envs']} cranes, n_steps {out['n_steps']}): "
              f"{out['env_steps_per_s']:,} env steps/s end to end ({out['ratio_to_anchor']} x the same config on "
              f"Pendulum-v1), {out['learner_samples_per_s']:,} learner samples/s ({out['learner_steps_per_s']} "
              f"gradient steps/s); {out['env_share']:.0%} of the time in the environment")
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
