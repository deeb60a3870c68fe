"""Mechanical models declared once, their equations derived symbolically and generated as code.

A :class:`Declaration` names a model's generalized coordinates, its prescribed operations (motions
imposed as functions of time, as the crane's drives impose theirs), its parameters and its parts the
way the physics reads: the bodies (a mass at a point, with an inertia where it is a rigid body), the
springs and dampers (as loads), gravity. ``sympy.physics.mechanics`` derives the equations of motion
from it by Kane's method,

    M(q, u, p) q'' = f(q, q', u, u', u'', p),

as numeric sums of the bodies' partial velocities and accelerations (:meth:`Declaration.assembly`;
:meth:`Declaration.equations` expands them symbolically, the check of a small model). What makes
the generated code as cheap as sums written by hand: the kinematics are computed frame by frame
along the chain of orientations (each frame's axes from its parent's, each point's velocity and
acceleration by the transport theorem, :class:`_Kinematics`) instead of expanded into products of
rotations; bodies that move as one rigid assembly in the coordinates are summed through the
assembly's mass, moments, inertia and resultant about a point they share (:func:`_rigid_assemblies`,
found by the generator); gravity enters that resultant (``Parts.gravity``). :func:`generate` writes
them as the source of one plain-Python function with common subexpressions eliminated
(``sympy.cse``), which :func:`compile_source` turns into a numba kernel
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

import itertools
from dataclasses import dataclass, field
from typing import Any, NamedTuple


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
    parts move in."""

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
        if parts.gravity is not None:
            if parts.origin is None:
                raise ValueError(f"{self.name}: its parts declare gravity but no origin, the positions of its "
                                 "weight's potential are measured from")
            V -= sum((b.mass * parts.gravity.dot(b.masscenter.pos_from(parts.origin)) for b in parts.bodies), sp.S.Zero)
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
        weights = [(b.masscenter, b.mass * parts.gravity) for b in parts.bodies] if parts.gravity is not None else []
        kanes.kanes_equations(list(parts.bodies), list(parts.loads) + weights)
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
        frame) with respect to q_j', a0 and alpha0 the accelerations with q'' = 0 (components in the
        inertial frame, computed frame by frame: :class:`_Kinematics`), gravity with the inertia
        forces where the parts declare it (``Parts.gravity``: -m a0 is then m (g - a0)); with
        ``reduced`` coordinates the sums run over the extended coordinates (:meth:`_extended`) and
        are mapped onto the coordinates by J (:meth:`_mapped`). Returns (kinematics, groups):
        ``kinematics`` a list of (symbol, expression) pairs, the reduced coordinates and their rates
        first, then the components of those vectors; each group (M', f') one part's terms in the
        extended coordinates, in terms of those symbols (nested lists, zeros where it has none): the
        parts declared by their energies, then each rigid assembly (its members summed as one body,
        :func:`_assembly_sums`) and each other body, then the loads. Their sum is :meth:`equations`
        (which expands the same sums symbolically); the generated kernels add them up group by
        group, each just after the kinematics it needs, so that few values are alive at once, and
        the sums of products stay sums: the kernel costs what the kinematics cost."""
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
        named = _namer(kinematics)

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
        bodies, loads, kin = _kane_terms(parts, rates, first, at_rest, named)
        assemblies = _rigid_assemblies(parts, rates, first, [q[n] for n in names])
        for members, reference, offsets in assemblies:
            M, f = group()
            _assembly_sums([bodies[b] for b in members], reference, offsets, kin, named, M, f)
            groups.append(mirrored(M, f))
        alone = sorted(set(range(len(bodies))) - {b for members, _, _ in assemblies for b in members})
        for b in (bodies[i] for i in alone):
            M, f = group()
            for j in range(n):
                for k in range(j, n):
                    M[j][k] += b.mass * _dot(b.V[j], b.V[k])
                f[j] += b.mass * _dot(b.V[j], [x - y for x, y in zip(kin.gravity, b.a, strict=True)])
            if b.W is not None:
                torque = _inertia_torque(b.I, b.w, b.al)
                for j in range(n):
                    IW = _times(b.I, b.W[j])
                    for k in range(j, n):
                        M[j][k] += _dot(b.W[k], IW)
                    f[j] -= _dot(b.W[j], torque)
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
        named = _namer(kinematics)

        T, V = sp.sympify(parts.energy), sp.sympify(parts.potential)
        Q = []
        for j, k in enumerate(self.prescribed):
            momentum = T.diff(rates[j])
            Q.append(named(momentum.diff(t).subs(whole).subs(first) - T.diff(u[k]).subs(first)
                           + V.diff(u[k]).subs(first), "e"))
        bodies, loads, kin = _kane_terms(parts, rates, first, whole, named)
        for b in bodies:
            torque = _inertia_torque(b.I, b.w, b.al) if b.W is not None else None
            for j in range(len(rates)):
                Q[j] += b.mass * _dot(b.V[j], [x - y for x, y in zip(b.a, kin.gravity, strict=True)])
                if torque is not None:
                    Q[j] += _dot(b.W[j], torque)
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


class _Kinematics:
    """The parts' kinematics frame by frame, in the inertial frame's components, every value a
    symbol of ``named``: per frame (from the inertial one along the chain of orientations) its axes R
    (R[r][c]: axis c's component r), angular velocity w, partial angular velocities W[j] with
    respect to the speeds ``rates`` and its angular acceleration al (with ``first``, then
    ``accelerations`` substituted: the rates of the coordinates, and what their accelerations are)
    from the parent's and the relative rotation,

        R = R_p L,   w = w_p + R_p l,   al = al_p + R_p l' + w_p x R_p l

    (L the parent's components of the frame's axes, l the relative angular velocity in the parent);
    per point, from the terms m_F (measure numbers in frame F) of its position from the origin,

        r = sum R m,   v = sum R m' + w x R m,   a = sum R m'' + 2 w x R m' + al x R m + w x (w x R m),

    the transport theorem term by term: the products of rotations are never expanded (what sympy's
    ``Vector.dot`` and ``dt`` do, which the code would then evaluate term by term)."""

    def __init__(self, parts, rates, first, accelerations, named):
        from sympy.physics import mechanics as sm

        self.N, self.origin = parts.frame, parts.origin
        self.rates, self.first, self.accelerations, self.named = rates, first, accelerations, named
        self.t = sm.dynamicsymbols._t
        if self.origin is not None:
            try:
                moving = self.origin.vel(self.N) != sm.Vector(0)
            except ValueError:
                moving = True
            if moving:
                raise ValueError(f"the parts' origin {self.origin} is not fixed in the inertial frame {self.N} "
                                 "(its velocity there must be declared 0)")
        zero = [0, 0, 0]
        self._frames = {self.N: ([[1, 0, 0], [0, 1, 0], [0, 0, 1]], zero, [zero] * len(rates), zero)}
        self._parent = {}
        seen, todo = {self.N}, [self.N]
        while todo:  # the orientation tree from the inertial frame (sympy keeps each frame's neighbours)
            F = todo.pop()
            for G in F._dcm_dict:
                if G not in seen:
                    seen.add(G)
                    self._parent[G] = F
                    todo.append(G)
        #: the acceleration of gravity's components (zeros where the parts declare none)
        self.gravity = self.components(parts.gravity, "l") if parts.gravity is not None else [0, 0, 0]

    def _vector(self, values, stem):
        return [self.named(x, stem) for x in values]

    def frame(self, F):
        """(R, w, W, al) of the frame ``F``."""
        if F not in self._frames:
            if F not in self._parent:
                raise ValueError(f"the frame {F} is not oriented from the inertial frame {self.N}")
            P = self._parent[F]
            Rp, wp, Wp, alp = self.frame(P)
            # the frame's angular velocity as declared in the inertial frame is its parent's and its own
            # relative to the parent (the chain this computes): otherwise the declaration is inconsistent
            odd = (F.ang_vel_in(self.N) - P.ang_vel_in(self.N) - F.ang_vel_in(P)).subs(self.first)
            if _numerically_zero(list(odd.to_matrix(self.N)), scale=list(F.ang_vel_in(self.N).to_matrix(self.N))) \
                    is False:
                raise ValueError(f"the angular velocity declared for the frame {F} in {self.N} is not its parent "
                                 f"{P}'s and its own relative to {P}")
            L = P.dcm(F)
            R = [[self.named(sum(Rp[r][k] * L[k, c] for k in range(3)), "x") for c in range(3)] for r in range(3)]
            local = F.ang_vel_in(P).subs(self.first).to_matrix(P)
            lN = _times(Rp, list(local))
            w = self._vector([x + y for x, y in zip(wp, lN, strict=True)], "w")
            W = [self._vector([x + y for x, y in zip(Wp[j], _times(Rp, [e.diff(rate) for e in local]), strict=True)],
                              "w") for j, rate in enumerate(self.rates)]
            rate = _times(Rp, [e.diff(self.t).subs(self.accelerations) for e in local])
            al = self._vector([x + y + z for x, y, z in zip(alp, rate, _cross(wp, lN), strict=True)], "al")
            self._frames[F] = (R, w, W, al)
        return self._frames[F]

    def components(self, vector, stem="o"):
        """A vector's components in the inertial frame (each frame's term named: positions share
        them with :meth:`point`)."""
        out = [0, 0, 0]
        for measures, F in vector.args:
            R = self.frame(F)[0]
            out = [x + y for x, y in zip(out, self._vector(_times(R, list(measures)), stem), strict=True)]
        return out

    def _from_origin(self, point) -> bool:
        """Whether the point's kinematics follow from its position from the origin: there is an
        origin, a position from it, and the point's velocity is declared as that position's rate
        (or not declared)."""
        if self.origin is None:
            return False
        try:
            position = point.pos_from(self.origin)
        except ValueError:
            return False
        try:
            declared = point.vel(self.N)
        except ValueError:
            return True
        rate = position.dt(self.N)
        odd = (declared - rate).subs(self.first).to_matrix(self.N)
        return _numerically_zero(list(odd), scale=list(declared.subs(self.first).to_matrix(self.N))) is not False

    def point(self, where):
        """(r, V, a): the point's (or the position vector's from the origin) position, partial
        velocities V[j] and acceleration, components in the inertial frame: from its position from
        the parts' ``origin`` (:meth:`_from_origin`), or else from its declared velocity (and no
        position)."""
        from sympy.physics import mechanics as sm

        t, n = self.t, len(self.rates)
        if isinstance(where, sm.Point) and not self._from_origin(where):  # its declared velocity
            v = where.vel(self.N).subs(self.first)
            V = [[self.named(x, "v") for x in self.components(v.diff(rate, self.N), "v")] for rate in self.rates]
            a = [self.named(x, "a") for x in self.components(v.dt(self.N).subs(self.accelerations), "a")]
            return None, V, a
        r, V, a = [0, 0, 0], [[0, 0, 0] for _ in range(n)], [0, 0, 0]
        position = where.pos_from(self.origin) if isinstance(where, sm.Point) else where
        for measures, F in position.args:
            R, w, W, al = self.frame(F)
            m = list(measures)
            md = [x.diff(t).subs(self.first) for x in m]
            mdd = [x.diff(t).subs(self.accelerations) for x in md]
            Rm = self._vector(_times(R, m), "o")
            Rmd = self._vector(_times(R, md), "v")
            r = [x + y for x, y in zip(r, Rm, strict=True)]
            for j, rate in enumerate(self.rates):
                term = [x + y for x, y in zip(_times(R, [e.diff(rate) for e in md]), _cross(W[j], Rm), strict=True)]
                V[j] = [x + y for x, y in zip(V[j], term, strict=True)]
            wRm = _cross(w, Rm)
            term = [x + 2 * y + z + u for x, y, z, u in zip(_times(R, mdd), _cross(w, Rmd), _cross(al, Rm),
                                                            _cross(w, wRm), strict=True)]
            a = [x + y for x, y in zip(a, term, strict=True)]
        return (self._vector(r, "o"), [self._vector(v, "v") for v in V], self._vector(a, "a"))


class _Body(NamedTuple):
    """What Kane's sums take of a body (:func:`_kane_terms`), components in the inertial frame."""

    mass: Any
    V: list  # partial velocities of the mass centre, per speed
    a: list  # the mass centre's acceleration
    W: list | None  # partial angular velocities (a rigid body's), per speed
    I: list | None  # inertia tensor about the mass centre
    w: list | None  # angular velocity
    al: list | None  # angular acceleration
    frame: Any  # the rigid body's frame (None for a particle)
    point: Any  # the mass centre


