"""Derive a template and write its generated module: ``stridemap derive TEMPLATE.py --out DIR``.

Writes, for a :class:`~stridemap.derive.template.Template` called ``name``:

* ``DIR/<name>.py`` — a module that imports only casadi (and the shared helpers
  ``stridemap._generated._support``): one function per phase × coordinate set building the
  matrices of Eq. (2.3), the leg kinematics, the events, the joint → Cartesian maps, and the
  metadata the runtime reads (``TEMPLATE``: legs, states, inputs, parameters with defaults,
  units and ranges, phases, sequences, section, horizon, ...);
* ``DIR/equations/<name>.json`` — the same matrices as sympy strings.

The output is a pure function of the template: everything is printed in a fixed order
(``sympy.cse(order="canonical")``, lexicographic ``sstr``, phases in contact-pattern order,
metadata from lists), never in the iteration order of a set or of a hash-ordered dict, so a
rerun — in any process, under any ``PYTHONHASHSEED`` — gives byte-identical files.

``python -m stridemap.derive --templates derive/templates --out generated`` (``make derive``)
regenerates the built-in templates, the template files of the repository's ``derive/templates/``
(:func:`stridemap.derive.models.builtin_templates`).

Example
-------
>>> import tempfile
>>> from pathlib import Path
>>> from stridemap.derive.generate import build
>>> from stridemap.derive.loading import load_template
>>> from stridemap.derive.models import TEMPLATE_DIR, builtin_templates
>>> [load_template(p).name for p in builtin_templates()]
['scout2', 'slip']
>>> out = Path(tempfile.mkdtemp())
>>> module, equations = build(load_template(TEMPLATE_DIR / "slip.py"), out, log=lambda *a: None)
>>> module.relative_to(out).as_posix(), equations.relative_to(out).as_posix()
('slip.py', 'equations/slip.json')
>>> module.read_bytes() == (TEMPLATE_DIR.parents[1] / "generated" / "slip.py").read_bytes()   # as committed
True
"""
from __future__ import annotations

import argparse
import pprint
import time
from pathlib import Path

import sympy as sp

from ..util.atomic import write_atomic
from .codegen import HEADER, SUPPORT, Emitter, dump_json, sstr
from .core import flattener, t
from .models import builtin_templates, phases
from .loading import load_template
from .output import check_output
from .massiveleg import MassiveTemplate
from .template import Template, TemplateError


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


