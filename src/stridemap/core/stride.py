"""One evaluated stride as data: :class:`Stride`, :class:`Trajectory` and the layout of the outputs.

The stride Function of a :class:`~stridemap.core.returnmap.ReturnMap` returns two blocks, Y (the
continuous outputs: next apex, distance, times, lift-off angles, energies) and D (the discrete
ones: modes, done, fault code); :class:`OutputLayout` says where each quantity lives in Y and
:func:`stride_outputs` builds both from the final hybrid state. :func:`ordered_events` reads the
realised event order from Y, and :func:`diagnose` raises the specific
:class:`~stridemap.errors.StrideError` of a stride that did not reach its apex (from the fault
code and the modes in D).

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> s = ReturnMap("slip", compiled=False).evaluate([1.0, 7.0], [np.deg2rad(28.0)])
>>> type(s).__name__, s.sequence
('Stride', ('touchdown', 'liftoff', 'apex'))
"""
from __future__ import annotations

import operator
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import (ExtraTouchdownError, GroundContactError, IntegrationError, LegTensionError,
                      NoApexError, NoLiftoffError, NonFiniteStateError, NoTouchdownError, PitchOverError)
from .modes import FAULT_DESCENDING, FAULT_GRAZE, FAULT_GROUND, FAULT_PITCH, FAULT_RETOUCH, FAULT_TENSION
from .model import Model

__all__ = ["Stride", "Trajectory", "OutputLayout", "stride_outputs", "ordered_events", "diagnose", "COINCIDENT"]

#: Event times closer than this [s] (relative above 1 s) count as one instant when ordering events.
COINCIDENT = 1e-14
#: The time of an (event name, time) pair: the sort key of the event order.
_TIME = operator.itemgetter(1)


@dataclass(frozen=True)
class Stride:
    """One evaluated stride (apex n → apex n+1).

    Attributes
    ----------
    state, touchdown: the start apex x_n and the touchdown angles u_n [SI, rad].
    next: the next apex x_{n+1} = P(x_n, u_n), Eq. (3.19).
    liftoff: lift-off angle of each leg [rad] (Eq. 4.3).
    x_advance: forward distance travelled [m]; stride_time: time to the next apex [s].
    event_times: event name → time [s] after the start apex.
    sequence: the realised event order; label: its name in the gait table (or None).
    phases: the phases visited.
    energy_start, energy_end [J]; energy_drift: (E_end − E_start)/E_start.
    A, B: ∂P/∂x, ∂P/∂u (Eq. 4.8) when requested; dliftoff_dx, dliftoff_du likewise;
    dtimes_dx/du: Jacobians of [x_advance, stride_time] rows.
    ground: the ground height under each leg's touchdown [m] when given (None: flat, 0).
    B_ground: ∂P/∂h, the exact columns of the ground heights, when ``ground`` was given with
    ``jacobian=True``.
    event_counts: for a general stride (a section other than the apex, cycling legs), how often
    each touchdown and lift-off happened (event_times and sequence hold each one's last time;
    a lift-off angle is 0 for a leg that did not lift off).
    inputs: of an actuated map, its whole input vector u (``touchdown`` holds its touchdown angles;
        B = ∂P/∂u has a column per input).
    flows: of an actuated map, its integrated quantities over the stride, name → value (per leg: an
        array): ``hip_work`` W_hip = ∫ Σ τ_i φ̇_i dt and ``damper_loss`` W_damp = ∫ Σ b_i l̇_i² dt
        [J], with E_end − E_start = W_hip − W_damp, then the actuation's own
        (:attr:`~stridemap.core.actuation.Actuation.flows`, e.g. ``battery_energy``). Each is also
        an attribute: ``stride.hip_work``. Of a template with massive legs: ``hip_work``,
        ``damper_loss`` and the kinetic energy lost at each impact, ``impact_loss_touchdown`` and
        ``impact_loss_stop`` [J], with E_end − E_start = W_hip − W_damp − ΔE_td − ΔE_stop.
    outputs: of a template with massive legs, every continuous output of the stride by name
        (:data:`stridemap.core.massivemap.Y_NAMES`: the event times, the touchdown angle, the toe
        position, the flows, the energies), and J_outputs their Jacobian along (x, u) (rows in
        that order) when requested.

    With massive legs ``inputs`` are the flight servo's setpoints and ``touchdown`` the leg angle
    at touchdown, a result of the stride; the lift-off angle is not recorded (NaN).
    """

    model: str
    state: np.ndarray
    touchdown: np.ndarray
    next: np.ndarray
    liftoff: np.ndarray
    x_advance: float
    stride_time: float
    event_times: dict
    sequence: tuple
    label: str | None
    phases: tuple
    energy_start: float
    energy_end: float
    energy_drift: float
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    dliftoff_dx: np.ndarray | None = None
    dliftoff_du: np.ndarray | None = None
    dtimes_dx: np.ndarray | None = field(default=None, repr=False)
    dtimes_du: np.ndarray | None = field(default=None, repr=False)
    ground: np.ndarray | None = None
    B_ground: np.ndarray | None = None
    event_counts: dict | None = None
    inputs: np.ndarray | None = None
    flows: dict | None = None
    outputs: dict | None = field(default=None, repr=False)
    J_outputs: np.ndarray | None = field(default=None, repr=False)

    def __getattr__(self, name):
        flows = self.__dict__.get("flows")   # (only called for a name that is not a field)
        if flows is not None and name in flows:
            return flows[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}"
                             + ("" if flows is None else f" (its flows: {', '.join(flows)})"))

    @property
    def speed(self) -> float:
        """Average forward speed x_advance / stride_time [m/s]."""
        return self.x_advance / self.stride_time

    @property
    def impact_loss(self) -> float:
        """The kinetic energy lost at all impacts of the stride [J] (the flows ``impact_loss_*``;
        0 without impacts)."""
        return float(sum(v for k, v in (self.flows or {}).items() if k.startswith("impact_loss_")))

    @property
    def energy_residual(self) -> float | None:
        """(E_end − E_start) − (W_hip − W_damp − impact losses) [J] of a stride with flows: zero but
        for the integration error; None without flows (no balance recorded)."""
        f = self.flows
        if f is None or "hip_work" not in f:
            return None
        return (self.energy_end - self.energy_start) - (f["hip_work"] - f["damper_loss"] - self.impact_loss)