def _inertia_torque(I, w, al):
    """I alpha + w x I w."""
    return [x + y for x, y in zip(_times(I, al), _cross(w, _times(I, w)), strict=True)]


def _kane_terms(parts, rates, first, accelerations, named):
    """What Kane's sums take of the parts, with respect to the speeds ``rates`` (accelerations with
    ``first``, then ``accelerations`` substituted: the coordinates' rates, and what their
    accelerations are): (bodies, loads, kinematics), a :class:`_Body` per body; per load (partial,
    F), the partial velocities of its point (angular velocities of its frame) and its force
    (torque); the :class:`_Kinematics` they were computed with. Components in the inertial frame,
    each a symbol of ``named``."""
    from sympy.physics import mechanics as sm

    kin = _Kinematics(parts, rates, first, accelerations, named)
    bodies = []
    for body in parts.bodies:
        _, V, a = kin.point(body.masscenter)
        if isinstance(body, sm.RigidBody):
            R, w, W, al = kin.frame(body.frame)
            inertia = body.central_inertia.to_matrix(body.frame)  # about the mass centre, as Kane's sums take it
            own = [[named(inertia[x, y], "i") for y in range(3)] for x in range(3)]
            axes = [[R[x][c] for x in range(3)] for c in range(3)]
            I = [[named(_rotated(own, axes, min(x, y), max(x, y)), "i") for y in range(3)] for x in range(3)]
            bodies.append(_Body(body.mass, V, a, W, I, w, al, body.frame, body.masscenter))
        else:
            bodies.append(_Body(body.mass, V, a, None, None, None, None, None, body.masscenter))
    loads = []
    for where, load in parts.loads:
        if isinstance(where, sm.ReferenceFrame):
            partial = kin.frame(where)[2]
        else:
            partial = kin.point(where)[1]
        loads.append((partial, [named(x, "l") for x in kin.components(load.subs(first), "l")]))
    return bodies, loads, kin


