"""The equations generated from the declared crane: what an evaluation costs, five and seven DOF.

    python benchmarks/bench_declared.py [--json] [--repeats 5] [--out [PATH]]

Figures (medians of ``--repeats`` trials, the anchor timed after each trial in the same process):

* ``integrators_evals_per_s``: evaluations per second of the five-DOF ``M`` and ``f`` as the
  integrators evaluate them: the kernel generated from the declaration (``generated/truck_crane.py``,
  ``equations_trig``) given the cosines and sines of ``equations.kinematics_trig``
  (``equations.mass_matrix_and_forces_trig``, inlined in a compiled loop as the integrators inline it);
* ``generated_evals_per_s``: the same kernel computing its own cosines and sines (``equations``), in
  the same loop;
* ``pendulum_evals_per_s``: the seven-DOF kernel (``generated/truck_crane_pendulum.py``);
* ``hook_sim_s_per_s`` and ``pendulum_sim_s_per_s``: simulated seconds per second of
  ``CraneModel().simulate`` and ``CraneModel(load="pendulum").simulate`` on the paper's slew;
* ``pendulum_over_hook`` (in the record's details): the median of the trials' seven-DOF over
  five-DOF evaluations per second (``pendulum`` over ``generated``);
* ratios: every figure over the anchor, :data:`ANCHOR_STEPS` steps of Gymnasium's
  ``Pendulum-v1`` per second (``env.unwrapped.step``).

``--out [PATH]`` appends the run's record (figures with the host and the date) to
``benchmarks/results/bench_declared.json`` or PATH (``benchmarks/_results.py``).
"""

from __future__ import annotations

import argparse
import sys
import time

import _results
import numpy as np
from numba import njit

from crane_env.physics import CraneModel
from crane_env.physics import equations as eq
from crane_env.physics.cases import paper_profile
from crane_env.physics.generated import truck_crane, truck_crane_pendulum

ANCHOR_STEPS = 20_000
EVALS = 200_000
LABELS = {
    "integrators_evals_per_s": "five-DOF M and f as the integrators evaluate them (generated, cosines and sines "
                               "given), evaluations per second",
    "generated_evals_per_s": "five-DOF M and f, generated, computing its own cosines and sines, evaluations per second",
    "pendulum_evals_per_s": "seven-DOF M and f (load on its rope), generated, evaluations per second",
    "hook_sim_s_per_s": "CraneModel().simulate, the paper's slew, simulated seconds per second",
    "pendulum_sim_s_per_s": "CraneModel(load='pendulum').simulate, the paper's slew, simulated seconds per second",
}


@njit(cache=True)
def _integrators(q, qd, u, ud, udd, P, M, f, n):
    s = 0.0
    for _ in range(n):
        q[4] += 1e-15  # a new state each time: nothing hoisted out of the loop
        eq.mass_matrix_and_forces_trig(q, qd, u, ud, udd, P, M, f, eq.kinematics_trig(q, u, P))
        s += f[0]
    return s


@njit(cache=True)
def _generated(kernel, q, qd, u, ud, udd, P, M, f, n):
    """The loop of :func:`_integrators` over a generated ``kernel`` (compiled once per kernel)."""
    s = 0.0
    for _ in range(n):
        q[4] += 1e-15
        kernel(q, qd, u, ud, udd, P, M, f)
        s += f[0]
    return s


def measure(repeats: int) -> dict:
    hook = CraneModel()
    sway = CraneModel(load="pendulum")
    u = np.array([0.4, 0.7, 12.342, 3.0, 0.0, 0.0])
    q5 = hook.static_equilibrium(u)
    args5 = (q5.copy(), np.full(5, 1e-3), u, np.full(6, 0.01), np.full(6, 0.01))
    args7 = (np.r_[q5, 0.01, -0.01], np.full(7, 1e-3), u, np.full(6, 0.01), np.full(6, 0.01))
    M5, f5, M7, f7 = np.zeros((5, 5)), np.zeros(5), np.zeros((7, 7)), np.zeros(7)
    profile, t_end = paper_profile("slewing")
    kinds = {
        "integrators_evals_per_s": lambda: EVALS / _timed(_integrators, *args5, hook.P, M5, f5, EVALS),
        "generated_evals_per_s": lambda: EVALS / _timed(_generated, truck_crane.equations, *args5, hook.P, M5, f5,
                                                        EVALS),
        "pendulum_evals_per_s": lambda: EVALS / _timed(_generated, truck_crane_pendulum.equations, *args7,
                                                       sway.sway_parameters, M7, f7, EVALS),
        "hook_sim_s_per_s": lambda: t_end / _timed(hook.simulate, profile, t_end),
        "pendulum_sim_s_per_s": lambda: t_end / _timed(sway.simulate, profile, t_end),
    }
    return _results.interleaved_rates(kinds, repeats, ANCHOR_STEPS)


def _timed(fn, *args) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print only the JSON line")
    ap.add_argument("--repeats", type=int, default=5, help="timing trials (default 5)")
    _results.add_out_argument(ap, "bench_declared")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats {args.repeats}: must be >= 1")
    _results.check_out(ap, args.out)
    run = _results.Run("bench_declared", sys.argv[1:] if argv is None else argv)
    runs = measure(args.repeats)
    _results.report_rates(run, args.out, args.json, runs, LABELS,
                          ("pendulum_over_hook", "pendulum_evals_per_s", "generated_evals_per_s"), {"evals": EVALS})


if __name__ == "__main__":
    main()
