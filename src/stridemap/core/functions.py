"""The CasADi Functions of a model's stride, built once per process.

From the hybrid system of :mod:`stridemap.core.hybrid` (Section 3.4.1, Eqs. 3.15-3.19):

* :func:`casadi_integrator`: a CasADi integrator of the hybrid ODE with its zero-crossing events,
  ``erk`` (adaptive Runge-Kutta 5(4)) or ``cvodes`` (SUNDIALS CVODES, BDF, on a capped-step grid:
  :func:`cvodes_integrator`), with forward sensitivities on request;
* :func:`jacobian_function`: the stride outputs and their exact Jacobians along (x, u) from one
  integration with forward sensitivities (the event-time terms included);
* :func:`stride_functions`: the interpreted stride, its Jacobian and the start-apex check of a
  model; :func:`compiled_functions` the same compiled to C (the DOP853 driver of
  :mod:`stridemap.core.integrator`); :func:`terrain_jacobian` the Jacobian along the ground
  heights too; :func:`probe_integrator` the nominal integrator whose ``stats()`` count the work;
  :func:`apex_energy_function` the apex energy with its gradient;
* :func:`actuated_functions` and :func:`compiled_actuated_functions`: the same for a model driven
  by an :class:`~stridemap.core.actuation.Actuation` (its inputs, the integrated quantities
  appended to Y by :func:`actuated_outputs`), interpreted and on the compiled driver.

Each builder is memoised (``functools.lru_cache``): a model's Functions are built, and compiled,
once per process, under :data:`BUILD_LOCK`. They are built in a fixed order (the compiled
library's C sources, and so its cache key, are CasADi's code of the same expressions).

Example
-------
>>> from stridemap import get_model
>>> hs, layout, stride, jac, start, energy, outputs = stride_functions(get_model("slip"), 1e-12, 5.0)
>>> stride.name_in(), stride.name_out()
(['x', 'u', 'p'], ['Y', 'D'])
>>> jac.name_out()
['Y', 'D', 'dYdx', 'dYdu']
"""
from __future__ import annotations

import hashlib
import math
import threading
from functools import lru_cache

import casadi as ca
import numpy as np

from . import integrator as dop853
from ..errors import IntegrationError
from .capture import quiet_casadi_event_warning
from .hybrid import HybridSystem
from .model import Model
from .stride import OutputLayout, stride_outputs
from ..util.validation import distinct_names, is_real

__all__ = ["METHODS", "CVODES_STEP", "CVODES_COINCIDENT", "CVODES_CASCADE_TIME", "BUILD_LOCK", "PROBE_LOCK",
           "hybrid_options", "cvodes_failure", "casadi_integrator", "cvodes_integrator", "jacobian_function",
           "stride_functions", "probe_integrator", "compiled_hybrid", "compiled_functions", "terrain_jacobian",
           "apex_energy_function", "start_function", "actuated_outputs", "actuated_functions",
           "compiled_actuated_functions", "compiled_actuated_parameter_jacobian"]

#: Building the CasADi Functions of a model (and compiling them) happens once, in one thread.
BUILD_LOCK = threading.RLock()
#: The shared probe integrator of ``integrator_stats``: one call and its ``stats()`` at a time.
PROBE_LOCK = threading.Lock()

#: The CasADi integrators of the interpreted path (``method`` of ``casadi_integrator``).
METHODS = ("erk", "cvodes")
#: Step cap and output-grid spacing [s] of the ``cvodes`` path (see ``cvodes_integrator``).
CVODES_STEP = 5e-4
#: Event times of the ``cvodes`` path closer than this [s] count as one instant when ordering
#: events (CVODES resolves event times to ≈ 1e-10 s; coinciding events may come out 1e-12 apart).
CVODES_COINCIDENT = 1e-10
#: The ``HybridSystem.coincident_time`` [s] of the ``cvodes`` path: another leg's event within it
#: is applied in the same transition. Wider than erk's COINCIDENT_TIME because CasADi's CVODES
#: interface does not advance by less than 1e-9 s, so an event that follows within that is never
#: reached by integration (its indicator would start the next search at or below zero).
CVODES_CASCADE_TIME = 5e-9


