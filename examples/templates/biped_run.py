"""The bipedal spring-mass runner: the SLIP of Seyfarth, Geyer, Günther & Blickhan (2002), "A movement
criterion for running", J. Biomech. 35:649-655, with its two legs written out.

A point mass m at (x, y) on two massless spring legs (rest length l0, stiffness k) that take turns.
A swing leg is held at its touchdown angle γ_td (from the vertical, toe ahead of the hip; the
paper's angle of attack α0 from the horizontal is γ_td = 90° − α0) and touches down when
y = l0 cos γ_td; a stance leg lifts off when its length returns to l0 and swings forward to γ_td
again (cycle). The Poincaré section is the flight apex (ẏ = 0) with the right leg stepping next:
one stride is one step — the right leg's touchdown, its stance, its lift-off, the next apex —
followed by the swap of left and right (relabel), so that the left leg steps next. A fixed point
of this map is a periodic run in which both legs make the same step; the map is the one-legged
SLIP's (``stridemap map slip``) at the same parameters, which the tests check.
"""
import math

import sympy as sp
from sympy.physics.mechanics import Particle, Point, ReferenceFrame, dynamicsymbols

from stridemap.derive import Parameter, Section, SpringLeg, Template


def template() -> Template:
    x, y = dynamicsymbols("x y")
    l_left, g_left, l_right, g_right = dynamicsymbols("l_left gamma_left l_right gamma_right")
    m, l0, k, b, g = sp.symbols("m l0 k b g")
    N = ReferenceFrame("N")
    O = Point("O")
    P = O.locatenew("P", x * N.x + y * N.y)      # the point mass, also both hips
    P.set_vel(N, P.pos_from(O).dt(N))
    legs = [SpringLeg(side, hip=P, length=l, angle=gam, stiffness=k, rest_length=l0, damping=b,
                      joint=(l, gam))
            for side, l, gam in (("left", l_left, g_left), ("right", l_right, g_right))]
    return Template(
        name="biped_run",
        title="Bipedal spring-mass runner (Seyfarth, Geyer, Günther & Blickhan 2002).",
        reference="Seyfarth, Geyer, Günther & Blickhan (2002),\nJ. Biomech. 35:649",
        inertial=N, origin=O, bodies=[Particle("mass", P, m)], cartesian=[x, y], legs=legs,
        parameters=[
            Parameter(m, 80.0, "kg", "positive", "point mass"),
            Parameter(l0, 1.0, "m", "positive", "leg rest length"),
            Parameter(k, 20000.0, "N/m", "positive", "leg stiffness"),
            Parameter(b, 0.0, "N s/m", "nonnegative", "leg damping (0: the conservative model)"),
            Parameter(g, 9.81, "m/s^2", "positive", "gravitational acceleration"),
        ],
        gravity=g,
        gait="run",
        sequences={"running": ("right_touchdown", "right_liftoff", "apex")},
        section=Section("apex", next_leg="right"),
        cycle=True,
        relabel={"left": "right", "right": "left"},
        shared_touchdown=True,
        # a running step at 22 deg (alpha0 = 68 deg) from the apex (y, xdot) = (1 m, 5 m/s), the energy
        # of the comparison with Seyfarth et al. in docs/runner.md
        example=((1.0, 5.0), (math.radians(22.0),)),
    )
