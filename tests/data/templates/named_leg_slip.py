"""A SLIP whose leg is called "spring", with its own damping parameter c and a softer spring."""
import math

import sympy as sp
from sympy.physics.mechanics import Particle, Point, ReferenceFrame, dynamicsymbols

from stridemap.derive import Parameter, SpringLeg, Template


def template():
    x, y, l, gamma = dynamicsymbols("x y l gamma")      # body position, leg length and angle
    m, l0, k, c, g = sp.symbols("m l0 k c g")
    N = ReferenceFrame("N")                              # inertial frame, y up
    O = Point("O")
    P = O.locatenew("P", x * N.x + y * N.y)              # the point mass, also the hip
    P.set_vel(N, P.pos_from(O).dt(N))
    leg = SpringLeg("spring", hip=P, length=l, angle=gamma, stiffness=k, rest_length=l0, damping=c)
    return Template(
        name="my_slip",
        title="A SLIP with a named leg and its own damping parameter.",
        reference="the SLIP of thesis Sec. 2.4",
        inertial=N, origin=O, bodies=[Particle("mass", P, m)], cartesian=[x, y], legs=[leg],
        parameters=[
            Parameter(m, 80.0, "kg", "positive", "point mass"),
            Parameter(l0, 1.0, "m", "positive", "leg rest length"),
            Parameter(k, 15000.0, "N/m", "positive", "leg stiffness"),
            Parameter(c, 0.0, "N s/m", "nonnegative", "leg damping"),
            Parameter(g, 9.81, "m/s^2", "positive", "gravitational acceleration"),
        ],
        gravity=g,
        gait="hop",
        sequences={"hop": ("spring_touchdown", "spring_liftoff", "apex")},
        t_max=4.0,
        example=((1.0, 5.0), (math.radians(25.0),)),     # apex (y, xdot), touchdown angle
    )
