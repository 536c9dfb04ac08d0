"""Constrained rigid-body dynamics of a template with massive legs, derived in sympy.

For a :class:`~stridemap.derive.massiveleg.MassiveTemplate` with generalized coordinates q
(x, y of the body first) this derives

* the kinetic energy T(q, q̇) = ½ q̇ᵀ M(q) q̇ of the bodies and the legs' parts (upper part
  P_u = H + r_u e, lower part P_f = H + (l − c_f) e, both turning with γ̇) and the mass matrix
  M(q) = ∂²T/∂q̇²;
* the potential V(q) = g Σ m_i y_i + Σ ½ k (l0 − l)² and the total energy E = T + V;
* the bias h(q, q̇) of the equations of motion M(q) q̈ + h(q, q̇) = Σ τ_j e_{φ_j} + J_cᵀ λ:
  h_i = Σ_jk (∂M_ij/∂q_k − ½ ∂M_jk/∂q_i) q̇_j q̇_k + ∂V/∂q_i + b l̇ δ_{i,l} (Lagrange's
  equations with the damper's Rayleigh term ½ b l̇²);
* per leg the toe T(q) = H + l e, its Jacobian J_T = ∂T/∂q (the stance constraint's, 2 × n)
  and J̇_T q̇ = ∂(J_T q̇)/∂q · q̇ (the constraint's acceleration bias, J_T q̈ + J̇_T q̇ = 0);
  the stop's constraint row s_l = e_l (l̇ = 0 in locked flight), whose bias is 0;
* per leg the torque laws in flight and stance and γ, γ̇.

The constraint sets of the modes are rows of these: locked flight (the stop rows s_l of the
legs at their stop), stance (J_T of the legs on the ground), free flight (none). The KKT
systems of the modes and of the plastic impacts,

    [M  −Jᵀ] [q̈ ]   [Σ τ e_φ − h]          [M  −Jᵀ] [q̇⁺]   [M q̇⁻]
    [J   0 ] [λ ] = [ −J̇ q̇     ],          [J   0 ] [Λ ] = [  0  ],

are solved numerically in CasADi (``casadi.solve`` on the emitted symbolic M and J: exact and
differentiable), not in closed form: the closed-form inverse of the 5 × 5 mass matrix of the
hopper is hundreds of times larger than M. A double touchdown is one impact with the rows of
both toes stacked in J (:mod:`stridemap.core.impacts`).

Example
-------
>>> from stridemap.derive.loading import load_template
>>> from stridemap.derive.models import TEMPLATE_DIR
>>> path = TEMPLATE_DIR.parents[1] / "examples" / "templates" / "massive_hopper.py"
>>> eq = derive_constrained(load_template(path))
>>> eq.M.shape, eq.toe_jacobian[0].shape
((5, 5), (2, 5))
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.physics.mechanics import dynamicsymbols

from .massiveleg import MassiveTemplate

__all__ = ["ConstrainedEquations", "derive_constrained", "flat_symbols"]

t = dynamicsymbols._t


@dataclass(frozen=True)
class ConstrainedEquations:
    """The derived equations of a massive-leg template, in flat Symbols (q: coordinate names,
    q̇: ``<name>dot``).

    q, qd: the coordinate and rate Symbols; M: mass matrix; h: bias (M q̈ + h = E τ + J_cᵀ λ);
    kinetic, potential, energy: T, V, E; per leg (tuples in leg order): angle_index,
    length_index (indices in q), toe (2-vector), toe_jacobian (2 × n), toe_bias (J̇ q̇), gamma,
    gamma_dot, flight_torque, stance_torque.
    """

    q: tuple
    qd: tuple
    M: sp.Matrix
    h: sp.Matrix
    kinetic: sp.Expr
    potential: sp.Expr
    energy: sp.Expr
    angle_index: tuple
    length_index: tuple
    toe: tuple
    toe_jacobian: tuple
    toe_bias: tuple
    gamma: tuple
    gamma_dot: tuple
    flight_torque: tuple
    stance_torque: tuple


def flat_symbols(template: MassiveTemplate):
    """(q Symbols, q̇ Symbols, substitution dynamicsymbols → Symbols, rates first)."""
    names = template.coordinate_names()
    q = tuple(sp.Symbol(n) for n in names)
    qd = tuple(sp.Symbol(f"{n}dot") for n in names)
    subs = {c.diff(t): s for c, s in zip(template.coordinates, qd)}
    subs.update({c: s for c, s in zip(template.coordinates, q)})
    return q, qd, subs


def _planar(vec, N):
    """(x, y) components of a sympy.physics.vector Vector in the frame N."""
    return sp.Matrix([vec.dot(N.x), vec.dot(N.y)])


def derive_constrained(template: MassiveTemplate) -> ConstrainedEquations:
    """Derive M, h, T, V, E and the legs' toes, contact Jacobians and torque laws (module docstring)."""
    N, O, g = template.inertial, template.origin, template.gravity
    q, qd, subs = flat_symbols(template)
    n = len(q)

    def flat(e):
        return sp.sympify(e).subs(subs)

    T = sp.S.Zero
    V = sp.S.Zero
    for body in template.bodies:
        T += body.kinetic_energy(N)
        V += body.mass * g * body.masscenter.pos_from(O).dot(N.y)
    legs = template.legs
    toes, gam = [], []
    for leg in legs:
        H = _planar(leg.hip.pos_from(O), N)
        e = sp.Matrix([sp.sin(leg.gamma), -sp.cos(leg.gamma)])
        Pu = H + leg.upper_com * e
        Pf = H + (leg.length - leg.lower_com) * e
        Pu_d, Pf_d = Pu.diff(t), Pf.diff(t)
        gdot = leg.gamma.diff(t)
        T += (sp.Rational(1, 2) * leg.upper_mass * (Pu_d.T * Pu_d)[0]
              + sp.Rational(1, 2) * leg.lower_mass * (Pf_d.T * Pf_d)[0]
              + sp.Rational(1, 2) * (leg.upper_inertia + leg.lower_inertia) * gdot ** 2)
        V += g * (leg.upper_mass * Pu[1] + leg.lower_mass * Pf[1])
        V += sp.Rational(1, 2) * leg.stiffness * (leg.rest_length - leg.length) ** 2
        toes.append(H + leg.length * e)
        gam.append(leg.gamma)
    T = sp.expand(flat(T))
    V = sp.expand(flat(V))
    M = sp.Matrix(n, n, lambda i, j: sp.simplify(sp.diff(T, qd[i], qd[j])))
    h = []
    for i in range(n):
        c = sp.S.Zero
        for j in range(n):
            for k in range(n):
                coef = sp.diff(M[i, j], q[k]) - sp.Rational(1, 2) * sp.diff(M[j, k], q[i])
                if coef != 0:
                    c += coef * qd[j] * qd[k]
        h.append(sp.simplify(c) + sp.diff(V, q[i]))
    angle_index, length_index = [], []
    for leg in legs:
        ai = list(template.coordinates).index(leg.angle)
        li = list(template.coordinates).index(leg.length)
        angle_index.append(ai)
        length_index.append(li)
        h[li] += leg.damping * qd[li]
    h = sp.Matrix(h)
    qv, qdv = sp.Matrix(q), sp.Matrix(qd)
    toe, jac, bias, gamma, gamma_dot, tf, ts = [], [], [], [], [], [], []
    for leg, T_leg, g_leg in zip(legs, toes, gam):
        Tq = sp.simplify(flat(T_leg))
        J = Tq.jacobian(qv)
        b = sp.simplify((J * qdv).jacobian(qv) * qdv)
        toe.append(Tq)
        jac.append(J)
        bias.append(b)
        gamma.append(flat(g_leg))
        gamma_dot.append(flat(g_leg.diff(t)))
        tf.append(flat(leg.flight_torque))
        ts.append(flat(leg.stance_torque))
    return ConstrainedEquations(
        q=q, qd=qd, M=M, h=h, kinetic=T, potential=V, energy=T + V,
        angle_index=tuple(angle_index), length_index=tuple(length_index), toe=tuple(toe),
        toe_jacobian=tuple(jac), toe_bias=tuple(bias), gamma=tuple(gamma), gamma_dot=tuple(gamma_dot),
        flight_torque=tuple(tf), stance_torque=tuple(ts))
