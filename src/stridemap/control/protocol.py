"""The stride-map protocol: what a map must offer to be controlled, and its input/state coercion.

A controller chooses the inputs u_n of stride n from the apex state x_n, u_n = κ(x_n), so the
closed loop is the map x_{n+1} = P(x_n, κ(x_n)). Every law of :mod:`stridemap.control` works on
any map ``P`` of this protocol (:class:`StrideMap`):

* ``P.model`` with ``state_names`` (and ``input_names``), ``P.params``, ``P.nx`` states, ``P.nu``;
* ``P.evaluate(x, u, jacobian=True)`` returning a stride (:class:`LinearisedStride`) with ``.next``
  = P(x, u) (the next apex), ``.A`` = ∂P/∂x (nx × nx) and ``.B`` = ∂P/∂u (nx × nu), the exact
  Jacobians of the linearisation Δx_{n+1} = A Δx_n + B Δu_n (Eq. 4.8);
* ``P(x, u)``: the next apex alone.

The number and names of the inputs are ``P.input_names`` when the map has them
(:class:`~stridemap.robot.controlled.ControlledMap`: touchdown angle, torque, sweep limit per
leg), else ``P.model.input_names`` with ``P.nu`` inputs (:class:`~stridemap.core.returnmap.ReturnMap`:
the touchdown angles, leg angles from the vertical in (−π/2, π/2)); see :func:`map_input_names`.

Example
-------
>>> from stridemap import ReturnMap
>>> P = ReturnMap("slip", compiled=False)
>>> isinstance(P, StrideMap), map_input_names(P)
(True, ('touchdown_angle',))
>>> as_state(P, [[1.0], [7.0]]).tolist()
[1.0, 7.0]
"""
from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from ..core.returnmap import ReturnMap

__all__ = ["StrideMap", "LinearisedStride", "HALF_PI", "touchdown_map", "map_input_names", "parameter_vector", "as_state",
           "as_touchdown", "as_map_input", "design_input_indices"]

#: π/2 [rad]: touchdown angles (leg angles from the vertical) lie strictly inside (−π/2, π/2).
HALF_PI = math.pi / 2


class LinearisedStride(Protocol):
    """What ``evaluate(x, u, jacobian=True)`` returns: the next apex and the exact Jacobians."""

    #: P(x, u), the next apex state (nx values).
    next: np.ndarray
    #: ∂P/∂x (nx × nx).
    A: np.ndarray
    #: ∂P/∂u (nx × nu).
    B: np.ndarray


@runtime_checkable
class StrideMap(Protocol):
    """A stride-to-stride map x_{n+1} = P(x_n, u_n) with exact Jacobians (module docstring).

    A map may also have ``input_names`` (its inputs are then not the model's touchdown angles),
    ``passive`` (True for a conservative map: the linear designs then work on the energy level)
    and ``template_map`` (the :class:`~stridemap.core.returnmap.ReturnMap` of its geometry, for
    the toe clearance and the energy level).
    """

    @property
    def model(self):
        """The model: ``state_names``, ``input_names``, ``param_vector``, ``apex_energy``, …"""

    @property
    def nx(self) -> int:
        """Number of apex states."""

    @property
    def nu(self) -> int:
        """Number of touchdown inputs (legs, or one shared angle)."""

    def evaluate(self, x, u, *, jacobian: bool = True) -> LinearisedStride:
        """The stride from apex x with inputs u (and its Jacobians)."""

    def __call__(self, x, u) -> np.ndarray:
        """The next apex P(x, u)."""


def touchdown_map(P) -> bool:
    """Whether ``P`` is a :class:`~stridemap.core.returnmap.ReturnMap` whose inputs are the touchdown
    angles alone (not actuated: ``P.actuation`` is None).

    >>> from stridemap import ReturnMap
    >>> touchdown_map(ReturnMap("slip", compiled=False)), touchdown_map(object())
    (True, False)
    """
    return isinstance(P, ReturnMap) and P.actuation is None


