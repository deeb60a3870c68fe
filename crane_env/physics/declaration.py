"""Mechanical models declared once, their equations derived symbolically and generated as code.

A :class:`Declaration` names a model's generalized coordinates, its prescribed operations (motions
imposed as functions of time, as the crane's drives impose theirs), its parameters and its parts the
way the physics reads: the bodies (a mass at a point, with an inertia where it is a rigid body), the
springs and dampers (as loads), gravity. ``sympy.physics.mechanics`` derives the equations of motion
from it by Kane's method,

    M(q, u, p) q'' = f(q, q', u, u', u'', p),

as numeric sums of the bodies' partial velocities and accelerations (:meth:`Declaration.assembly`;
:meth:`Declaration.equations` expands them symbolically, the check of a small model), and
:func:`generate` writes them as the source of one plain-Python function with common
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
    parameter symbols ``p`` (dicts by name).

    ``reduced`` (optional) names coordinates through which a group of parts moves, each a linear
    combination of the coordinates with constant coefficients: ``reduced(q, p) -> {name: expression}``
    (the crane's upper assembly moves with the chassis at the bearing, three combinations of the four
    support compressions). ``build`` then finds them in ``q`` and ``qd`` like the coordinates, and the
    equations are derived in the coordinates and these together, then mapped onto the coordinates by
    the combination's matrix J (M = J^T M' J, f = J^T f'): Kane's sums run over the fewer columns the
    parts move in (the truck crane's kernel evaluates faster so than the hand-written sums,
    ``benchmarks/bench_declared.py``)."""

    name: str
    coordinates: tuple[str, ...]
    parameters: tuple[str, ...]
    build: Any
    prescribed: tuple[str, ...] = ()
    #: simplify M and f (small models; a large one takes long and gains little over the CSE)
    simplify: bool = True
    reduced: Any = None
    #: names (coordinates, reduced coordinates or prescribed operations) whose cosine and sine the
    #: ``_trig`` kernel takes as inputs, (cos, sin) of each in this order (:func:`generate`)
    angles: tuple[str, ...] = ()
    _derived: dict = field(default_factory=dict, repr=False)

    def equations(self):
        """(M, f, q, qd, u, p): the mass matrix and forcing (sympy matrices) of M q'' = f, with the
        coordinate functions, their rates, the prescribed functions and the parameter symbols (tuples
        in declaration order)."""
        d = self._derive()
        q, qd, u, p, _ = self.symbols()
        return (d["M"], d["f"], tuple(q[n] for n in self.coordinates), tuple(qd[n] for n in self.coordinates),
                tuple(u[n] for n in self.prescribed), tuple(p[n] for n in self.parameters))

    def energies(self):
        """(T, V): the kinetic energy (the bodies' and the declared ``energy``) and the declared
        ``potential`` energy [J], sympy expressions in the coordinates, their rates, the prescribed
        functions and the parameters."""
        import sympy as sp
        from sympy.physics import mechanics as sm

        q, qd, _, _, parts = self.symbols()
        t = sm.dynamicsymbols._t
        T = sp.sympify(parts.energy) + sum((sm.kinetic_energy(parts.frame, b) for b in parts.bodies), sp.S.Zero)
        V = sp.sympify(parts.potential)
        rates = {q[n].diff(t): qd[n] for n in self._extended()}
        onto = self._onto()
        return T.subs(rates).subs(onto), V.subs(rates).subs(onto)

    def _names(self) -> tuple[str, ...]:
        return tuple(self._derived["reduced"]) if self.reduced is not None else ()

    def _extended(self) -> tuple[str, ...]:
        """The coordinates the parts are derived in: the coordinates, then the reduced ones."""
        self.symbols()
        return self.coordinates + self._names()

    def symbols(self):
        """(q, qd, u, p, parts): the coordinate functions and their rates (the reduced coordinates'
        too), the prescribed functions and the parameter symbols (dicts by name), and the
        declaration's :class:`Parts` built on them."""
        if "parts" not in self._derived:
            import sympy as sp
            from sympy.physics import mechanics as sm

            q = {n: sm.dynamicsymbols(n) for n in self.coordinates}
            qd = {n: sm.dynamicsymbols(n + "_d") for n in self.coordinates}
            u = {n: sm.dynamicsymbols(n) for n in self.prescribed}
            p = {n: sp.Symbol(n, real=True) for n in self.parameters}
            reduced = {}
            if self.reduced is not None:
                reduced = dict(self.reduced(dict(q), p))
                for name, value in reduced.items():
                    if name in q or name in u or name in p:
                        raise ValueError(f"{self.name}: the reduced coordinate {name!r} is already a name of the model")
                    value = sp.sympify(value)
                    coefficients = [value.diff(q[c]) for c in self.coordinates]
                    if any(c.has(*q.values()) for c in coefficients) or value.subs({v: 0 for v in q.values()}) != 0:
                        raise ValueError(f"{self.name}: the reduced coordinate {name!r} = {value} is not a linear "
                                         "combination of the coordinates")
                    reduced[name] = coefficients
                q.update({n: sm.dynamicsymbols(n) for n in reduced})
                qd.update({n: sm.dynamicsymbols(n + "_d") for n in reduced})
            self._derived.update(symbols=(q, qd, u, p), reduced=reduced, parts=self.build(sm, q, qd, u, p))
        return (*self._derived["symbols"], self._derived["parts"])

    def _onto(self) -> dict:
        """The reduced coordinates and their rates as the combinations of the coordinates (a subs dict)."""
        q, qd, _, _, _ = self.symbols()
        out = {}
        for name, c in self._derived["reduced"].items():
            out[q[name]] = sum((a * q[k] for a, k in zip(c, self.coordinates, strict=True)), 0)
            out[qd[name]] = sum((a * qd[k] for a, k in zip(c, self.coordinates, strict=True)), 0)
        return out

    def _jacobian(self) -> list[list]:
        """J: the extended coordinates' rates (:meth:`_extended`) per coordinate rate."""
        n = len(self.coordinates)
        J = [[1 if j == i else 0 for j in range(n)] for i in range(n)]
        return J + [list(c) for c in self._derived["reduced"].values()]

    def _mapped(self, M_ext, f_ext):
        """M = J^T M' J and f = J^T f' (nested lists) of the extended coordinates' M', f'."""
        import sympy as sp

        self.symbols()
        J = self._jacobian()
        m, n = len(J), len(self.coordinates)
        rows = [[sp.Add(*(J[r][a] * M_ext[r][s] for r in range(m) if J[r][a] != 0 and M_ext[r][s] != 0))
                 for s in range(m)] for a in range(n)]  # (J^T M')[a][s]
        M = [[sp.Add(*(rows[a][s] * J[s][b] for s in range(m) if J[s][b] != 0)) if b >= a else None
              for b in range(n)] for a in range(n)]
        for a in range(n):
            for b in range(a):
                M[a][b] = M[b][a]
        f = [sp.Add(*(J[r][a] * f_ext[r] for r in range(m) if J[r][a] != 0)) for a in range(n)]
        return M, f

    def _derive(self) -> dict:
        if "M" in self._derived:
            return self._derived
        import sympy as sp
        from sympy.physics import mechanics as sm

        t = sm.dynamicsymbols._t
        q, qd, u, p, parts = self.symbols()
        names = self._extended()
        qs = [q[n] for n in names]
        us = [qd[n] for n in names]
        kanes = sm.KanesMethod(parts.frame, q_ind=qs, u_ind=us, kd_eqs=[q[n].diff(t) - qd[n] for n in names])
        kanes.kanes_equations(list(parts.bodies), list(parts.loads))
        M_energy, f_energy = self._energy_terms()
        m = len(names)
        M_ext = [[kanes.mass_matrix[i, j] + M_energy[i][j] for j in range(m)] for i in range(m)]
        f_ext = [kanes.forcing[i] + f_energy[i] for i in range(m)]
        M, f = self._mapped(M_ext, f_ext)
        onto = self._onto()
        M, f = sp.Matrix(M).subs(onto), sp.Matrix(f).subs(onto)
        if self.simplify:
            M, f = sp.simplify(M), sp.simplify(f)
        self._derived.update(M=M, f=f)
        return self._derived

    def _energy_terms(self):
        """The parts declared by their energies, by Lagrange's equations d/dt dT/dq' - dT/dq + dV/dq =
        0, in the extended coordinates (:meth:`_extended`): (their terms of M, of f) as nested lists,
        the part of d/dt dT/dq' proportional to q'' in M, the rest in f."""
        import sympy as sp
        from sympy.physics.mechanics import dynamicsymbols

        t = dynamicsymbols._t
        q, qd, _, _, parts = self.symbols()
        names = self._extended()
        T, V = sp.sympify(parts.energy), sp.sympify(parts.potential)
        rates = {q[n].diff(t): qd[n] for n in names}
        no_accelerations = {qd[n].diff(t): 0 for n in names}
        n = len(names)
        M = [[sp.S.Zero] * n for _ in range(n)]
        f = [sp.S.Zero] * n
        for j, name in enumerate(names):
            momentum = T.diff(qd[name])
            for k, other in enumerate(names):
                M[j][k] = momentum.diff(qd[other])
            f[j] = (-momentum.diff(t).subs(rates).subs(no_accelerations) + T.diff(q[name]).subs(rates)
                    - V.diff(q[name]).subs(rates))
        return M, f

    def assembly(self):
        """Kane's equations as the numeric sums they are, M q'' = f with

            M_jk = sum_B m V_j.V_k + W_j.(I W_k),   f_j = sum_B V_j.(-m a0) - W_j.(I alpha0 + w x I w)
                   + sum_loads V_j.F (W_j.T for a torque) + (the parts declared by their energies),

        V_j, W_j the partial velocities and angular velocities of every body (of a load's point or
        frame) with respect to q_j', a0 and alpha0 the accelerations with q'' = 0, the rigid bodies'
        terms in their own frames (where their inertia is constant); with ``reduced`` coordinates
        the sums run over the extended coordinates (:meth:`_extended`) and are mapped onto the
        coordinates by J (:meth:`_mapped`). Returns (kinematics, groups): ``kinematics`` a list of
        (symbol, expression) pairs, the reduced coordinates and their rates first, then the
        components of those vectors; each group (M', f') one part's terms in the extended coordinates,
        in terms of those symbols (nested lists, zeros where it has none): the parts declared by their
        energies, then each body, then the loads. Their sum is :meth:`equations` (which expands the
        same sums symbolically); the generated kernels add them up group by group, each just after the
        kinematics it needs, so that few values are alive at once, and the sums of products stay sums:
        the kernel costs what the kinematics cost."""
        if "assembly" in self._derived:
            return self._derived["assembly"]
        import sympy as sp
        from sympy.physics import mechanics as sm

        t = sm.dynamicsymbols._t
        q, qd, _, _, parts = self.symbols()
        names = self._extended()
        rates = [qd[n] for n in names]
        first = {q[n].diff(t): qd[n] for n in names}
        at_rest = {**first, **{r.diff(t): 0 for r in rates}}  # q' as the rates, q'' = 0
        kinematics = list(self._onto().items())
        named, components = _namer(kinematics)

        n = len(rates)

        def group():
            return [[sp.S.Zero] * n for _ in range(n)], [sp.S.Zero] * n

        def mirrored(M, f):
            for j in range(n):
                for k in range(j):
                    M[j][k] = M[k][j]
            return M, f

        M_energy, f_energy = self._energy_terms()
        M, f = group()
        for j in range(n):
            f[j] = named(f_energy[j], "e")
            for k in range(j, n):
                M[j][k] = named(M_energy[j][k], "e")
        groups = [mirrored(M, f)]
        bodies, loads = _kane_terms(parts, rates, first, at_rest, named, components)
        for m, V, a0, W, I, torque in bodies:
            M, f = group()
            for j in range(n):
                for k in range(j, n):
                    M[j][k] += m * _dot(V[j], V[k])
                f[j] -= m * _dot(V[j], a0)
            if W is not None:
                for j in range(n):
                    IW = _times(I, W[j])
                    for k in range(j, n):
                        M[j][k] += _dot(W[k], IW)
                    f[j] -= _dot(W[j], torque)
            groups.append(mirrored(M, f))
        M, f = group()
        for partial, F in loads:
            for j in range(n):
                f[j] += _dot(partial[j], F)
        groups.append(mirrored(M, f))
        self._derived["assembly"] = (kinematics, groups)
        return self._derived["assembly"]

    def drives(self):
        """The generalized forces the prescribed operations take from their drives, Q_j along u_j, at
        given coordinate accelerations: Kane's sums with the partial velocities with respect to u_j'
        and the bodies' whole accelerations,

            Q_j = sum_B V_j.(m a) + W_j.(I alpha + w x I w) - sum_loads V_j.F (W_j.T)
                  + d/dt dT_e/du_j' - dT_e/du_j + dV/du_j

        (T_e, V the parts declared by their energies). Returns (kinematics, Q) as
        :meth:`assembly`, in terms of the symbols ``qdd_i`` of the coordinates' accelerations as well."""
        if "drives" in self._derived:
            return self._derived["drives"]
        import sympy as sp
        from sympy.physics import mechanics as sm

        t = sm.dynamicsymbols._t
        q, qd, u, _, parts = self.symbols()
        names = self._extended()
        J = self._jacobian()
        n = len(self.coordinates)
        qdd = [sp.Symbol(f"qdd_{i}") for i in range(n)]
        first = {q[k].diff(t): qd[k] for k in names}
        whole = {**first, **{qd[k].diff(t): sum((J[r][i] * qdd[i] for i in range(n)), 0)
                             for r, k in enumerate(names)}}
        rates = [u[k].diff(t) for k in self.prescribed]
        kinematics = list(self._onto().items())
        named, components = _namer(kinematics)

        T, V = sp.sympify(parts.energy), sp.sympify(parts.potential)
        Q = []
        for j, k in enumerate(self.prescribed):
            momentum = T.diff(rates[j])
            Q.append(named(momentum.diff(t).subs(whole).subs(first) - T.diff(u[k]).subs(first)
                           + V.diff(u[k]).subs(first), "e"))
        bodies, loads = _kane_terms(parts, rates, first, whole, named, components)
        for m, Vu, a, Wu, _, torque in bodies:
            for j in range(len(rates)):
                Q[j] += m * _dot(Vu[j], a)
                if Wu is not None:
                    Q[j] += _dot(Wu[j], torque)
        for partial, F in loads:
            for j in range(len(rates)):
                Q[j] -= _dot(partial[j], F)
        self._derived["drives"] = (kinematics, Q)
        return self._derived["drives"]

    def bodies(self):
        """Per body, in declaration order: its kinetic energy [J] and the height of its mass centre
        above the frame's origin [m] (along the frame's z: its gravity's potential is m g z), sympy
        expressions in the coordinates, their rates, the prescribed functions and the parameters."""
        import sympy as sp
        from sympy.physics import mechanics as sm

        q, qd, _, _, parts = self.symbols()
        t = sm.dynamicsymbols._t
        N = parts.frame
        origin = parts.origin
        if origin is None:
            raise ValueError(f"{self.name}: its parts name no origin, the point heights are measured from")
        rates = {q[n].diff(t): qd[n] for n in self._extended()}
        onto = self._onto()
        out = []
        for b in parts.bodies:
            kinetic = sp.sympify(sm.kinetic_energy(N, b)).subs(rates).subs(onto)
            height = sp.sympify(b.masscenter.pos_from(origin).dot(N.z)).subs(onto)
            out.append((b.name, kinetic, height))
        return out


