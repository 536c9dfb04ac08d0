"""Models: the generated equations of motion of each phase, joined by contact flags.

A :class:`Model` is read from a generated module (``stridemap derive`` / ``make derive``):
its ``TEMPLATE`` metadata gives the gait table, the parameter dataclass, the apex
coordinates of the return map, the legs' functions and the horizon — one description, no
hand-kept tables (:meth:`Model.from_module`). :func:`get_model` finds a model by registered
name (the built-in generated modules, then the ``stridemap.templates`` entry points of
installed packages) or by the path of a generated module or of a template file (derived on
the fly into the cache, needs the ``derive`` extra); :func:`available_models` lists them all.
A model builds CasADi expressions of

* the Cartesian accelerations of the active phase, Eq. (3.14):
  q̈ = M⁻¹ (E τ − V − F_u q̇ − F_el − G), selected by the legs' contact flags;
* each leg's length and angle (Eqs. 2.31, 2.36, 2.45) and hip height;
* the event indicators of Eqs. (2.10), (2.11), (2.48): touchdown
  ``y_hip − l0 cos γ_td``, lift-off ``l0 − l`` and apex ``ẏ``;
* the total energy.

What a template declares beyond its equations reaches the runtime the same way: a default
fixed-point guess (:attr:`Model.guess`), named constants with units and sources
(:attr:`Model.constants`, :class:`Constant`) and a pronk reduction to another template
(:attr:`Model.pronk`, :class:`Reduction`).

Example
-------
>>> from stridemap.core.model import get_model
>>> get_model("scout2").state_names
('y', 'theta', 'xdot', 'thetadot')
>>> get_model("scout2").constants["virtual_damping"].value      # Table 2.3: 2 x 45 N s/m
90.0
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import pkgutil
import sys
import threading
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from .gait import Gait, gait_of
from .params import params_class

__all__ = ["Model", "Constant", "Reduction", "get_model", "MODELS", "available_models", "load_module", "Shadow",
           "shadowing", "massive_model", "underivable"]

#: entry-point group through which installed packages register templates
ENTRY_POINT_GROUP = "stridemap.templates"


@dataclass(frozen=True)
class Constant:
    """A named constant a template declares (``stridemap.derive.Constant``, ``TEMPLATE["constants"]``).

    name; value (a float); unit (SI); source: where it is stated (e.g. ``"Table 2.3"``);
    description.
    """

    name: str
    value: float
    unit: str
    source: str
    description: str = ""


@dataclass(frozen=True)
class Reduction:
    """A template's declared pronk reduction (``stridemap.derive.Reduction``, ``TEMPLATE["pronk"]``).

    On the pronk subspace (pitch and pitch rate zero, every leg at one touchdown angle) the map
    of the declaring template equals the map of ``template`` (a registered name) at the
    parameters :meth:`params_of` builds: each of its parameters the value of one parameter of the
    declaring template, or the sum of several (``params``: name → tuple of names).
    """

    template: str
    params: tuple   # ((its parameter, (names of the declaring template's parameters, summed)), ...)

    def params_of(self, params) -> dict:
        """The reduced template's parameter values from the declaring template's ``params``
        (a sum is evaluated left to right: ``k_b + k_f``)."""
        out = {}
        for name, terms in self.params:
            v = getattr(params, terms[0])
            for t in terms[1:]:
                v = v + getattr(params, t)
            out[name] = v
        return out


@dataclass(frozen=True, eq=False)
class Model:
    """A legged template: generated equations + gait table + apex coordinates.

    Compared and hashed by identity: every cache keyed by a model (the CasADi Functions of
    :mod:`stridemap.core.returnmap`) belongs to this object, and :func:`get_model` returns one
    object per generated module content (:attr:`digest`).

    Attributes
    ----------
    name: model name (the template's).
    gait: the gait table (legs, phases, named sequences).
    params_type: parameter dataclass.
    state_names: apex state of the return map, in thesis order (Eq. 3.19).
    apex_index: where each apex state sits in the stacked vector ``[q; q̇]``.
    leg_suffix: suffix of the generated leg functions (``_back`` → ``leg_back``).
    hip_functions: generated hip-position function per leg (None: the hip is the point mass).
    additive_legs: the legs' generalised forces add in the Cartesian equations (M is the same
        constant matrix in every phase, Appendix A Eq. A3), so q̈ of any contact pattern is
        q̈_flight + Σ_i c_i (q̈_stance,i − q̈_flight); ``tests/core/test_model.py`` checks this
        against the generated phase equations. Cheaper than evaluating every phase.
    pitch_index: index of the pitch angle θ in q (None: no pitch); |θ| must stay below 90°.
    t_max: default integration horizon of one stride [s] (a stride without an apex by then fails).
    module: the generated module (None: ``stridemap._generated.<name>``).
    source: where the model came from (``built-in``, ``entry point …``, a path).
    damping: names of the leg-damping parameters (zeroed in the passive model).
    kind: ``"massless"`` (the thesis's legs, the phases' generated equations) or ``"massive"``
        (legs with mass: the generated mass matrix, contact Jacobians and impact maps of
        :mod:`stridemap.core.massive`), as the generated module's ``TEMPLATE["kind"]`` says. A
        massive template's section state is its ``state_names`` (``apex_index``: their places in
        [q; q̇]), its map inputs the flight servo's setpoints (:attr:`input_names`), and its
        :class:`~stridemap.core.returnmap.ReturnMap` integrates the hybrid system with impacts
        (:class:`~stridemap.core.massivemap.MassiveMap`).
    """

    name: str
    gait: Gait
    params_type: type
    state_names: tuple[str, ...]
    apex_index: tuple[int, ...]
    leg_suffix: tuple[str, ...]
    hip_functions: tuple[str | None, ...]
    additive_legs: bool = False
    pitch_index: int | None = None
    t_max: float = 2.0
    module: object = None
    source: str = "built-in"
    damping: tuple[str, ...] = ("b",)
    kind: str = "massless"

    @property
    def massive(self) -> bool:
        """The template's legs have mass (:attr:`kind` ``"massive"``)."""
        return self.kind == "massive"

    @cached_property
    def massive_model(self):
        """The :class:`~stridemap.core.massive.MassiveModel` of a massive template's generated module
        (its mass matrix, toes, impact maps, parameter vector); ValueError for massless legs."""
        if not self.massive:
            raise ValueError(f"model {self.name!r} has massless legs: it has no massive-leg runtime model")
        from .massive import MassiveModel   # (massive.py reads generated modules through this module)
        return MassiveModel(self.generated)

    @cached_property
    def generated(self):
        """The generated module (by default ``stridemap._generated.<name>``)."""
        if self.module is not None:
            return self.module
        return importlib.import_module(f"stridemap._generated.{self.name}")

    @classmethod
    def from_module(cls, module, source: str = "built-in") -> "Model":
        """The model a generated module describes (its ``TEMPLATE`` metadata)."""
        meta = getattr(module, "TEMPLATE", None)
        if not isinstance(meta, dict):
            raise ValueError(f"{getattr(module, '__file__', module)} is not a generated stridemap module "
                             f"(no TEMPLATE metadata); derive it again with `stridemap derive`")
        if meta.get("kind", "massless") == "massive":
            return cls._from_massive(module, meta, source)
        return cls(name=meta["name"], gait=gait_of(meta), params_type=params_class(meta),
                   state_names=tuple(meta["state_names"]), apex_index=tuple(meta["apex_index"]),
                   leg_suffix=tuple(meta["leg_suffix"]), hip_functions=tuple(meta["hip_functions"]),
                   additive_legs=bool(meta["additive_legs"]), pitch_index=meta["pitch_index"],
                   t_max=float(meta["t_max"]), module=module, source=source,
                   damping=tuple(meta["damping"]))

    @classmethod
    def _from_massive(cls, module, meta, source):
        """The model of a generated massive-leg module: the section state and its indices, the
        parameters (their dataclass named after the template), one phase per contact pattern
        (``flight``; ``stance``, or ``<leg>_stance`` joined for several legs)."""
        legs = tuple(leg["name"] for leg in meta["legs"])
        n = len(legs)
        phases = {}
        for k in range(2 ** n):
            pattern = tuple((k >> (n - 1 - i)) & 1 for i in range(n))
            on = [legs[i] for i in range(n) if pattern[i]]
            phases[pattern] = "flight" if not on else "_".join(filter(None, on + ["stance"]))
        gait = Gait(name=meta["gait"], legs=legs, phases=phases, sequences={})
        name = meta["name"]
        pmeta = {"name": name, "params": meta["params"],
                 "params_class": "".join(w.capitalize() for w in name.split("_")) + "Params"}
        return cls(name=name, gait=gait, params_type=params_class(pmeta), state_names=tuple(meta["state_names"]),
                   apex_index=tuple(meta["section_index"]), leg_suffix=tuple(leg["suffix"] for leg in meta["legs"]),
                   hip_functions=(None,) * n, additive_legs=False, pitch_index=meta.get("pitch_index"),
                   t_max=float(meta["t_max"]), module=module, source=source,
                   damping=tuple(leg["damping"] for leg in meta["legs"]), kind="massive")

    @cached_property
    def digest(self) -> str:
        """SHA-256 of the generated module's source (what the compiled code depends on)."""
        f = getattr(self.generated, "__file__", None)
        data = Path(f).read_bytes() if f else repr(sorted(vars(self.generated))).encode()
        return hashlib.sha256(data).hexdigest()

    @property
    def tag(self) -> str:
        """``<name>_<first 10 hex digits of the digest>``: the prefix of this model's CasADi
        Function names (two models called alike never share one)."""
        return f"{self.name}_{self.digest[:10]}"

    @property
    def metadata(self) -> dict:
        """The generated module's ``TEMPLATE`` metadata."""
        return self.generated.TEMPLATE

    @property
    def example(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The template's representative point ``(state, input)`` (``TEMPLATE["example"]``: a
        section state and the touchdown angles [rad] at the default parameters), or None when
        the template states none.

        >>> x, u = get_model("slip").example
        >>> x, np.rad2deg(u)
        (array([1., 5.]), array([25.]))
        """
        ex = self.metadata.get("example")
        if ex is None:
            return None
        return np.array(ex["state"], dtype=float), np.array(ex["input"], dtype=float)

    @property
    def guess(self) -> np.ndarray | None:
        """The template's declared default initial state of a fixed-touchdown solve
        (``TEMPLATE["guess"]``, SI units and radians), or None when it declares none.

        >>> y, theta, xdot, thetadot = get_model("scout2").guess      # the thesis's Fig. 3.10 guess
        >>> float(y), float(xdot), round(float(np.rad2deg(thetadot)), 6)
        (0.38, 1.4, 120.0)
        """
        g = self.metadata.get("guess")
        return None if g is None else np.array(g, dtype=float)

    @property
    def constants(self) -> dict:
        """The template's declared constants by name (:class:`Constant`; empty if it declares none).

        >>> c = get_model("scout2").constants["table_stiffness"]
        >>> c.value, c.unit, c.source
        (3520.0, 'N/m', 'Table 2.3')
        """
        return {e["name"]: Constant(**e) for e in self.metadata.get("constants", ())}

    @property
    def pronk(self) -> Reduction | None:
        """The template's declared pronk reduction (:class:`Reduction`), or None.

        >>> r = get_model("scout2").pronk
        >>> r.template, r.params_of(get_model("scout2").default_params())["k"]
        ('slip', 14080.0)
        """
        r = self.metadata.get("pronk")
        if r is None:
            return None
        return Reduction(template=r["template"], params=tuple((k, tuple(v)) for k, v in r["params"].items()))

    def describe(self) -> dict:
        """What ``stridemap models --json`` prints for this model."""
        meta = self.metadata
        if self.massive:
            return {"name": self.name, "title": meta.get("title", ""), "source": self.source, "kind": self.kind,
                    "states": list(self.state_names), "inputs": list(self.input_names),
                    "legs": list(self.gait.legs), "phases": sorted(set(self.gait.phases.values())),
                    "sequences": {}, "params": [{k: e[k] for k in ("name", "default", "unit", "range", "interval",
                                                                   "description")} for e in meta["params"]],
                    "pins": list(self.pins), "section": "apex", "t_max": self.t_max,
                    "neutral_angle": False, "symmetric_scheme": False}
        return {"name": self.name, "title": meta.get("title", ""), "source": self.source,
                "states": list(self.state_names), "inputs": list(self.input_names),
                "legs": list(self.gait.legs), "phases": sorted(set(self.gait.phases.values())),
                "sequences": {k: list(v) for k, v in self.gait.sequences.items()},
                "params": [{k: e[k] for k in ("name", "default", "unit", "range", "interval", "description")}
                           for e in (*meta["params"], *meta.get("torques", ()))],
                "pins": list(self.pins), "section": meta.get("section", "apex"), "t_max": self.t_max,
                "neutral_angle": self.has_neutral_angle, "symmetric_scheme": self.has_symmetric_scheme}

    @property
    def nq(self) -> int:
        if self.massive:
            return len(self.metadata["coordinates"])
        return len(self.generated.PHASES[self.gait.phase_of((0,) * self.nlegs)]["cartesian"])

    @property
    def nlegs(self) -> int:
        return len(self.gait.legs)

    @property
    def input_names(self) -> tuple[str, ...]:
        """Map inputs: the touchdown angle of each leg [rad] (one shared angle where the template
        says so, ``TEMPLATE["input_names"]``)."""
        names = self.metadata.get("input_names")
        if self.massive:   # the flight servo's setpoints
            return tuple(names)
        if names is not None and len(names) != self.nlegs:
            return tuple(names)
        return tuple(self.gait.event_name(i, "touchdown") + "_angle" for i in range(self.nlegs))

    @property
    def touchdown_inputs(self) -> tuple[int, ...]:
        """Per leg, the index of the map input that is its touchdown angle."""
        return tuple(self.metadata.get("touchdown_inputs", range(self.nlegs)))

    @property
    def general(self) -> bool:
        """The stride is more than apex to apex with one touchdown and lift-off per leg (a section
        other than the flight apex, legs that cycle back to swing, a relabelling at the end)."""
        return self.gait.general

    def section_toes(self, q, pv, x=None) -> list:
        """Toe position of each leg at the start of a stride from section state ``x``: the stance
        leg's x_toe = x_hip at vertical orientation, x_hip + its toe-offset state at a stance apex;
        0 for the others."""
        sec, nq = self.gait.section, self.nq
        out = []
        for i in range(self.nlegs):
            if sec.kind in ("vertical", "stance_apex") and i == sec.leg:
                off = 0
                if 2 * nq + i in self.apex_index:
                    off = x[self.apex_index.index(2 * nq + i)]
                out.append(self.hip(i, q, pv)[0] + off)
            else:
                out.append(0)
        return out

    @property
    def pitch_state(self) -> str | None:
        """The apex state that is the pitch angle (None without pitch)."""
        if self.pitch_index is None:
            return None
        return self.state_names[self.apex_index.index(self.pitch_index)]

    @property
    def pins(self) -> tuple[str, ...]:
        """What a fixed-touchdown solve may pin: the energy or an apex state other than the pitch
        angle (the pitch angle is 0 at a symmetric apex, Eq. 3.26, not a free family parameter);
        from the metadata (``TEMPLATE["pins"]``) where it states them."""
        meta = getattr(self.generated, "TEMPLATE", None) or {}
        if self.massive:   # the fixed-inputs scheme only: nothing to pin
            return ()
        if "pins" in meta:
            return tuple(meta["pins"])
        return ("energy",) + tuple(n for n in self.state_names if n != self.pitch_state)

    @property
    def has_neutral_angle(self) -> bool:
        """One leg, no pitch, apex section: the SLIP's neutral touchdown angle of Section 3.3 is defined."""
        return self.nlegs == 1 and self.pitch_index is None and not self.general and not self.massive

    @property
    def has_symmetric_scheme(self) -> bool:
        """Two legs on a pitching body: the symmetric scheme of Eqs. (4.1)-(4.4) applies."""
        return self.nlegs == 2 and self.pitch_index is not None and not self.massive

    @cached_property
    def apex_energy_casadi(self) -> ca.Function:
        """The CasADi Function ``(x, p) -> (E, ∇E)`` of :meth:`apex_energy` (SX, built once per model)."""
        nx, nl, nq = len(self.state_names), self.nlegs, self.nq
        x, pv = ca.SX.sym("x", nx), ca.SX.sym("p", self.n_param_vector)
        if self.massive:   # at the section: l = l0 and ẏ = l̇ = 0, the energies of the generated module
            mm = self.massive_model
            z = mm.section_to_qqd([x[i] for i in range(nx)], pv)
            E = mm.energies(ca.vertcat(*z[0:nq]), ca.vertcat(*z[nq:2 * nq]), pv)[2]
            return ca.Function(f"{self.tag}_apex_energy", [x, pv], [E, ca.gradient(E, x)])
        z = ca.vertcat(*self.apex_to_qqd([x[i] for i in range(nx)]))
        if self.general:   # the energy in the contact state at the section (stance springs included)
            toe = ca.vertcat(*self.section_toes(z[0:nq], pv, x))
            E = self.energy(z[0:nq], z[nq:2 * nq], toe, self.gait.section.start_pattern(nl), pv)
        else:
            E = self.energy(z[0:nq], z[nq:2 * nq], ca.SX.zeros(nl), (0,) * nl, pv)
        return ca.Function(f"{self.tag}_apex_energy", [x, pv], [E, ca.gradient(E, x)])

    def apex_energy(self, x, pv):
        """(E, ∇E) at an apex state x [SI] with parameter vector ``pv``: E of Eq. (4.9) and its
        exact gradient (CasADi), e.g. (m g, 0, m ẋ, I θ̇) for Scout II. At another section (a
        stance leg's vertical orientation) E includes the stance springs' energy."""
        E, g = self.apex_energy_casadi(x, pv)
        return float(E), np.asarray(g, float).ravel()

    def default_params(self):
        return self.params_type()

    def param_vector(self, params) -> list[float]:
        """Model parameters then inputs (torques), in the generated code's order."""
        if not isinstance(params, self.params_type):
            raise ValueError(f"model {self.name!r} needs {self.params_type.__name__}, got {type(params).__name__}")
        return params.vector(self.generated.PARAMS) + params.vector(self.torque_names)

    @property
    def torque_names(self) -> tuple[str, ...]:
        """The template's constant hip-torque parameters (the generated ``INPUTS``; none for massive
        legs, whose hip torques are the generated servo and stance laws)."""
        return tuple(getattr(self.generated, "INPUTS", ()))

    @property
    def n_param_vector(self) -> int:
        return len(self.generated.PARAMS) + len(self.torque_names)

    def split_param_vector(self, pv):
        n = len(self.generated.PARAMS)
        return pv[:n], pv[n:]

    def is_passive(self, params) -> bool:
        """True for the passive conservative model: no damping and no torques (Section 3.4)."""
        if self.massive:   # the impacts take energy at any parameters
            return False
        return all(getattr(params, n) == 0 for n in (*self.damping, *self.generated.INPUTS))

    def passive_vector(self, pv):
        """``pv`` with the damping and the torques replaced by structural zeros."""
        p, tau = self.split_param_vector(pv)
        names = self.generated.PARAMS
        return ca.vertcat(*[0 if n in self.damping else p[k] for k, n in enumerate(names)],
                          ca.SX.zeros(tau.numel()))

    def param(self, pv, name):
        """Entry ``name`` of a model parameter vector (symbolic or numeric)."""
        return pv[self.generated.PARAMS.index(name)]

    # -- dynamics -------------------------------------------------------------------
    def phase_function(self, phase: str, coords: str = "cartesian"):
        try:
            return self.generated.REGISTRY[(phase, coords)]
        except KeyError:
            valid = sorted(f"{p}/{c}" for p, c in self.generated.REGISTRY)
            raise ValueError(f"model {self.name!r} has no phase {phase!r} in {coords!r} coordinates; "
                             f"valid: {', '.join(valid)}") from None

    def accelerations(self, q, qd, toe, contact, pv, *, additive=None, ground=None):
        """q̈ of the phase selected by the symbolic 0/1 ``contact`` flags (Eq. 3.14).

        ``ground``: the height of the ground under each leg's toe [m] (default 0). A stance leg
        sees the body at y − h_i, since its force depends only on the hip relative to the toe
        and gravity is uniform; with several legs this needs :attr:`additive_legs` (each leg's
        force from its own single-stance phase); otherwise ``ground`` is not used.
        """
        p, tau = self.split_param_vector(pv)

        def on(i):  # q seen from the ground under leg i
            if ground is None:
                return q
            return ca.vertcat(q[0], q[1] - ground[i], q[2:]) if q.numel() > 2 else ca.vertcat(q[0], q[1] - ground[i])

        def qdd(pattern, qq):
            return self.phase_function(self.gait.phase_of(pattern))(qq, qd, toe, p, tau)["qdd"]

        if self.additive_legs if additive is None else additive:
            flight = qdd((0,) * self.nlegs, q)
            out = flight
            for i in range(self.nlegs):
                single = qdd(tuple(int(j == i) for j in range(self.nlegs)), on(i))
                out = out + ca.if_else(contact[i], single - flight, ca.SX.zeros(flight.shape))
            return out
        # a phase with one leg in contact sees the body over that leg's ground; phases with
        # several legs in contact: flat ground only (ReturnMap refuses ground heights then,
        # see supports_terrain)
        out = None
        for pattern, phase in sorted(self.gait.phases.items()):
            qq = on(pattern.index(1)) if sum(pattern) == 1 else q
            qdd = self.phase_function(phase)(qq, qd, toe, p, tau)["qdd"]
            if out is None:
                out = qdd
                continue
            cond = 1
            for c, flag in zip(contact, pattern):
                cond = ca.logic_and(cond, c == flag)
            out = ca.if_else(cond, qdd, out)
        return out

    @property
    def supports_terrain(self) -> bool:
        """Whether each leg may stand on its own ground height (one leg, or additive leg forces)."""
        return self.nlegs == 1 or self.additive_legs

    def check_terrain(self):
        if not self.supports_terrain:
            raise ValueError(f"model {self.name!r}: per-leg ground heights need one leg or additive leg "
                             f"forces (Model.additive_legs); this model's phases couple its legs")

    def energy(self, q, qd, toe, contact_pattern, pv):
        """Total energy in the phase of a fixed (numeric) contact pattern."""
        p, tau = self.split_param_vector(pv)
        phase = self.gait.phase_of(contact_pattern)
        return self.phase_function(phase)(q, qd, toe, p, tau)["energy"]

    # -- legs and events ------------------------------------------------------------
    def leg(self, i, q, qd, toe, pv):
        """(l, γ, l̇, γ̇) of leg i (Eqs. 2.31-2.32, 2.36, 2.45-2.46)."""
        p, _ = self.split_param_vector(pv)
        return getattr(self.generated, "leg" + self.leg_suffix[i])(q, qd, toe, p)

    def hip(self, i, q, pv):
        """Hip position (x, y) of leg i."""
        fn = self.hip_functions[i]
        if fn is None:
            return q[0], q[1]
        p, _ = self.split_param_vector(pv)
        return getattr(self.generated, fn)(q, p)

    def touchdown_indicator(self, i, q, pv, gamma):
        """Hip height minus l0 cos γ_td, Eqs. (2.10), (2.48a-b): > 0 before touchdown."""
        p, _ = self.split_param_vector(pv)
        return getattr(self.generated, "touchdown" + self.leg_suffix[i])(q, p, gamma)

    def liftoff_indicator(self, i, q, toe, pv):
        """l0 − l, Eqs. (2.11), (2.48c-d): > 0 while the leg is compressed."""
        p, _ = self.split_param_vector(pv)
        return getattr(self.generated, "liftoff" + self.leg_suffix[i])(q, toe, p)

    def apex_to_qqd(self, x):
        """Apex state → (q, q̇) with x = 0 and ẏ = 0 (a toe-offset state, slot ≥ 2 nq, is not in it)."""
        full = [0] * (2 * self.nq)
        for k, idx in enumerate(self.apex_index):
            if idx < 2 * self.nq:
                full[idx] = x[k]
        return full


