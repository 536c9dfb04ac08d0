"""The closed loop: iterate x_{n+1} = P(x_n, κ(x_n)) from an apex, on flat or rough ground.

A controller κ (any object with ``input(P, x) -> u``, one value per map input) closes the loop
around the exact return map; :func:`simulate` runs it stride by stride from x_0 and records a
:class:`ClosedLoopRun`: the states and inputs, where and why a stride failed (a failure ends the
run and is recorded, not raised), and the first stride from which the state stays within a
relative tolerance of the target, ‖(x_n − x*)/s‖∞ ≤ tol.

Rough ground: stride n is x_{n+1} = P(x_n, u_n; h_n) with h_n the ground height under each leg's
touchdown (:meth:`~stridemap.core.returnmap.ReturnMap.evaluate` with ``ground=h_n``, heights
validated by :meth:`~stridemap.core.returnmap.ReturnMap.ground_heights`); heights are absolute,
like the apex height y. A controller with ``input_on_ground(P, x, h)`` is told h_n (a terrain
preview); any other is blind to it.

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> from stridemap.control.linear import PassiveController
>>> P = ReturnMap("slip", compiled=False)
>>> simulate(P, PassiveController(np.deg2rad([28.0])), [1.0, 7.0], 2).strides
2
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.returnmap import ReturnMap
from ..errors import NoConvergenceError, StrideError
from .protocol import StrideMap, as_state, map_input_names, touchdown_map

__all__ = ["ClosedLoopRun", "simulate"]


@dataclass(frozen=True)
class ClosedLoopRun:
    """x_{n+1} = P(x_n, κ(x_n)) from x_0: states (k+1 × nx), inputs (k × nu); ``failure`` the
    error class name of the stride that failed (None if all ran) at stride ``failure_stride``
    with ``message``; ``converged_at``: first n with ‖(x_n − x*)/s‖∞ ≤ tol (None if never);
    ``ground``: the ground heights of every stride that ran (k × nu, [m]; None on flat ground)."""

    states: np.ndarray
    inputs: np.ndarray
    failure: str | None
    failure_stride: int | None
    message: str
    converged_at: int | None
    ground: np.ndarray | None = None

    @property
    def strides(self) -> int:
        """Strides completed."""
        return len(self.inputs)


def _ground_source(P: ReturnMap, ground, strides: int):
    """A function n, x ↦ the validated ground heights of stride n (nu values), or None (flat)."""
    if ground is None:
        return None
    if callable(ground):
        def at(n, x):
            return _as_heights(P, ground(n, x), f"ground({n}, x)")
        return at
    g = np.asarray(ground, dtype=float) if not isinstance(ground, (str, bytes)) else None
    if g is None or g.ndim not in (1, 2) or g.shape[0] < strides or (g.ndim == 2 and g.shape[1] not in (1, P.nu)):
        raise ValueError(f"ground must be None (flat), a callable ground(n, x) -> heights, or an array of "
                         f"at least strides = {strides} rows of 1 or {P.nu} heights [m] (one row per stride), "
                         f"got {getattr(g, 'shape', type(ground).__name__)}")
    rows = [_as_heights(P, g[n], f"ground[{n}]") for n in range(strides)]
    return lambda n, x: rows[n]


def _as_heights(P: ReturnMap, h, what) -> np.ndarray:
    """Ground heights of one stride: a number (all legs) or one per leg; finite, |h| < l0."""
    if isinstance(h, (bool, np.bool_)):
        raise ValueError(f"{what} must be ground heights [m], got {h!r}")
    try:
        a = np.asarray(h, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be ground heights [m] (a number or one per leg), got {h!r}") from None
    if a.size == 1:
        a = np.full(P.nu, a[0])
    if a.size != P.nu:
        raise ValueError(f"{what} must be one height or {P.nu} (one per leg) [m], got {a.size}")
    return P.ground_heights(a)


def simulate(P: StrideMap, controller, x0, strides: int, *, target=None, tol: float = 1e-6,
             scale=None, stop_when_converged: bool = False, ground=None) -> ClosedLoopRun:
    """Iterate the closed-loop map ``strides`` times from ``x0``.

    ``P``: any stride map (:class:`~stridemap.control.protocol.StrideMap`; the controlled robot's
    ``ControlledMap`` included).
    ``controller``: any object with ``input(P, x) -> u`` (one value per map input;
    :class:`~stridemap.control.linear.LinearController`, :class:`~stridemap.control.deadbeat.DeadbeatController`,
    :class:`~stridemap.control.linear.PassiveController`). Convergence: ‖(x_n − target)/scale‖∞ ≤ ``tol``
    with ``target`` = the controller's ``state_ref`` by default and ``scale`` = max(|target|, 0.1)
    per state. A failing stride (StrideError, or an input/state leaving the
    admissible region: ValueError) ends the run and is recorded, not raised.

    ``ground`` (rough terrain): None — flat ground, exactly the map without the ground input;
    an array with one row per stride (at least ``strides`` rows) of one height (all legs) or one
    height per leg [m]; or a callable ``ground(n, x_n)`` returning them for stride n from apex
    x_n. Stride n is x_{n+1} = P(x_n, u_n; h_n) with h_n the ground height under each leg's
    touchdown (``ReturnMap.evaluate(..., ground=h_n)``); heights are absolute, like y, so a step
    of Δ from stride 0 on is ``ground=np.full(strides, Δ)``. A controller with a method
    ``input_on_ground(P, x, h)`` (:class:`~stridemap.control.deadbeat.TerrainDeadbeatController`) is given
    h_n (a terrain preview); any other controller is blind to it (``input(P, x)``). Bad heights raise ValueError.

    Example
    -------
    >>> import numpy as np
    >>> from stridemap import ReturnMap
    >>> from stridemap.control.linear import PassiveController
    >>> P = ReturnMap("slip", compiled=False)
    >>> run = simulate(P, PassiveController(np.deg2rad([28.0])), [1.0, 7.0], 3, target=[1.0, 7.0])
    >>> run.states.shape, run.failure
    ((4, 2), None)
    >>> step = simulate(P, PassiveController(np.deg2rad([28.0])), [1.0, 7.0], 3, ground=[-0.05] * 3)
    >>> step.ground[:, 0].tolist(), step.failure
    ([-0.05, -0.05, -0.05], None)
    """
    x = as_state(P, x0, "x0")
    if not (isinstance(strides, (int, np.integer)) and strides >= 0):
        raise ValueError(f"strides must be a non-negative integer, got {strides!r}")
    if ground is not None and not touchdown_map(P):
        raise ValueError(f"ground: {type(P).__name__} has no terrain input; rough ground needs a ReturnMap")
    terrain = _ground_source(P, ground, int(strides))
    aware = terrain is not None and callable(getattr(controller, "input_on_ground", None))
    if target is None:
        target = getattr(controller, "state_ref", None)
    tgt = None if target is None else as_state(P, target, "target")
    sc = None
    if tgt is not None:
        sc = np.maximum(np.abs(tgt), 0.1) if scale is None else np.asarray(scale, float)
    states, inputs, heights = [x], [], []
    failure, where, msg, conv = None, None, "", None

    def close(z):
        return tgt is not None and float(np.max(np.abs((z - tgt) / sc))) <= tol

    if close(x):
        conv = 0
    for n in range(int(strides)):
        if conv is not None and stop_when_converged:
            break
        h = None if terrain is None else terrain(n, states[-1])
        try:
            if h is None:
                u = controller.input(P, states[-1])
                xn = P(states[-1], u)
            else:
                u = controller.input_on_ground(P, states[-1], h) if aware else controller.input(P, states[-1])
                xn = P.evaluate(states[-1], u, jacobian=False, ground=h).next
        except (StrideError, ValueError, NoConvergenceError) as exc:
            failure, where, msg = type(exc).__name__, n, str(exc)
            break
        inputs.append(u)
        states.append(xn)
        if h is not None:
            heights.append(h)
        if conv is None and close(xn):
            conv = n + 1
        elif conv is not None and not close(xn):
            conv = None
    return ClosedLoopRun(states=np.array(states), inputs=np.array(inputs).reshape(-1, len(map_input_names(P))),
                         failure=failure, failure_stride=where, message=msg, converged_at=conv,
                         ground=None if terrain is None else np.array(heights).reshape(-1, P.nu))

