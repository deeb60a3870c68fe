"""The truck-crane model: parameter vector, static equilibrium, simulation, linearisation.

``CraneModel(params, supports="outriggers" | "tyres", contact="unilateral" | "bilateral")`` is the
entry point. ``simulate(profile, t_end)`` integrates the paper's eq. (6)-(7) from the static
equilibrium at the initial operating values, with the fast fixed-step RK4 (``method="fixed"``) or
``scipy.integrate.solve_ivp`` (``method="reference"``), and returns a :class:`SimulationResult`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import integrate, optimize

from . import equations as eq
from .integrators import DIVERGED, MAX_DEFLECTION, MAX_TILT, NOT_SPD, OK, integrate_table, observe_many
from .params import CraneParams
from .profiles import OPERATING_NAMES, OperatingProfile, validate_operating_values
from .stability import StabilitySummary, stability_class, summarize_stability
from .validation import instance, number

#: Support numbering signs (xi_i, eta_i) on the support rectangle: S0 rear right, S1 front right,
#: S2 front left, S3 rear left (rear = +x, left = +y).
_SIGNS = ((1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0), (1.0, 1.0))

#: most RK4 steps of one ``simulate`` run (its tables take about 370 bytes per step: 1.5 GB)
MAX_SIM_STEPS = 4_000_000

#: Reference pose for the damping coefficients (the paper's slewing case).
REFERENCE_U = np.array([0.0, math.radians(45.0), 12.342, 3.0, 0.0, 0.0])


@dataclass(frozen=True)
class SupportGeometry:
    """Rectangle of the four support points and their stiffness."""

    x_front: float
    x_rear: float
    half_width: float
    stiffness: np.ndarray  # series stiffness of ground + outrigger/tyre [N/m], per support
    ground_fraction: np.ndarray  # c_sup / (c_T + c_sup): share of the compression in the ground

    @property
    def points(self) -> np.ndarray:
        """(4, 2) x, y of S0..S3 [m]."""
        xc = 0.5 * (self.x_front + self.x_rear)
        hx = 0.5 * (self.x_rear - self.x_front)
        return np.array([[xc + sx * hx, sy * self.half_width] for sx, sy in _SIGNS])

    def shape(self, x: float, y: float):
        """Bilinear shape functions N_i and their x, y derivatives at (x, y)."""
        xc = 0.5 * (self.x_front + self.x_rear)
        hx = 0.5 * (self.x_rear - self.x_front)
        b = self.half_width
        s, t = (x - xc) / hx, y / b
        N = np.array([(1 + s * si) * (1 + t * ti) / 4 for si, ti in _SIGNS])
        Nx = np.array([si * (1 + t * ti) / (4 * hx) for si, ti in _SIGNS])
        Ny = np.array([ti * (1 + s * si) / (4 * b) for si, ti in _SIGNS])
        return N, Nx, Ny


def support_geometry(params: CraneParams, supports: str) -> SupportGeometry:
    if supports == "outriggers":
        c_sup = np.full(4, params.outrigger_stiffness)
        xf = params.outrigger_center_x - params.outrigger_half_span_x
        xr = params.outrigger_center_x + params.outrigger_half_span_x
        b = params.outrigger_half_span_y
    elif supports == "tyres":
        nf, nr = params.tyres_front_per_side, params.tyres_rear_per_side
        c_sup = params.tyre_stiffness * np.array([nr, nf, nf, nr], dtype=float)  # S0..S3: RR, FR, FL, RL
        xf, xr, b = params.front_axle_x, params.rear_axle_x, params.tyre_half_track
    else:
        raise ValueError(f"supports = {supports!r}; allowed: 'outriggers', 'tyres'")
    cT = params.ground_stiffness
    k = cT * c_sup / (cT + c_sup)
    return SupportGeometry(xf, xr, b, k, c_sup / (cT + c_sup))


def chassis_mass_points(params: CraneParams) -> list[tuple[float, float, float, float, int]]:
    """Point masses (m, x, y, z, group) that integrate the chassis beams exactly.

    The beams are rigid with distributed mass; the deflection surface is bilinear, so along each
    beam the velocity is linear and a 2-point Gauss rule integrates |v|^2 exactly (group 0 = Ek1).
    The driver's cab is a point mass (group 1 = Ek2).
    """
    g = 1.0 / math.sqrt(3.0)
    pts = []
    xr = params.outrigger_center_x + params.outrigger_half_span_x
    xf = params.outrigger_center_x - params.outrigger_half_span_x
    b = params.outrigger_half_span_y
    for x, m in ((xr, params.beam_rear_mass), (xf, params.beam_front_mass)):
        for s in (-g, g):
            pts.append((0.5 * m, x, s * b, 0.0, 0))
    x0, x1 = params.beam_long_front_x, params.beam_long_rear_x
    for s in (-g, g):
        pts.append((0.5 * params.beam_long_mass, 0.5 * (x0 + x1) + 0.5 * s * (x1 - x0), 0.0, 0.0, 0))
    if params.driver_cab_mass > 0:
        pts.append((params.driver_cab_mass, params.driver_cab_x, 0.0, params.driver_cab_z, 1))
    return pts


def build_parameter_vector(params: CraneParams, supports: str = "outriggers",
                           contact: str = "unilateral") -> np.ndarray:
    """The flat float64 vector the compiled kernels read (layout in :mod:`equations`).

    Damping coefficients are left at zero here; :class:`CraneModel` sets them from the damping
    ratios (they need the model's own mass matrix).
    """
    if contact not in ("unilateral", "bilateral"):
        raise ValueError(f"contact = {contact!r}; allowed: 'unilateral', 'bilateral'")
    geo = support_geometry(params, supports)
    P = np.zeros(eq.P_SIZE)
    P[eq.P_G] = params.gravity
    P[eq.P_XB] = params.bearing_x
    P[eq.P_HB] = params.bearing_height
    P[eq.P_CL] = params.bearing_rigidity
    P[eq.P_MU] = params.upper_mass
    P[eq.P_UX] = params.upper_cg_x
    P[eq.P_UZ] = params.upper_cg_z
    P[eq.P_UI] = params.upper_mass * params.upper_gyration_radius**2
    P[eq.P_MCW] = params.counterweight_mass
    P[eq.P_CWX] = params.counterweight_x
    P[eq.P_CWZ] = params.counterweight_z
    P[eq.P_CWI] = params.counterweight_mass * params.counterweight_gyration_radius**2
    P[eq.P_AX] = params.boom_pivot_x
    P[eq.P_AZ] = params.boom_pivot_z
    P[eq.P_MB0] = params.boom_base_mass
    P[eq.P_LB0] = params.boom_base_length
    P[eq.P_MB1] = params.boom_tele_mass
    P[eq.P_LB1] = params.boom_tele_length
    P[eq.P_MQ] = params.load_mass
    P[eq.P_KT] = params.chassis_torsional_stiffness
    P[eq.P_BILAT] = 1.0 if contact == "bilateral" else 0.0
    P[eq.P_BS] = geo.half_width
    P[eq.P_K : eq.P_K + 4] = geo.stiffness
    P[eq.P_FRAC : eq.P_FRAC + 4] = geo.ground_fraction
    N, Nx, Ny = geo.shape(params.bearing_x, 0.0)
    G = np.vstack([-N, -Ny, Nx])  # (w_B, alpha_B, beta_B) = G d
    P[eq.P_G3 : eq.P_G3 + 12] = G.ravel()
    pts = chassis_mass_points(params)
    if len(pts) > eq.MAX_CP:
        raise ValueError("too many chassis mass points")
    MC = np.zeros((4, 4))
    GC = np.zeros(4)
    TC = np.zeros((4, 2))
    mch = 0.0
    for p, (m, x, y, z, grp) in enumerate(pts):
        N, Nx, Ny = geo.shape(x, y)
        J = np.vstack([z * Nx, z * Ny, -N])  # displacement of the point = J d
        MC += m * J.T @ J
        GC += m * params.gravity * N
        TC[:, 0] += m * J[0]
        TC[:, 1] += m * J[1]
        mch += m
        base = eq.P_CP + eq.CP_STRIDE * p
        P[base] = m
        P[base + 1] = grp
        P[base + 2] = z
        P[base + 3 : base + 15] = J.ravel()
    P[eq.P_MC : eq.P_MC + 16] = MC.ravel()
    P[eq.P_GC : eq.P_GC + 4] = GC
    P[eq.P_TC : eq.P_TC + 8] = TC.ravel()
    P[eq.P_MCH] = mch
    P[eq.P_NCP] = len(pts)
    return P


STATE_NAMES = ("d0", "d1", "d2", "d3", "xi4")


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
    state: np.ndarray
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
    def xi_all(self) -> np.ndarray:
        """(n, 5): xi0..xi3 [m] and xi4 [rad], the paper's generalized coordinates."""
        return np.column_stack([self.xi, self.state[:, 4]])

    @property
    def xi_dot(self) -> np.ndarray:
        """(n, 5): rates of xi0..xi3 [m/s] and xi4 [rad/s] (xi_i is d_i times a constant per contact state)."""
        ratio = np.divide(self.xi, self.d, out=np.ones_like(self.xi), where=self.d != 0)
        return np.column_stack([ratio * self.state[:, 5:9], self.state[:, 9]])

    def summary(self) -> StabilitySummary:
        return summarize_stability(self.t, self.xi, self.forces)


class CraneModel:
    """The five-DOF truck crane of Mijailovic & Selmic with this project's data and choices.

    Parameters
    ----------
    params: crane data (:class:`CraneParams`), default AD-16-like.
    supports: ``"outriggers"`` (working operations) or ``"tyres"`` (travel).
    contact: ``"unilateral"`` (a lifted support carries no force; default) or ``"bilateral"``
        (linear springs that may pull: the paper's reading, where negative xi means lift-off).
    substep: RK4 substep [s] of the fixed-step integrator. Default (None): the largest
        ``CONTROL_PERIOD / n`` (n whole) with ``omega_max * substep <= STABILITY_MARGIN``, where
        omega_max is the highest natural frequency of the crane (RK4 is stable up to 2.83).
    """

    #: the environments' control period [s]; automatic substeps divide it evenly
    CONTROL_PERIOD = 0.1
    #: omega_max * h allowed for the automatic substep
    STABILITY_MARGIN = 2.0

    def __init__(self, params: CraneParams | None = None, supports: str = "outriggers",
                 contact: str = "unilateral", substep: float | None = None):
        self.params = instance("params", params, CraneParams, from_dict=False)
        if substep is not None:
            substep = number("substep", substep, 1e-5, 0.05, unit="s")
        self.supports = supports
        self.contact = contact
        self.geometry = support_geometry(self.params, supports)
        self.P = build_parameter_vector(self.params, supports, contact)
        self._scratch = eq.make_scratch()
        self._set_damping()
        self.omega_max = self._highest_frequency()
        if substep is None:
            n = max(1, math.ceil(self.CONTROL_PERIOD * self.omega_max / self.STABILITY_MARGIN))
            substep = self.CONTROL_PERIOD / n
        self.substep = float(substep)

    def _highest_frequency(self) -> float:
        """Highest undamped natural frequency [rad/s] of the crane at the reference pose, from the
        support, twist and bearing stiffness and the mass matrix (no static solve needed; the
        gravity stiffness it leaves out is orders of magnitude smaller)."""
        from scipy.linalg import eigh

        M, _ = self.mass_matrix_and_forces(np.zeros(5), np.zeros(5), REFERENCE_U, np.zeros(6), np.zeros(6))
        K = np.zeros((5, 5))
        K[:4, :4] = np.diag(self.geometry.stiffness)
        dtau = np.array([-1.0, 1.0, -1.0, 1.0]) / (2.0 * self.geometry.half_width)
        K[:4, :4] += self.params.chassis_torsional_stiffness * np.outer(dtau, dtau)
        K[4, 4] = self.params.bearing_rigidity
        return float(np.sqrt(eigh(K, M, eigvals_only=True)[-1]))

    @property
    def substeps_per_period(self) -> int:
        """RK4 substeps per control period (CONTROL_PERIOD / substep, rounded)."""
        return max(1, int(round(self.CONTROL_PERIOD / self.substep)))

    # --- damping from the damping ratios ---------------------------------------------------------
    def _set_damping(self) -> None:
        """Support damping beta = 2 zeta / omega_bounce (c = beta k, stiffness proportional, equal in
        ground and outrigger so that the series pair condenses exactly); bearing damping (Phi2)
        b_L = 2 zeta_L sqrt(c_L J) with J the tilt inertia M[4,4] at the reference pose."""
        p = self.params
        omega_b = math.sqrt(self.geometry.stiffness.sum() / p.total_mass)
        self.P[eq.P_TAU] = 2.0 * p.support_damping_ratio / omega_b
        M, _ = self.mass_matrix_and_forces(np.zeros(5), np.zeros(5), REFERENCE_U, np.zeros(6), np.zeros(6))
        self.P[eq.P_BL] = 2.0 * p.bearing_damping_ratio * math.sqrt(p.bearing_rigidity * M[4, 4])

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
        other._scratch = eq.make_scratch()
        return other

    # --- equations of motion ---------------------------------------------------------------------
    def mass_matrix_and_forces(self, q, qd, u, ud, udd):
        """(M, f) with M q'' = f at one state (q = d0..d3, xi4)."""
        M = np.zeros((5, 5))
        f = np.zeros(5)
        eq.mass_matrix_and_forces(np.asarray(q, float), np.asarray(qd, float), np.asarray(u, float),
                                  np.asarray(ud, float), np.asarray(udd, float), self.P, M, f,
                                  self._scratch)
        return M, f

    def accelerations(self, q, qd, u, ud, udd) -> np.ndarray:
        M, f = self.mass_matrix_and_forces(q, qd, u, ud, udd)
        return np.linalg.solve(M, f)

    def energy_terms(self, q, qd, u, ud) -> dict[str, float]:
        """The paper's named energy terms (J) and dissipation functions (W) at one state."""
        vals = eq.energy_terms(np.asarray(q, float), np.asarray(qd, float), np.asarray(u, float),
                               np.asarray(ud, float), self.P)
        names = ["Ek1", "Ek2", "Ek3", "Ek4", "Ek5", "Ek6", "Ep1", "Ep2", "Ep3", "Ep4", "Ep5", "Ep6",
                 "Ep7", "Ep8", "Phi1", "Phi2"]
        return dict(zip(names, map(float, vals), strict=True))

    def total_energy(self, q, qd, u, ud) -> float:
        e = eq.energy_terms(np.asarray(q, float), np.asarray(qd, float), np.asarray(u, float),
                            np.asarray(ud, float), self.P)
        return float(e[:14].sum())

    def dissipated_power(self, q, qd) -> float:
        return float(eq.dissipated_power(np.asarray(q, float), np.asarray(qd, float), self.P))

    def drive_forces(self, q, qd, qdd, u, ud, udd) -> np.ndarray:
        return eq.drive_forces(*(np.asarray(a, float) for a in (q, qd, qdd, u, ud, udd)), self.P)

    def ground_deflection(self, q) -> np.ndarray:
        out = np.zeros(4)
        eq.ground_deflection(np.asarray(q, float), self.P, out)
        return out

    def support_forces(self, q, qd) -> np.ndarray:
        out = np.zeros(4)
        eq.support_forces(np.asarray(q, float), np.asarray(qd, float), self.P, out)
        return out

    # --- statics -----------------------------------------------------------------------------------
    def static_equilibrium(self, u) -> np.ndarray:
        """q = (d0..d3, xi4) at rest under gravity for frozen operating values u.

        Raises ValueError when there is no equilibrium (the crane tips over statically).
        """
        u = np.asarray(u, dtype=float)
        if u.shape != (6,):
            raise ValueError(f"operating values must have shape (6,) ({', '.join(OPERATING_NAMES)})")
        validate_operating_values(self.params, u, where="initial operating value")
        z = np.zeros(5)
        zu = np.zeros(6)
        k = self.geometry.stiffness

        def residual(q):
            _, f = self.mass_matrix_and_forces(q, z, u, zu, zu)
            return f / np.r_[k, self.params.bearing_rigidity]

        # start from the rigid-plate distribution with a bilateral spring guess
        W = self.params.total_mass * self.params.gravity
        q0 = np.r_[W / 4 / k, 0.0]
        q = q0
        for _ in range(3):
            sol = optimize.root(residual, q, method="hybr", options={"xtol": 1e-13})
            q = sol.x
            if np.max(np.abs(residual(q))) < 1e-12:
                break
        res = np.max(np.abs(residual(q)))
        if not np.all(np.isfinite(q)) or res > 1e-9 or np.sum(q[:4] <= 0) >= 2:
            raise ValueError(
                "no static equilibrium at the initial operating values "
                f"({', '.join(f'{n}={v:.4g}' for n, v in zip(OPERATING_NAMES, u, strict=True))}): "
                "the crane tips over (two or more supports lifted)"
            )
        return q

    def linearize(self, q, u, eps: float = 1e-7):
        """(M, C, K) of the linearised motion about the rest state q with frozen operating values."""
        z = np.zeros(5)
        zu = np.zeros(6)
        M, f0 = self.mass_matrix_and_forces(q, z, u, zu, zu)
        K = np.zeros((5, 5))
        C = np.zeros((5, 5))
        scale = np.r_[np.full(4, 1e-6), 1e-6]
        for j in range(5):
            dq = np.zeros(5)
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
        if x0 is None:
            q0 = self.static_equilibrium(table[0, :6])
            x0 = np.r_[q0, np.zeros(5)]
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (10,) or not np.all(np.isfinite(x0)):
            raise ValueError(
                f"x0 must be 10 finite values (d0..d3 [m], xi4 [rad] and their rates), got {x0!r}"
            )
        t = h * np.arange(n_steps + 1)
        if method == "fixed":
            X = np.zeros((n_steps + 1, 10))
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
        observe_many(np.ascontiguousarray(X), self.P, XI, F)
        return SimulationResult(t=t, state=X, xi=XI, forces=F, stability=stability_class(XI),
                                u=U[:, :6], ud=U[:, 6:12], method=method)

    def _reference(self, profile, x0, t, rtol, atol, ref_method):
        scratch = eq.make_scratch()
        M = np.zeros((5, 5))
        f = np.zeros(5)
        qdd = np.zeros(5)
        P = self.P

        def rhs(tt, x):
            u, ud, udd = profile.evaluate(tt)
            if not eq.accelerations(x[:5], x[5:], u, ud, udd, P, scratch, M, f, qdd):
                raise SimulationDiverged(f"mass matrix not positive definite at t = {tt:.4f} s")
            return np.r_[x[5:], qdd]

        # the profiles switch smoothly but the contact law kinks at lift-off: let the solver find
        # its own steps (max_step bounds it below the support period)
        sol = integrate.solve_ivp(rhs, (t[0], t[-1]), x0, method=ref_method, t_eval=t, rtol=rtol,
                                  atol=atol, max_step=0.02)
        if not sol.success:
            raise SimulationDiverged(f"reference solver failed: {sol.message}")
        X = sol.y.T
        bad = (~np.isfinite(X).all(axis=1) | (np.abs(X[:, :4]) > MAX_DEFLECTION).any(axis=1)
               | (np.abs(X[:, 4]) > MAX_TILT))
        if bad.any():
            k = int(np.argmax(bad))
            self._raise_diverged(DIVERGED, t[k], X[k])
        return X

    @staticmethod
    def _raise_diverged(status, t, x):
        if status == NOT_SPD:
            raise SimulationDiverged(f"mass matrix not positive definite at t = {t:.4f} s")
        x = np.asarray(x)
        limits = np.r_[np.full(4, MAX_DEFLECTION), MAX_TILT]
        bad = [i for i in range(5) if not np.isfinite(x[i]) or abs(x[i]) > limits[i]]
        if not bad:  # a rate went non-finite: name the coordinate closest to its limit
            with np.errstate(invalid="ignore"):
                bad = [int(np.nanargmax(np.abs(x[:5]) / limits))]
        names = ", ".join(STATE_NAMES[i] for i in bad)
        raise SimulationDiverged(
            f"simulation diverged at t = {t:.4f} s: {names} left the model's range "
            f"(|d_i| <= {MAX_DEFLECTION} m, |xi4| <= {MAX_TILT} rad) or became NaN "
            f"(the crane has tipped over); state = {np.array2string(x[:5], precision=4)}"
        )
