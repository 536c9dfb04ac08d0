"""Tests of the derivation layer (derive/) and of the committed generated/ output.

* the derived matrices against the thesis's published ones (Eqs. 2.6-2.8,
  2.18, 2.27, 2.28, 2.41, 2.42, Appendix A), with every known misprint stated
  in its corrected form and the printed form shown to be wrong
  (derive/THESIS_ERRATA.md lists them all);
* the holonomic constraints of the thesis (Eqs. 2.5, 2.22, 2.33, 2.38) hold
  identically under the parametrisations used by derive;
* joint and Cartesian forms of the same phase give the same motion;
* power balance: dE/dt = -b sum(ldot^2) + sum(tau phidot) (= 0 for b = tau = 0);
* the generated casadi functions agree with the JSON dump (parsed by sympy);
* nothing at run time imports sympy (staleness of generated/: tests/core/test_templates_generic.py).
"""
from __future__ import annotations

import ast
import filecmp
import importlib.util
import json
import os
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp

ROOT = Path(__file__).resolve().parents[2]
GEN = ROOT / "generated"
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from stridemap.derive.core import DerivationError, Phase  # noqa: E402
from stridemap.derive.models import MODELS, phase as make_phase, phases  # noqa: E402

# ----------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------
S = sp.Symbol
NAMES = ("m I L l0 k k_b k_f b g x y theta phi_b l_b phi_f l_f gamma l "
         "x_toe x_toe_b x_toe_f tau_b tau_f").split()
COORDS = "x y theta phi_b l_b phi_f l_f gamma l".split()
LOCAL = {n: S(n) for n in NAMES} | {f"{n}_dot": S(f"{n}_dot") for n in COORDS}
(m, I_, L, l0, k, k_b, k_f, b, g, x, y, theta, phi_b, l_b, phi_f, l_f, gamma, l,
 x_toe, x_toe_b, x_toe_f, tau_b, tau_f) = (S(n) for n in NAMES)
x_dot, y_dot, theta_dot = S("x_dot"), S("y_dot"), S("theta_dot")
l_dot, gamma_dot = S("l_dot"), S("gamma_dot")
phi_b_dot, l_b_dot, phi_f_dot, l_f_dot = S("phi_b_dot"), S("l_b_dot"), S("phi_f_dot"), S("l_f_dot")


def parse(s: str) -> sp.Expr:
    # local_dict is needed: bare parse_expr reads I as the imaginary unit and
    # gamma as the gamma function.
    return sp.parse_expr(s, local_dict=LOCAL)


@lru_cache(maxsize=None)
def equations(model: str) -> dict:
    return json.loads((GEN / "equations" / f"{model}.json").read_text())


def eq(model, phase, coords, key) -> sp.Matrix:
    d = equations(model)[phase][coords]
    v = d[key]
    if key in ("M", "F_u", "E"):
        n = len(d["q"])
        return sp.Matrix(n, len(v[0]) if v and v[0] else 0, [parse(e) for r in v for e in r])
    return sp.Matrix([parse(e) for e in v])


