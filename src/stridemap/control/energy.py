"""The energy level of a conservative stride map: its coordinates and the projection onto it.

The massless-leg template conserves its energy E (Eq. 4.9), and no touchdown angle can change it
(Eq. 4.11: ∇Eᵀ B = 0, and ∇Eᵀ A = ∇Eᵀ at a fixed point), so the return map lives on the level
E(x) = E* through its start. Near x* the level has the coordinates of :class:`EnergyLevel`
(Eqs. 4.9–4.11): with y the state whose energy gradient is largest (``eliminated``),

* z = T Δx: the other states (T: the rows of the identity without y);
* Δx = V z on the level, with the tangent basis V (T V = I, ∇Eᵀ V = 0: row y of V is
  −∇E_z / ∂E/∂y);
* the linearised map on the level: Ā = T A V, B̄ = T B (:meth:`EnergyLevel.reduce`).

:func:`project_to_energy_level` moves one state of an apex (the forward speed by default) so
that E(x) equals a given energy, by Newton on the exact ∂E/∂x_i.

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> lev = energy_level(ReturnMap("scout2", compiled=False), [0.33, 0.0, 1.4, 2.5])
>>> lev.eliminated, bool(np.allclose(lev.gradient @ lev.basis, 0))
(0, True)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.returnmap import ReturnMap
from .protocol import as_state, parameter_vector

__all__ = ["EnergyLevel", "energy_level", "project_to_energy_level", "energy_and_gradient"]


def energy_and_gradient(P: ReturnMap, x):
    """(E(x), ∇E(x)): the model's energy at apex state x [J] and its exact gradient in the states
    (CasADi, :meth:`~stridemap.core.model.Model.apex_energy` at the map's parameters)."""
    return P.model.apex_energy(x, parameter_vector(P))


@dataclass(frozen=True)
class EnergyLevel:
    """Coordinates of the energy level E(x) = E* near x* (Eqs. 4.9-4.11).

    ``eliminated``: index of the state solved from the energy (largest |∂E/∂x_i|, y);
    ``coordinates``: names of the remaining states z = T Δx; ``coordinate_map`` T (m × n, rows
    of the identity); ``basis`` V (n × m) with T V = I and ∇Eᵀ V = 0, so Δx = V z on the level.
    """

    state: np.ndarray
    energy: float
    gradient: np.ndarray
    eliminated: int
    coordinates: tuple
    coordinate_map: np.ndarray
    basis: np.ndarray

    def reduce(self, A, B):
        """(Ā, B̄) = (T A V, T B): the linearised map on the level (valid when ∇Eᵀ A = ∇Eᵀ, ∇Eᵀ B = 0)."""
        return self.coordinate_map @ A @ self.basis, self.coordinate_map @ B


def energy_level(P: ReturnMap, x) -> EnergyLevel:
    """The :class:`EnergyLevel` through apex state ``x`` (exact ∇E from the model's energy).

    Example
    -------
    >>> from stridemap import ReturnMap
    >>> lev = energy_level(ReturnMap("scout2", compiled=False), [0.33, 0.0, 1.4, 2.5])
    >>> lev.coordinates
    ('theta', 'xdot', 'thetadot')
    """
    x = as_state(P, x)
    E, g = energy_and_gradient(P, x)
    if not np.any(g):
        raise ValueError("the energy gradient vanishes at this state: no energy level coordinates")
    k = int(np.argmax(np.abs(g)))
    keep = [i for i in range(x.size) if i != k]
    T = np.eye(x.size)[keep]
    V = np.eye(x.size)[:, keep].copy()
    V[k, :] = -g[keep] / g[k]
    names = tuple(P.model.state_names[i] for i in keep)
    return EnergyLevel(state=x, energy=E, gradient=g, eliminated=k, coordinates=names, coordinate_map=T, basis=V)


def project_to_energy_level(P: ReturnMap, x, energy: float, solve_for: str | None = None, *, tol=1e-13):
    """x with the state ``solve_for`` changed so that E(x) = ``energy`` (Newton, exact ∂E/∂x_i).

    Default ``solve_for``: the forward speed if the model has one, else the first state.
    The root nearest the given value is taken (for E = ½mẋ² + …, the same sign of ẋ).
    Raises ValueError if no such state exists (e.g. not enough energy for the other states).

    Example
    -------
    >>> from stridemap import ReturnMap
    >>> P = ReturnMap("scout2", compiled=False)
    >>> x = project_to_energy_level(P, [0.32, 0.0, 1.4, 2.5], 90.0)
    >>> round(P.energy(x), 9)
    90.0
    """
    x = as_state(P, x).copy()
    names = P.model.state_names
    if solve_for is None:
        solve_for = "xdot" if "xdot" in names else names[0]
    if solve_for not in names:
        raise ValueError(f"solve_for must be one of {', '.join(names)}, got {solve_for!r}")
    if not (isinstance(energy, (int, float)) and math.isfinite(energy)):
        raise ValueError(f"energy must be a finite number [J], got {energy!r}")
    i = names.index(solve_for)
    scale = max(1.0, abs(float(energy)))
    for _ in range(60):
        E, g = energy_and_gradient(P, x)
        r = E - energy
        if abs(r) <= tol * scale:
            return x
        if abs(g[i]) < 1e-12 * scale:
            break
        step = -r / g[i]
        # never cross the zero of the gradient (keeps ẋ on its side of 0)
        if g[i] != 0 and abs(step) > 0.5 * abs(x[i]) and x[i] != 0 and np.sign(x[i] + step) != np.sign(x[i]):
            step = -0.5 * x[i]
        x[i] += step
    raise ValueError(f"no apex state with energy {energy:.6g} J by changing {solve_for} "
                     f"(other states {dict(zip(names, np.round(x, 6)))}): the energy level does not reach it")

