"""The template vocabulary for legs with mass: :class:`MassiveLeg` and :class:`MassiveTemplate`.

A massless :class:`~stridemap.derive.template.SpringLeg` has no dynamics of its own: it is held
at its touchdown angle in flight and its length is fixed by the body in stance. A leg with mass
(the Working Model replica of thesis §2.7, Fig. 2.14, whose legs the thesis names as the next
model to study, §5.1) is two bodies:

* the **upper part**, rotating with the hip: mass m_u, inertia I_u about its own centre of
  mass, which lies a distance r_u from the hip along the leg, P_u = H + r_u e;
* the **lower part**, sliding in the upper part along e: mass m_f, inertia I_f, centre of mass
  a distance c_f from the toe, P_f = H + (l − c_f) e;

with e = (sin γ, −cos γ) the unit vector hip → toe (γ the absolute leg angle from the vertical,
positive with the toe ahead of the hip) and l the leg length, a generalized coordinate. Both
parts turn with γ̇, so the leg's kinetic energy is
½ m_u |Ṗ_u|² + ½ m_f |Ṗ_f|² + ½ (I_u + I_f) γ̇². Between the parts act the spring
V_s = ½ k (l0 − l)² and the damper −b l̇ (dissipation ½ b l̇²); a mechanical stop keeps
l ≤ l0. The hip torque τ acts on the leg's hip angle coordinate (power τ φ̇): a law of the
state, the parameters and the map's input setpoints in flight (e.g. a PD servo on γ, whose
setpoint is the map's input: the touchdown angle is then a result), and another in stance.

A :class:`MassiveTemplate` collects the bodies (``sympy.physics.mechanics``), the generalized
coordinates (x, y first), the legs, the parameters and the input setpoints;
:func:`stridemap.derive.constrained.derive_constrained` derives its mass matrix, forces,
contact Jacobians and impact maps, and :func:`stridemap.derive.massivegen.build_massive`
(``stridemap derive``, like any template file) writes the generated module.

Massless legs are not affected: a template with :class:`SpringLeg` legs is a
:class:`~stridemap.derive.template.Template` as before.

Example
-------
>>> import sympy as sp
>>> from sympy.physics.mechanics import Point, ReferenceFrame, dynamicsymbols
>>> x, y, phi, l = dynamicsymbols("x y phi l")
>>> N, O = ReferenceFrame("N"), Point("O")
>>> hip = O.locatenew("H", x * N.x + y * N.y)
>>> mu, Iu, ru, mf, If, cf, k, b, l0, kp, kd, g_ref = sp.symbols("mu Iu ru mf If cf k b l0 kp kd gamma_ref")
>>> leg = MassiveLeg("", hip=hip, length=l, angle=phi, upper_mass=mu, upper_inertia=Iu, upper_com=ru,
...                  lower_mass=mf, lower_inertia=If, lower_com=cf, stiffness=k, damping=b, rest_length=l0,
...                  flight_torque=kp * (g_ref - phi) - kd * phi.diff(dynamicsymbols._t))
>>> leg.gamma == phi, leg.label, leg.suffix
(True, 'the leg', '')
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import sympy as sp
from sympy.physics.mechanics import Point, ReferenceFrame

from .template import Parameter, TemplateError

__all__ = ["MassiveLeg", "MassiveTemplate", "SetPoint"]


def _name(s) -> str:
    if isinstance(s, sp.Symbol):
        return s.name
    if isinstance(s, sp.Function) or hasattr(getattr(s, "func", None), "__name__"):
        return s.func.__name__
    raise TemplateError(f"expected a sympy Symbol or dynamicsymbol, got {s!r}")


@dataclass
class MassiveLeg:
    """A prismatic spring leg with mass: upper part on the hip, lower part sliding, stop at l0.

    name: the leg's name in event names (``""`` for the single leg of a one-legged template).
    hip: the hip Point (a point of a body of the template).
    length, angle: dynamicsymbols of the leg length l (a coordinate) and of the hip angle the
        torque acts on (a coordinate; φ relative to a torso, or γ itself).
    gamma: the absolute leg angle γ as an expression of the coordinates (default ``angle``).
    upper_mass, upper_inertia, upper_com: m_u, I_u (about the part's own centre of mass) and r_u,
        the distance of its centre of mass from the hip along the leg.
    lower_mass, lower_inertia, lower_com: m_f, I_f and c_f, the distance of its centre of mass
        from the toe (P_f = H + (l − c_f) e).
    stiffness, damping, rest_length: k, b, l0 of the spring and damper between the parts; the
        stop is at l = l0 (no preload: V_s = ½ k (l0 − l)²).
    flight_torque, stance_torque: the hip torque τ in flight and in stance, expressions of the
        coordinates, their rates (``q.diff(t)``), the parameters and the setpoints (default 0).
    label: how the generated docstrings name the leg; toe: the Symbol of the toe's ground
        position (default ``x_toe`` / ``x_toe_<name>``).
    """

    name: str
    hip: Point
    length: sp.Expr
    angle: sp.Expr
    upper_mass: sp.Symbol
    upper_inertia: sp.Symbol
    upper_com: sp.Symbol
    lower_mass: sp.Symbol
    lower_inertia: sp.Symbol
    lower_com: sp.Symbol
    stiffness: sp.Symbol
    damping: sp.Symbol
    rest_length: sp.Symbol
    gamma: sp.Expr | None = None
    flight_torque: sp.Expr = sp.S.Zero
    stance_torque: sp.Expr = sp.S.Zero
    label: str | None = None
    toe: sp.Symbol | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or (self.name and not self.name.isidentifier()):
            raise TemplateError(f"leg name must be '' or a Python identifier, got {self.name!r}")
        if not isinstance(self.hip, Point):
            raise TemplateError(f"leg {self.name!r}: hip must be a sympy.physics.mechanics Point, got {self.hip!r}")
        if self.gamma is None:
            self.gamma = self.angle
        self.flight_torque = sp.sympify(self.flight_torque)
        self.stance_torque = sp.sympify(self.stance_torque)
        if self.label is None:
            self.label = f"the {self.name} leg" if self.name else "the leg"

    @property
    def suffix(self) -> str:
        """Suffix of the generated per-leg functions and events (``_back``; ``""`` unnamed)."""
        return f"_{self.name}" if self.name else ""

    @property
    def toe_symbol(self) -> sp.Symbol:
        """The toe's ground position x_toe (default ``x_toe_<name>``)."""
        return self.toe if self.toe is not None else sp.Symbol(f"x_toe{self.suffix}")

    def leg_parameters(self) -> tuple:
        """The Symbols of the leg's own constants (masses, inertias, centres of mass, k, b, l0)."""
        return (self.upper_mass, self.upper_inertia, self.upper_com, self.lower_mass, self.lower_inertia,
                self.lower_com, self.stiffness, self.damping, self.rest_length)


@dataclass
class SetPoint:
    """An input of the map: a setpoint the legs' torque laws read (e.g. the servo's γ_ref).

    >>> SetPoint("gamma_ref", "rad", "flight servo's absolute leg angle").name
    'gamma_ref'
    """

    symbol: sp.Symbol | str
    unit: str
    description: str = ""

    def __post_init__(self):
        if isinstance(self.symbol, str):
            self.symbol = sp.Symbol(self.symbol)

    @property
    def name(self) -> str:
        return self.symbol.name

    def metadata(self) -> dict:
        return {"name": self.name, "unit": self.unit, "description": self.description}


@dataclass
class MassiveTemplate:
    """A planar template whose legs have mass (:class:`MassiveLeg`): bodies, coordinates, legs.

    name, title, reference: as for :class:`~stridemap.derive.template.Template`.
    inertial, origin: the inertial frame (y up) and its origin Point.
    bodies: the template's own rigid bodies and particles (the torso); the legs' parts are added.
    coordinates: the generalized coordinates q (dynamicsymbols), x and y of the body first; each
        leg's ``angle`` and ``length`` among them.
    legs: the :class:`MassiveLeg` legs; parameters: every :class:`Parameter`; setpoints: the map's
        inputs (:class:`SetPoint`), in order.
    gravity: the Symbol of g (along −y on every body); pitch: the torso's pitch coordinate or None.
    t_max: the horizon of one stride [s]; example: ((section state), (inputs)) of a stride that
        runs, for the documentation and tests.
    liftoff: what ends a stance whose normal force λ_y falls to zero before the stop:
        ``"release"`` (the toe leaves the ground, both its forces released: free flight) or
        ``"slide"`` (the toe's tangential force is released first: it slides on the ground, the
        normal force of the sliding contact holding it down, until that force falls to zero too
        (free flight) or the lower leg reaches its stop; :mod:`stridemap.core.massive`).

    The Poincaré section is the flight apex with the legs locked at the stop: the section state
    is q without x and without the leg lengths (l = l0), then q̇ without ẏ (= 0 at the apex) and
    without l̇ (= 0 at the stop).
    """

    name: str
    title: str
    reference: str
    inertial: ReferenceFrame
    origin: Point
    bodies: list
    coordinates: list
    legs: list
    parameters: list
    setpoints: list
    gravity: sp.Symbol
    pitch: sp.Expr | None = None
    t_max: float = 4.0
    example: tuple | None = None
    gait: str = "hop"
    liftoff: str = "release"
    kind: str = field(default="massive", init=False)
    #: where the template was written (none: the output checks name the template file by its name)
    site: object = field(default=None, init=False)

    def __post_init__(self):
        if not (isinstance(self.name, str) and self.name.isidentifier()):
            raise TemplateError(f"template name must be a Python identifier, got {self.name!r}")
        if self.liftoff not in ("release", "slide"):
            raise TemplateError(f"{self.name}: liftoff must be 'release' or 'slide', got {self.liftoff!r}")
        if not self.legs or not all(isinstance(leg, MassiveLeg) for leg in self.legs):
            raise TemplateError(f"{self.name}: a MassiveTemplate needs one MassiveLeg at least")
        if not all(isinstance(p, Parameter) for p in self.parameters):
            raise TemplateError(f"{self.name}: parameters must be Parameter objects")
        self.setpoints = [s if isinstance(s, SetPoint) else SetPoint(s, "") for s in self.setpoints]
        q = [_name(c) for c in self.coordinates]
        if len(q) < 3 or q[:2] != ["x", "y"]:
            raise TemplateError(f"{self.name}: coordinates start with x, y (the body's position), got {q}")
        if len(set(q)) != len(q):
            raise TemplateError(f"{self.name}: coordinates must be distinct, got {q}")
        for leg in self.legs:
            for what in ("angle", "length"):
                if getattr(leg, what) not in self.coordinates:
                    raise TemplateError(f"{self.name}: the {what} of {leg.label} must be one of the coordinates")
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise TemplateError(f"{self.name}: parameter names must be distinct, got {names}")
        known = set(self.parameters_symbols) | {s.symbol for s in self.setpoints}
        for leg in self.legs:
            missing = sorted(s.name for s in leg.leg_parameters() if s not in known)
            if missing:
                raise TemplateError(f"{self.name}: {leg.label} uses {missing}, which are not parameters")
        if self.example is not None:
            state, inp = self.example
            state, inp = tuple(float(v) for v in state), tuple(float(v) for v in inp)
            if len(state) != len(self.state()[0]) or len(inp) != len(self.setpoints) or not all(
                    math.isfinite(v) for v in state + inp):
                raise TemplateError(f"{self.name}: example must be (state {self.state()[0]}, inputs "
                                    f"{[s.name for s in self.setpoints]})")
            self.example = (state, inp)

    def location(self, key=None) -> str:
        """Where ``key`` is written, for messages (the template's name: no line is recorded)."""
        return f"the template {self.name!r}"

    @property
    def parameters_symbols(self) -> tuple:
        return tuple(p.symbol for p in self.parameters)

    def coordinate_names(self) -> tuple:
        return tuple(_name(c) for c in self.coordinates)

    def state(self) -> tuple:
        """(section state names, their indices in [q; q̇]): q without x and the leg lengths, then
        q̇ without ẏ and the leg length rates (the flight apex with every leg at its stop).

        >>> # the massive hopper: q = (x, y, theta, phi, l)
        >>> # -> ('y', 'theta', 'phi', 'xdot', 'thetadot', 'phidot'), (1, 2, 3, 5, 7, 8)
        """
        q = self.coordinate_names()
        n = len(q)
        lengths = {_name(leg.length) for leg in self.legs}
        names, index = [], []
        for i, c in enumerate(q):
            if i != 0 and c not in lengths:
                names.append(c)
                index.append(i)
        for i, c in enumerate(q):
            if i != 1 and c not in lengths:
                names.append(f"{c}dot")
                index.append(n + i)
        return tuple(names), tuple(index)
