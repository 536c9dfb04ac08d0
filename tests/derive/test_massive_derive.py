"""Legs with mass in the template vocabulary: the derived mass matrix, bias, contact Jacobians and the
generated module (reproducible), checked through the power balance of every constraint set."""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from sympy.physics.mechanics import Point, ReferenceFrame, dynamicsymbols

from stridemap.core.impacts import constrained_accelerations
from stridemap.core.model import massive_model
from stridemap.derive import MassiveLeg, MassiveTemplate, Parameter, SetPoint, TemplateError, build, load_template

ROOT = Path(__file__).resolve().parents[2]
TEMPLATE = ROOT / "examples" / "templates" / "massive_hopper.py"
GENERATED = ROOT / "examples" / "generated"


def test_the_template_file_derives_to_the_committed_module(tmp_path):
    py, js = build(load_template(TEMPLATE), tmp_path, log=lambda *a: None)
    assert py.read_bytes() == (GENERATED / "massive_hopper.py").read_bytes()
    assert js.read_bytes() == (GENERATED / "equations" / "massive_hopper.json").read_bytes()


@pytest.fixture(scope="module")
def hopper():
    m = massive_model("massive_hopper")
    q, qd = ca.SX.sym("q", 5), ca.SX.sym("qd", 5)
    p, u = ca.SX.sym("p", m.n_param_vector), ca.SX.sym("u", 1)
    M, h = m.mass_matrix(q, p), m.bias(q, qd, p)
    E = m.energies(q, qd, p)[2]
    J, c = m.toe_jacobian(0, q, p), m.toe_bias(0, q, qd, p)
    tau_f, tau_s = m.torque(0, "flight", q, qd, p, u), m.torque(0, "stance", q, qd, p, u)
    e_phi = ca.DM([0, 0, 0, 1, 0])
    qdd_free = ca.solve(M, tau_f * e_phi - h)
    qdd_stance, _ = constrained_accelerations(M, tau_s * e_phi - h, J, c)
    b = p[m.param_names.index("b")]
    f = {"free": ca.Function("f", [q, qd, p, u], [ca.jtimes(E, ca.vertcat(q, qd), ca.vertcat(qd, qdd_free)),
                                                  tau_f * qd[3] - b * qd[4] ** 2]),
         "stance": ca.Function("s", [q, qd, p, u], [ca.jtimes(E, ca.vertcat(q, qd), ca.vertcat(qd, qdd_stance)),
                                                    tau_s * qd[3] - b * qd[4] ** 2, ca.mtimes(J, qd)])}
    return m, ca.Function("M", [q, p], [M]), f


def _state(rng):
    q = np.array([0.2, 1.0, 0.1, 0.3, 0.9]) + rng.uniform(-0.1, 0.1, 5)
    qd = rng.uniform(-2, 2, 5)
    return q, qd


def test_the_mass_matrix_is_symmetric_positive_definite(hopper):
    m, Mf, _ = hopper
    rng = np.random.default_rng(1)
    for _ in range(5):
        M = np.asarray(Mf(_state(rng)[0], m.defaults))
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("params", [{}, {"b": 30.0, "tau_st": 7.0, "kp": 100.0}], ids=["defaults", "damped"])
def test_power_balance_in_free_flight_and_stance(hopper, params):
    """dE/dt = τ φ̇ − b l̇² along M q̈ + h = τ e_φ (free) and with the toe pinned (the contact force
    does no work on a toe at rest): the bias h is the Lagrangian's."""
    m, _, f = hopper
    p = m.param_vector(params)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, qd = _state(rng)
        dE, power = (float(v) for v in f["free"](q, qd, p, 0.3))
        assert dE == pytest.approx(power, rel=1e-11, abs=1e-9)
        # a toe at rest: project q̇ on the null space of J
        J = np.asarray(m.toe_jacobian(0, ca.DM(q), ca.DM(p)))
        qd0 = qd - np.linalg.pinv(J) @ (J @ qd)
        dE, power, toe_v = f["stance"](q, qd0, p, 0.3)
        assert float(ca.norm_inf(toe_v)) < 1e-12
        assert float(dE) == pytest.approx(float(power), rel=1e-11, abs=1e-9)


def _leg_template(**leg_kw):
    x, y, phi, l = dynamicsymbols("x y phi l")
    N, O = ReferenceFrame("N"), Point("O")
    hip = O.locatenew("H", x * N.x + y * N.y)
    syms = sp.symbols("mu Iu ru mf If cf k b l0 g")
    kw = dict(upper_mass=syms[0], upper_inertia=syms[1], upper_com=syms[2], lower_mass=syms[3],
              lower_inertia=syms[4], lower_com=syms[5], stiffness=syms[6], damping=syms[7], rest_length=syms[8])
    kw.update(leg_kw)
    leg = MassiveLeg("", hip=hip, length=l, angle=phi, **kw)
    return dict(name="t", title="t", reference="t", inertial=N, origin=O, bodies=[], coordinates=[x, y, phi, l],
                legs=[leg], parameters=[Parameter(s, 1.0, "", "positive") for s in syms], setpoints=[SetPoint("u", "rad")],
                gravity=syms[9])