_LOCK = threading.RLock()
_BY_DIGEST: dict = {}


def _register(module, source) -> Model:
    """One Model per generated module content (thread-safe)."""
    model = Model.from_module(module, source)
    with _LOCK:
        return _BY_DIGEST.setdefault(model.digest, model)


def _builtins() -> dict:
    import stridemap._generated as pkg
    out = {}
    for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{pkg.__name__}.{info.name}")
        if isinstance(getattr(mod, "TEMPLATE", None), dict):
            m = _register(mod, "built-in")
            out[m.name] = m
    return dict(sorted(out.items(), key=lambda kv: (kv[1].nlegs, kv[0])))


#: the built-in models (the generated modules shipped as ``stridemap._generated``), by name,
#: simplest first (fewest legs, then name)
MODELS = _builtins()


def load_module(path) -> object:
    """Import a generated module from a file path (under a name unique to its content)."""
    path = Path(path)
    data = path.read_bytes()
    modname = f"stridemap._user.{path.stem}_{hashlib.sha256(data).hexdigest()[:16]}"
    with _LOCK:
        if modname in sys.modules:
            return sys.modules[modname]
        spec = importlib.util.spec_from_file_location(modname, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        sys.modules[modname] = mod
        return mod


def _cache_dir() -> Path:
    return Path(os.environ.get("STRIDEMAP_CACHE") or Path.home() / ".cache" / "stridemap") / "templates"


def massive_model(name_or_path):
    """The :class:`~stridemap.core.massive.MassiveModel` of a template with massive legs: a
    registered name or path (as :func:`get_model` takes it), a :class:`Model`, or a MassiveModel.

    >>> massive_model("massive_hopper").nlegs
    1
    """
    from .massive import MassiveModel   # (massive.py reads generated modules; it imports nothing of this one)
    if isinstance(name_or_path, MassiveModel):
        return name_or_path
    model = get_model(name_or_path)
    if not model.massive:
        raise ValueError(f"{model.name!r} is not a template with massive legs")
    return model.massive_model


def underivable(path, exc) -> str:
    """The one-line message for a template file whose derivation failed a consistency check.

    ``exc`` is the :class:`~stridemap.derive.DerivationError` (its text names the template and
    phase; the message adds the file and what usually causes it: a parameter used in two roles,
    gravity, stiffness or damping given the symbol of another quantity, or a leg whose angle or
    length is one of the bodies' coordinates) or the ValueError of an incomplete mechanics object
    (a point without a velocity).

    >>> underivable("my_slip.py", RuntimeError("my_slip/stance: equations not linear in m")).split(". ")[0]
    'my_slip.py: cannot derive the template: my_slip/stance: equations not linear in m'
    """
    text = " ".join(str(exc).split()).rstrip(".")
    if not isinstance(exc, RuntimeError):     # sympy.physics.mechanics refusing an incomplete object
        return (f"{path}: cannot derive the template: {text}. Complete the mechanics objects the template "
                f"builds (e.g. each point's velocity: P.set_vel(N, P.pos_from(O).dt(N)))")
    return (f"{path}: cannot derive the template: {text}. Check that gravity, each leg's stiffness and "
            f"damping are distinct parameter symbols meaning what they say, and that each leg's angle "
            f"and length are its own symbols, not coordinates of a body")


def _from_path(path: Path, source: str | None = None) -> Model:
    """A model from a generated module or a template file (derived once into the cache)."""
    text = path.read_text(errors="replace")
    source = source or str(path.resolve())
    if "\nTEMPLATE = {" in text:
        return _register(load_module(path), source)
    h = hashlib.sha256(path.read_bytes())
    for f in sorted((Path(__file__).parents[1] / "derive").glob("*.py")):  # the generator's own code
        h.update(f.read_bytes())
    out = _cache_dir() / f"{path.stem}_{h.hexdigest()[:16]}"
    done = out / "DONE"
    with _LOCK:
        if not done.exists():
            try:
                from ..derive import DerivationError, TemplateError, build, load_template
            except ImportError as exc:
                raise ValueError(f"{path} is a template file; deriving it needs sympy: "
                                 f"pip install 'stridemap[derive]' (or derive it elsewhere with "
                                 f"`stridemap derive` and pass the generated module)") from exc
            tpl = load_template(path)
            try:
                build(tpl, out, log=lambda *a: None)
            except TemplateError:
                raise
            except (DerivationError, ValueError) as exc:   # a derivation check, or sympy refusing the mechanics
                raise ValueError(underivable(path, exc)) from None
            done.write_text(tpl.name + "\n")
        name = done.read_text().strip()
    return _register(load_module(out / f"{name}.py"), source)


def _entry_points() -> dict:
    from importlib.metadata import entry_points
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def _entry_point_origin(ep) -> str:
    """``entry point NAME = VALUE of distribution DIST VERSION`` (the distribution when known), for
    messages about an entry point of the ``stridemap.templates`` group."""
    dist = getattr(ep, "dist", None)
    meta = getattr(dist, "metadata", None)
    name = meta["Name"] if meta is not None and meta["Name"] else None
    of = f" of distribution {name} {dist.version}" if name else " (distribution unknown)"
    return f"entry point {ep.name} = {ep.value}{of}"


def _from_entry_point(ep) -> Model:
    try:
        obj = ep.load()
    except Exception as exc:  # a missing module, an import that raises, a missing attribute
        raise ValueError(f"{_entry_point_origin(ep)} cannot be loaded: {type(exc).__name__}: {exc}") from exc
    source = f"entry point {ep.value}"
    if isinstance(obj, (str, os.PathLike)):
        return _from_path(Path(obj), source)
    if isinstance(getattr(obj, "TEMPLATE", None), dict):
        return _register(obj, source)
    f = getattr(obj, "__file__", None)
    if f:
        return _from_path(Path(f), source)
    raise ValueError(f"entry point {ep.name} = {ep.value} is neither a generated module, a template module "
                     f"nor a path")


def available_models(errors: list | None = None) -> dict:
    """Every registered model by name: the built-ins, then the entry points of installed packages
    (a built-in name wins). With ``errors`` (a list), an entry point that fails to load is
    appended to it as (name, message) and skipped; without, its error propagates."""
    out = dict(MODELS)
    for name, ep in sorted(_entry_points().items()):
        if name in out:
            continue
        try:
            out[name] = _from_entry_point(ep)
        except Exception as exc:  # a broken third-party package must not hide the others
            if errors is None:
                raise
            errors.append((name, str(exc) if type(exc) is ValueError else f"{type(exc).__name__}: {exc}"))
    return out


@dataclass(frozen=True)
class Shadow:
    """A template found at run time under a built-in's name, which the registry does not use under it.

    name: the built-in name it takes; source: where it comes from (``entry point pkg.module``);
    reason: what happens instead and what to change.
    """

    name: str
    source: str
    reason: str


def shadowing(models: dict | None = None) -> tuple[Shadow, ...]:
    """The templates that would shadow a built-in, which the registry refuses (a built-in name always
    means the built-in: :func:`get_model` returns it): an installed package's entry point registered
    under a built-in's name (never loaded), and a model of ``models`` (default: none; e.g. the dict
    :func:`available_models` returns) whose generated module calls itself like a built-in but is
    not it (it stays available under its registered name and by path). ``stridemap models`` lists them.

    >>> shadowing()
    ()
    """
    out = [Shadow(name, f"entry point {ep.value}", f"an entry point may not take the built-in name {name!r}; "
                  f"the built-in is used (rename the entry point)")
           for name, ep in sorted(_entry_points().items()) if name in MODELS]
    for key, m in (models or {}).items():
        if m.name in MODELS and m is not MODELS[m.name] and key != m.name:
            out.append(Shadow(m.name, m.source, f"registered as {key!r}, its generated module is named like the "
                                                f"built-in {m.name!r}; {m.name!r} is the built-in (derive it again "
                                                f"under another --name)"))
    return tuple(out)


def _looks_like_path(name: str) -> bool:
    return name.endswith(".py") or os.sep in name or "/" in name


def get_model(name) -> Model:
    """The model ``name``: a registered name (built-in or entry point), or the path of a
    generated module or of a template file (``.py``); a :class:`Model` is returned as is."""
    if isinstance(name, Model):
        return name
    if isinstance(name, os.PathLike):
        name = os.fspath(name)
    if isinstance(name, str):
        if name in MODELS:
            return MODELS[name]
        if os.path.isdir(name):
            raise ValueError(f"model {name!r} is a directory; give a template file or a generated module "
                             f"(a .py file) in it, or a registered name (stridemap models)")
        if _looks_like_path(name):
            path = Path(name)
            if not path.is_file():
                raise ValueError(f"model file {name!r} does not exist")
            return _from_path(path)
        eps = _entry_points()
        if name in eps:
            return _from_entry_point(eps[name])
        valid = ", ".join([*MODELS, *sorted(n for n in eps if n not in MODELS)])
        raise ValueError(f"unknown model {name!r}; valid models: {valid} (or the path of a template file "
                         f"or of a generated module)")
    raise ValueError(f"unknown model {name!r}; valid models: {', '.join(MODELS)}")
