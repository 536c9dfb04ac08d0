"""The actuation interface: what drives a template's hips, as the engine sees it.

The engine (:mod:`stridemap.core.hybrid`, :mod:`stridemap.core.actuated`,
:mod:`stridemap.core.returnmap`) never imports a controller or a drive. Anything that drives the
hips of a template whose legs declare a hip torque implements :class:`Actuation`, and is passed
to the map as ``ReturnMap(model, params, actuation=...)``. The engine calls only its methods, on
CasADi symbols:

* **inputs**: :attr:`~Actuation.input_names` are the map's inputs u (B = ∂P/∂u has one column
  for each); :attr:`~Actuation.touchdown_inputs` says which of them is each leg's absolute
  touchdown angle γ_td (the legs are massless and placed there at touchdown, as for the passive
  map). The others are the actuation's own, read with :meth:`ActuatedState.input`.
* **hip torques**: :meth:`~Actuation.field` gives, at a hybrid state, each leg's hip torque τ_i
  (on the hip angle φ_i = γ_i − θ, power τ_i φ̇_i) from those inputs and the actuation's discrete
  state, and the rates of its extra integrated quantities.
* **discrete regimes**: per-leg flags (:attr:`~Actuation.flags`, each 0 or 1 and constant
  between events; their values at the start apex :attr:`~Actuation.initial_flags`) switched by
  the actuation's own zero-crossing events (:attr:`~Actuation.event_kinds`, one per leg and
  kind: :meth:`~Actuation.indicator` is the function whose positive → negative crossing is the
  event, :meth:`~Actuation.on_event` what it does to the flags), and by the engine's touchdown
  and lift-off (:meth:`~Actuation.on_touchdown`, :meth:`~Actuation.on_liftoff`, then
  :meth:`~Actuation.settle` to make every flag consistent with the new state).
* **runtime constants**: :attr:`~Actuation.parameter_names` (e.g. the constants of a drive) are
  entries of the map's parameter vector, read with :meth:`ActuatedState.parameter`; their values
  (:attr:`~Actuation.parameter_values`) are not part of the :attr:`~Actuation.key`, so one set of
  Functions (one compiled library) serves every value.
* **integrated quantities**: besides the hip work W_hip = ∫ Σ τ_i φ̇_i dt and the damper loss
  W_damp = ∫ Σ b_i l̇_i² dt (over each leg's stance, b_i the damping the leg declares), which the
  engine integrates for every actuated map (so that E_end − E_start = W_hip − W_damp), the
  actuation's own :attr:`~Actuation.flows` (:class:`Flow`: name, state, unit, per leg or not).

Flags and flows are named states of the hybrid system: a per-leg name ``n`` is the state
``f"{n}{i}"`` of leg i. An update of the flags is a dict ``{(name, leg): value}``. The compiled
DOP853 driver runs an actuated map as it runs a passive one: one step Function per contact
configuration, the flags symbolic entries of the state, a leg out of stance at its
:attr:`~Actuation.idle_flags` (:func:`~stridemap.core.functions.compiled_actuated_functions`).

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> from stridemap.core.actuation import StanceTorque
>>> R = ReturnMap("scout2", actuation=StanceTorque(("back", "front")), compiled=False)
>>> R.input_names
('back_touchdown_angle', 'front_touchdown_angle', 'back_torque', 'front_torque')
>>> s = R.evaluate([0.33, 0.0, 1.0, 1.5], [*np.deg2rad([24, 10]), -3.0, -3.0])
>>> s.B.shape, round(s.hip_work, 4)
((4, 4), 0.7903)
>>> abs(s.energy_end - s.energy_start - (s.hip_work - s.damper_loss)) < 1e-9 * s.energy_start
True
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

__all__ = ["Actuation", "ActuationField", "Flow", "StanceTorque", "HipActuation", "HIP_WORK", "DAMPER_LOSS",
           "missing_event_methods"]

#: The state of the hip work W_hip = ∫ Σ τ_i φ̇_i dt [J] of every actuated map (engine-integrated).
HIP_WORK = "W_hip"
#: The state of the damper loss W_damp = ∫ Σ b_i l̇_i² dt [J] of every actuated map (engine-integrated).
DAMPER_LOSS = "W_damp"


@dataclass(frozen=True)
class Flow:
    """One integrated quantity of an actuation.

    Attributes
    ----------
    name: its name on the :class:`~stridemap.core.stride.Stride` (``stride.flows[name]``, and
        ``stride.<name>``), e.g. ``"battery_energy"``
    state: the hybrid state that integrates it (per leg: ``f"{state}{i}"``)
    unit: its unit (``"J"``, ``"s"``)
    per_leg: one value per leg (an array on the stride) or one for the whole system (a float)
    description: one line, for help texts
    """

    name: str
    state: str
    unit: str
    per_leg: bool = False
    description: str = ""


@dataclass(frozen=True)
class ActuationField:
    """What an actuation contributes to the field at one hybrid state.

    Attributes
    ----------
    torques: per leg the hip torque τ_i [N m] acting on φ_i (in the model's torque order,
        ``generated.INPUTS``, which is leg order)
    rates: state name of each :class:`Flow` → its rate (per leg: a list, one per leg); the
        engine freezes them once the stride is done
    terms: anything the actuation wants to reuse in :meth:`Actuation.indicator` (e.g. its drive)
    flight_torques: legs with mass only (:mod:`stridemap.core.massiveactuated`): per leg the hip
        torque while the leg is in the air, in place of the template's flight law; None (default)
        keeps the template's law (massless legs have no flight dynamics and ignore it)
    """

    torques: tuple
    rates: dict
    terms: object = None
    flight_torques: tuple = None


class Actuation(ABC):
    """What drives the hips of an actuated map (see the module docstring for the contract).

    The object passed to a map is a *template*: its numeric input values are not used by the
    hybrid system (the inputs are symbols of the map), only its structure (:attr:`key`), so one
    set of CasADi Functions serves every input vector.
    """

    #: the name that refusals use, e.g. "the bounding controller"
    name: str = "the actuation"

    # -- structure ------------------------------------------------------------------------
    @property
    @abstractmethod
    def nlegs(self) -> int:
        """The number of legs driven."""

    @property
    @abstractmethod
    def input_names(self) -> tuple[str, ...]:
        """The names of the map inputs u, in order."""

    @property
    @abstractmethod
    def touchdown_inputs(self) -> tuple[int, ...]:
        """Per leg, the index in :attr:`input_names` of its touchdown angle [rad]."""

    @property
    def flags(self) -> tuple[str, ...]:
        """The per-leg discrete flags (0/1, constant between events), e.g. ``("on",)``."""
        return ()

    @property
    def initial_flags(self) -> dict:
        """Flag name → its value (0 or 1) for every leg at the start apex (others: 0)."""
        return {}

    @property
    def idle_flags(self) -> dict:
        """Flag name → its value for a leg out of stance (before its touchdown, after its lift-off):
        what the compiled driver may substitute in a contact configuration's field. Default: the
        :attr:`initial_flags` (0 where not given)."""
        return {n: self.initial_flags.get(n, 0) for n in self.flags}

    @property
    def event_kinds(self) -> tuple[str, ...]:
        """The kinds of the actuation's own per-leg events (the event of leg i and kind k is
        named by the gait, ``gait.event_name(i, k)``)."""
        return ()

    @property
    def flows(self) -> tuple[Flow, ...]:
        """The actuation's own integrated quantities (besides hip work and damper loss)."""
        return ()

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """The actuation's runtime constants (e.g. a drive's): entries of the map's parameter vector
        after its inputs, read with :meth:`ActuatedState.parameter`, whose values
        (:attr:`parameter_values`) are not compiled in, so maps whose actuations differ in them
        only share one set of Functions (and one compiled library). Not inputs: no columns of B.
        Default: none."""
        return ()

    @property
    def parameter_values(self) -> tuple[float, ...]:
        """The values of :attr:`parameter_names` for this actuation (floats, in that order)."""
        return ()

    @property
    def key(self):
        """A hashable value of everything the hybrid system depends on (not the input values):
        maps whose actuations have equal keys share their CasADi Functions. Default: ``self``."""
        return self

    def check_inputs(self, u) -> np.ndarray:
        """The input vector ``u`` validated, as a fresh 1-D float array (ValueError naming the
        bad entry). Default: a real vector of the right size."""
        from ..util.validation import real_vector
        return real_vector("actuation inputs u", u, len(self.input_names), labels=self.input_names)

    # -- dynamics (CasADi symbols; ``s`` is an :class:`~stridemap.core.actuated.ActuatedState`) --
    @abstractmethod
    def field(self, s) -> ActuationField:
        """The hip torques and flow rates at the hybrid state ``s``."""

    def indicator(self, kind: str, leg: int, s, field: ActuationField):
        """The indicator of the event (``kind``, ``leg``) at ``s`` (its positive → negative zero
        crossing is the event; +1 where it is not armed, and once ``s.done``). An actuation with
        :attr:`event_kinds` overrides it (:func:`missing_event_methods`; the engine refuses one that
        does not before it builds anything)."""
        raise TypeError(_without_events(self, "indicator"))

    def on_event(self, kind: str, leg: int, s) -> dict:
        """The flag updates ``{(name, leg): value}`` of the event (``kind``, ``leg``) at ``s`` (overridden
        with :meth:`indicator` by an actuation with :attr:`event_kinds`)."""
        raise TypeError(_without_events(self, "on_event"))

    def on_touchdown(self, leg: int, s) -> dict:
        """The flag updates at the touchdown of ``leg`` (``s``: the state right after it)."""
        return {}

    def on_liftoff(self, leg: int, s) -> dict:
        """The flag updates at the lift-off of ``leg`` (``s``: the state right after it)."""
        return {}

    def settle(self, s) -> dict:
        """The flag updates that make every flag consistent with ``s``, called by the engine
        after each touchdown and lift-off (and their coinciding events) have been applied."""
        return {}


