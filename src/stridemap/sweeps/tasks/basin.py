"""The ``basin`` task: a basin of attraction of a fixed point on a 2-D slice of apex states.

The spec's ``[target]`` gives the fixed point (x*, u*) — every apex state and touchdown angle;
with ``solve_target`` (default) it is the Newton guess of the fixed-touchdown scheme — and its
``[axes]`` exactly two apex states (no ``[fixed]``: the other states stay at x*; with
``energy_level`` (default) the state ``solve_for``, default the forward speed, is solved from
E(x) = E(x*), Eq. 4.9). The controller of ``controller`` (``passive`` | ``lqr`` with the diagonals
``q``, ``r`` of its weights | ``place`` with ``poles`` | ``deadbeat``; :mod:`stridemap.control`)
is designed once per worker process and spec (:func:`basin_spec`), and every cell iterates the
closed loop from its start apex (:func:`stridemap.control.basin.run_cell`, at most ``max_strides``,
converged at the relative bound ``converge_tol``).

A cell stores ``outcome`` (``converged`` | ``survived`` | ``no_state`` | the failure class, e.g.
``ToeStubError``, or ``InadmissibleState``), ``strides`` and ``start``; a failure of the closed
loop is an outcome, only a failed design or target solve is the cell's error.

Example
-------
>>> from stridemap.sweeps.tasks import get_task
>>> t = get_task("basin")
>>> t.inputs("scout2"), t.target_names("slip")
(('y', 'theta', 'xdot', 'thetadot'), ('y', 'xdot', 'touchdown_angle'))
>>> t.options["controller"].choices
('passive', 'lqr', 'place', 'deadbeat')
"""
from __future__ import annotations

import numpy as np

from ...core.model import get_model
from ...errors import NoConvergenceError, StrideError
from .base import LABEL_LEN, Cell, Option, StoreVariable, SweepTask, cell_map, input_problem

__all__ = ["BasinTask", "BASIN_CONTROLLERS", "basin_spec", "designed_once"]

#: Controllers of the basin task (stridemap.control).
BASIN_CONTROLLERS = ("passive", "lqr", "place", "deadbeat")

#: Per worker process: (design, spec digest) → (BasinSpec, None) or (None, the exception of its design).
_BASINS: dict = {}


def basin_spec(spec, P=None):
    """The :class:`~stridemap.control.basin.BasinSpec` of a basin sweep: the fixed point of ``[target]``
    (Newton on the fixed-touchdown scheme from it when ``solve_target``), the controller of the
    options designed there, the two axes, the energy level and the convergence settings.

    ``P``: the return map at the spec's parameters (default this process's,
    :func:`~stridemap.sweeps.tasks.base.cell_map`)."""
    from ... import control
    from ...control.basin import BasinSpec
    from ...core.returnmap import DEFAULT_TOL
    from ...solvers import fixedpoint
    if spec.task != "basin":
        raise ValueError(f"basin_spec needs a basin spec, got task {spec.task!r}")
    P = P or cell_map(spec, spec.cell_params(()))
    m = P.model
    t = dict(spec.target)
    x = np.array([t[n] for n in m.state_names])
    u = np.array([t[n] for n in m.input_names])
    if spec.option("solve_target"):
        fp = fixedpoint.fixed_touchdown(P, u, x, maxiter=spec.option("maxiter"))
        x, u = fp.state, fp.touchdown
    kind = spec.option("controller")
    if kind == "passive":
        c = None
    elif kind == "lqr":
        q, r = spec.option("q"), spec.option("r")
        c = control.lqr(P, x, u, Q=None if q is None else np.diag(q), R=None if r is None else np.diag(r))
    elif kind == "place":
        c = control.place(P, x, u, list(spec.option("poles")))
    else:
        c = control.DeadbeatController(x, u)
    energy = P.energy(x) if spec.option("energy_level") else None
    return BasinSpec(spec.model, P.params, tuple(x), tuple(u), axes=tuple(a.name for a in spec.axes),
                     controller=c, energy=energy, solve_for=spec.option("solve_for") if energy is not None else None,
                     max_strides=spec.option("max_strides"), tol=spec.option("converge_tol"),
                     map_tol=DEFAULT_TOL if spec.option("tol") is None else spec.option("tol"))


def designed_once(spec, design, *args):
    """This process's ``design(spec, *args)`` (a :class:`~stridemap.control.basin.BasinSpec`), made once per
    spec digest and design (the arguments ``args`` follow from the spec): a design that failed raises its error again in every cell, without
    being repeated.

    >>> calls = []
    >>> class Spec:
    ...     def digest(self): return "d"
    >>> def design(spec):
    ...     calls.append(1)
    ...     return "basin"
    >>> designed_once(Spec(), design), designed_once(Spec(), design), len(calls)
    ('basin', 'basin', 1)
    """
    key = (design, spec.digest())
    got = _BASINS.get(key)
    if got is None:
        try:
            got = (design(spec, *args), None)
        except (StrideError, NoConvergenceError, ValueError) as exc:
            got = (None, exc)
        _BASINS[key] = got
    if got[1] is not None:
        raise got[1]
    return got[0]


