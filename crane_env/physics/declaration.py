"""Mechanical models declared once, their equations derived symbolically and generated as code.

A :class:`Declaration` names a model's generalized coordinates, its prescribed operations (motions
imposed as functions of time, as the crane's drives impose theirs), its parameters and its parts the
way the physics reads: the bodies (a mass at a point, with an inertia where it is a rigid body), the
springs and dampers (as loads), gravity. ``sympy.physics.mechanics`` derives the equations of motion
from it (Kane's method, :meth:`Declaration.equations`):

    M(q, u, p) q'' = f(q, q', u, u', u'', p),

and :func:`generate` writes them as the source of one plain-Python function with common
subexpressions eliminated (``sympy.cse``), which :func:`compile_source` turns into a numba kernel
``kernel(q, qd, u, ud, udd, p, M, f)`` (arrays: coordinates, rates, the prescribed values and their
first and second derivatives, parameters; M and f written in place). Adding a coordinate is a change
to the declaration, not to the kernel.

The source is generated here in memory; a model whose kernel the package runs is to be generated
once and checked in, with a test that regenerating it gives the same text (sympy is a development
dependency, not one of the package's).

Signs and units: SI throughout; ``z`` up, gravity ``-g`` along z. The declared models:
:func:`spherical_pendulum`, the load on its rope (two swing angles), and :func:`slewing_pendulum`,
the same rope hanging from an arm that slews by a prescribed angle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class Declaration:
    """A model: ``coordinates`` (names of q), ``parameters`` (names of p), ``prescribed`` (names of
    the operations u, functions of time) and ``build``, a function ``build(sm, q, qd, u, p) -> Parts``
    that declares its parts with ``sm`` (``sympy.physics.mechanics``) in terms of the coordinate
    functions ``q`` (``dynamicsymbols``), their rates ``qd``, the prescribed functions ``u`` and the
    parameter symbols ``p`` (dicts by name)."""

    name: str
    coordinates: tuple[str, ...]
    parameters: tuple[str, ...]
    build: Any
    prescribed: tuple[str, ...] = ()
    #: simplify M and f (small models; a large one takes long and gains little over the CSE)
    simplify: bool = True
    _derived: dict = field(default_factory=dict, repr=False)

    def equations(self):
        """(M, f, q, qd, u, p): the mass matrix and forcing (sympy matrices) of M q'' = f, with the
        coordinate functions, their rates, the prescribed functions and the parameter symbols (tuples
        in declaration order)."""
        d = self._derive()
        return d["M"], d["f"], d["q"], d["qd"], d["u"], d["p"]

    def energies(self):
        """(T, V): the kinetic energy (the bodies' and the declared ``energy``) and the declared
        ``potential`` energy [J], sympy expressions in the symbols of :meth:`equations`."""
        d = self._derive()
        return d["T"], d["V"]

    def _derive(self) -> dict:
        if self._derived:
            return self._derived
        import sympy as sp
        from sympy.physics import mechanics as sm

        t = sm.dynamicsymbols._t
        q = {n: sm.dynamicsymbols(n) for n in self.coordinates}
        qd = {n: sm.dynamicsymbols(n + "_d") for n in self.coordinates}
        u = {n: sm.dynamicsymbols(n) for n in self.prescribed}
        p = {n: sp.Symbol(n, real=True) for n in self.parameters}
        parts = self.build(sm, q, qd, u, p)
        qs = [q[n] for n in self.coordinates]
        us = [qd[n] for n in self.coordinates]
        kanes = sm.KanesMethod(parts.frame, q_ind=qs, u_ind=us, kd_eqs=[q[n].diff(t) - qd[n] for n in self.coordinates])
        kanes.kanes_equations(list(parts.bodies), list(parts.loads))
        M = sp.Matrix(kanes.mass_matrix)
        f = sp.Matrix(kanes.forcing)
        # the parts declared by their energies: Lagrange's equations, d/dt dT/dq' - dT/dq + dV/dq = 0,
        # the part of d/dt dT/dq' proportional to q'' into M, the rest into f
        T, V = sp.sympify(parts.energy), sp.sympify(parts.potential)
        rates = {q[n].diff(t): qd[n] for n in self.coordinates}
        no_accelerations = {qd[n].diff(t): 0 for n in self.coordinates}
        for j, name in enumerate(self.coordinates):
            momentum = T.diff(qd[name])
            for k, other in enumerate(self.coordinates):
                M[j, k] += momentum.diff(qd[other])
            f[j] += (-momentum.diff(t).subs(rates).subs(no_accelerations) + T.diff(q[name]).subs(rates)
                     - V.diff(q[name]).subs(rates))
        if self.simplify:
            M, f = sp.simplify(M), sp.simplify(f)
        kinetic = T + sum((sm.kinetic_energy(parts.frame, b) for b in parts.bodies), sp.S.Zero)
        self._derived.update(M=M, f=f, q=tuple(qs), qd=tuple(us), u=tuple(u[n] for n in self.prescribed),
                             p=tuple(p[n] for n in self.parameters), T=kinetic.subs(rates), V=V.subs(rates))
        return self._derived


@dataclass(frozen=True)
class Parts:
    """What a declaration's ``build`` returns: the inertial ``frame``, the ``bodies`` (``Particle`` or
    ``RigidBody``) and the ``loads`` ((point, force) and (frame, torque) pairs: gravity, springs,
    dampers); and the parts declared by their energies, as the paper declares them: ``energy``, a
    kinetic energy beside the bodies' (a quadratic form in the coordinates' rates, with the prescribed
    rates), and ``potential``, a potential energy (a spring's), both in terms of ``q``, ``qd`` and
    ``u`` and entering by Lagrange's equations."""

    frame: Any
    bodies: tuple
    loads: tuple
    energy: Any = 0
    potential: Any = 0


def _printed(declaration: Declaration, entries: list, signature: str, targets: list[str], doc: str) -> str:
    """The source of ``def signature:`` computing the sympy ``entries`` of the declaration into
    ``targets`` (one assignment each), common subexpressions computed once."""
    import sympy as sp
    from sympy.core.function import AppliedUndef
    from sympy.physics.mechanics import dynamicsymbols
    from sympy.printing.pycode import PythonCodePrinter

    _, _, q, qd, u, p = declaration.equations()
    t = dynamicsymbols._t
    names = {}  # a derivative of a prescribed function is matched before the function inside it
    for i, s in enumerate(u):
        names[s.diff(t, 2)] = sp.Symbol(f"udd_{i}")
        names[s.diff(t)] = sp.Symbol(f"ud_{i}")
        names[s] = sp.Symbol(f"u_{i}")
    for i, s in enumerate(q):
        names[s] = sp.Symbol(f"q_{i}")
    for i, s in enumerate(qd):
        names[s] = sp.Symbol(f"qd_{i}")
    for i, s in enumerate(p):
        names[s] = sp.Symbol(f"p_{i}")
    entries = [sp.sympify(e).xreplace(names) for e in entries]
    left = set().union(*(e.atoms(AppliedUndef, sp.Derivative) for e in entries))
    if left:
        raise ValueError(f"{declaration.name}: the equations depend on {sorted(map(str, left))}, which are neither "
                         "coordinates, their rates nor prescribed operations")
    # no preprocessing ("basic" factors terms first: ten times the time for about as many operations)
    common, reduced = sp.cse(entries, symbols=sp.numbered_symbols("c_"), optimizations=None)
    used = set().union(*(e.free_symbols for _, e in common), *(e.free_symbols for e in reduced))
    printer = PythonCodePrinter({"standard": "python3", "fully_qualified_modules": True})
    lines = [f"def {signature}:", f'    """{doc}"""']
    for prefix, values in (("q", q), ("qd", qd), ("u", u), ("ud", u), ("udd", u), ("p", p)):
        lines += [f"    {prefix}_{i} = {prefix}[{i}]" for i in range(len(values)) if sp.Symbol(f"{prefix}_{i}") in used]
    lines += [f"    {s} = {printer.doprint(e)}" for s, e in common]
    lines += [f"    {target} = {printer.doprint(e)}" for target, e in zip(targets, reduced, strict=True)]
    return "\n".join(lines) + "\n"


def generate(declaration: Declaration, name: str = "kernel") -> str:
    """The source of ``def name(q, qd, u, ud, udd, p, M, f)``: the declaration's M and f at
    coordinates ``q``, rates ``qd``, prescribed values ``u`` with their derivatives ``ud``, ``udd`` and
    parameters ``p`` (in declaration order), written into ``M`` (n, n) and ``f`` (n,), common
    subexpressions computed once."""
    M, f, q, *_ = declaration.equations()
    n = len(q)
    lower = [(i, j) for i in range(n) for j in range(i + 1)]  # M is symmetric: its lower triangle, mirrored
    entries = [M[i, j] for i, j in lower] + [f[i] for i in range(n)]
    targets = [f"M[{i}, {j}]" for i, j in lower] + [f"f[{i}]" for i in range(n)]
    source = _printed(declaration, entries, f"{name}(q, qd, u, ud, udd, p, M, f)", targets,
                      f"{declaration.name}: M q'' = f (generated by crane_env.physics.declaration).")
    mirror = [f"    M[{j}, {i}] = M[{i}, {j}]" for i, j in lower if i != j]
    return source + "\n".join(mirror) + ("\n" if mirror else "")


def generate_energy(declaration: Declaration, name: str = "energy") -> str:
    """The source of ``def name(q, qd, u, ud, p, out)``: the declaration's kinetic energy ``out[0]``
    and potential energy ``out[1]`` [J] (:meth:`Declaration.energies`)."""
    T, V = declaration.energies()
    return _printed(declaration, [T, V], f"{name}(q, qd, u, ud, p, out)", ["out[0]", "out[1]"],
                    f"{declaration.name}: kinetic and potential energy (generated by crane_env.physics.declaration).")


def module_source(declaration: Declaration, name: str, origin: str) -> str:
    """A module of the declaration's compiled kernels: ``name`` (:func:`generate`) and ``name_energy``
    (:func:`generate_energy`), each ``numba.njit(cache=True)``; ``origin`` names the command that
    writes it."""
    header = (f'"""{declaration.name}: generated from its declaration by {origin}; do not edit.\n\n'
              f"Coordinates {', '.join(declaration.coordinates)}; prescribed "
              f"{', '.join(declaration.prescribed) or 'none'}; parameters in declaration order.\n"
              '"""\n\n# ruff: noqa\nimport math\n\nfrom numba import njit\n\n\n')
    return (header + "@njit(cache=True)\n" + generate(declaration, name) + "\n\n@njit(cache=True)\n"
            + generate_energy(declaration, name + "_energy"))


def compile_source(source: str, name: str = "kernel"):
    """The numba-compiled function ``name`` of generated ``source``."""
    import math

    from numba import njit

    scope: dict[str, Any] = {"math": math}
    exec(compile(source, f"<generated {name}>", "exec"), scope)
    return njit(cache=False)(scope[name])


def spherical_pendulum() -> Declaration:
    """The load on its rope: a point mass ``m`` [kg] at rope length ``L`` [m] below a fixed suspension
    point, swung by ``alpha`` [rad] about the x axis and then ``beta`` [rad] about the swung y axis
    (both 0 hanging straight down), under gravity ``g`` [m/s^2], with a linear damping ``c``
    [N m s/rad] on each swing angle."""

    def build(sm, q, qd, u, p):
        N = sm.ReferenceFrame("N")
        A = N.orientnew("A", "Axis", (q["alpha"], N.x))
        B = A.orientnew("B", "Axis", (q["beta"], A.y))
        O = sm.Point("O")
        O.set_vel(N, 0)
        load = O.locatenew("load", -p["L"] * B.z)
        A.set_ang_vel(N, qd["alpha"] * N.x)
        B.set_ang_vel(A, qd["beta"] * A.y)
        load.v2pt_theory(O, N, B)
        body = sm.Particle("m", load, p["m"])
        gravity = (load, -p["m"] * p["g"] * N.z)
        # the damping torques on the two swing joints (the rope's and the air's, as a linear law)
        damping = ((A, -p["c"] * qd["alpha"] * N.x), (B, -p["c"] * qd["beta"] * A.y),
                   (A, p["c"] * qd["beta"] * A.y))
        return Parts(frame=N, bodies=(body,), loads=(gravity, *damping))

    return Declaration("spherical pendulum", ("alpha", "beta"), ("m", "L", "g", "c"), build)


def slewing_pendulum() -> Declaration:
    """The load on its rope below the tip of an arm that slews: the suspension point at radius ``R``
    [m] from the vertical slewing axis, turned by the prescribed angle ``theta`` [rad] about it (z up,
    counter-clockwise); rope length ``L`` [m], load mass ``m`` [kg], gravity ``g``, damping ``c``
    [N m s/rad] on each swing angle. The swing angles are the arm's: ``alpha`` about the arm's radial
    axis (the load swings along the slew, forward and back), then ``beta`` about the swung tangential
    axis (negative: the load swings outward)."""

    def build(sm, q, qd, u, p):
        N = sm.ReferenceFrame("N")
        S = N.orientnew("S", "Axis", (u["theta"], N.z))  # the arm, x radial
        A = S.orientnew("A", "Axis", (q["alpha"], S.x))
        B = A.orientnew("B", "Axis", (q["beta"], A.y))
        O = sm.Point("O")
        O.set_vel(N, 0)
        tip = O.locatenew("tip", p["R"] * S.x)
        load = tip.locatenew("load", -p["L"] * B.z)
        t = sm.dynamicsymbols._t
        kd = {q[n].diff(t): qd[n] for n in ("alpha", "beta")}
        load.set_vel(N, load.pos_from(O).dt(N).subs(kd))
        S.set_ang_vel(N, u["theta"].diff(t) * N.z)
        A.set_ang_vel(S, qd["alpha"] * S.x)
        B.set_ang_vel(A, qd["beta"] * A.y)
        body = sm.Particle("m", load, p["m"])
        gravity = (load, -p["m"] * p["g"] * N.z)
        damping = ((A, -p["c"] * qd["alpha"] * S.x), (B, -p["c"] * qd["beta"] * A.y),
                   (A, p["c"] * qd["beta"] * A.y))
        return Parts(frame=N, bodies=(body,), loads=(gravity, *damping))

    return Declaration("slewing pendulum", ("alpha", "beta"), ("m", "L", "R", "g", "c"), build, prescribed=("theta",))
