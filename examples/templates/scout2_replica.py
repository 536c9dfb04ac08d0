"""The Scout II Working Model replica (thesis §2.7, Fig. 2.14, Table 2.3): the bounding robot with legs that have mass.

The torso of the massless Scout II template (``derive/templates/scout2.py``: mass m, pitch
inertia I about its centre of mass C = (x, y), pitch θ > 0 nose up, hips at ∓L along the torso
axis) on two *virtual* legs of two parts each, as the Working Model replica has: an upper part
that turns with the hip, a lower part that slides in it, a spring and a damper between them and
a mechanical stop at the leg length l0 that keeps the lower part in during flight.

Coordinates q = (x, y, θ, φ_b, l_b, φ_f, l_f): φ is a hip angle relative to the torso,
γ = θ + φ the absolute leg angle from the vertical (toe ahead of the hip for γ > 0), l the leg
length hip to toe. In flight a PD servo on each hip holds the leg's absolute angle,
τ = kp (γ_ref − γ) − kd γ̇, with the setpoints (γ_ref_b, γ_ref_f) the map's inputs (the
touchdown angles are results); in stance the hip torques are the constants tau_b, tau_f (the
stand-in for the bounding controller's sweep, as in the massless template). The section is the
flight apex with both legs at their stops: (y, θ, φ_b, φ_f, ẋ, θ̇, φ̇_b, φ̇_f).

Conventions (docs/replica.md):

* **Per virtual leg.** Each leg of the planar model stands for the two physical legs of a pair
  (§2.2), as in the massless template (docs/conventions.md): its masses, inertias, stiffness and
  damping are twice Table 2.3's per-leg values (2 x 0.97 kg, k = 2 x 3520 N/m, b = 2 x 45 N s/m).
  The torso keeps Table 2.3's 19.32 kg and 1.092 kg m^2; the robot weighs 19.32 + 4 x 0.97 kg.
* **The leg inertia printed as "1.09 kg"** is taken as 1.09 kg dm^2 = 0.0109 kg m^2 per physical
  leg, about its centre of mass (Table 2.3's footnote). A leg of 0.97 kg and 0.323 m has a radius
  of gyration sqrt(0.0109 / 0.97) = 0.106 m, a little above a uniform rod's 0.323 / sqrt(12) =
  0.093 m (the foot and the spring housing sit at the ends): plausible. Read as kg m^2 the radius of
  gyration would be 1.06 m, three leg lengths: impossible; as kg cm^2, 0.011 m: a leg with all its
  mass within a centimetre of its centre, implausible too.
* **The split of a leg into its parts** is not in the thesis. Assumed: half the mass in each part
  (``mu = mf``), their centres of mass ``ru = 0.1 m`` from the hip and ``cf = 0.1 m`` from the toe,
  and part inertias ``Iu = If`` such that the whole leg at the stop has Table 2.3's inertia about
  its centre of mass: Iu + If + mu mf / (mu + mf) (l0 − ru − cf)^2 = 2 x 0.0109 kg m^2.
  docs/replica.md shows how the results move with the split.
* **The flight servo's gains** kp = 40 N m/rad, kd = 2 N m s/rad (per virtual leg) give the leg,
  whose inertia about the hip is about 0.072 kg m^2, a natural frequency of 3.7 Hz with a damping
  ratio of 0.6: it settles within a flight phase of about 0.1–0.2 s.
* **Lift-off.** With the damper (90 N s/m per virtual leg), the normal force falls to zero before
  the lower leg reaches its stop. The rigid no-slip contact then still demands a tangential
  force, so the template's lift-off slides (``liftoff="slide"``): the tangential force is released
  first and the toe slides on the ground, held down by the compressed spring, until the lower leg
  reaches its stop (the stop impact lifts the toe) or the normal force of the sliding contact falls
  to zero (the toe leaves the ground).
"""
import math

import sympy as sp
from sympy.physics.mechanics import Point, ReferenceFrame, RigidBody, dynamicsymbols, inertia

from stridemap.derive import MassiveLeg, MassiveTemplate, Parameter, SetPoint

#: Table 2.3, per physical leg
TABLE_LEG_MASS = 0.97            # kg
TABLE_LEG_INERTIA = 1.09e-2      # kg m^2 (printed "1.09 kg": read as kg dm^2)
TABLE_STIFFNESS = 3520.0         # N/m
TABLE_DAMPING = 45.0             # N s/m
LEG_LENGTH = 0.323               # m
#: the assumed split (not in the thesis): equal masses, centres of mass 0.1 m from the hip and the toe
UPPER_FRACTION = 0.5
RU = CF = 0.1


def part_inertias(fraction: float = UPPER_FRACTION, ru: float = RU, cf: float = CF,
                  mass: float = 2 * TABLE_LEG_MASS, inertia_total: float = 2 * TABLE_LEG_INERTIA,
                  l0: float = LEG_LENGTH) -> dict:
    """The parts of a virtual leg: (mu, mf, Iu, If) with mu = fraction x mass and Iu = If chosen so
    that the leg at its stop has ``inertia_total`` about its centre of mass (parallel axes).

    >>> p = part_inertias()
    >>> round(p["mu"], 3), round(p["mf"], 3), round(p["Iu"], 6)
    (0.97, 0.97, 0.007229)
    """
    mu, mf = fraction * mass, (1 - fraction) * mass
    d = l0 - ru - cf
    rest = inertia_total - (mu * mf / mass) * d * d
    if rest <= 0:
        raise ValueError(f"the parts' centres of mass {d} m apart already exceed the leg's inertia")
    return {"mu": mu, "mf": mf, "Iu": rest / 2, "If": rest / 2}


