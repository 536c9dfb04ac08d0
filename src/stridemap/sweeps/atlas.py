"""Stability atlases: the stable pitch-rate intervals of symmetric families, their area, the onset speed.

A family of symmetric fixed points at (y, ẋ) (:func:`stridemap.solvers.continuation.symmetric_family`,
one ``family`` cell of a sweep) starts near the pronk (θ̇ → 0) and runs up in pitch rate. Its
*main branch* is the leading run of points along which θ̇ increases (up to the first fold of
the family in θ̇, Section 4.2). Along it the spectral radius ρ(θ̇) of the map on the energy level
(Eqs. 4.10-4.11) is known at every point, and the exact crossings of ρ through 1 are known from
:mod:`stridemap.solvers.boundaries` (to 1e-10 rad/s, classified fold / flip / Neimark–Sacker).

:func:`family_stability` turns one family into its stable set S(ẋ) = {θ̇ : ρ(θ̇) < 1} on the
main branch, as a union of intervals whose ends are the exact crossings (a verdict change between
two points without a located crossing there falls back to linear interpolation of log ρ and is
counted in ``unlocated``). Over a grid of speeds ẋ₁ < … < ẋₙ at one apex height,

* the **stable area** is A = ∫ |S(ẋ)| dẋ (trapezoidal rule over the grid speeds) in
  (m/s)·(rad/s), :func:`stable_area`;
* the **onset speed** of passive stability is the lowest ẋ at which S(ẋ) is not empty:
  the root of log ρ_min(ẋ) = 0, ρ_min(ẋ) = min over the main branch of ρ, interpolated linearly
  between the first grid speed with a stable interval and the grid speed before it,
  :func:`onset_speed`.

Example
-------
>>> import numpy as np
>>> th = np.radians([3, 60, 120, 180, 240, 300])
>>> rho = np.array([4.0, 2.0, 0.8, 0.6, 1.5, 2.5])
>>> fs = family_stability(th, rho, crossing_thetadot=np.radians([100.0, 200.0]),
...                       crossing_kind=["fold", "flip"])
>>> np.degrees(fs.intervals).round(6).tolist(), [b.kind for b in fs.boundaries], fs.unlocated
([[100.0, 200.0]], ['fold', 'flip'], 0)
>>> round(float(np.degrees(fs.stable_length)), 6), fs.rho_min
(100.0, 0.6)
>>> onset_speed([2.0, 3.0, 4.0], [1.5, 1.2, 0.8])   # log-linear root between 3 and 4 m/s
3.4496...
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Boundary", "FamilyStability", "main_branch", "family_stability", "stable_area", "onset_speed",
           "families_from_store"]


@dataclass(frozen=True)
class Boundary:
    """A stability boundary on a main branch: pitch rate [rad/s], kind (fold | flip |
    neimark_sacker, or ``interpolated`` when no exact crossing was located there), direction
    (+1: ρ rises through 1 with θ̇, the family becomes unstable; −1: it becomes stable)."""

    thetadot: float
    kind: str
    direction: int

    def __post_init__(self):
        if self.direction not in (1, -1):
            raise ValueError(f"direction must be +1 or -1, got {self.direction!r}")


@dataclass(frozen=True)
class FamilyStability:
    """The stability of one family's main branch.

    Attributes
    ----------
    n_main: points on the main branch (θ̇ increasing from the first point).
    thetadot_range: (first, last) pitch rate of the main branch [rad/s].
    intervals: (k, 2) array of the stable pitch-rate intervals [rad/s], ρ < 1 inside.
    boundaries: the :class:`Boundary` crossings on the main branch, in θ̇ order.
    rho_min, thetadot_rho_min: the smallest ρ on the main branch and its pitch rate [rad/s].
    rho_first: ρ at the first point (the pronk end of the family).
    unlocated: verdict changes between points without an exact crossing (interpolated).
    folded: True if the family turned back in θ̇ (points after the fold are not on the main branch).
    """

    n_main: int
    thetadot_range: tuple
    intervals: np.ndarray
    boundaries: tuple
    rho_min: float
    thetadot_rho_min: float
    rho_first: float
    unlocated: int
    folded: bool

    @property
    def stable_length(self) -> float:
        """|S(ẋ)|: total length of the stable intervals [rad/s]."""
        return float(np.sum(self.intervals[:, 1] - self.intervals[:, 0])) if len(self.intervals) else 0.0

    @property
    def stable(self) -> bool:
        return len(self.intervals) > 0


def main_branch(thetadot) -> int:
    """Number of leading points along which θ̇ strictly increases (NaN ends the family)."""
    th = np.asarray(thetadot, float)
    n = int(np.argmax(~np.isfinite(th))) if not np.isfinite(th).all() else th.size
    if n <= 1:
        return n
    d = np.diff(th[:n])
    bad = np.nonzero(d <= 0)[0]
    return int(bad[0] + 1) if bad.size else n


def _empty(n, folded):
    return FamilyStability(n, (math.nan, math.nan), np.zeros((0, 2)), (), math.nan, math.nan, math.nan, 0, folded)


def family_stability(thetadot, rho, crossing_thetadot=(), crossing_kind=()) -> FamilyStability:
    """Stable intervals of a family's main branch from its points and its exact crossings.

    Parameters
    ----------
    thetadot, rho: pitch rate [rad/s] and spectral radius (Eq. 4.11) of the family's points in
        continuation order (NaN-padded as in a sweep store).
    crossing_thetadot, crossing_kind: the located crossings of ρ through 1 (``boundaries``;
        NaN / '' padded). A crossing belongs to the main-branch gap whose θ̇ range contains it.
    """
    th = np.asarray(thetadot, float)
    r = np.asarray(rho, float)
    if th.shape != r.shape:
        raise ValueError(f"thetadot and rho must have the same shape, got {th.shape} and {r.shape}")
    n_all = int(np.isfinite(th).sum())
    n = main_branch(th)
    folded = n < n_all
    if n == 0:
        return _empty(0, folded)
    th, r = th[:n], r[:n]
    if not np.isfinite(r).all():
        raise ValueError("a family point without a spectral radius on the main branch")
    ct = np.asarray(crossing_thetadot, float).ravel()
    ck = np.asarray(crossing_kind, dtype=object).ravel()
    if ct.size != ck.size:
        raise ValueError("crossing_thetadot and crossing_kind must have the same length")
    ok = np.isfinite(ct) & np.array([bool(k) for k in ck], bool)
    ct, ck = ct[ok], ck[ok]
    stable = r < 1.0
    bounds, unlocated = [], 0
    for i in range(1, n):
        if stable[i] == stable[i - 1]:
            continue
        direction = 1 if stable[i - 1] else -1
        lo, hi = th[i - 1], th[i]
        slack = 1e-9 * max(1.0, abs(hi))
        inside = np.nonzero((ct >= lo - slack) & (ct <= hi + slack))[0]
        if inside.size == 1:
            bounds.append(Boundary(float(ct[inside[0]]), str(ck[inside[0]]), direction))
            continue
        # no (or an ambiguous) exact crossing: interpolate log rho linearly in theta-dot
        a, b = math.log(r[i - 1]), math.log(r[i])
        bounds.append(Boundary(float(lo + (hi - lo) * a / (a - b)), "interpolated", direction))
        unlocated += 1
    edges = [th[0]] + [b.thetadot for b in bounds] + [th[-1]]
    state = bool(stable[0])
    intervals = []
    for k in range(len(edges) - 1):
        if state:
            intervals.append((edges[k], edges[k + 1]))
        state = not state
    k = int(np.argmin(r))
    return FamilyStability(n, (float(th[0]), float(th[-1])),
                           np.array(intervals, float).reshape(-1, 2), tuple(bounds), float(r[k]), float(th[k]),
                           float(r[0]), unlocated, folded)


def stable_area(xdot, lengths) -> float:
    """A = ∫ |S(ẋ)| dẋ by the trapezoidal rule over the grid speeds [(m/s)·(rad/s)]."""
    x = np.asarray(xdot, float)
    s = np.asarray(lengths, float)
    if x.shape != s.shape or x.ndim != 1:
        raise ValueError(f"xdot and lengths must be 1-D of the same length, got {x.shape} and {s.shape}")
    if x.size < 2:
        return 0.0
    if np.any(np.diff(x) <= 0):
        raise ValueError("xdot must increase strictly")
    s = np.nan_to_num(s, nan=0.0)
    return float(np.sum(0.5 * (s[1:] + s[:-1]) * np.diff(x)))


def onset_speed(xdot, rho_min) -> float:
    """Lowest speed of passive stability: the first root of log ρ_min(ẋ) = 0 along the grid.

    Linear interpolation of log ρ_min between the first grid speed with ρ_min < 1 and the one
    before it; the lowest grid speed if that one is already stable (the onset lies at or below
    it); NaN if no grid speed is stable. NaN entries (no family) count as not stable.
    """
    x = np.asarray(xdot, float)
    r = np.asarray(rho_min, float)
    if x.shape != r.shape or x.ndim != 1:
        raise ValueError(f"xdot and rho_min must be 1-D of the same length, got {x.shape} and {r.shape}")
    st = np.nan_to_num(r, nan=np.inf) < 1.0
    if not st.any():
        return math.nan
    k = int(np.argmax(st))
    if k == 0:
        return float(x[0])
    if not np.isfinite(r[k - 1]):
        return float(x[k])
    a, b = math.log(r[k - 1]), math.log(r[k])
    return float(x[k - 1] + (x[k] - x[k - 1]) * a / (a - b))


def families_from_store(ds) -> np.ndarray:
    """:func:`family_stability` of every cell of a loaded ``family`` sweep store (an
    :class:`xarray.Dataset`), as an object array over the store's axes; a failed cell is None."""
    if "crossing_thetadot" not in ds:
        raise ValueError("not a family sweep store (no crossing_thetadot variable)")
    dims = [d for d in ds.error_code.dims]
    shape = tuple(ds.sizes[d] for d in dims)
    th = ds.apex.sel(state="thetadot").transpose(*dims, "point").values
    rho = ds.spectral_radius.transpose(*dims, "point").values
    ct = ds.crossing_thetadot.transpose(*dims, "crossing").values
    ck = ds.crossing_kind.transpose(*dims, "crossing").values
    code = ds.error_code.values
    out = np.empty(shape, object)
    for idx in np.ndindex(*shape):
        out[idx] = None if code[idx] != 0 else family_stability(th[idx], rho[idx], ct[idx], ck[idx])
    return out