def _numeric_values(expressions, seed: int = 0) -> dict:
    """Random values (a substitution) for every coordinate, rate, prescribed function, derivative and
    parameter in ``expressions``: where an identity is checked numerically."""
    import numpy as np
    import sympy as sp
    from sympy.core.function import AppliedUndef
    from sympy.physics.mechanics import dynamicsymbols

    rng = np.random.default_rng(seed)
    atoms = set()
    for e in expressions:
        atoms |= sp.sympify(e).atoms(sp.Derivative, AppliedUndef, sp.Symbol)
    return {a: sp.Float(rng.uniform(0.2, 1.2)) for a in sorted(atoms, key=str) if a != dynamicsymbols._t}


def _real_states(expressions):
    """Random states (:func:`_numeric_values`, seeds 0 to 7), one after another, at which every one
    of the sympy ``expressions`` is a real number, each as (substitution, the expressions' values
    there): a state where one is complex or undefined (a square root of a negative difference of
    parameters drawn at random) is skipped."""
    import numpy as np
    import sympy as sp

    for seed in range(8):
        values = _numeric_values(expressions, seed)
        try:
            x = np.array([complex(sp.sympify(e).xreplace(values)) for e in expressions])
        except TypeError:
            continue
        if np.abs(x.imag).max(initial=0.0) > 0:
            continue
        yield values, x.real


