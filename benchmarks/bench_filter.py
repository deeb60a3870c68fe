"""The safety filter's cost: control periods per second of ``TruckCrane/SlewSafe-v0``'s batched
environment inside the soft deployable filter, with the load on the hook and on its rope.

    python benchmarks/bench_filter.py [--json] [--repeats 3] [--cranes 32] [--steps 40] [--out [PATH]]

Each trial resets ``--cranes`` cranes with the same seed (the test episodes' first, 1000) and
steps them ``--steps`` control periods at full slew (the command the filter refuses most: a third of
the periods and more), after 10 periods that are not timed; the filter certifies every command on
the compiled model (``crane_env/envs/safety_filter.py``: one period, then the back-up until the crane
is in the terminal set), which is what a filtered step costs.

Figures (medians of ``--repeats`` trials, the anchor timed after each trial in the same process):

* ``hook_steps_per_s``: crane control periods per second inside the filter, the load on the hook;
* ``sway_steps_per_s``: the same with ``load_sway=True`` (the seven-DOF crane and terminal set);
* ``sway_over_hook`` (in the record's details): the median of the trials' ratio;
* ratios: each figure over the anchor, :data:`ANCHOR_STEPS` steps of Gymnasium's ``Pendulum-v1`` per
  second (``env.unwrapped.step``).

``--out [PATH]`` appends the run's record (figures with the host and the date) to
``benchmarks/results/bench_filter.json`` or PATH (``benchmarks/_results.py``).
"""

from __future__ import annotations

import argparse
import sys
import time

import _results
import gymnasium as gym
import numpy as np

import crane_env  # noqa: F401  (registers the ids)

ANCHOR_STEPS = 20_000
WARMUP = 10
#: the soft filter of agents/hyperparams/soft/ppo.yml
SOFT_FILTER = {"variant": "deployable", "margin": 0.02, "backups": (1.0, 0.5, 0.25), "graded": (0.75, 0.5, 0.25)}
LABELS = {
    "hook_steps_per_s": "SlewSafe-v0 batch inside the soft filter, full slew, crane control periods per second",
    "sway_steps_per_s": "the same with load_sway=True (seven-DOF crane and terminal set), crane control periods "
                        "per second",
}


def _filtered(sway: bool, cranes: int, steps: int):
    vec = gym.make_vec("TruckCrane/SlewSafe-v0", num_envs=cranes, vectorization_mode="vector_entry_point",
                       load_sway=sway, safety_filter=SOFT_FILTER)
    slew = np.tile(np.array([1.0, 0.0, 0.0, 0.0], np.float32), (cranes, 1))

    def run() -> float:
        vec.reset(seed=1000)
        for _ in range(WARMUP):
            vec.step(slew)
        t0 = time.perf_counter()
        for _ in range(steps):
            vec.step(slew)
        return cranes * steps / (time.perf_counter() - t0)

    return run


def measure(repeats: int, cranes: int, steps: int) -> dict:
    kinds = {"hook_steps_per_s": _filtered(False, cranes, steps), "sway_steps_per_s": _filtered(True, cranes, steps)}
    return _results.interleaved_rates(kinds, repeats, ANCHOR_STEPS)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print only the JSON line")
    ap.add_argument("--repeats", type=int, default=3, help="timing trials (default 3)")
    ap.add_argument("--cranes", type=int, default=32, help="cranes in the batch (default 32)")
    ap.add_argument("--steps", type=int, default=40, help="timed control periods per trial (default 40)")
    _results.add_out_argument(ap, "bench_filter")
    args = ap.parse_args(argv)
    for name in ("repeats", "cranes", "steps"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} {getattr(args, name)}: must be >= 1")
    _results.check_out(ap, args.out)
    run = _results.Run("bench_filter", sys.argv[1:] if argv is None else argv)
    runs = measure(args.repeats, args.cranes, args.steps)
    _results.report_rates(run, args.out, args.json, runs, LABELS,
                          ("sway_over_hook", "sway_steps_per_s", "hook_steps_per_s"),
                          {"cranes": args.cranes, "steps": args.steps})


if __name__ == "__main__":
    main()
