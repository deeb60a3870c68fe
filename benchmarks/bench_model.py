"""Speed and accuracy of the fixed-step integrator (the environments' path).

    python benchmarks/bench_model.py --json [--out [PATH]]

prints ``{"steps_per_s": ..., "max_rel_error": ...}`` and more detail (``--out``: the run's record,
these figures with the host and date, appended to ``benchmarks/results/bench_model.json`` or PATH;
``benchmarks/_results.py`` describes the format):

* ``steps_per_s``: 0.1 s control periods per second that one crane advances with
  ``integrators.step_period`` called from Python once per period (as an environment does), median
  over ``--repeats`` trials, the operating values slewing with constant acceleration per period;
  ``rhs_evals_per_s``: evaluations of the equations of motion per second (4 RK4 stages per substep);
  ``sim_seconds_per_s``: simulated seconds per second.
* ``ratio_to_pendulum``: median over the trials of ``steps_per_s`` over the steps per second of
  Gymnasium's ``Pendulum-v1`` (``env.unwrapped.step``, no wrappers: one Python call of a few numpy
  scalar operations, as ``step_period`` is one Python call), timed right after each trial in the
  same process (``pendulum_steps_per_s``). The absolute figures depend on the machine and its load;
  the ratio mostly on the code. ``*_trials``: every trial's figure.
* ``max_rel_error``: over every paper case (``cases.paper_cases()``), the largest of
  ``max |xi - xi_ref| / max |xi_ref|`` for each of xi0..xi3 and xi4, the reference being
  ``solve_ivp`` (DOP853, rtol 1e-10).

Timings on a shared machine are noisy: medians are quoted, and never asserted in tests.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import _results
import numpy as np


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--periods", type=int, default=5000, help="control periods per timing trial")
    p.add_argument("--repeats", type=int, default=7, help="timing trials (the median is reported)")
    p.add_argument("--skip-accuracy", action="store_true", help="time only, no reference runs")
    _results.add_out_argument(p, "bench_model")
    a = p.parse_args(argv)
    if a.periods < 10 or a.repeats < 1:
        p.error("--periods must be >= 10 and --repeats >= 1")
    _results.check_out(p, a.out)
    return a


def time_step_period(periods: int, repeats: int) -> dict:
    from crane_env.physics import CraneModel
    from crane_env.physics.integrators import DIAG_SIZE, make_work, step_period

    model = CraneModel()
    dt = 0.1
    h = model.substep
    n_sub = model.substeps_per_period
    u0 = np.array([0.0, np.radians(45.0), 12.342, 3.0, 0.0, 0.0])
    q = model.static_equilibrium(u0)
    work = make_work()
    diag = np.zeros(DIAG_SIZE)
    P = model.P
    anchor = _results.pendulum_anchor(periods)
    rates = []
    pend_rates = []
    for _ in range(repeats + 1):  # the first trial compiles / warms up
        x = np.r_[q, np.zeros(5)]
        u = u0.copy()
        ud = np.zeros(6)
        udd = np.zeros(6)
        t0 = time.perf_counter()
        for k in range(periods):
            # accelerate the slew to 0.2 rad/s and back, every 100 periods
            udd[0] = 0.1 if (k // 50) % 4 == 0 else (-0.1 if (k // 50) % 4 == 2 else 0.0)
            status, _ = step_period(x, u, ud, udd, P, h, n_sub, work, diag)
            if status != 0:
                raise RuntimeError("benchmark run diverged")
            u += ud * dt + 0.5 * udd * dt * dt
            ud += udd * dt
        rates.append(periods / (time.perf_counter() - t0))
        pend_rates.append(periods / anchor())
    rates = rates[1:]
    pend_rates = pend_rates[1:]
    med = statistics.median(rates)
    ratios = [r / p for r, p in zip(rates, pend_rates, strict=True)]
    return {"steps_per_s": med, "steps_per_s_trials": rates, "substep_s": h,
            "substeps_per_period": n_sub, "rhs_evals_per_s": med * 4 * n_sub, "sim_seconds_per_s": med * dt,
            "pendulum_steps_per_s": statistics.median(pend_rates), "pendulum_steps_per_s_trials": pend_rates,
            "ratio_to_pendulum": statistics.median(ratios), "ratio_to_pendulum_trials": ratios}


def to_record(out: dict) -> tuple[dict, dict, dict]:
    """(figures, anchors, ratios) of a run's output, as ``_results`` records them."""
    S = _results.summary
    n_rhs = 4 * out["substeps_per_period"]
    figures = {
        "steps_per_s": S(out["steps_per_s_trials"], "0.1 s control periods per second, one crane "
                         "(`step_period` called from Python)", "1/s"),
        "rhs_evals_per_s": S([r * n_rhs for r in out["steps_per_s_trials"]],
                             "evaluations of the equations of motion per second, one crane", "1/s"),
    }
    if "max_rel_error" in out:
        figures["max_rel_error"] = S([out["max_rel_error"]], "max relative error against `solve_ivp` "
                                     "(DOP853, rtol 1e-10) over the paper cases", "rel")
    anchors = {"pendulum_steps_per_s": S(out["pendulum_steps_per_s_trials"],
                                         "`Pendulum-v1` `env.unwrapped.step` calls per second", "1/s")}
    ratios = {"ratio_to_pendulum": _results.ratio(out["steps_per_s_trials"], out["pendulum_steps_per_s_trials"],
                                                  "steps_per_s", "pendulum_steps_per_s",
                                                  "control periods per `Pendulum-v1` step")}
    return figures, anchors, ratios


def accuracy(progress: bool) -> dict:
    from crane_env.physics import CraneModel
    from crane_env.physics.cases import paper_cases

    per_case = []
    cases = paper_cases()
    iterator = cases
    if progress:
        from tqdm import tqdm

        iterator = tqdm(cases, desc="reference runs", file=sys.stderr)
    for c in iterator:
        m = CraneModel(c.params(), supports=c.supports)
        fx = m.simulate(c.profile, c.t_end, method="fixed")
        t0 = time.perf_counter()
        rf = m.simulate(c.profile, c.t_end, method="reference")
        t_ref = time.perf_counter() - t0
        a = fx.xi_all
        b = rf.xi_all
        errs = np.max(np.abs(a - b), axis=0) / np.max(np.abs(b), axis=0)
        per_case.append({"case": c.case, "c_L": c.c_L, "rel_error_xi0..xi4": [float(e) for e in errs],
                         "reference_s": t_ref})
    return {"max_rel_error": max(max(p["rel_error_xi0..xi4"]) for p in per_case), "cases": per_case}


def main(argv=None) -> int:
    args = parse_args(argv)
    run = _results.Run("bench_model", sys.argv[1:] if argv is None else argv)
    out = time_step_period(args.periods, args.repeats)
    if not args.skip_accuracy:
        out.update(accuracy(progress=not args.json or sys.stderr.isatty()))
    if args.out is not None:
        _results.append(args.out, run.record(*to_record(out), details=out))
    if args.json:
        print(json.dumps(out))
    else:
        print(f"steps/s (median of {args.repeats}): {out['steps_per_s']:.0f} ({out['ratio_to_pendulum']:.2f} x "
              f"Pendulum-v1's step, {out['pendulum_steps_per_s']:.0f}/s)")
        if "max_rel_error" in out:
            print(f"max relative error vs solve_ivp over the paper cases: {out['max_rel_error']:.2e}")
            for p in out["cases"]:
                errs = " ".join(f"{e:.1e}" for e in p["rel_error_xi0..xi4"])
                print(f"  {p['case']:13s} c_L={p['c_L']:.1e}  {errs}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
