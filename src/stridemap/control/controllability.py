"""Controllability of the linearised stride map: the Kalman rank and the PBH margins of each mode.

At a fixed point (x*, u*) the stride map is, to first order, Δx_{n+1} = A Δx_n + B Δu_n
(Eq. 4.8) with the exact A = ∂P/∂x, B = ∂P/∂u. In scaled units (states divided by s_x, inputs
by s_u: A_s = S_x⁻¹ A S_x, B_s = S_x⁻¹ B S_u):

* the rank of the controllability matrix C = [B_s, A_s B_s, …, A_s^{n−1} B_s] (singular values
  above ``rtol`` times the largest): n for a controllable pair;
* the Popov–Belevitch–Hautus margin of each eigenvalue λ of A: σ_min([A_s − λI, B_s]), zero
  for a mode no input moves.

For a conservative (passive) map the touchdown angles cannot change the energy (Eq. 4.11: the
first row of B in energy coordinates is zero), so the energy eigenvalue 1 has PBH margin 0 and
the rank is n − 1; the controlled robot's hip torques change the energy (rank n).

Example
-------
>>> import numpy as np
>>> c = controllability(np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[0.0], [1.0]]))
>>> c.rank, c.controllable
(2, True)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Controllability", "controllability", "sorted_by_modulus"]


@dataclass(frozen=True)
class Controllability:
    """Controllability of a linear stride map Δx_{n+1} = A Δx_n + B Δu_n.

    ``rank``: numerical rank of the scaled controllability matrix C = [B, AB, …, A^{n−1}B]
    (singular values above ``rtol`` times the largest); ``singular_values``: those of C, relative
    to the largest; ``eigenvalues``: of A; ``pbh``: for each eigenvalue λ, the smallest singular
    value of [A − λI, B] in the scaled units (Popov–Belevitch–Hautus: 0 for a mode no input moves).
    Scaled units: states divided by ``state_scale``, inputs by ``input_scale``.
    """

    rank: int
    n: int
    singular_values: np.ndarray
    eigenvalues: np.ndarray
    pbh: np.ndarray

    @property
    def controllable(self) -> bool:
        return self.rank == self.n


def controllability(A, B, *, state_scale=None, input_scale=None, rtol: float = 1e-8) -> Controllability:
    """Rank and PBH margins of (A, B) in scaled units (see :class:`Controllability`).

    Example
    -------
    >>> import numpy as np
    >>> c = controllability(np.diag([2.0, 0.5]), np.array([[1.0], [0.0]]))
    >>> c.rank, c.controllable, np.round(c.pbh, 6).tolist()
    (1, False, [1.0, 0.0])
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    n = A.shape[0]
    if A.shape != (n, n) or B.ndim != 2 or B.shape[0] != n or not (np.isfinite(A).all() and np.isfinite(B).all()):
        raise ValueError(f"A must be a finite n x n and B a finite n x m matrix, got {A.shape}, {B.shape}")
    Sx = np.ones(n) if state_scale is None else np.asarray(state_scale, float).reshape(-1)
    Su = np.ones(B.shape[1]) if input_scale is None else np.asarray(input_scale, float).reshape(-1)
    if Sx.shape != (n,) or Su.shape != (B.shape[1],) or (Sx <= 0).any() or (Su <= 0).any():
        raise ValueError("state_scale and input_scale must be positive, one value per state / input")
    As, Bs = A * (1 / Sx)[:, None] * Sx[None, :], B * (1 / Sx)[:, None] * Su[None, :]
    C = np.hstack([np.linalg.matrix_power(As, k) @ Bs for k in range(n)])
    sv = np.linalg.svd(C, compute_uv=False)
    rel = sv / sv[0] if sv[0] > 0 else sv
    rank = int(np.sum(rel > rtol)) if sv[0] > 0 else 0
    lam = sorted_by_modulus(np.linalg.eigvals(A))
    pbh = np.array([np.linalg.svd(np.hstack([As - z * np.eye(n), Bs]), compute_uv=False)[-1] for z in lam])
    return Controllability(rank=rank, n=n, singular_values=rel, eigenvalues=lam, pbh=pbh)


def sorted_by_modulus(w) -> np.ndarray:
    """Eigenvalues w as complex numbers, ordered by decreasing |w| (ties in their given order).

    Example
    -------
    >>> sorted_by_modulus([0.5, -2.0, 1j]).tolist()
    [(-2+0j), 1j, (0.5+0j)]
    """
    w = np.asarray(w, complex)
    return w[np.argsort(-np.abs(w), kind="stable")]

