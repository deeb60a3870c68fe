"""Where a control period goes: compiled micro-kernels of each part of one crane's step, timed over
many calls on states recorded from a real episode.

    python benchmarks/profile_period.py --json

Each part runs inside one compiled loop over ``--calls`` calls (no Python in between), cycling
through the states of a recorded ``TruckCrane/Slew-v0`` episode (random actions, seed 0), and its
result is summed so that nothing is optimised away. Parts (nanoseconds per call, median of
``--repeats``):

* ``mass_matrix_and_forces``: the kernel generated from the crane's declaration (its kinematics,
  Kane's sums, the map to the five coordinates through G, the support forces and the frame twist);
* ``solve_spd5``: the 5x5 LDL^T solve alone;
* ``accelerations``: one evaluation of the equations of motion (the two above);
* ``period_evaluations``: the ``4 n_sub`` evaluations of one period alone, at the very stage
  states and operating values the integrator hands to them (recorded by :func:`_record_stages`),
  compiled with numba's reference counting of arrays (as the other parts above);
* ``period_evaluations_norc``: the same compiled without it (``integrators.NO_REFCOUNT``, as the
  integrator is);
* ``diagnostics``: the diagnostics of one period alone (ground deflections, minima, maxima and lifted
  supports at the ``n_sub`` substep ends, the support forces at the end), on recorded substep ends;
* ``step_period``: one control period (``n_sub`` RK4 substeps of 4 evaluations, the operating values
  at the stage times, diagnostics); minus ``period_evaluations_norc``, the integrator's own work;
* ``step_period_refcounted``: the same source compiled with numba's reference counting;
* ``actuators``: ``actuate`` + ``advance_operating``;
* ``observation``: ``observe`` (42 entries, capacity lookup);
* ``reward``: two progress potentials and the goal test;
* ``crane_step``: the whole compiled step of the environments.

The kernels are compiled here without caching (``cache=False``), so nothing stale is timed; the
first call of each compiles it. Timings on a shared machine are noisy: medians are printed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import types

import numpy as np
from numba import njit

from crane_env.envs import core as C
from crane_env.physics import equations as eq
from crane_env.physics import integrators as it


@njit(cache=False)
def _mass_forces(XS, US, P, calls, M, f):
    acc = 0.0
    n = XS.shape[0]
    for c in range(calls):
        r = c % n
        eq.mass_matrix_and_forces(XS[r, :5], XS[r, 5:], US[r, 0:6], US[r, 6:12], US[r, 12:18], P, M, f)
        acc += M[4, 4] + f[0]
    return acc


@njit(cache=False)
def _solve(MS, FS, calls, out):
    acc = 0.0
    n = MS.shape[0]
    for c in range(calls):
        r = c % n
        eq.solve_spd5(MS[r], FS[r], out)
        acc += out[0]
    return acc


@njit(cache=False)
def _accel(XS, US, P, calls, M, f, qdd):
    acc = 0.0
    n = XS.shape[0]
    for c in range(calls):
        r = c % n
        eq.accelerations(XS[r, :5], XS[r, 5:], US[r, 0:6], US[r, 6:12], US[r, 12:18], P, M, f, qdd)
        acc += qdd[0]
    return acc


@njit(cache=False)
def _period(XP, UP, UDP, UDDP, P, h, n_sub, calls, work, diag):
    acc = 0.0
    n = XP.shape[0]
    x = np.empty(10)
    for c in range(calls):
        r = c % n
        x[:] = XP[r]
        it.step_period(x, UP[r], UDP[r], UDDP[r], P, h, n_sub, work, diag)
        acc += x[0]
    return acc


@njit(cache=False)
def _record_stages(XP, UP, UDP, UDDP, P, h, n_sub, XT, UT, XE):
    """The inputs of every evaluation of every period (stage state XT, operating values UT, one row
    per evaluation) and the state at every substep end (XE), integrating as ``integrators.rk4_lanes``
    does (``profile`` checks that the states are the same to the last bit)."""
    U = np.empty((2 * n_sub + 1, it.TABLE_COLS))
    M = np.empty((5, 5))
    f = np.empty(5)
    qdd = np.empty(5)
    K = np.empty((4, 10))
    xt = np.empty(10)
    x = np.empty(10)
    e = 0
    for r in range(XP.shape[0]):
        it.constant_acceleration_table(UP[r], UDP[r], UDDP[r], h, n_sub, U)
        x[:] = XP[r]
        for k in range(n_sub):
            for st in range(4):
                if st == 0:
                    for i in range(10):
                        xt[i] = x[i]
                else:
                    c = h if st == 3 else 0.5 * h
                    for i in range(10):
                        xt[i] = x[i] + c * K[st - 1, i]
                row = 2 * k + (0 if st == 0 else (2 if st == 3 else 1))
                XT[e] = xt
                UT[e] = U[row]
                e += 1
                eq.accelerations(xt[:5], xt[5:], U[row, 0:6], U[row, 6:12], U[row, 12:18], P, M, f, qdd)
                for i in range(5):
                    K[st, i] = xt[5 + i]
                    K[st, 5 + i] = qdd[i]
            for i in range(10):
                x[i] += h / 6.0 * (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i])
            XE[r * n_sub + k] = x


@njit(cache=False)
def _period_evals(XT, UT, P, n_eval, calls, M, f, qdd):
    acc = 0.0
    n = XT.shape[0] // n_eval
    for c in range(calls):
        r = c % n
        for e in range(r * n_eval, (r + 1) * n_eval):
            eq.accelerations(XT[e, :5], XT[e, 5:], UT[e, 0:6], UT[e, 6:12], UT[e, 12:18], P, M, f, qdd)
            acc += qdd[0]
    return acc


_period_evals_norc = njit(cache=False, **it.NO_REFCOUNT)(_period_evals.py_func)


def _refcounted(fn, name, **callees):
    """``fn``'s source compiled again with reference counting, its callees replaced by ``callees``."""
    py = fn.py_func
    g = dict(py.__globals__, **callees)
    return njit(cache=False, error_model="numpy")(types.FunctionType(py.__code__, g, name, py.__defaults__))


