"""The return map of a template with massive legs, with exact Jacobians through the impacts.

:class:`MassiveMap` is the :class:`~stridemap.core.returnmap.ReturnMap` of a model whose legs have
mass (:attr:`Model.kind <stridemap.core.model.Model.kind>` ``"massive"``): ``ReturnMap(model)``
builds one for such a model, so solvers, sweeps and commands take it like any other map. It is
P(x, u): the section state x at one apex (q without x and the leg length, q̇ without ẏ and l̇)
and the setpoints u (the flight servo's γ_ref) → the next apex, with A = ∂P/∂x and B = ∂P/∂u
exact (the jump maps' derivatives and the event-time terms included,
:mod:`stridemap.core.impacts`). It integrates the hybrid ODE of
:class:`~stridemap.core.massive.MassiveSystem` on the compiled DOP853 driver
(:func:`stridemap.core.integrator.compile_stride`, the default where a C compiler is available)
or with CasADi's ``erk`` and its event sensitivities (``compiled=False``), the same two paths as
the massless maps. Each stride is a :class:`~stridemap.core.stride.Stride`: its events and times,
``inputs`` the setpoints, ``touchdown`` the leg angle at touchdown (a result), and in
``flows`` the kinetic energy lost at each impact (``impact_loss_touchdown``,
``impact_loss_stop``), the hip work and the damper loss, with
E_end − E_start = W_hip − W_damp − ΔE_td − ΔE_stop (:attr:`Stride.energy_residual
<stridemap.core.stride.Stride.energy_residual>`).

``ReturnMap(model, params, actuation=...)`` hands the hips on the ground to an
:class:`~stridemap.core.actuation.Actuation` (the stance torque, the bounding controller with its
drive): its inputs are the map's (B exact along each), its touchdown inputs the flight servo's
setpoints, its flows (the battery energy) in ``stride.flows``; what it sees of the massive legs
and when its regimes switch: :mod:`stridemap.core.massiveactuated`.

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> P = ReturnMap("massive_hopper", compiled=False)
>>> type(P).__name__, P.input_names
('MassiveMap', ('gamma_ref',))
>>> x, u = P.model.example
>>> s = P.evaluate(x, u)
>>> s.sequence, sorted(s.flows)
(('touchdown', 'stop', 'apex'), ['damper_loss', 'hip_work', 'impact_loss_stop', 'impact_loss_touchdown'])
>>> bool(abs(s.energy_residual) < 1e-8 * s.energy_start)
True
"""
from __future__ import annotations

import hashlib
import math
import threading
from functools import lru_cache

import casadi as ca
import numpy as np

from . import integrator as dop853
from ..errors import IntegrationError, StrideError
from .compiled import compiler_available
from .calls import BufferedCall
from .capture import quiet_casadi_event_warning
from .functions import BUILD_LOCK, next_state_outputs, parameter_positions
from .massive import FAULT_NAMES, MODE_NAMES, MassiveModel, MassiveSystem
from .returnmap import ReturnMap, register_map_kind
from .stride import Stride, Trajectory
from ..util.validation import distinct_names, is_real, real_vector

__all__ = ["MassiveMap", "MassiveStride", "parameter_jacobian", "massive_outputs", "flow_states", "erk_integrator", "Y_NAMES", "DEFAULT_TOL",
           "MAX_STEP", "IMPACT_EVENTS", "LEG_OUTPUTS", "output_names"]

#: the integration tolerance (rtol = atol) of both paths
DEFAULT_TOL = 1e-12
#: [s] the step caps of the compiled DOP853 driver and of erk (rk45). Both control the error of
#: the states only; at the apex the flight servo rests at its setpoint, so the states alone would
#: let the steps grow over the servo's period (≈ 0.24 s at the defaults) while the tangents, which
#: excite it, need it resolved (A's error vs central differences: 4e-4 and 8e-2 uncapped)
MAX_STEP = {"dop853": 0.02, "erk": 0.004}
#: the continuous outputs after the next section state, in order
Y_NAMES = ("x_advance", "stride_time", "gamma_td", "t_touchdown", "t_stop", "t_liftoff",
           "impact_loss_touchdown", "impact_loss_stop", "hip_work", "damper_loss", "energy_start", "energy_end",
           "x_toe")