def hybrid_options(method: str) -> dict:
    """The HybridSystem options an integrator ``method`` needs (the cascade window of cvodes)."""
    return {"coincident_time": CVODES_CASCADE_TIME} if method == "cvodes" else {}


def cvodes_failure(err: str, exc: Exception) -> IntegrationError:
    """The IntegrationError of a failed CVODES stride: SUNDIALS's own message from the captured
    stderr ``err`` (CasADi's dump of the failed call's inputs left out), else the exception's."""
    lines = [ln.strip() for ln in err.splitlines()
             if ln.strip() and not ln.startswith((" ", "[", "Function ", "Input ", "Output "))]
    why = "; ".join(lines[:2]) or str(exc.args[0]).splitlines()[-1][:200]
    return IntegrationError(f"CVODES failed on this stride ({why}): CasADi locates an event only within "
                            f"CVODES's last step; integrator='erk' evaluates it")


def casadi_integrator(name, hs, tol, grid, nfwd=0, method="erk", raw=False):
    """CasADi integrator of the hybrid ODE ``hs`` with its zero-crossing events, on ``grid``
    (the horizon t_max, or a list of output times), ``nfwd`` forward sensitivity directions.
    ``method``: ``"erk"`` (adaptive explicit Runge-Kutta) or ``"cvodes"`` (SUNDIALS CVODES, BDF;
    :func:`cvodes_integrator`; with ``raw`` its gridded integrator itself, whose ``stats()``
    count the work)."""
    if method not in METHODS:
        raise ValueError(f"integrator must be one of {', '.join(map(repr, METHODS))}, got {method!r}")
    opts = {
        "transition": hs.transition,
        "max_event_iter": 50,
        "event_tol": 1e-14,
        "abstol": tol,
        "reltol": tol,
        "max_events": 4 * len(hs.events),
        "max_num_steps": 200000,
    }
    if nfwd:
        opts["nfwd"] = nfwd
    if method == "cvodes":
        return cvodes_integrator(name, hs, opts, grid, nfwd, raw)
    with quiet_casadi_event_warning():
        return ca.integrator(name, "erk", hs.dae, 0.0, grid, opts)


def cvodes_integrator(name, hs, opts, grid, nfwd, raw=False):
    """CVODES (BDF) with CasADi's events, as a Function ``(x0, p) -> xf`` on the given grid.

    CasADi locates an event by stepping back from the end of an ``advance`` to the secant
    estimate of the crossing, which CVODES can only interpolate within its last internal step
    (``CV_ILL_INPUT`` otherwise). So the steps are capped at :data:`CVODES_STEP` and the
    integrator reports on a uniform grid of that spacing (merged with the requested times, of
    which only those are returned): an ``advance`` then spans about one step. CasADi's CVODES
    interface does not integrate over less than 1e-9 s, so event times are located to
    ≈ 1e-10–1e-9 s and the stride agrees with ``erk`` to ≈ 1e-9–1e-8 (not 1e-12) at tol = 1e-12.
    """
    ts = [float(grid)] if is_real(grid) else [float(t) for t in grid]
    n = max(1, math.ceil(ts[-1] / CVODES_STEP - 1e-9))
    full = np.union1d(np.linspace(0.0, ts[-1], n + 1)[1:], ts)
    pick = [int(np.searchsorted(full, t)) for t in ts]
    opts = dict(opts, max_step_size=CVODES_STEP)
    with quiet_casadi_event_warning():
        F = ca.integrator(name + "_grid", "cvodes", hs.dae, 0.0, list(full), opts)
    if raw:
        return F
    x0, p = ca.MX.sym("x0", F.size_in("x0")), ca.MX.sym("p", F.size_in("p"))
    xf = F(x0=x0, p=p)["xf"]
    k = 1 + nfwd
    return ca.Function(name, [x0, p], [ca.horzcat(*[xf[:, j * k:(j + 1) * k] for j in pick])], ["x0", "p"], ["xf"])


