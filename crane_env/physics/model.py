"""The truck-crane model: parameter vector, static equilibrium, simulation, linearisation.

``CraneModel(params, supports="outriggers" | "tyres", contact="unilateral" | "bilateral", load="hook" |
"pendulum")`` is the entry point. ``simulate(profile, t_end)`` integrates the paper's eq. (6)-(7) from the static
equilibrium at the initial operating values, with the fast fixed-step RK4 (``method="fixed"``) or
``scipy.integrate.solve_ivp`` (``method="reference"``), and returns a :class:`SimulationResult`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import integrate

from . import equations as eq
from .integrators import DIVERGED, MAX_DEFLECTION, MAX_SWING, MAX_TILT, NOT_SPD, OK, integrate_table, observe_many
from .parameters import (  # noqa: F401  (SupportGeometry, chassis_mass_points: re-exported)
    REFERENCE_U,
    SupportGeometry,
    build_parameter_vector,
    chassis_mass_points,
    set_damping,
    support_geometry,
)
from .params import CraneParams
from .profiles import OPERATING_NAMES, OperatingProfile, validate_operating_values
from .stability import StabilitySummary, stability_class, summarize_stability
from .statics import MAX_STATIC_DEFLECTION, MAX_STATIC_TILT, static_state
from .substeps import MAX_SUBSTEPS, POSE_MARGIN, STABILITY_MARGIN, check_substeps, substeps_per_period
from .validation import instance, number

#: most RK4 steps of one ``simulate`` run (its tables take about 370 bytes per step: 1.5 GB)
MAX_SIM_STEPS = 4_000_000

STATE_NAMES = ("d0", "d1", "d2", "d3", "xi4", "phi_t", "phi_r")
LOADS = ("hook", "pendulum")


class SimulationDiverged(RuntimeError):
    """The integration left the model's range (or produced NaN); says when and which coordinate."""


@dataclass
class SimulationResult:
    """Time histories of one run. Arrays are indexed [sample] or [sample, coordinate].

    ``t`` [s]; ``d`` [m] support compressions (state); ``xi`` [m] the paper's ground deflections
    xi0..xi3 (positive = contact); ``xi4`` [rad]; ``xi_dot`` (dxi0..3/dt [m/s], dxi4/dt [rad/s]);
    ``forces`` [N] ground reaction on each support (positive up); ``stability`` per sample
    (0 completely stable, 1 conditionally stable, 2 unstable); ``u``, ``ud`` operating values.
    """

    t: np.ndarray
    state: np.ndarray  # (n, 10): d0..d3, xi4 and their rates; (n, 14) with the swing angles after xi4
    xi: np.ndarray
    forces: np.ndarray
    stability: np.ndarray
    u: np.ndarray
    ud: np.ndarray
    method: str

    @property
    def d(self) -> np.ndarray:
        return self.state[:, :4]

    @property
    def xi4(self) -> np.ndarray:
        return self.state[:, 4]

    @property
    def swing(self) -> np.ndarray:
        """(n, 2): the load's swing angles phi_t, phi_r [rad] (``load="pendulum"``; zero on the hook)."""
        if self.state.shape[1] == 14:
            return self.state[:, 5:7]
        return np.zeros((len(self.t), 2))

    @property
    def xi_all(self) -> np.ndarray:
        """(n, 5): xi0..xi3 [m] and xi4 [rad], the paper's generalized coordinates."""
        return np.column_stack([self.xi, self.state[:, 4]])

    @property
    def xi_dot(self) -> np.ndarray:
        """(n, 5): rates of xi0..xi3 [m/s] and xi4 [rad/s] (xi_i is d_i times a constant per contact state)."""
        ratio = np.divide(self.xi, self.d, out=np.ones_like(self.xi), where=self.d != 0)
        n = self.state.shape[1] // 2
        return np.column_stack([ratio * self.state[:, n : n + 4], self.state[:, n + 4]])

    def summary(self) -> StabilitySummary:
        return summarize_stability(self.t, self.xi, self.forces)


