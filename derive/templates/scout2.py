"""Scout II bounding template (thesis Sec. 2.5, Figs. 2.3, 2.6-2.9; Table 2.3).

A rigid torso (m, I) with hips at ±L along the body axis (θ > 0 nose up: back hip at
(x − L cos θ, y − L sin θ), front hip at (x + L cos θ, y + L sin θ)), two massless virtual
legs with stiffnesses k_b, k_f, common damping b and constant hip torques τ_b, τ_f during
stance. Each hip actuates the leg angle φ relative to the torso; the absolute leg angle is
γ = φ + θ (Eq. 2.33). Each virtual leg stands for the two physical legs of a pair (§2.2), so
its stiffness is twice Table 2.3's 3520 N/m, and the robot's damping twice its 45 N s/m
(docs/conventions.md, "Stiffness and damping"): the constants the template declares.

The template also declares the thesis's Fig. 3.10 fixed-point guess (0.38 m, 0, 1.4 m/s,
120°/s) and that its pronk (θ = θ̇ = 0, equal touchdown angles: the two legs touch down and
lift off together, their moments about the centre of mass cancel) is the SLIP of stiffness
k_b + k_f (thesis Sec. 4.1).
"""
import math

import sympy as sp
from sympy.physics.mechanics import Point, ReferenceFrame, RigidBody, dynamicsymbols, inertia

from stridemap.derive import Constant, Parameter, Reduction, SpringLeg, Template

#: Table 2.3 "spring constant" [N/m]: the stiffness of one *physical* leg.
TABLE_STIFFNESS = 3520.0
#: Table 2.3 damping constant [N s/m]: the damper of one *physical* leg.
TABLE_DAMPING = 45.0


def template() -> Template:
    """The Scout II template: torso (m, I), hips at ∓L, back and front virtual legs (l0, k_b, k_f, b, τ).

    Example
    -------
    >>> t = template()
    >>> t.name, [leg.name for leg in t.legs], t.state()[0]
    ('scout2', ['back', 'front'], ('y', 'theta', 'xdot', 'thetadot'))
    >>> {c.name: c.value for c in t.constants}
    {'table_stiffness': 3520.0, 'table_damping': 45.0, 'virtual_damping': 90.0}
    """
    x, y, theta, phi_b, l_b, phi_f, l_f = dynamicsymbols("x y theta phi_b l_b phi_f l_f")
    m, I, L, l0, k_b, k_f, b, g, tau_b, tau_f = sp.symbols("m I L l0 k_b k_f b g tau_b tau_f")
    N = ReferenceFrame("N")
    O = Point("O")
    B = N.orientnew("B", "Axis", [theta, N.z])  # theta > 0: nose up
    C = O.locatenew("C", x * N.x + y * N.y)  # torso centre of mass
    C.set_vel(N, C.pos_from(O).dt(N))
    torso = RigidBody("torso", C, B, m, (inertia(B, 0, 0, I), C))
    back = SpringLeg("back", hip=C.locatenew("hip_b", -L * B.x), length=l_b, angle=phi_b,
                     gamma=phi_b + theta, stiffness=k_b, rest_length=l0, damping=b, torque=tau_b,
                     toe=sp.Symbol("x_toe_b"))
    front = SpringLeg("front", hip=C.locatenew("hip_f", L * B.x), length=l_f, angle=phi_f,
                      gamma=phi_f + theta, stiffness=k_f, rest_length=l0, damping=b, torque=tau_f,
                      toe=sp.Symbol("x_toe_f"))
    return Template(
        name="scout2",
        title="Scout II bounding template: dynamics of the four phases, leg kinematics and events.",
        reference="the Scout II template of\nthesis Sec. 2.5 (Eqs. 2.12-2.48, Appendix A)",
        inertial=N, origin=O, bodies=[torso], cartesian=[x, y, theta], legs=[back, front],
        parameters=[
            Parameter(m, 19.32, "kg", "positive", "torso mass"),
            Parameter(I, 1.092, "kg m^2", "positive", "torso pitch moment of inertia"),
            Parameter(L, 0.276, "m", "positive", "half hip separation"),
            Parameter(l0, 0.323, "m", "positive", "leg rest length"),
            Parameter(k_b, 2 * TABLE_STIFFNESS, "N/m", "positive", "back virtual-leg stiffness"),
            Parameter(k_f, 2 * TABLE_STIFFNESS, "N/m", "positive", "front virtual-leg stiffness"),
            Parameter(b, 0.0, "N s/m", "nonnegative", "leg damping (0: passive; Table 2.3 gives 45)"),
            Parameter(g, 9.81, "m/s^2", "positive", "gravitational acceleration"),
            Parameter(tau_b, 0.0, "N m", "real", "constant back hip torque during stance (0: passive)"),
            Parameter(tau_f, 0.0, "N m", "real", "constant front hip torque during stance (0: passive)"),
        ],
        gravity=g,
        gait="bound",
        pitch=theta,
        phase_names={(0, 0): "double_flight"},
        sequences={
            "double_stance": ("back_touchdown", "front_touchdown", "back_liftoff", "front_liftoff", "apex"),
            "mid_flight": ("back_touchdown", "back_liftoff", "front_touchdown", "front_liftoff", "apex"),
            "front_first": ("front_touchdown", "back_touchdown", "front_liftoff", "back_liftoff", "apex"),
            "front_first_mid_flight": ("front_touchdown", "front_liftoff", "back_touchdown", "back_liftoff",
                                       "apex"),
            "front_first_back_last": ("front_touchdown", "back_touchdown", "back_liftoff", "front_liftoff",
                                      "apex"),
            "back_first_back_last": ("back_touchdown", "front_touchdown", "front_liftoff", "back_liftoff", "apex"),
        },
        t_max=2.0,
        params_class="Scout2Params",
        # a pitching bound (the README's `stridemap map` example): apex (0.36 m, 0.01 rad, 2.2 m/s,
        # 1.9 rad/s), touchdown (22 deg, 17 deg)
        example=((0.36, 0.01, 2.2, 1.9), (math.radians(22.0), math.radians(17.0))),
        # the thesis's Fig. 3.10 guess of the fixed-touchdown solve (y, theta, xdot, thetadot)
        guess=(0.38, 0.0, 1.4, math.radians(120.0)),
        constants=[
            Constant("table_stiffness", TABLE_STIFFNESS, "N/m", "Table 2.3",
                     "spring constant of one physical leg (a virtual leg: two in parallel, k_b = k_f = 7040)"),
            Constant("table_damping", TABLE_DAMPING, "N s/m", "Table 2.3",
                     "damping constant of one physical leg"),
            Constant("virtual_damping", 2 * TABLE_DAMPING, "N s/m", "Table 2.3, Sec. 2.2",
                     "damping of one virtual leg (two physical legs' dampers in parallel): the robot's b"),
        ],
        # the pronk is the SLIP with both legs' stiffness (thesis Sec. 4.1)
        pronk=Reduction("slip", {"m": "m", "l0": "l0", "k": ("k_b", "k_f"), "b": "b", "g": "g"}),
    )