def test_the_vocabulary_refuses_what_it_cannot_derive():
    MassiveTemplate(**_leg_template())
    with pytest.raises(TemplateError, match="leg name"):
        MassiveLeg("two words", hip=Point("H"), length=sp.Symbol("l"), angle=sp.Symbol("a"),
                   **{k: sp.Symbol(k) for k in ("upper_mass", "upper_inertia", "upper_com", "lower_mass",
                                               "lower_inertia", "lower_com", "stiffness", "damping", "rest_length")})
    kw = _leg_template()
    kw["parameters"] = kw["parameters"][1:]                  # mu is not a parameter any more
    with pytest.raises(TemplateError, match=r"uses \['mu'\]"):
        MassiveTemplate(**kw)
    kw = _leg_template()
    kw["coordinates"] = kw["coordinates"][::-1]
    with pytest.raises(TemplateError, match="start with x, y"):
        MassiveTemplate(**kw)


def test_the_section_state_drops_x_the_leg_length_and_their_rates():
    t = load_template(TEMPLATE)
    assert t.state() == (("y", "theta", "phi", "xdot", "thetadot", "phidot"), (1, 2, 3, 5, 7, 8))


def _two_legs():
    """A torso (m, I) with two massive legs at its centre of mass ± L along its axis."""
    x, y, th, pb, lb, pf, lf = dynamicsymbols("x y theta phi_b l_b phi_f l_f")
    tt = dynamicsymbols._t
    m, I, L, l0, k, b, g, mu, Iu, ru, mf, If, cf, kp, kd = sp.symbols("m I L l0 k b g mu Iu ru mf If cf kp kd")
    g_ref = sp.Symbol("gamma_ref")
    from sympy.physics.mechanics import RigidBody, inertia
    N, O = ReferenceFrame("N"), Point("O")
    B = N.orientnew("B", "Axis", [th, N.z])
    C = O.locatenew("C", x * N.x + y * N.y)
    C.set_vel(N, C.pos_from(O).dt(N))
    torso = RigidBody("torso", C, B, m, (inertia(B, 0, 0, I), C))
    legs = []
    for name, sign, phi, l in (("back", -1, pb, lb), ("front", 1, pf, lf)):
        gam = th + phi
        legs.append(MassiveLeg(name, hip=C.locatenew(f"hip_{name}", sign * L * B.x), length=l, angle=phi, gamma=gam,
                               upper_mass=mu, upper_inertia=Iu, upper_com=ru, lower_mass=mf, lower_inertia=If,
                               lower_com=cf, stiffness=k, damping=b, rest_length=l0,
                               flight_torque=kp * (g_ref - gam) - kd * gam.diff(tt)))
    syms = (m, I, L, l0, k, b, g, mu, Iu, ru, mf, If, cf, kp, kd)
    vals = (19.0, 1.1, 0.28, 0.32, 7000.0, 0.0, 9.81, 0.97, 0.01, 0.1, 0.3, 0.005, 0.05, 30.0, 2.0)
    return MassiveTemplate(name="two_massive_legs", title="two massive legs", reference="a test", inertial=N, origin=O,
                           bodies=[torso], coordinates=[x, y, th, pb, lb, pf, lf], legs=legs,
                           parameters=[Parameter(s, v, "", "real") for s, v in zip(syms, vals)],
                           setpoints=[SetPoint(g_ref, "rad")], gravity=g, pitch=th)


@pytest.mark.slow
def test_a_double_touchdown_is_one_generated_impact(tmp_path):
    """Two legs: the generated module has both legs' maps and the touchdown of both at once, after
    which both toes are at rest."""
    from stridemap.core.model import load_module
    t = _two_legs()
    assert t.state()[0] == ("y", "theta", "phi_b", "phi_f", "xdot", "thetadot", "phi_bdot", "phi_fdot")
    py, _ = build(t, tmp_path, log=lambda *a: None)
    mod = load_module(py)
    p = ca.DM([pp.default for pp in t.parameters])
    q = ca.DM([0.0, 0.3, 0.02, 0.1, 0.32, -0.05, 0.32])
    qd = ca.DM([1.5, -0.8, 0.3, 0.2, 0.0, -0.4, 0.0])
    qp, Lam = mod.impact_touchdown_all(q, qd, p)
    J = ca.vertcat(mod.toe_jacobian_back(q, p), mod.toe_jacobian_front(q, p))
    assert Lam.numel() == 4 and float(ca.norm_inf(ca.mtimes(J, qp))) < 1e-12
    for sfx in ("_back", "_front"):
        qs, _ = getattr(mod, f"impact_stop{sfx}")(q, qd, p)
        assert callable(getattr(mod, f"impact_touchdown{sfx}"))
        assert float(ca.norm_inf(qs - qd)) < 1e-12            # the length rates are 0 already: no jump