def _numerically_zero(expressions, tolerance: float = 1e-10, scale=None) -> bool | None:
    """Whether the sympy ``expressions`` vanish at two random states (:func:`_real_states`),
    relative to ``scale`` (expressions of the same size) where given; None where fewer than two
    states make them real numbers."""
    import numpy as np

    expressions = list(expressions)
    n = len(expressions)
    found = 0
    for _, x in _real_states(expressions + list(scale or [])):
        ref = x[n:] if scale else x[:n]
        if np.abs(x[:n]).max(initial=0.0) > tolerance * max(1.0, np.abs(ref).max(initial=0.0)):
            return False
        found += 1
        if found == 2:
            return True
    return None


def _rigid_assemblies(parts, rates, first, coordinates, tolerance: float = 1e-10) -> list:
    """The groups of bodies (two or more, one a rigid body) whose partial velocities with respect to
    the speeds ``rates`` are those of points of one rigid body: their rigid bodies' partial angular
    velocities W_j are the same, and every member's V_j = V0_j + W_j x r, r its offset from the
    group's reference point and V0_j the reference point's. Returns per group (members, reference,
    offsets): indices of ``parts.bodies``, the reference point's position from the origin, and each
    member's offset (sympy vectors).

    A member's position counts here by its partial velocities only, so the terms in the inertial
    frame are taken without what does not depend on the ``coordinates`` (a load hanging a prescribed
    rope length below a point of the assembly moves, in the sums, as that point), and the reference
    point is what the members' positions have in common (the crane's bearing centre): the partial
    velocities of the assembly are simplest there. Checked numerically at two random states;
    :func:`_assembly_sums` then writes the group's sums exactly."""
    import numpy as np
    import sympy as sp
    from sympy.physics import mechanics as sm

    N, origin = parts.frame, parts.origin
    if origin is None:
        return []
    zero = {c: 0 for c in coordinates}

    def effective(body):
        out = sm.Vector(0)
        for measures, F in body.masscenter.pos_from(origin).args:
            if F == N:
                measures = measures - measures.xreplace(zero)
            out += sm.Vector([(measures, F)])
        return out

    def partials(vector):
        return [vector.diff(r, N).to_matrix(N) for r in rates]

    def velocity(position):
        return partials(position.dt(N).subs(first))

    def number(m, at):
        return np.array([float(sp.sympify(x).xreplace(values[at])) for x in m], dtype=float)

    positions = [effective(b) for b in parts.bodies]
    terms = []
    for body, r in zip(parts.bodies, positions, strict=True):
        w = partials(body.frame.ang_vel_in(N).subs(first)) if isinstance(body, sm.RigidBody) else None
        terms.append((w, partials(body.masscenter.vel(N).subs(first)), r.to_matrix(N)))
    every = [x for w, v, r in terms for m in (*(w or []), *v, r) for x in m]
    states = list(itertools.islice(_real_states(every), 2))  # two states at which every term is real
    if len(states) < 2:
        return []  # no assembly found: the bodies are summed one by one (the same equations)
    values = [v for v, _ in states]

    def unflattened(x):  # the terms' values at a state, as the terms are nested
        it = iter(x)

        def vector():
            return np.array([next(it) for _ in range(3)])

        return [([vector() for _ in w] if w is not None else None, [vector() for _ in v], vector())
                for w, v, _ in terms]

    points = [unflattened(x) for _, x in states]

    def close(a, b):
        return np.allclose(a, b, rtol=tolerance, atol=tolerance * max(1.0, np.abs(a).max(), np.abs(b).max()))

    def rigid(W0, V0, r0, W, V, r):
        if W is not None and not all(close(a, b) for a, b in zip(W, W0, strict=True)):
            return False
        return all(close(v, v0 + np.cross(w0, r - r0)) for v, v0, w0 in zip(V, V0, W0, strict=True))

    def moves_with(lead, other):
        for at in points:
            W0, V0, r0 = at[lead]
            if not any(np.abs(x).max() > 0 for x in V0 + W0):
                return False
            if not rigid(W0, V0, r0, *at[other]):
                return False
        return True

    groups, taken = [], set()
    for lead, body in enumerate(parts.bodies):
        if lead in taken or not isinstance(body, sm.RigidBody):
            continue
        members = [lead] + [b for b in range(lead + 1, len(parts.bodies)) if b not in taken and moves_with(lead, b)]
        if len(members) < 2:
            continue
        taken.update(members)
        reference = _common(N, [positions[b] for b in members])
        V = velocity(reference)
        try:
            moves = all(rigid(at[lead][0], at[lead][1], at[lead][2], None, [number(x, i) for x in V],
                              number(reference.to_matrix(N), i)) for i, at in enumerate(points))
        except TypeError:
            moves = False
        if not moves:
            reference = positions[lead]  # what they share does not move with them: the lead's mass centre
        groups.append((members, reference, {b: positions[b] - reference for b in members}))
    return groups


