"""Derivation objects: a mechanical model, its stance legs and its phases.

The style follows ``sympy.physics.mechanics``: a :class:`Model` owns the
inertial frame, the bodies (``Particle`` / ``RigidBody``), the gravity field
and the massless spring legs (:class:`Leg`).  A :class:`Phase` picks the legs
that are on the ground and a set of independent coordinates; it then

1. builds the unconstrained Lagrangian L = T - V_gravity - V_springs, the
   Rayleigh dissipation function Delta and the supplied power Pi
   (Eqs. 2.1, 2.7, 2.17, 2.25, 2.35, 2.39 of the thesis),
2. parametrises the dependent coordinates by the independent ones and checks
   that the holonomic constraints h(q) = 0 (toe pinned at (x_toe, 0)) hold
   identically under that parametrisation,
3. forms the Euler-Lagrange equations with ``LagrangesMethod`` and adds the
   generalised forces Q = dPi/dqdot - dDelta/dqdot (Eq. 2.2),
4. splits the result into the matrices of Eq. (2.3),
   M qdd + V + F_u qd + F_el + G = E tau, by linearity in g (G), in the leg
   stiffnesses (F_el), in the damping b (F_u) and in the torques (E).

Everything symbolic lives here; the output is plain sympy expressions in the
"flat" symbols of :mod:`derive.symbols` (``x``, ``x_dot``, ...).

Example
-------
SLIP stance in the leg's joint coordinates (l, γ): the toe pins the mass at
x = x_toe − l sin γ, y = l cos γ (Eq. 2.5), and Eq. (2.3) has M = diag(m, m l²):

>>> from stridemap.derive.models import MODELS, phase
>>> ph = phase(MODELS["slip"](), "stance", "joint")      # a Phase of the SLIP Model
>>> ph.parametrisation
{x(t): x_toe - l(t)*sin(gamma(t)), y(t): l(t)*cos(gamma(t))}
>>> pe = ph.derive()
>>> pe.q, pe.M, pe.F_el.T, pe.G.T
((l, gamma), Matrix([
[m,      0],
[0, l**2*m]]), Matrix([[k*(l - l0), 0]]), Matrix([[g*m*cos(gamma), -g*l*m*sin(gamma)]]))
>>> pe.energy
g*l*m*cos(gamma) + k*(l - l0)**2/2 + m*(gamma_dot**2*l**2 + l_dot**2)/2
"""
from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp
from sympy.physics.mechanics import (
    LagrangesMethod,
    Point,
    ReferenceFrame,
    dynamicsymbols,
    msubs,
)

t = dynamicsymbols._t


class DerivationError(RuntimeError):
    """A derivation step failed one of its internal consistency checks."""


def dot_name(name: str) -> str:
    return f"{name}_dot"


@dataclass
class Leg:
    """A massless prismatic spring leg pinned at the hip.

    ``hip`` is a Point of the model; the leg frame is oriented by the absolute
    leg angle ``gamma`` (from the vertical, positive when the toe is ahead of
    the hip), so that the toe sits at hip + l (sin gamma, -cos gamma), i.e.
    x_hip = x_toe - l sin gamma and y_hip = l cos gamma when the toe is pinned
    at (x_toe, 0) (Eqs. 2.5, 2.22, 2.38).
    """

    name: str
    hip: Point
    length: sp.Expr  # dynamicsymbol of the leg length
    angle: sp.Expr  # dynamicsymbol actuated by the hip (phi relative to torso, or gamma)
    gamma: sp.Expr  # absolute leg angle as an expression of the coordinates
    stiffness: sp.Symbol
    toe_x: sp.Symbol
    torque: sp.Symbol | None = None
    rest_length: sp.Symbol | None = None  # None: the model's rest length
    damping: sp.Symbol | None = None  # None: the model's damping
    frame: ReferenceFrame = field(init=False)
    toe: Point = field(init=False)

    def attach(self, inertial: ReferenceFrame) -> None:
        self.frame = inertial.orientnew(f"leg_{self.name}", "Axis", [self.gamma, inertial.z])
        # -frame.y = (sin gamma, -cos gamma): the leg points from hip to toe.
        self.toe = self.hip.locatenew(f"toe_{self.name}", -self.length * self.frame.y)