def jacobian_function(name, hs, outputs, tol, t_max, n_dir, method="erk"):
    """``name(x, u, p) -> (Y, D, dY/dx, dY/du)``: erk (or another ``method`` of
    :func:`casadi_integrator`) with forward sensitivities along w = (x, u[:n_dir]) in one pass (the
    integrator's ``nfwd`` option), mapped to dY/dx, dY/du by the chain rule."""
    model = hs.model
    nx = len(model.state_names)
    x, u = ca.MX.sym("x", nx), ca.MX.sym("u", hs.n_inputs)
    pv = ca.MX.sym("p", model.n_param_vector)
    z0 = ca.vertcat(*hs.initial_state([x[i] for i in range(nx)], pv, u))
    p = ca.vertcat(u, pv)
    w = ca.vertcat(x, u)
    dz0 = ca.DM(ca.evalf(ca.densify(ca.jacobian(z0, w))))[:, :nx + n_dir]
    dp = ca.DM(ca.evalf(ca.densify(ca.jacobian(p, w))))[:, :nx + n_dir]
    Fs = casadi_integrator("stride_ode_fwd", hs, tol, t_max, nfwd=nx + n_dir, method=method)
    xf = Fs(x0=ca.horzcat(z0, dz0), p=ca.horzcat(p, dp))["xf"]
    Yj, Dj, dYdzf, dYdz0 = outputs(xf[:, 0], z0, pv)
    J = ca.mtimes(dYdzf, xf[:, 1:]) + ca.mtimes(dYdz0, dz0)
    return ca.Function(name, [x, u, pv], [Yj, Dj, ca.densify(J[:, :nx]), ca.densify(J[:, nx:])],
                       ["x", "u", "p"], ["Y", "D", "dYdx", "dYdu"])


@lru_cache(maxsize=None)
def stride_functions(model: Model, tol: float, t_max: float, passive: bool = False, method: str = "erk"):
    """Build (once per process) the interpreted stride Functions of a model (CasADi ``erk``, or
    the ``method`` of :func:`casadi_integrator`).

    ``stride(x, u, p) -> (Y, D)`` integrates once; ``stride_jac`` integrates the nominal
    trajectory and its forward sensitivities along the directions of (x, γ_td) in one
    pass. u holds every map input: the touchdown angles, then the ground height under each
    leg (0 on flat ground); ``terrain_jacobian`` differentiates along the heights too.
    ``passive`` builds the right-hand side with b = τ = 0 substituted (Section 3.4).
    The hybrid system has turning-point events (``HybridSystem(turning_points=True)``):
    erk detects a crossing only from a sign change at its step ends, so every indicator
    that starts at zero (lift-off after touchdown, re-touch after lift-off) is armed only
    after the turning point that makes it positive, and a hip's lowest point checks that no
    touchdown height was stepped over.

    Returns
    -------
    tuple
        ``(hs, layout, stride, stride_jac, start, energy, outputs)``: the
        :class:`~stridemap.core.hybrid.HybridSystem`, the :class:`~stridemap.core.stride.OutputLayout`,
        the stride and Jacobian Functions, the start-apex check ``start(x, u, p)`` (touchdown
        indicators, then hip heights over the ground under each leg: all positive for a stride
        that can start), the flight energy and the outputs Function (:func:`~stridemap.core.stride.stride_outputs`).
    """
    hs = HybridSystem(model, passive=passive, turning_points=True, **hybrid_options(method))
    lay = OutputLayout(model)
    nx = lay.nx
    x = ca.MX.sym("x", nx)
    u = ca.MX.sym("u", hs.n_inputs)
    pv = ca.MX.sym("p", model.n_param_vector)
    z0 = ca.vertcat(*hs.initial_state([x[i] for i in range(nx)], pv, u))
    p = ca.vertcat(u, pv)
    outputs, efun_sx = stride_outputs(hs)
    tag = ("_passive" if passive else "") + ("" if method == "erk" else f"_{method}")
    F = casadi_integrator("stride_ode", hs, tol, t_max, method=method)
    Y, D, _, _ = outputs(F(x0=z0, p=p)["xf"], z0, pv)
    stride = ca.Function(f"{model.tag}_stride{tag}", [x, u, pv], [Y, D], ["x", "u", "p"], ["Y", "D"])
    jac = jacobian_function(f"{model.tag}_stride_jac{tag}", hs, outputs, tol, t_max, hs.n_td, method=method)
    start = start_function(f"{model.tag}_start", hs, x, u, pv, z0)
    return hs, lay, stride, jac, start, efun_sx, outputs


