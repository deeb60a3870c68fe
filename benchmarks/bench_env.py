"""Environment throughput: single ``env.step`` calls per second on ``TruckCrane/Slew-v0`` (through
``gymnasium.make``, wrappers included) and environment steps per second of the batched environment
(``gymnasium.make_vec``, 1,024 cranes, all cores numba uses). Actions are uniform random in [-1, 1]
(drawn before timing); episodes reset as they end, so reset costs are included.

Anchors, measured in the same process and interleaved with the crane (``--repeats`` rounds of
crane single, Pendulum single, crane batched, CartPole batched): Gymnasium's ``Pendulum-v1``
through ``gymnasium.make`` and ``CartPole-v1`` batched
(``gymnasium.make_vec("CartPole-v1", num_envs=1024, vectorization_mode="vector_entry_point")``,
numpy arithmetic over all 1,024 poles). A figure on its own says as much about the machine and its
load as about the code; the ratio to an anchor measured beside it says mostly about the code.

``python benchmarks/bench_env.py --json`` prints one JSON object (``--out [PATH]`` appends the
run's record, these figures with the host and date, to ``benchmarks/results/bench_env.json`` or
PATH; ``benchmarks/_results.py`` describes the format):

* ``env_steps_per_s``, ``vec_env_steps_per_s``: medians over the rounds (``*_trials``: every round);
* ``pendulum_steps_per_s``, ``cartpole_vec_steps_per_s``: the anchors' medians;
* ``env_ratio_to_pendulum``, ``vec_ratio_to_cartpole``: medians of the per-round ratios (each
  crane figure over the anchor measured right after it; ``*_trials``: every round's);
* ``sim_seconds_per_s``, ``vec_sim_seconds_per_s``: simulated crane time per wall-clock second
  (environment steps times the 0.1 s control period);
* ``rhs_evals_per_s``, ``vec_rhs_evals_per_s``: evaluations of the equations of motion per
  second (4 RK4 stages times each stepped crane's substeps per period, counted per step).

``--compare-cranes`` adds, in the same rounds right after the batched crane, the same batch stepped
crane by crane (the kernel the blocks of cranes replaced: ``TruckCraneVectorEnv._block_scratch =
None``, the same episodes and the same results bit for bit): ``vec_cranes_env_steps_per_s``,
``vec_cranes_ratio_to_cartpole`` and ``vec_blocks_ratio_to_cranes`` (median of the per-round ratios).

``--load-sway`` adds, in the same rounds, the batch with the load on its rope (``load_sway=True``,
the seven-DOF crane) in blocks and the same batch stepped crane by crane:
``vec_sway_env_steps_per_s``, ``vec_sway_cranes_env_steps_per_s``, ``vec_sway_ratio_to_cartpole`` and
``vec_sway_blocks_ratio_to_cranes`` (medians of the per-round ratios).

``--small-batch 1,4,16,64`` adds milliseconds per step of the batched
environment with few cranes against the same cranes as single environments stepped one by one
(``small_batch_ms``: medians of ``--repeats`` interleaved rounds, and ``ratio``, the median of the
per-round ratios batched / one by one; the single environments replay the batched cranes' episodes,
so both do the same physics), with ``--contend`` while a competing process keeps one core
busy. Batches below ``crane_env.envs.setup.PARALLEL_MIN_CRANES`` use the serial kernels.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import statistics
import sys
import time

import _results
import gymnasium as gym
import numpy as np

import crane_env  # noqa: F401  (registers the ids)
from crane_env.envs import core as C
from crane_env.envs.config import CONTROL_PERIOD
from crane_env.envs.setup import episode_options

ENV_ID = "TruckCrane/Slew-v0"


def _single_env(env_id: str, steps: int, seed: int = 0):
    """A warmed-up single env and its random actions (compilation happens at make/reset/first step)."""
    env = gym.make(env_id)
    env.reset(seed=seed)
    shape = env.action_space.shape
    lo, hi = env.action_space.low, env.action_space.high
    actions = np.random.default_rng(seed).uniform(lo, hi, size=(steps, *shape)).astype(np.float32)
    for a in actions[:200]:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return env, actions


def time_single(env, actions) -> tuple[float, int]:
    """(env.step calls per second, RK4 right-hand-side evaluations) over ``actions``."""
    base = env.unwrapped
    rhs = 0
    per_step = 4 * base.substeps_per_period if hasattr(base, "substeps_per_period") else 0
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        rhs += per_step
        if term or trunc:
            env.reset()
            if per_step:
                per_step = 4 * base.substeps_per_period
    return len(actions) / (time.perf_counter() - t0), rhs


def bench_single(steps: int, seed: int = 0) -> float:
    """env.step calls per second of the crane (one round)."""
    env, actions = _single_env(ENV_ID, steps, seed)
    return time_single(env, actions)[0]


def _vector_env(env_id: str, num_envs: int, seed: int = 0, **kwargs):
    envs = gym.make_vec(env_id, num_envs=num_envs, **kwargs)
    envs.reset(seed=seed)
    rng = np.random.default_rng(seed)
    space = envs.action_space
    if hasattr(space, "nvec"):  # CartPole: MultiDiscrete
        actions = rng.integers(0, space.nvec, size=(8, *space.shape))
    else:
        actions = rng.uniform(space.low, space.high, size=(8, *space.shape)).astype(np.float32)
    for k in range(5):
        envs.step(actions[k % 8])
    return envs, actions


def time_vector(envs, actions, steps: int) -> tuple[float, int]:
    """(environment steps per second, RK4 right-hand-side evaluations) over ``steps`` batched steps."""
    engine = getattr(envs.unwrapped, "engine", None)
    crane = engine.EP if engine is not None else None
    rhs = 0
    t0 = time.perf_counter()
    for k in range(steps):
        if crane is not None:  # cranes stepped in this call (those autoreset by it excepted)
            rhs += 4 * int(crane[~envs.unwrapped._autoreset, C.EP_NSUB].sum())
        envs.step(actions[k % 8])
    return steps * envs.num_envs / (time.perf_counter() - t0), rhs


def bench_vector(num_envs: int, steps: int, seed: int = 0) -> float:
    """Environment steps per second of the batched crane (one round)."""
    envs, actions = _vector_env(ENV_ID, num_envs, seed)
    return time_vector(envs, actions, steps)[0]


def anchored(steps: int, num_envs: int, vec_steps: int, repeats: int, anchor_steps: int,
             anchor_vec_steps: int, compare_cranes: bool = False, load_sway: bool = False) -> dict:
    """The crane and the anchors, interleaved over ``repeats`` rounds in this process."""
    dt = CONTROL_PERIOD
    crane1, a1 = _single_env(ENV_ID, steps)
    pend, ap = _single_env("Pendulum-v1", anchor_steps)
    cranes, av = _vector_env(ENV_ID, num_envs)
    poles, ac = _vector_env("CartPole-v1", num_envs, vectorization_mode="vector_entry_point")
    one_by_one = None
    if compare_cranes:
        one_by_one = gym.make_vec(ENV_ID, num_envs=num_envs)
        one_by_one.unwrapped._block_scratch = None  # the crane-by-crane kernel
        one_by_one.reset(seed=0)
        for k in range(5):
            one_by_one.step(av[k % 8])
    sway = sway_cranes = None
    if load_sway:
        sway, _ = _vector_env(ENV_ID, num_envs, load_sway=True)
        sway_cranes, _ = _vector_env(ENV_ID, num_envs, load_sway=True)
        sway_cranes.unwrapped._block_scratch = None  # the crane-by-crane kernel
    t = {k: [] for k in ("env", "pend", "vec", "cart", "rhs", "vec_rhs", "vec_cranes", "sway", "sway_cranes")}
    for _ in range(repeats):
        t0 = time.perf_counter()
        rate, rhs = time_single(crane1, a1)
        t["env"].append(rate)
        t["rhs"].append(rhs / (time.perf_counter() - t0))  # evaluations per wall second of the round
        t["pend"].append(time_single(pend, ap)[0])
        t0 = time.perf_counter()
        rate, rhs = time_vector(cranes, av, vec_steps)
        t["vec"].append(rate)
        t["vec_rhs"].append(rhs / (time.perf_counter() - t0))
        if one_by_one is not None:
            t["vec_cranes"].append(time_vector(one_by_one, av, vec_steps)[0])
        if sway is not None:
            t["sway"].append(time_vector(sway, av, vec_steps)[0])
            t["sway_cranes"].append(time_vector(sway_cranes, av, vec_steps)[0])
        t["cart"].append(time_vector(poles, ac, anchor_vec_steps)[0])
    med = statistics.median
    def ratios(num, den):
        return [a / b for a, b in zip(t[num], t[den], strict=True)]

    r = {
        "env_steps_per_s": round(med(t["env"])),
        "vec_env_steps_per_s": round(med(t["vec"])),
        "pendulum_steps_per_s": round(med(t["pend"])),
        "cartpole_vec_steps_per_s": round(med(t["cart"])),
        "env_ratio_to_pendulum": round(med(ratios("env", "pend")), 4),
        "vec_ratio_to_cartpole": round(med(ratios("vec", "cart")), 5),
        "env_ratio_to_pendulum_trials": [round(v, 4) for v in ratios("env", "pend")],
        "vec_ratio_to_cartpole_trials": [round(v, 5) for v in ratios("vec", "cart")],
        "sim_seconds_per_s": round(med(t["env"]) * dt),
        "vec_sim_seconds_per_s": round(med(t["vec"]) * dt),
        "rhs_evals_per_s": round(med(t["rhs"])),
        "vec_rhs_evals_per_s": round(med(t["vec_rhs"])),
        "repeats": repeats,
        "num_envs": num_envs,
    }
    for key, name in (("env", "env_steps_per_s"), ("vec", "vec_env_steps_per_s"),
                      ("pend", "pendulum_steps_per_s"), ("cart", "cartpole_vec_steps_per_s"),
                      ("rhs", "rhs_evals_per_s"), ("vec_rhs", "vec_rhs_evals_per_s")):
        r[name + "_trials"] = [round(v) for v in t[key]]
    if one_by_one is not None:
        r["vec_cranes_env_steps_per_s"] = round(med(t["vec_cranes"]))
        r["vec_cranes_env_steps_per_s_trials"] = [round(v) for v in t["vec_cranes"]]
        r["vec_cranes_ratio_to_cartpole"] = round(
            med(v / c for v, c in zip(t["vec_cranes"], t["cart"], strict=True)), 5)
        r["vec_blocks_ratio_to_cranes"] = round(med(ratios("vec", "vec_cranes")), 3)
        r["vec_blocks_ratio_to_cranes_trials"] = [round(v, 3) for v in ratios("vec", "vec_cranes")]
        one_by_one.close()
    if sway is not None:
        for key in ("sway", "sway_cranes"):
            r[f"vec_{key}_env_steps_per_s"] = round(med(t[key]))
            r[f"vec_{key}_env_steps_per_s_trials"] = [round(v) for v in t[key]]
        r["vec_sway_ratio_to_cartpole"] = round(med(ratios("sway", "cart")), 5)
        r["vec_sway_blocks_ratio_to_cranes"] = round(med(ratios("sway", "sway_cranes")), 3)
        r["vec_sway_blocks_ratio_to_cranes_trials"] = [round(v, 3) for v in ratios("sway", "sway_cranes")]
        sway.close()
        sway_cranes.close()
    for e in (crane1, pend, cranes, poles):
        e.close()
    return r


def to_record(r: dict) -> tuple[dict, dict, dict]:
    """(figures, anchors, ratios) of :func:`anchored`'s output, as ``_results`` records them."""
    S = _results.summary
    n = f"{r['num_envs']:,}"
    figures = {
        "env_steps_per_s": S(r["env_steps_per_s_trials"], f"`env.step` calls per second, `{ENV_ID}` "
                             "(`gymnasium.make`)", "1/s"),
        "vec_env_steps_per_s": S(r["vec_env_steps_per_s_trials"],
                                 f"environment steps per second, batched environment, {n} cranes", "1/s"),
        "rhs_evals_per_s": S(r["rhs_evals_per_s_trials"],
                             "evaluations of the equations of motion per second, single environment", "1/s"),
        "vec_rhs_evals_per_s": S(r["vec_rhs_evals_per_s_trials"], "evaluations of the equations of motion per "
                                 f"second, batched environment, {n} cranes", "1/s"),
    }
    anchors = {
        "pendulum_steps_per_s": S(r["pendulum_steps_per_s_trials"],
                                  "`Pendulum-v1` `env.step` calls per second (`gymnasium.make`)", "1/s"),
        "cartpole_vec_steps_per_s": S(r["cartpole_vec_steps_per_s_trials"], f"`CartPole-v1` batched, {n} poles "
                                      "(`vector_entry_point`), environment steps per second", "1/s"),
    }
    R = _results.ratio
    ratios = {
        "env_ratio_to_pendulum": R(r["env_steps_per_s_trials"], r["pendulum_steps_per_s_trials"],
                                   "env_steps_per_s", "pendulum_steps_per_s", "`env.step` per `Pendulum-v1` step"),
        "vec_ratio_to_cartpole": R(r["vec_env_steps_per_s_trials"], r["cartpole_vec_steps_per_s_trials"],
                                   "vec_env_steps_per_s", "cartpole_vec_steps_per_s",
                                   "batched crane steps per batched `CartPole-v1` step"),
    }
    if "vec_cranes_env_steps_per_s_trials" in r:
        anchors["vec_cranes_env_steps_per_s"] = S(r["vec_cranes_env_steps_per_s_trials"], "the same batch "
                                                  "stepped crane by crane, environment steps per second", "1/s")
        ratios["vec_blocks_ratio_to_cranes"] = R(r["vec_env_steps_per_s_trials"],
                                                 r["vec_cranes_env_steps_per_s_trials"], "vec_env_steps_per_s",
                                                 "vec_cranes_env_steps_per_s", "blocks of cranes over crane by crane")
    if "vec_sway_env_steps_per_s_trials" in r:
        figures["vec_sway_env_steps_per_s"] = S(r["vec_sway_env_steps_per_s_trials"], "environment steps per "
                                                f"second, batched environment, {n} cranes, `load_sway=True`", "1/s")
        anchors["vec_sway_cranes_env_steps_per_s"] = S(r["vec_sway_cranes_env_steps_per_s_trials"], "the same "
                                                       "batch stepped crane by crane, environment steps per second",
                                                       "1/s")
        ratios["vec_sway_blocks_ratio_to_cranes"] = R(r["vec_sway_env_steps_per_s_trials"],
                                                      r["vec_sway_cranes_env_steps_per_s_trials"],
                                                      "vec_sway_env_steps_per_s", "vec_sway_cranes_env_steps_per_s",
                                                      "blocks of seven-DOF cranes over crane by crane")
        ratios["vec_sway_ratio_to_cartpole"] = R(r["vec_sway_env_steps_per_s_trials"],
                                                 r["cartpole_vec_steps_per_s_trials"], "vec_sway_env_steps_per_s",
                                                 "cartpole_vec_steps_per_s",
                                                 "batched seven-DOF crane steps per batched `CartPole-v1` step")
    return figures, anchors, ratios


