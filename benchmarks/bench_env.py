"""Environment throughput: single ``env.step`` calls per second on ``TruckCrane/Slew-v0`` (through
``gymnasium.make``, wrappers included) and environment steps per second of the batched environment
(``gymnasium.make_vec``, 1,024 cranes, all cores numba uses). Actions are uniform random in [-1, 1]
(drawn before timing); episodes reset as they end, so reset costs are included.

``python benchmarks/bench_env.py --json`` prints ``{"env_steps_per_s": ..., "vec_env_steps_per_s": ...}``.

``--small-batch 1,4,16,64`` adds issue 9's measurement: milliseconds per step of the batched
environment with few cranes against the same cranes as single environments stepped one by one
(``small_batch_ms``), with ``--contend`` while a competing process keeps one core busy. Batches
below ``crane_env.envs.tasks.PARALLEL_MIN_CRANES`` use the serial kernels.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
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


def _busy(stop) -> None:
    """A competing process: one core busy until ``stop`` is set."""
    x = 0
    while not stop.is_set():
        for _ in range(10000):
            x += 1


def bench_small_batch(num_envs: int, steps: int, seed: int = 0) -> dict[str, float]:
    """ms per step: one batched env of ``num_envs`` cranes, and ``num_envs`` single envs one by one."""
    from crane_env.envs.crane import TruckCraneEnv
    from crane_env.envs.vector import TruckCraneVectorEnv

    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, size=(8, num_envs, 4)).astype(np.float32)
    vec = TruckCraneVectorEnv(num_envs=num_envs)
    vec.reset(seed=seed)
    singles = [TruckCraneEnv() for _ in range(num_envs)]
    for i, env in enumerate(singles):
        env.reset(seed=seed + i)
    for k in range(5):  # warm-up
        vec.step(actions[k % 8])
    t0 = time.perf_counter()
    for k in range(steps):
        vec.step(actions[k % 8])
    t_vec = (time.perf_counter() - t0) / steps
    t0 = time.perf_counter()
    for k in range(steps):
        a = actions[k % 8]
        for i, env in enumerate(singles):
            _, _, term, trunc, _ = env.step(a[i])
            if term or trunc:
                env.reset()
    t_one = (time.perf_counter() - t0) / steps
    return {"batched_ms": round(1e3 * t_vec, 4), "one_by_one_ms": round(1e3 * t_one, 4)}


def small_batch(sizes: list[int], steps: int, contend: bool) -> dict[str, dict[str, float]]:
    stop = proc = None
    if contend:
        stop = mp.Event()
        proc = mp.Process(target=_busy, args=(stop,), daemon=True)
        proc.start()
    try:
        return {str(n): bench_small_batch(n, steps) for n in sizes}
    finally:
        if proc is not None:
            stop.set()
            proc.join(timeout=5)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", action="store_true", help="print only the JSON line")
    ap.add_argument("--steps", type=int, default=20000, help="single-env steps to time")
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--vec-steps", type=int, default=200, help="batched steps to time")
    ap.add_argument("--small-batch", default="", help="comma-separated crane counts, e.g. 1,4,16,64: batched "
                    "against one by one (issue 9)")
    ap.add_argument("--small-steps", type=int, default=200, help="steps per small-batch measurement")
    ap.add_argument("--contend", action="store_true", help="small batches beside a process keeping one core busy")
    args = ap.parse_args(argv)
    single = bench_single(args.steps)
    vec = bench_vector(args.num_envs, args.vec_steps)
    result = {"env_steps_per_s": round(single), "vec_env_steps_per_s": round(vec)}
    if args.small_batch:
        sizes = [int(n) for n in args.small_batch.split(",") if n.strip()]
        result["small_batch_ms"] = small_batch(sizes, args.small_steps, args.contend)
        result["small_batch_contended"] = bool(args.contend)
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{ENV_ID}: {single:,.0f} env.step/s single, {vec:,.0f} env steps/s batched "
              f"({args.num_envs} cranes)")
        print(json.dumps(result))


if __name__ == "__main__":
    main()