def start_function(name, hs, x, u, pv, z0):
    """``name(x, u, p)``: the start-apex checks of ``hs`` at the initial hybrid state ``z0`` (MX
    of the symbols x, u, p): touchdown indicators, then hip heights over the ground under each
    leg (all positive for a stride that can start)."""
    model = hs.model
    nl, nq = model.nlegs, model.nq
    qs, ps = ca.SX.sym("q", nq), ca.SX.sym("pv", model.n_param_vector)
    us = ca.SX.sym("u", hs.n_inputs)
    toes = ca.SX.sym("toe", nl)   # the toes at the start (a section's stance leg has its toe placed)
    nt = hs.n_td
    on = [ca.vertcat(qs[0], qs[1] - us[nt + i], qs[2:]) for i in range(nl)]
    checks = [model.touchdown_indicator(i, on[i], ps, us[hs.td_index[i]]) for i in range(nl)]
    if hs.general:  # the section's stance leg must be compressed; a cycling swing leg may wait
        sec = model.gait.section
        for i in range(nl):
            if i == sec.leg:
                checks[i] = model.liftoff_indicator(i, on[i], toes, ps)
            elif hs.cycle and i != sec.next_leg:
                checks[i] = ca.SX(1)
    checks += [model.hip(i, on[i], ps)[1] for i in range(nl)]
    start_q = ca.Function("start_q", [qs, us, ps, toes], [ca.vertcat(*checks)])
    toe0 = ca.vertcat(*[z0[hs.index[f"toe{i}"]] for i in range(nl)])
    return ca.Function(name, [x, u, pv], [start_q(z0[0:nq], u, pv, toe0)])


def actuated_outputs(hs):
    """The outputs of :func:`~stridemap.core.stride.stride_outputs` with, after Y's rows, the final
    values of the actuated system's integrated quantities (``hs.flow_states``: hip work, damper
    loss, then the actuation's flows)."""
    base, _ = stride_outputs(hs)
    zf, z0, pv = base.sx_in()
    Y, D, _, _ = base(zf, z0, pv)
    Yr = ca.vertcat(Y, *[zf[hs.index[n]] for n in hs.flow_states])
    return ca.Function("outputs", [zf, z0, pv], [Yr, D, ca.jacobian(Yr, zf), ca.jacobian(Yr, z0)])


_ACTUATED = {}


def actuated_functions(model: Model, actuation, tol: float, t_max: float, method: str = "erk"):
    """Build (once per process and actuation :attr:`~stridemap.core.actuation.Actuation.key`) the
    interpreted stride Functions of ``model`` driven by ``actuation``.

    As :func:`stride_functions`, with u every input of the actuated hybrid system (its touchdown
    angles, the ground heights, its other inputs: ``HybridSystem.input_position``), the Jacobian
    along all of them, and Y extended by :func:`actuated_outputs`. Returns ``(hs, layout, stride,
    stride_jac, start, outputs)``.
    """
    cache_key = (model, actuation.key, tol, t_max, method)
    with BUILD_LOCK:
        got = _ACTUATED.get(cache_key)
        if got is not None:
            return got
        hs = HybridSystem(model, actuation=actuation, turning_points=True, **hybrid_options(method))
        lay = OutputLayout(model)
        out = actuated_outputs(hs)
        nx = len(model.state_names)
        x, u, pv = ca.MX.sym("x", nx), ca.MX.sym("u", hs.n_inputs), ca.MX.sym("p", model.n_param_vector)
        z0 = ca.vertcat(*hs.initial_state([x[i] for i in range(nx)], pv))
        tag = "" if method == "erk" else f"_{method}"
        F = casadi_integrator("actuated_ode" + tag, hs, tol, t_max, method=method)
        Y, D, _, _ = out(F(x0=z0, p=ca.vertcat(u, pv))["xf"], z0, pv)
        stride = ca.Function(f"{model.tag}_actuated_stride{tag}", [x, u, pv], [Y, D], ["x", "u", "p"], ["Y", "D"])
        jac = jacobian_function(f"{model.tag}_actuated_stride_jac{tag}", hs, out, tol, t_max,
                                hs.n_inputs - len(actuation.parameter_names), method=method)
        start = start_function(f"{model.tag}_actuated_start", hs, x, u, pv, z0)
        got = _ACTUATED[cache_key] = (hs, lay, stride, jac, start, out)
        return got


