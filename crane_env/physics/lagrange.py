"""Lagrange's equations of the named energy terms, evaluated by finite differences.

The compiled equations of motion (generated from the crane's declaration,
:mod:`crane_env.physics.declared_crane`) assemble the paper's Lagrange equations with Kane's
method. This module derives the same equations the paper's way, directly from the energy functions
Ek1..Ek6, Ep1..Ep8 and Phi1, Phi2, by differentiating them numerically:

    d/dt dT/dq' - dT/dq + dV/dq + dPhi/dq' = 0,    M = d2T/dq'2,
    f = dT/dq - dV/dq - dPhi/dq' - [(d/dq dT/dq') q' + (d/du dT/dq') u' + (d/du' dT/dq') u'']

With the load on its rope (``CraneModel(load="pendulum")``, seven coordinates) T and V are the
declaration's energies (:func:`crane_env.physics.sway.energy`: sympy's kinetic energy of each body
and the potential of the springs and of gravity, not Kane's sums), and Phi adds the swing's
dampers, ``c (phi_t'^2 + phi_r'^2) / 2`` with ``c = 2 zeta m L^2 sqrt(g / L)``.

It is slow (hundreds of energy evaluations) and serves as the reproducible derivation and its
check: ``python -m crane_env.physics.lagrange`` compares both at random states and prints JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from . import equations as eq
from .sway import energy

EK = ("Ek1", "Ek2", "Ek3", "Ek4", "Ek5", "Ek6")
EP = ("Ep1", "Ep2", "Ep3", "Ep4", "Ep5", "Ep6", "Ep7", "Ep8")
_Z5 = np.zeros(5)
_Z6 = np.zeros(6)


def _swinging(model) -> bool:
    return getattr(model, "load", "hook") == "pendulum"


def kinetic_energy(model, q, qd, u, ud) -> float:
    """T = Ek1 + ... + Ek6 [J] (the declaration's T with the load on its rope)."""
    if _swinging(model):
        return float(energy(q, qd, u, ud, model.sway_parameters)[0])
    e = model.energy_terms(q, qd, u, ud)
    return sum(e[k] for k in EK)


def potential_energy(model, q, u) -> float:
    """V = Ep1 + ... + Ep8 [J] (the declaration's V with the load on its rope)."""
    if _swinging(model):
        return float(energy(q, np.zeros(len(q)), u, _Z6, model.sway_parameters)[1])
    e = model.energy_terms(q, _Z5, u, _Z6)
    return sum(e[k] for k in EP)


def dissipation_function(model, q, qd, u) -> float:
    """Phi = Phi1 + Phi2 [W] (and the swing's dampers with the load on its rope)."""
    if _swinging(model):
        e = eq.energy_terms(np.asarray(q[:5], float), np.asarray(qd[:5], float), np.asarray(u, float), _Z6, model.P)
        L, m, g = u[3], model.P[eq.P_MQ], model.P[eq.P_G]
        c = 2 * model.swing_damping_ratio * m * L * L * math.sqrt(g / L)
        return float(e[len(EK) + len(EP):].sum()) + c * (qd[5] ** 2 + qd[6] ** 2) / 2  # Phi1 + Phi2 follow Ek, Ep
    e = model.energy_terms(q, qd, u, _Z6)
    return e["Phi1"] + e["Phi2"]


def _gradient(fun, x, step):
    """Central-difference gradient of fun at x. Along the velocities the functions are quadratic,
    so any step is exact up to rounding (a large one keeps the rounding small)."""
    n = len(x)
    out = np.zeros(n)
    for j in range(n):
        e = np.zeros(n)
        e[j] = step
        out[j] = (fun(x + e) - fun(x - e)) / (2 * step)
    return out


def lagrange_mass_matrix(model, q, qd, u, ud, dv: float = 1.0) -> np.ndarray:
    """M = d2T/dq'2 by central second differences (exact: T is quadratic in q')."""
    n = len(qd)
    H = np.zeros((n, n))
    eye = np.eye(n) * dv
    for j in range(n):
        for k in range(n):
            H[j, k] = (kinetic_energy(model, q, qd + eye[j] + eye[k], u, ud)
                       - kinetic_energy(model, q, qd + eye[j] - eye[k], u, ud)
                       - kinetic_energy(model, q, qd - eye[j] + eye[k], u, ud)
                       + kinetic_energy(model, q, qd - eye[j] - eye[k], u, ud)) / (4 * dv * dv)
    return H


def lagrange_forces(model, q, qd, u, ud, udd):
    """(f, dV/dq): everything of Lagrange's equations not proportional to q'' (so M q'' = f).

    d/dt (dT/dq') at q'' = 0 is the derivative of dT/dq' along the straight path
    (q + s q', q', u + s u', u' + s u''), by central differences with one Richardson step.
    """

    def momentum(qq, qqd, uu, uud):
        return _gradient(lambda v: kinetic_energy(model, qq, v, uu, uud), qqd, 1.0)

    def path_derivative(h):
        plus = momentum(q + h * qd, qd, u + h * ud, ud + h * udd)
        minus = momentum(q - h * qd, qd, u - h * ud, ud - h * udd)
        return (plus - minus) / (2 * h)

    D = (4 * path_derivative(5e-3) - path_derivative(1e-2)) / 3
    dT_dq = _gradient(lambda qq: kinetic_energy(model, qq, qd, u, ud), q, 1e-6)
    dV_dq = _gradient(lambda qq: potential_energy(model, qq, u), q, 1e-6)
    # Phi is quadratic in q' while each support stays pressed: a small step
    dPhi_dqd = _gradient(lambda v: dissipation_function(model, q, v, u), qd, 1e-5)
    return dT_dq - dV_dq - dPhi_dqd - D, dV_dq


def random_state(rng, params, swing: bool = False):
    """A random state and operating point inside the crane's ranges (supports pressed; with
    ``swing``, the load swung and swinging on its rope)."""
    q = np.r_[rng.uniform(2e-3, 8e-3, 4), rng.uniform(-0.02, 0.02)]
    qd = np.r_[rng.uniform(-0.02, 0.02, 4), rng.uniform(-0.05, 0.05)]
    if swing:
        q, qd = np.r_[q, rng.uniform(-0.4, 0.4, 2)], np.r_[qd, rng.uniform(-0.3, 0.3, 2)]
    u = np.array([rng.uniform(-math.pi, math.pi),
                  rng.uniform(params.boom_angle_min + 0.1, params.boom_angle_max - 0.1),
                  rng.uniform(params.boom_base_length, params.boom_length_max),
                  rng.uniform(params.rope_length_min, 10.0), rng.uniform(-5, 5), rng.uniform(-5, 5)])
    ud = rng.uniform(-0.2, 0.2, 6)
    udd = rng.uniform(-0.2, 0.2, 6)
    return q, qd, u, ud, udd


def compare(model, q, qd, u, ud, udd) -> dict:
    """Relative differences between the compiled assembly and Lagrange's equations at one state."""
    M, f = model.mass_matrix_and_forces(q, qd, u, ud, udd)
    ML = lagrange_mass_matrix(model, q, qd, u, ud)
    fL, dV = lagrange_forces(model, q, qd, u, ud, udd)
    return {"mass_matrix": float(np.abs(M - ML).max() / np.abs(M).max()),
            "forces": float(np.abs(f - fL).max() / np.abs(dV).max())}


def main(argv=None) -> int:
    from .model import CraneModel

    p = argparse.ArgumentParser(prog="python -m crane_env.physics.lagrange", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--states", type=int, default=5, help="random states per support kind")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    if a.states < 1:
        p.error("--states must be >= 1")
    rng = np.random.default_rng(a.seed)
    rows = []
    for supports, load in (("outriggers", "hook"), ("tyres", "hook"), ("outriggers", "pendulum")):
        model = CraneModel(supports=supports, contact="bilateral", load=load, swing_damping_ratio=0.05)
        for _ in range(a.states):
            state = random_state(rng, model.params, swing=load == "pendulum")
            rows.append({"supports": supports, "load": load, **compare(model, *state)})
    out = {"max_mass_matrix_rel_diff": max(r["mass_matrix"] for r in rows),
           "max_force_rel_diff": max(r["forces"] for r in rows), "states": rows}
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
