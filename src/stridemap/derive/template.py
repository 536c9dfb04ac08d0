"""The template vocabulary: a legged template described once.

A :class:`Template` holds what a researcher states about a planar legged template, written
with ``sympy.physics.mechanics`` objects (frames, points, particles, rigid bodies,
dynamicsymbols) plus three stridemap words:

* :class:`SpringLeg` — a massless prismatic spring leg pinned at a hip point, oriented by its
  *absolute* angle γ from the vertical (positive with the toe ahead of the hip, so
  x_hip = x_toe − l sin γ and y_hip = l cos γ with the toe on the ground, Eqs. 2.5, 2.22,
  2.38), with its own stiffness k, rest length l0, damping b (Δ = ½ b l̇², Eq. 2.25) and an
  optional constant hip torque τ (Π = φ̇ τ, Eq. 2.25);
* :class:`Parameter` — a parameter symbol with its default, unit and admissible range;
* the gait: named event sequences, the Poincaré section (:class:`Section`; default the flight
  apex, ẏ = 0), legs that cycle back to swing, a relabelling of the legs at the end of a stride,
  and the integration horizon of one stride;
* what the machinery may know of the template beyond its equations, declared rather than
  special-cased by name: a default fixed-point ``guess``, named :class:`Constant` values with
  units and sources (e.g. a table's per-leg constants), and a :class:`Reduction` stating that on
  the pronk subspace the map is another template's (the symmetric solver's starting point).

Everything else is derived by :func:`stridemap.derive.build.build`: the phase of every
contact pattern (flight, single and multiple stance), the joint-space form of every
single-stance phase and the Cartesian form of every phase (Eq. 2.3), the energy, the apex
state (every Cartesian coordinate and rate except x and ẏ, Eq. 3.19) and the inputs (one
touchdown angle per leg), whether the legs' forces add (M constant, Appendix A), and the
pins the solvers offer. The result is written into the generated module as ``TEMPLATE``.

Example
-------
>>> from stridemap.derive import load_template
>>> from stridemap.derive.models import TEMPLATE_DIR
>>> t = load_template(TEMPLATE_DIR / "slip.py")          # the built-in SLIP's template file
>>> t.name, [leg.name for leg in t.legs], [p.name for p in t.parameters]
('slip', [''], ['m', 'l0', 'k', 'b', 'g'])
>>> t.phase_patterns()
{(0,): 'flight', (1,): 'stance'}
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import sympy as sp
from sympy.physics.mechanics import Point, ReferenceFrame

from ..util.sequence import sequence_problem
from .core import Leg, Model
from .site import caller_site

__all__ = ["Constant", "Parameter", "Reduction", "Section", "SpringLeg", "Template", "TemplateError", "RANGES",
           "SECTION_KINDS"]

#: admissible ranges of a parameter and their interval notation
RANGES = {"positive": "(0, inf)", "nonnegative": "[0, inf)", "real": "(-inf, inf)"}


class TemplateError(ValueError):
    """A template is incomplete or inconsistent (the message says what to change).

    ``located``: the message starts with the ``file:line`` of the template where the offending
    object is written (set by :meth:`Template.validate`; :func:`~stridemap.derive.load_template`
    adds the line of the template file to the others).
    """

    def __init__(self, message: str, *, located: bool = False):
        super().__init__(message)
        self.located = located


def _symbol_name(s) -> str:
    if isinstance(s, str):
        return s
    if isinstance(s, sp.Symbol):
        return s.name
    if isinstance(s, sp.Function) or (hasattr(s, "func") and hasattr(s.func, "__name__")):
        return s.func.__name__
    raise TemplateError(f"expected a sympy Symbol or a name, got {s!r}")


@dataclass
class Parameter:
    """A template parameter: symbol, default value, SI unit and admissible range.

    ``range`` is ``"positive"`` (> 0), ``"nonnegative"`` (>= 0) or ``"real"``; the runtime
    parameter dataclass refuses values outside it with a ``ValueError`` naming the parameter.
    """

    symbol: sp.Symbol | str
    default: float
    unit: str
    range: str = "positive"
    description: str = ""

    def __post_init__(self):
        if isinstance(self.symbol, str):
            self.symbol = sp.Symbol(self.symbol)
        if self.range not in RANGES:
            raise TemplateError(f"parameter {self.name!r}: range must be one of {', '.join(RANGES)}, "
                                f"got {self.range!r}")
        d = float(self.default)
        ok = math.isfinite(d) and (self.range == "real" or (d > 0 if self.range == "positive" else d >= 0))
        if not ok:
            raise TemplateError(f"parameter {self.name!r}: default {self.default!r} is outside its range "
                                f"{self.range} {RANGES[self.range]}")
        self.default = d

    @property
    def name(self) -> str:
        return self.symbol.name

    def metadata(self) -> dict:
        return {"name": self.name, "default": self.default, "unit": self.unit, "range": self.range,
                "interval": RANGES[self.range], "description": self.description}


@dataclass(frozen=True)
class Constant:
    """A named constant the template declares: a value with its unit and where it comes from.

    Not a parameter of the equations: a number users and the machinery may read by name
    (``Model.constants``), e.g. a published per-leg value from which a parameter's default or a
    robot's setting is derived.

    name: a Python identifier; value: a finite number; unit: its SI unit; source: where it is
    stated (a table, an equation, a datasheet); description: what it is.

    Example
    -------
    >>> Constant("table_damping", 45, "N s/m", "Table 2.3", "damper of one physical leg").value
    45.0
    >>> Constant("table damping", 45, "N s/m", "Table 2.3")
    Traceback (most recent call last):
    ...
    stridemap.derive.template.TemplateError: constant name must be a Python identifier, got 'table damping'
    """

    name: str
    value: float
    unit: str
    source: str
    description: str = ""

    def __post_init__(self):
        if not (isinstance(self.name, str) and self.name.isidentifier()):
            raise TemplateError(f"constant name must be a Python identifier, got {self.name!r}")
        try:
            v = float(self.value)
        except (TypeError, ValueError):
            v = math.nan
        if isinstance(self.value, bool) or not math.isfinite(v):
            raise TemplateError(f"constant {self.name!r}: value must be a finite number, got {self.value!r}")
        object.__setattr__(self, "value", v)
        for what in ("unit", "source", "description"):
            if not isinstance(getattr(self, what), str):
                raise TemplateError(f"constant {self.name!r}: {what} must be a string, got {getattr(self, what)!r}")

    def metadata(self) -> dict:
        return {"name": self.name, "value": self.value, "unit": self.unit, "source": self.source,
                "description": self.description}


@dataclass(frozen=True)
class Reduction:
    """A declared relation: on the pronk subspace the template's map is another template's map.

    On the pronk subspace — pitch and pitch rate zero, every leg at the same touchdown angle —
    the legs of a symmetric pitching template touch down and lift off together and their moments
    about the centre of mass cancel, so the body moves as the point-mass hopper ``template`` with
    parameters built from this template's: ``params`` maps each parameter of ``template`` to a
    parameter name of this one, or to a tuple of names whose values add (two virtual legs in
    parallel: ``"k": ("k_b", "k_f")``). The symmetric fixed-point solver starts from that
    hopper's neutral angle (the pronking limit, thesis Sec. 4.1).

    Example
    -------
    >>> Reduction("slip", {"m": "m", "k": ("k_b", "k_f")}).params
    {'m': ('m',), 'k': ('k_b', 'k_f')}
    """

    template: str
    params: dict

    def __post_init__(self):
        if not (isinstance(self.template, str) and self.template.isidentifier()):
            raise TemplateError(f"reduction template must be a registered template name, got {self.template!r}")
        if not isinstance(self.params, dict) or not self.params:
            raise TemplateError(f"reduction params must map the {self.template} parameters to this template's, "
                                f"got {self.params!r}")
        out = {}
        for k, v in self.params.items():
            names = (v,) if isinstance(v, str) else tuple(v) if isinstance(v, (tuple, list)) else ()
            if not (isinstance(k, str) and k.isidentifier() and names
                    and all(isinstance(n, str) and n.isidentifier() for n in names)):
                raise TemplateError(f"reduction parameter {k!r}: give a parameter name or a tuple of names "
                                    f"(their sum), got {v!r}")
            out[k] = names
        object.__setattr__(self, "params", out)

    def metadata(self) -> dict:
        return {"template": self.template, "params": dict(self.params)}


#: the Poincaré sections a template may name (see :class:`Section`)
SECTION_KINDS = ("apex", "vertical", "stance_apex")


@dataclass(frozen=True)
class Section:
    """The Poincaré section of a stride (where one stride of the return map starts and ends).

    kind: ``"apex"`` — the flight apex, ẏ = 0 with every leg lifted off (the default, Eq. 3.15);
        ``"vertical"`` — vertical orientation of the stance leg ``leg``: its toe directly below
        its hip, x_hip = x_toe (the indicator x_toe − x_hip falls through zero), with ``leg``
        the only leg in stance;
        ``"stance_apex"`` — the apex of the single stance on ``leg`` (ẏ falls through zero, the
        highest point, with ``leg`` the only leg in stance).
    leg: the stance leg at the section (``"vertical"``, ``"stance_apex"``), by name.
    next_leg: at the flight apex, the leg that steps next, by name (a runner: one stride is one
        step of ``next_leg``, then the template's ``relabel`` names the other leg the next one).
        The other legs lifted off before the section and wait; with ``cycle`` they swing forward
        again once ``next_leg`` has touched down. The stride ends at the first apex after
        ``next_leg`` has lifted off. Needs ``cycle=True`` and a ``relabel`` that moves
        ``next_leg``; None (the default): every leg steps once, apex to apex.

    The contact state at the section follows from it: at ``"vertical"`` the leg ``leg`` is in
    stance with its toe at x_toe = x_hip and every other leg is in swing, held at its touchdown
    angle; the section state is every Cartesian coordinate but x and every rate (ẏ is free).
    At ``"stance_apex"`` the toe's offset ahead of the hip, ``<leg>_toe_offset`` = x_toe − x_hip
    [m], is a state in place of ẏ (= 0).
    With the template's ``relabel`` the stride ends at the section of the relabelled leg.

    Example
    -------
    >>> Section("vertical", leg="left")
    Section(kind='vertical', leg='left', next_leg=None)
    >>> Section("apex", next_leg="right")
    Section(kind='apex', leg=None, next_leg='right')
    >>> Section("sideways", leg="left")
    Traceback (most recent call last):
    ...
    stridemap.derive.template.TemplateError: section kind must be one of apex, vertical, stance_apex, got 'sideways'
    """

    kind: str = "apex"
    leg: str | None = None
    next_leg: str | None = None

    def __post_init__(self):
        if self.kind not in SECTION_KINDS:
            raise TemplateError(f"section kind must be one of {', '.join(SECTION_KINDS)}, got {self.kind!r}")
        if self.kind == "apex" and self.leg is not None:
            raise TemplateError("the flight-apex section has no leg in stance (all legs are lifted off); name the leg "
                                "that steps next with Section('apex', next_leg=NAME)")
        if self.kind != "apex" and not isinstance(self.leg, str):
            raise TemplateError(f"a {self.kind!r} section names its stance leg: Section({self.kind!r}, leg=NAME)")
        if self.kind != "apex" and self.next_leg is not None:
            raise TemplateError(f"next_leg is for the flight apex; a {self.kind!r} section names its stance leg "
                                f"(leg=NAME), and the swing legs step next")
        if self.next_leg is not None and not isinstance(self.next_leg, str):
            raise TemplateError(f"next_leg must be a leg name, got {self.next_leg!r}")


@dataclass
class SpringLeg:
    """A massless spring leg of the template.

    name: the leg's name in event names (``back`` → ``back_touchdown``); ``""`` for the single
        unnamed leg of a one-legged template (events ``touchdown``, ``liftoff``).
    hip: the hip Point (a point of a body of the template).
    length, angle: dynamicsymbols of the leg length and of the angle the hip actuates.
    gamma: the absolute leg angle as an expression of the coordinates (default ``angle``;
        ``phi + theta`` for a leg actuated relative to a pitching torso).
    stiffness, rest_length, damping: Symbols, each one of the template's parameters.
    torque: Symbol of a constant hip torque during stance (an input parameter), or None.
    joint: the independent coordinates of this leg's single-stance joint form, in order
        (default: the orientation coordinates of the body, then ``angle``, ``length``).
    label: how the generated docstrings name the leg (default ``the <name> leg``).
    toe: Symbol of the toe's ground position (default ``x_toe_<name>``, ``x_toe`` unnamed).
    """

    name: str
    hip: Point
    length: sp.Expr
    angle: sp.Expr
    stiffness: sp.Symbol
    rest_length: sp.Symbol
    damping: sp.Symbol
    gamma: sp.Expr | None = None
    torque: sp.Symbol | None = None
    joint: tuple | None = None
    label: str | None = None
    toe: sp.Symbol | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or (self.name and not self.name.isidentifier()):
            raise TemplateError(f"leg name must be '' or a Python identifier, got {self.name!r}")
        if self.gamma is None:
            self.gamma = self.angle
        if self.label is None:
            self.label = f"the {self.name} leg" if self.name else "the leg"

    @property
    def suffix(self) -> str:
        """Suffix of the generated per-leg functions (``leg_back``; ``leg`` for an unnamed leg)."""
        return f"_{self.name}" if self.name else ""

    @property
    def toe_symbol(self) -> sp.Symbol:
        """The toe's ground position x_toe (default ``x_toe_<name>``)."""
        return self.toe if self.toe is not None else sp.Symbol(f"x_toe{self.suffix}")


@dataclass
class Template:
    """A planar legged template described once (see the module docstring).

    name: the template's registered name (a Python identifier).
    title, reference: first docstring line of the generated module and what it derives from.
    inertial, origin: the inertial frame (y up) and its origin Point.
    bodies: ``Particle`` / ``RigidBody`` objects.
    cartesian: the body coordinates (x, y, *orientation) as dynamicsymbols; x, y locate the
        centre of mass, so the flight apex is ẏ = 0.
    legs: the :class:`SpringLeg` objects, in input order.
    parameters: the :class:`Parameter` objects, in parameter-vector order (hip torques too).
    gravity: the Symbol of g (a parameter).
    sequences: label → named event order of one stride (each leg's touchdown and lift-off,
        ending with ``apex``); the map reports whatever order happens, these only name it.
    gait: the gait's name.
    pitch: the orientation coordinate that is the body pitch θ (|θ| < 90° is enforced), or None.
    phase_names: optional contact pattern → phase name overrides.
    section: the Poincaré section: ``"apex"`` (flight apex, ẏ = 0, the default) or a
        :class:`Section` (e.g. ``Section("vertical", leg="left")``).
    cycle: after its lift-off a leg returns to swing, held at its touchdown angle, and may touch
        down again in the same stride (a walker's legs); it is armed again once its hip is above
        its touchdown height and no other leg is waiting to touch down (default False: a leg
        touches down and lifts off once, then waits for the apex at its lift-off angle).
    relabel: leg name → leg name, a permutation applied at the end of the stride (e.g.
        ``{"left": "right", "right": "left"}``: a biped's return map is one step, then the swap).
    shared_touchdown: one touchdown-angle input for all legs (default: one per leg).
    t_max: integration horizon of one stride [s].
    params_class: name of the runtime parameter dataclass (default: ``my_slip`` → ``MySlipParams``).
    example: optional representative point ``(state, input)`` of the map at the default
        parameters: a section state (in the order of the derived state names, SI units) and one
        touchdown angle per leg [rad] from which one stride succeeds, away from coinciding events
        (e.g. a fixed-point guess). Written into ``TEMPLATE["example"]``; the generic tests
        evaluate every registered template there (A, B against finite differences, compiled
        against interpreted, energy over a stride).
    guess: optional default initial section state of a fixed-touchdown solve (in the order of the
        derived state names, SI units), e.g. a published guess; ``TEMPLATE["guess"]``.
    constants: optional :class:`Constant` objects (distinct names); ``TEMPLATE["constants"]``.
    pronk: optional :class:`Reduction`: the template's map on the pronk subspace is another
        template's (needs a pitch coordinate and two or more legs); ``TEMPLATE["pronk"]``.
    """

    name: str
    title: str
    reference: str
    inertial: ReferenceFrame
    origin: Point
    bodies: list
    cartesian: list
    legs: list
    parameters: list
    gravity: sp.Symbol
    sequences: dict
    gait: str
    pitch: sp.Expr | None = None
    phase_names: dict = field(default_factory=dict)
    section: str | Section = "apex"
    t_max: float = 2.0
    params_class: str | None = None
    example: tuple | None = None
    cycle: bool = False
    relabel: dict | None = None
    shared_touchdown: bool = False
    guess: tuple | None = None
    constants: list = field(default_factory=list)
    pronk: Reduction | None = None

    def __post_init__(self):
        #: where the template is written (:class:`~stridemap.derive.site.Site`: the file and line of
        #: the ``Template(...)`` call), or None
        self.site = caller_site()
        self.validate()

    def location(self, keyword: str | None = None, key=None) -> str:
        """``file:line`` of the template's ``Template(...)`` call, of its keyword argument ``keyword``
        (of the entry ``key`` of a dict-valued one) where it is written out; ``<template>`` unknown."""
        return "<template>" if self.site is None else self.site.locate(keyword, key)

    def error(self, message: str, keyword: str | None = None, key=None) -> TemplateError:
        """A :class:`TemplateError` of one line: the location of ``keyword`` (:meth:`location`), the
        template's name, then ``message``."""
        return TemplateError(f"{self.location(keyword, key)}: {self.name}: {message}", located=True)

    def validate(self) -> None:
        """Check the template (run on construction); a problem is a :class:`TemplateError` of one line
        that starts with the template line where it is written (:meth:`location`).

        Besides the fields' own checks: every named event sequence is one the runtime gait can run
        (:func:`stridemap.util.sequence.sequence_problem`, the rule the runtime's
        :class:`~stridemap.core.gait.Gait` applies: the section event last and once, only known
        events, each leg touching down from swing and lifting off from stance, every leg's touchdown
        and lift-off once in an apex-to-apex stride, the next leg's touchdown first at an apex that
        names it); and no combination the runtime cannot build (at the flight apex ``cycle`` and
        ``relabel`` need ``Section("apex", next_leg=NAME)``, which needs both).
        """
        try:
            self._validate()
        except TemplateError as exc:
            if exc.located:
                raise
            raise TemplateError(f"{self.location()}: {exc}", located=True) from None

    def _validate(self):
        if not (isinstance(self.name, str) and self.name.isidentifier()):
            raise TemplateError(f"template name must be a Python identifier, got {self.name!r}")
        if not self.bodies:
            raise TemplateError(f"{self.name}: bodies is empty; a template needs at least one body with mass "
                                f"(a sympy.physics.mechanics Particle or RigidBody)")
        if self.params_class is None:
            self.params_class = "".join(w[:1].upper() + w[1:] for w in self.name.split("_")) + "Params"
        if isinstance(self.section, str):
            if self.section != "apex":
                raise TemplateError(f"{self.name}: section {self.section!r} is not supported; use 'apex' "
                                    f"(the flight apex, ydot = 0) or a Section, e.g. Section('vertical', leg=NAME)")
            self.section = Section("apex")
        if not isinstance(self.section, Section):
            raise TemplateError(f"{self.name}: section must be 'apex' or a Section, got {self.section!r}")
        if not isinstance(self.cycle, bool) or not isinstance(self.shared_touchdown, bool):
            raise TemplateError(f"{self.name}: cycle and shared_touchdown are True or False")
        if not (isinstance(self.t_max, (int, float)) and 0 < self.t_max < 1e3):
            raise TemplateError(f"{self.name}: t_max must be a time in (0, 1000) s, got {self.t_max!r}")
        if len(self.cartesian) < 2:
            raise TemplateError(f"{self.name}: cartesian needs at least (x, y)")
        if not self.legs:
            raise TemplateError(f"{self.name}: a template needs at least one leg")
        names = [leg.name for leg in self.legs]
        if len(set(names)) != len(names) or ("" in names and len(names) > 1):
            raise TemplateError(f"{self.name}: leg names must be distinct (and '' only for a single leg), "
                                f"got {names}")
        pnames = [p.name for p in self.parameters]
        if len(set(pnames)) != len(pnames):
            raise TemplateError(f"{self.name}: parameter names must be distinct, got {pnames}")
        known = set(pnames)

        def need(sym, what):
            if sym is not None and _symbol_name(sym) not in known:
                raise TemplateError(f"{self.name}: {what} {_symbol_name(sym)!r} is not one of the "
                                    f"parameters ({', '.join(pnames)}); add a Parameter for it")

        need(self.gravity, "gravity")
        for leg in self.legs:
            for what in ("stiffness", "rest_length", "damping", "torque"):
                need(getattr(leg, what), f"leg {leg.name or '(unnamed)'} {what}")
        rests = {leg.rest_length.name for leg in self.legs}
        if rests != {"l0"}:
            raise TemplateError(f"{self.name}: every leg's rest length must be the parameter 'l0' (the "
                                f"runtime events read it by that name), got {sorted(rests)}")
        if self.pitch is not None and self.pitch not in list(self.cartesian[2:]):
            raise TemplateError(f"{self.name}: pitch must be one of the orientation coordinates "
                                f"{list(self.cartesian[2:])}")
        if self.section.leg is not None and self.section.leg not in names:
            raise TemplateError(f"{self.name}: section leg {self.section.leg!r} is not one of the legs {names}")
        if self.section.next_leg is not None and self.section.next_leg not in names:
            raise self.error(f"section next_leg {self.section.next_leg!r} is not one of the legs {names}", "section")
        if self.relabel is not None:
            if (not isinstance(self.relabel, dict) or sorted(self.relabel) != sorted(names)
                    or sorted(self.relabel.values()) != sorted(names)):
                raise TemplateError(f"{self.name}: relabel must map every leg name to a leg name, one to one "
                                    f"(legs {names}), got {self.relabel!r}")
        self._check_combination()
        self._check_phase_names()
        self._check_sequences()
        if self.example is not None:
            self.example = self._checked_example(self.example)
        if self.guess is not None:
            self.guess = self._checked_guess(self.guess)
        self._check_constants(known)
        if self.pronk is not None:
            if not isinstance(self.pronk, Reduction):
                raise TemplateError(f"{self.name}: pronk must be a Reduction, got {self.pronk!r}")
            if self.pitch is None or len(self.legs) < 2:
                raise TemplateError(f"{self.name}: a pronk reduction needs a pitch coordinate and two or more legs")
            for k, names in self.pronk.params.items():
                for n in names:
                    if n not in known:
                        raise TemplateError(f"{self.name}: pronk parameter {k!r} reads {n!r}, which is not one of "
                                            f"the parameters ({', '.join(pnames)})")

    def _check_combination(self) -> None:
        """Refuse what the runtime gait cannot build. At the flight apex, legs cycling back to swing
        and a relabelling need the leg that steps next (``Section("apex", next_leg=NAME)``), and
        that needs both: ``cycle`` (the other legs, lifted off before the section, swing forward
        again) and a ``relabel`` that moves it (else the same leg would step every stride)."""
        sec = self.section
        if sec.kind != "apex":
            return
        if sec.next_leg is None:
            for what, on in (("cycle", self.cycle), ("relabel", self.relabel is not None)):
                if on:
                    raise self.error(f"{what} with the flight-apex section needs the leg that steps next: give "
                                     f"section=Section('apex', next_leg=NAME) (one stride is that leg's step), or a "
                                     f"stance-leg section (Section('vertical', leg=NAME)), or drop {what}", what)
            return
        if not self.cycle:
            raise self.error(f"Section('apex', next_leg={sec.next_leg!r}) needs cycle=True: the other legs lifted "
                             f"off before the section and swing forward to their touchdown angle again (without "
                             f"cycle a leg waits at its lift-off angle, which the apex state does not hold)",
                             "section")
        if self.relabel is None or self.relabel[sec.next_leg] == sec.next_leg:
            raise self.error(f"Section('apex', next_leg={sec.next_leg!r}) needs a relabel that moves "
                             f"{sec.next_leg!r} (e.g. relabel={{'left': 'right', 'right': 'left'}}): otherwise the "
                             f"{sec.next_leg} leg steps every stride and the others never",
                             "relabel" if self.relabel is not None else "section")

    def _check_phase_names(self) -> None:
        if not isinstance(self.phase_names, dict):
            raise self.error(f"phase_names must be a dict contact pattern -> phase name, got {self.phase_names!r}",
                             "phase_names")
        patterns = self.patterns()
        for pattern, name in self.phase_names.items():
            if not isinstance(pattern, (tuple, list)) or tuple(pattern) not in patterns:
                raise self.error(f"phase_names: {pattern!r} is not a contact pattern of the legs "
                                 f"{[leg.name for leg in self.legs]} (one 0/1 flag per leg)", "phase_names")
            if not (isinstance(name, str) and name.isidentifier()):
                raise self.error(f"phase_names: the phase of {pattern!r} must be a Python identifier, got {name!r}",
                                 "phase_names")
        names = [self.phase_name(p) for p in patterns]
        if len(set(names)) != len(names):
            raise self.error(f"phase names must be distinct, got {names}", "phase_names")

    def _check_sequences(self) -> None:
        if not isinstance(self.sequences, dict):
            raise self.error(f"sequences must be a dict label -> tuple of event names, got {self.sequences!r}",
                             "sequences")
        legs = [leg.name for leg in self.legs]
        start = tuple(int(n == self.section.leg) for n in legs) if self.section.leg is not None else None
        end = tuple(int(n == self.end_leg) for n in legs) if self.end_leg is not None else None
        general = self.section.kind != "apex" or self.cycle or self.relabel is not None
        for label, seq in self.sequences.items():
            if not isinstance(label, str):
                raise self.error(f"a sequence label must be a string, got {label!r}", "sequences")
            problem = sequence_problem(label, seq, legs, section_event=self.section_event, start=start, end=end,
                                       cycle=self.cycle, complete=not general,
                                       next_leg=None if self.section.next_leg is None else
                                       legs.index(self.section.next_leg))
            if problem:
                raise self.error(problem, "sequences", label)

    def _checked_guess(self, guess) -> tuple:
        names = self.state()[0]
        what = f"{self.name}: guess must be {len(names)} state values ({', '.join(names)})"
        try:
            g = tuple(float(v) for v in guess)
        except (TypeError, ValueError):
            raise TemplateError(f"{what}, got {guess!r}") from None
        if len(g) != len(names) or not all(math.isfinite(v) for v in g):
            raise TemplateError(f"{what}, got {guess!r}")
        return g

    def _check_constants(self, params) -> None:
        if not isinstance(self.constants, (list, tuple)) or not all(isinstance(c, Constant) for c in self.constants):
            raise TemplateError(f"{self.name}: constants must be a list of Constant, got {self.constants!r}")
        names = [c.name for c in self.constants]
        if len(set(names)) != len(names):
            raise TemplateError(f"{self.name}: constant names must be distinct, got {names}")
        clash = sorted(set(names) & set(params))
        if clash:
            raise TemplateError(f"{self.name}: constants {clash} have the names of parameters; rename them")

    def _checked_example(self, example) -> tuple:
        names = self.state()[0]
        n_in = 1 if self.shared_touchdown else len(self.legs)
        what = (f"{self.name}: example must be (state, input): {len(names)} state values "
                f"({', '.join(names)}) and {n_in} touchdown angle(s) [rad]")
        try:
            state, inp = example
            state = tuple(float(v) for v in state)
            inp = tuple(float(v) for v in inp)
        except (TypeError, ValueError):
            raise TemplateError(f"{what}, got {example!r}") from None
        if len(state) != len(names) or len(inp) != n_in or not all(
                math.isfinite(v) for v in state + inp):
            raise TemplateError(f"{what}, got {example!r}")
        return state, inp

    @property
    def is_general(self) -> bool:
        """Whether the stride is more than the default apex-to-apex stride (section, cycle, relabel,
        shared input): only then is the extra metadata written (the built-ins' modules stay as they are)."""
        return (self.section.kind != "apex" or self.cycle or self.relabel is not None
                or self.shared_touchdown)

    @property
    def end_leg(self) -> str | None:
        """The leg whose section event ends the stride: the section leg mapped back through relabel."""
        leg = self.section.leg
        if leg is None or self.relabel is None:
            return leg
        return next(a for a, b in self.relabel.items() if b == leg)

    @property
    def end_next_leg(self) -> str | None:
        """The leg that steps next at the end of the stride: ``next_leg`` mapped back through relabel."""
        leg = self.section.next_leg
        if leg is None or self.relabel is None:
            return leg
        return next(a for a, b in self.relabel.items() if b == leg)

    @property
    def section_event(self) -> str:
        """The name of the event that ends a stride (``apex``, ``right_vertical``, …)."""
        if self.section.kind == "apex":
            return "apex"
        return f"{self.end_leg}_{self.section.kind}" if self.end_leg else self.section.kind

    # -- derived ------------------------------------------------------------------
    @property
    def inputs(self) -> tuple:
        """The hip-torque Symbols, in leg order (INPUTS of the generated module)."""
        return tuple(leg.torque for leg in self.legs if leg.torque is not None)

    @property
    def model_params(self) -> tuple:
        """The parameter Symbols that are not hip torques (PARAMS of the generated module)."""
        taus = {t.name for t in self.inputs}
        return tuple(p.symbol for p in self.parameters if p.name not in taus)

    def patterns(self) -> list:
        """Every contact pattern, in reflected Gray-code order with leg i as bit i
        (one leg changes between neighbours: (0,0), (1,0), (1,1), (0,1))."""
        n = len(self.legs)
        out = []
        for k in range(2 ** n):
            g = k ^ (k >> 1)
            out.append(tuple((g >> i) & 1 for i in range(n)))
        return out

    def phase_name(self, pattern) -> str:
        if tuple(pattern) in self.phase_names:
            return self.phase_names[tuple(pattern)]
        on = [leg.name for leg, c in zip(self.legs, pattern) if c]
        n = len(self.legs)
        if not on:
            return "flight"
        if n == 1:
            return "stance"
        if len(on) == n == 2:
            return "double_stance"
        return "_".join(on) + "_stance"

    def phase_patterns(self) -> dict:
        """Contact pattern → phase name, for every pattern."""
        return {p: self.phase_name(p) for p in self.patterns()}

    def _leg_key(self, leg) -> str:
        return leg.name or "leg"

    def joint_coordinates(self, leg) -> tuple:
        if leg.joint is not None:
            return tuple(leg.joint)
        return tuple(self.cartesian[2:]) + (leg.angle, leg.length)

    def model(self) -> Model:
        """The derivation :class:`~stridemap.derive.core.Model` with its phase table: every
        contact pattern's phase in Cartesian coordinates, single stances also in joint space."""
        coords = list(self.cartesian)
        for leg in self.legs:
            for c in (leg.angle, leg.length):
                if c not in coords:
                    coords.append(c)
        legs = {}
        for leg in self.legs:
            legs[self._leg_key(leg)] = Leg(
                name=self._leg_key(leg), hip=leg.hip, length=leg.length,
                angle=leg.angle, gamma=leg.gamma, stiffness=leg.stiffness, toe_x=leg.toe_symbol,
                torque=leg.torque, rest_length=leg.rest_length, damping=leg.damping)
        table = {}
        for pattern in self.patterns():
            name = self.phase_name(pattern)
            stance = tuple(self._leg_key(leg) for leg, c in zip(self.legs, pattern) if c)
            cart = tuple(_symbol_name(c) for c in self.cartesian)
            if len(stance) == 1:
                (leg,) = [lg for lg, c in zip(self.legs, pattern) if c]
                table[(name, "joint")] = (stance, tuple(_symbol_name(c) for c in self.joint_coordinates(leg)))
            table[(name, "cartesian")] = (stance, cart)
        return Model(
            name=self.name, inertial=self.inertial, origin=self.origin, bodies=list(self.bodies),
            coordinates=coords, legs=legs, params=self.model_params,
            toes=tuple(leg.toe_symbol for leg in self.legs), inputs=self.inputs,
            gravity=self.gravity, damping=self.legs[0].damping, rest_length=self.legs[0].rest_length,
            cartesian=list(self.cartesian), phase_table=table)

    # -- metadata -------------------------------------------------------------------
    def state(self) -> tuple:
        """(section state names, their indices in [q; q̇]): q without x, then q̇ without ẏ (Eq. 3.19)
        at the flight apex; every rate at a ``vertical`` section."""
        q = [_symbol_name(c) for c in self.cartesian]
        nq = len(q)
        names, index = [], []
        for i, n in enumerate(q):
            if i != 0:
                names.append(n)
                index.append(i)
        if self.section.kind == "stance_apex":   # the toe offset x_toe − x_hip, slot 2 nq + leg
            legs = [leg.name for leg in self.legs]
            leg = self.section.leg
            names.append(f"{leg}_toe_offset" if leg else "toe_offset")
            index.append(2 * nq + legs.index(leg))
        for i, n in enumerate(q):
            if i != 1 or self.section.kind == "vertical":   # ẏ = 0 only at an apex
                names.append(f"{n}dot")
                index.append(nq + i)
        return tuple(names), tuple(index)

    def metadata(self) -> dict:
        """Everything the runtime reads (without the derived ``additive_legs`` and hips)."""
        names, index = self.state()
        taus = {t.name for t in self.inputs}
        return {
            "name": self.name,
            "title": self.title,
            "gait": self.gait,
            "legs": tuple(leg.name for leg in self.legs),
            "leg_suffix": tuple(leg.suffix for leg in self.legs),
            "state_names": names,
            "apex_index": index,
            "input_names": tuple(f"{leg.name}_touchdown_angle" if leg.name else "touchdown_angle"
                                 for leg in self.legs),
            "params": tuple(p.metadata() for p in self.parameters if p.name not in taus),
            "torques": tuple(p.metadata() for p in self.parameters if p.name in taus),
            "params_class": self.params_class,
            "damping": tuple(dict.fromkeys(leg.damping.name for leg in self.legs)),
            # per leg, in leg order, the parameters its declaration names (the actuated map reads these)
            "leg_damping": tuple(leg.damping.name for leg in self.legs),
            "leg_torque": tuple(None if leg.torque is None else leg.torque.name for leg in self.legs),
            "phases": self.phase_patterns(),
            "sequences": {k: tuple(v) for k, v in self.sequences.items()},
            "pitch_index": None if self.pitch is None else list(self.cartesian).index(self.pitch),
            # what a fixed-touchdown solve may pin: the energy or an apex state other than the
            # pitch angle (0 at a symmetric apex, Eq. 3.26)
            "pins": ("energy",) + tuple(n for n, i in zip(names, index)
                                        if self.pitch is None or i != list(self.cartesian).index(self.pitch)),
            "section": self.section.kind,
            "t_max": float(self.t_max),
        } | (self._general_metadata() if self.is_general else {}) | ({} if self.example is None else
             {"example": {"state": self.example[0], "input": self.example[1]}}) | self._declared_metadata()

    def _declared_metadata(self) -> dict:
        """The declared knowledge (written only where the template states it)."""
        out = {}
        if self.guess is not None:
            out["guess"] = self.guess
        if self.constants:
            out["constants"] = tuple(c.metadata() for c in self.constants)
        if self.pronk is not None:
            out["pronk"] = self.pronk.metadata()
        return out

    def _general_metadata(self) -> dict:
        """The general stride (written only when :attr:`is_general`)."""
        names = [leg.name for leg in self.legs]
        out = {"section": {"kind": self.section.kind, "leg": self.section.leg, "event": self.section_event,
                           "end_leg": self.end_leg}
               | ({} if self.section.next_leg is None else
                  {"next_leg": self.section.next_leg, "end_next_leg": self.end_next_leg}),
               "cycle": self.cycle,
               "relabel": None if self.relabel is None else tuple(names.index(self.relabel[n]) for n in names)}
        if self.shared_touchdown:
            out["input_names"] = ("touchdown_angle",)
            out["touchdown_inputs"] = (0,) * len(names)
        return out