class BasinTask(SweepTask):
    """A basin of attraction on a slice of two apex states (:mod:`stridemap.control.basin`)."""

    name = "basin"
    chunk_cells = 16
    options = {"controller": Option("passive", "choice", BASIN_CONTROLLERS), "q": Option(None, "numbers"),
               "r": Option(None, "numbers"), "poles": Option(None, "numbers"), "energy_level": Option(True, "flag"),
               "solve_for": Option(None, "state"), "max_strides": Option(30, "count"),
               "converge_tol": Option(1e-6), "solve_target": Option(True, "flag")}
    target = "the fixed point of the basin"
    tallies = {"outcomes": "outcome"}

    def inputs(self, model_name):
        """The apex states (the two axes; the others stay at the target's)."""
        return tuple(get_model(model_name).state_names)

    def target_names(self, model_name):
        m = get_model(model_name)
        return tuple(m.state_names) + tuple(m.input_names)

    def check_fields(self, spec, where):
        """A complete [target] in the admissible region, two apex-state axes, no [fixed], consistent options."""
        m = get_model(spec.model)
        need = self.target_names(spec.model)
        target = dict(spec.target)
        missing = [n for n in need if n not in target]
        if missing:
            raise where.at(f"task 'basin' needs the fixed point in [target]: missing {', '.join(missing)} "
                           f"(every apex state and touchdown angle; angles also as NAME_deg)",
                           where.of("target") or where.of("task"))
        for n, v in target.items():
            msg = input_problem(spec.model, n, v)
            if msg:
                raise where.at(f"[target] {msg}", where.of("target", n) or where.of("target", n + "_deg"))
        if spec.fixed:
            raise where.at("task 'basin' takes no [fixed]: the states off the axes stay at the [target] values",
                           where.of("fixed"))
        if len(spec.axes) != 2 or any(a.kind != "input" for a in spec.axes):
            raise where.at(f"task 'basin' needs exactly two axes over apex states ({', '.join(m.state_names)}), "
                           f"got {[a.name for a in spec.axes]} (parameters go in [params])",
                           where.of("axes") or where.of("task"))
        opts = dict(spec.options)
        if opts["controller"] not in BASIN_CONTROLLERS:
            raise where.at(f"controller must be one of {', '.join(BASIN_CONTROLLERS)}", where.of("options"))
        sf = opts["solve_for"]
        if opts["energy_level"]:
            sf = sf or ("xdot" if "xdot" in m.state_names else m.state_names[0])
            if sf in {a.name for a in spec.axes}:
                raise where.at(f"solve_for ({sf}) is solved from the energy: it cannot be an axis",
                               where.of("options", "solve_for") or where.of("axes"))
        if opts["controller"] == "place" and opts["poles"] is None:
            raise where.at("controller 'place' needs poles = [...] in [options]", where.of("options"))
        if opts["controller"] != "lqr" and (opts["q"] is not None or opts["r"] is not None):
            raise where.at("q and r are the LQR weights: only for controller = 'lqr'", where.of("options"))
        if opts["controller"] != "place" and opts["poles"] is not None:
            raise where.at("poles are for controller = 'place' only", where.of("options", "poles"))
        if opts["r"] is not None and len(opts["r"]) != m.nlegs:
            raise where.at(f"r must have {m.nlegs} values (one per touchdown angle)", where.of("options", "r"))
        if any(v < 0 for v in opts["q"] or ()) or any(v <= 0 for v in opts["r"] or ()):
            raise where.at("q must be >= 0 and r > 0", where.of("options"))
        if not 1 <= opts["max_strides"] <= 10000:
            raise where.at("max_strides must be in [1, 10000]", where.of("options", "max_strides"))
        if not 0 < opts["converge_tol"] < 1:
            raise where.at("converge_tol must be a relative bound in (0, 1)", where.of("options", "converge_tol"))

    def variables(self, spec):
        lab = np.dtype(f"<U{LABEL_LEN}")
        return {
            "outcome": StoreVariable((), lab, "", {"description": "converged | survived | no_state | failure class "
                                                                 "(StrideError subclass, InadmissibleState)"}),
            "strides": StoreVariable((), np.dtype("i4"), -1, {"description": "strides to converge / stride of the "
                                                                             "failure / max_strides (survived); "
                                                                             "0 for no_state"}),
            "start": StoreVariable(("state",), np.dtype("f8"), np.nan,
                                   {"units": "SI (m, rad, m/s, rad/s)",
                                    "description": "start apex of the cell (on the energy level)"}),
        }

    def compute(self, cell: Cell) -> dict:
        from ...control.basin import BasinCell, run_cell
        bs = designed_once(cell.spec, basin_spec, cell.map)
        i = cell.inputs
        r = run_cell(bs, BasinCell(int(cell.index[0]), int(cell.index[1]), i[bs.axes[0]], i[bs.axes[1]]))
        rec = {"outcome": r.outcome[:LABEL_LEN], "strides": r.strides}
        if r.start is not None:
            rec["start"] = r.start
        return rec