step_period_rc = _refcounted(it.step_period, "step_period_rc")


@njit(cache=False)
def _period_rc(XP, UP, UDP, UDDP, P, h, n_sub, calls, work, diag):
    acc = 0.0
    n = XP.shape[0]
    x = np.empty(10)
    for c in range(calls):
        r = c % n
        x[:] = XP[r]
        step_period_rc(x, UP[r], UDP[r], UDDP[r], P, h, n_sub, work, diag)
        acc += x[0]
    return acc


@njit(cache=False)
def _diagnostics(XE, P, n_sub, calls, xi, F, diag):
    acc = 0.0
    n = XE.shape[0] // n_sub
    for c in range(calls):
        r = c % n
        for i in range(4):
            diag[it.D_MIN_XI + i] = np.inf
        diag[it.D_MAX_TILT] = 0.0
        diag[it.D_LIFTED] = 0.0
        for k in range(r * n_sub, (r + 1) * n_sub):
            x = XE[k]
            eq.ground_deflection(x[:5], P, xi)
            lifted = 0
            for i in range(4):
                if xi[i] < diag[it.D_MIN_XI + i]:
                    diag[it.D_MIN_XI + i] = xi[i]
                if xi[i] <= 0.0:
                    lifted += 1
            if lifted > diag[it.D_LIFTED]:
                diag[it.D_LIFTED] = lifted
            if abs(x[4]) > diag[it.D_MAX_TILT]:
                diag[it.D_MAX_TILT] = abs(x[4])
        x = XE[(r + 1) * n_sub - 1]
        eq.support_forces(x[:5], x[5:], P, F)
        for i in range(4):
            diag[it.D_FORCE + i] = F[i]
        acc += diag[it.D_MIN_XI] + diag[it.D_FORCE]
    return acc


@njit(cache=False)
def _actuators(UP, UDP, AP, cfg, calls):
    acc = 0.0
    n = UP.shape[0]
    u = np.empty(6)
    ud = np.empty(6)
    udd = np.empty(6)
    for c in range(calls):
        r = c % n
        u[:] = UP[r]
        ud[:] = UDP[r]
        C.actuate(u, ud, AP[r], cfg, udd)
        C.advance_operating(u, ud, udd, cfg)
        acc += u[0] + ud[1]
    return acc