#: The impacts of a stride, each with its flow ``impact_loss_<event>`` (the kinetic energy it takes [J]).
IMPACT_EVENTS = ("touchdown", "stop")

#: A stride of a massive-leg template is a :class:`~stridemap.core.stride.Stride` like every other
#: (kept under this name for code written before the one stride type).
MassiveStride = Stride


#: the per-leg outputs of a template with several legs (each name with the leg's suffix) and the
#: states they read
LEG_OUTPUTS = (("gamma_td", "gamma_td"), ("t_touchdown", "t_td"), ("t_stop", "t_stop"), ("t_liftoff", "t_lo"),
               ("impact_loss_touchdown", "dE_td"), ("impact_loss_stop", "dE_stop"), ("x_toe", "toe"))


def output_names(model: MassiveModel, actuation=None) -> tuple:
    """The continuous outputs after the next section state: :data:`Y_NAMES` with one leg; with
    several, ``x_advance``, ``stride_time``, per leg :data:`LEG_OUTPUTS` (``gamma_td_back``, ...),
    then ``hip_work``, ``damper_loss``, ``energy_start``, ``energy_end``; then the flows of an
    ``actuation`` (their states: ``W_el``, per leg ``t_sweep0``, ...)."""
    if model.nlegs == 1:
        names = list(Y_NAMES)
    else:
        names = ["x_advance", "stride_time"]
        for leg in model.legs:
            names += [f"{n}{leg['suffix']}" for n, _ in LEG_OUTPUTS]
        names += ["hip_work", "damper_loss", "energy_start", "energy_end"]
    return tuple(names + list(flow_states(model, actuation)))


def flow_states(model: MassiveModel, actuation) -> tuple:
    """The states of an actuation's flows, in order (per leg: ``f"{state}{i}"``); () without one."""
    out = []
    for f in (() if actuation is None else actuation.flows):
        out += [f"{f.state}{i}" for i in range(model.nlegs)] if f.per_leg else [f.state]
    return tuple(out)


def massive_outputs(hs: MassiveSystem) -> ca.Function:
    """``(zf, z0, pv) -> (Y, D, ∂Y/∂zf, ∂Y/∂z0)``: Y = the next section state, then
    :func:`output_names`; D = (mode, done, fault) of the final hybrid state."""
    m, I, nq = hs.model, hs.index, hs.model.nq
    zf, z0, pv = ca.SX.sym("zf", hs.nz), ca.SX.sym("z0", hs.nz), ca.SX.sym("pv", m.n_param_vector)
    nxt = [zf[i] for i in m.section_index]
    ok = ca.logic_and(zf[I["done"]] == 1, zf[I["fault"]] == 0)
    E = m.energy_function
    if m.nlegs == 1:
        Y = ca.vertcat(*nxt, zf[0], zf[I["clock"]], zf[I["gamma_td0"]], zf[I["t_td0"]], zf[I["t_stop0"]],
                       zf[I["t_lo0"]], zf[I["dE_td0"]], zf[I["dE_stop0"]], zf[I["W_hip"]], zf[I["W_damp"]],
                       E(z0[0:nq], z0[nq:2 * nq], pv), E(zf[0:nq], zf[nq:2 * nq], pv), zf[I["toe0"]])
    else:
        legs = [zf[I[f"{st}{i}"]] for i in range(m.nlegs) for _, st in LEG_OUTPUTS]
        Y = ca.vertcat(*nxt, zf[0], zf[I["clock"]], *legs, zf[I["W_hip"]], zf[I["W_damp"]],
                       E(z0[0:nq], z0[nq:2 * nq], pv), E(zf[0:nq], zf[nq:2 * nq], pv))
    if hs.actuation is not None:
        Y = ca.vertcat(Y, *[zf[I[n]] for n in flow_states(m, hs.actuation)])
    D = ca.vertcat(zf[I["mode0"]], zf[I["done"]], zf[I["fault"]], ca.if_else(ok, 1, 0))
    return ca.Function("massive_outputs", [zf, z0, pv], [Y, D, ca.jacobian(Y, zf), ca.jacobian(Y, z0)])


