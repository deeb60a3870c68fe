"""A model-predictive safety filter for any policy on the crane: each control period the proposed
command is certified on the compiled model, or replaced by the braking back-up.

The filter is Wabersich & Zeilinger's model predictive safety certification with the back-up a crane
has: **brake every drive to rest at its acceleration limit, then hold** (the zero command of the
joystick law). Every control period, for every crane, the filter simulates on the compiled model (the
environments' own step, :func:`certify_one`) "the proposed command for one period, then the back-up until
the crane is in the terminal set", and certifies the command when no support lifts over it and the
smallest support force keeps ``margin`` of its share W/4, at every period's end and at the least
compression of each period's substeps. **The terminal set** is the crane at rest whose free
oscillation cannot lift a support: every drive stopped (and ``settle`` seconds more), the rest state
of that pose and its five modes found on the compiled model
(:func:`~crane_env.physics.statics.rest_modes`), and each support's compression, less the reach of
every mode's amplitude (the linear bound, inflated by ``REACH_SLACK`` for the model's nonlinearity),
still carrying ``margin`` of W/4 (:func:`rest_share`). While the drives rest the energy only falls
and, where the damping couples the modes little, no mode's amplitude grows, so a crane in the set
stays down for good (the five-DOF bound has no term for the coupling: ``tests/test_properties.py``
pins a crane on which it is exceeded, within the margin; the seven-DOF one has); the slowest mode, the bearing's
tilt near 0.5 Hz, decays over several seconds, and a back-up that stops near the limit flies on
until it has (at most ``horizon`` seconds; not in the set by then: not certified). With the load on
its rope (``load_sway``) the modes are the seven of the seven-DOF crane
(:func:`~crane_env.physics.sway.rest_modes`, the model's own step certifying): the load's swing,
which its light damping lets decay over minutes, is bounded with the rest, so a crane enters the set
once the swing it still has cannot lift a support, swinging or not. A certified
command is applied. Otherwise the filter tries, each certified the same way, the recoveries of an
operator who meets the limit: with ``bring_in``, the proposed command with the boom raising at its
rate limit (the load comes in, the load moment falls), then the current rates held with the boom
raising; then the current rates held; then (``graded``) the current rates slowed by steps; and else it
commands the back-up. Braking from the current state is the rest of the trajectory certified one
period before, so in its own model a filtered crane never lifts a support. Without the recoveries
that raise the boom, a policy that does not bring the load in itself is held at the edge of the weak
sector until the episode ends. **Soft back-ups** (``backups``): braking hard from speed is itself
what excites the crane, so the filter may certify a command on back-ups that brake at fractions of
the acceleration limits (:func:`backup_command`), tried in turn; it remembers per crane the back-up
that certified its last command and falls back on that one's next period, which keeps the invariant.
**Held back-ups** (``hold``): braking from where the crane is may itself lift a support where going on
a while would not (the load moment falls, the swing turns), so a back-up may hold the rates reached
for a time before it brakes; the holding times are tried in turn (each with every deceleration), and
a refused crane falls back on the rest of the back-up certified last: the rates held while its time
lasts, then the braking.

**What the filter knows** (``variant``):

* ``"deployable"``: what a crane's controller has. The crane's own data (``CraneParams``: masses,
  geometry, the outriggers' stiffness), the load from the load cell, the pose and the drive rates from
  the encoders, the stability readings (ground deflections, bearing tilt and their rates, support
  forces: the observation, with its sensor noise where the environment has some; with ``load_sway``
  the rope's angles and their rates, as a rope-angle sensor gives them). Unknown to it, and
  estimated: the ground stiffness under each pad, ``c_T,i = F_i / (xi_i + beta xi_i')`` (the ground is
  a massless spring; an exponential average over ``estimate_time`` seconds while the pad is loaded, so
  a pad that sinks during the episode is followed), and the bearing rigidity c_L, from the tilt at rest
  under the known load at the first period (the static equilibrium of the model solved for c_L). Its
  model's state is an observer: the model's own prediction of the last period, corrected towards the
  measured state by ``observer_gain`` (1: the measurement as it is).

  **Told its sensors' noise** (``sensor_noise``: the std of each stability reading, in the
  environments' ``observation_noise`` format, a datasheet figure; off by default), the deployable
  variant estimates as a controller on noisy sensors must: each loaded support's compression is the
  inverse-variance mean of the deflection's reading (xi_i / frac_i) and the force's (F_i / k_i - beta
  d_i'); the ground stiffness is a ratio of running means, ``mean(F_i) / mean(xi_i + beta xi_i')``
  (the noise enters both linearly and averages out; the mean of ratios is blown up by a lightly
  loaded pad), with a pad whose compression is within the noise forgetting more slowly; with
  ``calibration`` seconds the crane is held at rest at the episode's start and the bearing is
  estimated from the mean of those tilt readings (one reading's noise shrinks by the root of their
  number). The observer corrects the model by ``observer_gain`` of the innovation unless the
  innovation test fails: the innovation's running mean (over ``estimate_time``) beyond ``gate`` times
  its spread under white noise of the readings' std says that the model is wrong (a pad that sinks),
  and the readings are then taken as they are. The margin certified against grows by ``confidence``
  standard deviations of the estimated support force (the observer's steady-state error), but not
  above ``margin`` below the estimated present least force, so that a crane standing near it may still
  be commanded whatever keeps its forces within ``margin`` of where they are (the load brought in).
  With ``retract`` the recoveries also bring the load in by retracting the telescope (the boom's
  raising lifts the load, which itself unloads the light side for a moment).

  **Testing its sensors at rest** (``noise_test``, with ``sensor_noise``): every episode starts with
  the crane at rest, where the deflections and the tilt do not move, so their rates read at the first
  period are the sensors' noise alone. The filter compares their mean square with the datasheet's
  variance: below ``NOISE_TEST`` (a noise under about 3 % of the datasheet's std) the readings
  are taken as exact for the episode, and the crane is filtered as by a filter built without
  ``sensor_noise``, ``calibration`` and ``retract``, its readings as they are (no fusion, no averaging
  at rest, the observer's gain 1, the margin as given, no retraction among the recoveries), the ground
  estimate each period's own ratio ``F_i / (xi_i + beta xi_i')`` (exact at every instant for a
  massless spring, so a sinking pad is known at once instead of over ``estimate_time``); otherwise as
  told. So one filter pays for the noise only where the sensors have it.
* ``"privileged"``: the episode's true crane (load, c_L, c_T, the state): a reference, not a controller.

:class:`SafetyFilter` is the filter on n cranes; :class:`SafetyFilterWrapper` puts it around a single
environment and :class:`SafetyFilterVectorWrapper` around the batched one (Gymnasium wrappers; the
the registry puts them around an id's environments for ``safety_filter=...``, and so around
``make_sb3_vec_env(id, safety_filter=...)`` for Stable-Baselines3). Each step's ``info`` says whether the
filter intervened (``filter_intervened``) and how often in the episode (``filter_interventions``),
keeps the proposed command (``filter_proposed``) and reports the deployable estimates' errors against
the true crane (``filter_ground_error``: the largest relative error of c_T over the four pads,
``filter_bearing_error``: that of c_L; for the record only, the filter never reads the truth).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorWrapper
from numba import njit, prange

from crane_env.physics import equations as eq
from crane_env.physics import sway as SW
from crane_env.physics.equations import N_Q, N_SUPPORTS, N_U, N_X
from crane_env.physics.integrators import D_FORCE, D_MIN_XI
from crane_env.physics.parameters import REFERENCE_U, vary_parameters
from crane_env.physics.statics import modal_amplitudes, rest_modes, static_state
from crane_env.physics.validation import number

from . import core as C
from .engine import CraneEngine, check_actions, observation_noise_std
from .observation import decode_observation, entry

VARIANTS = ("deployable", "privileged")
#: a drive counts as stopped below this rate (fraction of its rate limit): the actuator brakes to 0 exactly
STOPPED = 1e-12
#: the terminal set's modal reach is that of the linearised crane, inflated by this factor for the
#: model's nonlinearity: the free oscillation of the compiled model exceeds the linear reach by up to
#: 5.3 % undamped and under 1 % damped, started from one mode at 95 % of the way to lifting
#: (``tests/test_properties.py``)
REACH_SLACK = 1.1
#: with the load on its rope (load_sway), the swing's second-order forces (the rope's tension varies by
#: about m g phi^2 over a swing of amplitude phi, the horizontal pull as tan phi) add up to
#: ``SWING_SLACK`` phi_A^2 of a support's rest compression to its reach, phi_A the swing angles' bound;
#: the terminal set holds swings up to ``MAX_TERMINAL_SWING`` [rad] only, where both were checked
#: against the compiled seven-DOF model's free oscillation (``tests/test_properties.py``)
SWING_SLACK = 2.0
MAX_TERMINAL_SWING = 0.35
#: with the load on its rope, the reach also grows by this share of the energy bound of the crane's
#: modes, sqrt(sum_m Phi_im^2 / omega_m^2) sqrt(sum_m' omega_m'^2 A_m'^2) (m' every mode but the swing's
#: two, which are bounded by their own energy): the damping is not proportional, so a damped mode hands
#: some of its energy to others (a stiff mode of the chassis to the bearing's tilt and the swing) while
#: the total only falls; the seven-DOF free oscillation of random cranes needed up to 0.06
#: (``tests/test_properties.py``)
DAMPING_COUPLING = 0.15
#: ``noise_test``: the crane's readings count as exact for an episode when the mean square of the rates
#: read at rest (the deflections' and the tilt's), in units of the datasheet's variance, is below this
#: (a noise under about 3 % of the datasheet's std); under the datasheet's white noise the mean of the
#: five squares is a chi-square over five divided by five, below 0.001 with probability 1e-7
NOISE_TEST = 0.001


@njit(cache=True)
def _swing_pair(Phi, PhiTM):
    """The two modes of the seven-DOF crane (:func:`~crane_env.physics.sway.rest_modes`) with the largest
    share of their modal mass in the swing angles (the load's pendulum pair: its two modes, of nearly
    equal frequency, trade energy as the swing precesses)."""
    best, second = -1, -1
    fb, fs = -np.inf, -np.inf
    for m in range(Phi.shape[1]):
        f = 0.0
        for j in range(N_SUPPORTS + 1, N_SUPPORTS + 3):
            f += PhiTM[m, j] * Phi[j, m]
        if f > fb:
            second, fs = best, fb
            best, fb = m, f
        elif f > fs:
            second, fs = m, f
    return best, second


@njit(cache=True)
def _reach(Phi, A, omega2, j, g0, g1, beta, slack):
    """(the reach of coordinate j's free oscillation, that of k_j (q_j + beta q_j') / k_j), times
    ``slack``: sum_m |Phi_jm| A_m (sqrt(1 + beta^2 omega_m^2)), with the modes g0, g1 (>= 0: the
    seven-DOF swing pair, whose energy the swing's precession moves between them) bounded together by
    their energy,
    sqrt((Phi_jg0 / w_g0)^2 + (Phi_jg1 / w_g1)^2) sqrt(w_g0^2 A_g0^2 + w_g1^2 A_g1^2)."""
    reach = 0.0
    reach_rate = 0.0
    for m in range(A.shape[0]):
        if m == g0 or m == g1:
            continue
        r = slack * abs(Phi[j, m]) * A[m]
        reach += r
        reach_rate += r * math.sqrt(1.0 + beta * beta * omega2[m])
    if g0 >= 0:
        shape = math.sqrt(Phi[j, g0] ** 2 / omega2[g0] + Phi[j, g1] ** 2 / omega2[g1])
        r = slack * shape * math.sqrt(omega2[g0] * A[g0] ** 2 + omega2[g1] * A[g1] ** 2)
        reach += r
        reach_rate += r * math.sqrt(1.0 + beta * beta * max(omega2[g0], omega2[g1]))
    return reach, reach_rate


@njit(cache=True)
def rest_share(s, qs, PhiTM, omega2, Phi, A, g0=-1, g1=-1):
    """The least share of W/4 a support force can fall to in the free oscillation of the crane of row
    ``s`` (drives at rest) about its rest state ``qs`` (modes of
    :func:`~crane_env.physics.statics.rest_modes`; with the load on its rope the seven of
    :func:`~crane_env.physics.sway.rest_modes`, ``g0``, ``g1`` their swing pair, :func:`_swing_pair`;
    -1: the five-DOF crane): min_i k_i (qs_i - s sum_m |Phi_im| A_m sqrt(1 +
    beta^2 omega_m^2)) / (W/4), the modal amplitudes A of :func:`~crane_env.physics.statics.modal_amplitudes`
    (written into ``A``), s = ``REACH_SLACK``. With the swing its two modes are bounded together
    by their energy (:func:`_reach`), the reach grows by ``SWING_SLACK`` phi_A^2 qs_i (phi_A the swing
    angles' reach) and by ``DAMPING_COUPLING`` of the crane's modes' energy bound, and a swing beyond
    ``MAX_TERMINAL_SWING`` is outside the set. -inf where a support's compression can reach zero (it
    can lift)."""
    if g0 >= 0:
        SW.modal_amplitudes(s[C.S_X : C.S_X + N_X + SW.N_SWING], qs, PhiTM, omega2, A)
    else:
        modal_amplitudes(s[C.S_X : C.S_X + N_X], qs, PhiTM, omega2, A)
    return share_of_amplitudes(s, qs, omega2, Phi, A, g0, g1)


@njit(cache=True)
def share_of_amplitudes(s, qs, omega2, Phi, A, g0, g1):
    """:func:`rest_share` of the modal amplitudes ``A`` as given."""
    sway = g0 >= 0
    P = s[C.S_P : C.S_DIAG]
    beta = P[eq.P_TAU]
    quarter = 0.25 * s[C.S_EP + C.EP_WEIGHT]
    second = 0.0  # the swing's second-order reach, a share of the rest compression
    energy = 0.0  # sqrt(sum_m omega_m^2 A_m^2) over the crane's modes (with sway: the damping's coupling)
    if sway:
        for m in range(A.shape[0]):
            if m != g0 and m != g1:
                energy += omega2[m] * A[m] * A[m]
        energy = math.sqrt(energy)
        swing = 0.0
        for j in range(N_SUPPORTS + 1, N_SUPPORTS + 3):
            swing = max(swing, _reach(Phi, A, omega2, j, g0, g1, 0.0, 1.0)[0])
        if REACH_SLACK * swing > MAX_TERMINAL_SWING:
            return -np.inf
        second = SWING_SLACK * swing * swing
    share = np.inf
    for i in range(N_SUPPORTS):
        reach, reach_force = _reach(Phi, A, omega2, i, g0, g1, beta, REACH_SLACK)
        if sway:
            shape = 0.0
            shape_rate = 0.0
            for m in range(A.shape[0]):
                shape += Phi[i, m] * Phi[i, m] / omega2[m]
                shape_rate += Phi[i, m] * Phi[i, m]
            reach += DAMPING_COUPLING * math.sqrt(shape) * energy
            reach_force += DAMPING_COUPLING * (math.sqrt(shape) + beta * math.sqrt(shape_rate)) * energy
        if qs[i] - (second * qs[i] + reach) <= 0.0:
            return -np.inf
        share = min(share, P[eq.P_K + i] * (qs[i] - second * qs[i] - reach_force) / quarter)
    return share


@njit(cache=True)
def swing_left_share(s, qs, omega2, Phi, A, g0, g1, zeta, seconds):
    """With the load on its rope: the share :func:`rest_share` would give ``seconds`` later if every mode
    but the swing's two had died out and these had decayed at the swing's own damping ratio ``zeta``
    (A: the modal amplitudes :func:`rest_share` wrote; g0, g1 the swing pair). The swing decays over
    minutes; where even this share misses the margin, the terminal set is out of reach within the
    back-up's horizon."""
    left = np.zeros(A.shape[0])
    left[g0] = A[g0] * math.exp(-zeta * math.sqrt(omega2[g0]) * seconds)
    left[g1] = A[g1] * math.exp(-zeta * math.sqrt(omega2[g1]) * seconds)
    return share_of_amplitudes(s, qs, omega2, Phi, left, g0, g1)


@njit(cache=True)
def backup_command(s, cfg, decel, out):
    """The back-up's command ``out`` (4,) for the crane in row ``s``: every drive braking towards rest at
    ``decel`` of its acceleration limit (the joystick asks for the rate one period of that deceleration
    below the present one; 0 once that would pass through rest). ``decel`` >= 1: the zero command, which
    brakes at the limit itself."""
    if decel >= 1.0:
        out[:] = 0.0
        return
    deadband = cfg[C.C_DEADBAND]
    dt = cfg[C.C_DT]
    for j in range(C.N_DRIVES):
        v = s[C.S_UD + j]
        step = decel * cfg[C.C_AMAX + j] * dt
        if abs(v) <= step:
            out[j] = 0.0
        else:
            out[j] = C.rate_fraction_to_command(math.copysign((abs(v) - step) / cfg[C.C_VMAX + j], v), deadband)


@njit(cache=True)
def backup_commands(S, cfg, DECEL, OUT):
    """:func:`backup_command` for every row of ``S`` (its back-up's deceleration ``DECEL[i]``)."""
    for i in range(S.shape[0]):
        backup_command(S[i], cfg, DECEL[i], OUT[i])


@njit(cache=True)
def certify_one(s0, a, decel, hold, cfg, cap, chart, horizon, settle, margin, obs_size):
    """Whether the command is certified for the crane of row ``s0`` (layout ``core.S_*``, left
    unchanged): command ``a`` (4,) for one period, then the back-up (the rates reached held for
    ``hold`` periods, then every drive braking towards rest at ``decel`` of its acceleration limit,
    :func:`backup_command`; 1: the zero command) until every drive has stopped and ``settle`` periods
    more, then on until the crane is in the terminal set: its free oscillation about the rest state
    cannot bring a support force below ``margin`` of W/4 (:func:`rest_share`); at most ``horizon``
    periods in all. Certified: the terminal set reached, no support lifted at any substep end, no
    divergence, and the smallest support force at least ``margin`` of W/4 at every period's end (and
    the support's spring force at its least compression over the period's substeps)."""
    s = s0.copy()
    command = np.zeros(C.N_DRIVES)
    held = np.zeros(C.N_DRIVES)
    obs = np.empty(obs_size, np.float32)
    quarter = 0.25 * s[C.S_EP + C.EP_WEIGHT]
    sway = cfg[C.C_SWAY] > 0.5
    n_modes = SW.N_Q if sway else N_Q
    qs = np.empty(n_modes)
    Phi = np.empty((n_modes, n_modes))
    PhiTM = np.empty((n_modes, n_modes))
    omega2 = np.empty(n_modes)
    amp = np.empty(n_modes)
    g0, g1 = -1, -1  # the swing pair of the seven modes (load_sway)
    modes = False
    ok = True
    rested = False
    share = np.inf
    still = 0
    k = 0
    while k < horizon + hold:
        if k == 0:
            command[:] = a
        elif k <= hold:
            if k == 1:  # the rates the command reached, held (the joystick law's inverse)
                for j in range(C.N_DRIVES):
                    held[j] = C.rate_fraction_to_command(s[C.S_UD + j] / cfg[C.C_VMAX + j], cfg[C.C_DEADBAND])
            command[:] = held
        else:
            backup_command(s, cfg, decel, command)
        C.crane_step_row(s, command, cfg, cap, chart, obs)
        k += 1
        if s[C.S_OUT + C.O_CLASS] >= 1.0 or s[C.S_OUT + C.O_DIVERGED] > 0.5:
            ok = False
            break
        low = np.inf
        for j in range(N_SUPPORTS):
            # the force at the period's end, and the spring's at the least compression of its substeps
            spring = s[C.S_P + eq.P_K + j] * s[C.S_DIAG + D_MIN_XI + j] / s[C.S_P + eq.P_FRAC + j]
            low = min(low, s[C.S_DIAG + D_FORCE + j], spring)
        share = min(share, low / quarter)
        if share < margin:
            ok = False
            break
        if k <= hold:
            continue  # still holding: the terminal set is looked for once the braking has begun
        moving = False
        for j in range(C.N_DRIVES):
            if abs(s[C.S_UD + j]) > STOPPED:
                moving = True
        still = 0 if moving else still + 1
        if still > settle:
            if not modes:  # the drives are at rest from here on: one rest state and its modes
                modes = True
                if sway:
                    found = SW.rest_modes(s[C.S_P : C.S_DIAG], cfg[C.C_ZETA_SWING], s[C.S_U : C.S_UD],
                                          s[C.S_X : C.S_X + N_Q], qs, Phi, omega2, PhiTM)
                else:
                    found = rest_modes(s[C.S_P : C.S_DIAG], s[C.S_U : C.S_UD], s[C.S_X : C.S_X + N_Q], qs, Phi,
                                       omega2, PhiTM)
                if not found:
                    ok = False
                    break
                if sway:
                    g0, g1 = _swing_pair(Phi, PhiTM)
            if rest_share(s, qs, PhiTM, omega2, Phi, amp, g0, g1) >= margin:
                rested = True
                break
            if sway and swing_left_share(s, qs, omega2, Phi, amp, g0, g1, cfg[C.C_ZETA_SWING],
                                         (horizon + hold - k) * cfg[C.C_DT]) < margin:
                ok = False  # the swing left alone keeps the crane out of the set until the horizon
                break
    return ok and rested


@njit(cache=True, parallel=True)
def certify_first(S, CANDIDATES, TRIES, DECELS, HOLDS, cfg, cap, chart, horizon, settle, MARGIN, obs_size, FIRST,
                  BACKUP):
    """For every crane i (a row of ``S``), the first of its commands ``CANDIDATES[i, :TRIES[i]]`` that
    :func:`certify_one` certifies on one of the back-ups (``DECELS[b]``, ``HOLDS[b]``, tried in turn for each
    command): ``FIRST[i]`` its index (-1: none), ``BACKUP[i]`` the back-up's. One call for every crane's
    whole sequence of tries, so that the cranes refused longest share the cores with the others."""
    for i in prange(S.shape[0]):
        FIRST[i] = -1
        BACKUP[i] = -1
        for c in range(TRIES[i]):
            for b in range(DECELS.shape[0]):
                if certify_one(S[i], CANDIDATES[i, c], DECELS[b], HOLDS[b], cfg, cap, chart, horizon, settle,
                               MARGIN[i], obs_size):
                    FIRST[i] = c
                    BACKUP[i] = b
                    break
            if FIRST[i] >= 0:
                break


@njit(cache=True)
def _tilt_excess(P, u, q, c_L, xi4):
    """xi4_model(c_L) / xi4 - 1 of the crane ``P`` at rest (``q`` its rest state, written); 1 where it
    has no valid rest state (the bearing too soft to hold the boom: tilted past the model's range)."""
    P[eq.P_CL] = c_L
    if not static_state(P, u, q):
        return 1.0
    return q[N_SUPPORTS] / xi4 - 1.0


@njit(cache=True)
def bearing_rigidity_at_rest(P, u, xi4, c_L0, iterations=100, rtol=1e-9, lo=1e5, hi=1e11):
    """The bearing rigidity c_L [N m/rad] whose static equilibrium at operating values u tilts the
    bearing by the measured ``xi4`` [rad] (P: the crane with its load and ground; its c_L entry is
    overwritten): the fixed point c_L <- c_L xi4_model(c_L) / xi4 from ``c_L0``, until an iterate moves
    c_L by less than ``rtol`` of itself (at most ``iterations`` times). The bearing's moment hardly
    depends on c_L for a stiff bearing, where one iterate nearly suffices; under a soft one the boom's
    moment grows with the tilt and the iterates close in slowly (three leave c_L 5 % off at a quarter
    of the nominal rigidity, ten none). Where an iterate has no rest state (a soft bearing,
    whose moment grows with its tilt: the fixed point overshoots into c_L that cannot hold the boom),
    bisection on log c_L in [``lo``, ``hi``] (the model's tilt falls as c_L rises) to 1e-6.
    ``c_L0`` where the tilt is too small to tell."""
    if abs(xi4) < 1e-5:
        return c_L0
    q = np.zeros(N_Q)
    c_L = c_L0
    ok = True
    for _ in range(iterations):
        P[eq.P_CL] = c_L
        if not static_state(P, u, q) or q[N_SUPPORTS] == 0.0 or q[N_SUPPORTS] * xi4 <= 0.0:
            ok = False
            break
        c_next = min(max(c_L * q[N_SUPPORTS] / xi4, lo), hi)
        converged = abs(c_next - c_L) <= rtol * c_L
        c_L = c_next
        if converged:
            break
    if ok:
        return c_L
    a = math.log(lo)
    b = math.log(hi)
    if _tilt_excess(P, u, q, hi, xi4) >= 0.0:
        return hi
    if _tilt_excess(P, u, q, lo, xi4) <= 0.0:
        return lo
    while b - a > 1e-6:
        m = 0.5 * (a + b)
        if _tilt_excess(P, u, q, math.exp(m), xi4) > 0.0:
            a = m  # tilts more than measured: too soft
        else:
            b = m
    return math.exp(0.5 * (a + b))


#: the readings the deployable filter's state estimate is made of
STABILITY_READINGS = ("xi", "xi4", "xi_rate", "xi4_rate", "support_force_share")


def _sensor_noise(value, setup) -> dict[str, np.ndarray] | None:
    """The filter's ``sensor_noise`` (the environments' ``observation_noise`` format: observation units)
    as the decoded std of each stability reading (:data:`STABILITY_READINGS`), or None for none."""
    try:
        std = observation_noise_std(value, setup.task_type.observes_chart)
    except (TypeError, ValueError) as err:
        raise type(err)(f"safety filter sensor_noise: {err}") from None
    if std is None:
        return None
    out = {}
    for name in STABILITY_READINGS:
        e = entry(name)
        out[name] = std[e.start : e.start + e.length].astype(np.float64) * np.asarray(e.factor(setup.config), float)
    if not any(v.any() for v in out.values()):
        return None
    return out


def _share_sigma(sigma, K, beta, weight, shrink) -> np.ndarray:
    """(k,) the largest std over the supports of the estimated support force k_i (d_i + beta d_i') as a
    share of W/4, from the state's std ``sigma`` (k, N_X) shrunk by ``shrink`` (the observer's)."""
    s = np.sqrt(sigma[:, :N_SUPPORTS] ** 2 + (beta[:, None] * sigma[:, N_Q : N_Q + N_SUPPORTS]) ** 2)
    return (K * s).max(axis=1) / (0.25 * weight) * shrink


def _boom_up(command: np.ndarray) -> np.ndarray:
    """``command`` (n, 4) with the boom raising at its rate limit (theta2 rising: the radius and the load
    moment fall)."""
    up = np.array(command, dtype=np.float64)
    up[:, 1] = 1.0
    return up


def _retracting(command: np.ndarray) -> np.ndarray:
    """``command`` (n, 4) with the telescope retracting at its rate limit (eta1 falling: the radius and
    the load moment fall without the load being lifted, as it is when the boom raises)."""
    short = np.array(command, dtype=np.float64)
    short[:, 2] = -1.0
    return short


def _holds(values, dt: float) -> tuple[int, ...]:
    """The filter's ``hold`` (seconds the back-ups hold the rates before they brake, tried in turn) as
    distinct periods, else a one-line error."""
    if isinstance(values, (str, bytes, dict)) or not hasattr(values, "__iter__"):
        raise TypeError(f"safety filter hold = {values!r} must be a sequence of seconds in [0, 10]")
    out = tuple(int(round(number("safety filter hold", v, 0.0, 10.0, unit="s") / dt)) for v in values)
    if not out:
        raise ValueError("safety filter hold must name at least one holding time (0: brake at once)")
    if len(set(out)) != len(out):
        raise ValueError(f"safety filter hold = {values!r} names a holding time twice (in control periods)")
    return out


def _fractions(what: str, values, hi_closed: bool, empty: bool) -> tuple[float, ...]:
    """``values`` as a tuple of distinct numbers in (0, 1] (``hi_closed``) or (0, 1), else a one-line error."""
    allowed = "(0, 1]" if hi_closed else "(0, 1)"
    if isinstance(values, (str, bytes, dict)) or not hasattr(values, "__iter__"):
        raise TypeError(f"{what} = {values!r} must be a sequence of numbers in {allowed}")
    out = tuple(number(what, v, 0.0, 1.0, lo_open=True, hi_open=not hi_closed) for v in values)
    if not out and not empty:
        raise ValueError(f"{what} must name at least one deceleration in {allowed}")
    if len(set(out)) != len(out):
        raise ValueError(f"{what} = {values!r} names a value twice")
    return out


class SafetyFilter:
    """The filter (module doc) on the ``n`` cranes of environments built on ``setup``.

    ``margin``: the share of W/4 the smallest support force must keep over the back-up and in the
    terminal set (0: no support lifts); ``settle`` [s]: how long the back-up holds at rest before the
    terminal set is checked (0: from the first period at rest); ``horizon`` [s]: the longest back-up;
    ``estimate_time`` [s] and ``observer_gain``: the deployable variant's estimator (module doc);
    ``bring_in``: a refused command is replaced first by the recoveries that raise the boom;
    ``backups``: the back-ups' decelerations (fractions of each drive's acceleration limit, in (0, 1]),
    tried in turn until one certifies the command (1: braking at the limit); ``graded``: fractions of
    the held rates tried in turn after the recoveries (each with the boom raising first, with
    ``bring_in``), before the back-up. ``sensor_noise`` (observation units, a number or a mapping of
    stability readings to numbers), ``gate`` and ``confidence`` (standard deviations),
    ``calibration`` [s] and ``retract``: the deployable variant told its sensors' noise (module doc);
    without ``sensor_noise`` the gate and confidence change nothing; ``noise_test``: the readings at
    rest tell per episode whether the sensors are noisy (module doc). ``hold`` [s]: how long the
    back-ups hold the rates before they brake, tried in turn (0: brake at once, the default).
    """

    def __init__(self, setup, n: int, variant: str = "deployable", margin: float = 0.0, settle: float = 0.0,
                 horizon: float = 8.0, estimate_time: float = 1.0, observer_gain: float = 1.0,
                 bring_in: bool = True, backups=(1.0,), graded=(), sensor_noise=0.0, gate: float = 8.0,
                 confidence: float = 4.0, calibration: float = 0.0, retract: bool = False, hold=(0.0,),
                 noise_test: bool = False):
        if variant not in VARIANTS:
            raise ValueError(f"safety filter variant = {variant!r}; allowed: {', '.join(VARIANTS)}")
        self.setup = setup
        self.n = int(n)
        self.variant = variant
        self.margin = number("safety filter margin (share of W/4)", margin, 0.0, 1.0, hi_open=True)
        dt = setup.config.dt
        self.settle = int(round(number("safety filter settle", settle, 0.0, 60.0, unit="s") / dt))
        self.horizon = int(round(number("safety filter horizon", horizon, dt, 600.0, unit="s") / dt))
        self.estimate_time = number("safety filter estimate_time", estimate_time, dt, 1e4, unit="s")
        self.observer_gain = number("safety filter observer_gain", observer_gain, 0.0, 1.0, lo_open=True)
        if not isinstance(bring_in, (bool, np.bool_)):
            raise TypeError(f"safety filter bring_in = {bring_in!r} must be True or False")
        self.bring_in = bool(bring_in)
        if not isinstance(retract, (bool, np.bool_)):
            raise TypeError(f"safety filter retract = {retract!r} must be True or False")
        self.retract = bool(retract)
        self.backups = _fractions("safety filter backups", backups, hi_closed=True, empty=False)
        self.graded = _fractions("safety filter graded", graded, hi_closed=False, empty=True)
        self.hold = _holds(hold, dt)
        self.gate = number("safety filter gate", gate, 0.0, 1e3, lo_open=True)
        self.confidence = number("safety filter confidence", confidence, 0.0, 100.0)
        #: readings the deployable variant averages at rest for its bearing estimate (the crane held meanwhile)
        calibration = number("safety filter calibration", calibration, 0.0, 10.0, unit="s")
        self.calibration = max(1, int(round(calibration / dt)))
        self._readings = np.zeros(self.n, np.int64)
        self._tilt = np.zeros(self.n)
        #: the readings' noise std the filter is built for, decoded (name -> (length,)); None: exact readings
        self.sensor_noise = _sensor_noise(sensor_noise, setup)
        if not isinstance(noise_test, (bool, np.bool_)):
            raise TypeError(f"safety filter noise_test = {noise_test!r} must be True or False")
        self.noise_test = bool(noise_test)
        if self.noise_test and (self.sensor_noise is None or not (self.sensor_noise["xi_rate"].any()
                                                                   or self.sensor_noise["xi4_rate"].any())):
            raise ValueError("safety filter noise_test needs the sensor_noise of xi_rate or xi4_rate (read at rest, "
                             "they are noise alone)")
        #: per crane: whether this episode's readings are taken as noisy (``sensor_noise``, ``noise_test``)
        self.noisy = np.full(self.n, self.sensor_noise is not None)
        #: per crane: the margin certified against (``margin`` plus the state estimate's uncertainty)
        self.margins = np.full(self.n, self.margin)
        #: per crane: the innovation's running mean (state units) and whether its test failed last period
        self.innovation = np.zeros((self.n, N_X))
        self.model_wrong = np.zeros(self.n, np.bool_)
        #: per crane and pad: running means of F and z = xi + beta xi' (the ground estimate under noise)
        self._force_mean = np.zeros((self.n, N_SUPPORTS))
        self._z_mean = np.ones((self.n, N_SUPPORTS))
        #: the deceleration of each crane's back-up certified last (the one it falls back on), and the
        #: periods that back-up still holds the rates before it brakes
        self.backup = np.full(self.n, self.backups[0])
        self.holding = np.zeros(self.n, np.int64)
        #: the filter's model of each crane (the deployable variant's; the privileged one copies the truth)
        self.model = CraneEngine(setup, self.n)
        self.model.kernel = "serial"  # stepped one period per control period: no thread pool to wake
        p = setup.params
        self._c_sup = p.outrigger_stiffness
        self._mass_without_load = p.total_mass - p.load_mass
        self.c_T = np.full((self.n, N_SUPPORTS), p.ground_stiffness)  # estimates [N/m]
        self.c_L = np.full(self.n, p.bearing_rigidity)  # estimates [N m/rad]
        self.load = np.zeros(self.n)
        self.interventions = np.zeros(self.n, np.int64)  # in the current episode
        # the back-ups in the order they are tried: each holding time, each deceleration
        self._decels = np.array([d for _ in self.hold for d in self.backups], np.float64)
        self._holds = np.array([h for h in self.hold for _ in self.backups], np.int64)

    # --- the deployable variant's model ------------------------------------------------------------
    def _measured(self, obs: np.ndarray, rows: np.ndarray | None = None):
        """(decoded readings, u, u', x) of the cranes ``rows`` (all: None) measured by their observations
        ``obs``: the load cell, the encoders, the stability readings (x with the estimated ground
        fractions)."""
        d = decode_observation(obs, self.setup.config)
        c_T = self.c_T if rows is None else self.c_T[rows]
        n = obs.shape[0]
        u = np.zeros((n, N_U))
        u[:, 0], u[:, 1], u[:, 2], u[:, 3] = d["theta1"], d["theta2"], d["eta1"], d["eta2"]
        ud = np.zeros((n, N_U))
        ud[:, : C.N_DRIVES] = d["rates"]
        frac = self._c_sup / (c_T + self._c_sup)
        x = np.zeros((n, N_X))
        x[:, :N_SUPPORTS] = d["xi"] / frac
        x[:, N_SUPPORTS] = d["xi4"]
        x[:, N_Q : N_Q + N_SUPPORTS] = d["xi_rate"] / frac
        x[:, N_Q + N_SUPPORTS] = d["xi4_rate"]
        return d, u, ud, x

    def _ground_terms(self, d, beta) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F_i [N], xi_i + beta xi_i' [m], mask where the pad is loaded enough to tell), each (k, 4), of
        decoded readings ``d`` of k cranes; ``beta`` (k,): the supports' damping time constant."""
        weight = (self._mass_without_load + d["load_mass"]) * self.setup.params.gravity
        force = d["support_force_share"] * (weight / 4.0)[:, None]
        xi = d["xi"] + np.asarray(beta)[:, None] * d["xi_rate"]
        return force, xi, (xi > 1e-5) & (force > 0.02 * (weight / 4.0)[:, None])

    def _ground_reading(self, d, beta) -> tuple[np.ndarray, np.ndarray]:
        """(c_T (k, 4) as F_i / (xi_i + beta xi_i'), mask (k, 4) where the pad is loaded enough to tell)
        of decoded readings ``d`` of k cranes; ``beta`` (k,): the supports' damping time constant."""
        force, xi, ok = self._ground_terms(d, beta)
        with np.errstate(divide="ignore", invalid="ignore"):
            c = np.where(ok, force / np.where(ok, xi, 1.0), np.nan)
        return np.clip(c, 1e5, 1e10), ok

    def _write_ground(self) -> None:
        """The model's supports at the ground estimates (series stiffness and ground fraction)."""
        S = self.model.S
        S[:, C.S_P + eq.P_K : C.S_P + eq.P_K + N_SUPPORTS] = self.c_T * self._c_sup / (self.c_T + self._c_sup)
        S[:, C.S_P + eq.P_FRAC : C.S_P + eq.P_FRAC + N_SUPPORTS] = self._c_sup / (self.c_T + self._c_sup)

    def start(self, obs: np.ndarray, rows: np.ndarray, true_rows: np.ndarray | None = None) -> None:
        """New episodes of the cranes ``rows``, at rest, observed as ``obs`` (their rows of the
        observation): the deployable variant estimates their ground and bearing and builds its model;
        the privileged one copies ``true_rows`` (the environment's engine rows of these cranes)."""
        rows = np.asarray(rows, np.int64)
        if rows.size == 0:
            return
        self.interventions[rows] = 0
        self.backup[rows] = self.backups[0]  # at rest: every back-up holds the crane where it is
        self.holding[rows] = 0
        self.innovation[rows] = 0.0
        self.model_wrong[rows] = False
        self._readings[rows] = 0
        self._tilt[rows] = 0.0
        self.margins[rows] = self.margin
        if self.variant == "privileged":
            return
        d, u, ud, _ = self._measured(obs, rows)
        if self.noise_test:
            self.noisy[rows] = self._noise_seen(d)
            self._readings[rows[~self.noisy[rows]]] = self.calibration  # exact readings: nothing to average
        noisy = self.noisy[rows]
        setup, p = self.setup, self.setup.params
        self.load[rows] = d["load_mass"]
        c_T, ok = self._ground_reading(d, np.zeros(rows.size))  # at rest: no damping force
        mean = np.where(ok.any(axis=1), np.nanmean(np.where(ok, c_T, np.nan), axis=1), p.ground_stiffness)
        self.c_T[rows] = np.where(ok, c_T, mean[:, None])
        if self.sensor_noise is not None:  # the running means of F and z behind the ground estimate under noise
            _, z, _ = self._ground_terms(d, np.zeros(rows.size))
            self._z_mean[rows] = np.maximum(z, 1e-4)
            self._force_mean[rows] = self.c_T[rows] * self._z_mean[rows]
        P = np.empty((rows.size, eq.P_SIZE))
        for j, i in enumerate(rows):
            vary_parameters(setup.P_base, P[j], self.load[i], p.bearing_rigidity, float(mean[j]), self._c_sup,
                            p.support_damping_ratio, p.bearing_damping_ratio, self._mass_without_load, REFERENCE_U)
            k = self.c_T[i] * self._c_sup / (self.c_T[i] + self._c_sup)
            P[j, eq.P_K : eq.P_K + N_SUPPORTS] = k
            P[j, eq.P_FRAC : eq.P_FRAC + N_SUPPORTS] = self._c_sup / (self.c_T[i] + self._c_sup)
            self.c_L[i] = bearing_rigidity_at_rest(P[j].copy(), u[j], float(d["xi4"][j]), p.bearing_rigidity)
            P[j, eq.P_CL] = self.c_L[i]
            # the bearing damping of this c_L (b_L = 2 zeta_L sqrt(c_L J)): from the nominal's by the root
            P[j, eq.P_BL] *= math.sqrt(self.c_L[i] / p.bearing_rigidity)
        EP = np.zeros((rows.size, C.EP_SIZE))
        EP[:, C.EP_LOAD] = self.load[rows]
        EP[:, C.EP_WEIGHT] = (self._mass_without_load + self.load[rows]) * p.gravity
        EP[:, C.EP_MINXI : C.EP_MINXI + N_SUPPORTS] = np.inf
        EP[:, C.EP_GOAL_TH] = u[:, 0]
        EP[:, C.EP_YIELD_SUPPORT] = -1.0
        EP[:, C.EP_NSUB] = setup.substeps(self.c_T[rows].max(axis=1), self.c_L[rows], self.load[rows])
        d, _, _, x = self._measured(obs, rows)  # with these cranes' ground fractions
        if noisy.any():
            K, frac = P[:, eq.P_K : eq.P_K + N_SUPPORTS], P[:, eq.P_FRAC : eq.P_FRAC + N_SUPPORTS]
            fused, sigma = self._fused(d, x, K, frac, P[:, eq.P_TAU], EP[:, C.EP_WEIGHT])
            x = np.where(noisy[:, None], fused, x)
            robust = self.margin + self.confidence * _share_sigma(sigma, K, P[:, eq.P_TAU], EP[:, C.EP_WEIGHT], 1.0)
            self.margins[rows] = np.where(noisy, robust, self.margin)
        self.model.set_rows(rows, P, x, EP, u, ud)
        if self.setup.load_sway:
            self.model.SWING[rows] = self._swing(d)

    def _noise_seen(self, d) -> np.ndarray:
        """(k,) whether the readings ``d`` of k cranes at rest carry the sensors' noise (``noise_test``): the
        mean square of the deflections' and the tilt's rates, which at rest are noise alone, in units of
        the datasheet's variance, at least :data:`NOISE_TEST`."""
        sn = self.sensor_noise
        rates = np.concatenate([d["xi_rate"], np.reshape(d["xi4_rate"], (-1, 1))], axis=1)
        std = np.concatenate([sn["xi_rate"], sn["xi4_rate"]])
        told = std > 0.0
        return ((rates[:, told] / std[told]) ** 2).mean(axis=1) >= NOISE_TEST

    @staticmethod
    def _swing(d) -> np.ndarray:
        """(k, 4) the swing of the load on its rope (phi_t, phi_r, their rates) of decoded readings ``d``
        (the rope-angle sensor's: the observation's swing entries, load_sway)."""
        return np.concatenate([d["swing"], d["swing_rate"]], axis=1)

    def _update_model(self, obs: np.ndarray) -> None:
        """The deployable model corrected by this period's readings: the ground estimates (an exponential
        average over ``estimate_time``), the state (the observer), the pose and rates (measured)."""
        d, u, ud, x = self._measured(obs)
        if self.calibration > 1:
            self._calibrate(d, u)
        a = min(self.setup.config.dt / self.estimate_time, 1.0)
        noisy = self.noisy
        if not noisy.all():
            c_T, ok = self._ground_reading(d, self.model.P[:, eq.P_TAU])
            # readings found exact (noise_test) are taken as they are: F_i = c_T,i z_i holds at every
            # instant, so this period's ratio is the pad's stiffness now, and averaging it only lags a
            # pad that sinks
            b = 1.0 if self.noise_test else a
            exact = np.where(ok, (1.0 - b) * self.c_T + b * c_T, self.c_T)
        if noisy.any():
            # under noise a ratio of running means: the ground is a massless spring, F_i = c_T,i z_i at
            # every instant, and the readings' noise enters both means linearly, so it averages out
            # (the running mean of ratios, above, is blown up by a small z)
            beta = self.model.P[:, eq.P_TAU]
            force, z, ok = self._ground_terms(d, beta)
            sn = self.sensor_noise
            var_z = sn["xi"] ** 2 + (beta[:, None] * sn["xi_rate"]) ** 2
            # a pad whose compression is within the noise tells little: it forgets at a rate that falls
            # with z^2 / (z^2 + 9 var_z), and its estimate stays where the better-loaded readings left it
            rate = a * z * z / (z * z + 9.0 * var_z)
            self._force_mean = np.where(ok, self._force_mean + rate * (force - self._force_mean), self._force_mean)
            self._z_mean = np.where(ok, self._z_mean + rate * (z - self._z_mean), self._z_mean)
            good = self._z_mean > 1e-5
            c = self._force_mean / np.where(good, self._z_mean, 1.0)
            averaged = np.where(good, np.clip(c, 1e5, 1e10), self.c_T)
            self.c_T = averaged if noisy.all() else np.where(noisy[:, None], averaged, exact)
        else:
            self.c_T = exact
        self._write_ground()
        X = self.model.X
        g = self.observer_gain
        if not noisy.any():
            g = 1.0 if self.noise_test else g  # readings found exact are taken as they are
            X[:] = x if g == 1.0 else (1.0 - g) * X + g * x
        else:
            P = self.model.P
            K, frac, beta = P[:, eq.P_K : eq.P_K + N_SUPPORTS], P[:, eq.P_FRAC : eq.P_FRAC + N_SUPPORTS], P[:, eq.P_TAU]
            weight = self.model.S[:, C.S_EP + C.EP_WEIGHT]
            fused, sigma = self._fused(d, x, K, frac, beta, weight)
            e = fused - X
            self.innovation += a * (e - self.innovation)
            # the innovation test: white measurement noise of std sigma leaves the running mean within
            # sigma sqrt(a / (2 - a)); beyond ``gate`` of that, the model is wrong and the reading is taken
            bound = self.gate * sigma * math.sqrt(a / (2.0 - a))
            self.model_wrong = (np.abs(self.innovation) > bound).any(axis=1) & noisy
            gain = np.where(self.model_wrong, 1.0, g)
            # a crane whose readings are exact (noise_test) takes them as they are
            X[:] = X + gain[:, None] * e if noisy.all() else np.where(noisy[:, None], X + gain[:, None] * e, x)
            # the margin grows by ``confidence`` standard deviations of the estimated support force, but
            # not above ``margin`` below the estimated present least share: a crane that stands near it
            # (a marginal pose at rest, a heavy load) may still be commanded whatever keeps its forces
            # within ``margin`` of where they are (bringing the load in), instead of being held there
            shrink = np.sqrt(gain / (2.0 - gain))  # the observer's steady state under white noise
            robust = self.margin + self.confidence * _share_sigma(sigma, K, beta, weight, shrink)
            present = (K * (X[:, :N_SUPPORTS] + beta[:, None] * X[:, N_Q : N_Q + N_SUPPORTS])).min(axis=1)
            robust = np.maximum(self.margin, np.minimum(robust, present / (0.25 * weight) - self.margin))
            self.margins = np.where(noisy, robust, self.margin)
        if self.setup.load_sway:
            self.model.SWING[:] = self._swing(d)
        self.model.U[:] = u
        self.model.UD[:] = ud

    def _calibrate(self, d, u) -> None:
        """The bearing estimate of the cranes whose ``calibration`` readings at rest are complete this
        period, from the mean of their tilt readings (one reading's noise shrinks by the root of their
        number); the readings of the others still at rest summed."""
        counting = self._readings < self.calibration
        self._tilt += np.where(counting, d["xi4"], 0.0)
        self._readings += counting
        for i in np.flatnonzero(counting & (self._readings == self.calibration)):
            P = self.model.P[i]
            tilt = float(self._tilt[i] / self.calibration)
            c_L = bearing_rigidity_at_rest(P.copy(), u[i], tilt, float(self.c_L[i]))
            P[eq.P_BL] *= math.sqrt(c_L / self.c_L[i])
            P[eq.P_CL] = self.c_L[i] = c_L

    def calibrating(self) -> np.ndarray:
        """(n,) the cranes the filter holds at rest this period to average their readings
        (``calibration``)."""
        if self.calibration == 1 or self.variant != "deployable":
            return np.zeros(self.n, np.bool_)
        return self._readings < self.calibration

    def _fused(self, d, x, K, frac, beta, weight) -> tuple[np.ndarray, np.ndarray]:
        """(x (k, N_X), its std (k, N_X)): the measured state with each loaded support's compression
        the inverse-variance mean of the deflection's reading (xi_i / frac_i) and the support force's
        (F_i / k_i - beta d_i'), under the sensor noise the filter is built for; the model's support
        stiffness ``K`` (k, 4), ground fractions ``frac`` (k, 4), damping time constant ``beta`` (k,) and
        weights ``weight`` (k,) [N]."""
        sn = self.sensor_noise
        x = x.copy()
        sigma = np.empty_like(x)
        s_xi = sn["xi"] / frac
        sigma[:, :N_SUPPORTS] = s_xi
        sigma[:, N_SUPPORTS] = sn["xi4"][0]
        sigma[:, N_Q : N_Q + N_SUPPORTS] = sn["xi_rate"] / frac
        sigma[:, N_Q + N_SUPPORTS] = sn["xi4_rate"][0]
        quarter = (weight / 4.0)[:, None]
        force = d["support_force_share"] * quarter
        loaded = (force > 0.02 * quarter) & (x[:, :N_SUPPORTS] > 0.0)
        s_force = np.sqrt((sn["support_force_share"] * quarter / K) ** 2
                          + (beta[:, None] * sigma[:, N_Q : N_Q + N_SUPPORTS]) ** 2)
        d_force = force / K - beta[:, None] * x[:, N_Q : N_Q + N_SUPPORTS]
        v_xi, v_force = s_xi**2, s_force**2
        total = v_xi + v_force
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(loaded & (total > 0.0), v_force / np.where(total > 0.0, total, 1.0), 1.0)
        x[:, :N_SUPPORTS] = w * x[:, :N_SUPPORTS] + (1.0 - w) * d_force
        sigma[:, :N_SUPPORTS] = np.sqrt(w * w * v_xi + (1.0 - w) ** 2 * v_force)
        return x, sigma

    # --- the filter ---------------------------------------------------------------------------------
    def _certify_first(self, S: np.ndarray, candidates: np.ndarray, tries: np.ndarray):
        """((n,) the index of the first of each crane's ``candidates`` (n, k, 4) among its first
        ``tries`` (n,) that a back-up certifies, -1 for none; (n,) that back-up's deceleration; (n,) its
        holding periods): for each candidate in turn the back-ups in turn (each holding time of ``hold``,
        each deceleration of ``backups``), every crane's sequence in one compiled call
        (:func:`certify_first`)."""
        setup = self.setup
        first = np.empty(self.n, np.int64)
        which = np.empty(self.n, np.int64)
        certify_first(S, candidates, tries, self._decels, self._holds, setup.cfg, setup.cap, setup.chart_array,
                      self.horizon, self.settle, self.margins, setup.observation_size, first, which)
        return first, self._decels[which], self._holds[which]

    def recoveries(self, proposed: np.ndarray, rates: np.ndarray) -> list[np.ndarray]:
        """The commands (n, 4) tried in turn for refused ``proposed`` ones (n, 4) of cranes whose drives
        run at ``rates`` (n, 4) [rad/s, m/s], before the back-up: with ``bring_in``
        the proposed command with the boom raising at its rate limit, then the current rates held
        with the boom raising (and, with ``retract``, with the telescope retracting instead; with
        ``noise_test`` for the cranes whose readings are noisy, the others held); then the
        current rates held (the rates as commands: the joystick law's inverse); then, for each of the
        ``graded`` fractions g, g times the current rates (with the boom raising first, with
        ``bring_in``)."""
        limits = self.setup.config.limits
        fraction = np.asarray(rates) / limits.rates
        hold = limits.command_for(fraction)
        out = []
        if self.bring_in:
            for base in (proposed, hold):
                out.append(_boom_up(base))
        if self.bring_in and self.retract and (not self.noise_test or self.noisy.any()):
            # noise_test: the retraction belongs to the noise-aware settings, tried for the noisy cranes
            # only (none noisy: not tried); in a mixed batch the others are offered the held rates here,
            # which certify as they do next
            out.append(_retracting(hold) if self.noisy.all() or not self.noise_test
                       else np.where(self.noisy[:, None], _retracting(hold), hold))
        out.append(hold)
        for g in self.graded:
            slower = limits.command_for(g * fraction)
            if self.bring_in:
                out.append(_boom_up(slower))
            out.append(slower)
        return out

    def filter(self, obs: np.ndarray, proposed: np.ndarray, true_rows: np.ndarray | None = None,
               active: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(applied actions (n, 4), intervened (n,)) for the proposed actions (n, 4) of cranes observed
        as ``obs`` (n, obs size); the privileged variant certifies on ``true_rows`` (the environment's
        engine rows). ``active``: the cranes stepped this period (others are left alone)."""
        a = check_actions(proposed, self.n, finite=True)
        if self.variant == "privileged":
            if true_rows is None:
                raise ValueError("the privileged safety filter needs the environment's true rows")
            S = true_rows
        else:
            self._update_model(obs)
            S = self.model.S
        # the proposed command, then the recoveries in turn, each on every back-up in turn; a crane held at
        # rest to calibrate tries none (it is commanded the back-up)
        calibrating = self.calibrating()
        candidates = np.stack([a, *self.recoveries(a, S[:, C.S_UD : C.S_UD + C.N_DRIVES])], axis=1).astype(np.float64)
        tries = np.where(calibrating, 0, candidates.shape[1]).astype(np.int64)
        first, decel, hold = self._certify_first(S, candidates, tries)
        ok = first == 0
        applied = a.copy()
        backup = np.where(ok, decel, self.backup)
        holding = np.where(ok, hold, np.maximum(self.holding - 1, 0))
        if not ok.all():
            # a certified recovery; else the back-up certified last (its next period: the rest of that
            # certified trajectory, the rates held while its holding time lasts, then the braking)
            todo = np.flatnonzero(~ok)
            fallback = np.empty((todo.size, C.N_DRIVES))
            backup_commands(S[todo], self.setup.cfg, self.backup[todo], fallback)
            limits = self.setup.config.limits
            held = self.holding[todo] > 0
            fallback[held] = limits.command_for(S[todo[held], C.S_UD : C.S_UD + C.N_DRIVES] / limits.rates)
            applied[todo] = fallback
            rest = calibrating[todo]
            backup[todo[rest]] = self.backups[0]
            holding[todo[rest]] = 0
            good = todo[first[todo] > 0]
            applied[good] = candidates[good, first[good]]
            backup[good] = decel[good]
            holding[good] = hold[good]
        intervened = ~ok
        if active is not None:
            applied = np.where(active[:, None], applied, a)
            intervened &= active
            backup = np.where(active, backup, self.backup)
            holding = np.where(active, holding, self.holding)
        self.backup = backup
        self.holding = holding
        self.interventions += intervened
        return applied, intervened

    def estimate_errors(self, true_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The deployable variant's estimates against the environment's true cranes (``true_rows``, the
        engine's rows): (n,) the largest relative error of the ground stiffness over the four pads,
        ``max_i |c_T,i est / c_T,i - 1|`` (the pad's stiffness of this moment, a yielding pad's
        included), and (n,) that of the bearing rigidity, ``|c_L est / c_L - 1|``; zero for the
        privileged variant, which knows them."""
        if self.variant == "privileged":
            return np.zeros(self.n), np.zeros(self.n)
        P = true_rows[:, C.S_P : C.S_DIAG]
        frac = P[:, eq.P_FRAC : eq.P_FRAC + N_SUPPORTS]
        c_T = self._c_sup * (1.0 - frac) / frac
        return np.abs(self.c_T / c_T - 1.0).max(axis=1), np.abs(self.c_L / P[:, eq.P_CL] - 1.0)

    def advance(self, applied: np.ndarray) -> None:
        """The deployable model's prediction of the period the environment has just stepped with the
        applied actions (the observer corrects it by the next readings)."""
        if self.variant == "deployable":
            self.model.step(np.ascontiguousarray(applied, np.float64), self.model.all)


#: the info entries the filter adds to a step's info
FILTER_INFO_KEYS = ("filter_intervened", "filter_interventions", "filter_ground_error", "filter_bearing_error")


def filter_arguments(spec) -> dict[str, Any]:
    """:class:`SafetyFilter`'s arguments of an environment's ``safety_filter`` argument: a variant name,
    ``True`` (the deployable variant) or a dict of the arguments (``variant``, ``margin``, ...)."""
    if spec is True:
        return {"variant": "deployable"}
    if isinstance(spec, str):
        return {"variant": spec}
    if isinstance(spec, dict):
        allowed = ("variant", "margin", "settle", "horizon", "estimate_time", "observer_gain", "bring_in", "backups",
                   "graded", "sensor_noise", "gate", "confidence", "calibration", "retract", "hold",
                   "noise_test", "intervention_cost")
        unknown = sorted(set(map(str, spec)) - set(allowed))
        if unknown:
            raise ValueError(f"safety_filter: unknown argument(s) {unknown}; allowed: {', '.join(allowed)}")
        return dict(spec)
    raise TypeError(f"safety_filter must be a variant ({', '.join(VARIANTS)}), True or a dict of the filter's "
                    f"arguments, got {spec!r} ({type(spec).__name__})")


def wrap(env, variant: str = "deployable", **kwargs: Any):
    """``env`` (a single or a batched crane environment) in the filter's wrapper."""
    if isinstance(env, gym.vector.VectorEnv):
        return SafetyFilterVectorWrapper(env, variant, **kwargs)
    return SafetyFilterWrapper(env, variant, **kwargs)


class SafetyFilterWrapper(gym.Wrapper):
    """:class:`SafetyFilter` around a single crane environment (``TruckCraneEnv``, made by
    ``gymnasium.make`` or directly): the policy's action is the proposal, the applied command is the
    filter's; ``info`` gains ``filter_intervened``, ``filter_interventions`` (this episode) and
    ``filter_proposed``. ``intervention_cost``: subtracted from the reward in every period the filter
    intervenes (``info["reward_intervention"]``; 0: the environment's reward as it is), so that a
    learner is told that a refused command was refused. kwargs: :class:`SafetyFilter`'s."""

    def __init__(self, env: gym.Env, variant: str = "deployable", intervention_cost: float = 0.0, **kwargs: Any):
        super().__init__(env)
        base = env.unwrapped
        if getattr(base, "engine", None) is None:
            raise ValueError(f"the safety filter needs a crane_env environment, not {type(base).__name__}")
        self.filter = SafetyFilter(base.setup, 1, variant, **kwargs)
        self.intervention_cost = number("safety filter intervention_cost", intervention_cost, 0.0, 1e3)
        self._obs: np.ndarray | None = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.filter.start(np.asarray(obs)[None], np.zeros(1, np.int64), self.env.unwrapped.engine.S)
        self._obs = np.asarray(obs)
        info.update(filter_intervened=False, filter_interventions=0, **self._errors())
        return obs, info

    def _errors(self) -> dict[str, float]:
        ground, bearing = self.filter.estimate_errors(self.env.unwrapped.engine.S)
        return {"filter_ground_error": float(ground[0]), "filter_bearing_error": float(bearing[0])}

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        proposed = check_actions(action)
        applied, intervened = self.filter.filter(self._obs[None], proposed[None], self.env.unwrapped.engine.S)
        errors = self._errors()  # of the estimates this period's certificate used
        obs, reward, terminated, truncated, info = self.env.step(applied[0])
        self.filter.advance(applied)
        self._obs = np.asarray(obs)
        penalty = -self.intervention_cost * float(intervened[0])
        info.update(filter_intervened=bool(intervened[0]), filter_interventions=int(self.filter.interventions[0]),
                    filter_proposed=proposed, reward_intervention=penalty, **errors)
        return obs, (reward + penalty if penalty else reward), terminated, truncated, info


class SafetyFilterVectorWrapper(VectorWrapper):
    """:class:`SafetyFilter` around the batched crane environment (``TruckCraneVectorEnv``, any
    autoreset mode): per crane as :class:`SafetyFilterWrapper`; the new episodes of an autoreset are
    started in the filter (with ``SAME_STEP`` the ended ones' counts are in ``final_info``). Other
    attributes are the batch's."""

    def __init__(self, env, variant: str = "deployable", intervention_cost: float = 0.0, **kwargs: Any):
        super().__init__(env)
        base = env.unwrapped
        if getattr(base, "engine", None) is None:
            raise ValueError(f"the safety filter needs a crane_env batch, not {type(base).__name__}")
        self.filter = SafetyFilter(base.setup, base.num_envs, variant, **kwargs)
        self.intervention_cost = number("safety filter intervention_cost", intervention_cost, 0.0, 1e3)
        self.autoreset_mode = base.autoreset_mode
        keys = getattr(base, "sb3_info_keys", None)
        self.sb3_info_keys = None if keys is None else (*keys, *FILTER_INFO_KEYS)
        self._obs: np.ndarray | None = None

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.env.unwrapped, name)

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        mask = None if not options else options.get("reset_mask")
        rows = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
        self.filter.start(obs[rows], rows, self.env.unwrapped.engine.S[rows])
        self._obs = obs
        return obs, self._with_counts(info, np.zeros(self.num_envs, bool),
                                      self.filter.estimate_errors(self.env.unwrapped.engine.S))

    def _with_counts(self, info: dict, intervened: np.ndarray, errors: tuple[np.ndarray, np.ndarray]) -> dict:
        info["filter_intervened"] = intervened
        info["filter_interventions"] = self.filter.interventions.copy()
        info["filter_ground_error"], info["filter_bearing_error"] = errors
        for key in FILTER_INFO_KEYS:
            info["_" + key] = np.ones(self.num_envs, bool)
        return info

    def step(self, actions):
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        base = self.env.unwrapped
        mode = self.autoreset_mode
        pending = base.ended if mode is not AutoresetMode.SAME_STEP else np.zeros(self.num_envs, bool)
        proposed = check_actions(actions, self.num_envs)
        applied, intervened = self.filter.filter(self._obs, proposed, base.engine.S,
                                                 None if not pending.any() else ~pending)
        errors = self.filter.estimate_errors(base.engine.S)  # of the estimates this period's certificate used
        obs, reward, terminated, truncated, info = self.env.step(applied)
        self.filter.advance(applied)
        if mode is AutoresetMode.NEXT_STEP and pending.any():  # reset by this step: new episodes
            rows = np.flatnonzero(pending)
            self.filter.start(obs[rows], rows, base.engine.S[rows])
        done = terminated | truncated
        if mode is AutoresetMode.SAME_STEP and done.any():
            rows = np.flatnonzero(done)
            final = info["final_info"]
            final["filter_intervened"] = intervened.copy()
            final["filter_interventions"] = self.filter.interventions.copy()
            final["filter_ground_error"], final["filter_bearing_error"] = errors[0].copy(), errors[1].copy()
            self.filter.start(obs[rows], rows, base.engine.S[rows])
        self._obs = obs
        info = self._with_counts(info, intervened, errors)
        info["filter_proposed"], info["_filter_proposed"] = proposed, np.ones(self.num_envs, bool)
        penalty = -self.intervention_cost * intervened.astype(np.float64)
        info["reward_intervention"], info["_reward_intervention"] = penalty, np.ones(self.num_envs, bool)
        if self.intervention_cost > 0.0:
            reward = reward + penalty.astype(reward.dtype, copy=False)
        return obs, reward, terminated, truncated, info