def _dot(a, b):
    import sympy as sp

    return sp.Add(*(x * y for x, y in zip(a, b, strict=True)))


def _times(I, x):
    """The 3 x 3 ``I`` times the vector ``x`` (nested lists)."""
    return [_dot(I[r], x) for r in range(3)]


def _kane_terms(parts, rates, first, accelerations, named, components):
    """What Kane's sums take of the parts, with respect to the speeds ``rates``: per body (m, V, a, W,
    I, T), its partial velocities V[j] (components in the inertial frame), its mass centre's
    acceleration a (with ``first``, then ``accelerations`` substituted: the coordinates' rates, and
    what their accelerations are), and for a rigid body in its own frame its partial angular
    velocities W[j], its inertia I and its inertia torque T = I alpha + w x I w (None for a particle);
    then per load (partial, F), the partial velocities of its point (angular velocities of its frame)
    and its force (torque). Every component a symbol of ``named`` / ``components``."""
    from sympy.physics import mechanics as sm

    N = parts.frame

    def partials(vector, frame, stem):
        return [components(vector.diff(r, N), frame, stem) for r in rates]

    bodies = []
    for body in parts.bodies:
        v = body.masscenter.vel(N).subs(first)
        V = partials(v, N, "v")
        a = components(v.dt(N).subs(accelerations), N, "a")
        W = I = torque = None
        if isinstance(body, sm.RigidBody):
            B = body.frame
            w = B.ang_vel_in(N).subs(first)
            W = partials(w, B, "w")
            wB = components(w, B, "w")
            al = components(w.dt(N).subs(accelerations), B, "al")
            inertia = body.inertia[0].to_matrix(B)
            I = [[named(inertia[r, c], "i") for c in range(3)] for r in range(3)]
            Iw = _times(I, wB)
            gyro = [wB[1] * Iw[2] - wB[2] * Iw[1], wB[2] * Iw[0] - wB[0] * Iw[2], wB[0] * Iw[1] - wB[1] * Iw[0]]
            torque = [x + y for x, y in zip(_times(I, al), gyro, strict=True)]
        bodies.append((body.mass, V, a, W, I, torque))
    loads = []
    for where, load in parts.loads:
        if isinstance(where, sm.ReferenceFrame):
            partial = partials(where.ang_vel_in(N).subs(first), N, "w")
        else:
            partial = partials(where.vel(N).subs(first), N, "v")
        loads.append((partial, components(load.subs(first), N, "l")))
    return bodies, loads