def erk_integrator(name, hs, tol, t_max, max_step, nfwd=0):
    """CasADi's ``erk`` (rk45) of the hybrid ODE ``hs`` with its events, steps capped at ``max_step``."""
    opts = {"transition": hs.transition, "max_event_iter": 50, "event_tol": 1e-14, "abstol": tol, "reltol": tol,
            "max_events": 4 * len(hs.events), "max_num_steps": 200000, "max_step_size": float(max_step)}
    if nfwd:
        opts["nfwd"] = nfwd
    with quiet_casadi_event_warning():
        return ca.integrator(name, "erk", hs.dae, 0.0, t_max, opts)


def _library_tag(model: MassiveModel, actuation) -> str:
    """The prefix of the compiled libraries' names: the model's tag, with an actuation its key's hash."""
    if actuation is None:
        return model.tag
    return f"{model.tag}_act{hashlib.sha256(repr(actuation.key).encode()).hexdigest()[:8]}"


@lru_cache(maxsize=None)
def _functions(model: MassiveModel, tol: float, t_max: float, compiled: bool, max_step: float, actuation=None):
    """(hs, stride, stride_jac, stats) of ``model`` (driven by ``actuation``, or by its own laws):
    ``stride(x, u, p) -> (Y, D)``, ``stride_jac(x, u, p) -> (Y, D, dY/dx, dY/du)``; stats None on
    the interpreted path."""
    with BUILD_LOCK:
        hs = MassiveSystem(model, actuation)
        outputs = massive_outputs(hs)
        tag = _library_tag(model, actuation)
        names = (f"{tag}_massive_c", f"{tag}_massive_jac_c")
        if compiled:
            # the transitions (impacts, and with an actuation its drive's settling) and their
            # Jacobians are most of the code and run a few times per stride: light_events
            c_stride, c_jac, c_stats = dop853.compile_stride(names, hs, outputs, tol, t_max, n_dir=hs.n_td,
                                                             max_step=max_step, light_events=True)
            return hs, c_stride, c_jac, c_stats
        nx, nu = len(model.state_names), hs.n_inputs
        x, u, pv = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("p", model.n_param_vector)
        z0 = ca.vertcat(*hs.initial_state([x[i] for i in range(nx)], pv, u))
        p = ca.vertcat(u, pv)
        F = erk_integrator("massive_ode", hs, tol, t_max, max_step)
        Y, D, _, _ = outputs(F(x0=z0, p=p)["xf"], z0, pv)
        stride = ca.Function(f"{model.tag}_massive_stride", [x, u, pv], [Y, D], ["x", "u", "p"], ["Y", "D"])
        # forward sensitivities along w = (x, u) in one pass, mapped to dY/dx, dY/du by the chain rule
        # (u's differentiated inputs only: not an actuation's runtime constants after them)
        w, nw = ca.vertcat(x, u), nx + hs.n_td
        dz0 = ca.DM(ca.evalf(ca.densify(ca.jacobian(z0, w))))
        dp = ca.DM(ca.evalf(ca.densify(ca.jacobian(p, w))))
        if nw < nx + nu:
            dz0, dp = dz0[:, :nw], dp[:, :nw]
        Fs = erk_integrator("massive_ode_fwd", hs, tol, t_max, max_step, nfwd=nx + hs.n_td)
        xf = Fs(x0=ca.horzcat(z0, dz0), p=ca.horzcat(p, dp))["xf"]
        Yj, Dj, dYdzf, dYdz0 = outputs(xf[:, 0], z0, pv)
        J = ca.mtimes(dYdzf, xf[:, 1:]) + ca.mtimes(dYdz0, dz0)
        jac = ca.Function(f"{model.tag}_massive_stride_jac", [x, u, pv],
                          [Yj, Dj, ca.densify(J[:, :nx]), ca.densify(J[:, nx:])],
                          ["x", "u", "p"], ["Y", "D", "dYdx", "dYdu"])
        return hs, stride, jac, None


