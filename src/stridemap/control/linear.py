"""Linear stride-to-stride laws at a fixed point: LQR, pole placement, the open loop.

A controller chooses the inputs u_n of stride n from the apex state x_n, u_n = κ(x_n), so the
closed loop is x_{n+1} = P(x_n, κ(x_n)); every law returns one value per input of the map
(:func:`~stridemap.control.protocol.map_input_names`), whatever those inputs are.

Linear designs (Eq. 4.8)
    Δx_{n+1} = A Δx_n + B Δu_n at a fixed point (x*, u*), with the exact A, B of
    :meth:`~stridemap.core.returnmap.ReturnMap.evaluate`. The law is u = u* − K (x − x*)
    (:class:`LinearController`), then the input limits (:mod:`~stridemap.control.limits`).
    For a conservative (passive) map the touchdown angles cannot change the energy
    (Eq. 4.11: the first row of B in energy coordinates is zero), so the energy eigenvalue 1
    is uncontrollable and a Riccati equation on the full (A, B) has no stabilising solution.
    The design is therefore made on the map restricted to the energy level
    (:mod:`~stridemap.control.energy`): with the state whose energy gradient is largest (y)
    eliminated, z = T Δx are the other states and Ā = T A V, B̄ = T B with the tangent basis V
    (T V = I, ∇Eᵀ V = 0). K = K̄ T in full coordinates (a zero column for the eliminated
    state); the closed-loop eigenvalues are 1 (energy) and eig(Ā − B̄ K̄).

    * :func:`lqr`: K̄ = (R + B̄ᵀ S B̄)⁻¹ B̄ᵀ S Ā with S the stabilising solution of the discrete
      algebraic Riccati equation S = Āᵀ S Ā − Āᵀ S B̄ (R + B̄ᵀ S B̄)⁻¹ B̄ᵀ S Ā + Q
      (``scipy.linalg.solve_discrete_are``); it minimises Σ zᵀ Q z + Δuᵀ R Δu of the linear map.
    * :func:`place`: K̄ with eig(Ā − B̄ K̄) = the requested poles (``scipy.signal.place_poles``).

    A design is accepted only when its closed-loop spectral radius is below
    1 − :data:`STABILITY_MARGIN`.

The open loop (:class:`PassiveController`)
    u_n = u* for every stride: the thesis's passive gait.

Energy control with the hip torques
    On the controlled robot (damped legs, sweep torques through the drive) the energy is not
    conserved and ∇Eᵀ B ≠ 0, so the design is on the full (A, B) (``energy_level_design`` False,
    the default for a map that is not ``passive``) and all nx closed-loop eigenvalues count
    (:func:`~stridemap.control.controllability.controllability` reports the rank and the PBH
    margins). ``inputs=`` of :func:`lqr`/:func:`place` names the inputs the design uses; the
    others stay at u* (zero rows of K).

Only the massless-leg template is modelled: the leg is placed instantly at its touchdown angle
during flight; actuator dynamics, leg mass and swing time are not. See ``docs/control.md``.

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> from stridemap.solvers.fixedpoint import fixed_touchdown
>>> from stridemap.control.linear import lqr
>>> P = ReturnMap("scout2", compiled=False)
>>> fp = fixed_touchdown(P, np.deg2rad([16, 12]), [0.38, 0, 1.4, 2.0944])
>>> round(fp.stability.spectral_radius, 2)
1.57
>>> c = lqr(P, fp.state, fp.touchdown, Q=np.eye(3), R=np.eye(2))
>>> c.coordinates, c.energy_level
(('theta', 'xdot', 'thetadot'), True)
>>> bool(np.abs(c.closed_loop_eigenvalues).max() < 1)
True
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.signal as ssig

from ..core.returnmap import ReturnMap
from .controllability import sorted_by_modulus
from .energy import energy_level
from .limits import InputLimits, check_limits, default_limits
from .protocol import StrideMap, as_map_input, as_state, design_input_indices, map_input_names, touchdown_map

__all__ = ["LinearController", "lqr", "place", "PassiveController", "STABILITY_MARGIN", "check_weight_matrix"]


#: A closed loop with an eigenvalue this close to the unit circle is not stabilised (the energy
#: eigenvalue of a conservative map is 1 only to ~1e-11, so a plain "< 1" test would accept it).
STABILITY_MARGIN = 1e-6


def check_weight_matrix(name, M, n, *, psd=False, pd=False) -> np.ndarray:
    """M as a weight matrix: finite, n × n, symmetric, positive semidefinite (``psd``) or definite
    (``pd``) up to 1e-12 of its largest eigenvalue; returned symmetrised, ½(M + Mᵀ).

    Raises ValueError naming ``name`` otherwise.

    Example
    -------
    >>> check_weight_matrix("R", [[2.0, 0.0], [0.0, 0.0]], 2, pd=True)
    Traceback (most recent call last):
    ...
    ValueError: R must be positive definite (smallest eigenvalue 0); weight every input, e.g. R = np.eye(2)
    """
    M = np.asarray(M, dtype=float)
    if M.shape != (n, n):
        raise ValueError(f"{name} must be a {n}x{n} matrix, got shape {M.shape}")
    if not np.isfinite(M).all():
        raise ValueError(f"{name} must be finite")
    if not np.allclose(M, M.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(M).max())):
        raise ValueError(f"{name} must be symmetric")
    w = np.linalg.eigvalsh(0.5 * (M + M.T))
    floor = 1e-12 * max(1.0, np.abs(w).max())
    if pd and w.min() <= floor:
        raise ValueError(f"{name} must be positive definite (smallest eigenvalue {w.min():.3g}); "
                         f"weight every input, e.g. R = np.eye({n})")
    if psd and w.min() < -floor:
        raise ValueError(f"{name} must be positive semidefinite (smallest eigenvalue {w.min():.3g})")
    return 0.5 * (M + M.T)


@dataclass(frozen=True)
class LinearController:
    """u = u* − K (x − x*), then the input limits (Eq. 4.8 linearisation at (x*, u*)).

    Attributes
    ----------
    model: model name; state_ref x*, input_ref u* (SI, rad); gain K (nu × nx, full coordinates,
    [rad per state unit]); design: ``"lqr"`` | ``"place"``; coordinates: the states the design
    used (the energy-level coordinates when ``energy_level``); gain_reduced K̄ (K = K̄ T);
    coordinate_map T, basis V; A_design, B_design (Ā, B̄); Q, R (LQR weights on z and Δu) or
    poles (requested); riccati: S (LQR); open_loop_eigenvalues eig(Ā);
    closed_loop_eigenvalues eig(Ā − B̄K̄) (without the energy eigenvalue 1 when ``energy_level``);
    limits; inputs: names of the inputs the design uses (None: all; the others stay at u*, zero
    rows of K, and B_design has only the designed columns).
    """

    model: str
    state_ref: np.ndarray
    input_ref: np.ndarray
    gain: np.ndarray
    design: str
    coordinates: tuple
    energy_level: bool
    gain_reduced: np.ndarray
    coordinate_map: np.ndarray
    basis: np.ndarray
    A_design: np.ndarray
    B_design: np.ndarray
    open_loop_eigenvalues: np.ndarray
    closed_loop_eigenvalues: np.ndarray
    Q: np.ndarray | None = None
    R: np.ndarray | None = None
    poles: np.ndarray | None = None
    riccati: np.ndarray | None = field(default=None, repr=False)
    limits: InputLimits = field(default_factory=InputLimits)
    inputs: tuple | None = None

    def __post_init__(self):
        n, nu = self.state_ref.size, self.input_ref.size
        if self.gain.shape != (nu, n):
            raise ValueError(f"gain must be {nu}x{n} (inputs x states), got {self.gain.shape}")
        if not np.isfinite(self.gain).all():
            raise ValueError("gain must be finite")
        if self.design not in ("lqr", "place"):
            raise ValueError(f"design must be 'lqr' or 'place', got {self.design!r}")
        check_limits(self.limits)

    @property
    def spectral_radius(self) -> float:
        """Largest |eigenvalue| of the closed loop (energy eigenvalue excluded)."""
        return float(np.max(np.abs(self.closed_loop_eigenvalues))) if self.closed_loop_eigenvalues.size else 0.0

    def linear_input(self, x) -> np.ndarray:
        """The unconstrained law u* − K (x − x*)."""
        return self.input_ref - self.gain @ (np.asarray(x, float).reshape(-1) - self.state_ref)

    def input(self, P: StrideMap, x) -> np.ndarray:
        """u_n = limits(u* − K (x_n − x*)) for apex state x_n."""
        x = as_state(P, x, "apex state")
        return self.limits.admissible(P, x, self.linear_input(x))

    def closed_loop_matrix(self, A, B) -> np.ndarray:
        """A − B K (full coordinates; its eigenvalues are 1 and eig(Ā − B̄K̄) on the energy level)."""
        return np.asarray(A, float) - np.asarray(B, float) @ self.gain


def _design_system(P: StrideMap, state, touchdown, energy_level_design, idx=None):
    x = as_state(P, state, "fixed-point state")
    u = as_map_input(P, touchdown, "fixed-point input")
    s = P.evaluate(x, u, jacobian=True)
    B = s.B if idx is None else s.B[:, idx]
    gap = np.max(np.abs(s.next - x)) / max(1.0, np.abs(x).max())
    if gap > 1e-6:
        raise ValueError(f"(state, touchdown) is not a fixed point: max|P(x,u) - x| = {gap:.3g}; "
                         f"solve it first (stridemap.solvers.fixedpoint)")
    use_level = getattr(P, "passive", False) if energy_level_design is None else bool(energy_level_design)
    n = x.size
    if use_level:
        lev = energy_level(getattr(P, "template_map", P), x)
        Ab, Bb = lev.reduce(s.A, B)
        return x, u, s, Ab, Bb, lev.coordinates, lev.coordinate_map, lev.basis, True
    return x, u, s, s.A, B, tuple(P.model.state_names), np.eye(n), np.eye(n), False


def _full_gain(P, Kb, T, idx):
    """K in full coordinates: K̄ T in the designed rows, zero rows for the inputs held at u*."""
    if idx is None:
        return Kb @ T
    K = np.zeros((len(map_input_names(P)), T.shape[1]))
    K[idx] = Kb @ T
    return K


def _names(P, idx):
    return None if idx is None else tuple(map_input_names(P)[i] for i in idx)


def lqr(P: StrideMap, state, touchdown, Q=None, R=None, *, limits: InputLimits | None = None,
        energy_level_design: bool | None = None, inputs=None) -> LinearController:
    """Discrete LQR at the fixed point (state, touchdown), on the energy level for a passive map.

    ``Q`` (m × m, symmetric PSD) weights the design coordinates z (``coordinates`` of the result:
    for Scout II θ, ẋ, θ̇), ``R`` (nu × nu, symmetric PD) the input deviations [rad⁻²].
    Defaults (Bryson's rule): Q = diag(1/s²) with s = 5 % of max(|z*_i|, 0.5) on each coordinate,
    R = diag(1/(5°)²).
    ``energy_level_design``: default True for a passive (conservative) map, False otherwise.
    ``P`` is any stride map (:class:`~stridemap.control.protocol.StrideMap`), ``touchdown`` its input
    vector at the fixed point (for :class:`~stridemap.robot.controlled.ControlledMap` the controller vector of a limit cycle);
    ``inputs``: the names (or indices) of the inputs the design uses, the others held at u*
    (default: all); R is then nd × nd for the nd designed inputs, and must be given when the
    inputs are not all angles (the default R is for touchdown angles of a ReturnMap).
    Raises ValueError for a non-stabilisable pair (no stabilising Riccati solution).
    """
    idx = None if inputs is None else design_input_indices(P, inputs)
    x, u, s, Ab, Bb, names, T, V, lev = _design_system(P, state, touchdown, energy_level_design, idx)
    m, nu = Ab.shape[0], Bb.shape[1]
    if Q is None:
        zs = T @ x
        Q = np.diag(1.0 / (0.05 * np.maximum(np.abs(zs), 0.5)) ** 2)
    if R is None:
        if not touchdown_map(P):
            raise ValueError(f"give R ({nu} x {nu}) for the inputs {', '.join(_names(P, idx) or map_input_names(P))}: "
                             f"the default R = I/(5 deg)^2 is for touchdown angles only")
        R = np.eye(nu) / math.radians(5.0) ** 2
    Q = check_weight_matrix("Q", Q, m, psd=True)
    R = check_weight_matrix("R", R, nu, pd=True)
    try:
        S = sla.solve_discrete_are(Ab, Bb, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f"no stabilising LQR solution on {names}: (A, B) not stabilisable or Q too "
                         f"degenerate ({exc}); weight more states in Q") from None
    Kb = np.linalg.solve(R + Bb.T @ S @ Bb, Bb.T @ S @ Ab)
    cl = np.linalg.eigvals(Ab - Bb @ Kb)
    if not np.isfinite(S).all() or np.abs(cl).max() >= 1.0 - STABILITY_MARGIN:
        raise ValueError(f"the LQR design does not stabilise the map on {names} "
                         f"(closed-loop radius {np.abs(cl).max():.10g}): the pair is not stabilisable"
                         + ("; the energy of a conservative map is uncontrollable by the touchdown "
                            "angles: use the energy-level design" if getattr(P, "passive", False) and not lev else ""))
    return LinearController(
        model=P.model.name, state_ref=x, input_ref=u, gain=_full_gain(P, Kb, T, idx), design="lqr",
        coordinates=names, energy_level=lev, gain_reduced=Kb, coordinate_map=T, basis=V, A_design=Ab,
        B_design=Bb, open_loop_eigenvalues=sorted_by_modulus(np.linalg.eigvals(Ab)), closed_loop_eigenvalues=sorted_by_modulus(cl),
        Q=Q, R=R, riccati=S, limits=limits or default_limits(P), inputs=_names(P, idx))


def place(P: StrideMap, state, touchdown, poles, *, limits: InputLimits | None = None,
          energy_level_design: bool | None = None, inputs=None) -> LinearController:
    """Pole placement at the fixed point: eig(Ā − B̄K̄) = ``poles`` (m values, |p| < 1, complex
    ones in conjugate pairs, no pole repeated more than nu times). ``P``, ``inputs``: as for :func:`lqr`.

    Example
    -------
    >>> import numpy as np
    >>> from stridemap import ReturnMap
    >>> from stridemap.solvers.fixedpoint import fixed_touchdown
    >>> P = ReturnMap("scout2", compiled=False)
    >>> fp = fixed_touchdown(P, np.deg2rad([16, 12]), [0.38, 0, 1.4, 2.0944])
    >>> c = place(P, fp.state, fp.touchdown, [0.3, 0.2, 0.1])
    >>> np.round(np.sort(c.closed_loop_eigenvalues.real), 6).tolist()
    [0.1, 0.2, 0.3]
    """
    idx = None if inputs is None else design_input_indices(P, inputs)
    x, u, s, Ab, Bb, names, T, V, lev = _design_system(P, state, touchdown, energy_level_design, idx)
    m = Ab.shape[0]
    p = np.asarray(poles, dtype=complex).reshape(-1)
    if p.size != m:
        raise ValueError(f"poles must have {m} values (one per design coordinate {names}), got {p.size}")
    if not np.isfinite(p).all() or (np.abs(p) >= 1).any():
        raise ValueError(f"poles must lie strictly inside the unit circle (a stable stride-to-stride map), got {p}")
    if not np.allclose(np.sort_complex(p), np.sort_complex(p.conj())):
        raise ValueError("complex poles must come in conjugate pairs")
    pp = p.real if np.allclose(p.imag, 0) else p
    try:
        res = ssig.place_poles(Ab, Bb, pp)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ValueError(f"pole placement failed on {names}: {exc}") from None
    Kb = np.real_if_close(res.gain_matrix)
    cl = np.linalg.eigvals(Ab - Bb @ Kb)
    if np.max(np.abs(np.sort_complex(cl) - np.sort_complex(p))) > 1e-6:
        raise ValueError(f"pole placement could not reach the poles {p} (got {cl}): uncontrollable coordinates")
    return LinearController(
        model=P.model.name, state_ref=x, input_ref=u, gain=_full_gain(P, Kb, T, idx), design="place",
        coordinates=names, energy_level=lev, gain_reduced=Kb, coordinate_map=T, basis=V, A_design=Ab,
        B_design=Bb, open_loop_eigenvalues=sorted_by_modulus(np.linalg.eigvals(Ab)), closed_loop_eigenvalues=sorted_by_modulus(cl),
        poles=p, limits=limits or default_limits(P), inputs=_names(P, idx))


@dataclass(frozen=True)
class PassiveController:
    """The open loop: constant inputs u* (the thesis's passive gait; on the controlled robot the
    fixed controller of the limit cycle).

    Example
    -------
    >>> PassiveController([0.28, 0.21]).input_ref.tolist()
    [0.28, 0.21]
    """

    input_ref: np.ndarray

    def __post_init__(self):
        u = np.asarray(self.input_ref, float).reshape(-1)
        if not np.isfinite(u).all():
            raise ValueError(f"input_ref must be finite (touchdown angles [rad], or a controller vector), "
                             f"got {self.input_ref}")
        object.__setattr__(self, "input_ref", u)

    def input(self, P: StrideMap, x) -> np.ndarray:
        """u* (checked as the map's input: angles in (−90°, 90°) for a ReturnMap)."""
        return as_map_input(P, self.input_ref, "input_ref")