def template() -> MassiveTemplate:
    """The replica: torso (m, I), hips at ∓L, back and front virtual legs of two parts with mass.

    Example
    -------
    >>> t = template()
    >>> t.name, t.coordinate_names(), [s.name for s in t.setpoints]
    ('scout2_replica', ('x', 'y', 'theta', 'phi_b', 'l_b', 'phi_f', 'l_f'), ['gamma_ref_b', 'gamma_ref_f'])
    >>> t.state()[0]
    ('y', 'theta', 'phi_b', 'phi_f', 'xdot', 'thetadot', 'phi_bdot', 'phi_fdot')
    """
    x, y, theta, phi_b, l_b, phi_f, l_f = dynamicsymbols("x y theta phi_b l_b phi_f l_f")
    tt = dynamicsymbols._t
    m, I, L, l0, k_b, k_f, b, g = sp.symbols("m I L l0 k_b k_f b g")
    mu, Iu, ru, mf, If, cf = sp.symbols("mu Iu ru mf If cf")
    kp, kd, tau_b, tau_f, gref_b, gref_f = sp.symbols("kp kd tau_b tau_f gamma_ref_b gamma_ref_f")
    N = ReferenceFrame("N")
    O = Point("O")
    B = N.orientnew("B", "Axis", [theta, N.z])          # torso frame; theta > 0 nose up
    C = O.locatenew("C", x * N.x + y * N.y)              # torso centre of mass
    C.set_vel(N, C.pos_from(O).dt(N))
    torso = RigidBody("torso", C, B, m, (inertia(B, 0, 0, I), C))
    legs = []
    for name, sign, phi, l, k, tau, gref in (("back", -1, phi_b, l_b, k_b, tau_b, gref_b),
                                             ("front", 1, phi_f, l_f, k_f, tau_f, gref_f)):
        gamma = theta + phi
        legs.append(MassiveLeg(name, hip=C.locatenew(f"hip_{name[0]}", sign * L * B.x), length=l, angle=phi,
                               gamma=gamma, upper_mass=mu, upper_inertia=Iu, upper_com=ru,
                               lower_mass=mf, lower_inertia=If, lower_com=cf,
                               stiffness=k, damping=b, rest_length=l0,
                               flight_torque=kp * (gref - gamma) - kd * gamma.diff(tt),
                               stance_torque=tau, label=f"the {name} virtual leg",
                               toe=sp.Symbol(f"x_toe_{name[0]}")))
    parts = part_inertias()
    return MassiveTemplate(
        name="scout2_replica",
        title="Scout II Working Model replica: a pitching torso on two virtual legs with mass, hip servos and stops.",
        reference="the Working Model replica of Scout II (thesis Sec. 2.7, Fig. 2.14, Table 2.3):\n"
                  "two virtual legs of two parts with mass, a spring and damper between them, a stop",
        inertial=N, origin=O, bodies=[torso], coordinates=[x, y, theta, phi_b, l_b, phi_f, l_f], legs=legs,
        parameters=[
            Parameter(m, 19.32, "kg", "positive", "torso mass (Table 2.3)"),
            Parameter(I, 1.092, "kg m^2", "positive", "torso pitch moment of inertia about its centre of mass"),
            Parameter(L, 0.276, "m", "positive", "half hip separation"),
            Parameter(l0, LEG_LENGTH, "m", "positive", "leg rest length (the stop)"),
            Parameter(k_b, 2 * TABLE_STIFFNESS, "N/m", "positive", "back virtual-leg stiffness"),
            Parameter(k_f, 2 * TABLE_STIFFNESS, "N/m", "positive", "front virtual-leg stiffness"),
            Parameter(b, 2 * TABLE_DAMPING, "N s/m", "nonnegative", "virtual-leg damping (two of Table 2.3's 45)"),
            Parameter(g, 9.81, "m/s^2", "positive", "gravitational acceleration"),
            Parameter(mu, parts["mu"], "kg", "nonnegative", "upper virtual-leg mass"),
            Parameter(Iu, parts["Iu"], "kg m^2", "nonnegative", "upper virtual-leg inertia about its centre of mass"),
            Parameter(ru, RU, "m", "real", "upper leg centre of mass: distance from the hip"),
            Parameter(mf, parts["mf"], "kg", "nonnegative", "lower virtual-leg mass"),
            Parameter(If, parts["If"], "kg m^2", "nonnegative", "lower virtual-leg inertia about its centre of mass"),
            Parameter(cf, CF, "m", "real", "lower leg centre of mass: distance from the toe"),
            Parameter(kp, 40.0, "N m/rad", "nonnegative", "flight servo stiffness on the absolute leg angle"),
            Parameter(kd, 2.0, "N m s/rad", "nonnegative", "flight servo damping"),
            Parameter(tau_b, 0.0, "N m", "real", "constant back hip torque in stance"),
            Parameter(tau_f, 0.0, "N m", "real", "constant front hip torque in stance"),
        ],
        setpoints=[SetPoint(gref_b, "rad", "the back flight servo's absolute leg angle"),
                   SetPoint(gref_f, "rad", "the front flight servo's absolute leg angle")],
        gravity=g,
        pitch=theta,
        t_max=2.0,
        gait="bound",
        liftoff="slide",
        # the massless template's pitching bound with the legs at rest at their setpoints
        example=((0.36, 0.01, math.radians(22.0) - 0.01, math.radians(17.0) - 0.01, 2.2, 1.9, -1.9, -1.9),
                 (math.radians(22.0), math.radians(17.0))),
    )