@lru_cache(maxsize=None)
def parameter_jacobian(model: MassiveModel, tol: float, t_max: float, compiled: bool, max_step: float, actuation,
                       positions: tuple):
    """``jac(x, u, p) -> (Y, D, dY/dx, dY/dw)`` of the massive-leg map, with the columns of dY/dw
    along the map's differentiated inputs and then along the entries ``positions`` of the
    Functions' parameter vector p = (u with the actuation's runtime constants, pv): an index below
    ``hs.n_inputs`` is a runtime constant of the actuation, ``hs.n_inputs + j`` the model parameter
    pv[j]. Exact as B is (the variational equation along the parameter, the jump maps' derivatives
    along it, the event-time terms): on the compiled path a DOP853 library of its own (built once
    per model, actuation, tolerance and parameters, about as long as the map's), interpreted
    CasADi's ``erk`` with its forward and event sensitivities along the extra seeds. The columns
    are those of the next section state: Y is the next section state only (the other outputs,
    e.g. the energies, depend on pv directly, which the tangents do not carry)."""
    positions = tuple(int(i) for i in positions)
    with BUILD_LOCK:
        hs = _functions(model, tol, t_max, compiled, max_step, actuation)[0]
        if any(not 0 <= i < hs.np or i < hs.n_td for i in positions) or len(set(positions)) != len(positions):
            raise ValueError(f"parameter positions must be distinct, in [{hs.n_td}, {hs.np}), got {positions}")
        outputs = next_state_outputs(massive_outputs(hs), slice(0, len(model.state_names)), "massive_next_outputs")
        dirs = list(range(hs.n_td)) + list(positions)
        tag = _library_tag(model, actuation)
        ptag = hashlib.sha256(repr(positions).encode()).hexdigest()[:8]
        if compiled:
            names = (f"{tag}_massive_p{ptag}_c", f"{tag}_massive_p{ptag}_jac_c")
            return dop853.compile_stride(names, hs, outputs, tol, t_max, inputs=dirs, max_step=max_step,
                                         light_events=True)[1]
        nx, nu = len(model.state_names), hs.n_inputs
        x, u, pv = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("p", model.n_param_vector)
        z0 = ca.vertcat(*hs.initial_state([x[i] for i in range(nx)], pv, u))
        p = ca.vertcat(u, pv)
        allw = ca.vertcat(x, u, pv)
        cols = list(range(nx)) + [nx + i for i in dirs]
        dz0 = ca.densify(ca.jacobian(z0, allw))[:, cols]     # (depends on pv where z0 does: symbolic)
        dp = ca.densify(ca.jacobian(p, allw))[:, cols]
        Fs = erk_integrator(f"massive_ode_fwd_p{ptag}", hs, tol, t_max, max_step, nfwd=len(cols))
        xf = Fs(x0=ca.horzcat(z0, dz0), p=ca.horzcat(p, dp))["xf"]
        Y, D, dYdzf, dYdz0 = outputs(xf[:, 0], z0, pv)
        J = ca.mtimes(dYdzf, xf[:, 1:]) + ca.mtimes(dYdz0, dz0)
        return ca.Function(f"{tag}_massive_stride_p{ptag}", [x, u, pv],
                           [Y, D, ca.densify(J[:, :nx]), ca.densify(J[:, nx:])], ["x", "u", "p"],
                           ["Y", "D", "dYdx", "dYdu"])


