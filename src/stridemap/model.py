"""Models: the generated equations of motion of each phase, joined by contact flags.

A :class:`Model` binds a generated module (``generated/<name>.py``, written by
``make derive``) to its gait table, its parameter dataclass and the apex
coordinates of its return map. It builds CasADi expressions of

* the Cartesian accelerations of the active phase, Eq. (3.14):
  q̈ = M⁻¹ (E τ − V − F_u q̇ − F_el − G), selected by the legs' contact flags;
* each leg's length and angle (Eqs. 2.31, 2.36, 2.45) and hip height;
* the event indicators of Eqs. (2.10), (2.11), (2.48): touchdown
  ``y_hip − l0 cos γ_td``, lift-off ``l0 − l`` and apex ``ẏ``;
* the total energy.

Example
-------
>>> from stridemap.model import get_model
>>> get_model("scout2").state_names
('y', 'theta', 'xdot', 'thetadot')
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from .gait import SCOUT2_BOUND, SLIP_HOP, Gait
from .params import Scout2Params, SlipParams

__all__ = ["Model", "get_model", "MODELS"]


@dataclass(frozen=True)
class Model:
    """A legged template: generated equations + gait table + apex coordinates.

    Attributes
    ----------
    name: model name (``slip`` or ``scout2``).
    gait: the gait table (legs, phases, named sequences).
    params_type: parameter dataclass.
    state_names: apex state of the return map, in thesis order (Eq. 3.19).
    apex_index: where each apex state sits in the stacked vector ``[q; q̇]``.
    leg_suffix: suffix of the generated leg functions (``_back`` → ``leg_back``).
    hip_functions: generated hip-position function per leg (None: the hip is the point mass).
    additive_legs: the legs' generalised forces add in the Cartesian equations (M is the same
        constant matrix in every phase, Appendix A Eq. A3), so q̈ of any contact pattern is
        q̈_flight + Σ_i c_i (q̈_stance,i − q̈_flight); ``tests/test_model.py`` checks this
        against the generated phase equations. Cheaper than evaluating every phase.
    pitch_index: index of the pitch angle θ in q (None: no pitch); |θ| must stay below 90°.
    t_max: default integration horizon of one stride [s] (a stride without an apex by then fails).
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

    @cached_property
    def generated(self):
        """The generated module ``stridemap._generated.<name>``."""
        return importlib.import_module(f"stridemap._generated.{self.name}")

    @property
    def nq(self) -> int:
        return len(self.generated.PHASES[self.gait.phase_of((0,) * self.nlegs)]["cartesian"])

    @property
    def nlegs(self) -> int:
        return len(self.gait.legs)

    @property
    def input_names(self) -> tuple[str, ...]:
        """Map inputs: the touchdown angle of each leg [rad]."""
        return tuple(self.gait.event_name(i, "touchdown") + "_angle" for i in range(self.nlegs))

    @property
    def pitch_state(self) -> str | None:
        """The apex state that is the pitch angle (None without pitch)."""
        if self.pitch_index is None:
            return None
        return self.state_names[self.apex_index.index(self.pitch_index)]

    @property
    def pins(self) -> tuple[str, ...]:
        """What a fixed-touchdown solve may pin: the energy or an apex state other than the pitch
        angle (the pitch angle is 0 at a symmetric apex, Eq. 3.26, not a free family parameter)."""
        return ("energy",) + tuple(n for n in self.state_names if n != self.pitch_state)

    @property
    def has_neutral_angle(self) -> bool:
        """One leg, no pitch: the SLIP's neutral touchdown angle of Section 3.3 is defined."""
        return self.nlegs == 1 and self.pitch_index is None

    @property
    def has_symmetric_scheme(self) -> bool:
        """Two legs on a pitching body: the symmetric scheme of Eqs. (4.1)-(4.4) applies."""
        return self.nlegs == 2 and self.pitch_index is not None

    @cached_property
    def _apex_energy(self):
        nx, nl, nq = len(self.state_names), self.nlegs, self.nq
        x, pv = ca.SX.sym("x", nx), ca.SX.sym("p", self.n_param_vector)
        z = ca.vertcat(*self.apex_to_qqd([x[i] for i in range(nx)]))
        E = self.energy(z[0:nq], z[nq:2 * nq], ca.SX.zeros(nl), (0,) * nl, pv)
        return ca.Function(f"{self.name}_apex_energy", [x, pv], [E, ca.gradient(E, x)])

    def apex_energy(self, x, pv):
        """(E, ∇E) at an apex state x [SI] with parameter vector ``pv``: E of Eq. (4.9) and its
        exact gradient (CasADi), e.g. (m g, 0, m ẋ, I θ̇) for Scout II."""
        E, g = self._apex_energy(x, pv)
        return float(E), np.asarray(g, float).ravel()

    def default_params(self):
        return self.params_type()

    def param_vector(self, params) -> list[float]:
        """Model parameters then inputs (torques), in the generated code's order."""
        if not isinstance(params, self.params_type):
            raise ValueError(f"model {self.name!r} needs {self.params_type.__name__}, got {type(params).__name__}")
        return params.vector(self.generated.PARAMS) + params.vector(self.generated.INPUTS)

    @property
    def n_param_vector(self) -> int:
        return len(self.generated.PARAMS) + len(self.generated.INPUTS)

    def split_param_vector(self, pv):
        n = len(self.generated.PARAMS)
        return pv[:n], pv[n:]

    def is_passive(self, params) -> bool:
        """True for the passive conservative model: no damping and no torques (Section 3.4)."""
        return params.b == 0 and all(getattr(params, n) == 0 for n in self.generated.INPUTS)

    def passive_vector(self, pv):
        """``pv`` with the damping and the torques replaced by structural zeros."""
        p, tau = self.split_param_vector(pv)
        names = self.generated.PARAMS
        return ca.vertcat(*[0 if n == "b" else p[k] for k, n in enumerate(names)], ca.SX.zeros(tau.numel()))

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
        """Apex state → (q, q̇) with x = 0 and ẏ = 0."""
        full = [0] * (2 * self.nq)
        for k, idx in enumerate(self.apex_index):
            full[idx] = x[k]
        return full


MODELS = {
    "slip": Model(
        name="slip", gait=SLIP_HOP, params_type=SlipParams,
        state_names=("y", "xdot"), apex_index=(1, 2),
        leg_suffix=("",), hip_functions=(None,), additive_legs=True, t_max=4.0),
    "scout2": Model(
        name="scout2", gait=SCOUT2_BOUND, params_type=Scout2Params,
        state_names=("y", "theta", "xdot", "thetadot"), apex_index=(1, 2, 3, 5),
        leg_suffix=("_back", "_front"), hip_functions=("hip_back", "hip_front"), additive_legs=True,
        pitch_index=2, t_max=2.0),
}


def get_model(name: str) -> Model:
    """The model called ``name`` (``slip`` or ``scout2``)."""
    try:
        return MODELS[name]
    except (KeyError, TypeError):   # TypeError: an unhashable name such as a list
        raise ValueError(f"unknown model {name!r}; valid models: {', '.join(MODELS)}") from None
