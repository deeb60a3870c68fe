"""Search the default crane data, inside the design ranges (docs/model.md section 9), toward Fig. 7.

The paper's slewing case (load 3 t, theta2 = 45 deg, slew from theta1 = 0 at 0.0675 1/s) reports for
support S0 (Fig. 7):

* xi0,min = +0.00012 m at c_L = 5e7 Nm/rad (S0 stays, just, on the ground),
* xi0,min = -0.00279 m at c_L = 1e7 Nm/rad (S0 lifts 2.8 mm),
* the xi0 oscillation amplitude is about 36 % larger at 1e7 than at 5e7.

c_L is given by the paper. The AD-16's data are not, so this script varies a few influential and
physically uncertain quantities within the design ranges of docs/model.md section 9 (``params.MODEL_RANGES``):
the ground stiffness under a pad (soil), the counterweight's mass and position, the outrigger spans
and the chassis' torsional stiffness. It minimises

    J = sum_k ((model_k - paper_k) / scale_k)^2  +  w_prior * sum_p z_p^2

where z_p is each parameter's distance from its prior value (the data set before tuning) in units of
its range (log range for stiffnesses). The prior term keeps the data near typical values where the
three figures do not fix them. Method: a Latin-hypercube sample of the box, then bounded Nelder-Mead
from the best few points, then rounding to the precision a data sheet would give, and a check that
every paper case still runs (static equilibrium exists, no divergence).

    .venv/bin/python tools/tune_defaults.py                 # full search (~1 min), JSON at the end
    .venv/bin/python tools/tune_defaults.py --samples 40 --refine 40   # quicker
    .venv/bin/python tools/tune_defaults.py --params ground_stiffness,counterweight_mass

Progress goes to stderr; the JSON summary (targets, prior, recommended values, model figures before
and after) is the last thing printed on stdout.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time

import numpy as np
from scipy import optimize
from scipy.stats import qmc

from crane_env._io import ArgumentParser
from crane_env.paper import run_metrics, simulate_case
from crane_env.physics.cases import LOAD_PAPER, PaperCase, paper_cases, paper_profile
from crane_env.physics.model import CraneModel, SimulationDiverged
from crane_env.physics.params import MODEL_RANGES, CraneParams

#: Parameters the search may vary: (bounds from the design ranges, docs/model.md section 9, log scale?, rounding step).
TUNABLE = {
    "ground_stiffness": (MODEL_RANGES["ground_stiffness"], True, 0.1e6),
    "counterweight_mass": (MODEL_RANGES["counterweight_mass"], False, 10.0),
    "counterweight_x": (MODEL_RANGES["counterweight_x"], False, 0.01),
    "outrigger_half_span_x": (MODEL_RANGES["outrigger_half_span_x"], False, 0.01),
    "outrigger_half_span_y": (MODEL_RANGES["outrigger_half_span_y"], False, 0.01),
    "chassis_torsional_stiffness": (MODEL_RANGES["chassis_torsional_stiffness"], True, 0.1e7),
}
DEFAULT_PARAMS = ("ground_stiffness", "counterweight_mass", "counterweight_x", "outrigger_half_span_y",
                  "chassis_torsional_stiffness")

#: The paper's Fig. 7 figures: name -> (target, scale of one unit of misfit).
TARGETS = {
    "xi0_min_5e7": (0.00012, 0.0001),
    "xi0_min_1e7": (-0.00279, 0.0003),
    "xi0_amplitude_ratio": (1.36, 0.03),
}
#: The data this project assumed before tuning (typical mid-range values of a 16 t truck crane; see
#: docs/model.md). They are the start and the prior of the search, so that running the script again
#: after its recommendation went into params.py gives the same recommendation.
PRIOR = {
    "ground_stiffness": 15.0e6,
    "counterweight_mass": 3000.0,
    "counterweight_x": -2.0,
    "outrigger_half_span_x": 2.1,
    "outrigger_half_span_y": 2.3,
    "chassis_torsional_stiffness": 3.5e7,
}
C_L_PAIR = (5.0e7, 1.0e7)
FAIL = 1.0e6


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


class Problem:
    """Maps a unit-cube vector z in [0, 1]^n to crane data and the misfit to the paper's Fig. 7."""

    def __init__(self, names, prior: CraneParams, w_prior: float):
        self.names = list(names)
        self.prior = prior
        self.w_prior = w_prior
        self.n_eval = 0
        self.n_infeasible = 0
        self.best = (math.inf, None, None)

    def to_value(self, name, z):
        (lo, hi), logscale, _ = TUNABLE[name]
        z = min(max(float(z), 0.0), 1.0)
        return math.exp(math.log(lo) + z * (math.log(hi) - math.log(lo))) if logscale else lo + z * (hi - lo)

    def to_unit(self, name, v):
        (lo, hi), logscale, _ = TUNABLE[name]
        if logscale:
            return (math.log(v) - math.log(lo)) / (math.log(hi) - math.log(lo))
        return (v - lo) / (hi - lo)

    def params(self, z) -> CraneParams:
        return self.prior.replace(**{n: self.to_value(n, zi) for n, zi in zip(self.names, z, strict=True)})

    def figures(self, params: CraneParams) -> dict:
        """Fig. 7 quantities of the model with these data (slewing at c_L = 5e7 and 1e7)."""
        prof, t_end = paper_profile("slewing")
        out = {}
        for c_L in C_L_PAIR:
            pc = PaperCase("slewing", c_L, LOAD_PAPER, "outriggers", prof, t_end)
            m = run_metrics(pc, simulate_case(pc, params))
            out[c_L] = m
        return {
            "xi0_min_5e7": out[5.0e7]["xi0_min"],
            "xi0_min_1e7": out[1.0e7]["xi0_min"],
            "xi0_amplitude_ratio": out[1.0e7]["xi0_amplitude"] / out[5.0e7]["xi0_amplitude"],
            "xi0_amplitude_5e7": out[5.0e7]["xi0_amplitude"],
            "max_abs_xi4_deg_5e7": out[5.0e7]["max_abs_xi4_deg"],
        }

    def misfit(self, figs: dict) -> float:
        return float(sum(((figs[k] - t) / s) ** 2 for k, (t, s) in TARGETS.items()))

    def prior_term(self, params: CraneParams) -> float:
        z = [self.to_unit(n, getattr(params, n)) - self.to_unit(n, getattr(self.prior, n))
             for n in self.names]
        return self.w_prior * float(np.sum(np.square(z)))

    def feasible(self, params: CraneParams) -> bool:
        """Every other paper case can stand still at its start and end pose (static equilibrium with
        at most one support lifted): the data must describe a crane that does the paper's work."""
        for pc in paper_cases():
            if pc.case == "slewing":
                continue  # simulated in figures()
            model = CraneModel(pc.params(params), supports=pc.supports)
            for t in (0.0, pc.profile.t_end):
                u, _, _ = pc.profile.evaluate(t)
                try:
                    model.static_equilibrium(u)
                except ValueError:
                    return False
        return True

    def __call__(self, z) -> float:
        self.n_eval += 1
        try:
            p = self.params(z)
            J = self.misfit(self.figures(p)) + self.prior_term(p)
            if not self.feasible(p):
                self.n_infeasible += 1
                return FAIL
        except (ValueError, SimulationDiverged):
            return FAIL
        if J < self.best[0]:
            self.best = (J, np.array(z, dtype=float), p)
        return J