@dataclass
class Model:
    """Bodies, gravity and legs of a planar legged template."""

    name: str
    inertial: ReferenceFrame
    origin: Point
    bodies: list
    coordinates: list  # every dynamicsymbol used by positions (full configuration)
    legs: dict  # name -> Leg
    params: tuple  # sympy Symbols, param-vector order
    toes: tuple  # sympy Symbols of toe positions
    inputs: tuple  # sympy Symbols of hip torques
    gravity: sp.Symbol
    damping: sp.Symbol
    rest_length: sp.Symbol
    cartesian: list  # torso (x, y[, theta]) dynamicsymbols
    phase_table: dict = field(default_factory=dict)  # (phase, coords) -> (stance legs, independent names)

    def __post_init__(self):
        for leg in self.legs.values():
            if leg.rest_length is None:
                leg.rest_length = self.rest_length
            if leg.damping is None:
                leg.damping = self.damping
            leg.attach(self.inertial)

    def dampings(self, legs) -> list:
        """The distinct damping symbols of the given legs, in leg order."""
        out = []
        for n in legs:
            if self.legs[n].damping not in out:
                out.append(self.legs[n].damping)
        return out

    # --- energies -------------------------------------------------------
    def kinetic_energy(self) -> sp.Expr:
        return sum(b.kinetic_energy(self.inertial) for b in self.bodies)

    def gravity_potential(self) -> sp.Expr:
        up = self.inertial.y
        return sum(
            b.mass * self.gravity * b.masscenter.pos_from(self.origin).dot(up) for b in self.bodies
        )

    def spring_potential(self, legs) -> sp.Expr:
        return sp.S.Zero + sum(
            sp.Rational(1, 2) * self.legs[n].stiffness * (self.legs[n].length - self.legs[n].rest_length) ** 2
            for n in legs
        )

    def dissipation(self, legs) -> sp.Expr:
        # Delta = 1/2 b ldot^2 per stance leg (Eqs. 2.25, 2.35, 2.39).
        return sp.S.Zero + sum(
            sp.Rational(1, 2) * self.legs[n].damping * self.legs[n].length.diff(t) ** 2 for n in legs
        )

    def power(self, legs) -> sp.Expr:
        # Pi = phidot tau per actuated stance leg (Eqs. 2.25, 2.35, 2.39).
        return sum(
            self.legs[n].angle.diff(t) * self.legs[n].torque
            for n in legs
            if self.legs[n].torque is not None
        ) + sp.S.Zero

    def constraints(self, legs) -> list:
        """Holonomic constraints h(q) = 0: each stance toe pinned at (x_toe, 0)."""
        h = []
        N, O = self.inertial, self.origin
        for n in legs:
            leg = self.legs[n]
            r = leg.toe.pos_from(O)
            h.append(r.dot(N.x) - leg.toe_x)
            h.append(r.dot(N.y))
        return h

    def leg_inverse_kinematics(self, name: str) -> dict:
        """Leg length and angle from the torso coordinates with the toe pinned.

        l = |hip - toe|, gamma = atan2(x_toe - x_hip, y_hip) (Eqs. 2.9, 2.31,
        2.36, 2.45); the actuated angle is solved from gamma.
        """
        leg = self.legs[name]
        N, O = self.inertial, self.origin
        hip = leg.hip.pos_from(O)
        dx = leg.toe_x - hip.dot(N.x)
        dy = hip.dot(N.y)
        sol = {leg.length: sp.sqrt(dx**2 + dy**2)}
        gam = sp.atan2(dx, dy)
        if leg.angle == leg.gamma:
            sol[leg.angle] = gam
        else:
            (a,) = sp.solve(sp.Eq(leg.gamma, gam), leg.angle)
            sol[leg.angle] = a
        return sol


@dataclass
class PhaseEquations:
    """Matrices of Eq. (2.3) for one phase in one coordinate set (flat symbols)."""

    model: str
    phase: str
    coords: str
    q: tuple  # flat Symbols
    qd: tuple
    M: sp.Matrix
    V: sp.Matrix
    F_u: sp.Matrix
    F_el: sp.Matrix
    G: sp.Matrix
    E: sp.Matrix
    energy: sp.Expr
    lagrangian: sp.Expr
    dissipation: sp.Expr
    power: sp.Expr
    parametrisation: dict  # flat dependent coordinate -> flat expression

    def residual(self, qdd) -> sp.Matrix:
        """M qdd + V + F_u qd + F_el + G - E tau (zero on solutions)."""
        tau = sp.Matrix(len(self._inputs), 1, list(self._inputs))
        return (
            self.M * sp.Matrix(qdd)
            + self.V
            + self.F_u * sp.Matrix(self.qd)
            + self.F_el
            + self.G
            - self.E * tau
        )

    _inputs: tuple = ()