def load_module(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@lru_cache(maxsize=None)
def gen(model: str):
    return load_module(GEN / f"{model}.py", f"_stridemap_generated_{model}")


def is_zero(e) -> bool:
    return sp.simplify(sp.sympify(e)) == 0


def assert_matrix_equal(a, b, what=""):
    a, b = sp.Matrix(a), sp.Matrix(b)
    assert a.shape == b.shape, f"{what}: shape {a.shape} != {b.shape}"
    for (i, j), e in np.ndenumerate(np.array(a - b, dtype=object)):
        assert is_zero(e), f"{what}[{i},{j}]: derived - published = {sp.simplify(e)}"


def differs(a, b, seed=0) -> bool:
    """True if a != b: shown numerically at a random point (cheaper and more
    conclusive than failing to simplify a non-zero difference)."""
    d = sp.Matrix(a) - sp.Matrix(b)
    rng = np.random.default_rng(seed)
    point = {s_: sp.Float(rng.uniform(0.2, 0.9)) for s_ in sorted(d.free_symbols, key=str)}
    return any(abs(complex(e.subs(point).evalf())) > 1e-9 for e in d)


def coord(model, name):
    (c,) = [c for c in model.coordinates if c.func.__name__ == name]
    return c


# ----------------------------------------------------------------------------
# SLIP, Sec. 2.4
# ----------------------------------------------------------------------------
def test_slip_stance_joint_matches_eq_2_8_corrected():
    M = sp.Matrix([[m, 0], [0, m * l**2]])
    # Thesis Eq. 2.8 prints V = [m l gammadot^2, 2 m l gammadot] and
    # G = [m g cos(gamma), -m g sin(gamma)]; both are misprints (sign of the
    # centrifugal term, missing ldot, missing l in the gravity torque).
    V = sp.Matrix([-m * l * gamma_dot**2, 2 * m * l * l_dot * gamma_dot])
    G = sp.Matrix([m * g * sp.cos(gamma), -m * g * l * sp.sin(gamma)])
    F_el = sp.Matrix([k * (l - l0), 0])
    assert equations("slip")["stance"]["joint"]["q"] == ["l", "gamma"]
    assert_matrix_equal(eq("slip", "stance", "joint", "M"), M, "M")
    assert_matrix_equal(eq("slip", "stance", "joint", "V"), V, "V")
    assert_matrix_equal(eq("slip", "stance", "joint", "F_el"), F_el, "F_el")
    assert_matrix_equal(eq("slip", "stance", "joint", "G"), G, "G")
    # leg damping Delta = 1/2 b ldot^2 (b = 0 is the thesis model); no torque
    assert_matrix_equal(eq("slip", "stance", "joint", "F_u"), sp.diag(b, 0), "F_u")
    assert eq("slip", "stance", "joint", "E").shape == (2, 0)
    # the printed forms really are wrong
    assert differs(eq("slip", "stance", "joint", "V"), [m * l * gamma_dot**2, 2 * m * l * gamma_dot])
    assert differs(eq("slip", "stance", "joint", "G"), [m * g * sp.cos(gamma), -m * g * sp.sin(gamma)])


def test_slip_jacobian_eq_2_6_and_lagrangian_eq_2_7():
    model = MODELS["slip"]()
    ph = make_phase(model, "stance", "joint")
    par = {k.func.__name__: v for k, v in ph.parametrisation.items()}
    lt, gt = coord(model, "l"), coord(model, "gamma")
    J = sp.Matrix([par["x"], par["y"]]).jacobian([lt, gt]).subs({lt: l, gt: gamma})
    # Eq. 2.6 Jacobian as printed (correct)
    assert_matrix_equal(J, [[-sp.sin(gamma), -l * sp.cos(gamma)], [sp.cos(gamma), -l * sp.sin(gamma)]], "J")
    # The thesis says det J = 1 "always"; it is l (singular at l = 0).
    assert sp.simplify(J.det() - l) == 0
    assert differs([J.det()], [1])
    # Eq. 2.7 prints T = 1/2 m (xdot + ydot)^2; the kinetic energy is
    # 1/2 m (xdot^2 + ydot^2).
    xd, yd = J * sp.Matrix([l_dot, gamma_dot])
    yy = l * sp.cos(gamma)
    L_correct = m * (xd**2 + yd**2) / 2 - m * g * yy - k * (l - l0) ** 2 / 2
    L_printed = m * (xd + yd) ** 2 / 2 - m * g * yy - k * (l - l0) ** 2 / 2
    pe = ph.derive()
    assert is_zero(pe.lagrangian - L_correct)
    assert differs([pe.lagrangian], [L_printed])
    assert is_zero(pe.dissipation - b * l_dot**2 / 2) and pe.power == 0


def test_slip_flight_ballistic_eq_2_4():
    assert_matrix_equal(eq("slip", "flight", "cartesian", "M"), sp.diag(m, m), "M")
    assert_matrix_equal(eq("slip", "flight", "cartesian", "G"), [0, m * g], "G")
    for key in ("V", "F_el"):
        assert_matrix_equal(eq("slip", "flight", "cartesian", key), [0, 0], key)
    assert_matrix_equal(eq("slip", "flight", "cartesian", "F_u"), sp.zeros(2), "F_u")


def test_slip_stance_cartesian_uses_eq_2_9():
    lc = sp.sqrt((x_toe - x) ** 2 + y**2)  # Eq. 2.9
    F_el = k * (lc - l0) * sp.Matrix([-(x_toe - x), y]) / lc
    assert_matrix_equal(eq("slip", "stance", "cartesian", "F_el"), F_el, "F_el")
    assert_matrix_equal(eq("slip", "stance", "cartesian", "G"), [0, m * g], "G")


# ----------------------------------------------------------------------------
# Scout II, Sec. 2.5
# ----------------------------------------------------------------------------
def test_double_flight_matches_eq_2_18():
    assert_matrix_equal(eq("scout2", "double_flight", "cartesian", "M"), sp.diag(m, m, I_), "M")
    assert_matrix_equal(eq("scout2", "double_flight", "cartesian", "V"), [0, 0, 0], "V")
    assert_matrix_equal(eq("scout2", "double_flight", "cartesian", "F_el"), [0, 0, 0], "F_el")
    assert_matrix_equal(eq("scout2", "double_flight", "cartesian", "G"), [0, m * g, 0], "G")
    assert_matrix_equal(eq("scout2", "double_flight", "cartesian", "F_u"), sp.zeros(3), "F_d")
    # Eq. 2.18: E = diag(1, 1, 1) with tau = 0 -- no torque acts in flight.
    assert_matrix_equal(eq("scout2", "double_flight", "cartesian", "E"), sp.zeros(3, 2), "E")


gb = phi_b + theta
gf = phi_f + theta


def test_back_stance_joint_matches_eq_2_28():
    M = sp.Matrix([
        [I_ + m * L**2 + m * l_b * (l_b - 2 * L * sp.sin(phi_b)), m * l_b * (l_b - L * sp.sin(phi_b)), m * L * sp.cos(phi_b)],
        [m * l_b * (l_b - L * sp.sin(phi_b)), m * l_b**2, 0],
        [m * L * sp.cos(phi_b), 0, m],
    ])
    V = sp.Matrix([
        2 * m * (l_b - L * sp.sin(phi_b)) * l_b_dot * (phi_b_dot + theta_dot)
        - m * l_b * L * sp.cos(phi_b) * phi_b_dot * (phi_b_dot + 2 * theta_dot),
        m * l_b * L * sp.cos(phi_b) * theta_dot**2 + 2 * m * l_b * l_b_dot * (phi_b_dot + theta_dot),
        m * L * sp.sin(phi_b) * theta_dot**2 - m * l_b * (phi_b_dot + theta_dot) ** 2,
    ])
    G = sp.Matrix([m * g * L * sp.cos(theta) - m * g * l_b * sp.sin(gb), -m * g * l_b * sp.sin(gb), m * g * sp.cos(gb)])
    F_el = sp.Matrix([0, 0, k_b * (l_b - l0)])
    E = sp.Matrix([[0, 0], [1, 0], [0, 0]])  # tau = [0, tau_b, 0] of Eq. 2.28
    args = ("scout2", "back_stance", "joint")
    assert equations("scout2")["back_stance"]["joint"]["q"] == ["theta", "phi_b", "l_b"]
    for key, val in dict(M=M, V=V, G=G, F_el=F_el, F_u=sp.diag(0, 0, b), E=E).items():
        assert_matrix_equal(eq(*args, key), val, key)


def test_front_stance_joint_matches_eq_2_42_corrected():
    M = sp.Matrix([
        [I_ + m * L**2 + m * l_f * (l_f + 2 * L * sp.sin(phi_f)), m * l_f * (l_f + L * sp.sin(phi_f)), -m * L * sp.cos(phi_f)],
        [m * l_f * (l_f + L * sp.sin(phi_f)), m * l_f**2, 0],
        [-m * L * sp.cos(phi_f), 0, m],
    ])
    # Thesis Eq. 2.42 prints V1 with "m L cos(phi_f) phidot_f (phidot_f + 2 thetadot)"
    # (the factor l_f is missing; compare the back-stance V1 of Eq. 2.28) and
    # V3 with an extra "+ k_f (l_f - l0)" (that term is F_el).
    V = sp.Matrix([
        2 * m * (l_f + L * sp.sin(phi_f)) * l_f_dot * (phi_f_dot + theta_dot)
        + m * l_f * L * sp.cos(phi_f) * phi_f_dot * (phi_f_dot + 2 * theta_dot),
        -m * l_f * L * sp.cos(phi_f) * theta_dot**2 + 2 * m * l_f * l_f_dot * (phi_f_dot + theta_dot),
        -m * L * sp.sin(phi_f) * theta_dot**2 - m * l_f * (phi_f_dot + theta_dot) ** 2,
    ])
    V_printed = sp.Matrix([
        2 * m * (l_f + L * sp.sin(phi_f)) * l_f_dot * (phi_f_dot + theta_dot)
        + m * L * sp.cos(phi_f) * phi_f_dot * (phi_f_dot + 2 * theta_dot),
        V[1],
        V[2] + k_f * (l_f - l0),
    ])
    G = sp.Matrix([-m * g * L * sp.cos(theta) - m * g * l_f * sp.sin(gf), -m * g * l_f * sp.sin(gf), m * g * sp.cos(gf)])
    F_el = sp.Matrix([0, 0, k_f * (l_f - l0)])
    E = sp.Matrix([[0, 0], [0, 1], [0, 0]])  # tau = [0, tau_f, 0]
    args = ("scout2", "front_stance", "joint")
    assert equations("scout2")["front_stance"]["joint"]["q"] == ["theta", "phi_f", "l_f"]
    for key, val in dict(M=M, V=V, G=G, F_el=F_el, F_u=sp.diag(0, 0, b), E=E).items():
        assert_matrix_equal(eq(*args, key), val, key)
    derived = eq(*args, "V")
    assert differs([derived[0]], [V_printed[0]])
    assert differs([derived[2]], [V_printed[2]])


def _stance_jacobian(phase):
    model = MODELS["scout2"]()
    ph = make_phase(model, phase, "joint")
    par = {k.func.__name__: v for k, v in ph.parametrisation.items()}
    ind = ph.independent
    flat = {c: S(c.func.__name__) for c in ind}
    return sp.Matrix([par["x"], par["y"]]).jacobian(ind).subs(flat)


def test_back_stance_jacobian_eq_2_27_corrected():
    J = _stance_jacobian("back_stance")
    # Eq. 2.27 prints [[-l_b sin(g) - L sin(th), -l_b sin(g), -sin(g)],
    #                  [-l_b cos(g) + L sin(th), -l_b cos(g),  cos(g)]]:
    # sin and cos are swapped in the first two columns (and L sin(th) should
    # be L cos(th) in the second row).
    J_ok = sp.Matrix([
        [-l_b * sp.cos(gb) - L * sp.sin(theta), -l_b * sp.cos(gb), -sp.sin(gb)],
        [-l_b * sp.sin(gb) + L * sp.cos(theta), -l_b * sp.sin(gb), sp.cos(gb)],
    ])
    J_printed = sp.Matrix([
        [-l_b * sp.sin(gb) - L * sp.sin(theta), -l_b * sp.sin(gb), -sp.sin(gb)],
        [-l_b * sp.cos(gb) + L * sp.sin(theta), -l_b * sp.cos(gb), sp.cos(gb)],
    ])
    assert_matrix_equal(J, J_ok, "J_1")
    assert differs(J, J_printed)


def test_front_stance_jacobian_eq_2_41_corrected():
    J = _stance_jacobian("front_stance")
    # Eq. 2.41 is a verbatim copy of Eq. 2.27 (back-leg symbols l_b, phi_b and
    # the same sin/cos swap).  Differentiating Eq. 2.38 gives:
    J_ok = sp.Matrix([
        [-l_f * sp.cos(gf) + L * sp.sin(theta), -l_f * sp.cos(gf), -sp.sin(gf)],
        [-l_f * sp.sin(gf) - L * sp.cos(theta), -l_f * sp.sin(gf), sp.cos(gf)],
    ])
    assert_matrix_equal(J, J_ok, "J_1")


# Appendix A, transcribed from the thesis (Matlab syntax).  The OCR of the back
# stance prints "-10" for "-l0"; double stance V3 is printed with "]" for ")"
# and its k_f term breaks off before the closing ")/(2*sqrt(...))".
APPENDIX_A = {
    "back_stance": [
        "-((kb*(xBackToe+L*cos(theta)-x)*(-l0+sqrt((xBackToe+L*cos(theta)-x)^2+(L*sin(theta)-y)^2)))/sqrt((xBackToe+L*cos(theta)-x)^2+(L*sin(theta)-y)^2))",
        "g*m-(kb*(-l0+sqrt((xBackToe+L*cos(theta)-x)^2+(L*sin(theta)-y)^2))*(L*sin(theta)-y))/sqrt((xBackToe+L*cos(theta)-x)^2+(L*sin(theta)-y)^2)",
        "(kb*(-l0+sqrt((xBackToe+L*cos(theta)-x)^2+(L*sin(theta)-y)^2))*(-2*L*sin(theta)*(xBackToe+L*cos(theta)-x)+2*L*cos(theta)*(L*sin(theta)-y)))/(2*sqrt((xBackToe+L*cos(theta)-x)^2+(L*sin(theta)-y)^2))",
    ],
    "front_stance": [
        "-((kf*(xFrontToe-L*cos(theta)-x)*(-l0+sqrt((xFrontToe-L*cos(theta)-x)^2 + (L*sin(theta)+y)^2)))/sqrt((xFrontToe-L*cos(theta)-x)^2 + (L*sin(theta)+y)^2))",
        "g*m+(kf*(L*sin(theta)+y)*(-l0+sqrt((xFrontToe-L*cos(theta)-x)^2 + (L*sin(theta)+y)^2)))/sqrt((xFrontToe-L*cos(theta)-x)^2 + (L*sin(theta)+y)^2)",
        "(kf*(2*L*sin(theta)*(xFrontToe-L*cos(theta)-x)+2*L*cos(theta)*(L*sin(theta)+y))*(-l0+sqrt((xFrontToe-L*cos(theta)-x)^2 + (L*sin(theta)+y)^2)))/(2*sqrt((xFrontToe-L*cos(theta)-x)^2 + (L*sin(theta)+y)^2))",
    ],
    "double_stance": [
        "-((kb*(xBackToe+L*cos(theta)-x)*(-l0+sqrt((xBackToe+L*cos(theta)-x)^2+(L*sin(theta)-y)^2)))/sqrt((xBackToe+L*cos(theta)-x)^2+(L*sin(theta)-y)^2))-(kf*(K+xBackToe-L*cos(theta)-x)*(-l0+sqrt((K+xBackToe-L*cos(theta)-x)^2+(L*sin(theta)+y)^2)))/sqrt((K+xBackToe-L*cos(theta)-x)^2+(L*sin(theta)+y)^2)",
        "g*m-(kb*(-l0+sqrt((xBackToe+L*cos(theta)-x)^2+(L*sin(theta)-y)^2))*(L*sin(theta)-y))/sqrt((xBackToe+L*cos(theta)-x)^2+(L*sin(theta)-y)^2)+(kf*(L*sin(theta)+y)*(-l0+sqrt((K+xBackToe-L*cos(theta)-x)^2+(L*sin(theta)+y)^2)))/sqrt((K+xBackToe-L*cos(theta)-x)^2+(L*sin(theta)+y)^2)",
        # printed: ...(L*sin(theta)-y)^2])+(kf*(...)*(-l0+sqrt((K+xBackToe-L*cos(theta)-x)^2+(L*sin(theta)+y)^2])
        # (unbalanced); completed with the denominator of the front-stance V3:
        "(kb*(-l0+sqrt((xBackToe+L*cos(theta)-x)^2+(L*sin(theta)-y)^2))*(-2*L*sin(theta)*(xBackToe+L*cos(theta)-x)+2*L*cos(theta)*(L*sin(theta)-y)))/(2*sqrt((xBackToe+L*cos(theta)-x)^2+(L*sin(theta)-y)^2))+(kf*(2*L*sin(theta)*(K+xBackToe-L*cos(theta)-x)+2*L*cos(theta)*(L*sin(theta)+y))*(-l0+sqrt((K+xBackToe-L*cos(theta)-x)^2+(L*sin(theta)+y)^2)))/(2*sqrt((K+xBackToe-L*cos(theta)-x)^2+(L*sin(theta)+y)^2))",
    ],
}


def matlab(s: str) -> sp.Expr:
    loc = dict(LOCAL, kb=k_b, kf=k_f, xBackToe=x_toe_b, xFrontToe=x_toe_f, K=x_toe_f - x_toe_b)
    return sp.parse_expr(s.replace("^", "**"), local_dict=loc)


@pytest.mark.parametrize("phase", ["back_stance", "front_stance", "double_stance"])
def test_cartesian_V_matches_appendix_A(phase):
    # Appendix A: M xdd + V(x) = 0 for b = tau = 0 with M = diag(m, m, I) (A3);
    # its V collects our V + F_el + G.
    args = ("scout2", phase, "cartesian")
    assert_matrix_equal(eq(*args, "M"), sp.diag(m, m, I_), "M (A3)")
    total = eq(*args, "V") + eq(*args, "F_el") + eq(*args, "G")
    published = sp.Matrix([matlab(s) for s in APPENDIX_A[phase]])
    assert_matrix_equal(total, published, f"V ({phase})")


def test_appendix_A_double_stance_V3_as_printed_is_incomplete():
    printed = APPENDIX_A["double_stance"][2]
    cut = printed[: printed.rindex(")/(2*sqrt(")]
    assert cut.count("(") == cut.count(")") + 1  # the printed line does not close
    total = (eq("scout2", "double_stance", "cartesian", "F_el") + eq("scout2", "double_stance", "cartesian", "G"))[2]
    assert differs([total], [matlab(cut + ")")])


def _thesis_leg_cartesian(which):
    """Leg length, relative angle and their rates from Eqs. 2.31/2.32 (back)
    and 2.45/2.46 (front) -- identical to Eqs. 2.36a-g with K = x_toe_f - x_toe_b
    (and 2.36h with its cos^2 argument corrected)."""
    s_, c_ = sp.sin(theta), sp.cos(theta)
    if which == "back":
        X, Y = x_toe_b + L * c_ - x, L * s_ - y
        ln = sp.sqrt(X**2 + Y**2)
        phi = sp.atan2(X, y - L * s_) - theta
        ld = (-X * (L * theta_dot * s_ + x_dot) + Y * (L * theta_dot * c_ - y_dot)) / ln
        phid = -sp.cos(phi + theta) ** 2 * ((L * theta_dot * s_ + x_dot) / (y - L * s_)
                                            + X * (y_dot - L * theta_dot * c_) / (y - L * s_) ** 2) - theta_dot
    else:
        X, Y = x_toe_f - L * c_ - x, L * s_ + y
        ln = sp.sqrt(X**2 + Y**2)
        phi = sp.atan2(X, y + L * s_) - theta
        ld = (X * (L * theta_dot * s_ - x_dot) + Y * (L * theta_dot * c_ + y_dot)) / ln
        phid = -sp.cos(phi + theta) ** 2 * ((x_dot - L * theta_dot * s_) / (y + L * s_)
                                            + X * (y_dot + L * theta_dot * c_) / (y + L * s_) ** 2) - theta_dot
    return ln, phi, ld, phid


@pytest.mark.parametrize("phase,coords", [("double_flight", "cartesian"), ("back_stance", "joint"),
                                          ("back_stance", "cartesian"), ("double_stance", "cartesian"),
                                          ("front_stance", "joint"), ("front_stance", "cartesian")])
def test_scout2_lagrangian_dissipation_power_match_thesis(phase, coords):
    """Eqs. 2.17, 2.25, 2.35, 2.39 restricted to the constraint surface."""
    from stridemap.derive.core import flattener

    model = MODELS["scout2"]()
    ph = make_phase(model, phase, coords)
    flat = flattener(model.coordinates)
    en = {k_: flat(v) for k_, v in ph.energies().items()}
    legs = {"double_flight": (), "back_stance": ("back",), "front_stance": ("front",),
            "double_stance": ("back", "front")}[phase]
    stiff = {"back": k_b, "front": k_f}
    torque = {"back": tau_b, "front": tau_f}
    if coords == "cartesian":
        xd, yd, yy = x_dot, y_dot, y
        kin = {leg: _thesis_leg_cartesian(leg) for leg in legs}
    else:
        (leg,) = legs
        lq, pq = (l_b, phi_b) if leg == "back" else (l_f, phi_f)
        sgn = 1 if leg == "back" else -1
        # Eq. 2.22 / 2.38 and their time derivative (the corrected Eq. 2.27 / 2.41)
        xx = (x_toe_b if leg == "back" else x_toe_f) - lq * sp.sin(pq + theta) + sgn * L * sp.cos(theta)
        yy = lq * sp.cos(pq + theta) + sgn * L * sp.sin(theta)
        qv = [theta, pq, lq]
        qdv = [theta_dot, S(f"{pq}_dot"), S(f"{lq}_dot")]
        xd = sum(sp.diff(xx, a) * ad for a, ad in zip(qv, qdv))
        yd = sum(sp.diff(yy, a) * ad for a, ad in zip(qv, qdv))
        kin = {leg: (lq, pq, qdv[2], qdv[1])}
    T = m * (xd**2 + yd**2) / 2 + I_ * theta_dot**2 / 2
    Vs = sum(stiff[leg] * (l0 - kin[leg][0]) ** 2 / 2 for leg in legs)
    Delta = sum(b * kin[leg][2] ** 2 / 2 for leg in legs)
    Pi = sum(kin[leg][3] * torque[leg] for leg in legs)
    assert is_zero(en["T"] - T)
    assert is_zero(en["V_gravity"] - m * g * yy)
    assert is_zero(en["V_springs"] - Vs)
    assert is_zero(en["Delta"] - Delta)
    assert is_zero(en["Pi"] - Pi)


@pytest.mark.slow
@pytest.mark.parametrize("model_name,phase,coords", [
    ("slip", "stance", "joint"), ("slip", "stance", "cartesian"),
    ("scout2", "back_stance", "joint"), ("scout2", "back_stance", "cartesian"),
    ("scout2", "front_stance", "joint"), ("scout2", "double_stance", "cartesian")])
def test_power_and_dissipation_equal_physical_forces(model_name, phase, coords):
    """Q = dPi/dqd - dDelta/dqd (Eq. 2.2) equals the virtual work of the
    physical loads: a damper force -b ldot along each stance leg at its hip,
    and the hip torque tau acting on the leg (+tau) and on the torso (-tau).
    Full Euler-Lagrange equations from LagrangesMethod(forcelist=...) are
    compared with M qdd + V + F_u qd + F_el + G - E tau."""
    from sympy.physics.mechanics import LagrangesMethod, Point, ReferenceFrame
    from stridemap.derive.core import flattener, t

    model = MODELS[model_name]()
    ph = make_phase(model, phase, coords)
    pe = ph.derive()
    N, O = model.inertial, model.origin
    en = ph.energies()
    forces = []
    for name in ph.stance:
        leg = model.legs[name]
        hip = ph.substitute(leg.hip.pos_from(O).to_matrix(N))
        u = ph.substitute(leg.frame.y.to_matrix(N))  # unit vector toe -> hip
        ldot = ph.substitute(leg.length.diff(t))
        P = Point(f"P_{name}")
        P.set_vel(N, hip[0].diff(t) * N.x + hip[1].diff(t) * N.y)
        forces.append((P, -model.damping * ldot * (u[0] * N.x + u[1] * N.y)))
        if leg.torque is not None:
            Lf = ReferenceFrame(f"Leg_{name}")
            Lf.set_ang_vel(N, ph.substitute(leg.gamma.diff(t)) * N.z)
            Bf = ReferenceFrame(f"Body_{name}")
            Bf.set_ang_vel(N, ph.substitute((leg.gamma - leg.angle).diff(t)) * N.z)
            forces += [(Lf, leg.torque * N.z), (Bf, -leg.torque * N.z)]
    lm = LagrangesMethod(en["T"] - en["V_gravity"] - en["V_springs"], ph.independent,
                         forcelist=forces, frame=N)
    eom = lm.form_lagranges_equations()
    flat = flattener(model.coordinates)
    qdd = [S(c.func.__name__ + "_ddot") for c in ph.independent]
    eom = eom.subs({c.diff(t, 2): a for c, a in zip(ph.independent, qdd)}).applyfunc(flat)
    ours = pe.residual(qdd)
    rng = np.random.default_rng(11)
    for _ in range(3):
        point = {s_: sp.Float(rng.uniform(0.2, 0.9)) for s_ in sorted((eom.free_symbols | ours.free_symbols), key=str)}
        a = np.array([complex(e.subs(point).evalf(30)) for e in eom])
        c = np.array([complex(e.subs(point).evalf(30)) for e in ours])
        assert np.allclose(a, c, rtol=1e-12, atol=1e-12), (a, c)


# ----------------------------------------------------------------------------
# holonomic constraints (Eqs. 2.5, 2.22, 2.33, 2.38)
# ----------------------------------------------------------------------------
def _thesis_constraints(model, phase):
    c = {n: coord(model, n) for n in [cc.func.__name__ for cc in model.coordinates]}
    if model.name == "slip":
        X, Y, lt, gt = c["x"], c["y"], c["l"], c["gamma"]
        return [X - (x_toe - lt * sp.sin(gt)), Y - lt * sp.cos(gt)]  # Eq. 2.5
    X, Y, th = c["x"], c["y"], c["theta"]
    pb, lb, pf, lf = c["phi_b"], c["l_b"], c["phi_f"], c["l_f"]
    back = [X - (x_toe_b - lb * sp.sin(pb + th) + L * sp.cos(th)),  # Eq. 2.22
            Y - (lb * sp.cos(pb + th) + L * sp.sin(th))]
    front = [X - (x_toe_f - lf * sp.sin(pf + th) - L * sp.cos(th)),  # Eq. 2.38
             Y - (lf * sp.cos(pf + th) - L * sp.sin(th))]
    K = x_toe_f - x_toe_b
    double = [X - (x_toe_b + L * sp.cos(th) - lb * sp.sin(pb + th)),  # Eq. 2.33
              Y - (L * sp.sin(th) + lb * sp.cos(pb + th)),
              K - (2 * L * sp.cos(th) + lf * sp.sin(pf + th) - lb * sp.sin(pb + th)),
              2 * L * sp.sin(th) - lf * sp.cos(pf + th) + lb * sp.cos(pb + th)]
    return {"back_stance": back, "front_stance": front, "double_stance": double}[phase]


@pytest.mark.parametrize("model_name", ["slip", "scout2"])
def test_thesis_constraints_hold_under_parametrisation(model_name):
    model = MODELS[model_name]()
    n = 0
    for ph in phases(model):
        if not ph.stance:
            continue
        h = _thesis_constraints(model, ph.name)
        assert all(r == 0 for r in ph.constraint_residuals(h)), (ph.name, ph.coords)
        n += 1
    assert n == (2 if model_name == "slip" else 5)


def test_wrong_parametrisation_is_rejected():
    model = MODELS["scout2"]()

    class Broken(Phase):
        def _parametrise(self):
            sol = super()._parametrise()
            lb = coord(self.model, "l_b")
            sol[lb] = sol[lb] + self.model.rest_length / 100  # off by 1 % of l0
            return sol

    with pytest.raises(DerivationError, match="constraint"):
        Broken(model, "back_stance", "cartesian", ("back",), model.cartesian)


# ----------------------------------------------------------------------------
# numerical checks on the generated casadi modules
# ----------------------------------------------------------------------------
RNG_SEED = 20240611


def scout2_params(rng, damping=True):
    return np.array([rng.uniform(10, 30), rng.uniform(0.5, 2.0), rng.uniform(0.2, 0.4),
                     rng.uniform(0.3, 0.4), rng.uniform(1e3, 1e4), rng.uniform(1e3, 1e4),
                     rng.uniform(10, 60) if damping else 0.0, 9.81])


def slip_params(rng, damping=True):
    return np.array([rng.uniform(50, 100), rng.uniform(0.8, 1.2), rng.uniform(1e4, 3e4),
                     rng.uniform(50, 500) if damping else 0.0, 9.81])


def dm(v):
    return ca.DM(np.asarray(v, dtype=float).reshape(-1, 1))


def num(v):
    return np.array(ca.DM(v), dtype=float)


def accel_from_joint(mod, phase, qj, qdj, toe, p, tau):
    """Cartesian acceleration implied by the joint-space dynamics."""
    n = len(qj)
    Q, Qd = ca.SX.sym("qj", n), ca.SX.sym("qdj", n)
    A = ca.SX.sym("a", n)
    _, qd_c = getattr(mod, f"{phase}_joint_to_cartesian")(Q, Qd, dm(toe), dm(p))
    acc = ca.jtimes(qd_c, Q, Qd) + ca.jtimes(qd_c, Qd, A)
    f = ca.Function("acc", [Q, Qd, A], [acc])
    qdd_j = mod.REGISTRY[(phase, "joint")](dm(qj), dm(qdj), dm(toe), dm(p), dm(tau))["qdd"]
    return num(f(dm(qj), dm(qdj), qdd_j)).ravel()


def close(a, b, tol=1e-12):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, (a.shape, b.shape)
    if a.size == 0:
        return True
    scale = max(1.0, np.max(np.abs(a)), np.max(np.abs(b)))
    return np.max(np.abs(a - b)) <= tol * scale


@pytest.mark.parametrize("phase", ["back_stance", "front_stance"])
def test_scout2_joint_and_cartesian_accelerations_agree(phase):
    mod = gen("scout2")
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        p = scout2_params(rng)
        qj = [rng.uniform(-0.5, 0.5), rng.uniform(-0.7, 0.7), rng.uniform(0.6, 1.0) * p[3]]
        qdj = rng.uniform(-3, 3, 3)
        toe = rng.uniform(-1, 1, 2)
        tau = rng.uniform(-10, 10, 2)
        q, qd = getattr(mod, f"{phase}_joint_to_cartesian")(dm(qj), dm(qdj), dm(toe), dm(p))
        a_c = num(mod.REGISTRY[(phase, "cartesian")](q, qd, dm(toe), dm(p), dm(tau))["qdd"]).ravel()
        a_j = accel_from_joint(mod, phase, qj, qdj, toe, p, tau)
        assert close(a_c, a_j), (a_c, a_j)
        # and the leg kinematics recover the joint state (gamma = phi + theta)
        leg = mod.leg_back if phase == "back_stance" else mod.leg_front
        lv, gv, ldv, gdv = (float(v) for v in leg(q, qd, dm(toe), dm(p)))
        assert close([lv, gv, ldv, gdv], [qj[2], qj[1] + qj[0], qdj[2], qdj[1] + qdj[0]])


def test_slip_joint_and_cartesian_accelerations_agree():
    mod = gen("slip")
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        p = slip_params(rng)
        qj = [rng.uniform(0.6, 1.0) * p[1], rng.uniform(-0.8, 0.8)]
        qdj = rng.uniform(-3, 3, 2)
        toe = rng.uniform(-1, 1, 1)
        q, qd = mod.stance_joint_to_cartesian(dm(qj), dm(qdj), dm(toe), dm(p))
        a_c = num(mod.REGISTRY[("stance", "cartesian")](q, qd, dm(toe), dm(p), ca.DM(0, 1))["qdd"]).ravel()
        a_j = accel_from_joint(mod, "stance", qj, qdj, toe, p, np.zeros(0))
        assert close(a_c, a_j), (a_c, a_j)
        lv, gv, ldv, gdv = (float(v) for v in mod.leg(q, qd, dm(toe), dm(p)))
        assert close([lv, gv, ldv, gdv], [qj[0], qj[1], qdj[0], qdj[1]])


def test_double_stance_is_superposition_of_single_stances():
    mod = gen("scout2")
    rng = np.random.default_rng(RNG_SEED + 1)
    for _ in range(10):
        p = scout2_params(rng)
        q, qd, toe, tau = dm([0.1, 0.3, rng.uniform(-0.3, 0.3)]), dm(rng.uniform(-2, 2, 3)), dm(rng.uniform(-0.5, 0.5, 2)), dm(rng.uniform(-5, 5, 2))
        d = mod.double_stance_cartesian(q, qd, toe, p, tau)
        bk = mod.back_stance_cartesian(q, qd, toe, p, tau)
        fr = mod.front_stance_cartesian(q, qd, toe, p, tau)
        for key in ("F_el", "F_u", "E"):
            assert close(num(d[key]), num(bk[key]) + num(fr[key])), key
        assert close(num(d["G"]), num(bk["G"]))


def _leg_rates(mod, q, qd, toe, p, legs):
    out = []
    for leg in legs:
        fn = {"leg": getattr(mod, "leg", None), "back": getattr(mod, "leg_back", None),
              "front": getattr(mod, "leg_front", None)}[leg]
        _, _, ldv, gdv = (float(v) for v in fn(q, qd, toe, p))
        out.append((ldv, gdv))
    return out


def power_balance_cases():
    for phase, coords in [("flight", "cartesian"), ("stance", "joint"), ("stance", "cartesian")]:
        yield "slip", phase, coords
    for phase, coords in [("double_flight", "cartesian"), ("back_stance", "joint"), ("back_stance", "cartesian"),
                          ("double_stance", "cartesian"), ("front_stance", "joint"), ("front_stance", "cartesian")]:
        yield "scout2", phase, coords


STANCE = {"flight": (), "stance": ("leg",), "double_flight": (), "back_stance": ("back",),
          "front_stance": ("front",), "double_stance": ("back", "front")}


def _random_state(model, phase, coords, rng, p):
    if model == "slip":
        if coords == "joint":
            return [rng.uniform(0.6, 1.0) * p[1], rng.uniform(-0.8, 0.8)], rng.uniform(-3, 3, 2), rng.uniform(-1, 1, 1)
        return [rng.uniform(-0.5, 0.5), rng.uniform(0.6, 1.0) * p[1]], rng.uniform(-3, 3, 2), rng.uniform(-0.5, 0.5, 1)
    if coords == "joint":
        return [rng.uniform(-0.5, 0.5), rng.uniform(-0.7, 0.7), rng.uniform(0.6, 1.0) * p[3]], rng.uniform(-3, 3, 3), rng.uniform(-1, 1, 2)
    th = rng.uniform(-0.4, 0.4)
    yy = p[3] * 0.9 + abs(p[2] * np.sin(th))
    toe = np.array([-p[2] + rng.uniform(-0.1, 0.1), p[2] + rng.uniform(-0.1, 0.1)])
    return [0.0, yy, th], rng.uniform(-3, 3, 3), toe


@pytest.mark.parametrize("damped", [False, True], ids=["conservative", "damped_actuated"])
@pytest.mark.parametrize("model,phase,coords", list(power_balance_cases()))
def test_power_balance(model, phase, coords, damped):
    """dE/dt along f equals -b sum(ldot^2) + sum(tau phidot); zero when b = tau = 0."""
    mod = gen(model)
    rng = np.random.default_rng(RNG_SEED + 7)
    fn = mod.REGISTRY[(phase, coords)]
    n = len(mod.PHASES[phase][coords])
    ninp = len(mod.INPUTS)
    Q, Qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    for _ in range(10):
        p = scout2_params(rng, damped) if model == "scout2" else slip_params(rng, damped)
        q, qd, toe = _random_state(model, phase, coords, rng, p)
        tau = rng.uniform(-10, 10, ninp) if damped else np.zeros(ninp)
        r = fn(Q, Qd, dm(toe), dm(p), dm(tau))
        dE = ca.Function("dE", [Q, Qd], [ca.jtimes(r["energy"], Q, Qd) + ca.jtimes(r["energy"], Qd, r["qdd"])])
        val = float(dE(dm(q), dm(qd)))
        # expected power: damping and torques of the stance legs
        if coords == "joint":
            qc, qdc = getattr(mod, f"{phase}_joint_to_cartesian")(dm(q), dm(qd), dm(toe), dm(p))
        else:
            qc, qdc = dm(q), dm(qd)
        theta_dot = float(qdc[2]) if model == "scout2" else 0.0
        expected, scale = 0.0, 0.0
        for j, (ldv, gdv) in enumerate(_leg_rates(mod, qc, qdc, dm(toe), dm(p), STANCE[phase])):
            leg = STANCE[phase][j]
            expected -= p[-2] * ldv**2
            scale += p[-2] * ldv**2
            if model == "scout2":
                t_ = tau[0] if leg == "back" else tau[1]
                expected += t_ * (gdv - theta_dot)
                scale += abs(t_ * (gdv - theta_dot))
        # scale of the individual power terms, to make the tolerance relative
        T = ca.Function("T", [Q, Qd], [ca.jtimes(r["energy"], Q, Qd)])
        scale += abs(float(T(dm(q), dm(qd)))) + 1.0
        assert abs(val - expected) <= 1e-12 * scale, (val, expected, scale)


def test_power_balance_symbolic_joint_space():
    """Symbolic power balance in joint space with the thesis's energy
    E = 1/2 qd' M qd + m g y + 1/2 k (l - l0)^2:  dE/dt = -b ldot^2 + tau phidot."""
    for model, phase, leg_l, leg_phi, tau_s, kk, qnames in [
        ("slip", "stance", l, gamma, 0, k, ["l", "gamma"]),
        ("scout2", "back_stance", l_b, phi_b, tau_b, k_b, ["theta", "phi_b", "l_b"]),
        ("scout2", "front_stance", l_f, phi_f, tau_f, k_f, ["theta", "phi_f", "l_f"]),
    ]:
        args = (model, phase, "joint")
        Mm = eq(*args, "M")
        qv = sp.Matrix([S(n) for n in qnames])
        qdv = sp.Matrix([S(n + "_dot") for n in qnames])
        if model == "slip":
            ypos = l * sp.cos(gamma)
            taus = sp.zeros(0, 1)
        else:
            ypos = (L * sp.sin(theta) + l_b * sp.cos(gb)) if phase == "back_stance" else (-L * sp.sin(theta) + l_f * sp.cos(gf))
            taus = sp.Matrix([tau_b, tau_f])
        energy = (qdv.T * Mm * qdv)[0, 0] / 2 + m * g * ypos + kk * (leg_l - l0) ** 2 / 2
        rhs = eq(*args, "E") * taus - eq(*args, "V") - eq(*args, "F_u") * qdv - eq(*args, "F_el") - eq(*args, "G")
        # dE/dt = dE/dq . qd + dE/dqd . qdd, and dE/dqd = M qd, so the second
        # term is qd' M qdd = qd' rhs: no inverse of M needed.
        dEdt = (sp.Matrix([energy]).jacobian(qv) * qdv)[0, 0] + (qdv.T * rhs)[0, 0]
        expected = -b * S(str(leg_l) + "_dot") ** 2 + tau_s * S(str(leg_phi) + "_dot")
        assert sp.simplify(sp.expand(dEdt - expected)) == 0, (model, phase)


def test_generated_functions_match_json():
    """The casadi code and the JSON dump encode the same expressions."""
    rng = np.random.default_rng(RNG_SEED + 3)
    for model in ("slip", "scout2"):
        mod = gen(model)
        data = equations(model)
        assert set(data) == set(mod.PHASES)
        for phase, cs in data.items():
            assert set(cs) == set(mod.PHASES[phase])
            for coords, d in cs.items():
                assert tuple(d["q"]) == mod.PHASES[phase][coords]
                p = scout2_params(rng) if model == "scout2" else slip_params(rng)
                q, qd, toe = _random_state(model, phase, coords, rng, p)
                tau = rng.uniform(-10, 10, len(mod.INPUTS))
                r = mod.REGISTRY[(phase, coords)](dm(q), dm(qd), dm(toe), dm(p), dm(tau))
                subs = dict(zip([S(n) for n in mod.PARAMS], p))
                subs |= dict(zip([S(n) for n in mod.TOES], toe))
                subs |= dict(zip([S(n) for n in mod.INPUTS], tau))
                subs |= dict(zip([S(n) for n in d["q"]], q))
                subs |= dict(zip([S(n + "_dot") for n in d["q"]], qd))
                for key in ("M", "V", "F_u", "F_el", "G", "E"):
                    ref = np.array(eq(model, phase, coords, key).subs(subs).evalf(), dtype=float)
                    got = num(r[key]).reshape(ref.shape)
                    assert close(got, ref), (model, phase, coords, key)
                # qdd solves Eq. (2.3)
                Mv = num(r["M"])
                res = Mv @ num(r["qdd"]) + num(r["V"]) + num(r["F_u"]) @ np.asarray(qd).reshape(-1, 1) \
                    + num(r["F_el"]) + num(r["G"]) - num(r["E"]) @ tau.reshape(-1, 1)
                assert close(res, 0 * res, 1e-10), (model, phase, coords)


def test_generated_functions_accept_sx_and_mx():
    for model in ("slip", "scout2"):
        mod = gen(model)
        nt, npar, ninp = len(mod.TOES), len(mod.PARAMS), len(mod.INPUTS)
        rng = np.random.default_rng(1)
        for (phase, coords), fn in mod.REGISTRY.items():
            n = len(mod.PHASES[phase][coords])
            vals = [rng.uniform(0.1, 0.3, n), rng.uniform(-1, 1, n), rng.uniform(-0.1, 0.1, nt),
                    scout2_params(rng) if model == "scout2" else slip_params(rng), rng.uniform(-1, 1, ninp)]
            outs = []
            for kind in (ca.SX, ca.MX):
                syms = [kind.sym("q", n), kind.sym("qd", n), kind.sym("toe", nt), kind.sym("p", npar), kind.sym("tau", ninp)]
                r = fn(*syms)
                assert r["E"].shape == (n, ninp) and r["M"].shape == (n, n)
                f = ca.Function("f", syms, [r["qdd"], r["energy"], r["M"], r["F_u"], r["E"]])
                outs.append([num(o) for o in f(*[dm(v) for v in vals])])
            for a, b_ in zip(*outs):
                assert close(a, b_)


def test_events_and_kinematics_match_thesis_formulas():
    """Eqs. 2.31, 2.32, 2.36, 2.45, 2.46 and 2.48, evaluated numerically."""
    mod = gen("scout2")
    rng = np.random.default_rng(RNG_SEED + 5)
    for _ in range(10):
        p = scout2_params(rng)
        Lv, l0v = p[2], p[3]
        xv, yv, th = rng.uniform(-0.2, 0.2), rng.uniform(0.3, 0.4), rng.uniform(-0.3, 0.3)
        xd, yd, thd = rng.uniform(-2, 2, 3)
        xb, xf = -Lv + rng.uniform(-0.1, 0.1), Lv + rng.uniform(-0.1, 0.1)
        q, qd, toe = dm([xv, yv, th]), dm([xd, yd, thd]), dm([xb, xf])
        s, c = np.sin(th), np.cos(th)
        # back leg, Eqs. 2.31 / 2.32 (= 2.36a,c,e,g)
        Xb, Yb = xb + Lv * c - xv, Lv * s - yv
        lb = np.hypot(Xb, Yb)
        phib = np.arctan2(Xb, yv - Lv * s) - th
        lbd = (-Xb * (Lv * thd * s + xd) + Yb * (Lv * thd * c - yd)) / lb
        phibd = -np.cos(phib + th) ** 2 * ((Lv * thd * s + xd) / (yv - Lv * s)
                                           + Xb * (yd - Lv * thd * c) / (yv - Lv * s) ** 2) - thd
        got = [float(v) for v in mod.leg_back(q, qd, toe, dm(p))]
        assert close(got, [lb, phib + th, lbd, phibd + thd])
        # front leg, Eqs. 2.45 / 2.46 (= 2.36b,d,f with K = x_toe_f - x_toe_b)
        Xf, Yf = xf - Lv * c - xv, Lv * s + yv
        lf = np.hypot(Xf, Yf)
        phif = np.arctan2(Xf, yv + Lv * s) - th
        lfd = (Xf * (Lv * thd * s - xd) + Yf * (Lv * thd * c + yd)) / lf
        phifd = -np.cos(phif + th) ** 2 * ((xd - Lv * thd * s) / (yv + Lv * s)
                                           + Xf * (yd + Lv * thd * c) / (yv + Lv * s) ** 2) - thd
        got = [float(v) for v in mod.leg_front(q, qd, toe, dm(p))]
        assert close(got, [lf, phif + th, lfd, phifd + thd])
        # Eq. 2.36h prints cos^2(phi_b + theta) instead of cos^2(phi_f + theta)
        phifd_printed = -np.cos(phib + th) ** 2 * ((xd - Lv * thd * s) / (yv + Lv * s)
                                                   + Xf * (yd + Lv * thd * c) / (yv + Lv * s) ** 2) - thd
        assert not close([got[3]], [phifd_printed + thd], 1e-6)
        # hips and events, Eq. 2.48
        assert close([float(v) for v in mod.hip_back(q, dm(p))], [xv - Lv * c, yv - Lv * s])
        assert close([float(v) for v in mod.hip_front(q, dm(p))], [xv + Lv * c, yv + Lv * s])
        gtd = rng.uniform(-0.5, 0.5)
        assert close([float(mod.touchdown_back(q, dm(p), gtd))], [yv - Lv * s - l0v * np.cos(gtd)])
        assert close([float(mod.touchdown_front(q, dm(p), gtd))], [yv + Lv * s - l0v * np.cos(gtd)])
        assert close([float(mod.liftoff_back(q, toe, dm(p)))], [l0v - lb])
        assert close([float(mod.liftoff_front(q, toe, dm(p)))], [l0v - lf])
        assert float(mod.apex(qd)) == yd
    # SLIP events, Eqs. 2.10 / 2.11
    smod = gen("slip")
    p = slip_params(rng)
    q, qd, toe = dm([0.1, 0.9]), dm([3.0, -0.5]), dm([0.3])
    assert close([float(smod.touchdown(q, dm(p), 0.2))], [0.9 - p[1] * np.cos(0.2)])
    assert close([float(smod.liftoff(q, toe, dm(p)))], [p[1] - np.hypot(0.2, 0.9)])
    lv, gv, _, _ = (float(v) for v in smod.leg(q, qd, toe, dm(p)))
    assert close([lv, gv], [np.hypot(0.2, 0.9), np.arctan2(0.2, 0.9)])
    assert float(smod.apex(qd)) == -0.5


def test_module_metadata_contract():
    s2, sl = gen("scout2"), gen("slip")
    assert (sl.NAME, sl.PARAMS, sl.TOES, sl.INPUTS) == ("slip", ("m", "l0", "k", "b", "g"), ("x_toe",), ())
    assert (s2.NAME, s2.PARAMS, s2.TOES, s2.INPUTS) == (
        "scout2", ("m", "I", "L", "l0", "k_b", "k_f", "b", "g"), ("x_toe_b", "x_toe_f"), ("tau_b", "tau_f"))
    assert sl.PHASES == {"flight": {"cartesian": ("x", "y")},
                         "stance": {"joint": ("l", "gamma"), "cartesian": ("x", "y")}}
    assert s2.PHASES == {
        "double_flight": {"cartesian": ("x", "y", "theta")},
        "back_stance": {"joint": ("theta", "phi_b", "l_b"), "cartesian": ("x", "y", "theta")},
        "double_stance": {"cartesian": ("x", "y", "theta")},
        "front_stance": {"joint": ("theta", "phi_f", "l_f"), "cartesian": ("x", "y", "theta")},
    }
    for mod in (s2, sl):
        assert set(mod.REGISTRY) == {(p, c) for p, cs in mod.PHASES.items() for c in cs}
        for (p, c), fn in mod.REGISTRY.items():
            assert fn is getattr(mod, f"{p}_{c}")
    text = (GEN / "equations" / "scout2.json").read_text()
    assert text == json.dumps(json.loads(text), indent=1, sort_keys=True) + "\n"


# ----------------------------------------------------------------------------
# hygiene: no sympy at run time, generated/ not stale
# ----------------------------------------------------------------------------
def _imports(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


DERIVE = ROOT / "src" / "stridemap" / "derive"


def test_runtime_code_never_imports_sympy():
    # stridemap.derive (the derivation layer, the `derive` extra) is the one place sympy lives
    files = sorted(f for f in (ROOT / "src").rglob("*.py") if DERIVE not in f.parents) + sorted(GEN.glob("*.py"))
    assert files
    offenders = [str(f.relative_to(ROOT)) for f in files
                 if any(m == "sympy" or m.startswith("sympy.") for m in _imports(f))]
    assert offenders == []
    for f in GEN.glob("*.py"):
        if f.name != "__init__.py":
            # casadi, and the shared helpers emitted once as generated/_support.py
            assert set(_imports(f)) <= {"casadi", "stridemap._generated._support"}, f


def test_generated_modules_work_without_sympy():
    code = (
        "import sys, importlib.util\n"
        "sys.modules['sympy'] = None\n"
        "import casadi as ca\n"
        f"for name in ('slip', 'scout2'):\n"
        f"    spec = importlib.util.spec_from_file_location(name, r'{GEN}/' + name + '.py')\n"
        "    mod = importlib.util.module_from_spec(spec); spec.loader.exec_module(mod)\n"
        "    for (ph, c), fn in mod.REGISTRY.items():\n"
        "        n = len(mod.PHASES[ph][c])\n"
        "        fn(ca.SX.sym('q', n), ca.SX.sym('qd', n), ca.SX.sym('t', len(mod.TOES)),\n"
        "           ca.SX.sym('p', len(mod.PARAMS)), ca.SX.sym('u', len(mod.INPUTS)))\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "ok"


def test_stridemap_imports_without_sympy():
    """Everything but stridemap.derive works without sympy; stridemap.derive says what to install."""
    code = (
        "import sys\n"
        "sys.modules['sympy'] = None\n"
        "import stridemap, stridemap.cli.app, stridemap.solvers.fixedpoint, stridemap.core.model\n"
        "assert stridemap.get_model('slip').params_type is stridemap.core.params.SlipParams\n"
        "try:\n"
        "    import stridemap.derive\n"
        "except ImportError as exc:\n"
        "    print(exc)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "pip install 'stridemap[derive]'" in out.stdout


def _builtin_outputs():
    from stridemap.derive.models import builtin_templates
    from stridemap.derive import load_template
    names = [load_template(p).name for p in builtin_templates()]
    return sorted(["_support.py", *(f"{n}.py" for n in names), *(f"equations/{n}.json" for n in names)])


def test_every_builtin_template_is_generated():
    produced = sorted(str(p.relative_to(GEN)) for p in GEN.rglob("*") if p.is_file()
                      and p.name != "__init__.py" and "__pycache__" not in p.parts)
    assert produced == _builtin_outputs()


def test_generated_support_is_current():
    """generated/_support.py is what `make derive` writes. Staleness of every generated module (the
    built-ins and the examples, derived twice under two hash seeds) is checked per template in
    tests/core/test_templates_generic.py."""
    from stridemap.derive.codegen import SUPPORT
    assert (GEN / "_support.py").read_text() == SUPPORT, "generated/_support.py is stale, run `make derive`"