def _common(N, positions):
    """The vector of the terms, frame by frame and component by component, that all ``positions``
    (sympy vectors) have in common."""
    from sympy.physics import mechanics as sm

    by_frame = [dict((F, m) for m, F in p.args) for p in positions]
    out = sm.Vector(0)
    for F, m in by_frame[0].items():
        if all(F in other for other in by_frame[1:]):
            shared = [m[c] if all(other[F][c] == m[c] for other in by_frame[1:]) else 0 for c in range(3)]
            out += shared[0] * F.x + shared[1] * F.y + shared[2] * F.z
    return out


def _assembly_sums(members, reference, offsets, kin, named, M, f):
    """Add to ``M`` and ``f`` (upper triangle) Kane's sums over the ``members`` of a rigid assembly
    (their :class:`_Body` terms, the first a rigid body; :func:`_rigid_assemblies`) through its mass,
    first and second moments about the reference point, its inertia tensor and resultant: with V0_j
    the reference point's partial velocities, W_j the assembly's partial angular velocities, r the
    members' ``offsets`` from the reference (components in the inertial frame),

        M_jk = m V0_j.V0_k + V0_j.(W_k x S) + V0_k.(W_j x S) + (W_j.W_k) tr J - W_j.J W_k + W_j.I W_k,
        f_j = V0_j.F + W_j.T,

    m = sum m_b, S = sum m_b r_b, J = sum m_b r_b r_b^T, I = sum I_b, F = sum m_b (g - a_b), T = sum
    r_b x m_b (g - a_b) - (I_F alpha_F + w_F x I_F w_F) (g gravity, I_F the summed inertia of the
    members in the frame F): O(bodies) work instead of O(bodies x columns^2), the sums
    one writes by hand for a composite body."""
    import sympy as sp

    lead = members[0]
    W = lead.W
    V0 = kin.point(reference)[1]
    n = len(V0)
    mt = sp.Add(*(b.mass for b in members))
    zero = sp.S.Zero
    S, F, T = [zero] * 3, [zero] * 3, [zero] * 3
    J = [[zero] * 3 for _ in range(3)]
    for b, offset in zip(members, offsets.values(), strict=True):
        r = kin.components(offset)
        Fb = [b.mass * (g - x) for g, x in zip(kin.gravity, b.a, strict=True)]
        rxF = _cross(r, Fb)
        for x in range(3):
            S[x] += b.mass * r[x]
            F[x] += Fb[x]
            T[x] += rxF[x]
            for y in range(x, 3):
                J[x][y] += b.mass * r[x] * r[y]
    I = [[zero] * 3 for _ in range(3)]
    frames = {b.frame: b for b in members if b.frame is not None}
    for frame, first in frames.items():  # the members in one frame turn together: one inertia torque
        IF = [[named(sp.Add(*(b.I[min(x, y)][max(x, y)] for b in members if b.frame is frame)), "g")
               for y in range(3)] for x in range(3)]
        T = [x - y for x, y in zip(T, _inertia_torque(IF, first.w, first.al), strict=True)]
        I = [[I[x][y] + IF[x][y] for y in range(3)] for x in range(3)]
    S, F, T = ([named(x, "g") for x in v] for v in (S, F, T))
    J = [[named(J[min(x, y)][max(x, y)], "g") for y in range(3)] for x in range(3)]
    I = [[named(I[x][y], "g") for y in range(3)] for x in range(3)]
    trace = J[0][0] + J[1][1] + J[2][2]
    WxS = [_cross(W[j], S) for j in range(n)]
    for j in range(n):
        for k in range(j, n):
            M[j][k] += (mt * _dot(V0[j], V0[k]) + _dot(V0[j], WxS[k]) + _dot(V0[k], WxS[j])
                        + _dot(W[j], W[k]) * trace - _dot(W[j], _times(J, W[k])) + _dot(W[j], _times(I, W[k])))
        f[j] += _dot(V0[j], F) + _dot(W[j], T)


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _rotated(inertia, axes, x, y):
    """Component (x, y) in the inertial frame of a body's inertia given in its own frame, R I R^T
    with R's columns the body's ``axes``; a diagonal one as c E + (a - c) e_x e_x^T + (b - c) e_y
    e_y^T (c a repeated diagonal value: an isotropic body adds c E, a slender rod c (E - e_x e_x^T))."""
    import sympy as sp

    diagonal = all(inertia[r][c] == 0 for r in range(3) for c in range(3) if r != c)
    if not diagonal:
        return sp.Add(*(axes[a][x] * inertia[a][b] * axes[b][y] for a in range(3) for b in range(3)))
    d = [inertia[i][i] for i in range(3)]
    c = next((v for v in d if d.count(v) > 1), d[2])
    rest = [i for i in range(3) if d[i] != c]
    return (c if x == y else sp.S.Zero) + sp.Add(*((d[i] - c) * axes[i][x] * axes[i][y] for i in rest))