@njit(cache=False)
def _observation(XP, UP, UDP, ep, P, cfg, cap, chart, forces, obs, calls):
    acc = 0.0
    n = XP.shape[0]
    for c in range(calls):
        r = c % n
        C.observe(XP[r], UP[r], UDP[r], ep, P, cfg, cap, chart, forces, obs)
        acc += obs[3]
    return acc


@njit(cache=False)
def _reward(UP, UDP, ep, P, cfg, calls):
    acc = 0.0
    n = UP.shape[0]
    for c in range(calls):
        r = c % n
        acc += C.potential(UP[r], ep, P, cfg) - C.potential(UP[(r + 1) % n], ep, P, cfg)
        if C.at_goal(UP[r], UDP[r], ep, P, cfg):
            acc += 1.0
    return acc


@njit(cache=False)
def _crane_step(XP, UP, UDP, AP, EP0, P, cfg, cap, chart, calls, work, diag, obs, out):
    acc = 0.0
    n = XP.shape[0]
    x = np.empty(10)
    u = np.empty(6)
    ud = np.empty(6)
    ep = np.empty(EP0.shape[0])
    for c in range(calls):
        r = c % n
        x[:] = XP[r]
        u[:] = UP[r]
        ud[:] = UDP[r]
        ep[:] = EP0
        C.crane_step(x, u, ud, AP[r], ep, P, cfg, cap, chart, work, diag, obs, out)
        acc += out[0]
    return acc


def record(periods: int, seed: int = 0):
    """States of one episode of TruckCrane/Slew-v0 under random actions, at every control period and
    at every RK4 stage time (rows of the stage table)."""
    from crane_env.envs.crane import TruckCraneEnv

    env = TruckCraneEnv()
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    acts = rng.uniform(-1, 1, size=(periods, 4))
    XP, UP, UDP, UDDP, AP = [], [], [], [], []
    eng = env.engine
    for a in acts:
        XP.append(eng.X[0].copy())
        UP.append(eng.U[0].copy())
        UDP.append(eng.UD[0].copy())
        AP.append(a)
        udd = np.empty(6)
        C.actuate(eng.U[0].copy(), eng.UD[0].copy(), a, env.setup.cfg, udd)
        UDDP.append(udd)
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            break
    XP, UP, UDP, UDDP, AP = (np.array(v) for v in (XP, UP, UDP, UDDP, AP))
    n_sub = env.substeps_per_period
    h = env.config.dt / n_sub
    # states at stage times: the period's start state with the stage table's operating values
    U = np.empty((2 * n_sub + 1, it.TABLE_COLS))
    XS, US = [], []
    for r in range(len(XP)):
        it.constant_acceleration_table(UP[r], UDP[r], UDDP[r], h, n_sub, U)
        for row in range(0, 2 * n_sub + 1, 3):
            XS.append(XP[r])
            US.append(U[row].copy())
    return env, dict(XP=XP, UP=UP, UDP=UDP, UDDP=UDDP, AP=AP, XS=np.array(XS), US=np.array(US), n_sub=n_sub, h=h)


