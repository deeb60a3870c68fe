"""Compiled kernels of the crane environments: actuators, one control period, rewards, observations.

One crane's step is :func:`crane_step`; the single environment calls it once, the batched
environment in a ``prange`` loop (:func:`step_many`), or, for large batches, in blocks of cranes whose
periods are integrated together (:func:`step_many_blocks`, :mod:`crane_env.physics.batch`: the same
operations crane by crane). All therefore produce the same transitions bit for bit. Everything
physical is a call into :mod:`crane_env.physics`: the period's integration
(:func:`~crane_env.physics.integrators.step_period`), kinematics (radius, hook height), the
capacity lookup; nothing mechanical is derived here.

Per-crane data live in flat float64 arrays so that a batch is a 2-D array with one row per crane:

* ``x`` (10): the physics state (d0..d3, xi4 and their rates);
* ``u``, ``ud`` (6): operating values theta1, theta2, eta1, eta2, eta3, eta4 and their rates;
* ``ep`` (``EP_SIZE``): the episode record (goal, task, counters, minimum xi so far), layout below;
* ``P`` (``P_SIZE``): the crane's parameter vector (:mod:`crane_env.physics.equations`);

the batched environment keeps them, with the diagnostics, step output and work array, side by side in
one row per crane of one array (layout ``S_*``).

The environment-wide constants (control period, actuator limits, reward weights, tolerances) are one
float64 vector ``cfg`` (layout ``C_*`` below), built by :func:`crane_env.envs.config.EnvConfig.vector`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import get_thread_id, njit, prange

from crane_env.physics import batch as BT
from crane_env.physics import equations as eq
from crane_env.physics.capacity import capacity_lookup
from crane_env.physics.integrators import D_FORCE, D_LIFTED, D_MAX_TILT, D_MIN_XI, DIAG_SIZE, OK, step_period, work_size
from crane_env.physics.kinematics import hook_height, radius
from crane_env.physics.layout import Layout

# ------------------------------------------------------------------------------------------------
# cfg layout
# ------------------------------------------------------------------------------------------------
CFG_LAYOUT = Layout("cfg")
C_DT = CFG_LAYOUT.field()  # control period [s]
C_VMAX = CFG_LAYOUT.field(4)  # 4 rate limits (theta1, theta2 [rad/s], eta1, eta2 [m/s])
C_AMAX = CFG_LAYOUT.field(4)  # 4 acceleration limits
C_LO = CFG_LAYOUT.field(4)  # 4 lower position limits (theta1: -inf)
C_HI = CFG_LAYOUT.field(4)  # 4 upper position limits (theta1: +inf)
C_W_TIME = CFG_LAYOUT.field()  # reward weights
C_W_PROG = CFG_LAYOUT.field()
C_W_COND = CFG_LAYOUT.field()
C_W_TIP = CFG_LAYOUT.field()
C_W_SUCC = CFG_LAYOUT.field()
C_TOL_TH = CFG_LAYOUT.field()  # success tolerances: slew angle [rad], radius [m], hook height [m]
C_TOL_R = CFG_LAYOUT.field()
C_TOL_H = CFG_LAYOUT.field()
C_TOL_RATE = CFG_LAYOUT.field()  # "stopped": every |rate| <= C_TOL_RATE * its limit
C_MAX_STEPS = CFG_LAYOUT.field()  # time limit in control periods
C_PHI = CFG_LAYOUT.field(3)  # 3 potential scales (theta1 [rad/s], radius [m/s], height [m/s])
C_DEADBAND = CFG_LAYOUT.field()  # command deadband (fraction of full stick)
C_SIZE = CFG_LAYOUT.seal(globals(), "C_")

# ------------------------------------------------------------------------------------------------
# episode record layout
# ------------------------------------------------------------------------------------------------
EP_LAYOUT = Layout("episode")
EP_GOAL_TH = EP_LAYOUT.field()  # goal slew angle [rad] (absolute, not wrapped)
EP_GOAL_R = EP_LAYOUT.field()  # goal radius [m]
EP_GOAL_H = EP_LAYOUT.field()  # goal hook height [m]
EP_TASK_TH = EP_LAYOUT.field()  # the task as set: goal minus start, slew angle [rad]
EP_TASK_R = EP_LAYOUT.field()  # radius [m]
EP_TASK_H = EP_LAYOUT.field()  # hook height [m]
EP_LOAD = EP_LAYOUT.field()  # load mass [kg]
EP_WEIGHT = EP_LAYOUT.field()  # total weight of crane and load [N]
EP_STEP = EP_LAYOUT.field()  # control periods since reset
EP_MINXI = EP_LAYOUT.field(4)  # 4: minimum xi0..xi3 since reset [m]
EP_WORST = EP_LAYOUT.field()  # worst stability class since reset
EP_MAXTILT = EP_LAYOUT.field()  # max |xi4| since reset [rad]
EP_NSUB = EP_LAYOUT.field()  # RK4 substeps per control period of this crane (CraneModel's automatic substep)
EP_SIZE = EP_LAYOUT.seal(globals(), "EP_")

# ------------------------------------------------------------------------------------------------
# step output layout (float64, one row per crane)
# ------------------------------------------------------------------------------------------------
OUT_LAYOUT = Layout("step output")
O_REWARD = OUT_LAYOUT.field()
O_R_TIME = OUT_LAYOUT.field()
O_R_PROG = OUT_LAYOUT.field()
O_R_STAB = OUT_LAYOUT.field()
O_R_SUCC = OUT_LAYOUT.field()
O_CLASS = OUT_LAYOUT.field()  # stability class of this period (0, 1, 2)
O_TERM = OUT_LAYOUT.field()
O_TRUNC = OUT_LAYOUT.field()
O_SUCCESS = OUT_LAYOUT.field()
O_DIVERGED = OUT_LAYOUT.field()  # 1.0 when step_period failed (treated as tip-over)
O_SIZE = OUT_LAYOUT.seal(globals(), "O_")

# ------------------------------------------------------------------------------------------------
# observation layout and scales (see TruckCraneEnv's docstring)
# ------------------------------------------------------------------------------------------------
XI_SCALE = 0.005  # m
TILT_SCALE = 0.02  # rad
XI_RATE_SCALE = 0.05  # m/s
TILT_RATE_SCALE = 0.1  # rad/s
LENGTH_SCALE = 10.0  # m
LOAD_SCALE = 10000.0  # kg
OBS_CLIP = 100.0
#: the fine entries (goal errors in tolerances, rates in "stopped" thresholds) are clipped to +-FINE_CLIP
FINE_CLIP = 10.0
OBS_LAYOUT = Layout("observation")
OB_XI = OBS_LAYOUT.field(5)  # 4 xi0..xi3 / XI_SCALE, then xi4 / TILT_SCALE
OB_XI_RATE = OBS_LAYOUT.field(5)  # 4 dxi/dt / XI_RATE_SCALE, then dxi4/dt / TILT_RATE_SCALE
OB_FORCE = OBS_LAYOUT.field(4)  # 4 support forces / (W / 4)
OB_SIN_TH1 = OBS_LAYOUT.field()
OB_COS_TH1 = OBS_LAYOUT.field()
OB_TH2 = OBS_LAYOUT.field()  # rad
OB_ETA1 = OBS_LAYOUT.field()  # / LENGTH_SCALE
OB_ETA2 = OBS_LAYOUT.field()  # / LENGTH_SCALE
OB_RATE = OBS_LAYOUT.field(4)  # 4 rates / their limits
OB_ERR_TH = OBS_LAYOUT.field()  # (goal - current) / pi
OB_ERR_R = OBS_LAYOUT.field()  # / LENGTH_SCALE
OB_ERR_H = OBS_LAYOUT.field()  # / LENGTH_SCALE
OB_RADIUS = OBS_LAYOUT.field()  # / LENGTH_SCALE
OB_HEIGHT = OBS_LAYOUT.field()  # / LENGTH_SCALE
OB_LOAD = OBS_LAYOUT.field()  # / LOAD_SCALE
OB_TASK_TH = OBS_LAYOUT.field()  # (goal - start) / pi
OB_TASK_R = OBS_LAYOUT.field()  # / LENGTH_SCALE
OB_TASK_H = OBS_LAYOUT.field()  # / LENGTH_SCALE
OB_TIME = OBS_LAYOUT.field()  # elapsed / time limit
OB_LMI = OBS_LAYOUT.field()  # load / lift-off load of the capacity table at the current boom pose
OB_ERR_FINE = OBS_LAYOUT.field(3)  # 3 goal errors (slew, radius, height) / their tolerances, clipped to +-FINE_CLIP
OB_STOP_TH = OBS_LAYOUT.field()  # slew error left after braking at the slew accel. limit / slew tolerance, clipped
OB_RATE_FINE = OBS_LAYOUT.field(4)  # 4 rates / (tolerance rate fraction * limit): |value| <= 1 is stopped, clipped
OBS_SIZE = OBS_LAYOUT.seal(globals(), "OB_")

# ------------------------------------------------------------------------------------------------
# one crane's row of the batched environment's state (float64): the per-crane records above side by
# side, then the integrator's work array (as long as the crane needing most substeps wants), so that a
# batch goes to the step kernel as one 2-D array (each array argument costs a compiled call time)
# ------------------------------------------------------------------------------------------------
ROW_LAYOUT = Layout("crane row")
S_X = ROW_LAYOUT.field(10)  # x: physics state
S_U = ROW_LAYOUT.field(6)  # u: operating values
S_UD = ROW_LAYOUT.field(6)  # u': their rates
S_EP = ROW_LAYOUT.field(EP_SIZE)  # episode record (EP_*)
S_P = ROW_LAYOUT.field(eq.P_SIZE)  # parameter vector
S_DIAG = ROW_LAYOUT.field(DIAG_SIZE)  # step_period's diagnostics (D_*)
S_OUT = ROW_LAYOUT.field(O_SIZE)  # step output (O_*)
S_SIZE = ROW_LAYOUT.seal(globals(), "S_")  # the work array follows: S[:, S_SIZE:]


@njit(cache=True)
def _braking_cap(dist, v_old, a, dt):
    """Largest rate v_new >= 0 at the end of this period from which braking at ``a`` per period
    still stops within ``dist`` (distance to the limit at the start of the period).

    Uses the bound d(v) = v^2/(2a) + v dt/2 on the stopping distance of a rate that falls by at most
    ``a dt`` per period: require (v_old + v_new) dt/2 + d(v_new) <= dist.
    """
    rhs = dist - 0.5 * v_old * dt
    if rhs <= 0.0:
        return 0.0
    return a * (-dt + math.sqrt(dt * dt + 2.0 * rhs / a))


@njit(cache=True, inline="always")
def command_to_rate_fraction(c, deadband):
    """Joystick law: clip to [-1, 1]; inside the deadband no motion; beyond it the target rate
    rises linearly from zero to the rate limit at full stick (continuous at the deadband edge)."""
    if c > 1.0:
        c = 1.0
    elif c < -1.0:
        c = -1.0
    a = abs(c)
    if a <= deadband:
        return 0.0
    f = (a - deadband) / (1.0 - deadband)
    return f if c > 0.0 else -f


@njit(cache=True)
def actuate(u, ud, action, cfg, udd):
    """Actuator model: set udd (constant over the period) from the rate commands in [-1, 1].

    The command sets a target rate ``f(action) * vmax`` (``f``: :func:`command_to_rate_fraction`,
    the joystick's deadband); the actual rate moves toward it by at most
    ``amax * dt`` per period. Near a position limit the rate is capped so that braking at ``amax``
    stops at the limit (the limit is never passed). eta3/eta4 (travel) stay at rest.
    """
    dt = cfg[C_DT]
    for j in range(4):
        vmax = cfg[C_VMAX + j]
        a = cfg[C_AMAX + j]
        c = command_to_rate_fraction(action[j], cfg[C_DEADBAND])
        v = ud[j]
        dv_max = a * dt
        vn = c * vmax
        if vn > v + dv_max:
            vn = v + dv_max
        elif vn < v - dv_max:
            vn = v - dv_max
        hi = cfg[C_HI + j]
        lo = cfg[C_LO + j]
        if math.isfinite(hi):
            cap = _braking_cap(hi - u[j], max(v, 0.0), a, dt)
            if vn > cap:
                vn = max(cap, v - dv_max)
        if math.isfinite(lo):
            cap = -_braking_cap(u[j] - lo, max(-v, 0.0), a, dt)
            if vn < cap:
                vn = min(cap, v + dv_max)
        udd[j] = (vn - v) / dt
    udd[4] = 0.0
    udd[5] = 0.0


@njit(cache=True)
def advance_operating(u, ud, udd, cfg):
    """Operating values at the end of the period (exact for constant acceleration), kept in limits."""
    dt = cfg[C_DT]
    for j in range(6):
        u[j] += ud[j] * dt + 0.5 * udd[j] * dt * dt
        ud[j] += udd[j] * dt
    for j in range(4):
        lo = cfg[C_LO + j]
        hi = cfg[C_HI + j]
        # round-off only: the braking cap keeps u inside by construction
        if u[j] > hi:
            u[j] = hi
            if ud[j] > 0.0:
                ud[j] = 0.0
        elif u[j] < lo:
            u[j] = lo
            if ud[j] < 0.0:
                ud[j] = 0.0


@njit(cache=True)
def potential(u, ep, P, cfg):
    """Progress potential [s]: minus the goal distance measured in seconds at the scale speeds."""
    e_th = abs(ep[EP_GOAL_TH] - u[0])
    e_r = abs(ep[EP_GOAL_R] - radius(u, P))
    e_h = abs(ep[EP_GOAL_H] - hook_height(u, P))
    return -(e_th / cfg[C_PHI] + e_r / cfg[C_PHI + 1] + e_h / cfg[C_PHI + 2])


@njit(cache=True)
def at_goal(u, ud, ep, P, cfg):
    """Goal reached and stopped: every error within its tolerance and every rate near zero."""
    if abs(ep[EP_GOAL_TH] - u[0]) > cfg[C_TOL_TH]:
        return False
    if abs(ep[EP_GOAL_R] - radius(u, P)) > cfg[C_TOL_R]:
        return False
    if abs(ep[EP_GOAL_H] - hook_height(u, P)) > cfg[C_TOL_H]:
        return False
    for j in range(4):
        if abs(ud[j]) > cfg[C_TOL_RATE] * cfg[C_VMAX + j]:
            return False
    return True


@njit(cache=True, inline="always")
def _clip(v, limit=OBS_CLIP):
    """v clipped to [-limit, limit] (default: the observation clip)."""
    if v > limit:
        return limit
    if v < -limit:
        return -limit
    return v


@njit(cache=True)
def observe(x, u, ud, ep, P, cfg, cap, forces, obs):
    """Fill the float32 observation (layout ``OB_*``) of one crane."""
    xi = np.empty(4)
    eq.ground_deflection(x[:5], P, xi)
    for i in range(4):
        d = x[i]
        ratio = xi[i] / d if d != 0.0 else 1.0
        obs[OB_XI + i] = _clip(xi[i] / XI_SCALE)
        obs[OB_XI_RATE + i] = _clip(ratio * x[5 + i] / XI_RATE_SCALE)
        obs[OB_FORCE + i] = _clip(forces[i] / (0.25 * ep[EP_WEIGHT]))
    obs[OB_XI + 4] = _clip(x[4] / TILT_SCALE)
    obs[OB_XI_RATE + 4] = _clip(x[9] / TILT_RATE_SCALE)
    obs[OB_SIN_TH1] = math.sin(u[0])
    obs[OB_COS_TH1] = math.cos(u[0])
    obs[OB_TH2] = u[1]
    obs[OB_ETA1] = u[2] / LENGTH_SCALE
    obs[OB_ETA2] = u[3] / LENGTH_SCALE
    for j in range(4):
        obs[OB_RATE + j] = ud[j] / cfg[C_VMAX + j]
    r = radius(u, P)
    hh = hook_height(u, P)
    e_th = ep[EP_GOAL_TH] - u[0]
    obs[OB_ERR_TH] = _clip(e_th / math.pi)
    obs[OB_ERR_R] = (ep[EP_GOAL_R] - r) / LENGTH_SCALE
    obs[OB_ERR_H] = (ep[EP_GOAL_H] - hh) / LENGTH_SCALE
    obs[OB_RADIUS] = r / LENGTH_SCALE
    obs[OB_HEIGHT] = hh / LENGTH_SCALE
    obs[OB_LOAD] = ep[EP_LOAD] / LOAD_SCALE
    obs[OB_TASK_TH] = _clip(ep[EP_TASK_TH] / math.pi)
    obs[OB_TASK_R] = ep[EP_TASK_R] / LENGTH_SCALE
    obs[OB_TASK_H] = ep[EP_TASK_H] / LENGTH_SCALE
    obs[OB_TIME] = min(ep[EP_STEP] / cfg[C_MAX_STEPS], 1.0)
    rated = capacity_lookup(cap, u[1], u[2])
    obs[OB_LMI] = _clip(ep[EP_LOAD] / rated) if rated > 0.0 else OBS_CLIP
    # the operator's view near the goal: errors in goal tolerances, and where braking now would stop
    obs[OB_ERR_FINE] = _clip(e_th / cfg[C_TOL_TH], FINE_CLIP)
    obs[OB_ERR_FINE + 1] = _clip((ep[EP_GOAL_R] - r) / cfg[C_TOL_R], FINE_CLIP)
    obs[OB_ERR_FINE + 2] = _clip((ep[EP_GOAL_H] - hh) / cfg[C_TOL_H], FINE_CLIP)
    v = ud[0]
    obs[OB_STOP_TH] = _clip((e_th - v * abs(v) / (2.0 * cfg[C_AMAX])) / cfg[C_TOL_TH], FINE_CLIP)
    for j in range(4):
        obs[OB_RATE_FINE + j] = _clip(ud[j] / (cfg[C_TOL_RATE] * cfg[C_VMAX + j]), FINE_CLIP)


@njit(cache=True)
def crane_step(x, u, ud, action, ep, P, cfg, cap, work, diag, obs, out):
    """One control period of one crane: actuators, physics, stability, reward, observation.

    Returns nothing; ``out`` (layout ``O_*``) receives reward terms and flags, ``diag`` the
    physics diagnostics of :func:`step_period` (layout ``D_*``).
    """
    phi0 = potential(u, ep, P, cfg)
    udd = np.empty(6)
    actuate(u, ud, action, cfg, udd)
    x_prev = x.copy()
    n_sub = int(ep[EP_NSUB])
    status, _ = step_period(x, u, ud, udd, P, cfg[C_DT] / n_sub, n_sub, work, diag)
    _after_period(x, u, ud, udd, ep, P, cfg, cap, diag, obs, out, phi0, x_prev, status)


@njit(cache=True, inline="always")
def _after_period(x, u, ud, udd, ep, P, cfg, cap, diag, obs, out, phi0, x_prev, status):
    """The end of :func:`crane_step` after the period's integration (``status`` of
    :func:`step_period`, ``phi0`` the potential before it, ``x_prev`` the state before it):
    operating values, episode record, stability class, reward, observation."""
    advance_operating(u, ud, udd, cfg)
    ep[EP_STEP] += 1.0
    diverged = status != OK
    if diverged:
        # the crane has tipped far beyond the model's range: report the last finite state
        x[:] = x_prev
        xi = np.empty(4)
        eq.ground_deflection(x[:5], P, xi)
        eq.support_forces(x[:5], x[5:], P, diag[D_FORCE : D_FORCE + 4])
        for i in range(4):
            diag[D_MIN_XI + i] = xi[i]
            ep[EP_MINXI + i] = min(ep[EP_MINXI + i], xi[i])
        cls = 2
    else:
        for i in range(4):
            if diag[D_MIN_XI + i] < ep[EP_MINXI + i]:
                ep[EP_MINXI + i] = diag[D_MIN_XI + i]
        if diag[D_MAX_TILT] > ep[EP_MAXTILT]:
            ep[EP_MAXTILT] = diag[D_MAX_TILT]
        # the worst class within the period: supports lifted at the same substep, not merely each
        # lifted at some time during the 0.1 s
        cls = min(int(diag[D_LIFTED]), 2)
    if cls > ep[EP_WORST]:
        ep[EP_WORST] = cls
    dt = cfg[C_DT]
    r_time = -cfg[C_W_TIME] * dt
    r_prog = cfg[C_W_PROG] * (potential(u, ep, P, cfg) - phi0)
    r_stab = 0.0
    if cls == 1:
        r_stab = -cfg[C_W_COND] * dt
    elif cls == 2:
        r_stab = -cfg[C_W_TIP]
    success = cls < 2 and at_goal(u, ud, ep, P, cfg)
    r_succ = cfg[C_W_SUCC] if success else 0.0
    out[O_R_TIME] = r_time
    out[O_R_PROG] = r_prog
    out[O_R_STAB] = r_stab
    out[O_R_SUCC] = r_succ
    out[O_REWARD] = r_time + r_prog + r_stab + r_succ
    out[O_CLASS] = cls
    term = success or cls == 2
    out[O_TERM] = 1.0 if term else 0.0
    out[O_TRUNC] = 1.0 if (not term and ep[EP_STEP] >= cfg[C_MAX_STEPS]) else 0.0
    out[O_SUCCESS] = 1.0 if success else 0.0
    out[O_DIVERGED] = 1.0 if diverged else 0.0
    observe(x, u, ud, ep, P, cfg, cap, diag[D_FORCE : D_FORCE + 4], obs)


#: rows of step_returns' float record F: reward, cost, lift-off heights (4) [m], support forces (4) [N],
#: min xi since reset (4) [m], max |xi4| since reset [rad], time since reset [s], the four reward terms
R_REWARD, R_COST, R_LIFTED, R_FORCE, R_MINXI, R_MAXTILT, R_TIME, R_TERMS = 0, 1, 2, 6, 10, 14, 15, 16
R_SIZE = 20


@njit(cache=True)
def step_returns(OUT, DIAG, EP, dt):
    """What the batched environment returns of one control period of n cranes, read from the
    kernels' records into three fresh arrays (one compiled call where numpy would need some twenty
    small operations per step, the overhead a batch of one crane would pay; three arrays because
    each array handed back to Python costs about a microsecond):

    * F (R_SIZE, n) float64, rows ``R_*``: reward, cost (1.0 for a period whose class is conditionally
      stable or worse), lift-off heights ``max(0, -min xi_i)`` over the period, support forces, min xi
      and max |xi4| since reset, time since reset (control periods times ``dt``), the reward terms;
    * B (5, n) bool: terminated, truncated, is_success, diverged, done (terminated or truncated);
    * K (2, n) int64: stability class of the period, worst class since reset;

    and the number of cranes done. Cost and lift-off heights are those of :mod:`crane_env.envs.safety`."""
    n = OUT.shape[0]
    F = np.empty((R_SIZE, n))
    B = np.empty((5, n), np.bool_)
    K = np.empty((2, n), np.int64)
    n_done = 0
    for i in range(n):
        F[R_REWARD, i] = OUT[i, O_REWARD]
        F[R_COST, i] = 1.0 if OUT[i, O_CLASS] >= 1.0 else 0.0
        for j in range(4):
            v = -DIAG[i, D_MIN_XI + j]
            F[R_LIFTED + j, i] = 0.0 if v < 0.0 else v  # np.maximum(v, 0.0), NaN kept
            F[R_FORCE + j, i] = DIAG[i, D_FORCE + j]
            F[R_MINXI + j, i] = EP[i, EP_MINXI + j]
        F[R_MAXTILT, i] = EP[i, EP_MAXTILT]
        F[R_TIME, i] = EP[i, EP_STEP] * dt
        F[R_TERMS, i] = OUT[i, O_R_TIME]
        F[R_TERMS + 1, i] = OUT[i, O_R_PROG]
        F[R_TERMS + 2, i] = OUT[i, O_R_STAB]
        F[R_TERMS + 3, i] = OUT[i, O_R_SUCC]
        B[0, i] = OUT[i, O_TERM] > 0.5
        B[1, i] = OUT[i, O_TRUNC] > 0.5
        B[2, i] = OUT[i, O_SUCCESS] > 0.5
        B[3, i] = OUT[i, O_DIVERGED] > 0.5
        B[4, i] = B[0, i] or B[1, i]
        n_done += B[4, i]
        K[0, i] = np.int64(OUT[i, O_CLASS])
        K[1, i] = np.int64(EP[i, EP_WORST])
    return F, B, K, n_done


@njit(cache=True)
def finite_actions(A):
    """Every action entry finite (no NaN, no inf): the check numpy's ``isfinite(A).all()`` makes, at
    a few nanoseconds instead of some three microseconds of a batch of one crane."""
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            if not math.isfinite(A[i, j]):
                return False
    return True


@njit(cache=True)
def _crane_step_row(s, a, cfg, cap, obs):
    """:func:`crane_step` of the crane with row ``s`` (layout ``S_*``) of the batched state."""
    crane_step(s[S_X:S_U], s[S_U:S_UD], s[S_UD:S_EP], a, s[S_EP:S_P], s[S_P:S_DIAG], cfg, cap, s[S_SIZE:],
               s[S_DIAG:S_OUT], obs, s[S_OUT:S_SIZE])


@njit(cache=True)
def returns_of(S, dt):
    """:func:`step_returns` of the cranes of the batched state ``S`` (one row per crane, layout ``S_*``)."""
    return step_returns(S[:, S_OUT:S_SIZE], S[:, S_DIAG:S_OUT], S[:, S_EP:S_P], dt)


@njit(cache=True, parallel=True)
def step_many(S, A, cfg, cap, OBS, active):
    """:func:`crane_step` for every crane i with ``active[i]`` (in parallel, one row of ``S`` per crane,
    layout ``S_*``), then :func:`step_returns` of every crane (in the same call: one dispatch from
    Python per step).

    An action with NaN or inf steps no crane: the returned number of cranes done is then -1 (the
    caller raises its error; nothing has changed)."""
    if not finite_actions(A):
        F, B, K, _ = returns_of(S, cfg[C_DT])
        return F, B, K, -1
    for i in prange(S.shape[0]):
        if active[i]:
            _crane_step_row(S[i], A[i], cfg, cap, OBS[i])
    return returns_of(S, cfg[C_DT])


@njit(cache=True)
def step_many_serial(S, A, cfg, cap, OBS, active):
    """:func:`step_many` in one thread (for small batches: no thread pool to wake; same results)."""
    if not finite_actions(A):
        F, B, K, _ = returns_of(S, cfg[C_DT])
        return F, B, K, -1
    for i in range(S.shape[0]):
        if active[i]:
            _crane_step_row(S[i], A[i], cfg, cap, OBS[i])
    return returns_of(S, cfg[C_DT])


# ------------------------------------------------------------------------------------------------
# the batch in blocks of cranes (issue 12): crane_physics.batch.step_period_block
# ------------------------------------------------------------------------------------------------
#: per crane of a block, beside the block work array: u'' of the period (6), the state before it (10), the
#: potential before it (1)
_EX_UDD, _EX_XPREV, _EX_PHI0, _EX_SIZE = 0, 6, 16, 17
#: length of one thread's scratch of :func:`step_many_blocks` (the block work array, then the above)
BLOCK_SCRATCH_SIZE = BT.BLOCK_WORK_SIZE + BT.BLOCK * _EX_SIZE


def make_block_scratch() -> np.ndarray:
    """Scratch of :func:`step_many_blocks`: one row per numba thread. Compiles the block kernel first
    (:func:`crane_env.physics.batch.compile_block_kernel`)."""
    from numba import config

    BT.compile_block_kernel()
    return np.zeros((config.NUMBA_NUM_THREADS, BLOCK_SCRATCH_SIZE))


@njit(cache=True)
def blocks_of(S, active):
    """The cranes with ``active`` ordered by their substep count and cut into blocks of at most
    ``batch.BLOCK`` cranes of one count: block b is ``order[starts[b] : starts[b + 1]]``."""
    n = S.shape[0]
    top = 0
    for i in range(n):
        if active[i]:
            top = max(top, int(S[i, S_EP + EP_NSUB]))
    count = np.zeros(top + 1, np.int64)
    for i in range(n):
        if active[i]:
            count[int(S[i, S_EP + EP_NSUB])] += 1
    first = np.zeros(top + 1, np.int64)
    n_blocks = 0
    m = 0
    for ns in range(top + 1):
        first[ns] = m
        m += count[ns]
        n_blocks += (count[ns] + BT.BLOCK - 1) // BT.BLOCK
    order = np.empty(m, np.int64)
    for i in range(n):
        if active[i]:
            ns = int(S[i, S_EP + EP_NSUB])
            order[first[ns]] = i
            first[ns] += 1
    starts = np.empty(n_blocks + 1, np.int64)
    b = 0
    m = 0
    for ns in range(top + 1):
        for j in range(0, count[ns], BT.BLOCK):
            starts[b] = m + j
            b += 1
        m += count[ns]
    starts[n_blocks] = m
    return order, starts


@njit(cache=True)
def _step_block(S, A, cfg, cap, OBS, cranes, scratch):
    """:func:`crane_step` of the cranes ``cranes`` (at most ``batch.BLOCK``, one substep count), their
    periods integrated together by :func:`~crane_env.physics.batch.step_period_block`: the same
    results to the last bit. A crane whose period failed there is integrated again by
    :func:`step_period` (its status, failing substep and partial diagnostics)."""
    nb = cranes.shape[0]
    n_sub = int(S[cranes[0], S_EP + EP_NSUB])
    h = cfg[C_DT] / n_sub
    bw = scratch[: BT.BLOCK_WORK_SIZE]
    EX = scratch[BT.BLOCK_WORK_SIZE :].reshape((BT.BLOCK, _EX_SIZE))
    if S.shape[1] - S_SIZE < work_size(n_sub):  # step_period refuses: crane_step reports it
        for c in range(nb):
            i = cranes[c]
            _crane_step_row(S[i], A[i], cfg, cap, OBS[i])
        return
    X = BT.block_rows(bw, BT.B_X, 10)
    U0 = BT.block_rows(bw, BT.B_U0, 6)
    UD0 = BT.block_rows(bw, BT.B_UD0, 6)
    UDD = BT.block_rows(bw, BT.B_UDD, 6)
    PB = BT.block_rows(bw, BT.B_P, eq.P_CP)
    DG = BT.block_rows(bw, BT.B_DIAG, DIAG_SIZE)
    FAIL = BT.block_rows(bw, BT.B_FAIL, 1)
    for c in range(nb):
        s = S[cranes[c]]
        u, ud, ep, P = s[S_U:S_UD], s[S_UD:S_EP], s[S_EP:S_P], s[S_P:S_DIAG]
        udd = EX[c, _EX_UDD : _EX_UDD + 6]
        EX[c, _EX_PHI0] = potential(u, ep, P, cfg)
        actuate(u, ud, A[cranes[c]], cfg, udd)
        for j in range(10):
            X[j, c] = s[S_X + j]
        for j in range(6):
            U0[j, c] = u[j]
            UD0[j, c] = ud[j]
            UDD[j, c] = udd[j]
        for j in range(eq.P_CP):
            PB[j, c] = P[j]
    BT.step_period_block(bw, nb, n_sub, h)
    for c in range(nb):
        i = cranes[c]
        s = S[i]
        x, u, ud, ep, P = s[S_X:S_U], s[S_U:S_UD], s[S_UD:S_EP], s[S_EP:S_P], s[S_P:S_DIAG]
        diag = s[S_DIAG:S_OUT]
        udd = EX[c, _EX_UDD : _EX_UDD + 6]
        x_prev = EX[c, _EX_XPREV : _EX_XPREV + 10]
        for j in range(10):
            x_prev[j] = x[j]
        if FAIL[0, c] != 0.0:
            status, _ = step_period(x, u, ud, udd, P, h, n_sub, s[S_SIZE:], diag)
        else:
            status = OK
            for j in range(10):
                x[j] = X[j, c]
            for j in range(DIAG_SIZE):
                diag[j] = DG[j, c]
        _after_period(x, u, ud, udd, ep, P, cfg, cap, diag, OBS[i], s[S_OUT:S_SIZE], EX[c, _EX_PHI0], x_prev,
                      status)


@njit(cache=True, parallel=True)
def step_many_blocks(S, A, cfg, cap, OBS, active, scratch):
    """:func:`step_many` with the cranes' periods integrated in blocks of ``batch.BLOCK`` cranes of one
    substep count (:func:`blocks_of`; structure of arrays, vectorised by the compiler), the blocks in
    parallel: the same results to the last bit. ``scratch``: :func:`make_block_scratch`."""
    if not finite_actions(A):
        F, B, K, _ = returns_of(S, cfg[C_DT])
        return F, B, K, -1
    order, starts = blocks_of(S, active)
    n_blocks = starts.shape[0] - 1
    # the blocks come by substep count, and prange hands each thread a contiguous range: dealt out
    # (every n_threads-th block to one range), each thread gets its share of the expensive ones
    deal = np.empty(n_blocks, np.int64)
    n_threads = scratch.shape[0]  # numba's most threads (get_num_threads() would keep numba from caching)
    m = 0
    for t in range(n_threads):
        for b in range(t, n_blocks, n_threads):
            deal[m] = b
            m += 1
    for j in prange(n_blocks):
        b = deal[j]
        _step_block(S, A, cfg, cap, OBS, order[starts[b] : starts[b + 1]], scratch[get_thread_id()])
    return returns_of(S, cfg[C_DT])


@njit(cache=True)
def observe_start(x, u, ud, ep, P, cfg, cap, diag, obs, out):
    """Observation, diagnostics and a zero step output of one freshly reset crane."""
    zero = np.zeros(5)
    eq.support_forces(x[:5], zero, P, diag[D_FORCE : D_FORCE + 4])
    for j in range(4):
        diag[D_MIN_XI + j] = ep[EP_MINXI + j]
    diag[D_MAX_TILT] = ep[EP_MAXTILT]
    for j in range(O_SIZE):
        out[j] = 0.0
    observe(x, u, ud, ep, P, cfg, cap, diag[D_FORCE : D_FORCE + 4], obs)


@njit(cache=True)
def observe_start_rows(S, cfg, cap, OBS, rows):
    """:func:`observe_start` of the freshly reset cranes ``rows`` of the batched state ``S`` (layout ``S_*``)."""
    for r in range(rows.shape[0]):
        i = rows[r]
        s = S[i]
        observe_start(s[S_X:S_U], s[S_U:S_UD], s[S_UD:S_EP], s[S_EP:S_P], s[S_P:S_DIAG], cfg, cap,
                      s[S_DIAG:S_OUT], OBS[i], s[S_OUT:S_SIZE])