@lru_cache(maxsize=None)
def probe_integrator(model: Model, tol: float, t_max: float, passive: bool = False, method: str = "erk"):
    """The nominal erk (or ``method``) integrator of the stride (built once; for ``integrator_stats``)."""
    return casadi_integrator("probe", stride_functions(model, tol, t_max, passive, method)[0], tol, t_max,
                             method=method, raw=True)


@lru_cache(maxsize=None)
def compiled_hybrid(model: Model, passive: bool):
    """The hybrid system and outputs of the compiled driver, which checks in-step crossings
    itself (cubic Hermite, post-event step cap): no turning-point events."""
    hs = HybridSystem(model, passive=passive)
    return hs, stride_outputs(hs)[0]


@lru_cache(maxsize=None)
def compiled_functions(model: Model, tol: float, t_max: float, passive: bool = False):
    """The stride Functions compiled to C: the DOP853 driver of :mod:`stridemap.core.integrator`.

    Returns ``(stride, stride_jac, stats, start)`` of :func:`stridemap.core.integrator.compile_stride`,
    with the signatures of the interpreted ones (:func:`stride_functions`). Raises RuntimeError
    where no C compiler is available."""
    _, _, stride, jac, start, _, _ = stride_functions(model, tol, t_max, passive)
    hs, outputs = compiled_hybrid(model, passive)
    # the start-apex check in the same library, which the drivers evaluate first: the CasADi VM's
    # evaluation of it was a fifth of evaluate's time right after other work had filled the
    # caches (22 of 145 µs, Scout II)
    return dop853.compile_stride((stride.name(), jac.name()), hs, outputs, tol, t_max, start=start)


_ACTUATED_COMPILED = {}


def compiled_actuated_functions(model: Model, actuation, tol: float, t_max: float):
    """``(stride, stride_jac, stats)`` of ``model`` driven by ``actuation`` on the compiled DOP853
    driver (:func:`stridemap.core.integrator.compile_stride`), built (or loaded from the compile
    cache) once per process and actuation key. The hybrid system has no turning-point events (the
    driver checks in-step crossings itself); dY/du has a column per actuation input, in
    :attr:`~stridemap.core.actuation.Actuation.input_names` order (not the ground heights).
    Raises RuntimeError without a C compiler."""
    cache_key = (model, actuation.key, tol, t_max)
    with BUILD_LOCK:
        got = _ACTUATED_COMPILED.get(cache_key)
        if got is None:
            hs = HybridSystem(model, actuation=actuation)
            tag = hashlib.sha256(repr(actuation.key).encode()).hexdigest()[:8]
            names = (f"{model.tag}_actuated_{tag}", f"{model.tag}_actuated_jac_{tag}")
            got = _ACTUATED_COMPILED[cache_key] = dop853.compile_stride(
                names, hs, actuated_outputs(hs), tol, t_max, inputs=list(hs.input_position), light_events=True)
        return got


def parameter_positions(model: Model, hs, actuation, names) -> tuple:
    """The positions in a hybrid system's parameter vector p = (u with the actuation's runtime
    constants, pv) of the parameters ``names``: the model's (``model.params_type`` fields, at
    ``hs.n_inputs + j`` for pv[j]) or the actuation's runtime constants
    (:attr:`~stridemap.core.actuation.Actuation.parameter_names`, at ``hs.parameter_position``).
    A name that is both, or neither, is refused by name."""
    pnames = tuple(model.generated.PARAMS)
    consts = getattr(hs, "parameter_position", None) or {}
    pos = []
    for n in distinct_names("parameter names", names):
        if n in consts and n in pnames:
            raise ValueError(f"{n!r} is both a parameter of model {model.name!r} and a runtime constant "
                             f"of {actuation.name}: rename one of them")
        if n in consts:
            pos.append(consts[n])
        elif n in pnames:
            pos.append(hs.n_inputs + pnames.index(n))
        else:
            what = f" or a runtime constant of {actuation.name} ({', '.join(consts)})" if consts else ""
            raise ValueError(f"{n!r} is neither a parameter of model {model.name!r} ({', '.join(pnames)}){what}")
    return tuple(pos)