def _namer(kinematics: list):
    """(named, components): ``named(value, stem)`` appends (a new symbol, value) to ``kinematics``
    and returns the symbol (0 for a zero); ``components(vector, frame, stem)`` names a vector's three."""
    import sympy as sp

    def named(value, stem):
        value = sp.sympify(value)
        if value == 0:
            return sp.S.Zero
        s = sp.Symbol(f"{stem}_{len(kinematics)}")
        kinematics.append((s, value))
        return s

    def components(vector, frame, stem):
        return [named(vector.dot(e), stem) for e in (frame.x, frame.y, frame.z)]

    return named, components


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
    #: the point fixed in ``frame`` that heights are measured from (:meth:`Declaration.bodies`)
    origin: Any = None


def _printed(declaration: Declaration, entries: list, signature: str, targets: list[str], doc: str,
             kinematics: list | None = None, trig: str | None = None, groups: list | None = None) -> str:
    """The source of ``def signature:`` computing the sympy ``entries`` of the declaration into
    ``targets`` (one assignment each), common subexpressions computed once; ``kinematics``: (symbol,
    expression) pairs the entries are written in (:meth:`Declaration.assembly`), with their own
    common subexpressions; ``trig``: the name of the argument holding the cosines and sines of the
    declaration's ``angles``, read instead of computed; ``groups``: instead of ``entries`` and
    ``targets``, lists of (target, expression) assignments made in this order, each list with its own
    common subexpressions (a target may be a local name that later expressions read as a symbol).

    Every value is computed just before the first assignment that needs it, in the order of the
    assignments: a kernel whose parts are added group by group then keeps few values alive at once
    (spilled registers cost most where a loop over cranes vectorises it)."""
    import sympy as sp
    from sympy.core.function import AppliedUndef
    from sympy.physics.mechanics import dynamicsymbols
    from sympy.printing.pycode import PythonCodePrinter

    if groups is None:
        groups = [list(zip(targets, entries, strict=True))]
    q, qd, u, p, _ = declaration.symbols()
    names = {}  # a derivative of a prescribed function is matched before the function inside it
    for i, n in enumerate(declaration._names()):  # the reduced coordinates: computed first (kinematics)
        names[q[n]] = sp.Symbol(f"r_{i}")
        names[qd[n]] = sp.Symbol(f"rd_{i}")
    q, qd = (tuple(d[n] for n in declaration.coordinates) for d in (q, qd))
    u, p = tuple(u.values()), tuple(p.values())
    t = dynamicsymbols._t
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
    given = {}  # with ``trig``: cos and sin of the declared angles, read from it
    if trig is not None:
        q_, _, u_, _, _ = declaration.symbols()
        for k, a in enumerate(declaration.angles):
            x = {**q_, **u_}[a].xreplace(names)
            given[sp.cos(x)] = sp.Symbol(f"cos_{k}")
            given[sp.sin(x)] = sp.Symbol(f"sin_{k}")

    def mapped(e):
        return sp.sympify(e).xreplace(names).xreplace(given)

    kinematics = [(k.xreplace(names), mapped(e)) for k, e in kinematics or ()]
    groups = [[(target, mapped(e)) for target, e in g] for g in groups]
    every = [e for _, e in kinematics] + [e for g in groups for _, e in g]
    left = set().union(*(e.atoms(AppliedUndef, sp.Derivative) for e in every))
    if left:
        raise ValueError(f"{declaration.name}: the equations depend on {sorted(map(str, left))}, which are neither "
                         "coordinates, their rates nor prescribed operations")
    # the definitions: the kinematics (one elimination of common subexpressions over all of them), then
    # each group's own; no preprocessing ("basic" factors terms first: ten times the time for as many
    # operations)
    defined = {}  # symbol -> expression, in definition order
    q_all, qd_all = declaration.symbols()[:2]
    reduced = {names[v[n]] for n in declaration._names() for v in (q_all, qd_all)}
    defined.update((k, e) for k, e in kinematics if k in reduced)
    rest = [(k, e) for k, e in kinematics if k not in reduced]
    if rest:
        common, values = sp.cse([e for _, e in rest], symbols=sp.numbered_symbols("c_"), optimizations=None)
        defined.update(common)
        defined.update((k, v) for (k, _), v in zip(rest, values, strict=True))
    assignments = []
    stem = "s" if kinematics else "c"
    for i, g in enumerate(groups):
        common, values = sp.cse([e for _, e in g], symbols=sp.numbered_symbols(f"{stem}{i}_" if len(groups) > 1
                                                                                  else f"{stem}_"), optimizations=None)
        defined.update(common)
        assignments += [(target, v) for (target, _), v in zip(g, values, strict=True)]
    order = {k: i for i, k in enumerate(defined)}
    # plain Python: x**2 stays a power (numba's lowering of it vectorises in the batched kernel, where
    # a product written out did not: 0.6 x the batched environment's throughput)
    printer = PythonCodePrinter({"standard": "python3", "fully_qualified_modules": True})
    body, done = [], set()

    def emit(expr):  # the definitions expr needs and not yet computed, each after its own (depth first)
        stack = [(expr, False)]
        while stack:
            e, ready = stack.pop()
            if ready:
                if e not in done:
                    done.add(e)
                    body.append(f"    {e} = {printer.doprint(defined[e])}")
                continue
            need = sorted((s for s in e.free_symbols if s in defined and s not in done), key=order.get, reverse=True)
            for s in need:
                stack.append((s, True))
                stack.append((defined[s], False))

    for target, value in assignments:
        emit(value)
        body.append(f"    {target} = {printer.doprint(value)}")
    used = set().union(*(defined[s].free_symbols for s in done), *(v.free_symbols for _, v in assignments))
    lines = [f"def {signature}:", f'    """{doc}"""']
    for prefix, values in (("q", q), ("qd", qd), ("qdd", q), ("u", u), ("ud", u), ("udd", u), ("p", p)):
        lines += [f"    {prefix}_{i} = {prefix}[{i}]" for i in range(len(values)) if sp.Symbol(f"{prefix}_{i}") in used]
    for k in range(len(declaration.angles) if trig is not None else 0):
        lines += [f"    {fn}_{k} = {trig}[{2 * k + j}]" for j, fn in enumerate(("cos", "sin"))
                  if sp.Symbol(f"{fn}_{k}") in used]
    return "\n".join(lines + body) + "\n"


