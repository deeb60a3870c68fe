"""The truck crane declared once: bodies, joints, springs, dampers and gravity of the five-DOF model
(``docs/model.md``), and its seven-DOF variant with the load swinging on the hoist rope.

The declaration (:func:`truck_crane`) is a :class:`~crane_env.physics.declaration.Declaration`:
``sympy.physics.mechanics`` derives its equations by Kane's method, and
:func:`~crane_env.physics.declaration.generate` writes them as a numba kernel. The parameters are the
compiled model's parameter vector ``P`` (:data:`crane_env.physics.equations.P_LAYOUT`, one symbol per
value, named by its field: ``P_K_2`` is the third support stiffness), so the kernel reads the vector
the rest of the package builds; the pendulum adds :data:`SWING_DAMPING` after it.

What is declared, in the paper's order (x rear, y right, z up; SI units):

* **The chassis** (Ek1, Ek2, Ep2; a flexible frame in the bilinear deflection surface of its four
  support points): its kinetic energy ``1/2 d'^T M_C d' + d'^T T_C (eta3', eta4') + 1/2 m_C (eta3'^2 +
  eta4'^2)`` and the
  generalized gravity force ``G_C`` (both assembled from its mass points by
  :func:`crane_env.physics.model.parameter_vector`), and the frame's torsion spring ``1/2 k_t tau^2``
  with the twist ``tau = (d1 - d2 - d0 + d3) / (2 b)``.
* **The supports** (Ep1, Phi1): each support point moves down by its compression ``d_i``; the ground
  and the outrigger in series push it up by ``k_i (d_i + beta d_i')`` while it is in contact (never
  pulling, in the unilateral mode).
* **The upper assembly** on the chassis at the bearing: frame 1 rolled by ``alpha_B`` and pitched by
  ``beta_B`` and lowered by ``w_B`` (each linear in d: ``(w_B, alpha_B, beta_B) = G d``), frame 2
  slewed by theta1, frame 3 tilted by the bearing's ``xi4`` (the elastic bearing: torque ``-(c_L xi4
  + b_L xi4')`` between frames 2 and 3), the boom (frame 4) raised by theta2 at its pivot A.
  Bodies: the operator's cab with the working drive and the counterweight (isotropic inertia), the
  boom's base and telescopic sections (slender rods along the boom), the load.
* **The load**: ``load="hook"`` (the paper's five DOF) hangs it plumb at the rope length eta2 below
  the boom tip; ``load="pendulum"`` (seven DOF) swings it on the rope as a spherical pendulum, by
  ``phi_t`` about the slew's radial axis (positive: the load swings ahead in the slewing direction of
  positive theta1) and then ``phi_r`` about the swung tangential axis (negative: the load swings
  outward, away from the slewing axis), both measured from the world vertical in the heading theta1,
  with a viscous damping of each swing angle's rate of ``2 zeta m L^2 sqrt(g / L)`` (the swing
  relative to the slew's heading; :data:`SWING_DAMPING`).
"""

from __future__ import annotations

import argparse
import sys
from functools import cache
from pathlib import Path

from . import equations as eq
from .declaration import Declaration, Parts, located, module_source

LOADS = ("hook", "pendulum")
#: the swing's damping ratio zeta (parameter name) the pendulum adds after the vector P
SWING_DAMPING = "swing_damping_ratio"
OPERATIONS = ("theta1", "theta2", "eta1", "eta2", "eta3", "eta4")
FIVE = ("d0", "d1", "d2", "d3", "xi4")
SWING = ("phi_t", "phi_r")
#: the chassis at the bearing, the reduced coordinates of the upper assembly (each a combination of d)
CHASSIS = ("w_B", "alpha_B", "beta_B")
#: the angles whose cosines and sines the ``equations_trig`` kernel takes (in the order of
#: :func:`crane_env.physics.equations.kinematics_trig`): the integrators take those of the slew and the
#: luff once per row of the operating values' table, the batched one those of the small angles as series
ANGLES = ("alpha_B", "beta_B", "theta1", "xi4", "theta2")


def parameter_names() -> tuple[str, ...]:
    """The names of the values of ``P``, in its order (a field of n values: ``NAME_0..NAME_{n-1}``)."""
    out = []
    for f in eq.P_LAYOUT.fields:
        out += [f.name] if f.length == 1 else [f"{f.name}_{i}" for i in range(f.length)]
    return tuple(out)


