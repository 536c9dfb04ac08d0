"""Constrained accelerations, plastic impacts and the saltation matrix of an event with a jump.

For a mechanical system M(q) q̈ + h(q, q̇) = Q_τ + J(q)ᵀ λ whose constraints J(q) q̇ = 0 hold
(a toe pinned to the ground: J = ∂T/∂q; a leg at its stop: J = s_l = e_lᵀ), the
accelerations and constraint forces solve the KKT system

    [M  −Jᵀ] [q̈]   [Q_τ − h ]
    [J   0 ] [λ] = [ −J̇ q̇  ]                                   (:func:`constrained_accelerations`)

and a plastic impact that makes the constraints hold (the velocities of the constrained points
jump to zero, the other constraints released) solves

    [M  −Jᵀ] [q̇⁺]   [M q̇⁻]
    [J   0 ] [Λ ] = [  0  ],       ΔT = ½ q̇⁻ᵀ M q̇⁻ − ½ q̇⁺ᵀ M q̇⁺ ≥ 0   (:func:`plastic_impact`).

Both are solved with ``casadi.solve`` on the symbolic matrices: exact and differentiable, so the
jump map Δ and its Jacobian ∂Δ/∂z enter the sensitivities of a stride like any transition. A
double touchdown is one impact with the rows of both toes stacked in J.

The saltation matrix of an event at h(z) = 0 with the jump z⁺ = Δ(z⁻),

    Ξ = ∂Δ/∂z + (f⁺ − ∂Δ/∂z f⁻) ∇hᵀ / (∇h · f⁻)                     (:func:`saltation_matrix`),

maps a perturbation of the state just before the event (at a fixed time) to one just after it.
The stride integrators of stridemap (:mod:`stridemap.core.integrator`, CasADi's event
sensitivities) apply the same terms in another order: they carry the tangent to the event
instant (S⁻ = S + f⁻ dt*/dw, with dt*/dw = −∇h·S / ∇h·f⁻), jump it (S⁺ = ∂Δ/∂z S⁻) and integrate
on from the event, whose time is then a function of w; with an autonomous field, the later
states (and the apex that ends the stride) get the same derivatives as through Ξ.

Example
-------
>>> import casadi as ca, numpy as np
>>> M = ca.DM([[2.0, 0.0], [0.0, 1.0]])
>>> J = ca.DM([[1.0, 0.0]])                    # the first coordinate stops
>>> qd_plus, Lam = plastic_impact(M, J, ca.DM([3.0, 4.0]))
>>> np.asarray(qd_plus).ravel().tolist(), float(Lam), float(kinetic_loss(M, ca.DM([3.0, 4.0]), qd_plus))
([0.0, 4.0], -6.0, 9.0)
"""
from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["kkt_matrix", "constrained_accelerations", "plastic_impact", "kinetic_energy", "kinetic_loss",
           "saltation_matrix", "ldl_solve", "pinned_accelerations", "schur_accelerations", "schur_impact",
           "kkt_solve"]


def kkt_matrix(M, J):
    """[[M, −Jᵀ], [J, 0]] (n + m square) of the mass matrix M (n × n) and constraint rows J (m × n)."""
    m = J.shape[0]
    return ca.vertcat(ca.horzcat(M, -J.T), ca.horzcat(J, ca.DM.zeros(m, m) if isinstance(J, ca.DM) else
                                                       type(J).zeros(m, m)))


def constrained_accelerations(M, rhs, J=None, bias=None):
    """(q̈, λ) of M q̈ = rhs + Jᵀ λ with J q̈ + ``bias`` = 0 (``bias`` = J̇ q̇); J None: no constraint
    (λ empty)."""
    if J is None or J.shape[0] == 0:
        return ca.solve(M, rhs), type(M).zeros(0, 1)
    n, m = M.shape[0], J.shape[0]
    sol = ca.solve(kkt_matrix(M, J), ca.vertcat(rhs, -bias))
    return sol[:n], sol[n:n + m]


