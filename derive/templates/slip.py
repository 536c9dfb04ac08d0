"""SLIP (thesis Sec. 2.4, Fig. 2.5; Table 3.1): a point mass m on a massless spring leg.

The leg has rest length l0 and stiffness k and is pinned at the toe x_toe during stance;
leg damping Δ = ½ b l̇² is a parameter (b = 0 is the thesis model); the leg is not actuated.
"""
import math

import sympy as sp
from sympy.physics.mechanics import Particle, Point, ReferenceFrame, dynamicsymbols

from stridemap.derive import Parameter, SpringLeg, Template


def template() -> Template:
    """The SLIP template: a point mass m on one spring leg (l0, k, b), no hip torque.

    Example
    -------
    >>> t = template()
    >>> t.name, [p.name for p in t.parameters], t.phase_patterns()
    ('slip', ['m', 'l0', 'k', 'b', 'g'], {(0,): 'flight', (1,): 'stance'})
    >>> t.state()[0]
    ('y', 'xdot')
    """
    x, y, l, gamma = dynamicsymbols("x y l gamma")
    m, l0, k, b, g = sp.symbols("m l0 k b g")
    N = ReferenceFrame("N")
    O = Point("O")
    P = O.locatenew("P", x * N.x + y * N.y)
    P.set_vel(N, P.pos_from(O).dt(N))
    leg = SpringLeg("", hip=P, length=l, angle=gamma, stiffness=k, rest_length=l0, damping=b,
                    joint=(l, gamma), label="the SLIP leg")
    return Template(
        name="slip",
        title="SLIP template: flight and stance dynamics, leg kinematics and events.",
        reference="the SLIP model of\nthesis Sec. 2.4 (Eqs. 2.4-2.11)",
        inertial=N, origin=O, bodies=[Particle("mass", P, m)], cartesian=[x, y], legs=[leg],
        parameters=[
            Parameter(m, 80.0, "kg", "positive", "point mass"),
            Parameter(l0, 1.0, "m", "positive", "leg rest length"),
            Parameter(k, 20000.0, "N/m", "positive", "leg stiffness"),
            Parameter(b, 0.0, "N s/m", "nonnegative", "leg damping (0: the passive conservative model)"),
            Parameter(g, 9.81, "m/s^2", "positive", "gravitational acceleration"),
        ],
        gravity=g,
        gait="slip_hop",
        sequences={"hop": ("touchdown", "liftoff", "apex")},
        t_max=4.0,
        params_class="SlipParams",
        # a hop from a 1 m apex at 5 m/s, touchdown 25 deg (next apex 1.053 m, 4.895 m/s)
        example=((1.0, 5.0), (math.radians(25.0),)),
    )