def generate(declaration: Declaration, name: str = "kernel", trig: bool = False) -> str:
    """The source of ``def name(q, qd, u, ud, udd, p, M, f)``: the declaration's M and f at
    coordinates ``q``, rates ``qd``, prescribed values ``u`` with their derivatives ``ud``, ``udd`` and
    parameters ``p`` (in declaration order), written into ``M`` (n, n) and ``f`` (n,): Kane's sums
    (:meth:`Declaration.assembly`) added up part by part in the extended coordinates, each part just
    after the components of its partial velocities and accelerations (common subexpressions computed
    once), then mapped onto the coordinates. With ``trig``, ``def name(q, qd, u, ud, udd, p, M, f,
    trig)``: the cosines and sines of the declaration's ``angles`` are read from ``trig`` (cos, sin of
    each in turn), so that a caller computes them as it needs (once per row of a table, or as plain
    arithmetic that vectorises)."""
    import sympy as sp

    kinematics, parts = declaration.assembly()
    m, n = len(parts[0][1]), len(declaration.coordinates)
    A = [[sp.Symbol(f"A_{min(j, k)}_{max(j, k)}") for k in range(m)] for j in range(m)]
    B = [sp.Symbol(f"B_{j}") for j in range(m)]
    started: set = set()
    groups = []
    for M_part, f_part in parts:  # the accumulators of the extended coordinates' M' and f'
        g = []
        entries = [(A[j][k], M_part[j][k]) for j in range(m) for k in range(j, m)] + list(zip(B, f_part, strict=True))
        for acc, value in entries:
            if value != 0:
                g.append((str(acc), acc + value if acc in started else value))
                started.add(acc)
        groups.append(g)
    zero = {s: 0 for row in A for s in row if s not in started} | {s: 0 for s in B if s not in started}
    M, f = declaration._mapped([[a.xreplace(zero) for a in row] for row in A], [b.xreplace(zero) for b in B])
    # M is symmetric: its lower triangle into local values, each stored twice (a store read back would
    # make the compiler reload what may share memory with it: the batched kernel's rows are one array)
    lower = [(i, j) for i in range(n) for j in range(i + 1)]
    groups.append([(f"m_{i}_{j}", M[i][j]) for i, j in lower] + [(f"f[{i}]", f[i]) for i in range(n)])
    doc = f"{declaration.name}: M q'' = f (generated by crane_env.physics.declaration)."
    if trig:
        angles = ", ".join(declaration.angles)
        doc = doc[:-1] + f", the cosines and sines of {angles} given in ``trig``."
    source = _printed(declaration, [], f"{name}(q, qd, u, ud, udd, p, M, f{', trig' if trig else ''})", [], doc,
                      kinematics, "trig" if trig else None, groups=groups)
    stores = [f"    M[{i}, {j}] = m_{i}_{j}" + (f"\n    M[{j}, {i}] = m_{i}_{j}" if i != j else "") for i, j in lower]
    return source + "\n".join(stores) + "\n"