def _busy(stop) -> None:
    """A competing process: one core busy until ``stop`` is set."""
    x = 0
    while not stop.is_set():
        for _ in range(10000):
            x += 1


def _episode_options(drawn: dict[str, np.ndarray], i: int) -> dict[str, float]:
    """reset options that give a single environment crane i's episode of a batched one."""
    return episode_options({key: value[i] for key, value in drawn.items()})


def bench_small_batch(num_envs: int, steps: int, repeats: int, seed: int = 0) -> dict[str, float]:
    """ms per step of one batched env of ``num_envs`` cranes and of ``num_envs`` single envs stepped
    one by one through the same episodes (each single env is reset with the options of the batched
    crane's episode, at reset and at every autoreset, so both do the same physics bit for bit: the
    substeps a crane needs vary 7-13 between episodes): medians over ``repeats`` interleaved rounds
    (batched, then one by one), and the median of the per-round ratios batched / one by one (below
    1: the batch is faster)."""
    from crane_env.envs.crane import TruckCraneEnv
    from crane_env.envs.vector import TruckCraneVectorEnv

    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, size=(8, num_envs, 4)).astype(np.float32)
    vec = TruckCraneVectorEnv(num_envs=num_envs, autoreset_mode="SameStep")
    obs, _ = vec.reset(seed=seed)
    drawn = vec.episode_parameters
    singles = [TruckCraneEnv() for _ in range(num_envs)]
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=seed, options=_episode_options(drawn, i))
        if not np.array_equal(o, obs[i]):
            raise RuntimeError(f"crane {i}: the single environment did not reproduce the batched episode")
    t_vec, t_one = [], []
    for r in range(repeats + 1):  # round 0 warms up
        new_episodes = {}  # (step, crane) -> options of the episode the batched env reset it to
        t0 = time.perf_counter()
        for k in range(steps):
            _, _, _, _, info = vec.step(actions[k % 8])
            if "final_obs" in info:
                drawn = vec.episode_parameters
                for i in np.flatnonzero(info["_final_obs"]):
                    new_episodes[k, i] = _episode_options(drawn, i)
        t = (time.perf_counter() - t0) / steps
        t0 = time.perf_counter()
        for k in range(steps):
            a = actions[k % 8]
            for i, env in enumerate(singles):
                _, _, term, trunc, _ = env.step(a[i])
                if term or trunc:
                    env.reset(options=new_episodes.pop((k, i)))
        if r:
            t_vec.append(t)
            t_one.append((time.perf_counter() - t0) / steps)
        if new_episodes:
            raise RuntimeError("the single environments' episodes ended elsewhere than the batched ones")
    return {"batched_ms": round(1e3 * statistics.median(t_vec), 4),
            "one_by_one_ms": round(1e3 * statistics.median(t_one), 4),
            "ratio": round(statistics.median(v / o for v, o in zip(t_vec, t_one, strict=True)), 3)}


