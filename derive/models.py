"""The two templates of the thesis as mechanics models, and their phases.

* SLIP (thesis Sec. 2.4, Fig. 2.5): a point mass m on a massless spring leg
  of rest length l0 and stiffness k, pinned at the toe x_toe during stance.
  Leg damping Delta = 1/2 b ldot^2 is included as a symbol (b = 0 is the
  thesis model); the SLIP leg is not actuated.
* Scout II bounding template (Sec. 2.5, Figs. 2.3, 2.6-2.9): a rigid torso
  (m, I) with hips at +-L along the body axis, two massless virtual legs with
  stiffnesses k_b, k_f, common damping b and hip torques tau_b, tau_f.

Sign conventions (Eqs. 2.5, 2.22, 2.33, 2.38): back hip (x - L cos theta,
y - L sin theta), front hip (x + L cos theta, y + L sin theta); a toe pinned
at (x_toe, 0) gives x_hip = x_toe - l sin gamma, y_hip = l cos gamma, and
gamma = phi + theta for Scout II.
"""
from __future__ import annotations

import sympy as sp
from sympy.physics.mechanics import (
    Particle,
    Point,
    ReferenceFrame,
    RigidBody,
    dynamicsymbols,
    inertia,
)

from .core import Leg, Model, Phase

S = sp.Symbol


def slip_model() -> Model:
    x, y, l, gamma = dynamicsymbols("x y l gamma")
    m, l0, k, b, g = S("m"), S("l0"), S("k"), S("b"), S("g")
    x_toe = S("x_toe")
    N = ReferenceFrame("N")
    O = Point("O")
    P = O.locatenew("P", x * N.x + y * N.y)
    P.set_vel(N, P.pos_from(O).dt(N))
    mass = Particle("mass", P, m)
    leg = Leg(name="leg", hip=P, length=l, angle=gamma, gamma=gamma, stiffness=k, toe_x=x_toe)
    return Model(
        name="slip",
        inertial=N,
        origin=O,
        bodies=[mass],
        coordinates=[x, y, l, gamma],
        legs={"leg": leg},
        params=(m, l0, k, b, g),
        toes=(x_toe,),
        inputs=(),
        gravity=g,
        damping=b,
        rest_length=l0,
        cartesian=[x, y],
    )


def scout2_model() -> Model:
    x, y, theta, phi_b, l_b, phi_f, l_f = dynamicsymbols("x y theta phi_b l_b phi_f l_f")
    m, I, L, l0, k_b, k_f, b, g = (S(n) for n in ("m", "I", "L", "l0", "k_b", "k_f", "b", "g"))
    x_toe_b, x_toe_f = S("x_toe_b"), S("x_toe_f")
    tau_b, tau_f = S("tau_b"), S("tau_f")
    N = ReferenceFrame("N")
    O = Point("O")
    B = N.orientnew("B", "Axis", [theta, N.z])  # theta > 0: nose up
    C = O.locatenew("C", x * N.x + y * N.y)  # torso centre of mass
    C.set_vel(N, C.pos_from(O).dt(N))
    torso = RigidBody("torso", C, B, m, (inertia(B, 0, 0, I), C))
    hip_b = C.locatenew("hip_b", -L * B.x)
    hip_f = C.locatenew("hip_f", L * B.x)
    back = Leg("b", hip_b, l_b, phi_b, phi_b + theta, k_b, x_toe_b, tau_b)
    front = Leg("f", hip_f, l_f, phi_f, phi_f + theta, k_f, x_toe_f, tau_f)
    return Model(
        name="scout2",
        inertial=N,
        origin=O,
        bodies=[torso],
        coordinates=[x, y, theta, phi_b, l_b, phi_f, l_f],
        legs={"back": back, "front": front},
        params=(m, I, L, l0, k_b, k_f, b, g),
        toes=(x_toe_b, x_toe_f),
        inputs=(tau_b, tau_f),
        gravity=g,
        damping=b,
        rest_length=l0,
        cartesian=[x, y, theta],
    )


def _coord(model, name):
    (c,) = [c for c in model.coordinates if c.func.__name__ == name]
    return c


def phase(model: Model, name: str, coords: str) -> Phase:
    """One (phase, coordinate set) of the model; unknown names list the valid ones."""
    table = _PHASE_TABLE.get(model.name)
    if table is None:
        raise ValueError(f"unknown model {model.name!r}; valid: {', '.join(_PHASE_TABLE)}")
    if (name, coords) not in table:
        valid = ", ".join(f"{p}/{c}" for p, c in table)
        raise ValueError(f"unknown phase {name!r}/{coords!r} of {model.name}; valid: {valid}")
    stance, independent = table[(name, coords)]
    return Phase(model, name, coords, stance, [_coord(model, n) for n in independent])


def phases(model: Model) -> list:
    """Every (phase, coordinate set) of the model, in output order."""
    if model.name not in _PHASE_TABLE:
        raise ValueError(f"unknown model {model.name!r}; valid: {', '.join(_PHASE_TABLE)}")
    return [phase(model, p, c) for p, c in _PHASE_TABLE[model.name]]


# (phase, coords) -> (stance legs, independent coordinates), in output order.
_PHASE_TABLE = {
    "slip": {
        ("flight", "cartesian"): ((), ("x", "y")),
        ("stance", "joint"): (("leg",), ("l", "gamma")),
        ("stance", "cartesian"): (("leg",), ("x", "y")),
    },
    "scout2": {
        ("double_flight", "cartesian"): ((), ("x", "y", "theta")),
        ("back_stance", "joint"): (("back",), ("theta", "phi_b", "l_b")),
        ("back_stance", "cartesian"): (("back",), ("x", "y", "theta")),
        ("double_stance", "cartesian"): (("back", "front"), ("x", "y", "theta")),
        ("front_stance", "joint"): (("front",), ("theta", "phi_f", "l_f")),
        ("front_stance", "cartesian"): (("front",), ("x", "y", "theta")),
    },
}

MODELS = {"slip": slip_model, "scout2": scout2_model}