def generate_energy(declaration: Declaration, name: str = "energy") -> str:
    """The source of ``def name(q, qd, u, ud, p, out)``: the declaration's kinetic energy ``out[0]``
    and potential energy ``out[1]`` [J] (:meth:`Declaration.energies`)."""
    T, V = declaration.energies()
    return _printed(declaration, [T, V], f"{name}(q, qd, u, ud, p, out)", ["out[0]", "out[1]"],
                    f"{declaration.name}: kinetic and potential energy (generated by crane_env.physics.declaration).")


def generate_drives(declaration: Declaration, name: str = "drives") -> str:
    """The source of ``def name(q, qd, qdd, u, ud, udd, p, Q)``: the generalized forces the prescribed
    operations take from their drives (:meth:`Declaration.drives`) at coordinate accelerations
    ``qdd``, written into ``Q`` (one per prescribed operation)."""
    kinematics, Q = declaration.drives()
    return _printed(declaration, Q, f"{name}(q, qd, qdd, u, ud, udd, p, Q)", [f"Q[{j}]" for j in range(len(Q))],
                    f"{declaration.name}: the drives' generalized forces (generated by crane_env.physics.declaration).",
                    kinematics)


def generate_bodies(declaration: Declaration, name: str = "bodies") -> str:
    """The source of ``def name(q, qd, u, ud, p, out)``: per body b in declaration order its kinetic
    energy ``out[2 b]`` [J] and the height of its mass centre ``out[2 b + 1]`` [m]
    (:meth:`Declaration.bodies`)."""
    rows = declaration.bodies()
    entries = [e for _, kinetic, height in rows for e in (kinetic, height)]
    names = ", ".join(n for n, _, _ in rows)
    return _printed(declaration, entries, f"{name}(q, qd, u, ud, p, out)", [f"out[{i}]" for i in range(len(entries))],
                    f"{declaration.name}: per body ({names}) its kinetic energy and the height of its mass "
                    "centre (generated by crane_env.physics.declaration).")