@cache
def truck_crane(load: str = "hook") -> Declaration:
    """The truck crane's declaration (module doc): coordinates ``d0..d3`` [m] (support compressions),
    ``xi4`` [rad] (bearing tilt) and, with ``load="pendulum"``, the swing angles ``phi_t``, ``phi_r``
    [rad]; prescribed theta1, theta2 [rad], eta1..eta4 [m]; parameters the vector ``P``
    (:func:`parameter_names`), and the swing's damping ratio for the pendulum."""
    if load not in LOADS:
        raise ValueError(f"load = {load!r}; allowed: {', '.join(map(repr, LOADS))}")
    pendulum = load == "pendulum"
    coordinates = FIVE + (SWING if pendulum else ())
    parameters = parameter_names() + ((SWING_DAMPING,) if pendulum else ())

    def build(sm, q, qd, u, p):
        import sympy as sp

        t = sm.dynamicsymbols._t
        rates = {q[n].diff(t): qd[n] for n in q}  # the coordinates' and the chassis's at the bearing
        d = [q[f"d{i}"] for i in range(4)]
        dd = [qd[f"d{i}"] for i in range(4)]
        th1, th2, e1, e2, e3, e4 = (u[n] for n in OPERATIONS)

        def chassis(row):  # (w_B, alpha_B, beta_B) = G d: the reduced coordinates the upper assembly moves by
            return q[CHASSIS[row]]

        N = sm.ReferenceFrame("N")
        F0 = N.orientnew("F0", "Axis", (chassis(1), N.x))
        F1 = F0.orientnew("F1", "Axis", (chassis(2), F0.y))
        F2 = F1.orientnew("F2", "Axis", (th1, F1.z))
        F3 = F2.orientnew("F3", "Axis", (q["xi4"], F2.y))  # positive xi4 lowers the boom side
        F4 = F3.orientnew("F4", "Axis", (-th2, F3.y))  # the boom along F4.x, raised by theta2
        frames = [F0, F1, F2, F3, F4]
        O = sm.Point("O")
        O.set_vel(N, 0)

        def point(name, r):
            return located(O, N, name, r, rates)

        o1 = (p["P_XB"] + e3) * N.x + e4 * N.y + chassis(0) * N.z  # the chassis at the bearing
        o2 = o1 + p["P_HB"] * F1.z  # the bearing's centre
        pivot = o2 + p["P_AX"] * F3.x + p["P_AZ"] * F3.z
        tip = pivot + e1 * F4.x
        bodies = []

        def rigid(name, r, mass, frame, inertia):
            P = point(name, r)
            bodies.append(sm.RigidBody(name, P, frame, mass, (inertia, P)))

        def isotropic(F, k):
            return k * (sm.outer(F.x, F.x) + sm.outer(F.y, F.y) + sm.outer(F.z, F.z))

        def rod(mass, length):  # m L^2 / 12 about the two axes across the boom
            return mass * length ** 2 / 12 * (sm.outer(F4.y, F4.y) + sm.outer(F4.z, F4.z))

        rigid("upper", o2 + p["P_UX"] * F3.x + p["P_UZ"] * F3.z, p["P_MU"], F3, isotropic(F3, p["P_UI"]))
        rigid("counterweight", o2 + p["P_CWX"] * F3.x + p["P_CWZ"] * F3.z, p["P_MCW"], F3,
              isotropic(F3, p["P_CWI"]))
        rigid("boom base", pivot + p["P_LB0"] / 2 * F4.x, p["P_MB0"], F4, rod(p["P_MB0"], p["P_LB0"]))
        rigid("telescope", pivot + (e1 - p["P_LB1"] / 2) * F4.x, p["P_MB1"], F4, rod(p["P_MB1"], p["P_LB1"]))
        loads = []
        if pendulum:
            S = N.orientnew("S", "Axis", (th1, N.z))  # the slew's heading about the world vertical
            A = S.orientnew("A", "Axis", (q["phi_t"], S.x))
            B = A.orientnew("B", "Axis", (q["phi_r"], A.y))
            for fr in (S, A, B):
                fr.set_ang_vel(N, fr.ang_vel_in(N).subs(rates))
            frames += [S, A, B]
            hook = point("load", tip - e2 * B.z)
            m, g = p["P_MQ"], p["P_G"]
            damping = 2 * p[SWING_DAMPING] * m * e2 ** 2 * sp.sqrt(g / e2)
            loads += [(A, -damping * qd["phi_t"] * S.x), (B, -damping * qd["phi_r"] * A.y),
                      (A, damping * qd["phi_r"] * A.y)]
        else:
            hook = point("load", tip - e2 * N.z)  # plumb below the tip
        bodies.append(sm.Particle("load", hook, p["P_MQ"]))
        for fr in frames:
            fr.set_ang_vel(N, fr.ang_vel_in(N).subs(rates))
        # the chassis frame by its energies (its mass points' sums in P: their weight's and its own) and its torsion
        potential = -sum(p[f"P_GC_{i}"] * d[i] for i in range(4))
        twist = (d[1] - d[2] - d[0] + d[3]) / (2 * p["P_BS"])
        potential += p["P_KT"] * twist ** 2 / 2

        def mass(i, k):
            return p[f"P_MC_{4 * min(i, k) + max(i, k)}"]

        energy = sum(mass(i, i) * dd[i] ** 2 / 2 for i in range(4))
        energy += sum(mass(i, k) * dd[i] * dd[k] for i in range(4) for k in range(i + 1, 4))
        energy += sum(dd[i] * (p[f"P_TC_{2 * i}"] * e3.diff(t) + p[f"P_TC_{2 * i + 1}"] * e4.diff(t))
                      for i in range(4))
        energy += p["P_MCH"] * (e3.diff(t) ** 2 + e4.diff(t) ** 2) / 2  # the chassis carried by the travel
        # the supports: the series pair of ground and outrigger under each support point, a spring
        # k_i d_i^2 / 2 while in contact and its damper k_i beta d_i'; in the unilateral mode the pair
        # never pulls (the damper's force is cut where the total would: max(0, k (d + beta d')) - k d)
        beta = p["P_TAU"]
        bilateral = p["P_BILAT"] > 0.5
        for i in range(4):
            k = p[f"P_K_{i}"]
            potential += sp.Piecewise((k * d[i] ** 2 / 2, bilateral | (d[i] > 0)), (0, True))
            damper = sp.Piecewise((k * beta * dd[i], bilateral), (sp.Max(-k * d[i], k * beta * dd[i]), d[i] > 0),
                                  (0, True))
            loads.append((point(f"S{i}", -d[i] * N.z), damper * N.z))
        # the elastic slewing bearing: a torsion spring and damper between the slewed frame and the tilted one
        potential += p["P_CL"] * q["xi4"] ** 2 / 2
        torque = -p["P_BL"] * qd["xi4"]
        loads += [(F3, torque * F2.y), (F2, -torque * F2.y)]
        return Parts(frame=N, bodies=tuple(bodies), loads=tuple(loads), energy=energy, potential=potential, origin=O,
                     gravity=-p["P_G"] * N.z)

    def reduced(q, p):  # the chassis at the bearing: its heave, roll and pitch, (w_B, alpha_B, beta_B) = G d
        return {name: sum(p[f"P_G3_{4 * row + i}"] * q[f"d{i}"] for i in range(4)) for row, name in enumerate(CHASSIS)}

    name = "truck crane, load on the rope (seven DOF)" if pendulum else "truck crane (five DOF)"
    return Declaration(name, coordinates, parameters, build, prescribed=OPERATIONS, simplify=False, reduced=reduced,
                       angles=ANGLES)


