"""A monopod: a pitching torso on one massless spring leg whose hip is offset from the centre of mass.

The layout of the ARL Monopod (thesis Sec. 1.3, Fig. 1.5) reduced to a template: a rigid torso
of mass m and pitch inertia I about its centre of mass C = (x, y), pitch θ (> 0 nose up), and
one massless prismatic leg (rest length l0, stiffness k, damping b) pinned at the hip
H = C − d·b_y, a distance d below C along the torso's axis b_y (d < 0: above C; d = 0: the hip
at the centre of mass, where the torso's translation is exactly the SLIP of thesis Sec. 2.4).
The hip joint angle φ is relative to the torso; the absolute leg angle is γ = φ + θ (from the
vertical, toe ahead of the hip). In flight the leg is held at its absolute touchdown angle.
In stance the hip may apply a constant torque τ on the hip angle φ, between torso and leg
(power Π = φ̇ τ, Eq. 2.25, as each hip of Scout II): an input parameter, so an actuation (a
controller and drive) can set it; by default τ = 0 and the hip is passive, the leg force then
acts along the leg through H and its moment about C is the only thing that pitches the torso.

The defaults are the thesis's SLIP (Table 3.1: m = 80 kg, l0 = 1 m, k = 20 kN/m) with a torso
of radius of gyration 0.3 m (I = 7.2 kg m²) and the hip 0.1 m below its centre of mass; they
are illustrative, not the parameters of either ARL Monopod.
"""
import math

import sympy as sp
from sympy.physics.mechanics import Point, ReferenceFrame, RigidBody, dynamicsymbols, inertia

from stridemap.derive import Parameter, SpringLeg, Template


def template() -> Template:
    """The monopod template: torso (m, I), hip at C − d·b_y, one leg (l0, k, b), hip torque τ (default 0).

    Example
    -------
    >>> t = template()
    >>> t.name, [p.name for p in t.parameters], t.phase_patterns()
    ('monopod', ['m', 'I', 'd', 'l0', 'k', 'b', 'g', 'tau'], {(0,): 'flight', (1,): 'stance'})
    >>> t.inputs
    (tau,)
    >>> t.state()[0]
    ('y', 'theta', 'xdot', 'thetadot')
    """
    x, y, theta, phi, l = dynamicsymbols("x y theta phi l")
    m, I, d, l0, k, b, g, tau = sp.symbols("m I d l0 k b g tau")
    N = ReferenceFrame("N")
    O = Point("O")
    B = N.orientnew("B", "Axis", [theta, N.z])          # torso frame; theta > 0 nose up
    C = O.locatenew("C", x * N.x + y * N.y)              # torso centre of mass
    C.set_vel(N, C.pos_from(O).dt(N))
    torso = RigidBody("torso", C, B, m, (inertia(B, 0, 0, I), C))
    hip = C.locatenew("hip", -d * B.y)                   # d below C along the torso axis
    leg = SpringLeg("", hip=hip, length=l, angle=phi, gamma=phi + theta, stiffness=k,
                    rest_length=l0, damping=b, torque=tau, label="the monopod's leg")
    return Template(
        name="monopod",
        title="Monopod template: a pitching torso on one spring leg with the hip offset from the centre of mass.",
        reference="a rigid torso on one massless spring leg whose hip is\n"
                  "a distance d from the centre of mass (the ARL Monopod's layout)",
        inertial=N, origin=O, bodies=[torso], cartesian=[x, y, theta], legs=[leg],
        parameters=[
            Parameter(m, 80.0, "kg", "positive", "torso mass"),
            Parameter(I, 7.2, "kg m^2", "positive", "torso pitch moment of inertia about its centre of mass"),
            Parameter(d, 0.1, "m", "real", "hip offset below the centre of mass along the torso axis"),
            Parameter(l0, 1.0, "m", "positive", "leg rest length"),
            Parameter(k, 20000.0, "N/m", "positive", "leg stiffness"),
            Parameter(b, 0.0, "N s/m", "nonnegative", "leg damping (0: passive and conservative)"),
            Parameter(g, 9.81, "m/s^2", "positive", "gravitational acceleration"),
            Parameter(tau, 0.0, "N m", "real", "constant hip torque during stance (0: passive)"),
        ],
        gravity=g,
        gait="hop",
        pitch=theta,
        sequences={"hop": ("touchdown", "liftoff", "apex")},
        t_max=4.0,
        # near the 22 deg fixed point of docs/monopod.md: apex (1.1 m, 0 rad, 4.5 m/s, 0.07 rad/s)
        example=((1.1, 0.0, 4.5, 0.07), (math.radians(22.0),)),
    )