def map_input_names(P) -> tuple:
    """Names of the map's inputs (the stride-map protocol): ``P.input_names`` if the map has them,
    else the model's touchdown inputs (``P.model.input_names``, ``P.nu`` of them).

    Example
    -------
    >>> from stridemap import ReturnMap
    >>> map_input_names(ReturnMap("scout2", compiled=False))
    ('back_touchdown_angle', 'front_touchdown_angle')
    """
    names = getattr(P, "input_names", None)
    if names is not None:
        return tuple(names)
    return tuple(P.model.input_names)[:P.nu]


def parameter_vector(P) -> np.ndarray:
    """The model's numeric parameter vector p of the map's parameters (``model.param_vector(P.params)``),
    the last argument of the model's CasADi functions (energy, touchdown indicators)."""
    return np.asarray(P.model.param_vector(P.params), float)


def as_state(P, x, what="state") -> np.ndarray:
    """x as an apex state of the map: ``P.nx`` finite values (a flat or column vector), flattened.

    Raises ValueError naming ``what`` and the state names otherwise."""
    x = np.asarray(x, dtype=float)
    if x.shape not in ((P.nx,), (P.nx, 1)):
        raise ValueError(f"{what} must have {P.nx} values ({', '.join(P.model.state_names)}), got shape {x.shape}")
    x = x.reshape(-1)
    if not np.isfinite(x).all():
        raise ValueError(f"{what} must be finite, got {x}")
    return x


def as_touchdown(P, u, what="input") -> np.ndarray:
    """u as the touchdown angles of a return map: ``P.nu`` finite angles in (−π/2, π/2) [rad], flattened.

    Raises ValueError naming ``what`` and the input names otherwise.

    Example
    -------
    >>> from stridemap import ReturnMap
    >>> as_touchdown(ReturnMap("slip", compiled=False), [2.0])
    Traceback (most recent call last):
    ...
    ValueError: input must be finite angles in (-90°, 90°) [rad], got [2.]
    """
    u = np.asarray(u, dtype=float)
    if u.shape not in ((P.nu,), (P.nu, 1)):
        raise ValueError(f"{what} must have {P.nu} values ({', '.join(P.model.input_names)}), got shape {u.shape}")
    u = u.reshape(-1)
    if not (np.isfinite(u).all() and (np.abs(u) < HALF_PI).all()):
        raise ValueError(f"{what} must be finite angles in (-90°, 90°) [rad], got {u}")
    return u


def as_map_input(P, u, what="input") -> np.ndarray:
    """u as the map's input vector: a :class:`~stridemap.core.returnmap.ReturnMap`'s touchdown
    angles (:func:`as_touchdown`), else finite values, one per input of :func:`map_input_names`."""
    if touchdown_map(P):
        return as_touchdown(P, u, what)
    names = map_input_names(P)
    u = np.asarray(u, dtype=float)
    if u.shape not in ((len(names),), (len(names), 1)):
        raise ValueError(f"{what} must have {len(names)} values ({', '.join(names)}), got shape {u.shape}")
    u = u.reshape(-1)
    if not np.isfinite(u).all():
        raise ValueError(f"{what} must be finite, got {u}")
    return u


def design_input_indices(P, inputs) -> list[int]:
    """Sorted indices of the inputs a design uses: ``inputs`` names of :func:`map_input_names` or
    indices (one or a sequence; None: all). Raises ValueError for unknown, repeated or no inputs.

    Example
    -------
    >>> from stridemap import ReturnMap
    >>> design_input_indices(ReturnMap("scout2", compiled=False), ["front_touchdown_angle", 0])
    [0, 1]
    """
    names = map_input_names(P)
    if inputs is None:
        return list(range(len(names)))
    if isinstance(inputs, (str, int)):
        inputs = (inputs,)
    idx = []
    for v in inputs:
        if isinstance(v, str):
            if v not in names:
                raise ValueError(f"design input {v!r} is not an input of the map ({', '.join(names)})")
            idx.append(names.index(v))
        elif isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 0 <= v < len(names):
            idx.append(int(v))
        else:
            raise ValueError(f"design inputs must be input names ({', '.join(names)}) or indices "
                             f"0..{len(names) - 1}, got {v!r}")
    if not idx or len(set(idx)) != len(idx):
        raise ValueError(f"design inputs must be distinct and not empty, got {inputs!r}")
    return sorted(idx)