class MassiveMap(ReturnMap):
    """The return map P(x, u) of a massive-leg template (module docstring): what
    :class:`~stridemap.core.returnmap.ReturnMap` builds for a model of kind ``"massive"``.

    Parameters
    ----------
    model: a massive-leg template: its registered name, the path of its template file or generated
        module, or its :class:`~stridemap.core.model.Model`.
    params: the model's parameter dataclass (``model.params_type``; default its defaults).
    actuation: what drives the hips on the ground in place of the template's stance law (an
        :class:`~stridemap.core.actuation.Actuation` without discrete state, e.g.
        :class:`~stridemap.core.actuation.StanceTorque`; its touchdown inputs become the flight
        setpoints, its inputs the map's: :mod:`stridemap.core.massiveactuated`); None (default):
        the template's own laws.
    tol: the integration tolerance (rtol = atol) of both paths (default 1e-12).
    t_max: the horizon [s] (default the template's).
    compiled: ``"auto"`` (the compiled DOP853 driver where a C compiler is available, else
        CasADi's ``erk``), ``True`` or ``False``.
    integrator: ``"erk"`` (CVODES is not available with impacts).
    max_step: the step cap [s] (default :data:`MAX_STEP` of the path).

    The state x is the template's section state (``model.state_names``), u its setpoints
    (:attr:`input_names`), in SI units and radians.
    """

    def __init__(self, model, params=None, *, actuation=None, tol: float = DEFAULT_TOL, t_max: float | None = None,
                 compiled="auto", integrator: str = "erk", max_step: float | None = None):
        from .model import get_model
        self.model = get_model(model)
        if not self.model.massive:
            raise ValueError(f"model {self.model.name!r} has massless legs: use ReturnMap({self.model.name!r})")
        self.massive_model: MassiveModel = self.model.massive_model
        self.params = self.model.default_params() if params is None else params
        if not isinstance(self.params, self.model.params_type):
            raise ValueError(f"params for {self.model.name!r} must be a "
                             f"{self.model.params_type.__name__}, got {type(self.params).__name__}")
        if actuation is not None:
            from .massiveactuated import check_massive_actuated
            check_massive_actuated(self.massive_model, actuation)
        if not (is_real(tol) and 1e-15 <= tol <= 1e-3):
            raise ValueError(f"tol must be a number in [1e-15, 1e-3], got {tol!r}")
        if integrator != "erk":
            raise ValueError(f"model {self.model.name!r}: the integrator of a template with massive legs is 'erk' "
                             f"or the compiled DOP853 driver, got integrator={integrator!r}")
        if compiled is None or (isinstance(compiled, str) and compiled == "auto"):
            compiled = compiler_available()
        if isinstance(compiled, np.bool_):
            compiled = bool(compiled)
        if compiled is not True and compiled is not False:
            raise ValueError(f"compiled must be 'auto', True or False, got {compiled!r}")
        #: what drives the hips on the ground (None: the template's own laws)
        self.actuation = actuation
        self.passive = False
        self.tol = float(tol)
        self.t_max = self.model.t_max if t_max is None else float(t_max)
        if not 0 < self.t_max < 1e3:
            raise ValueError(f"t_max must be a positive time in seconds below 1000, got {t_max!r}")
        self.compiled = compiled
        #: [s] the step cap (default :data:`MAX_STEP` of the path)
        self.max_step = MAX_STEP["dop853" if self.compiled else "erk"] if max_step is None else float(max_step)
        self._method = "erk"
        self._pv = np.asarray(self.model.param_vector(self.params), float)
        self.p = self._pv
        self.hs, self._stride, self._jac, self._stats = _functions(self.massive_model, self.tol, self.t_max,
                                                                   self.compiled, self.max_step, actuation)
        #: the hybrid system (:class:`~stridemap.core.massive.MassiveSystem`)
        self.hybrid = self.hs
        self._count_lock = threading.Lock()
        self._n_evaluations = 0
        self._local = threading.local()   # per thread: the compiled Functions' buffers (_buffers)

    @property
    def nx(self) -> int:
        return len(self.model.state_names)

    @property
    def nu(self) -> int:
        return len(self.input_names)

    @property
    def input_names(self) -> tuple[str, ...]:
        """The columns of B: the setpoints of the flight servo, or with an actuation its inputs
        (its touchdown inputs the setpoints)."""
        return self.model.input_names if self.actuation is None else tuple(self.actuation.input_names)

    def _full_inputs(self, u):
        """u with the actuation's runtime constants after it (what the Functions take)."""
        if self.actuation is None or not self.actuation.parameter_names:
            return u
        return np.concatenate([u, np.asarray(self.actuation.parameter_values, float)])

    def check_inputs(self, x, u, ground=None):
        """The section state x and setpoints u, validated, as fresh 1-D float arrays (ValueError
        naming the bad argument: a wrong size or type, a non-finite number, y <= 0, |θ| >= 90°,
        uneven ground)."""
        if ground is not None:
            raise ValueError(f"model {self.model.name!r}: uneven ground needs massless legs")
        if self.actuation is not None and not isinstance(u, np.ndarray) and hasattr(u, "inputs"):
            u = u.inputs()                 # an actuation object (a controller) as its input vector
        names = self.model.state_names
        x = real_vector(f"{self.model.name} section state x", x, len(names), labels=names)
        u = real_vector(f"{self.model.name} setpoints u", u, len(self.input_names), labels=self.input_names,
                        scalar_ok=True)
        for n, v in (*zip(names, x), *zip(self.input_names, u)):
            if not math.isfinite(v):
                raise ValueError(f"{n} must be finite, got {v}")
        if self.actuation is not None:
            u = np.asarray(self.actuation.check_inputs(u), float)
        if x[0] <= 0:
            raise ValueError(f"apex height y must be > 0 m, got {x[0]}")
        k = self.model.pitch_index
        if k is not None and k in self.model.apex_index:
            j = self.model.apex_index.index(k)
            if abs(x[j]) >= math.pi / 2:
                raise ValueError(f"pitch angle {names[j]} must be within (-pi/2, pi/2) rad, got {x[j]}")
        return x, u

    def _buffers(self):
        """This thread's ``(stride, stride_jac)`` :class:`~stridemap.core.calls.BufferedCall` buffers
        of the compiled driver, on shared argument arrays (made on the thread's first call): no DM
        conversions per stride."""
        calls = getattr(self._local, "calls", None)
        if calls is None:
            first = BufferedCall(self._stride, 2)
            calls = self._local.calls = (first, BufferedCall(self._jac, 2, first.args))
        return calls

    def evaluate(self, x, u, *, jacobian: bool = True, ground=None) -> Stride:
        """One stride from ``x`` with setpoints ``u`` (a :class:`~stridemap.core.stride.Stride`);
        raises :class:`~stridemap.errors.StrideError` where it faults or reaches no apex within t_max."""
        x, u = self.check_inputs(x, u, ground)
        self._count()
        try:
            if self.compiled:
                out = self._buffers()[1 if jacobian else 0](x, self._full_inputs(u), self._pv)
            else:
                out = (self._jac if jacobian else self._stride)(x, self._full_inputs(u), self._pv)
        except (RuntimeError, IntegrationError) as exc:
            raise IntegrationError(f"{self.model.name}: the stride integration failed: {exc}") from exc
        Y, D = (np.asarray(o, float).ravel() for o in out[:2])
        mode, done, fault, ok = D
        nx = self.nx
        o = dict(zip(output_names(self.massive_model, self.actuation), Y[nx:].tolist()))
        sfx = [leg["suffix"] for leg in self.massive_model.legs]
        times = {f"{n}{s}": o[f"t_{n}{s}"] for s in sfx for n in ("touchdown", "stop", "liftoff")}
        if not ok:
            why = FAULT_NAMES.get(int(fault), f"fault {int(fault)}") if fault else f"no apex within t_max = {self.t_max} s"
            seen = sorted(((n, t) for n, t in times.items() if t >= 0), key=lambda e: e[1])
            raise StrideError(f"{self.model.name}: the stride from x = {x.tolist()}, u = {u.tolist()} fails: {why}",
                              time=o["stride_time"], events=seen)
        times["apex"] = o["stride_time"]
        seq = tuple(n for n, t in sorted(times.items(), key=lambda kv: kv[1]) if t >= 0)
        kw = {}
        if jacobian:
            dx, du = np.asarray(out[2], float), np.asarray(out[3], float)
            k = nx + list(o).index("x_advance")
            kw = dict(A=dx[:nx], B=du[:nx], dtimes_dx=dx[[k, k + 1]], dtimes_du=du[[k, k + 1]],
                      J_outputs=np.hstack([dx, du]))
        flows = {"hip_work": o["hip_work"], "damper_loss": o["damper_loss"],
                 **{f"impact_loss_{e}{s}": o[f"impact_loss_{e}{s}"] for s in sfx for e in IMPACT_EVENTS}}
        for f in (() if self.actuation is None else self.actuation.flows):
            nl = self.massive_model.nlegs
            flows[f.name] = np.array([o[f"{f.state}{i}"] for i in range(nl)]) if f.per_leg else o[f.state]
        E0, E1 = o["energy_start"], o["energy_end"]
        return Stride(
            model=self.model.name, state=x, touchdown=np.array([o[f"gamma_td{s}"] for s in sfx]), next=Y[:nx].copy(),
            liftoff=np.full(self.model.nlegs, np.nan), x_advance=o["x_advance"], stride_time=o["stride_time"],
            event_times={n: times[n] for n in seq}, sequence=seq, label=self.model.gait.name,
            phases=_phases(self.model, seq), energy_start=E0, energy_end=E1, energy_drift=(E1 - E0) / E0,
            inputs=u, flows=flows, outputs=o, **kw)

    def parameter_positions(self, names) -> tuple:
        """The positions in the Functions' parameter vector (see :func:`parameter_jacobian`) of the
        parameters ``names``: the model's (``model.params_type`` fields) or the actuation's runtime
        constants (:attr:`~stridemap.core.actuation.Actuation.parameter_names`)."""
        return parameter_positions(self.model, self.hs, self.actuation, names)

    def parameter_columns(self, x, u, names) -> np.ndarray:
        """∂x_{n+1}/∂(u, θ) at (x, u): the columns of B (the map's inputs), then one column per
        parameter θ in ``names`` (:meth:`parameter_positions`), exact (:func:`parameter_jacobian`:
        a library of its own on the compiled path for each set of parameters, whatever their
        order, built on first use)."""
        x, u = self.check_inputs(x, u)
        pos = self.parameter_positions(names)
        self.evaluate(x, u, jacobian=False)     # (a failing stride raises its own error here)
        canonical = tuple(sorted(pos))          # (one library per set of parameters)
        jac = parameter_jacobian(self.massive_model, self.tol, self.t_max, self.compiled, self.max_step,
                                 self.actuation, canonical)
        try:
            out = jac(x, self._full_inputs(u), self._pv)
        except (RuntimeError, IntegrationError) as exc:
            raise IntegrationError(f"{self.model.name}: the stride integration failed: {exc}") from exc
        J = np.asarray(out[3], float)[:self.nx]
        n_td = self.hs.n_td
        return J[:, [*range(n_td), *(n_td + canonical.index(i) for i in pos)]]

    def parameter_sensitivities(self, x, u, names=None) -> dict:
        """The exact ∂P/∂θ of the next section state along parameters θ of the template (its
        masses, inertias, springs, damping, servo gains...) or of the actuation's runtime constants.

        The tangents are carried along θ as along the inputs (:func:`parameter_jacobian`): the
        variational equation, the impacts' jump maps differentiated along θ (the plastic touchdown
        and stop through the mass matrix, M(q)(q̇⁺ − q̇⁻) = J_cᵀ Λ), and the event-time terms.
        ``names``: default every model parameter. Returns ``{name: ∂x_{n+1}/∂θ}`` (arrays over
        the section states, per unit of the parameter in the template's units, SI). A parameter
        the actuation replaces (e.g. the template's own stance torques under a controller) has
        the zero column it should have.

        >>> import numpy as np
        >>> from stridemap import ReturnMap
        >>> P = ReturnMap("massive_hopper", compiled=False)
        >>> d = P.parameter_sensitivities(*P.model.example, names=("k",))
        >>> d["k"].shape
        (6,)
        """
        names = tuple(self.model.generated.PARAMS) if names is None else distinct_names("parameter names", names)
        if not names:
            self.check_inputs(x, u)
            return {}
        J = self.parameter_columns(x, u, names)
        n_td = self.hs.n_td
        return {n: J[:, n_td + j].copy() for j, n in enumerate(names)}

    def energy(self, x) -> float:
        """The total energy at a section state [J] (l = l0, ẏ = l̇ = 0)."""
        x = real_vector(f"{self.model.name} section state x", x, self.nx, labels=self.model.state_names)
        return self.model.apex_energy(x, self._pv)[0]

    def energy_and_gradient(self, x: np.ndarray):
        """(E [J], ∇E) at a section state x (a 1-D float array, not checked)."""
        return self.model.apex_energy(np.asarray(x, float), self._pv)

    def ground_heights(self, ground) -> np.ndarray:
        """Flat ground only: zeros (ValueError for any other ground)."""
        if ground is not None:
            raise ValueError(f"model {self.model.name!r}: uneven ground needs massless legs")
        return np.zeros(self.model.nlegs)

    def integrator_stats(self, x, u) -> dict:
        """The compiled driver's counters of one map + Jacobian evaluation
        (:data:`stridemap.core.integrator.STATS`); ValueError on the interpreted path."""
        if self._stats is None:
            raise ValueError("stats are counted by the compiled driver (compiled=True)")
        x, u = self.check_inputs(x, u)
        c = np.asarray(self._stats(x, self._full_inputs(u), self._pv), float).ravel()
        return {"method": "dop853", **dict(zip(dop853.STATS, c.astype(int).tolist()))}

    def stats(self, x, u) -> dict:
        """The compiled driver's counters of one map + Jacobian evaluation (:data:`integrator.STATS`)."""
        return {k: v for k, v in self.integrator_stats(x, u).items() if k != "method"}

    def trajectory(self, x, u, n: int = 400, *, ground=None) -> Trajectory:
        """States, leg lengths, absolute leg angles γ and contacts sampled over one stride (for plots),
        integrated by CasADi's ``erk`` on the sample grid (whichever path evaluates the map); the
        modes of each leg (:data:`~stridemap.core.massive.MODE_NAMES`) and the integrated hip work
        and damper loss are in ``Trajectory.states`` (``mode``, ``W_hip``, ``W_damp``)."""
        if not (isinstance(n, (int, np.integer)) and 2 <= n <= 100000):
            raise ValueError(f"trajectory needs 2 <= n <= 100000 samples, got {n!r}")
        stride = self.evaluate(x, u, jacobian=False, ground=ground)
        hs, mm = self.hs, self.massive_model
        grid = list(np.linspace(0.0, stride.stride_time, int(n)))
        F = erk_integrator("massive_dense", hs, self.tol, grid, self.max_step)
        z0 = hs.initial_vector(stride.state, self._pv, self._full_inputs(stride.inputs))
        Zs = np.asarray(F(x0=z0, p=np.concatenate([self._full_inputs(stride.inputs), self._pv]))["xf"])
        nq, nl = mm.nq, mm.nlegs
        z, pv = ca.SX.sym("z", hs.nz), ca.SX.sym("p", mm.n_param_vector)
        q, qd = z[0:nq], z[nq:2 * nq]
        gam = ca.Function("gamma", [z, pv], [ca.vertcat(*[mm.leg_angle(i, q, qd, pv)[0] for i in range(nl)])])
        G = np.asarray(gam.map(Zs.shape[1])(Zs, self._pv)).T
        L = Zs[list(mm.length_index)].T
        modes = np.stack([Zs[hs.index[f"mode{i}"]] for i in range(nl)], axis=1)
        toes = np.stack([Zs[hs.index[f"toe{i}"]] for i in range(nl)], axis=1)
        states = {"mode": modes.round().astype(int), "W_hip": Zs[hs.index["W_hip"]].copy(),
                  "W_damp": Zs[hs.index["W_damp"]].copy()}
        return Trajectory(t=np.array(grid), q=Zs[0:nq].T, qd=Zs[nq:2 * nq].T, leg_length=L, leg_angle=G,
                          contact=modes == 1, toe=toes, stride=stride, states=states)


def _phases(model, sequence) -> tuple:
    """The phases a stride's events visit: with one leg its modes
    (:data:`~stridemap.core.massive.MODE_NAMES`), with several the gait's phase of each contact
    pattern (a leg in contact from its touchdown to its lift-off or stop)."""
    if model.nlegs == 1:
        mode = {"touchdown": 1, "liftoff": 2, "stop": 3}
        return (MODE_NAMES[0],) + tuple(MODE_NAMES[mode[e]] for e in sequence if e in mode)
    sfx = [leg["suffix"] for leg in model.metadata["legs"]]
    contact = [0] * model.nlegs
    out = [model.gait.phase_of(contact)]
    for e in sequence:
        for i, s in enumerate(sfx):
            if e in (f"touchdown{s}", f"liftoff{s}", f"stop{s}") and contact[i] != (e == f"touchdown{s}"):
                contact[i] = int(e == f"touchdown{s}")
                out.append(model.gait.phase_of(contact))
    return tuple(out)


register_map_kind("massive", MassiveMap)