def round_params(problem: Problem, params: CraneParams) -> CraneParams:
    ch = {}
    for n in problem.names:
        (lo, hi), _, step = TUNABLE[n]
        v = round(getattr(params, n) / step) * step
        ch[n] = float(min(max(v, lo), hi))
    return params.replace(**ch)


def check_all_cases(params: CraneParams) -> dict:
    """Every paper case must start from a static equilibrium and integrate without divergence."""
    out = {}
    for pc in paper_cases():
        key = f"{pc.case}@{pc.c_L:.3g}"
        try:
            m = run_metrics(pc, simulate_case(pc, params))
            out[key] = {"ok": True, "worst_stability": m["worst_stability"],
                        "max_abs_xi4_deg": round(m["max_abs_xi4_deg"], 4),
                        "min_xi": [round(v, 6) for v in m["min_xi"]]}
        except (ValueError, SimulationDiverged) as e:
            out[key] = {"ok": False, "error": str(e)}
    return out


def main(argv=None) -> int:
    ap = ArgumentParser(
        description="Search the default crane data inside the design ranges (docs/model.md section 9) "
        "toward the paper's Fig. 7 "
        "(slewing, xi0 at c_L = 1e7 and 5e7 Nm/rad) and print the recommended values.")
    ap.add_argument("--params", default=",".join(DEFAULT_PARAMS),
                    help=f"comma-separated parameters to vary (allowed: {', '.join(TUNABLE)}; "
                    "default: %(default)s)")
    ap.add_argument("--samples", type=int, default=160, help="Latin-hypercube samples (default %(default)s)")
    ap.add_argument("--starts", type=int, default=3, help="Nelder-Mead starts from the best samples")
    ap.add_argument("--refine", type=int, default=120, help="function evaluations per Nelder-Mead start")
    ap.add_argument("--w-prior", type=float, default=0.5,
                    help="weight of the pull toward the prior data (default %(default)s)")
    ap.add_argument("--seed", type=int, default=1, help="random seed of the sample (default %(default)s)")
    ap.add_argument("--no-check", action="store_true", help="skip running every paper case at the end")
    args = ap.parse_args(argv)

    names = [s.strip() for s in args.params.split(",") if s.strip()]
    bad = [n for n in names if n not in TUNABLE]
    if bad or not names:
        ap.error(f"--params: unknown {bad}; allowed: {', '.join(TUNABLE)}")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        ap.error(f"--params: {', '.join(twice)} given twice; give each parameter once")
    if args.samples < 1 or args.starts < 0 or args.refine < 0:
        ap.error("--samples must be >= 1, --starts and --refine >= 0")
    if not (math.isfinite(args.w_prior) and args.w_prior >= 0):
        ap.error(f"--w-prior must be a finite number >= 0, got {args.w_prior}")
    if not 0 <= args.seed < 2**32:
        ap.error(f"--seed must be in 0 .. 2**32 - 1, got {args.seed}")

    defaults = CraneParams()
    prior = defaults.replace(**{n: PRIOR[n] for n in names})
    problem = Problem(names, prior, args.w_prior)
    t0 = time.time()
    log("tune_defaults: fitting the paper's Fig. 7 (slewing, 3 t, theta2 = 45 deg) with c_L = 5e7 and 1e7")
    for k, (t, s) in TARGETS.items():
        log(f"  target {k:22s} = {t:+.5g}   (misfit scale {s:g})")
    log("  varying (design-range bounds, docs/model.md section 9; prior = the data assumed before tuning):")
    for n in names:
        (lo, hi), logscale, _ = TUNABLE[n]
        log(f"    {n:30s} [{lo:.4g}, {hi:.4g}]{' log' if logscale else ''}   prior {getattr(prior, n):.4g}"
            f"   params.py default {getattr(defaults, n):.4g}")

    try:
        fig_prior = problem.figures(prior)
    except (ValueError, SimulationDiverged) as e:
        log(f"error: the prior data do not run: {e}")
        return 2
    J_prior = problem.misfit(fig_prior)
    log(f"prior: misfit {J_prior:.3f}  " + ", ".join(f"{k} {v:+.5g}" for k, v in fig_prior.items()))

    # 1. Latin-hypercube sample of the box
    sampler = qmc.LatinHypercube(d=len(names), seed=args.seed)
    Z = sampler.random(args.samples)
    z_prior = np.array([problem.to_unit(n, getattr(prior, n)) for n in names])
    Z = np.vstack([z_prior, Z])
    log(f"step 1: {len(Z)} Latin-hypercube points (plus the prior)")
    scores = np.array([problem(z) for z in Z])
    order = np.argsort(scores)
    log(f"  best sample: J = {scores[order[0]]:.3f} after {problem.n_eval} evaluations "
        f"({problem.n_infeasible} rejected: another case tips over; {time.time() - t0:.1f} s)")

    # 2. bounded Nelder-Mead from the best few points
    results = []
    for i in range(min(args.starts, len(Z))):
        z_start = Z[order[i]]
        if args.refine == 0:
            results.append((scores[order[i]], z_start))
            continue
        r = optimize.minimize(problem, z_start, method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(names),
                              options={"maxfev": args.refine, "xatol": 1e-3, "fatol": 1e-3,
                                       "initial_simplex": _simplex(z_start, 0.08)})
        results.append((float(r.fun), r.x))
        log(f"step 2.{i + 1}: Nelder-Mead from sample #{order[i]}: J = {r.fun:.3f} "
            f"({r.nfev} evaluations, {time.time() - t0:.1f} s)")
    J_best, z_best = min(results, key=lambda x: x[0])

    # 3. round to data-sheet precision and re-evaluate
    tuned = round_params(problem, problem.params(z_best))
    fig_tuned = problem.figures(tuned)
    J_tuned = problem.misfit(fig_tuned)
    log("step 3: recommended values (rounded):")
    for n in names:
        log(f"    {n:30s} {getattr(tuned, n):.6g}   (prior {getattr(prior, n):.6g})")
    same = all(math.isclose(getattr(defaults, n), getattr(tuned, n), rel_tol=1e-9) for n in names)
    log("  params.py defaults " + ("already hold these values" if same else "differ: put these values there"))
    log(f"  misfit {J_tuned:.3f} (prior {J_prior:.3f}); " +
        ", ".join(f"{k} {v:+.5g}" for k, v in fig_tuned.items()))

    checks = None
    if not args.no_check:
        log("step 4: every paper case with the recommended data")
        checks = check_all_cases(tuned)
        for k, v in checks.items():
            log(f"    {k:24s} " + (f"{v['worst_stability']:22s} max|xi4| {v['max_abs_xi4_deg']:.3f} deg"
                                   if v["ok"] else f"FAILED: {v['error']}"))

    summary = {
        "targets": {k: t for k, (t, _) in TARGETS.items()},
        "varied": names,
        "bounds": {n: list(TUNABLE[n][0]) for n in names},
        "w_prior": args.w_prior,
        "evaluations": problem.n_eval,
        "rejected_infeasible": problem.n_infeasible,
        "seconds": round(time.time() - t0, 1),
        "prior": {n: getattr(prior, n) for n in names},
        "recommended": {n: getattr(tuned, n) for n in names},
        "params_py_defaults": {n: getattr(defaults, n) for n in names},
        "params_py_matches_recommendation": all(
            math.isclose(getattr(defaults, n), getattr(tuned, n), rel_tol=1e-9) for n in names),
        "figures_prior": fig_prior,
        "figures_recommended": fig_tuned,
        "misfit_prior": J_prior,
        "misfit_recommended": J_tuned,
        "cases_recommended": checks,
        "unchanged_defaults": {f.name: getattr(defaults, f.name) for f in dataclasses.fields(defaults)
                               if f.name not in names and f.name in MODEL_RANGES},
    }
    print(json.dumps(summary, indent=2))
    return 0


def _simplex(z0, step):
    z0 = np.asarray(z0, dtype=float)
    pts = [z0]
    for i in range(len(z0)):
        z = z0.copy()
        z[i] = z[i] + step if z[i] + step <= 1.0 else z[i] - step
        pts.append(z)
    return np.array(pts)


if __name__ == "__main__":
    sys.exit(main())