def module_source(declaration: Declaration, name: str, origin: str) -> str:
    """A module of the declaration's compiled kernels: ``name`` (:func:`generate`), ``name_trig`` (the
    same given the cosines and sines of the declared ``angles``, inlined into its callers; only where
    the declaration names angles), ``name_energy`` (:func:`generate_energy`), ``name_drives``
    (:func:`generate_drives`) and ``name_bodies`` (:func:`generate_bodies`), each
    ``numba.njit(cache=True)``; ``origin`` names the command that writes it."""
    header = (f'"""{declaration.name}: generated from its declaration by {origin}; do not edit.\n\n'
              f"Coordinates {', '.join(declaration.coordinates)}; prescribed "
              f"{', '.join(declaration.prescribed) or 'none'}; parameters in declaration order.\n"
              '"""\n\n# ruff: noqa\nimport math\n\nfrom numba import njit\n\n\n')
    trig = ("\n\n@njit(cache=True, inline=\"always\")\n" + generate(declaration, name + "_trig", trig=True)
            if declaration.angles else "")
    return (header + "@njit(cache=True)\n" + generate(declaration, name) + trig + "\n\n@njit(cache=True)\n"
            + generate_energy(declaration, name + "_energy") + "\n\n@njit(cache=True)\n"
            + generate_drives(declaration, name + "_drives") + "\n\n@njit(cache=True)\n"
            + generate_bodies(declaration, name + "_bodies"))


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
        return Parts(frame=N, bodies=(body,), loads=(gravity, *damping), origin=O)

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
        return Parts(frame=N, bodies=(body,), loads=(gravity, *damping), origin=O)

    return Declaration("slewing pendulum", ("alpha", "beta"), ("m", "L", "R", "g", "c"), build, prescribed=("theta",))