def next_state_outputs(full: ca.Function, rows, name: str) -> ca.Function:
    """``full(zf, z0, pv) -> (Y, D, dY/dzf, dY/dz0)`` (a stride's outputs) with Y cut to its
    ``rows`` (the next section state) and its Jacobians recomputed for them: the outputs of a
    parameter-sensitivity library, whose tangents carry the next state only (the stride's other
    outputs, e.g. its energies, depend on the model parameters directly)."""
    zf, z0, pv = (ca.SX.sym(n, full.sparsity_in(i)) for i, n in enumerate(("zf", "z0", "pv")))
    Y, D, _, _ = full(zf, z0, pv)
    Yn = Y[rows]
    return ca.Function(name, [zf, z0, pv], [Yn, D, ca.jacobian(Yn, zf), ca.jacobian(Yn, z0)])


_ACTUATED_PARAMETERS = {}


def compiled_actuated_parameter_jacobian(model: Model, actuation, tol: float, t_max: float, parameters):
    """``stride_jac(x, u, p) -> (Y, D, dY/dx, dY/dw)`` of ``model`` driven by ``actuation`` on the
    compiled DOP853 driver, with the columns of dY/dw along the actuation's inputs (as
    :func:`compiled_actuated_functions`) and then along each of ``parameters``: names of model
    parameters (e.g. a leg's damping ``b``) or of the actuation's runtime constants
    (:attr:`~stridemap.core.actuation.Actuation.parameter_names`). Exact as the inputs' columns are
    (the variational equation along the parameter, the event-time terms). A library of its own,
    built (or loaded from the compile cache) once per process, actuation key and parameters. Y is
    the next apex only (:attr:`OutputLayout.next`: the stride's other outputs, e.g. its energies,
    depend on model parameters directly, which the tangents do not carry)."""
    parameters = tuple(parameters)
    cache_key = (model, actuation.key, tol, t_max, parameters)
    with BUILD_LOCK:
        got = _ACTUATED_PARAMETERS.get(cache_key)
        if got is None:
            hs = HybridSystem(model, actuation=actuation)
            pos = parameter_positions(model, hs, actuation, parameters)
            tag = hashlib.sha256(repr((actuation.key, parameters)).encode()).hexdigest()[:8]
            fn = (f"{model.tag}_actuated_p_{tag}", f"{model.tag}_actuated_p_jac_{tag}")
            outputs = next_state_outputs(actuated_outputs(hs), OutputLayout(model).next, "actuated_next_outputs")
            got = _ACTUATED_PARAMETERS[cache_key] = dop853.compile_stride(
                fn, hs, outputs, tol, t_max, inputs=[*hs.input_position, *pos], light_events=True)[1]
        return got


@lru_cache(maxsize=None)
def terrain_jacobian(model: Model, tol: float, t_max: float, passive: bool, compiled: bool, method: str = "erk"):
    """``stride_jac`` along (x, γ_td, h): with the columns ∂Y/∂h of the ground heights (built
    on first use, compiled or interpreted on ``method``)."""
    hs, _, stride, jac, _, _, outputs = stride_functions(model, tol, t_max, passive, method)
    n_dir = hs.n_inputs
    if compiled:
        hs_c, outputs_c = compiled_hybrid(model, passive)
        return dop853.compile_stride((stride.name() + "_terrain", jac.name() + "_terrain"), hs_c, outputs_c,
                                     tol, t_max, n_dir=n_dir)[1]
    return jacobian_function(jac.name() + "_terrain", hs, outputs, tol, t_max, n_dir, method=method)


@lru_cache(maxsize=None)
def apex_energy_function(model: Model) -> ca.Function:
    """``(x, p) -> (E, ∇E)``: :meth:`Model.apex_energy`'s Function with a dense gradient (the same
    evaluation, for a FunctionBuffer; a structural zero of ∇E is a stored 0)."""
    f = model.apex_energy_casadi
    x, p = ca.MX.sym("x", f.sparsity_in(0)), ca.MX.sym("p", f.sparsity_in(1))
    E, g = f(x, p)
    return ca.Function(f"{f.name()}_dense", [x, p], [ca.densify(E), ca.densify(g)], ["x", "p"], ["E", "gradE"])
