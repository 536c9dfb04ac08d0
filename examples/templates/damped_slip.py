"""Damped SLIP: the spring-loaded inverted pendulum with a viscous leg damper and a hip torque.

A point mass m at (x, y) on a massless prismatic leg of rest length l0: a linear spring of
stiffness k and, in parallel, a linear dashpot c, so the leg force along the leg is
k (l0 − l) − c l̇ and a stance dissipates ∫ c l̇² dt (Rayleigh dissipation Δ = ½ c l̇²).
The leg is massless; in flight it is held at its absolute touchdown angle γ_td (from the
vertical, toe ahead of the hip), touches down when y = l0 cos γ_td and lifts off when its
length returns to l0 (the damper may then pull: the leg is briefly in tension, as in every
damped SLIP with a length-based lift-off). The section is the flight apex (ẏ = 0), state
(y, ẋ), input (γ_td).

In stance the hip may apply a constant torque τ about the hip on the leg angle γ (power
Π = γ̇ τ; a point mass has no orientation, so the angle the hip actuates is the absolute one):
an input parameter, so an actuation (a controller and drive) can set it. By default τ = 0 and
the leg is unactuated. With τ and c this is the torque-actuated dissipative spring-mass hopper
of Ankaralı & Saranlı (2010), "Stride-to-stride energy regulation for robust self-stability of
a torque-actuated dissipative spring-mass hopper", Chaos 20, where the hip torque makes up for
the damper's loss.

With c = 0 and τ = 0 (the defaults) this is the conservative SLIP of Blickhan (1989) and
Seyfarth et al. (2002) — the same equations as stridemap's built-in ``slip`` — and has
families of period-1 hops; with c > 0 every passive stride loses energy and there is no fixed
point without an energy input (the hip torque). Defaults are those of a human-sized runner (m = 80 kg, l0 = 1 m,
k = 20 kN/m); the damping ratio of the stance oscillation is ζ = c / (2 √(k m)), so
c = 253 N s/m is ζ = 0.1.

Written with the public vocabulary only (``stridemap.derive``):
``stridemap derive examples/templates/damped_slip.py --out examples/generated``.
"""
import math

import sympy as sp
from sympy.physics.mechanics import Particle, Point, ReferenceFrame, dynamicsymbols

from stridemap.derive import Parameter, SpringLeg, Template


def template() -> Template:
    """The damped SLIP template: point mass m, one leg (l0, k, c), hip torque τ on γ (default 0).

    Example
    -------
    >>> t = template()
    >>> t.name, [p.name for p in t.parameters], t.inputs
    ('damped_slip', ['m', 'l0', 'k', 'c', 'g', 'tau'], (tau,))
    >>> t.state()[0]
    ('y', 'xdot')
    """
    x, y, l, gamma = dynamicsymbols("x y l gamma")      # mass position; leg length and absolute angle
    m, l0, k, c, g, tau = sp.symbols("m l0 k c g tau")
    N = ReferenceFrame("N")                             # inertial frame, y up
    O = Point("O")
    P = O.locatenew("P", x * N.x + y * N.y)             # the point mass, which is also the hip
    P.set_vel(N, P.pos_from(O).dt(N))
    leg = SpringLeg("", hip=P, length=l, angle=gamma, stiffness=k, rest_length=l0, damping=c,
                    torque=tau, joint=(l, gamma), label="the damped leg")
    return Template(
        name="damped_slip",
        title="Damped SLIP: a point mass on a spring leg with a parallel viscous damper and a hip torque.",
        reference="the SLIP of Blickhan (1989) with a\nparallel leg damper (examples/templates/damped_slip.py)",
        inertial=N, origin=O, bodies=[Particle("mass", P, m)], cartesian=[x, y], legs=[leg],
        parameters=[
            Parameter(m, 80.0, "kg", "positive", "point mass"),
            Parameter(l0, 1.0, "m", "positive", "leg rest length"),
            Parameter(k, 20000.0, "N/m", "positive", "leg stiffness"),
            Parameter(c, 0.0, "N s/m", "nonnegative",
                      "leg damping, in parallel with the spring (0: conservative; 253 N s/m: damping ratio 0.1)"),
            Parameter(g, 9.81, "m/s^2", "positive", "gravitational acceleration"),
            Parameter(tau, 0.0, "N m", "real", "constant hip torque during stance (0: passive)"),
        ],
        gravity=g,
        gait="hop",
        sequences={"hop": ("touchdown", "liftoff", "apex")},
        t_max=4.0,
        # a hop from a 1.1 m apex at 6 m/s with the leg at 27 deg
        example=((1.1, 6.0), (math.radians(27.0),)),
    )
