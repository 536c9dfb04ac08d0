"""Local stability of fixed points: eigenvalues of A = ∂P/∂x (Section 4.3).

A conservative map keeps the apex energy E = ½mẋ² + ½Iθ̇² + mgy (Eq. 4.9), so
one eigenvalue of A is 1 (Eq. 4.11). ``analyse`` identifies it (the eigenvalue
whose left eigenvector is closest to ∇E), reports the spectral radius of the
others, and also the eigenvalues of the map restricted to the energy level:
with y eliminated through Eq. (4.10), the reduced Jacobian is
Ā = T A T⁺ on the coordinates (θ, ẋ, θ̇) (Scout II, 3×3) or (ẋ,) (SLIP, 1×1),
where T drops y and ∂y/∂(rest) = −(∂E/∂rest)/(∂E/∂y).

The verdict is not decided by rounding: with ρ the spectral radius of the
eigenvalues other than the energy one and τ = :data:`MARGINAL_TOL` (1e-9),

* ``"stable"``   if ρ < 1 − τ (every such eigenvalue strictly inside the unit circle),
* ``"marginal"`` if |ρ − 1| ≤ τ (on the unit circle to within the accuracy of A),
* ``"unstable"`` if ρ > 1 + τ.

``stable`` is True only for the verdict ``"stable"``.

Example
-------
>>> import numpy as np
>>> from stridemap.solvers.stability import analyse
>>> A = np.array([[1.0, 0.0], [0.3, 0.5]])
>>> rep = analyse(A, grad_energy=np.array([1.0, 0.0]))
>>> round(rep.spectral_radius, 12), rep.verdict, rep.stable
(0.5, 'stable', True)
>>> analyse(np.diag([1.0 - 1e-12, 0.5]), conservative=False).verdict
'marginal'
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg.lapack import dgeev as _geev

__all__ = ["MARGINAL_TOL", "VERDICTS", "StabilityReport", "analyse", "energy_gradient", "verdict"]

#: Half-width of the band around ρ = 1 reported as ``"marginal"`` (dimensionless). The
#: Jacobians are exact to the integration tolerance (1e-12) times the condition of the
#: eigenvalue problem; 1e-9 keeps a radius that is 1 up to that error out of the
#: stable / unstable verdicts.
MARGINAL_TOL = 1e-9

#: The possible verdicts, from the most to the least stable.
VERDICTS = ("stable", "marginal", "unstable")


def verdict(spectral_radius: float, tol: float = MARGINAL_TOL) -> str:
    """``"stable"`` if ρ < 1 − tol, ``"unstable"`` if ρ > 1 + tol, else ``"marginal"``.

    >>> verdict(0.999), verdict(1 + 1e-12), verdict(1.001)
    ('stable', 'marginal', 'unstable')
    """
    rho = float(spectral_radius)
    if not (rho >= 0.0):   # NaN or negative
        raise ValueError(f"spectral_radius must be a non-negative number, got {spectral_radius!r}")
    if not (tol >= 0.0):
        raise ValueError(f"tol must be a non-negative number, got {tol!r}")
    if rho < 1.0 - tol:
        return "stable"
    if rho > 1.0 + tol:
        return "unstable"
    return "marginal"


@dataclass(frozen=True)
class StabilityReport:
    """Eigen-analysis of A at a fixed point.

    eigenvalues: all eigenvalues of A (complex); unit_index: the energy eigenvalue's index
    (None if the map is not conservative); unit_eigenvalue: its value;
    eigenvalues_energy_level: eigenvalues of the map restricted to the energy level;
    spectral_radius: largest modulus among the non-energy eigenvalues;
    verdict: ``"stable"`` | ``"marginal"`` | ``"unstable"`` (:func:`verdict` of the radius,
    band :data:`MARGINAL_TOL`), checked against the radius by the constructor;
    ``stable`` (property): ``verdict == "stable"``.
    """

    eigenvalues: np.ndarray
    unit_index: int | None
    unit_eigenvalue: complex | None
    eigenvalues_energy_level: np.ndarray
    spectral_radius: float
    verdict: str

    def __post_init__(self):
        expected = verdict(self.spectral_radius)
        if self.verdict != expected:
            raise ValueError(f"verdict {self.verdict!r} does not match spectral_radius "
                             f"{self.spectral_radius!r} (expected {expected!r}, band MARGINAL_TOL = {MARGINAL_TOL})")

    @property
    def stable(self) -> bool:
        """True only for the verdict ``"stable"`` (ρ < 1 − :data:`MARGINAL_TOL`)."""
        return self.verdict == "stable"


def energy_gradient(model, params, x) -> np.ndarray:
    """∇E at an apex state, E of Eq. (4.9) (e.g. SLIP: (m g, m ẋ); Scout II: (m g, 0, m ẋ, I θ̇)).

    ``model``: a :class:`~stridemap.core.model.Model` or a registered name. Exact, from the model's
    energy expression (:meth:`~stridemap.core.model.Model.apex_energy`).
    """
    from ..core.model import Model, get_model
    from ..util.validation import real_vector
    m = model if isinstance(model, Model) else get_model(model)
    names = m.state_names
    x = real_vector(f"{m.name} apex state x", x, len(names), labels=names)
    return m.apex_energy(x, np.asarray(m.param_vector(params), float))[1]


#: The range of max |M_ij| that dgeev does not scale (its smlnum = sqrt(safmin)/eps ≈ 6.7e-139,
#: bignum = 1/smlnum), with a margin; outside it ``_eig`` takes numpy's eig.
_GEEV_LO, _GEEV_HI = 1e-130, 1e130


def _eig(M, vectors: bool):
    """(eigenvalues, right eigenvectors or None) of the real square ``M``, as ``numpy.linalg.eig``
    and ``eigvals`` return them (real arrays when every eigenvalue is real; each vector of unit
    norm, its largest component real).

    The same LAPACK routine, ``dgeev``, through ``scipy.linalg.lapack``: for the 3×3 and 4×4
    Jacobians of a fixed-point solve, numpy's wrapper costs twice the decomposition. A failed
    decomposition falls back to numpy, which raises ``LinAlgError``; so does anything but a
    non-empty square matrix with max |M_ij| in [_GEEV_LO, _GEEV_HI] (numpy's checks and
    errors: ``LinAlgError`` for NaN, inf, a 0-, 1- or 3-dimensional or non-square array, where
    dgeev returns NaNs or raises ``flapack.error``; outside that range, scipy's dgeev (1.17,
    its OpenBLAS 0.3.31) returns the eigenvalues of the matrix it scaled into range, not
    unscaled: [[3e150]] has the eigenvalue 1.49e138 there).
    """
    def numpys():
        return np.linalg.eig(M) if vectors else (np.linalg.eigvals(M), None)

    if not (M.ndim == 2 and M.shape[0] == M.shape[1] and M.size
            and _GEEV_LO <= float(np.abs(M).max()) <= _GEEV_HI):   # (False for NaN)
        return numpys()
    wr, wi, _, vr, info = _geev(M, compute_vl=0, compute_vr=int(vectors))
    if info != 0:
        return numpys()
    if not wi.any():
        return wr, (vr if vectors else None)
    w = np.empty(wr.size, complex)   # (wr + 1j wi would turn a -0.0 real or imaginary part into +0.0)
    w.real, w.imag = wr, wi
    if not vectors:
        return w, None
    # a complex pair λ, λ̄ (wi > 0 first) is stored as the real and imaginary parts of its vector
    v = vr.astype(complex)
    im = v.imag
    for j in (wi > 0).nonzero()[0].tolist():
        v[:, j + 1] = vr[:, j]
        im[:, j] = vr[:, j + 1]
        im[:, j + 1] = -vr[:, j + 1]
    return w, v


@lru_cache(maxsize=64)
def _restriction(n: int, k: int):
    """(kept indices, T, Tp) of the restriction that drops coordinate k of n: T = I[keep]
    (read-only, shared), Tp = I[:, keep] (to be copied and its row k filled in)."""
    keep = [i for i in range(n) if i != k]
    T = np.eye(n)[keep]
    Tp = np.eye(n)[:, keep].copy()
    T.flags.writeable = Tp.flags.writeable = False
    return keep, T, Tp


def analyse(A, grad_energy=None, *, conservative: bool = True) -> StabilityReport:
    """Eigenvalues of A; with ``grad_energy`` the energy eigenvalue is identified and removed.

    The energy eigenvalue is the one within 1e-3 of 1 whose left eigenvector is best aligned
    with ∇E; if no eigenvalue is that close to 1 (not a converged fixed point), none is removed.
    """
    A = np.asarray(A, float)
    w, vl = _eig(A.T, vectors=True)  # left eigenvectors of A
    aw = np.abs(w)
    order = np.argsort(-aw)
    w, vl, aw = w[order], vl[:, order], aw[order].tolist()
    unit = None
    reduced = w
    if conservative and grad_energy is not None:
        g = np.asarray(grad_energy, float)
        g = g / math.sqrt(g.dot(g))   # (np.linalg.norm's arithmetic)
        near_one = np.flatnonzero(np.abs(w - 1) < 1e-3).tolist()
        if not near_one:
            # not a fixed point of a conservative map (or not converged): nothing to remove
            conservative = False
    if conservative and grad_energy is not None:
        # the alignment of each candidate's left eigenvector with grad E
        align = {i: abs(np.vdot(vl[:, i] / np.linalg.norm(vl[:, i]), g)) for i in near_one}
        unit = max(near_one, key=align.__getitem__)
        # restriction to the energy level: drop the coordinate with the largest gradient (y)
        k = int(np.argmax(np.abs(g)))
        keep, T, Tp = _restriction(A.shape[0], k)
        Tp = Tp.copy()
        Tp[k, :] = -g[keep] / g[k]
        reduced = _eig(T @ A @ Tp, vectors=False)[0] if keep else np.array([])
        reduced = reduced[np.argsort(-np.abs(reduced))]
    others = aw if unit is None else aw[:unit] + aw[unit + 1:]   # the moduli |λ|, largest first
    rho = (math.nan if any(m != m for m in others) else max(others)) if others else 0.0
    return StabilityReport(
        eigenvalues=w, unit_index=unit, unit_eigenvalue=None if unit is None else complex(w[unit]),
        eigenvalues_energy_level=np.asarray(reduced), spectral_radius=rho, verdict=verdict(rho))