class Phase:
    """One contact phase of a model expressed in one set of independent coordinates.

    ``stance`` names the legs on the ground; ``independent`` are the chosen
    generalised coordinates (dynamicsymbols).  The dependent coordinates are
    parametrised automatically: for joint coordinates the torso position is
    solved from the (linear in x, y) constraints; for Cartesian coordinates the
    legs' length and angle come from the leg inverse kinematics.  Either way the
    constraints must vanish identically under the parametrisation.
    """

    def __init__(self, model: Model, name: str, coords: str, stance, independent, simplify=True):
        self.model = model
        self.name = name
        self.coords = coords
        self.stance = tuple(stance)
        self.independent = list(independent)
        self.simplify = simplify
        self.parametrisation = self._parametrise()
        self._check_constraints()

    # --- holonomic constraints ------------------------------------------
    def _parametrise(self) -> dict:
        m = self.model
        sol = {}
        if self.coords == "cartesian":
            for n in self.stance:
                sol.update(m.leg_inverse_kinematics(n))
        else:
            h = m.constraints(self.stance)
            dependent = [c for c in m.cartesian if c not in self.independent]
            res = sp.solve(h, dependent, dict=True)
            if len(res) != 1:
                raise DerivationError(f"{m.name}/{self.name}: cannot solve constraints for {dependent}")
            sol = {k: sp.simplify(v) for k, v in res[0].items()}
        bad = [s for v in sol.values() for s in v.atoms(sp.Function) if s in sol]
        if bad:
            raise DerivationError(f"parametrisation is not explicit: {bad}")
        return sol

    def substitute(self, expr):
        """Replace dependent coordinates (and their rates) by the parametrisation."""
        d = {}
        for k, v in self.parametrisation.items():
            d[k.diff(t, 2)] = v.diff(t, 2)
            d[k.diff(t)] = v.diff(t)
            d[k] = v
        return msubs(sp.sympify(expr), d)

    def constraint_residuals(self, equations=None) -> list:
        """Constraint equations evaluated under the parametrisation (simplified)."""
        h = self.model.constraints(self.stance) if equations is None else equations
        return [sp.simplify(self.substitute(e)) for e in h]

    def _check_constraints(self) -> None:
        for i, r in enumerate(self.constraint_residuals()):
            if r != 0:
                raise DerivationError(
                    f"{self.model.name}/{self.name}/{self.coords}: constraint {i} is not satisfied "
                    f"identically by the parametrisation (residual {r})"
                )

    # --- Euler-Lagrange --------------------------------------------------
    def energies(self) -> dict:
        """T, V_gravity, V_springs, Delta and Pi in the independent coordinates.

        The unconstrained expressions (Eqs. 2.7, 2.17, 2.25, 2.35, 2.39) are
        built on the full configuration and restricted to the constraint
        surface by the parametrisation (dynamicsymbols of time)."""
        m = self.model
        return {
            "T": self.substitute(m.kinetic_energy()),
            "V_gravity": self.substitute(m.gravity_potential()),
            "V_springs": self.substitute(m.spring_potential(self.stance)),
            "Delta": self.substitute(m.dissipation(self.stance)),
            "Pi": self.substitute(m.power(self.stance)),
        }

    def derive(self) -> PhaseEquations:
        m = self.model
        q = self.independent
        qdot = [c.diff(t) for c in q]
        en = self.energies()
        T, Vg, Vs, Delta, Pi = (en[k] for k in ("T", "V_gravity", "V_springs", "Delta", "Pi"))
        Lag = T - Vg - Vs

        lm = LagrangesMethod(Lag, q)
        lm.form_lagranges_equations()
        Mq = lm.mass_matrix  # M qdd = forcing
        rest = -lm.forcing
        # Generalised forces of Eq. (2.2): Q = dPi/dqdot - dDelta/dqdot.
        Q = sp.Matrix([sp.diff(Pi, v) - sp.diff(Delta, v) for v in qdot])
        rest = rest - Q

        flat = flattener(m.coordinates)
        Mq = Mq.applyfunc(flat)
        rest = rest.applyfunc(flat)
        qs = tuple(flat(c) for c in q)
        qds = tuple(flat(c.diff(t)) for c in q)

        g = m.gravity
        ks = list(dict.fromkeys(m.legs[n].stiffness for n in self.stance))
        bs = m.dampings(self.stance) or [m.damping]
        taus = list(m.inputs)

        def linear_part(vec, sym):
            part = vec.applyfunc(lambda e: sym * sp.diff(e, sym))
            if any(sp.simplify(sp.diff(e, sym, 2)) != 0 for e in vec):
                raise DerivationError(f"{m.name}/{self.name}: equations not linear in {sym}")
            return part

        G = linear_part(rest, g)
        F_el = sp.zeros(len(q), 1)
        for k in ks:
            F_el += linear_part(rest, k)
        Fd = sp.zeros(len(q), 1)
        for b in bs:
            Fd += linear_part(rest, b)
        F_u = Fd.jacobian(qds)
        if any(sp.simplify(e) != 0 for e in (Fd - F_u * sp.Matrix(qds))):
            raise DerivationError(f"{m.name}/{self.name}: damping force not linear in qdot")
        E = sp.zeros(len(q), len(taus))
        for j, tau in enumerate(taus):
            E[:, j] = -rest.applyfunc(lambda e: sp.diff(e, tau))
        zero = {s: 0 for s in [g, *bs, *ks, *taus]}
        V = rest.applyfunc(lambda e: e.subs(zero))
        # Sanity: the split reproduces the residual exactly.
        recon = V + F_u * sp.Matrix(qds) + F_el + G - E * sp.Matrix(len(taus), 1, taus)
        if any(sp.expand(e) != 0 for e in (recon - rest)):
            raise DerivationError(f"{m.name}/{self.name}: split of Eq. (2.3) does not add up")

        simp = SIMPLIFIERS[self.coords] if self.simplify else sp.sympify
        M_s = Mq.applyfunc(simp)
        # T is a quadratic form in qdot whose Hessian is M, so the total energy
        # is 1/2 qd' M qd + V_gravity + V_springs (checked, not assumed).
        qdv = sp.Matrix(qds)
        T_flat = flat(T)
        if sp.expand(T_flat - (qdv.T * Mq * qdv)[0, 0] / 2) != 0:
            raise DerivationError(f"{m.name}/{self.name}: kinetic energy is not 1/2 qd' M qd")
        energy = sp.factor_terms(sp.expand((qdv.T * M_s * qdv)[0, 0] / 2)) + simp(flat(Vg)) + simp(flat(Vs))
        pe = PhaseEquations(
            model=m.name,
            phase=self.name,
            coords=self.coords,
            q=qs,
            qd=qds,
            M=M_s,
            V=V.applyfunc(simp),
            F_u=F_u.applyfunc(simp),
            F_el=F_el.applyfunc(simp),
            G=G.applyfunc(simp),
            E=E.applyfunc(simp),
            energy=energy,
            lagrangian=flat(Lag),
            dissipation=flat(Delta),
            power=flat(Pi),
            parametrisation={flat(k): flat(v) for k, v in self.parametrisation.items()},
        )
        pe._inputs = tuple(taus)
        return pe


def flattener(coordinates):
    """Map dynamicsymbols q(t), q'(t) to plain Symbols q, q_dot."""
    d1, d0 = {}, {}
    for c in coordinates:
        name = c.func.__name__
        d1[c.diff(t)] = sp.Symbol(dot_name(name))
        d0[c] = sp.Symbol(name)

    def flat(e):
        e = sp.sympify(e)
        return e.xreplace(d1).xreplace(d0)

    return flat


def _simplify_joint(e):
    """Joint coordinates: trigonometric simplification (cheap, polynomial in sin/cos)."""
    e = sp.sympify(e)
    if e.is_number:
        return e
    s = sp.factor_terms(sp.trigsimp(sp.expand(sp.expand_trig(e))))
    return s if sp.count_ops(s) <= sp.count_ops(e) else e


def _simplify_cartesian(e):
    """Cartesian coordinates: keep the leg-length structure, only pull common
    factors out of every sum (removes the 2/2 pairs left by differentiation)."""
    e = sp.sympify(e)
    if e.is_number:
        return e
    return sp.factor_terms(sp.bottom_up(e, lambda a: sp.factor_terms(a) if a.is_Add else a))


SIMPLIFIERS = {"joint": _simplify_joint, "cartesian": _simplify_cartesian}
