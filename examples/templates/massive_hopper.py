"""A hopper whose leg has mass: the monopod's torso on a two-part leg with a hip servo and a stop.

The monopod of ``monopod.py`` (a rigid torso of mass m and pitch inertia I about its centre of
mass C = (x, y), pitch θ > 0 nose up, the hip H = C − d·b_y a distance d below C along the
torso's axis) with a leg that has mass:

* an upper part that turns with the hip: mass mu, inertia Iu about its own centre of mass,
  which is ru from the hip along the leg;
* a lower part that slides in it: mass mf, inertia If, centre of mass cf from the toe;
* a spring k and damper b between the two (V = ½ k (l0 − l)², damping −b l̇ on l) and a
  mechanical stop at l = l0 (no preload).

Coordinates q = (x, y, θ, φ, l): φ is the hip angle relative to the torso, γ = θ + φ the
absolute leg angle from the vertical (toe ahead of the hip for γ > 0), l the leg length. The
hip torque τ acts on φ (+τ on the leg, −τ on the torso). In flight a PD servo holds the
absolute leg angle, τ = kp (γ_ref − γ) − kd γ̇, with the setpoint γ_ref the map's input: the
touchdown angle is a result. In stance τ = tau_st (default 0).

A stride runs apex → apex: locked flight (the stop holds l = l0), the touchdown impact (the
toe's velocity goes to zero, the stop released), stance, the stop impact (the lower leg hits
the stop, the toe leaves the ground), locked flight to the apex. The section state is
(y, θ, φ, ẋ, θ̇, φ̇) at the apex (ẏ = 0, l = l0, l̇ = 0).

The defaults are the monopod's (Table 3.1's SLIP with a torso of radius of gyration 0.3 m) with
a leg of 1.5 kg; they are illustrative.
"""
import math

import sympy as sp
from sympy.physics.mechanics import Point, ReferenceFrame, RigidBody, dynamicsymbols, inertia

from stridemap.derive import MassiveLeg, MassiveTemplate, Parameter, SetPoint


def template() -> MassiveTemplate:
    """The massive-leg hopper: torso (m, I), hip at C − d·b_y, a leg of two parts with mass.

    Example
    -------
    >>> t = template()
    >>> t.name, t.coordinate_names(), [s.name for s in t.setpoints]
    ('massive_hopper', ('x', 'y', 'theta', 'phi', 'l'), ['gamma_ref'])
    >>> t.state()[0]
    ('y', 'theta', 'phi', 'xdot', 'thetadot', 'phidot')
    """
    x, y, theta, phi, l = dynamicsymbols("x y theta phi l")
    tt = dynamicsymbols._t
    m, I, d, l0, k, b, g = sp.symbols("m I d l0 k b g")
    mu, Iu, ru, mf, If, cf = sp.symbols("mu Iu ru mf If cf")
    kp, kd, tau_st, gamma_ref = sp.symbols("kp kd tau_st gamma_ref")
    N = ReferenceFrame("N")
    O = Point("O")
    B = N.orientnew("B", "Axis", [theta, N.z])          # torso frame; theta > 0 nose up
    C = O.locatenew("C", x * N.x + y * N.y)              # torso centre of mass
    C.set_vel(N, C.pos_from(O).dt(N))
    torso = RigidBody("torso", C, B, m, (inertia(B, 0, 0, I), C))
    hip = C.locatenew("hip", -d * B.y)                   # d below C along the torso axis
    gamma = theta + phi
    leg = MassiveLeg("", hip=hip, length=l, angle=phi, gamma=gamma,
                     upper_mass=mu, upper_inertia=Iu, upper_com=ru,
                     lower_mass=mf, lower_inertia=If, lower_com=cf,
                     stiffness=k, damping=b, rest_length=l0,
                     flight_torque=kp * (gamma_ref - gamma) - kd * gamma.diff(tt),
                     stance_torque=tau_st, label="the hopper's leg")
    return MassiveTemplate(
        name="massive_hopper",
        title="Massive-leg hopper: a pitching torso on one spring leg with mass, a hip servo and a stop.",
        reference="a rigid torso on one spring leg of two parts with mass (a hip servo in flight,\n"
                  "plastic impacts at touchdown and at the stop)",
        inertial=N, origin=O, bodies=[torso], coordinates=[x, y, theta, phi, l], legs=[leg],
        parameters=[
            Parameter(m, 80.0, "kg", "positive", "torso mass"),
            Parameter(I, 7.2, "kg m^2", "positive", "torso pitch moment of inertia about its centre of mass"),
            Parameter(d, 0.1, "m", "real", "hip offset below the centre of mass along the torso axis"),
            Parameter(l0, 1.0, "m", "positive", "leg rest length (the stop)"),
            Parameter(k, 20000.0, "N/m", "positive", "leg stiffness"),
            Parameter(b, 0.0, "N s/m", "nonnegative", "leg damping"),
            Parameter(g, 9.81, "m/s^2", "positive", "gravitational acceleration"),
            Parameter(mu, 1.0, "kg", "nonnegative", "upper leg mass"),
            Parameter(Iu, 0.02, "kg m^2", "nonnegative", "upper leg inertia about its centre of mass"),
            Parameter(ru, 0.3, "m", "real", "upper leg centre of mass: distance from the hip"),
            Parameter(mf, 0.5, "kg", "nonnegative", "lower leg mass"),
            Parameter(If, 0.01, "kg m^2", "nonnegative", "lower leg inertia about its centre of mass"),
            Parameter(cf, 0.2, "m", "real", "lower leg centre of mass: distance from the toe"),
            Parameter(kp, 300.0, "N m/rad", "nonnegative", "flight servo stiffness on the absolute leg angle"),
            Parameter(kd, 15.0, "N m s/rad", "nonnegative", "flight servo damping"),
            Parameter(tau_st, 0.0, "N m", "real", "constant hip torque in stance"),
        ],
        setpoints=[SetPoint(gamma_ref, "rad", "the flight servo's absolute leg angle")],
        gravity=g,
        pitch=theta,
        t_max=4.0,
        # the leg at rest at its setpoint, 0.2 m above the massless monopod's 22 deg fixed point
        # (from 1.1 m the servo swings the leg through the vertical while the hip is below l0: the
        # toe strikes the ground before the apex, a re-touch)
        example=((1.3, 0.0, math.radians(22.0), 4.5, 0.0, 0.0), (math.radians(22.0),)),
    )