def kinematics_functions(em, template, model, joint_phases):
    """Hips, legs, touchdown/lift-off/apex events and joint → Cartesian maps; returns the
    generated hip function of each leg (None where the hip is the point (x, y) itself)."""
    flat = flattener(model.coordinates)
    N, O = model.inertial, model.origin
    q = flat_syms(model.cartesian)
    qd = [sp.Symbol(s.name + "_dot") for s in q]
    params = list(model.params)
    toes = list(model.toes)
    gamma_td = sp.Symbol("gamma_td")
    hips = []
    for spec, (name, leg) in zip(template.legs, model.legs.items()):
        suf, label = spec.suffix, spec.label
        l0 = leg.rest_length
        hip = leg.hip.pos_from(O)
        xh, yh = flat(hip.dot(N.x)), flat(hip.dot(N.y))
        if sp.simplify(xh - q[0]) == 0 and sp.simplify(yh - q[1]) == 0:
            hips.append(None)
        else:
            hips.append(f"hip{suf}")
            em.function(f"hip{suf}", ["q", "p"], f"Hip position (x_hip, y_hip) of {label}.",
                        [("q", q), ("p", params)], [("x_hip", xh), ("y_hip", yh)],
                        ["return (x_hip, y_hip)"])
        ik = model.leg_inverse_kinematics(name)
        lexpr = ik[leg.length]
        gexpr = leg.gamma.subs(leg.angle, ik[leg.angle]) if leg.angle != leg.gamma else ik[leg.angle]
        out = [("l", flat(lexpr)), ("gamma", flat(gexpr)),
               ("l_dot", flat(sp.diff(lexpr, t))), ("gamma_dot", flat(sp.diff(gexpr, t)))]
        leg_name = "leg" if suf == "" else f"leg{suf}"
        em.function(leg_name, ["q", "qd", "toe", "p"],
                    f"Leg length, absolute leg angle and their rates (l, gamma, l_dot, gamma_dot) of\n"
                    f"    {label} with its toe pinned, from the Cartesian state.",
                    [("q", q), ("qd", qd), ("toe", toes), ("p", params)], out,
                    ["return (l, gamma, l_dot, gamma_dot)"])
        em.function(f"touchdown{suf}", ["q", "p", "gamma_td"],
                    f"Touchdown event of {label}: hip height - l0 cos(gamma_td);\n"
                    f"    positive before touchdown, zero at touchdown (Eqs. 2.10, 2.48a/b).",
                    [("q", q), ("p", params)], [("value", yh - l0 * sp.cos(gamma_td))],
                    ["return value"])
        em.function(f"liftoff{suf}", ["q", "toe", "p"],
                    f"Lift-off event of {label}: l0 - l; positive in stance,\n"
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
    return tuple(hips)


def additive_legs(model, equations) -> bool:
    """Whether the legs' forces add in the Cartesian equations: M is one constant matrix in every
    phase and the residual of every contact pattern is the flight residual plus, per stance leg,
    its single-stance residual minus the flight one (Appendix A, Eq. A3); checked symbolically."""
    cart = {ph.stance: pe for ph, pe in equations if ph.coords == "cartesian"}
    flight = cart[()]
    if any(sp.simplify(pe.M - flight.M) != sp.zeros(*pe.M.shape) for pe in cart.values()):
        return False

    def rest(pe):
        taus = sp.Matrix(len(pe._inputs), 1, list(pe._inputs))
        return pe.V + pe.F_u * sp.Matrix(pe.qd) + pe.F_el + pe.G - pe.E * taus

    for stance, pe in cart.items():
        if len(stance) < 2:
            continue
        pred = rest(flight) + sum((rest(cart[(n,)]) - rest(flight) for n in stance), sp.zeros(len(pe.q), 1))
        for e in rest(pe) - pred:
            if sp.expand(e) != 0 and sp.simplify(e) != 0:
                return False
    return True


def _literal(obj) -> str:
    """A Python literal of plain data, printed in the order it was built (deterministic)."""
    return pprint.pformat(obj, width=100, sort_dicts=False)


def build(template: Template, out, *, name: str | None = None, log=print, force: bool = False) -> tuple[Path, Path]:
    """Derive ``template`` and write ``out/<name>.py`` and ``out/equations/<name>.json``.

    Returns the two paths. Files are written to a temporary name and renamed, so an
    interrupted build leaves any previous output intact. Before deriving, the output is checked
    (:func:`stridemap.derive.output.check_output`): no built-in's name or package unless the
    template is the built-in's own file, no file that derive did not write for this name;
    ``force=True`` writes anyway.
    """
    if isinstance(template, MassiveTemplate):   # legs with mass: their own generator
        from .massivegen import build_massive
        return build_massive(template, out, name=name, log=log, force=force)
    if name is not None:
        if not (isinstance(name, str) and name.isidentifier()):
            raise TemplateError(f"--name must be a Python identifier, got {name!r}")
    name = template.name if name is None else name
    out = Path(out)
    py, js = check_output(template, out, name, force=force)
    template.name = name
    model = template.model()
    em = Emitter()
    data = {}
    phase_table = {}
    joint_phases = []
    derived = []
    for ph in phases(model):
        t0 = time.time()
        pe = ph.derive()
        derived.append((ph, pe))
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
    hips = kinematics_functions(em, template, model, joint_phases)
    meta = template.metadata()
    meta["hip_functions"] = hips
    meta["additive_legs"] = additive_legs(model, derived)
    phases_src = "{\n" + "".join(
        f"    {p!r}: {{{', '.join(f'{c!r}: {v!r}' for c, v in cs.items())}}},\n"
        for p, cs in phase_table.items()) + "}"
    header = HEADER.format(title=template.title, ref=template.reference, name=name,
                           params=tuple(s.name for s in model.params),
                           toes=tuple(s.name for s in model.toes),
                           inputs=tuple(s.name for s in model.inputs), phases=phases_src,
                           template=_literal(meta))
    reg = "REGISTRY = {\n" + "".join(
        f"    ({p!r}, {c!r}): {p}_{c},\n" for p, cs in phase_table.items() for c in cs) + "}"
    (out / "equations").mkdir(parents=True, exist_ok=True)
    _write(py, em.render(header, reg))
    _write(js, dump_json(data))
    return py, js


def _write(path: Path, text: str) -> None:
    write_atomic(path, text)


def write_support(out) -> None:
    """``out/_support.py``: the casadi helpers the generated modules share."""
    Path(out).mkdir(parents=True, exist_ok=True)
    _write(Path(out) / "_support.py", SUPPORT)


def main(argv=None):
    """Regenerate the built-in templates (``make derive``): every template file of ``--templates``
    (default: the repository's ``derive/templates/``) into ``--out``, with the shared helpers."""
    ap = argparse.ArgumentParser(description="regenerate the built-in templates into --out")
    ap.add_argument("--templates", default=None, type=Path,
                    help="folder of the built-in template files (default: the repository's derive/templates)")
    ap.add_argument("--out", default="generated", type=Path)
    args = ap.parse_args(argv)
    t0 = time.time()
    paths = builtin_templates(args.templates)
    write_support(args.out)
    for path in paths:
        tpl = load_template(path)
        print(f"deriving {tpl.name}")
        build(tpl, args.out)
    print(f"done in {time.time() - t0:.1f} s")


if __name__ == "__main__":
    main()
