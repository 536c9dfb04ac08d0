"""Derive every model and phase and write generated/.

Usage:  python derive/build.py --out generated

Writes, for each model (slip, scout2):
  <out>/<model>.py              casadi-building module (imports casadi only)
  <out>/equations/<model>.json  the matrices of Eq. (2.3) as sympy strings
Output is deterministic (the script pins PYTHONHASHSEED and re-executes
itself if needed), so running it twice gives byte-identical files.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

if os.environ.get("PYTHONHASHSEED") != "0":  # pragma: no cover - re-exec once
    os.environ["PYTHONHASHSEED"] = "0"
    os.execv(sys.executable, [sys.executable, *sys.argv])

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import sympy as sp  # noqa: E402

from derive.codegen import HEADER, SUPPORT, Emitter, dump_json, sstr  # noqa: E402
from derive.core import _flattener, t  # noqa: E402
from derive.models import MODELS, phases  # noqa: E402

TITLES = {
    "slip": ("SLIP template: flight and stance dynamics, leg kinematics and events.",
             "the SLIP model of\nthesis Sec. 2.4 (Eqs. 2.4-2.11)"),
    "scout2": ("Scout II bounding template: dynamics of the four phases, leg kinematics and events.",
               "the Scout II template of\nthesis Sec. 2.5 (Eqs. 2.12-2.48, Appendix A)"),
}

# Suffix used in generated function names for each leg, and its description.
LEG_SUFFIX = {"leg": "", "back": "_back", "front": "_front"}
LEG_LABEL = {"leg": "the SLIP leg", "back": "the back leg", "front": "the front leg"}


def flat_syms(seq):
    return [sp.Symbol(s.func.__name__) if isinstance(s, sp.Function) else s for s in seq]


def phase_function(em, model, ph, pe):
    n = len(pe.q)
    ninp = len(model.inputs)
    doc = (f"{model.name} {ph.name} phase, {ph.coords} coordinates q = ({', '.join(s.name for s in pe.q)}).\n\n"
           f"    Returns dict M, V, F_u, F_el, G, E (Eq. 2.3), qdd and energy.\n    ")
    outputs = [("M", pe.M), ("V", pe.V), ("F_u", pe.F_u), ("F_el", pe.F_el), ("G", pe.G),
               ("E", pe.E), ("energy", pe.energy)]
    unpack = [("q", list(pe.q)), ("qd", list(pe.qd)), ("toe", list(model.toes)),
              ("p", list(model.params)), ("tau", list(model.inputs))]
    rhs = "- V - F_u @ qd - F_el - G"
    if ninp:
        rhs = "E @ tau " + rhs
    tail = [f"rhs = {rhs}"]
    diag_const = all(pe.M[i, j] == 0 for i in range(n) for j in range(n) if i != j) and not (
        pe.M.free_symbols & set(pe.q))
    if diag_const:
        parts = ", ".join(f"rhs[{i}] / ({sstr(pe.M[i, i])})" for i in range(n))
        tail.append(f"qdd = ca.vertcat({parts})")
    else:
        tail.append("qdd = ca.solve(M, rhs)")
    tail.append('return {"M": M, "V": V, "F_u": F_u, "F_el": F_el, "G": G, "E": E, '
                '"qdd": qdd, "energy": energy}')
    em.function(f"{ph.name}_{ph.coords}", ["q", "qd", "toe", "p", "tau"], doc, unpack, outputs, tail,
                kind_args=["q", "qd", "toe", "p", "tau"])


def kinematics_functions(em, model, joint_phases):
    flat = _flattener(model.coordinates)
    N, O = model.inertial, model.origin
    q = flat_syms(model.cartesian)
    qd = [sp.Symbol(s.name + "_dot") for s in q]
    params = list(model.params)
    toes = list(model.toes)
    l0 = model.rest_length
    gamma_td = sp.Symbol("gamma_td")
    for name, leg in model.legs.items():
        suf = LEG_SUFFIX[name]
        hip = leg.hip.pos_from(O)
        xh, yh = flat(hip.dot(N.x)), flat(hip.dot(N.y))
        hip_name = "hip" if suf == "" else f"hip{suf}"
        if suf != "":
            em.function(hip_name, ["q", "p"], f"Hip position (x_hip, y_hip) of {LEG_LABEL[name]}.",
                        [("q", q), ("p", params)], [("x_hip", xh), ("y_hip", yh)],
                        ["return (x_hip, y_hip)"])
        ik = model.leg_inverse_kinematics(name)
        lexpr = ik[leg.length]
        gexpr = leg.gamma.subs(leg.angle, ik[leg.angle]) if leg.angle != leg.gamma else ik[leg.angle]
        out = [("l", flat(lexpr)), ("gamma", flat(gexpr)),
               ("l_dot", flat(sp.diff(lexpr, t))), ("gamma_dot", flat(sp.diff(gexpr, t)))]
        leg_name = "leg" if suf == "" else f"leg{suf}"
        em.function(leg_name, ["q", "qd", "toe", "p"],
                    f"Leg length, absolute leg angle and their rates (l, gamma, l_dot, gamma_dot) of the\n"
                    f"    {LEG_LABEL[name]} with its toe pinned, from the Cartesian state.",
                    [("q", q), ("qd", qd), ("toe", toes), ("p", params)], out,
                    ["return (l, gamma, l_dot, gamma_dot)"])
        em.function(f"touchdown{suf}", ["q", "p", "gamma_td"],
                    f"Touchdown event of {LEG_LABEL[name]}: hip height - l0 cos(gamma_td);\n"
                    f"    positive before touchdown, zero at touchdown (Eqs. 2.10, 2.48a/b).",
                    [("q", q), ("p", params)], [("value", yh - l0 * sp.cos(gamma_td))],
                    ["return value"])
        em.function(f"liftoff{suf}", ["q", "toe", "p"],
                    f"Lift-off event of {LEG_LABEL[name]}: l0 - l; positive in stance,\n"
                    f"    zero at lift-off (Eqs. 2.11, 2.48c/d).",
                    [("q", q), ("toe", toes), ("p", params)], [("value", l0 - flat(lexpr))],
                    ["return value"])
    em.parts.append('def apex(qd):\n    """Apex event: vertical velocity of the centre of mass (zero at apex)."""\n'
                    '    return qd[1]')
    for ph in joint_phases:
        (legname,) = ph.stance
        qj = [sp.Symbol(c.func.__name__) for c in ph.independent]
        qdj = [sp.Symbol(s.name + "_dot") for s in qj]
        cart = [ph.parametrisation.get(c, c) for c in model.cartesian]
        cart_d = [sp.diff(c, t) for c in cart]
        em.function(f"{ph.name}_joint_to_cartesian", ["qj", "qdj", "toe", "p"],
                    f"Map the joint state qj = ({', '.join(s.name for s in qj)}) of {ph.name} and its rates\n"
                    f"    to the Cartesian state (q, qd) with q = ({', '.join(s.name for s in q)}).",
                    [("qj", qj), ("qdj", qdj), ("toe", toes), ("p", params)],
                    [("q_cart", sp.Matrix([flat(c) for c in cart])),
                     ("qd_cart", sp.Matrix([flat(c) for c in cart_d]))],
                    ["return (q_cart, qd_cart)"], kind_args=["qj", "qdj", "toe", "p"])


def build_model(name, out: Path, log=print):
    model = MODELS[name]()
    em = Emitter()
    data = {}
    phase_table = {}
    joint_phases = []
    for ph in phases(model):
        t0 = time.time()
        pe = ph.derive()
        phase_function(em, model, ph, pe)
        phase_table.setdefault(ph.name, {})[ph.coords] = tuple(s.name for s in pe.q)
        data.setdefault(ph.name, {})[ph.coords] = {
            "q": [s.name for s in pe.q],
            "M": [[sstr(pe.M[i, j]) for j in range(pe.M.cols)] for i in range(pe.M.rows)],
            "V": [sstr(e) for e in pe.V],
            "F_u": [[sstr(pe.F_u[i, j]) for j in range(pe.F_u.cols)] for i in range(pe.F_u.rows)],
            "F_el": [sstr(e) for e in pe.F_el],
            "G": [sstr(e) for e in pe.G],
            "E": [[sstr(pe.E[i, j]) for j in range(pe.E.cols)] for i in range(pe.E.rows)],
        }
        if ph.coords == "joint":
            joint_phases.append(ph)
        log(f"  {name}/{ph.name}/{ph.coords}: {time.time() - t0:.1f} s")
    kinematics_functions(em, model, joint_phases)
    title, ref = TITLES[name]
    phases_src = "{\n" + "".join(
        f"    {p!r}: {{{', '.join(f'{c!r}: {v!r}' for c, v in cs.items())}}},\n"
        for p, cs in phase_table.items()) + "}"
    header = HEADER.format(title=title, ref=ref, name=name,
                           params=tuple(s.name for s in model.params),
                           toes=tuple(s.name for s in model.toes),
                           inputs=tuple(s.name for s in model.inputs), phases=phases_src)
    reg = "REGISTRY = {\n" + "".join(
        f"    ({p!r}, {c!r}): {p}_{c},\n" for p, cs in phase_table.items() for c in cs) + "}"
    (out / f"{name}.py").write_text(em.render(header, reg))
    (out / "equations").mkdir(parents=True, exist_ok=True)
    (out / "equations" / f"{name}.json").write_text(dump_json(data))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="generated", type=Path)
    ap.add_argument("--models", nargs="*", default=list(MODELS))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    (args.out / "_support.py").write_text(SUPPORT)
    for name in args.models:
        if name not in MODELS:
            ap.error(f"unknown model {name!r}; valid: {', '.join(MODELS)}")
        print(f"deriving {name}")
        build_model(name, args.out)
    print(f"done in {time.time() - t0:.1f} s")


if __name__ == "__main__":
    main()