#: the generated modules (``crane_env/physics/generated/``) by load
MODULES = {"hook": "truck_crane", "pendulum": "truck_crane_pendulum"}
COMMAND = "python -m crane_env.physics.declared_crane"


def module_path(load: str) -> Path:
    """The checked-in module of the ``load``'s generated kernels."""
    return Path(__file__).with_name("generated") / f"{MODULES[load]}.py"


def generated_source(load: str) -> str:
    """The text of the ``load``'s generated module: ``equations(q, qd, u, ud, udd, p, M, f)`` and
    ``equations_energy(q, qd, u, ud, p, out)`` (:func:`~crane_env.physics.declaration.module_source`)."""
    return module_source(truck_crane(load), "equations", COMMAND)


def main(argv: list[str] | None = None) -> int:
    """Write the generated modules (``--check``: compare them with a fresh generation instead)."""
    parser = argparse.ArgumentParser(prog=COMMAND,
                                     description="generate the truck crane's kernels from its declaration")
    parser.add_argument("--check", action="store_true",
                        help="exit 1 when a checked-in module differs from its generation")
    parser.add_argument("--load", choices=LOADS, action="append", help="only this load's module (default: all)")
    args = parser.parse_args(argv)
    stale = []
    for load in args.load or LOADS:
        path = module_path(load)
        text = generated_source(load)
        if args.check:
            if not path.exists() or path.read_text() != text:
                stale.append(str(path))
        else:
            path.write_text(text)
            print(f"wrote {path} ({len(text.splitlines())} lines)")
    if stale:
        print(f"stale generated modules (regenerate with {COMMAND}): {', '.join(stale)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