def missing_event_methods(actuation: Actuation) -> tuple[str, ...]:
    """The event methods (``indicator``, ``on_event``) that ``actuation`` declares events for
    (:attr:`~Actuation.event_kinds`) but does not define: empty for a complete actuation.

    >>> missing_event_methods(StanceTorque())
    ()
    """
    if not actuation.event_kinds:
        return ()
    return tuple(n for n in ("indicator", "on_event") if getattr(type(actuation), n) is getattr(Actuation, n))


def _without_events(actuation: Actuation, method: str) -> str:
    return (f"{type(actuation).__name__} declares events {tuple(actuation.event_kinds)} but does not define "
            f"{method}(): an actuation with events defines indicator() and on_event()")


class StanceTorque(Actuation):
    """The simplest actuation: a constant hip torque per leg, an input of the map.

    The inputs are each leg's touchdown angle [rad], then each leg's hip torque τ_i [N m] (on the
    hip angle φ_i = γ_i − θ). The legs are massless, so a torque acts only in stance. No discrete
    state, no events, no flows besides the hip work and the damper loss. ``legs``: the leg names
    (``""`` for a one-legged template's unnamed leg).
    """

    name = "the stance torque"

    def __init__(self, legs=("",)):
        self.legs = tuple(str(n) for n in legs)
        if not self.legs:
            raise ValueError("StanceTorque needs at least one leg")

    def __eq__(self, other):
        return type(other) is type(self) and other.legs == self.legs

    def __hash__(self):
        return hash((type(self).__name__, self.legs))

    def __repr__(self):
        return f"StanceTorque(legs={self.legs!r})"

    @property
    def nlegs(self) -> int:
        return len(self.legs)

    @property
    def input_names(self) -> tuple[str, ...]:
        pre = [f"{n}_" if n else "" for n in self.legs]
        return tuple(f"{p}touchdown_angle" for p in pre) + tuple(f"{p}torque" for p in pre)

    @property
    def touchdown_inputs(self) -> tuple[int, ...]:
        return tuple(range(self.nlegs))

    def field(self, s) -> ActuationField:
        return ActuationField(torques=tuple(s.input(self.nlegs + i) for i in range(self.nlegs)), rates={})


#: The name of the interface before it was generic (a hip actuation with a sweep and a drive).
HipActuation = Actuation