def parameter_vector(params: CraneParams, supports: str = "outriggers", contact: str = "unilateral") -> np.ndarray:
    """The compiled kernels' parameter vector of a crane, damping included (what ``CraneModel(params,
    supports, contact).P`` holds), for any valid data: no substep is chosen, so a crane beyond the
    substep cap still has its statics (:mod:`crane_env.physics.rating`, :mod:`.capacity`).

    Support damping beta = 2 zeta / omega_bounce (c = beta k, stiffness proportional, equal in ground
    and outrigger so that the series pair condenses exactly); bearing damping (Phi2) b_L = 2 zeta_L
    sqrt(c_L J) with J the tilt inertia M[4,4] at the reference pose (:func:`.parameters.set_damping`).
    """
    params = instance("params", params, CraneParams, from_dict=False)
    P = build_parameter_vector(params, supports, contact)
    set_damping(P, params.total_mass, params.support_damping_ratio, params.bearing_damping_ratio, REFERENCE_U)
    return P


def _rate_at(params: CraneParams, geometry: SupportGeometry, P: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """(omega [rad/s], rate [1/s]) at the operating values u: the highest undamped natural frequency
    of (K, M) and the largest eigenvalue modulus of x' = [[0, I], [-M^-1 K, -M^-1 C]] x, with M the
    mass matrix at zero deflection."""
    from scipy.linalg import eigh

    M = np.zeros((5, 5))
    eq.mass_matrix_and_forces_call(np.zeros(5), np.zeros(5), u, np.zeros(6), np.zeros(6), P, M, np.zeros(5))
    K = np.zeros((5, 5))
    K[:4, :4] = np.diag(geometry.stiffness)
    dtau = np.array([-1.0, 1.0, -1.0, 1.0]) / (2.0 * geometry.half_width)
    K[:4, :4] += params.chassis_torsional_stiffness * np.outer(dtau, dtau)
    K[4, 4] = params.bearing_rigidity
    omega = float(np.sqrt(eigh(K, M, eigvals_only=True)[-1]))
    C = np.zeros((5, 5))
    C[:4, :4] = np.diag(P[eq.P_TAU] * geometry.stiffness)  # Phi1: c = beta k on each support
    C[4, 4] = P[eq.P_BL]  # Phi2
    A = np.zeros((10, 10))
    A[:5, 5:] = np.eye(5)
    A[5:, :5] = -np.linalg.solve(M, K)
    A[5:, 5:] = -np.linalg.solve(M, C)
    return omega, float(np.abs(np.linalg.eigvals(A)).max())


def _rates(params: CraneParams, geometry: SupportGeometry, P: np.ndarray) -> tuple[float, float]:
    """(omega_max [rad/s], rate_max [1/s]) of :func:`crane_rates`."""
    omega_max, rate = _rate_at(params, geometry, P, REFERENCE_U)
    rope = min(max(REFERENCE_U[3], params.rope_length_min), params.rope_length_max)
    corner = max(_rate_at(params, geometry, P, np.array([th1, th2, e1, rope, 0.0, 0.0]))[1]
                 for th1 in (0.0, 0.5 * math.pi, math.pi)
                 for th2 in (params.boom_angle_min, params.boom_angle_max)
                 for e1 in (params.boom_base_length, params.boom_length_max))
    return omega_max, max(omega_max, rate, corner * STABILITY_MARGIN / POSE_MARGIN)


def crane_rates(params: CraneParams, supports: str = "outriggers") -> tuple[float, float]:
    """(omega_max, rate_max) of a crane, from the support, twist and bearing stiffness K, the damping C
    and the mass matrix M at zero deflection (no static solve needed; the gravity stiffness left out
    is orders of magnitude smaller): omega_max [rad/s] the highest undamped natural frequency (K, M)
    at the reference pose (``parameters.REFERENCE_U``); rate_max [1/s] the largest modulus of an
    eigenvalue of the first-order system x' = [[0, I], [-M^-1 K, -M^-1 C]] x at the reference pose,
    at least omega_max, and at least STABILITY_MARGIN / POSE_MARGIN (0.8) of that at the corners of
    the boom's range (boom angle and length at their ends, slewed 0, 90 and 180 deg), where the tilt
    inertia is least: so RK4's rate_max h <= 2 at the reference pose keeps |lambda h| <= 2.5 there.
    rate_max exceeds omega_max where a mode is overdamped (the stiffness-proportional support damping
    overdamps the fastest modes first) or where a stiff bearing's tilt mode is fastest at the boom's
    corners; the automatic substep follows rate_max (:mod:`crane_env.physics.substeps`)."""
    params = instance("params", params, CraneParams, from_dict=False)
    return _rates(params, support_geometry(params, supports), parameter_vector(params, supports))


class CraneModel:
    """The five-DOF truck crane of Mijailovic & Selmic with this project's data and choices.

    Parameters
    ----------
    params: crane data (:class:`CraneParams`), default AD-16-like.
    supports: ``"outriggers"`` (working operations) or ``"tyres"`` (travel).
    contact: ``"unilateral"`` (a lifted support carries no force; default) or ``"bilateral"``
        (linear springs that may pull: the paper's reading, where negative xi means lift-off).
    load: ``"hook"`` (the paper's five DOF: the load hangs plumb below the boom tip; default) or
        ``"pendulum"`` (seven DOF: the load swings on its rope, eta2 long, as a spherical pendulum; the
        swing angles phi_t, phi_r follow xi4 in the coordinates, :mod:`crane_env.physics.sway`). Both
        models' equations are generated from the crane's declaration
        (:mod:`crane_env.physics.declared_crane`).
    swing_damping_ratio: the swing's viscous damping ratio zeta (``load="pendulum"``; on the swing
        relative to the slew's heading), 0..0.2; default 0.005, within the 0.1-2 % of lightly damped
        rope pendulums.
    substep: RK4 substep [s] of the fixed-step integrator. Default (None): the largest
        ``SUBSTEP_GRID / n`` (n whole) with ``rate_max * substep <= STABILITY_MARGIN``, where
        rate_max is the crane's fastest rate (the largest eigenvalue modulus of its linearised
        equations, damping included: RK4's stability region holds |lambda h| <= 2.62;
        :mod:`crane_env.physics.substeps`); a ValueError when that takes more than
        ``MAX_SUBSTEPS`` (1024) substeps per 0.1 s. An explicit substep is the caller's choice:
        neither capped nor checked for stability.
    """

    #: automatic substeps divide this interval [s] evenly, so that samples every 0.1 s
    #: (``sample_dt=0.1``) fall on substep ends
    SUBSTEP_GRID = 0.1
    #: rate_max * h allowed for the automatic substep
    STABILITY_MARGIN = STABILITY_MARGIN
    #: most automatic substeps per 0.1 s
    MAX_SUBSTEPS = MAX_SUBSTEPS

    def __init__(self, params: CraneParams | None = None, supports: str = "outriggers",
                 contact: str = "unilateral", substep: float | None = None, load: str = "hook",
                 swing_damping_ratio: float = 0.005):
        self.params = instance("params", params, CraneParams, from_dict=False)
        if load not in LOADS:
            raise ValueError(f"load = {load!r}; allowed: {', '.join(map(repr, LOADS))}")
        self.load = load
        if load == "pendulum" and not self.params.load_mass > 0.0:
            raise ValueError(f"load = 'pendulum' needs params.load_mass > 0 kg (the rope's pendulum is the load), got "
                             f"{self.params.load_mass:g} kg; an empty hook: load = 'hook'")
        #: the free coordinates: d0..d3, xi4 (and phi_t, phi_r with the pendulum)
        self.n_q = 7 if load == "pendulum" else 5
        self.swing_damping_ratio = number("swing_damping_ratio", swing_damping_ratio, 0.0, 0.2)
        if substep is not None:
            substep = number("substep", substep, 1e-5, 0.05, unit="s")
        self.supports = supports
        self.contact = contact
        self.geometry = support_geometry(self.params, supports)
        self.P = parameter_vector(self.params, supports, contact)
        self._sway_p = None
        self.omega_max, self.rate_max = _rates(self.params, self.geometry, self.P)
        if substep is None:
            n = check_substeps(substeps_per_period(self.rate_max, self.SUBSTEP_GRID), self.SUBSTEP_GRID,
                               self.params, self.rate_max, self.omega_max)
            substep = self.SUBSTEP_GRID / n
        self.substep = float(substep)

    def _highest_frequency(self) -> float:
        """Highest undamped natural frequency [rad/s] of the crane at the reference pose
        (:func:`crane_rates`)."""
        return _rates(self.params, self.geometry, self.P)[0]

    @property
    def substeps_per_period(self) -> int:
        """RK4 substeps per ``SUBSTEP_GRID`` interval (SUBSTEP_GRID / substep, rounded)."""
        return max(1, int(round(self.SUBSTEP_GRID / self.substep)))

    # --- damping from the damping ratios (parameter_vector) ----------------------------------------
    @property
    def support_damping_time(self) -> float:
        """beta [s]: support damping coefficient = beta * stiffness."""
        return float(self.P[eq.P_TAU])

    @property
    def bearing_damping(self) -> float:
        """b_L [N m s/rad] of Phi2 = b_L xi4'^2 / 2."""
        return float(self.P[eq.P_BL])

    def without_damping(self) -> CraneModel:
        """A copy with Phi1 = Phi2 = 0 (for energy conservation checks)."""
        other = CraneModel.__new__(CraneModel)
        other.__dict__.update(self.__dict__)
        other.P = self.P.copy()
        other.P[eq.P_TAU] = 0.0
        other.P[eq.P_BL] = 0.0
        other.swing_damping_ratio = 0.0
        other._sway_p = None
        return other

    @property
    def sway_parameters(self) -> np.ndarray:
        """The seven-DOF equations' parameter vector (``P`` and the swing's damping ratio)."""
        from . import sway

        p = self._sway_p
        if (p is None or p[:-1].shape != self.P.shape or np.any(p[:-1] != self.P)
                or p[-1] != self.swing_damping_ratio):
            self._sway_p = sway.parameters(self.P, self.swing_damping_ratio)
        return self._sway_p

    def _five_dof_only(self, what: str) -> None:
        if self.load != "hook":
            raise ValueError(f"{what} is the five-DOF model's (load='hook'); with load={self.load!r} use "
                             "total_energy and mass_matrix_and_forces")

    # --- equations of motion ---------------------------------------------------------------------
    def mass_matrix_and_forces(self, q, qd, u, ud, udd):
        """(M, f) with M q'' = f at one state (q = d0..d3, xi4; and phi_t, phi_r with the pendulum)."""
        if self.load == "pendulum":
            from . import sway

            M = np.zeros((7, 7))
            f = np.zeros(7)
            sway.equations(*(self._coordinates(a, n, name) for a, n, name in
                             ((q, 7, "q"), (qd, 7, "qd"), (u, 6, "u"), (ud, 6, "ud"), (udd, 6, "udd"))),
                           self.sway_parameters, M, f)
            return M, f
        M = np.zeros((5, 5))
        f = np.zeros(5)
        eq.mass_matrix_and_forces_call(np.asarray(q, float), np.asarray(qd, float), np.asarray(u, float),
                                       np.asarray(ud, float), np.asarray(udd, float), self.P, M, f)
        return M, f

    def _coordinates(self, a, n: int, name: str) -> np.ndarray:
        a = np.ascontiguousarray(a, dtype=float)
        if a.shape != (n,):
            what = ("d0..d3, xi4, phi_t, phi_r" if name in ("q", "qd") else "theta1, theta2, eta1..eta4")
            raise ValueError(f"{name} must have {n} values ({what}) for load={self.load!r}, got shape {a.shape}")
        return a

    def accelerations(self, q, qd, u, ud, udd) -> np.ndarray:
        M, f = self.mass_matrix_and_forces(q, qd, u, ud, udd)
        return np.linalg.solve(M, f)

    def energy_terms(self, q, qd, u, ud) -> dict[str, float]:
        """The paper's named energy terms (J) and dissipation functions (W) at one state."""
        self._five_dof_only("energy_terms")
        vals = eq.energy_terms(np.asarray(q, float), np.asarray(qd, float), np.asarray(u, float),
                               np.asarray(ud, float), self.P)
        names = ["Ek1", "Ek2", "Ek3", "Ek4", "Ek5", "Ek6", "Ep1", "Ep2", "Ep3", "Ep4", "Ep5", "Ep6",
                 "Ep7", "Ep8", "Phi1", "Phi2"]
        return dict(zip(names, map(float, vals), strict=True))

    def total_energy(self, q, qd, u, ud) -> float:
        """Kinetic plus potential energy [J] (the five-DOF model: Ek1..Ek6 + Ep1..Ep8; the pendulum:
        the declaration's, whose potential has another zero: compare differences)."""
        if self.load == "pendulum":
            from . import sway

            T, V = sway.energy(*(self._coordinates(a, n, name) for a, n, name in
                                 ((q, 7, "q"), (qd, 7, "qd"), (u, 6, "u"), (ud, 6, "ud"))), self.sway_parameters)
            return float(T + V)
        e = eq.energy_terms(np.asarray(q, float), np.asarray(qd, float), np.asarray(u, float),
                            np.asarray(ud, float), self.P)
        return float(e[:14].sum())

    def dissipated_power(self, q, qd) -> float:
        self._five_dof_only("dissipated_power")
        return float(eq.dissipated_power(np.asarray(q, float), np.asarray(qd, float), self.P))

    def drive_forces(self, q, qd, qdd, u, ud, udd) -> np.ndarray:
        self._five_dof_only("drive_forces")
        return eq.drive_forces(*(np.asarray(a, float) for a in (q, qd, qdd, u, ud, udd)), self.P)

    def ground_deflection(self, q) -> np.ndarray:
        out = np.zeros(4)
        eq.ground_deflection(np.asarray(q, float)[:5], self.P, out)
        return out

    def support_forces(self, q, qd) -> np.ndarray:
        out = np.zeros(4)
        eq.support_forces(np.asarray(q, float)[:5], np.asarray(qd, float)[:5], self.P, out)
        return out

    # --- statics -----------------------------------------------------------------------------------
    def static_equilibrium(self, u) -> np.ndarray:
        """q = (d0..d3 [m], xi4 [rad]; and phi_t = phi_r = 0 with the pendulum) at rest under gravity for
        frozen operating values u.

        Solved by :func:`crane_env.physics.statics.static_state` (Newton's method on the compiled
        equations, the solver the environments' resets use); one lifted support is allowed. Raises
        ValueError, naming the reason, when there is no valid rest state: the crane tips over (two or
        more supports lifted, or no equilibrium at all), or its rest state leaves the model's validity
        (a support deflection above ``statics.MAX_STATIC_DEFLECTION`` = 0.25 m: too soft a ground for
        the crane's weight; a bearing tilt above ``statics.MAX_STATIC_TILT`` = 0.25 rad: too soft a
        bearing for its boom and load).
        """
        u = np.asarray(u, dtype=float)
        if u.shape != (6,):
            raise ValueError(f"operating values must have shape (6,) ({', '.join(OPERATING_NAMES)})")
        validate_operating_values(self.params, u, where="initial operating value")
        q = np.zeros(5)
        found = static_state(self.P, u, q, False)
        if found and np.sum(q[:4] <= 0) < 2:
            # the load on its rope hangs plumb at rest: the same equilibrium, no swing
            return np.r_[q, 0.0, 0.0] if self.load == "pendulum" else q
        raise ValueError(self._no_rest_state(u))

    def _no_rest_state(self, u) -> str:
        """Why the crane has no valid rest state at u (one line, for :meth:`static_equilibrium`)."""
        where = ", ".join(f"{n}={v:.4g}" for n, v in zip(OPERATING_NAMES, u, strict=True))
        q = np.zeros(5)
        # the same solve with the rest-state limits opened up to the model's range
        if static_state(self.P, u, q, False, 1e-12, 40, math.inf, MAX_TILT) and np.sum(q[:4] <= 0) < 2:
            d = float(np.abs(q[:4]).max())
            if d > MAX_STATIC_DEFLECTION:
                i = int(np.abs(q[:4]).argmax())
                k = float(self.geometry.stiffness[i])  # c_T in series with the support's own spring
                c_sup = k / (1.0 - float(self.geometry.ground_fraction[i]))
                k_need = k * d / MAX_STATIC_DEFLECTION
                need = (f"ground_stiffness >= about {k_need * c_sup / (c_sup - k_need):.3g} N/m"
                        if k_need < 0.99 * c_sup else f"a support stiffer than {c_sup:.3g} N/m")
                return (f"no valid rest state at the initial operating values ({where}): support S{i} would "
                        f"sink {d:.3g} m, more than the model's validity MAX_STATIC_DEFLECTION = "
                        f"{MAX_STATIC_DEFLECTION:g} m (ground_stiffness = {self.params.ground_stiffness:.4g} N/m "
                        f"in series with a support of {c_sup:.4g} N/m is too soft for the crane's weight of "
                        f"{self.params.total_mass:.6g} kg): needs {need}, or a lighter crane and load")
            tilt = abs(float(q[4]))
            return (f"no valid rest state at the initial operating values ({where}): the bearing would tilt "
                    f"{tilt:.3g} rad, more than the model's validity MAX_STATIC_TILT = {MAX_STATIC_TILT:g} rad "
                    f"(bearing_rigidity = {self.params.bearing_rigidity:.4g} N m/rad is too soft for this boom "
                    f"and load): needs bearing_rigidity >= about "
                    f"{self.params.bearing_rigidity * tilt / MAX_STATIC_TILT:.3g} N m/rad or a lighter load")
        rigid = self.P.copy()
        rigid[eq.P_CL] = 1e11  # the stiffest bearing CraneParams allows
        if static_state(rigid, u, q, False, 1e-12, 40, math.inf, MAX_TILT) and np.sum(q[:4] <= 0) < 2:
            return (f"no static equilibrium at the initial operating values ({where}): the slewing bearing "
                    f"(bearing_rigidity = {self.params.bearing_rigidity:.4g} N m/rad) cannot hold the boom and "
                    f"load, it tilts on past {MAX_TILT:g} rad (the crane would stand on a stiffer bearing)")
        return (f"no static equilibrium at the initial operating values ({where}): the crane tips over (two or "
                f"more supports lifted)")

    def linearize(self, q, u, eps: float = 1e-7):
        """(M, C, K) of the linearised motion about the rest state q with frozen operating values."""
        n = self.n_q
        q = np.asarray(q, dtype=float)
        z = np.zeros(n)
        zu = np.zeros(6)
        M, f0 = self.mass_matrix_and_forces(q, z, u, zu, zu)
        K = np.zeros((n, n))
        C = np.zeros((n, n))
        scale = np.full(n, 1e-6)
        for j in range(n):
            dq = np.zeros(n)
            dq[j] = scale[j]
            _, fp = self.mass_matrix_and_forces(q + dq, z, u, zu, zu)
            _, fm = self.mass_matrix_and_forces(q - dq, z, u, zu, zu)
            K[:, j] = -(fp - fm) / (2 * scale[j])
            _, fp = self.mass_matrix_and_forces(q, dq, u, zu, zu)
            _, fm = self.mass_matrix_and_forces(q, -dq, u, zu, zu)
            C[:, j] = -(fp - fm) / (2 * scale[j])
        return M, C, 0.5 * (K + K.T)

    def natural_frequencies(self, u, q=None):
        """Undamped natural frequencies [Hz] (ascending) and mode shapes at the static state."""
        if q is None:
            q = self.static_equilibrium(u)
        M, _, K = self.linearize(q, u)
        from scipy.linalg import eigh

        w2, modes = eigh(K, M)
        return np.sqrt(np.clip(w2, 0, None)) / (2 * math.pi), modes

    # --- simulation ---------------------------------------------------------------------------------
    def stage_table(self, profile: OperatingProfile, t0: float, n_steps: int) -> np.ndarray:
        h = self.substep
        times = t0 + 0.5 * h * np.arange(2 * n_steps + 1)
        u, ud, udd = profile.evaluate(times)
        return np.ascontiguousarray(np.hstack([u, ud, udd]))

    def simulate(self, profile: OperatingProfile, t_end: float, method: str = "fixed",
                 x0: np.ndarray | None = None, rtol: float = 1e-10, atol: float = 1e-13,
                 ref_method: str = "DOP853", sample_dt: float | None = None) -> SimulationResult:
        """Run the model under a prescribed operating profile from t = 0 to t_end [s].

        The initial state is the static equilibrium at ``profile.evaluate(0)`` (the paper's initial
        condition) unless ``x0`` is given. ``method="fixed"``: RK4 at ``self.substep``;
        ``method="reference"``: ``solve_ivp(ref_method, rtol, atol)`` sampled at the same times.
        """
        if not isinstance(profile, OperatingProfile):
            raise ValueError(f"profile must be an OperatingProfile, got {type(profile).__name__}")
        t_end = number("t_end", t_end, 0.0, 3600.0, unit="s", lo_open=True)
        if sample_dt is not None:
            sample_dt = number("sample_dt", sample_dt, 0.0, 3600.0, unit="s", lo_open=True)
        h = self.substep
        n_steps = int(round(t_end / h))
        if n_steps > MAX_SIM_STEPS:
            raise ValueError(
                f"t_end = {t_end:g} s at substep = {h:.4g} s is {n_steps:,} RK4 steps, more than the "
                f"{MAX_SIM_STEPS:,} one run holds in memory: allowed t_end <= {MAX_SIM_STEPS * h:.6g} s "
                f"(or a longer substep, or several runs from x0)")
        table = self.stage_table(profile, 0.0, n_steps)
        validate_operating_values(self.params, table[:, :6], where="profile")
        n = self.n_q
        if x0 is None:
            q0 = self.static_equilibrium(table[0, :6])
            x0 = np.r_[q0, np.zeros(n)]
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (2 * n,) or not np.all(np.isfinite(x0)):
            names = "d0..d3 [m], xi4 [rad]" + (", phi_t, phi_r [rad]" if n == 7 else "")
            raise ValueError(f"x0 must be {2 * n} finite values ({names} and their rates), got {x0!r}")
        t = h * np.arange(n_steps + 1)
        if method == "fixed":
            X = np.zeros((n_steps + 1, 2 * n))
            if self.load == "pendulum":
                from . import sway

                status, k = sway.integrate_table(x0, table, self.sway_parameters, h, n_steps, X)
            else:
                status, k = integrate_table(x0, table, self.P, h, n_steps, X)
            if status != OK:
                self._raise_diverged(status, (k + 1) * h, X[k + 1])
        elif method == "reference":
            X = self._reference(profile, x0, t, rtol, atol, ref_method)
        else:
            raise ValueError(f"method = {method!r}; allowed: 'fixed', 'reference'")
        U = table[::2]
        if sample_dt is not None:
            stride = max(1, int(round(sample_dt / h)))
            X, t, U = X[::stride], t[::stride], U[::stride]
        XI = np.zeros((len(t), 4))
        F = np.zeros((len(t), 4))
        observe_many(np.ascontiguousarray(np.hstack([X[:, :5], X[:, n : n + 5]])), self.P, XI, F)
        return SimulationResult(t=t, state=X, xi=XI, forces=F, stability=stability_class(XI),
                                u=U[:, :6], ud=U[:, 6:12], method=method)

    def _reference(self, profile, x0, t, rtol, atol, ref_method):
        n = self.n_q
        M = np.zeros((n, n))
        f = np.zeros(n)
        qdd = np.zeros(n)
        P = self.P
        if self.load == "pendulum":
            from . import sway

            p = self.sway_parameters

            def solved(x, u, ud, udd):
                return sway.accelerations(x[:n], x[n:], u, ud, udd, p, M, f, qdd)
        else:
            def solved(x, u, ud, udd):
                return eq.accelerations_call(x[:5], x[5:], u, ud, udd, P, M, f, qdd)

        def rhs(tt, x):
            u, ud, udd = profile.evaluate(tt)
            if not solved(np.ascontiguousarray(x), u, ud, udd):
                raise SimulationDiverged(f"mass matrix not positive definite at t = {tt:.4f} s")
            return np.concatenate((x[n:], qdd))

        # stop where the state leaves the model's range, as the fixed step does (integrating a
        # tipped-over crane on to t_end took the solver thousands of tiny steps); the event adds
        # no step, so a run that stays in range is the same as without it
        def leaves_range(tt, x):
            if not np.all(np.isfinite(x[:n])):
                return -1.0
            out = min(MAX_DEFLECTION - np.abs(x[:4]).max(), MAX_TILT - abs(x[4]))
            return min(out, MAX_SWING - np.abs(x[5:7]).max()) if n == 7 else out

        leaves_range.terminal = True
        leaves_range.direction = -1.0
        # the profiles switch smoothly but the contact law kinks at lift-off: let the solver find
        # its own steps (max_step bounds it below the support period)
        sol = integrate.solve_ivp(rhs, (t[0], t[-1]), x0, method=ref_method, t_eval=t, rtol=rtol,
                                  atol=atol, max_step=0.02, events=leaves_range)
        if not sol.success:
            raise SimulationDiverged(f"reference solver failed: {sol.message}")
        if sol.status == 1:  # the event: out of range at t_events
            self._raise_diverged(DIVERGED, sol.t_events[0][0], sol.y_events[0][0])
        X = sol.y.T
        bad = (~np.isfinite(X).all(axis=1) | (np.abs(X[:, :4]) > MAX_DEFLECTION).any(axis=1)
               | (np.abs(X[:, 4]) > MAX_TILT))
        if n == 7:
            bad |= (np.abs(X[:, 5:7]) > MAX_SWING).any(axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            self._raise_diverged(DIVERGED, t[k], X[k])
        return X

    @staticmethod
    def _raise_diverged(status, t, x):
        if status == NOT_SPD:
            raise SimulationDiverged(f"mass matrix not positive definite at t = {t:.4f} s")
        x = np.asarray(x)
        n = len(x) // 2
        limits = np.r_[np.full(4, MAX_DEFLECTION), MAX_TILT, np.full(n - 5, MAX_SWING)]
        bad = [i for i in range(n) if not np.isfinite(x[i]) or abs(x[i]) > limits[i]]
        if not bad:  # a rate went non-finite: name the coordinate closest to its limit
            with np.errstate(invalid="ignore"):
                bad = [int(np.nanargmax(np.abs(x[:n]) / limits))]
        names = ", ".join(STATE_NAMES[i] for i in bad)
        raise SimulationDiverged(
            f"simulation diverged at t = {t:.4f} s: {names} left the model's range "
            f"(|d_i| <= {MAX_DEFLECTION} m, |xi4| <= {MAX_TILT} rad, |phi| <= {MAX_SWING} rad) or became NaN "
            f"(the crane has tipped over); state = {np.array2string(x[:5], precision=4)}"
        )
