"""Where a control period goes: compiled micro-kernels of each part of one crane's step, timed over
many calls on states recorded from a real episode.

    python benchmarks/profile_period.py --json

Each part runs inside one compiled loop over ``--calls`` calls (no Python in between), cycling
through the states of a recorded ``TruckCrane/Slew-v0`` episode (random actions, seed 0), and its
result is summed so that nothing is optimised away. Parts (nanoseconds per call, median of
``--repeats``):

* ``kinematics``: ``upper_kinematics`` (rotations, body positions, velocities, bias accelerations);
* ``kin+assembly``: the above plus ``upper_generalized4`` (Kane sums of the upper assembly);
* ``mass_matrix_and_forces``: the above plus the map to the five coordinates through G, the
  support forces (contact) and the frame twist;
* ``solve_spd5``: the 5x5 Cholesky solve alone;
* ``accelerations``: one evaluation of the equations of motion (the two above);
* ``step_period``: one control period (``n_sub`` RK4 substeps of 4 evaluations, the stage table,
  diagnostics);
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

import numpy as np
from numba import njit

from crane_env.envs import core as C
from crane_env.physics import equations as eq
from crane_env.physics import integrators as it


@njit(cache=False)
def _kin(XS, US, P, calls, scratch):
    pos, vel, omg, ab, alb, ax, Vs, My, fy = scratch
    acc = 0.0
    n = XS.shape[0]
    for c in range(calls):
        r = c % n
        eq.upper_kinematics(XS[r, :5], XS[r, 5:], US[r, 0:6], US[r, 6:12], US[r, 12:18], P, pos, vel, omg, ab,
                            alb, ax)
        acc += ab[4, 2]
    return acc


@njit(cache=False)
def _kin_assembly(XS, US, P, calls, scratch):
    pos, vel, omg, ab, alb, ax, Vs, My, fy = scratch
    acc = 0.0
    n = XS.shape[0]
    for c in range(calls):
        r = c % n
        eq.upper_kinematics(XS[r, :5], XS[r, 5:], US[r, 0:6], US[r, 6:12], US[r, 12:18], P, pos, vel, omg, ab,
                            alb, ax)
        eq.upper_generalized4(P, pos, omg, ab, alb, ax, My, fy)
        acc += My[3, 3] + fy[3]
    return acc


@njit(cache=False)
def _mass_forces(XS, US, P, calls, scratch, M, f):
    acc = 0.0
    n = XS.shape[0]
    for c in range(calls):
        r = c % n
        eq.mass_matrix_and_forces(XS[r, :5], XS[r, 5:], US[r, 0:6], US[r, 6:12], US[r, 12:18], P, M, f, scratch)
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
def _accel(XS, US, P, calls, scratch, M, f, qdd):
    acc = 0.0
    n = XS.shape[0]
    for c in range(calls):
        r = c % n
        eq.accelerations(XS[r, :5], XS[r, 5:], US[r, 0:6], US[r, 6:12], US[r, 12:18], P, scratch, M, f, qdd)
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
def _observation(XP, UP, UDP, ep, P, cfg, cap, forces, obs, calls):
    acc = 0.0
    n = XP.shape[0]
    for c in range(calls):
        r = c % n
        C.observe(XP[r], UP[r], UDP[r], ep, P, cfg, cap, forces, obs)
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
def _crane_step(XP, UP, UDP, AP, EP0, P, cfg, cap, calls, work, diag, obs, out):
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
        C.crane_step(x, u, ud, AP[r], ep, P, cfg, cap, work, diag, obs, out)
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
    for a in acts:
        XP.append(env._x[0].copy())
        UP.append(env._u[0].copy())
        UDP.append(env._ud[0].copy())
        AP.append(a)
        udd = np.empty(6)
        C.actuate(env._u[0].copy(), env._ud[0].copy(), a, env._cfg, udd)
        UDDP.append(udd)
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            break
    XP, UP, UDP, UDDP, AP = (np.array(v) for v in (XP, UP, UDP, UDDP, AP))
    n_sub = int(env._ep[0, C.EP_NSUB])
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
    P = env._P[0].copy()
    cfg, cap = env._cfg, env._cap
    ep = env._ep[0].copy()
    XS, US = d["XS"], d["US"]
    scratch = eq.make_scratch()
    M = np.empty((5, 5))
    f = np.empty(5)
    qdd = np.empty(5)
    # matrices for the solve
    MS = np.empty((len(XS), 5, 5))
    FS = np.empty((len(XS), 5))
    for r in range(len(XS)):
        eq.mass_matrix_and_forces(XS[r, :5], XS[r, 5:], US[r, 0:6], US[r, 6:12], US[r, 12:18], P, M, f, scratch)
        MS[r], FS[r] = M, f
    work = it.make_work(d["n_sub"])
    diag = np.zeros(it.DIAG_SIZE)
    obs = np.zeros(C.OBS_SIZE, dtype=np.float32)
    out = np.zeros(C.O_SIZE)
    forces = np.ones(4) * 1e4
    n_period = max(1, calls // (4 * d["n_sub"]))
    parts = {
        "kinematics": (lambda k: _kin(XS, US, P, k, scratch), calls),
        "kin+assembly": (lambda k: _kin_assembly(XS, US, P, k, scratch), calls),
        "mass_matrix_and_forces": (lambda k: _mass_forces(XS, US, P, k, scratch, M, f), calls),
        "solve_spd5": (lambda k: _solve(MS, FS, k, np.empty(5)), calls),
        "accelerations": (lambda k: _accel(XS, US, P, k, scratch, M, f, qdd), calls),
        "step_period": (lambda k: _period(d["XP"], d["UP"], d["UDP"], d["UDDP"], P, d["h"], d["n_sub"], k, work,
                                          diag), n_period),
        "actuators": (lambda k: _actuators(d["UP"], d["UDP"], d["AP"], cfg, k), calls),
        "observation": (lambda k: _observation(d["XP"], d["UP"], d["UDP"], ep, P, cfg, cap, forces, obs, k), calls),
        "reward": (lambda k: _reward(d["UP"], d["UDP"], ep, P, cfg, k), calls),
        "crane_step": (lambda k: _crane_step(d["XP"], d["UP"], d["UDP"], d["AP"], ep, P, cfg, cap, k, work, diag,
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
