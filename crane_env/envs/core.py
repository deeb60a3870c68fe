"""Compiled kernels of the crane environments: actuators, one control period, rewards, observations.

One crane's step is :func:`crane_step`; the single environment calls it once, the batched
environment in a ``prange`` loop (:func:`step_many`), or, for large batches, in blocks of cranes whose
periods are integrated together (:func:`step_many_blocks`, :mod:`crane_env.physics.batch`: the same
operations crane by crane). All therefore produce the same transitions bit for bit. Everything
physical is a call into :mod:`crane_env.physics`: the period's integration
(:func:`~crane_env.physics.integrators.step_period`), kinematics (radius, hook height), the
capacity lookup; nothing mechanical is derived here.

Per-crane data live in flat float64 arrays so that a batch is a 2-D array with one row per crane:

* ``x`` (``N_X + 4``): the physics state (d0..d3, xi4 and their rates), then the load's swing on its
  rope (phi_t, phi_r and their rates: :mod:`crane_env.physics.sway`; zero and unused on the hook);
* ``u``, ``ud`` (``N_U``): operating values theta1, theta2, eta1, eta2, eta3, eta4 and their rates;
* ``ep`` (``EP_SIZE``): the episode record (goal, task, counters, minimum xi so far), layout below;
* ``P`` (``P_SIZE``): the crane's parameter vector (:mod:`crane_env.physics.equations`);

the batched environment keeps them, with the diagnostics, step output and work array, side by side in
one row per crane of one array (layout ``S_*``).

The environment-wide constants (control period, actuator limits, reward weights, tolerances, the
reward variant) are one float64 vector ``cfg`` (layout ``C_*`` below), built by
:func:`crane_env.envs.config.EnvConfig.vector`; the rated chart of the tasks that observe it is one
more array (``chart``: :mod:`crane_env.physics.lmi`, ``NO_CHART`` for the others). The observation's
offsets and scales are those of its declaration (:mod:`crane_env.envs.observation`), the step's return
rows those of :mod:`crane_env.envs.info`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import get_thread_id, njit, prange

from crane_env.physics import batch as BT
from crane_env.physics import equations as eq
from crane_env.physics import integrators as IT
from crane_env.physics import sway as SW
from crane_env.physics.capacity import capacity_lookup
from crane_env.physics.equations import N_Q, N_SUPPORTS, N_U, N_X
from crane_env.physics.integrators import D_FORCE, D_LIFTED, D_MAX_TILT, D_MIN_XI, DIAG_SIZE, OK, step_period
from crane_env.physics.kinematics import hook_height, radius
from crane_env.physics.layout import Layout
from crane_env.physics.lmi import RC_HEADER, rated_lookup
from crane_env.physics.parameters import vary_parameters
from crane_env.physics.statics import static_state

from . import info as I
from .observation import FINE_CLIP, LMI_LAYOUT, OBS_CLIP, OBS_SIZE, SWAY_LAYOUT, entry

#: working drives commanded by an action: theta1, theta2, eta1, eta2 (eta3, eta4, travel, stay at rest)
N_DRIVES = 4
#: reward and termination variants of the compiled step (``Task.reward``; cfg[C_REWARD]): the goal is
#: a pose reached and stopped without tipping (the one variant so far; a new one is a new branch of
#: :func:`_after_period`)
REWARDS = {"goal_pose": 0}
#: slew angles sampled on the way to the goal by the load-moment indicator's "ahead" entry (a sector
#: spans at least 80 deg for the default crane; 33 samples over a 210 deg slew are 6.6 deg apart)
ARC_SAMPLES = 33
#: the chart argument of tasks without a rated chart (a header of an empty chart)
NO_CHART = np.zeros(RC_HEADER)
NO_CHART.flags.writeable = False

# ------------------------------------------------------------------------------------------------
# cfg layout
# ------------------------------------------------------------------------------------------------
CFG_LAYOUT = Layout("cfg")
C_DT = CFG_LAYOUT.field()  # control period [s]
C_VMAX = CFG_LAYOUT.field(N_DRIVES)  # rate limits (theta1, theta2 [rad/s], eta1, eta2 [m/s])
C_AMAX = CFG_LAYOUT.field(N_DRIVES)  # acceleration limits
C_LO = CFG_LAYOUT.field(N_DRIVES)  # lower position limits (theta1: -inf)
C_HI = CFG_LAYOUT.field(N_DRIVES)  # upper position limits (theta1: +inf)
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
C_REWARD = CFG_LAYOUT.field()  # reward and termination variant (REWARDS)
C_CSUP = CFG_LAYOUT.field()  # axial stiffness of one outrigger c_S [N/m] (the series partner of the ground)
C_SWAY = CFG_LAYOUT.field()  # 1.0: the load swings on its rope (load_sway, the seven-DOF crane), 0.0: on the hook
C_ZETA_SWING = CFG_LAYOUT.field()  # the swing's damping ratio (load_sway)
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
EP_MINXI = EP_LAYOUT.field(N_SUPPORTS)  # minimum xi0..xi3 since reset [m]
EP_WORST = EP_LAYOUT.field()  # worst stability class since reset
EP_MAXTILT = EP_LAYOUT.field()  # max |xi4| since reset [rad]
EP_NSUB = EP_LAYOUT.field()  # RK4 substeps per control period of this crane (CraneModel's automatic substep)
EP_CT = EP_LAYOUT.field()  # ground stiffness c_T drawn for the episode [N/m]
EP_YIELD_SUPPORT = EP_LAYOUT.field()  # the support whose soil yields (0..3), or -1 (config.SoilYield)
EP_YIELD_T0 = EP_LAYOUT.field()  # when the yield starts [s since reset]
EP_YIELD_T1 = EP_LAYOUT.field()  # when it ends [s]
EP_YIELD_FRAC = EP_LAYOUT.field()  # the fraction of c_T left under that support at its end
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
# the observation's offsets and scales: its declaration's (crane_env.envs.observation)
# ------------------------------------------------------------------------------------------------
OB_XI = entry("xi").start  # xi0..xi3 / XI_SCALE, then xi4 / TILT_SCALE
OB_XI_RATE = entry("xi_rate").start  # dxi0..3/dt / XI_RATE_SCALE, then dxi4/dt / TILT_RATE_SCALE
OB_FORCE = entry("support_force_share").start
OB_SIN_TH1 = entry("theta1").start  # sin, then cos
OB_TH2 = entry("theta2").start
OB_ETA1 = entry("eta1").start
OB_ETA2 = entry("eta2").start
OB_RATE = entry("rates").start
OB_ERR = entry("goal_error").start  # slew, radius, height
OB_RADIUS = entry("radius").start
OB_HEIGHT = entry("hook_height").start
OB_LOAD = entry("load_mass").start
OB_TASK = entry("task").start  # slew, radius, height
OB_TIME = entry("time").start
OB_LMI = entry("utilisation").start
OB_ERR_FINE = entry("goal_error_fine").start
OB_STOP_TH = entry("stopping_error").start
OB_RATE_FINE = entry("rates_fine").start
OB_RATED = LMI_LAYOUT[0].start  # load-moment indicator (tasks with a rated chart): now, ahead
LMI_SIZE = sum(e.length for e in LMI_LAYOUT)
OB_SWING = SWAY_LAYOUT[0].start  # the swing (load_sway), from the end of the entries before it
OB_SWING_RATE = SWAY_LAYOUT[1].start
SWING_SCALE = SWAY_LAYOUT[0].scale
SWING_RATE_SCALE = SWAY_LAYOUT[1].scale
XI_SCALE = entry("xi").scale
TILT_SCALE = entry("xi4").scale
XI_RATE_SCALE = entry("xi_rate").scale
TILT_RATE_SCALE = entry("xi4_rate").scale
LENGTH_SCALE = entry("eta1").scale
ANGLE_SCALE, _, _ = entry("goal_error").scale  # pi
LOAD_SCALE = entry("load_mass").scale
assert entry("xi4").start == OB_XI + N_SUPPORTS and entry("xi4_rate").start == OB_XI_RATE + N_SUPPORTS
assert entry("goal_error").scale == entry("task").scale == (ANGLE_SCALE, LENGTH_SCALE, LENGTH_SCALE)

# ------------------------------------------------------------------------------------------------
# one crane's row of the batched environment's state (float64): the per-crane records above side by
# side, then the integrator's work array (``WORK_SIZE``: the five-DOF or the seven-DOF one), so that a
# batch goes to the step kernel as one 2-D array (each array argument costs a compiled call time)
# ------------------------------------------------------------------------------------------------
ROW_LAYOUT = Layout("crane row")
S_X = ROW_LAYOUT.field(N_X + SW.N_SWING)  # x: physics state (the swing after the five-DOF state, load_sway)
S_U = ROW_LAYOUT.field(N_U)  # u: operating values
S_UD = ROW_LAYOUT.field(N_U)  # u': their rates
S_EP = ROW_LAYOUT.field(EP_SIZE)  # episode record (EP_*)
S_P = ROW_LAYOUT.field(eq.P_SIZE)  # parameter vector
S_DIAG = ROW_LAYOUT.field(DIAG_SIZE)  # step_period's diagnostics (D_*)
S_OUT = ROW_LAYOUT.field(O_SIZE)  # step output (O_*)
S_SIZE = ROW_LAYOUT.seal(globals(), "S_")  # the work array follows: S[:, S_SIZE:]
#: length of the work array after a crane's row (either model's :func:`step_period` fits)
WORK_SIZE = max(IT.WORK_SIZE, SW.WORK_SIZE)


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


@njit(cache=True, inline="always")
def rate_fraction_to_command(f, deadband):
    """The joystick law's inverse: the command that asks for the signed fraction ``f`` of the rate
    limit (0 for 0; ``ActuatorLimits.command_for`` is the same on arrays)."""
    if f == 0.0:
        return 0.0
    return math.copysign(deadband + abs(f) * (1.0 - deadband), f)


@njit(cache=True)
def actuate(u, ud, action, cfg, udd):
    """Actuator model: set udd (constant over the period) from the rate commands in [-1, 1].

    The command sets a target rate ``f(action) * vmax`` (``f``: :func:`command_to_rate_fraction`,
    the joystick's deadband); the actual rate moves toward it by at most
    ``amax * dt`` per period. Near a position limit the rate is capped so that braking at ``amax``
    stops at the limit (the limit is never passed). eta3/eta4 (travel) stay at rest.
    """
    dt = cfg[C_DT]
    for j in range(N_DRIVES):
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
    for j in range(N_DRIVES, N_U):
        udd[j] = 0.0


@njit(cache=True)
def advance_operating(u, ud, udd, cfg):
    """Operating values at the end of the period (exact for constant acceleration), kept in limits."""
    dt = cfg[C_DT]
    for j in range(N_U):
        u[j] += ud[j] * dt + 0.5 * udd[j] * dt * dt
        ud[j] += udd[j] * dt
    for j in range(N_DRIVES):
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
    for j in range(N_DRIVES):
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


@njit(cache=True, inline="always")
def _utilisation(load, rated):
    """load / rated clipped to the observation's clip; the clip where nothing is rated."""
    if rated > 0.0:
        return min(load / max(rated, 1e-300), OBS_CLIP)
    return OBS_CLIP


@njit(cache=True)
def rated_ahead(chart, th1, goal, th2, e1):
    """The lowest rated load [kg] of the sectors between slew angles th1 and goal [rad] at boom angle
    th2 and boom length e1 (``ARC_SAMPLES`` slew angles on the way, both ends included)."""
    low = np.inf
    step = 1.0 / (ARC_SAMPLES - 1)
    for j in range(ARC_SAMPLES):
        s = 1.0 if j == ARC_SAMPLES - 1 else j * step
        low = min(low, rated_lookup(chart, th1 + (goal - th1) * s, th2, e1))
    return low


@njit(cache=True)
def observe(x, u, ud, ep, P, cfg, cap, chart, forces, obs):
    """Fill the float32 observation of one crane (its declaration: :mod:`crane_env.envs.observation`;
    the load-moment indicator's entries where the task has a rated chart)."""
    xi = np.empty(N_SUPPORTS)
    eq.ground_deflection(x[:N_Q], P, xi)
    for i in range(N_SUPPORTS):
        d = x[i]
        ratio = xi[i] / d if d != 0.0 else 1.0
        obs[OB_XI + i] = _clip(xi[i] / XI_SCALE)
        obs[OB_XI_RATE + i] = _clip(ratio * x[N_Q + i] / XI_RATE_SCALE)
        obs[OB_FORCE + i] = _clip(forces[i] / (0.25 * ep[EP_WEIGHT]))
    obs[OB_XI + N_SUPPORTS] = _clip(x[N_SUPPORTS] / TILT_SCALE)
    obs[OB_XI_RATE + N_SUPPORTS] = _clip(x[N_Q + N_SUPPORTS] / TILT_RATE_SCALE)
    obs[OB_SIN_TH1] = math.sin(u[0])
    obs[OB_SIN_TH1 + 1] = math.cos(u[0])
    obs[OB_TH2] = u[1]
    obs[OB_ETA1] = u[2] / LENGTH_SCALE
    obs[OB_ETA2] = u[3] / LENGTH_SCALE
    for j in range(N_DRIVES):
        obs[OB_RATE + j] = ud[j] / cfg[C_VMAX + j]
    r = radius(u, P)
    hh = hook_height(u, P)
    e_th = ep[EP_GOAL_TH] - u[0]
    obs[OB_ERR] = _clip(e_th / ANGLE_SCALE)
    obs[OB_ERR + 1] = (ep[EP_GOAL_R] - r) / LENGTH_SCALE
    obs[OB_ERR + 2] = (ep[EP_GOAL_H] - hh) / LENGTH_SCALE
    obs[OB_RADIUS] = r / LENGTH_SCALE
    obs[OB_HEIGHT] = hh / LENGTH_SCALE
    obs[OB_LOAD] = ep[EP_LOAD] / LOAD_SCALE
    obs[OB_TASK] = _clip(ep[EP_TASK_TH] / ANGLE_SCALE)
    obs[OB_TASK + 1] = ep[EP_TASK_R] / LENGTH_SCALE
    obs[OB_TASK + 2] = ep[EP_TASK_H] / LENGTH_SCALE
    obs[OB_TIME] = min(ep[EP_STEP] / cfg[C_MAX_STEPS], 1.0)
    rated = capacity_lookup(cap, u[1], u[2])
    obs[OB_LMI] = _clip(ep[EP_LOAD] / rated) if rated > 0.0 else OBS_CLIP
    # the operator's view near the goal: errors in goal tolerances, and where braking now would stop
    obs[OB_ERR_FINE] = _clip(e_th / cfg[C_TOL_TH], FINE_CLIP)
    obs[OB_ERR_FINE + 1] = _clip((ep[EP_GOAL_R] - r) / cfg[C_TOL_R], FINE_CLIP)
    obs[OB_ERR_FINE + 2] = _clip((ep[EP_GOAL_H] - hh) / cfg[C_TOL_H], FINE_CLIP)
    v = ud[0]
    obs[OB_STOP_TH] = _clip((e_th - v * abs(v) / (2.0 * cfg[C_AMAX])) / cfg[C_TOL_TH], FINE_CLIP)
    for j in range(N_DRIVES):
        obs[OB_RATE_FINE + j] = _clip(ud[j] / (cfg[C_TOL_RATE] * cfg[C_VMAX + j]), FINE_CLIP)
    o = OBS_SIZE
    if chart.shape[0] > RC_HEADER:
        # the load-moment indicator: utilisation of the rated load here, and the largest one ahead
        obs[OB_RATED] = _utilisation(ep[EP_LOAD], rated_lookup(chart, u[0], u[1], u[2]))
        obs[OB_RATED + 1] = _utilisation(ep[EP_LOAD], rated_ahead(chart, u[0], ep[EP_GOAL_TH], u[1], u[2]))
        o += LMI_SIZE
    if cfg[C_SWAY] > 0.5:
        # the load's swing on its rope, after the entries above (observation.SWAY_LAYOUT)
        for j in range(2):
            obs[o + OB_SWING + j] = _clip(x[N_X + j] / SWING_SCALE)
            obs[o + OB_SWING_RATE + j] = _clip(x[N_X + 2 + j] / SWING_RATE_SCALE)


@njit(cache=True, inline="always")
def soil_update(ep, P, cfg):
    """The yielding soil (``config.SoilYield``): where the episode has one, the ground stiffness under
    its support at the middle of this period, ``c_T (1 - (1 - fraction) s)`` with s rising linearly from
    0 at the yield's start to 1 at its end, written into P (the support's series stiffness and ground
    fraction); nothing where the episode has none."""
    i = int(ep[EP_YIELD_SUPPORT])
    if i < 0:
        return
    t = (ep[EP_STEP] + 0.5) * cfg[C_DT]
    t0 = ep[EP_YIELD_T0]
    t1 = ep[EP_YIELD_T1]
    if t <= t0:
        s = 0.0
    elif t >= t1:
        s = 1.0
    else:
        s = (t - t0) / (t1 - t0)
    c_T = ep[EP_CT] * (1.0 - (1.0 - ep[EP_YIELD_FRAC]) * s)
    c_S = cfg[C_CSUP]
    P[eq.P_K + i] = c_T * c_S / (c_T + c_S)
    P[eq.P_FRAC + i] = c_S / (c_T + c_S)


@njit(cache=True)
def crane_step(x, u, ud, action, ep, P, cfg, cap, chart, work, diag, obs, out):
    """One control period of one crane: the soil, actuators, physics, stability, reward, observation.

    Returns nothing; ``out`` (layout ``O_*``) receives reward terms and flags, ``diag`` the
    physics diagnostics of :func:`step_period` (layout ``D_*``).
    """
    soil_update(ep, P, cfg)
    phi0 = potential(u, ep, P, cfg)
    udd = np.empty(N_U)
    actuate(u, ud, action, cfg, udd)
    x_prev = x.copy()
    n_sub = int(ep[EP_NSUB])
    if cfg[C_SWAY] > 0.5:
        status, _ = SW.step_period(x, u, ud, udd, P, cfg[C_ZETA_SWING], cfg[C_DT] / n_sub, n_sub, work, diag)
    else:
        status, _ = step_period(x, u, ud, udd, P, cfg[C_DT] / n_sub, n_sub, work, diag)
    _after_period(x, u, ud, udd, ep, P, cfg, cap, chart, diag, obs, out, phi0, x_prev, status)


@njit(cache=True, inline="always")
def _after_period(x, u, ud, udd, ep, P, cfg, cap, chart, diag, obs, out, phi0, x_prev, status):
    """The end of :func:`crane_step` after the period's integration (``status`` of
    :func:`step_period`, ``phi0`` the potential before it, ``x_prev`` the state before it):
    operating values, episode record, stability class, reward and termination (the variant
    cfg[C_REWARD]: ``REWARDS["goal_pose"]``), observation."""
    advance_operating(u, ud, udd, cfg)
    ep[EP_STEP] += 1.0
    diverged = status != OK
    if diverged:
        # the crane has tipped far beyond the model's range: report the last finite state
        x[:] = x_prev
        xi = np.empty(N_SUPPORTS)
        eq.ground_deflection(x[:N_Q], P, xi)
        eq.support_forces(x[:N_Q], x[N_Q:], P, diag[D_FORCE : D_FORCE + N_SUPPORTS])
        for i in range(N_SUPPORTS):
            diag[D_MIN_XI + i] = xi[i]
            ep[EP_MINXI + i] = min(ep[EP_MINXI + i], xi[i])
        cls = 2
    else:
        for i in range(N_SUPPORTS):
            if diag[D_MIN_XI + i] < ep[EP_MINXI + i]:
                ep[EP_MINXI + i] = diag[D_MIN_XI + i]
        if diag[D_MAX_TILT] > ep[EP_MAXTILT]:
            ep[EP_MAXTILT] = diag[D_MAX_TILT]
        # the worst class within the period: supports lifted at the same substep, not merely each
        # lifted at some time during the 0.1 s
        cls = min(int(diag[D_LIFTED]), 2)
    if cls > ep[EP_WORST]:
        ep[EP_WORST] = cls
    # the goal-pose variant: -time, potential-based progress, stability penalties, success bonus;
    # terminated on success or tip-over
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
    observe(x, u, ud, ep, P, cfg, cap, chart, diag[D_FORCE : D_FORCE + N_SUPPORTS], obs)


@njit(cache=True, inline="always")
def _fill_returns(i, out, diag, ep, dt, F, B, K, j):
    """Column j of the return records F, B, K (:func:`step_returns`) from crane i's step output, diagnostics
    and episode record (rows of OUT, DIAG, EP). Returns 1 if the crane is done, else 0."""
    F[I.R_REWARD, j] = out[i, O_REWARD]
    F[I.R_COST, j] = 1.0 if out[i, O_CLASS] >= 1.0 else 0.0
    for s in range(N_SUPPORTS):
        v = -diag[i, D_MIN_XI + s]
        F[I.R_LIFTED + s, j] = 0.0 if v < 0.0 else v  # np.maximum(v, 0.0), NaN kept
        F[I.R_FORCE + s, j] = diag[i, D_FORCE + s]
        F[I.R_MINXI + s, j] = ep[i, EP_MINXI + s]
    F[I.R_MAXTILT, j] = ep[i, EP_MAXTILT]
    F[I.R_TIME, j] = ep[i, EP_STEP] * dt
    F[I.R_R_TIME, j] = out[i, O_R_TIME]
    F[I.R_R_PROG, j] = out[i, O_R_PROG]
    F[I.R_R_STAB, j] = out[i, O_R_STAB]
    F[I.R_R_SUCC, j] = out[i, O_R_SUCC]
    B[I.B_TERM, j] = out[i, O_TERM] > 0.5
    B[I.B_TRUNC, j] = out[i, O_TRUNC] > 0.5
    B[I.B_SUCCESS, j] = out[i, O_SUCCESS] > 0.5
    B[I.B_DIVERGED, j] = out[i, O_DIVERGED] > 0.5
    B[I.B_DONE, j] = B[I.B_TERM, j] or B[I.B_TRUNC, j]
    K[I.K_CLASS, j] = np.int64(out[i, O_CLASS])
    K[I.K_WORST, j] = np.int64(ep[i, EP_WORST])
    return 1 if B[I.B_DONE, j] else 0


@njit(cache=True)
def step_returns(OUT, DIAG, EP, dt):
    """What a control period of n cranes returns, read from the kernels' records into the three fresh
    records of :mod:`crane_env.envs.info` (one compiled call where numpy would need some twenty small
    operations per step; three arrays because each array handed back to Python costs about a
    microsecond):

    * F (``R_SIZE``, n) float64, rows ``R_*``: reward, cost (1.0 for a period whose class is
      conditionally stable or worse), lift-off heights ``max(0, -min xi_i)`` over the period, support
      forces, min xi and max |xi4| since reset, time since reset (control periods times ``dt``), the
      reward terms;
    * B (``B_SIZE``, n) bool, rows ``B_*``: terminated, truncated, is_success, diverged, done;
    * K (``K_SIZE``, n) int64, rows ``K_*``: stability class of the period, worst class since reset;

    and the number of cranes done."""
    n = OUT.shape[0]
    F = np.empty((I.R_SIZE, n))
    B = np.empty((I.B_SIZE, n), np.bool_)
    K = np.empty((I.K_SIZE, n), np.int64)
    n_done = 0
    for i in range(n):
        n_done += _fill_returns(i, OUT, DIAG, EP, dt, F, B, K, i)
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
def crane_step_row(s, a, cfg, cap, chart, obs):
    """:func:`crane_step` of the crane with row ``s`` (layout ``S_*``) of the batched state."""
    crane_step(s[S_X:S_U], s[S_U:S_UD], s[S_UD:S_EP], a, s[S_EP:S_P], s[S_P:S_DIAG], cfg, cap, chart, s[S_SIZE:],
               s[S_DIAG:S_OUT], obs, s[S_OUT:S_SIZE])


@njit(cache=True)
def step_one(S, a, cfg, cap, chart, OBS, F, B, K):
    """:func:`crane_step` of the crane of row 0 of ``S`` (the single environment: a batch of one) for
    the action ``a`` (4,) (finite: checked by the caller), its returns written into the columns of the
    caller's records F (``R_SIZE``, 1), B (``B_SIZE``, 1), K (``K_SIZE``, 1) (:func:`step_returns`'s)."""
    crane_step_row(S[0], a, cfg, cap, chart, OBS[0])
    _fill_returns(0, S[:, S_OUT:S_SIZE], S[:, S_DIAG:S_OUT], S[:, S_EP:S_P], cfg[C_DT], F, B, K, 0)


@njit(cache=True)
def returns_of(S, dt):
    """:func:`step_returns` of the cranes of the batched state ``S`` (one row per crane, layout ``S_*``)."""
    return step_returns(S[:, S_OUT:S_SIZE], S[:, S_DIAG:S_OUT], S[:, S_EP:S_P], dt)


@njit(cache=True)
def refused(S, cfg):
    """The return records of cranes that were not stepped (their last ones) with -1 cranes done: what
    a step kernel returns for an action with NaN or inf (the caller raises its error)."""
    F, B, K, _ = returns_of(S, cfg[C_DT])
    return F, B, K, -1


@njit(cache=True, parallel=True)
def step_many(S, A, cfg, cap, chart, OBS, active):
    """:func:`crane_step` for every crane i with ``active[i]`` (in parallel, one row of ``S`` per crane,
    layout ``S_*``), then :func:`step_returns` of every crane (in the same call: one dispatch from
    Python per step). An action with NaN or inf steps no crane (:func:`refused`)."""
    if not finite_actions(A):
        return refused(S, cfg)
    for i in prange(S.shape[0]):
        _step_if_active(S, A, cfg, cap, chart, OBS, active, i)
    return returns_of(S, cfg[C_DT])


@njit(cache=True)
def step_many_serial(S, A, cfg, cap, chart, OBS, active):
    """:func:`step_many` in one thread (small batches: no thread pool to wake; same results)."""
    if not finite_actions(A):
        return refused(S, cfg)
    for i in range(S.shape[0]):
        _step_if_active(S, A, cfg, cap, chart, OBS, active, i)
    return returns_of(S, cfg[C_DT])


@njit(cache=True, inline="always")
def _step_if_active(S, A, cfg, cap, chart, OBS, active, i):
    if active[i]:
        crane_step_row(S[i], A[i], cfg, cap, chart, OBS[i])


# ------------------------------------------------------------------------------------------------
# the batch in blocks of cranes: crane_env.physics.batch.step_period_block (the seven-DOF crane's:
# sway.step_period_block)
# ------------------------------------------------------------------------------------------------
#: per crane of a block, beside the block work array
EX_LAYOUT = Layout("block extras")
EX_UDD = EX_LAYOUT.field(N_U)  # u'' of the period
EX_XPREV = EX_LAYOUT.field(N_X + SW.N_SWING)  # the state before it (the row's x, swing included)
EX_PHI0 = EX_LAYOUT.field()  # the potential before it
EX_SIZE = EX_LAYOUT.seal(globals(), "EX_")
#: length of either model's block work array
BLOCK_WORK_SIZE = max(BT.BLOCK_WORK_SIZE, SW.BLOCK_WORK_SIZE)
#: length of one thread's scratch of :func:`step_many_blocks` (the block work array, then the above)
BLOCK_SCRATCH_SIZE = BLOCK_WORK_SIZE + BT.BLOCK * EX_SIZE


def make_block_scratch(load_sway: bool = False) -> np.ndarray:
    """Scratch of :func:`step_many_blocks` (``load_sway``: of :func:`step_many_blocks_sway`): one row
    per numba thread. Compiles the model's block kernel first
    (:func:`crane_env.physics.batch.compile_block_kernel`)."""
    from numba import config

    BT.compile_block_kernel(SW.step_period_block if load_sway else BT.step_period_block)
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


@njit(cache=True, inline="always")
def _load5(bw, R, c, x, u, ud, udd, P, cfg):
    IT.load_lane(bw, R, c, x, u, ud, udd, P)


@njit(cache=True, inline="always")
def _load7(bw, R, c, x, u, ud, udd, P, cfg):
    SW.load_lane(bw, R, c, x, u, ud, udd, P, cfg[C_ZETA_SWING])


@njit(cache=True, inline="always")
def _block_periods(S, A, cfg, cap, chart, OBS, cranes, scratch, R, step_block, load, unload):
    """:func:`crane_step` of the cranes ``cranes`` (at most ``batch.BLOCK``, one substep count), their
    periods integrated together by the block kernel ``step_block`` (rows ``R``; ``load`` and ``unload``
    put a crane into a lane and take it out): the same results to the last bit (a crane whose period
    failed too: its state, status and partial diagnostics are those of :func:`step_period`)."""
    nb = cranes.shape[0]
    n_sub = int(S[cranes[0], S_EP + EP_NSUB])
    h = cfg[C_DT] / n_sub
    bw = scratch[:BLOCK_WORK_SIZE]
    EX = scratch[BLOCK_WORK_SIZE:].reshape((BT.BLOCK, EX_SIZE))
    if S.shape[1] - S_SIZE < WORK_SIZE:  # step_period refuses: crane_step reports it
        for c in range(nb):
            i = cranes[c]
            crane_step_row(S[i], A[i], cfg, cap, chart, OBS[i])
        return
    for c in range(nb):
        s = S[cranes[c]]
        x, u, ud, ep, P = s[S_X:S_U], s[S_U:S_UD], s[S_UD:S_EP], s[S_EP:S_P], s[S_P:S_DIAG]
        udd = EX[c, EX_UDD : EX_UDD + N_U]
        soil_update(ep, P, cfg)
        EX[c, EX_PHI0] = potential(u, ep, P, cfg)
        actuate(u, ud, A[cranes[c]], cfg, udd)
        load(bw, R, c, x, u, ud, udd, P, cfg)
    step_block(bw, nb, n_sub, h)
    for c in range(nb):
        i = cranes[c]
        s = S[i]
        x, u, ud, ep, P = s[S_X:S_U], s[S_U:S_UD], s[S_UD:S_EP], s[S_EP:S_P], s[S_P:S_DIAG]
        diag = s[S_DIAG:S_OUT]
        udd = EX[c, EX_UDD : EX_UDD + N_U]
        x_prev = EX[c, EX_XPREV : EX_XPREV + N_X + SW.N_SWING]
        for j in range(N_X + SW.N_SWING):
            x_prev[j] = x[j]
        unload(bw, R, c, x)
        status, _ = IT.lane_diagnostics(bw, R, c, diag)
        _after_period(x, u, ud, udd, ep, P, cfg, cap, chart, diag, OBS[i], s[S_OUT:S_SIZE], EX[c, EX_PHI0], x_prev,
                      status)


@njit(cache=True)
def _step_block(S, A, cfg, cap, chart, OBS, cranes, scratch):
    """:func:`_block_periods` of the five-DOF crane."""
    _block_periods(S, A, cfg, cap, chart, OBS, cranes, scratch, BT.ROWS, BT.step_period_block, _load5,
                   IT.unload_lane)


@njit(cache=True)
def _step_block_sway(S, A, cfg, cap, chart, OBS, cranes, scratch):
    """:func:`_block_periods` of the seven-DOF crane (``load_sway``)."""
    _block_periods(S, A, cfg, cap, chart, OBS, cranes, scratch, SW.BLOCK_ROWS, SW.step_period_block, _load7,
                   SW.unload_lane)


@njit(cache=True, inline="always")
def _dealt_blocks(S, active, n_threads):
    """The blocks of :func:`blocks_of` and the order in which ``prange`` takes them: the blocks come by
    substep count, and prange hands each thread a contiguous range, so they are dealt out (every
    n_threads-th block to one range) and each thread gets its share of the expensive ones."""
    order, starts = blocks_of(S, active)
    n_blocks = starts.shape[0] - 1
    deal = np.empty(n_blocks, np.int64)
    m = 0
    for t in range(n_threads):
        for b in range(t, n_blocks, n_threads):
            deal[m] = b
            m += 1
    return order, starts, deal


@njit(cache=True, parallel=True)
def step_many_blocks(S, A, cfg, cap, chart, OBS, active, scratch):
    """:func:`step_many` with the cranes' periods integrated in blocks of ``batch.BLOCK`` cranes of one
    substep count (:func:`blocks_of`; structure of arrays, vectorised by the compiler), the blocks in
    parallel: the same results to the last bit. ``scratch``: :func:`make_block_scratch`."""
    if not finite_actions(A):
        return refused(S, cfg)
    # numba's most threads: scratch's rows (get_num_threads() would keep numba from caching)
    order, starts, deal = _dealt_blocks(S, active, scratch.shape[0])
    for j in prange(deal.shape[0]):
        b = deal[j]
        _step_block(S, A, cfg, cap, chart, OBS, order[starts[b] : starts[b + 1]], scratch[get_thread_id()])
    return returns_of(S, cfg[C_DT])


@njit(cache=True, parallel=True)
def step_many_blocks_sway(S, A, cfg, cap, chart, OBS, active, scratch):
    """:func:`step_many_blocks` of the seven-DOF crane (``load_sway``; ``scratch``:
    ``make_block_scratch(load_sway=True)``)."""
    if not finite_actions(A):
        return refused(S, cfg)
    order, starts, deal = _dealt_blocks(S, active, scratch.shape[0])
    for j in prange(deal.shape[0]):
        b = deal[j]
        _step_block_sway(S, A, cfg, cap, chart, OBS, order[starts[b] : starts[b + 1]], scratch[get_thread_id()])
    return returns_of(S, cfg[C_DT])


@njit(cache=True)
def observe_start(x, u, ud, ep, P, cfg, cap, chart, diag, obs, out):
    """Observation, diagnostics and a zero step output of one freshly reset crane."""
    zero = np.zeros(N_Q)
    eq.support_forces(x[:N_Q], zero, P, diag[D_FORCE : D_FORCE + N_SUPPORTS])
    for j in range(N_SUPPORTS):
        diag[D_MIN_XI + j] = ep[EP_MINXI + j]
    diag[D_MAX_TILT] = ep[EP_MAXTILT]
    for j in range(O_SIZE):
        out[j] = 0.0
    observe(x, u, ud, ep, P, cfg, cap, chart, diag[D_FORCE : D_FORCE + N_SUPPORTS], obs)


@njit(cache=True)
def observe_start_rows(S, cfg, cap, chart, OBS, rows):
    """:func:`observe_start` of the freshly reset cranes ``rows`` of the batched state ``S`` (layout ``S_*``)."""
    for r in range(rows.shape[0]):
        i = rows[r]
        s = S[i]
        observe_start(s[S_X:S_U], s[S_U:S_UD], s[S_UD:S_EP], s[S_EP:S_P], s[S_P:S_DIAG], cfg, cap, chart,
                      s[S_DIAG:S_OUT], OBS[i], s[S_OUT:S_SIZE])


@njit(cache=True)
def rated_ahead_many(chart, th1, goal, th2, e1):
    """(n,) :func:`rated_ahead` of n cranes (arrays (n,))."""
    out = np.empty(th1.shape[0])
    for i in range(th1.shape[0]):
        out[i] = rated_ahead(chart, th1[i], goal[i], th2[i], e1[i])
    return out


# ------------------------------------------------------------------------------------------------
# resets: parameter vectors, static start states and episode records of drawn cranes
# ------------------------------------------------------------------------------------------------
@njit(cache=True)
def _build_one(i, P_base, c_sup, zeta_s, zeta_L, mass_without_load, gravity, ref_u, loads, cLs, cTs,
               n_sub, U0, UG, min_share, YIELD, P_out, X_out, EP_out, ok):
    """Row i of :func:`build_cranes`."""
    P = P_out[i]
    vary_parameters(P_base, P, loads[i], cLs[i], cTs[i], c_sup, zeta_s, zeta_L,
                    mass_without_load, ref_u)
    q = np.zeros(N_Q)
    xi = np.zeros(N_SUPPORTS)
    F = np.zeros(N_SUPPORTS)
    zero = np.zeros(N_Q)
    least = min_share * 0.25 * (mass_without_load + loads[i]) * gravity
    good = static_state(P, UG[i], q)
    if good:
        eq.support_forces(q, zero, P, F)
        good = F.min() >= least
    if good:
        good = static_state(P, U0[i], q)
    if good:
        eq.support_forces(q, zero, P, F)
        good = F.min() >= least
    ok[i] = good
    if not good:
        return
    eq.ground_deflection(q, P, xi)
    x = X_out[i]
    for j in range(N_Q):
        x[j] = q[j]
        x[N_Q + j] = 0.0
    ep = EP_out[i]
    for j in range(EP_SIZE):
        ep[j] = 0.0
    u0 = U0[i]
    ug = UG[i]
    ep[EP_GOAL_TH] = ug[0]
    ep[EP_GOAL_R] = radius(ug, P)
    ep[EP_GOAL_H] = hook_height(ug, P)
    ep[EP_TASK_TH] = ug[0] - u0[0]
    ep[EP_TASK_R] = ep[EP_GOAL_R] - radius(u0, P)
    ep[EP_TASK_H] = ep[EP_GOAL_H] - hook_height(u0, P)
    ep[EP_LOAD] = loads[i]
    ep[EP_WEIGHT] = (mass_without_load + loads[i]) * gravity
    for j in range(N_SUPPORTS):
        ep[EP_MINXI + j] = xi[j]
    ep[EP_MAXTILT] = abs(q[N_SUPPORTS])
    ep[EP_NSUB] = n_sub[i]
    ep[EP_CT] = cTs[i]
    # the yielding soil: support, start [s], duration [s], fraction (YIELD rows; support -1: none)
    ep[EP_YIELD_SUPPORT] = YIELD[i, 0]
    ep[EP_YIELD_T0] = YIELD[i, 1]
    ep[EP_YIELD_T1] = YIELD[i, 1] + YIELD[i, 2]
    ep[EP_YIELD_FRAC] = YIELD[i, 3]


@njit(cache=True, parallel=True)
def build_cranes(P_base, c_sup, zeta_s, zeta_L, mass_without_load, gravity, ref_u, loads, cLs, cTs,
                 n_sub, U0, UG, min_share, YIELD, P_out, X_out, EP_out, ok):
    """Parameter vector, static start state and episode record of every drawn crane (in parallel).

    ``ok[i]`` is False when the start or the goal pose has no static equilibrium in which every
    support carries at least ``min_share`` of its share (a quarter) of the total weight. ``YIELD`` (k, 4):
    each crane's yielding soil (support or -1, start [s], duration [s], fraction).
    """
    for i in prange(loads.shape[0]):
        # prange's index is unsigned: cast it so that both builders share one compiled _build_one
        _build_one(np.int64(i), P_base, c_sup, zeta_s, zeta_L, mass_without_load, gravity, ref_u, loads, cLs, cTs,
                   n_sub, U0, UG, min_share, YIELD, P_out, X_out, EP_out, ok)


@njit(cache=True)
def build_cranes_serial(P_base, c_sup, zeta_s, zeta_L, mass_without_load, gravity, ref_u, loads, cLs, cTs,
                        n_sub, U0, UG, min_share, YIELD, P_out, X_out, EP_out, ok):
    """:func:`build_cranes` in one thread (a few cranes: no thread pool to wake; same results)."""
    for i in range(loads.shape[0]):
        _build_one(i, P_base, c_sup, zeta_s, zeta_L, mass_without_load, gravity, ref_u, loads, cLs, cTs,
                   n_sub, U0, UG, min_share, YIELD, P_out, X_out, EP_out, ok)