def _namer(kinematics: list):
    """``named(value, stem)``: appends (a new symbol, value) to ``kinematics`` and returns the symbol
    (a number for a number; the same symbol for a value named before)."""
    import sympy as sp

    seen: dict = {}

    def named(value, stem):
        value = sp.sympify(value)
        if value.is_Number:
            return value
        if value in seen:
            return seen[value]
        s = sp.Symbol(f"{stem}_{len(kinematics)}")
        kinematics.append((s, value))
        seen[value] = s
        return s

    return named


@dataclass(frozen=True)
class Parts:
    """What a declaration's ``build`` returns: the inertial ``frame``, the ``bodies`` (``Particle`` or
    ``RigidBody``) and the ``loads`` ((point, force) and (frame, torque) pairs: gravity, springs,
    dampers); and the parts declared by their energies, as the paper declares them: ``energy``, a
    kinetic energy beside the bodies' (a quadratic form in the coordinates' rates, with the prescribed
    rates), and ``potential``, a potential energy (a spring's), both in terms of ``q``, ``qd`` and
    ``u`` and entering by Lagrange's equations. ``gravity`` (a vector of ``frame``, the acceleration
    of gravity) pulls on every body's mass: a force m g at its mass centre, and a potential energy
    -m g.r (:meth:`Declaration.energies`); the generator adds it to the bodies' inertia forces, so
    that a rigid assembly's resultant carries it (declared as a load or a potential instead, it
    would be one more sum over the bodies per coordinate)."""

    frame: Any
    bodies: tuple
    loads: tuple
    energy: Any = 0
    potential: Any = 0
    gravity: Any = None
    #: the point fixed in ``frame`` that heights are measured from (:meth:`Declaration.bodies`)
    origin: Any = None


def located(origin, frame, name: str, position, rates: dict):
    """A point at ``position`` (a vector) from ``origin``, its velocity in ``frame`` declared as that
    position's rate, with the coordinates' derivatives replaced by their ``rates`` (a dict): what a
    declaration's ``build`` needs for each point of a body or a load."""
    point = origin.locatenew(name, position)
    point.set_vel(frame, position.dt(frame).subs(rates))
    return point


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