def profile(calls: int, repeats: int, periods: int) -> dict:
    env, d = record(periods)
    P = env.engine.P[0].copy()
    cfg, cap, chart = env.setup.cfg, env.setup.cap, env.setup.chart_array
    ep = env.engine.EP[0].copy()
    XS, US = d["XS"], d["US"]
    M = np.empty((5, 5))
    f = np.empty(5)
    qdd = np.empty(5)
    # matrices for the solve
    MS = np.empty((len(XS), 5, 5))
    FS = np.empty((len(XS), 5))
    for r in range(len(XS)):
        eq.mass_matrix_and_forces(XS[r, :5], XS[r, 5:], US[r, 0:6], US[r, 6:12], US[r, 12:18], P, M, f)
        MS[r], FS[r] = M, f
    work = it.make_work()
    diag = np.zeros(it.DIAG_SIZE)
    obs = np.zeros(env.setup.observation_size, dtype=np.float32)
    out = np.zeros(C.O_SIZE)
    forces = np.ones(4) * 1e4
    n_period = max(1, calls // (4 * d["n_sub"]))
    n_sub, h = d["n_sub"], d["h"]
    n_eval = 4 * n_sub
    XT = np.empty((len(d["XP"]) * n_eval, 10))
    UT = np.empty((len(d["XP"]) * n_eval, it.TABLE_COLS))
    XE = np.empty((len(d["XP"]) * n_sub, 10))
    _record_stages(d["XP"], d["UP"], d["UDP"], d["UDDP"], P, h, n_sub, XT, UT, XE)
    for r in range(len(d["XP"])):  # what is timed is what the integrator computes, to the last bit
        x_new, x_rc, diag_rc = d["XP"][r].copy(), d["XP"][r].copy(), np.zeros(it.DIAG_SIZE)
        it.step_period(x_new, d["UP"][r], d["UDP"][r], d["UDDP"][r], P, h, n_sub, work, diag)
        step_period_rc(x_rc, d["UP"][r], d["UDP"][r], d["UDDP"][r], P, h, n_sub, it.make_work(), diag_rc)
        if not (np.array_equal(x_new, XE[(r + 1) * n_sub - 1]) and np.array_equal(x_new, x_rc)
                and np.array_equal(diag, diag_rc)):
            raise RuntimeError(f"period {r}: step_period, its refcounted compile and _record_stages disagree")
    parts = {
        "mass_matrix_and_forces": (lambda k: _mass_forces(XS, US, P, k, M, f), calls),
        "solve_spd5": (lambda k: _solve(MS, FS, k, np.empty(5)), calls),
        "accelerations": (lambda k: _accel(XS, US, P, k, M, f, qdd), calls),
        "period_evaluations": (lambda k: _period_evals(XT, UT, P, n_eval, k, M, f, qdd), n_period),
        "period_evaluations_norc": (lambda k: _period_evals_norc(XT, UT, P, n_eval, k, M, f, qdd),
                                    n_period),
        "diagnostics": (lambda k: _diagnostics(XE, P, n_sub, k, np.empty(4), np.empty(4), diag), n_period),
        "step_period": (lambda k: _period(d["XP"], d["UP"], d["UDP"], d["UDDP"], P, d["h"], d["n_sub"], k, work,
                                          diag), n_period),
        "step_period_refcounted": (lambda k: _period_rc(d["XP"], d["UP"], d["UDP"], d["UDDP"], P, d["h"], d["n_sub"], k,
                                                        work, diag), n_period),
        "actuators": (lambda k: _actuators(d["UP"], d["UDP"], d["AP"], cfg, k), calls),
        "observation": (lambda k: _observation(d["XP"], d["UP"], d["UDP"], ep, P, cfg, cap, chart, forces, obs, k),
                        calls),
        "reward": (lambda k: _reward(d["UP"], d["UDP"], ep, P, cfg, k), calls),
        "crane_step": (lambda k: _crane_step(d["XP"], d["UP"], d["UDP"], d["AP"], ep, P, cfg, cap, chart, k, work, diag,
                                             obs, out), n_period),
    }
    for fn, _ in parts.values():  # compile
        fn(10)
    times: dict[str, list[float]] = {k: [] for k in parts}
    for _ in range(repeats):  # interleaved: every part once per round
        for name, (fn, k) in parts.items():
            t0 = time.perf_counter()
            fn(k)
            times[name].append((time.perf_counter() - t0) / k * 1e9)
    res = {name: round(statistics.median(v), 1) for name, v in times.items()}
    spread = {name: [round(min(v), 1), round(max(v), 1)] for name, v in times.items()}
    return {"ns_per_call": res, "ns_range": spread, "substeps_per_period": d["n_sub"],
            "rhs_per_period": 4 * d["n_sub"], "states": len(XS)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--calls", type=int, default=200000, help="calls per timing of a part")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--periods", type=int, default=300, help="control periods of the recorded episode")
    a = ap.parse_args(argv)
    if a.calls < 100 or a.repeats < 1 or a.periods < 2:
        ap.error("--calls must be >= 100, --repeats >= 1, --periods >= 2")
    r = profile(a.calls, a.repeats, a.periods)
    if a.json:
        print(json.dumps(r))
        return 0
    ns = r["ns_per_call"]
    period = ns["crane_step"]
    print(f"one control period ({r['substeps_per_period']} substeps, {r['rhs_per_period']} evaluations): "
          f"{period / 1e3:.1f} us")
    for name, v in ns.items():
        lo, hi = r["ns_range"][name]
        print(f"  {name:24s} {v:9.1f} ns  ({lo:.0f}-{hi:.0f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
