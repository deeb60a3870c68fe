"""End-to-end training throughput of the default PPO config (``agents/hyperparams/ppo.yml``).

    python benchmarks/bench_train.py --json

The model is built exactly as ``train.py`` builds it (``agents.runs.build_config``,
``make_vec_env``, ``wrap_normalize``, ``algo_kwargs``, ``policy_kwargs``: the config's 64 batched
cranes, VecNormalize, gSDE, torch on ``--threads`` CPU threads), without the behaviour cloning,
the checkpoints and the periodic evaluation (which are not the training loop's throughput). One
rollout and update warm up; then ``--rollouts`` rollouts and updates are timed, with a timer
around the crane batch's ``step`` (below VecNormalize) and callbacks at the rollout's start and end.

Prints one JSON object:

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
import sys
import time


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--env", default="TruckCrane/Slew-v0")
    p.add_argument("--rollouts", type=int, default=4, help="timed rollouts and updates (default %(default)s)")
    p.add_argument("--threads", type=int, default=2, help="torch CPU threads, as train.py (default %(default)s)")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    if a.rollouts < 1 or a.threads < 1:
        p.error("--rollouts and --threads must be >= 1")
    return a


def measure(env_id: str, rollouts: int, threads: int, seed: int) -> dict:
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecEnvWrapper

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
    cfg = runs.build_config(env_id, "ppo", seed=seed, eval_freq=0, threads=threads)
    n_steps = int(cfg.algo_kwargs.get("n_steps", 2048))
    per_rollout = n_steps * cfg.n_envs
    timed = TimedVecEnv(runs.make_vec_env(cfg, cfg.n_envs, cfg.seed))
    venv = runs.wrap_normalize(timed, cfg, training=True)
    cls = runs.algo_class(cfg.algo)
    model = cls(cfg.policy, venv, seed=cfg.seed, device="cpu", policy_kwargs=runs.policy_kwargs(cfg), verbose=0,
                **runs.algo_kwargs(cfg))
    model.learn(total_timesteps=per_rollout)  # warm-up: one rollout and one update
    timed.seconds, timed.steps = 0.0, 0
    timer = RolloutTimer()
    t0 = time.perf_counter()
    model.learn(total_timesteps=rollouts * per_rollout, callback=timer, reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    venv.close()
    steps = timed.steps
    learn_s = wall - timer.seconds
    n_epochs = int(cfg.algo_kwargs.get("n_epochs", 10))
    batch = int(cfg.algo_kwargs.get("batch_size", 64))
    samples = rollouts * n_epochs * per_rollout
    grad_steps = rollouts * n_epochs * -(-per_rollout // batch)
    return {
        "env_steps_per_s": round(steps / wall),
        "rollout_env_steps_per_s": round(steps / timer.seconds),
        "env_only_steps_per_s": round(steps / timed.seconds),
        "learner_samples_per_s": round(samples / learn_s),
        "learner_steps_per_s": round(grad_steps / learn_s, 2),
        "env_share": round(timed.seconds / wall, 3),
        "rollout_share": round(timer.seconds / wall, 3),
        "timed_env_steps": steps,
        "wall_s": round(wall, 2),
        "n_envs": cfg.n_envs,
        "n_steps": n_steps,
        "threads": threads,
        "config": cfg.hyperparams_source,
    }


def main(argv=None) -> int:
    args = parse_args(argv)
    out = measure(args.env, args.rollouts, args.threads, args.seed)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{args.env}, PPO default config ({out['n_envs']} cranes, n_steps {out['n_steps']}): "
              f"{out['env_steps_per_s']:,} env steps/s end to end, {out['learner_samples_per_s']:,} "
              f"learner samples/s ({out['learner_steps_per_s']} gradient steps/s); "
              f"{out['env_share']:.0%} of the time in the environment")
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