def ldl_solve(M, B):
    """M⁻¹ B for a symmetric positive definite M, by M = L D Lᵀ without pivoting (no square roots).

    The same solution as ``casadi.solve`` in exact arithmetic, a much shorter expression on
    symbolic M (structural zeros, e.g. the constant translational block of a mass matrix, are
    skipped); stable without pivoting for a positive definite M.

    >>> import casadi as ca
    >>> np.asarray(ldl_solve(ca.DM([[4.0, 2.0], [2.0, 3.0]]), ca.DM([2.0, 1.0]))).ravel().tolist()
    [0.5, 0.0]
    """
    n = M.shape[0]
    L = [[None] * n for _ in range(n)]
    D = [None] * n
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d = d - L[j][k] * L[j][k] * D[k]
        D[j] = d
        for i in range(j + 1, n):
            v = M[i, j]
            for k in range(j):
                v = v - L[i][k] * L[j][k] * D[k]
            L[i][j] = v / d
    cols = []
    for c in range(B.shape[1]):
        y = [None] * n
        for i in range(n):
            v = B[i, c]
            for k in range(i):
                v = v - L[i][k] * y[k]
            y[i] = v
        x = [None] * n
        for i in reversed(range(n)):
            v = y[i] / D[i]
            for k in range(i + 1, n):
                v = v - L[k][i] * x[k]
            x[i] = v
        cols.append(ca.vertcat(*x))
    return ca.horzcat(*cols)


def pinned_accelerations(M, rhs, J, bias):
    """(q̈, λ) of M q̈ = rhs + Jᵀ λ, J q̈ + bias = 0, for a point pinned whose Jacobian is
    J = [I | J_r] (the body's x, y first): in the coordinates q_r of the rest, q̇ = N q̇_r with
    N = [−J_r; I], so Nᵀ M N q̈_r = Nᵀ (rhs + M [bias; 0]) (the constraint force drops out,
    J N = 0), q̈ = N q̈_r − [bias; 0] and λ = (M q̈ − rhs)[0:2]. The same solution as the KKT
    system of :func:`constrained_accelerations`, with one small positive definite solve."""
    n, m = M.shape[0], J.shape[0]
    Jr = J[:, m:]
    N = ca.vertcat(-Jr, type(M).eye(n - m))
    shift = ca.vertcat(bias, type(M).zeros(n - m, 1))
    qdd_r = ldl_solve(ca.mtimes([N.T, M, N]), ca.mtimes(N.T, rhs + ca.mtimes(M, shift)))
    qdd = ca.mtimes(N, qdd_r) - shift
    lam = (ca.mtimes(M, qdd) - rhs)[:m]
    return qdd, lam


def schur_accelerations(M, rhs, J, bias):
    """(q̈, λ) of M q̈ = rhs + Jᵀ λ, J q̈ + bias = 0, by the Schur complement of M (positive
    definite; J of full row rank, any rows: several toes, a toe's vertical row alone):

        W = M⁻¹ [rhs | Jᵀ],   (J M⁻¹ Jᵀ) λ = −bias − J M⁻¹ rhs,   q̈ = M⁻¹ rhs + M⁻¹ Jᵀ λ,

    two small positive definite solves (:func:`ldl_solve`); the same solution as the KKT system
    of :func:`constrained_accelerations`. J with no rows: q̈ = M⁻¹ rhs, λ empty.

    >>> import casadi as ca
    >>> qdd, lam = schur_accelerations(ca.DM([[2.0, 0.0], [0.0, 1.0]]), ca.DM([2.0, -1.0]),
    ...                                ca.DM([[0.0, 1.0]]), ca.DM([0.0]))
    >>> np.asarray(qdd).ravel().tolist(), float(lam)
    ([1.0, 0.0], 1.0)
    """
    if J is None or J.shape[0] == 0:
        return ldl_solve(M, rhs), type(M).zeros(0, 1)
    m = J.shape[0]
    W = ldl_solve(M, ca.horzcat(rhs, J.T))
    a0, WJ = W[:, 0], W[:, 1:]
    lam = ldl_solve(ca.mtimes(J, WJ), -bias - ca.mtimes(J, a0))
    return a0 + ca.mtimes(WJ, lam), lam[:m]


