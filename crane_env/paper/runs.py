"""Running the paper's cases on the model, their figures of merit, and the comparison with the
paper's figures."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..physics.cases import PaperCase, paper_cases
from ..physics.model import CraneModel, SimulationDiverged, SimulationResult
from ..physics.params import CraneParams
from ..physics.profiles import Hold, OperatingProfile
from .cases import C_L_EQUAL, PAPER_FIGURES, PaperFigure


def operation_start(profile: OperatingProfile) -> float:
    """Time [s] at which the first operating value starts to move (0 if none has a ramp)."""
    starts = [c.t_start for c in profile.components() if not isinstance(c, Hold) and c.distance > 0]
    return min(starts) if starts else 0.0


def simulate_case(pc: PaperCase, base: CraneParams | None = None, contact: str = "unilateral",
                  c_L: float | None = None) -> SimulationResult:
    """Run one paper case with crane data ``base`` (default: the default crane)."""
    params = pc.params(base)
    if c_L is not None:
        params = params.replace(bearing_rigidity=float(c_L))
    model = CraneModel(params, supports=pc.supports, contact=contact)
    return model.simulate(pc.profile, pc.t_end)


def run_metrics(pc: PaperCase, res: SimulationResult) -> dict:
    """The figures of merit of one run, as plain JSON-able values."""
    after = res.t >= operation_start(pc.profile)
    xi0 = res.xi[after, 0]
    s = res.summary()
    return {
        "case": pc.case,
        "c_L": pc.c_L,
        "load_mass": pc.load_mass,
        "supports": pc.supports,
        "t_end": round(float(res.t[-1]), 6),
        "max_abs_xi4_deg": float(np.degrees(np.max(np.abs(res.xi4)))),
        "xi4_start_deg": float(np.degrees(res.xi4[0])),
        "xi4_swing_deg": float(np.degrees(np.ptp(res.xi4[after]))),
        "min_xi": [float(v) for v in s.min_xi],
        "xi0_min": float(s.min_xi[0]),
        "xi0_amplitude": float(np.ptp(xi0)),
        "worst_stability": s.worst,
        "first_time_worst": s.first_time,
        "min_force": [float(v) for v in s.min_force],
        "max_force": [float(v) for v in s.max_force],
    }


def static_tilt_deg(pc: PaperCase, base: CraneParams | None = None, t: float = 0.0) -> float:
    """Static bearing tilt [deg] at the case's pose at time t (operating values frozen)."""
    model = CraneModel(pc.params(base), supports=pc.supports)
    u, _, _ = pc.profile.evaluate(t)
    return float(np.degrees(model.static_equilibrium(u)[4]))


def c_L_to_match(pc: PaperCase, target_deg: float, base: CraneParams | None = None,
                 bounds=(0.5e7, 5.0e7)) -> float | None:
    """c_L [N m/rad] in the paper's range at which this case's max |xi4| equals ``target_deg``.

    None when the target lies outside what the paper's range of c_L gives (max |xi4| falls
    monotonically with c_L).
    """
    from scipy.optimize import brentq

    def f(log_c):
        res = simulate_case(pc, base, c_L=math.exp(log_c))
        return float(np.degrees(np.max(np.abs(res.xi4)))) - target_deg

    lo, hi = math.log(bounds[0]), math.log(bounds[1])
    try:
        f_lo, f_hi = f(lo), f(hi)
    except (ValueError, SimulationDiverged):
        return None
    if f_lo * f_hi > 0:
        return None
    return float(math.exp(brentq(f, lo, hi, xtol=2e-3)))


@dataclass
class Run:
    """One case run: its definition, time histories and figures of merit."""

    pc: PaperCase
    res: SimulationResult
    metrics: dict


def run_all(base: CraneParams | None = None, progress=None, match: bool = True) -> list[Run]:
    """Run every paper case; add the comparisons with the paper to each run's metrics.

    ``progress``: optional callable(str) called before each simulation step (for a progress bar).
    ``match``: also search the c_L at which the model reaches the paper's xi4 figures.
    """
    tick = progress or (lambda _msg: None)
    runs = []
    for pc in paper_cases():
        tick(f"{pc.case} c_L={pc.c_L:.2g}")
        res = simulate_case(pc, base)
        runs.append(Run(pc, res, run_metrics(pc, res)))
    slew_eq = _find(runs, "slewing", C_L_EQUAL)
    for r in runs:
        m = r.metrics
        m["xi4_ratio_to_slewing"] = (m["max_abs_xi4_deg"] / slew_eq.metrics["max_abs_xi4_deg"]
                                     if r.pc.c_L == C_L_EQUAL else None)
        m["c_L_to_match_paper"] = None
    s1, s5 = _find(runs, "slewing", 1.0e7), _find(runs, "slewing", 5.0e7)
    s1.metrics["xi0_amplitude_ratio"] = s1.metrics["xi0_amplitude"] / s5.metrics["xi0_amplitude"]
    for fig in PAPER_FIGURES:
        if fig.quantity == "max_abs_xi4_deg" and fig.relation == "=" and match:
            r = _find(runs, fig.case, C_L_EQUAL)
            tick(f"{fig.case}: c_L for {fig.value} deg")
            r.metrics["c_L_to_match_paper"] = c_L_to_match(r.pc, fig.value, base)
    for r in runs:
        figs = [compare(f, runs) for f in PAPER_FIGURES if _attached_to(f, r)]
        r.metrics["paper"] = figs or None
    return runs


def _find(runs: Sequence[Run], case: str, c_L: float) -> Run:
    for r in runs:
        if r.pc.case == case and math.isclose(r.pc.c_L, c_L, rel_tol=1e-9):
            return r
    raise ValueError(f"no run of case {case!r} at c_L = {c_L:.3g} N m/rad")


def _attached_to(fig: PaperFigure, r: Run) -> bool:
    if fig.case != r.pc.case:
        return False
    if fig.relation == "trend":
        return math.isclose(r.pc.c_L, min(c.c_L for c in paper_cases() if c.case == fig.case))
    c_L = fig.c_L if fig.c_L is not None else C_L_EQUAL
    return math.isclose(r.pc.c_L, c_L, rel_tol=1e-9)


def compare(fig: PaperFigure, runs: Sequence[Run]) -> dict:
    """The paper's figure beside the model's value, with a verdict."""
    out = {"key": fig.key, "figure": fig.figure, "quantity": fig.quantity, "relation": fig.relation,
           "value": fig.value, "unit": fig.unit, "text": fig.text}
    if fig.relation == "trend":
        rs = sorted((r for r in runs if r.pc.case == fig.case), key=lambda r: r.pc.c_L)
        vals = [r.metrics[fig.quantity] for r in rs]
        out["model"] = {f"{r.pc.c_L:.3g}": v for r, v in zip(rs, vals, strict=True)}
        ok = all(a > b for a, b in zip(vals, vals[1:], strict=False))
        out["verdict"] = "matched" if ok else "not matched"
        return out
    c_L = fig.c_L if fig.c_L is not None else C_L_EQUAL
    model = _find(runs, fig.case, c_L).metrics[fig.quantity]
    out["model"] = model
    if fig.relation == "<":
        out["verdict"] = "matched" if model < fig.value else "not matched"
        return out
    tol = fig.tol * abs(fig.value) if fig.rel else fig.tol
    if abs(model - fig.value) <= tol:
        out["verdict"] = "matched"
    elif fig.quantity == "xi0_min" and (model > 0) == (fig.value > 0):
        out["verdict"] = "same sign (contact / lift-off), not within tolerance"
    else:
        out["verdict"] = "not matched"
    out["tolerance"] = tol
    return out


