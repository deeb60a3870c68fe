"""Environment throughput: single ``env.step`` calls per second on ``TruckCrane/Slew-v0`` (through
``gymnasium.make``, wrappers included) and environment steps per second of the batched environment
(``gymnasium.make_vec``, 1,024 cranes, all cores numba uses). Actions are uniform random in [-1, 1]
(drawn before timing); episodes reset as they end, so reset costs are included.

``python benchmarks/bench_env.py --json`` prints ``{"env_steps_per_s": ..., "vec_env_steps_per_s": ...}``.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import crane_env  # noqa: F401  (registers the ids)

ENV_ID = "TruckCrane/Slew-v0"


def bench_single(steps: int, seed: int = 0) -> float:
    env = gym.make(ENV_ID)
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1, 1, size=(steps, 4)).astype(np.float32)
    for a in actions[:200]:  # warm-up (compilation happens at make/reset/first step)
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def bench_vector(num_envs: int, steps: int, seed: int = 0) -> float:
    envs = gym.make_vec(ENV_ID, num_envs=num_envs)
    envs.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, size=(8, num_envs, 4)).astype(np.float32)
    for k in range(5):
        envs.step(actions[k % 8])
    t0 = time.perf_counter()
    for k in range(steps):
        envs.step(actions[k % 8])
    return steps * num_envs / (time.perf_counter() - t0)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", action="store_true", help="print only the JSON line")
    ap.add_argument("--steps", type=int, default=20000, help="single-env steps to time")
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--vec-steps", type=int, default=200, help="batched steps to time")
    args = ap.parse_args(argv)
    single = bench_single(args.steps)
    vec = bench_vector(args.num_envs, args.vec_steps)
    result = {"env_steps_per_s": round(single), "vec_env_steps_per_s": round(vec)}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{ENV_ID}: {single:,.0f} env.step/s single, {vec:,.0f} env steps/s batched "
              f"({args.num_envs} cranes)")
        print(json.dumps(result))


if __name__ == "__main__":
    main()