def kkt_solve(M, J, A, B):
    """(X, Y) of M X = A + Jᵀ Y, J X = B for matrices A (n × k) and B (m × k), by the Schur
    complement of M (positive definite; J m × n of full row rank):

        X = M⁻¹ A + M⁻¹ Jᵀ Y,   (J M⁻¹ Jᵀ) Y = B − J M⁻¹ A,

    two small positive definite solves with k + m and k right-hand sides (:func:`ldl_solve`): the
    system of :func:`schur_accelerations` with several right-hand sides. Its use: the derivative
    of the constrained accelerations (M q̈ = rhs + Jᵀ λ, J q̈ + J̇ q̇ = 0) along w, by the implicit
    function theorem, is (∂q̈/∂w, ∂λ/∂w) = ``kkt_solve(M, J, −∂R₁/∂w, −∂R₂/∂w)`` with the
    residuals R₁ = M q̈ − rhs − Jᵀ λ and R₂ = J q̈ + J̇ q̇ differentiated at fixed (q̈, λ). J None
    or with no rows: X = M⁻¹ A, Y empty.

    >>> import casadi as ca
    >>> X, Y = kkt_solve(ca.DM([[2.0, 0.0], [0.0, 1.0]]), ca.DM([[0.0, 1.0]]),
    ...                  ca.DM([[2.0], [-1.0]]), ca.DM([[0.0]]))
    >>> np.asarray(X).ravel().tolist(), float(Y)
    ([1.0, 0.0], 1.0)
    """
    if J is None or J.shape[0] == 0:
        return ldl_solve(M, A), type(M).zeros(0, A.shape[1])
    k = A.shape[1]
    W = ldl_solve(M, ca.horzcat(A, J.T))
    WA, WJ = W[:, :k], W[:, k:]
    Y = ldl_solve(ca.mtimes(J, WJ), B - ca.mtimes(J, WA))
    return WA + ca.mtimes(WJ, Y), Y


def schur_impact(M, J, qd_minus):
    """(q̇⁺, Λ) of the plastic impact M (q̇⁺ − q̇⁻) = Jᵀ Λ, J q̇⁺ = 0 by the Schur complement:
    Λ = −(J M⁻¹ Jᵀ)⁻¹ J q̇⁻, q̇⁺ = q̇⁻ + M⁻¹ Jᵀ Λ (the solution of :func:`plastic_impact`, with
    two small positive definite solves instead of the KKT system's).

    >>> import casadi as ca
    >>> qd_plus, Lam = schur_impact(ca.DM([[2.0, 0.0], [0.0, 1.0]]), ca.DM([[1.0, 0.0]]), ca.DM([3.0, 4.0]))
    >>> np.asarray(qd_plus).ravel().tolist(), float(Lam)
    ([0.0, 4.0], -6.0)
    """
    WJ = ldl_solve(M, J.T)
    Lam = -ldl_solve(ca.mtimes(J, WJ), ca.mtimes(J, qd_minus))
    return qd_minus + ca.mtimes(WJ, Lam), Lam


def plastic_impact(M, J, qd_minus):
    """(q̇⁺, Λ): the velocities after the plastic impact that makes J q̇⁺ = 0, and its impulse."""
    n, m = M.shape[0], J.shape[0]
    zeros = ca.DM.zeros(m, 1) if isinstance(M, ca.DM) else type(M).zeros(m, 1)
    sol = ca.solve(kkt_matrix(M, J), ca.vertcat(ca.mtimes(M, qd_minus), zeros))
    return sol[:n], sol[n:n + m]


def kinetic_energy(M, qd):
    """½ q̇ᵀ M q̇."""
    return 0.5 * ca.dot(qd, ca.mtimes(M, qd))


def kinetic_loss(M, qd_minus, qd_plus):
    """The kinetic energy an impact dissipates, T(q̇⁻) − T(q̇⁺) (≥ 0 for a plastic impact)."""
    return kinetic_energy(M, qd_minus) - kinetic_energy(M, qd_plus)


def saltation_matrix(D_delta, f_minus, f_plus, grad_h) -> np.ndarray:
    """Ξ = ∂Δ/∂z + (f⁺ − ∂Δ/∂z f⁻) ∇hᵀ / (∇h · f⁻) (numeric arrays; module docstring).

    >>> saltation_matrix(np.eye(1), np.array([-1.0]), np.array([-1.0]), np.array([1.0]))
    array([[1.]])
    """
    D, fm, fp, g = (np.asarray(a, float) for a in (D_delta, f_minus, f_plus, grad_h))
    return D + np.outer(fp - D @ fm, g) / float(g @ fm)