@dataclass(frozen=True)
class Trajectory:
    """Dense samples of one stride: time, (q, q̇) rows, per-leg length/angle/contact; of an
    actuated map also ``states``: each flag of the actuation (per leg, booleans, samples × legs)
    and each integrated quantity accumulated from the start (by its state name: ``W_hip``,
    ``W_damp`` and the actuation's), None otherwise."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    leg_length: np.ndarray
    leg_angle: np.ndarray
    contact: np.ndarray
    toe: np.ndarray
    stride: Stride
    states: dict | None = None


class OutputLayout:
    """Where the outputs of the stride Function live in its continuous block Y.

    Y holds, in this order, the next apex x_{n+1} (``next``, ``nx`` rows), the forward distance
    (``x_advance``) and the stride time (``stride_time``), the event times (``times``: touchdown
    and lift-off of each leg, then the apex; −1 for an event that did not happen), the lift-off
    angles (``liftoff``) and the energies at the start and end (``energy``): ``ny`` rows in all
    (:func:`stride_outputs` builds them). The discrete block D holds each leg's mode, then
    done, fault code and the clock (and, for a general stride, each leg's touchdown and lift-off
    counts). The integer attributes are row indices, the slices row ranges.

    >>> from stridemap import get_model
    >>> lay = OutputLayout(get_model("slip"))
    >>> lay.next, lay.stride_time, lay.times, lay.ny
    (slice(0, 2, None), 3, slice(4, 7, None), 10)
    """

    def __init__(self, model: Model):
        nx, nl = len(model.state_names), model.nlegs
        self.nx, self.nl = nx, nl
        k = 0
        self.next = slice(k, k + nx); k += nx
        self.x_advance = k; k += 1
        self.stride_time = k; k += 1
        self.times = slice(k, k + 2 * nl + 1); k += 2 * nl + 1
        self.liftoff = slice(k, k + nl); k += nl
        self.energy = slice(k, k + 2); k += 2
        self.ny = k


def stride_outputs(hs):
    """The stride outputs from the final hybrid state, in the :class:`OutputLayout`.

    Parameters
    ----------
    hs : HybridSystem
        The hybrid system of the stride.

    Returns
    -------
    outputs : casadi.Function
        ``(zf, z0, pv) -> (Y, D, ∂Y/∂zf, ∂Y/∂z0)`` of the final and initial hybrid states and the
        parameter vector. The energies are E = ½mẋ² + ½Iθ̇² + mgy at an apex (Eq. 4.9), with the
        stance springs of the contact states at a general section.
    energy : casadi.Function
        ``(q, qd, pv) -> E``, the flight energy.
    """
    model = hs.model
    nl, nz, nq = model.nlegs, hs.nz, model.nq
    I = hs.index
    # outputs as a function of the final and initial hybrid states
    zs, z0s, ps = ca.SX.sym("zf", nz), ca.SX.sym("z0", nz), ca.SX.sym("pv", model.n_param_vector)
    qs, qds = ca.SX.sym("q", nq), ca.SX.sym("qd", nq)
    efun_sx = ca.Function("energy", [qs, qds, ps],
                          [model.energy(qs, qds, ca.SX.zeros(nl), (0,) * nl, ps)])
    times = []
    for i in range(nl):
        times += [zs[I[f"t_td{i}"]], zs[I[f"t_lo{i}"]]]
    ended = zs[I["done"]] == 1
    times.append(ca.if_else(ca.logic_and(ended, zs[I["fault"]] == 0), zs[I["clock"]], -1))
    if hs.general:  # the energy in the contact states at the section (stance springs included)
        sec = model.gait.section

        def energy_at(z, pattern):
            toe = ca.vertcat(*[z[I[f"toe{i}"]] for i in range(nl)])
            return model.energy(z[0:nq], z[nq:2 * nq], toe, pattern, ps)
        energies = (energy_at(z0s, sec.start_pattern(nl)), energy_at(zs, sec.end_pattern(nl)))
    else:
        energies = (efun_sx(z0s[0:nq], z0s[nq:2 * nq], ps), efun_sx(zs[0:nq], zs[nq:2 * nq], ps))
    def state_out(j):   # a toe-offset state (slot >= 2 nq): the end leg's, which becomes the section leg's
        if j < 2 * nq:
            return zs[j]
        e = model.gait.section.end_leg
        return zs[I[f"toe{e}"]] - model.hip(e, zs[0:nq], ps)[0]
    Ys = ca.vertcat(*[state_out(j) for j in model.apex_index], zs[0], zs[I["clock"]], *times,
                    *[zs[I[f"gamma_lo{i}"]] for i in range(nl)], *energies)
    Ds = ca.vertcat(*[zs[I[f"mode{i}"]] for i in range(nl)], zs[I["done"]], zs[I["fault"]], zs[I["clock"]])
    if hs.general:  # how often each leg touched down and lifted off
        Ds = ca.vertcat(Ds, *[zs[I[f"n_{kind}{i}"]] for i in range(nl) for kind in ("td", "lo")])
    outputs = ca.Function("outputs", [zs, z0s, ps], [Ys, Ds, ca.jacobian(Ys, zs), ca.jacobian(Ys, z0s)])
    return outputs, efun_sx


def ordered_events(names, order, times, window=COINCIDENT):
    """(name, time) of the events that happened, in time order.

    Parameters
    ----------
    names : sequence of str
        The event names in the order of the event-time outputs (``Gait.event_names()``).
    order : dict
        Event name → its position in the gait table.
    times : numpy.ndarray or list
        The event-time outputs (``Y[layout.times]``); −1 for an event that did not happen.
    window : float
        Events closer than this [s] (relative above 1 s) count as one instant: coinciding events
        (applied in one transition, their times equal to rounding) keep the gait table's order,
        so that the sequence label does not depend on the last bit.

    >>> ordered_events(["td", "lo", "apex"], {"td": 0, "lo": 1, "apex": 2}, [0.1, 0.3, -1.0])
    [('td', 0.1), ('lo', 0.3)]
    """
    ev = sorted([e for e in zip(names, times if type(times) is list else times.tolist()) if e[1] >= 0],
                key=_TIME)
    for k in range(1, len(ev)):
        if ev[k][1] - ev[k - 1][1] > window * max(1.0, ev[k][1]):
            continue
        j = k
        while (j > 0 and ev[j][1] - ev[j - 1][1] <= window * max(1.0, ev[j][1])
               and order[ev[j][0]] < order[ev[j - 1][0]]):
            ev[j - 1], ev[j] = ev[j], ev[j - 1]
            j -= 1
    return ev


def _leg(model, i):
    name = model.gait.legs[i]
    return f"{name} " if name else ""


def diagnose(model: Model, t_max: float, Y, D, events) -> None:
    """Raise the specific :class:`~stridemap.errors.StrideError` of a stride that failed.

    Parameters
    ----------
    model : Model
        The stride's model (its legs name the error).
    t_max : float
        The integration horizon [s].
    Y, D : numpy.ndarray
        The continuous and discrete outputs (:class:`OutputLayout`).
    events : list
        (name, time) of the events that happened (:func:`ordered_events`), carried by the error.

    Returns None for a stride that ended at its apex (or section) without a fault: a non-finite
    output, a fault code (re-touch, ground contact, pitch-over, leg tension, grazing touchdown,
    descending lift-off) or a stride not done within ``t_max`` raises.
    """
    nl = model.nlegs
    modes, done, fault, t_fault = D[:nl], D[nl], D[nl + 1], D[nl + 2]
    if not (np.isfinite(Y).all() and np.isfinite(D).all()):
        raise NonFiniteStateError("the integration produced a non-finite state", events=events)
    if fault >= FAULT_RETOUCH:
        i = int(round(fault)) - FAULT_RETOUCH
        raise ExtraTouchdownError(f"the {_leg(model, i)}leg, held at its lift-off angle, would touch "
                                  f"the ground again before the apex", time=float(t_fault), events=events)
    if fault >= FAULT_GROUND:
        i = int(round(fault)) - FAULT_GROUND
        raise GroundContactError(f"the {_leg(model, i)}hip hit the ground", time=float(t_fault),
                                 events=events)
    if fault == FAULT_PITCH:
        raise PitchOverError("the torso pitched past the vertical (|theta| = 90 deg)",
                             time=float(t_fault), events=events)
    if fault == FAULT_TENSION:
        raise LegTensionError("at touchdown the hip moves away from the toe (leg would pull); "
                              "use a touchdown angle with the toe ahead of the hip",
                              time=float(t_fault), events=events)
    if fault == FAULT_GRAZE:
        raise IntegrationError(
            f"the interpreted (erk) integrator stepped over a grazing touchdown (a hip dipped below its "
            f"touchdown height and rose again within one step, before t = {float(t_fault):.6g} s) and "
            f"cannot locate it; use the compiled integrator (compiled=True, needs a C compiler), which "
            f"resolves such dips, or a tighter tol", events=events)
    if fault == FAULT_DESCENDING:
        raise NoApexError("the last lift-off happened while descending (ydot < 0): no apex follows",
                          time=float(t_fault), events=events)
    if done != 1 and model.general:
        raise NoApexError(f"no {model.gait.section.event} (the end of the stride) within t_max = "
                          f"{t_max} s", time=t_max, events=events)
    if done != 1:
        for i in range(nl):
            if modes[i] == 0:
                raise NoTouchdownError(f"the {_leg(model, i)}leg did not touch down within "
                                       f"t_max = {t_max} s", time=t_max, events=events)
        for i in range(nl):
            if modes[i] == 1:
                raise NoLiftoffError(f"the {_leg(model, i)}leg did not lift off within "
                                     f"t_max = {t_max} s", time=t_max, events=events)
        raise NoApexError(f"no apex within t_max = {t_max} s", time=t_max, events=events)