def small_batch(sizes: list[int], steps: int, repeats: int, contend: bool) -> dict[str, dict[str, float]]:
    stop = proc = None
    if contend:
        stop = mp.Event()
        proc = mp.Process(target=_busy, args=(stop,), daemon=True)
        proc.start()
    try:
        return {str(n): bench_small_batch(n, max(10, steps // n), repeats) for n in sizes}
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
    ap.add_argument("--repeats", type=int, default=5, help="interleaved rounds of crane and anchors (medians)")
    ap.add_argument("--anchor-steps", type=int, default=20000, help="Pendulum-v1 env.step calls per round")
    ap.add_argument("--anchor-vec-steps", type=int, default=2000, help="CartPole-v1 batched steps per round")
    ap.add_argument("--compare-cranes", action="store_true", help="also time the batch stepped crane by crane "
                    "(the kernel the blocks of cranes replaced) in the same rounds")
    ap.add_argument("--load-sway", action="store_true", help="also time the batch with the load on its rope "
                    "(load_sway=True), in blocks and crane by crane, in the same rounds (--out: "
                    "benchmarks/results/bench_env_sway.json)")
    ap.add_argument("--small-batch", default="", help="comma-separated crane counts, e.g. 1,4,16,64: batched "
                    "against one by one")
    ap.add_argument("--small-steps", type=int, default=400, help="crane periods per small-batch round "
                    "(divided by the batch size: 400 steps of 1 crane, 25 of 16)")
    ap.add_argument("--contend", action="store_true", help="small batches beside a process keeping one core busy")
    _results.add_out_argument(ap, "bench_env")
    args = ap.parse_args(argv)
    for name in ("steps", "num_envs", "vec_steps", "repeats", "anchor_steps", "anchor_vec_steps"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be >= 1")
    # with the load on its rope the records are a benchmark of their own (the speed table reads bench_env's)
    name = "bench_env_sway" if args.load_sway else "bench_env"
    if args.load_sway and args.out == str(_results.default_path("bench_env")):
        args.out = str(_results.default_path(name))
    _results.check_out(ap, args.out)
    run = _results.Run(name, sys.argv[1:] if argv is None else argv)
    result = anchored(args.steps, args.num_envs, args.vec_steps, args.repeats, args.anchor_steps,
                      args.anchor_vec_steps, args.compare_cranes, args.load_sway)
    if args.small_batch:
        try:
            sizes = [int(n) for n in args.small_batch.split(",") if n.strip()]
        except ValueError:
            ap.error(f"--small-batch must be comma-separated crane counts such as 1,4,16,64, got {args.small_batch!r}")
        if not sizes or min(sizes) < 1:
            ap.error(f"--small-batch crane counts must be >= 1, got {args.small_batch!r}")
        result["small_batch_ms"] = small_batch(sizes, args.small_steps, args.repeats, args.contend)
        result["small_batch_contended"] = bool(args.contend)
    if args.out is not None:
        _results.append(args.out, run.record(*to_record(result), details=result))
    if args.json:
        print(json.dumps(result))
    else:
        r = result
        print(f"{ENV_ID}: {r['env_steps_per_s']:,} env.step/s single ({r['env_ratio_to_pendulum']:.3f} x "
              f"Pendulum-v1), {r['vec_env_steps_per_s']:,} env steps/s batched, {args.num_envs} cranes "
              f"({r['vec_ratio_to_cartpole']:.4f} x CartPole-v1 batched); medians of {args.repeats} rounds")
        print(json.dumps(result))


if __name__ == "__main__":
    main()
