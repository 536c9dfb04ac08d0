"""The return map of a template with massive legs, with exact Jacobians through the impacts.

:class:`MassiveMap` is P(x, u) of a :class:`~stridemap.core.massive.MassiveModel`: the section
state x at one apex (q without x and the leg length, q̇ without ẏ and l̇) and the setpoints u
(the flight servo's γ_ref) → the next apex, with A = ∂P/∂x and B = ∂P/∂u exact (the jump maps'
derivatives and the event-time terms included, :mod:`stridemap.core.impacts`). It integrates
the hybrid ODE of :class:`~stridemap.core.massive.MassiveSystem` on the compiled DOP853 driver
(:func:`stridemap.core.integrator.compile_stride`, the default where a C compiler is available)
or with CasADi's ``erk`` and its event sensitivities (``compiled=False``), the same two paths as
:class:`~stridemap.core.returnmap.ReturnMap`. Each stride (:class:`MassiveStride`) reports its
events and times, the touchdown angle (a result), the kinetic energy lost at each impact, the
hip work and the damper loss, and the energies at its ends:
E_end − E_start = W_hip − W_damp − ΔE_td − ΔE_stop.

Example
-------
>>> import numpy as np
>>> P = MassiveMap("massive_hopper", compiled=False)
>>> x, u = P.model.example
>>> s = P.evaluate(x, u)
>>> s.sequence
('touchdown', 'stop', 'apex')
>>> bool(abs(s.energy_end - s.energy_start - (s.hip_work - s.damper_loss - s.impact_loss)) < 1e-8 * s.energy_start)
True
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from . import integrator as dop853
from ..errors import IntegrationError, StrideError
from .compiled import compiler_available
from .capture import quiet_casadi_event_warning
from .functions import BUILD_LOCK
from .massive import FAULT_NAMES, MassiveModel, MassiveSystem, massive_model

__all__ = ["MassiveMap", "MassiveStride", "massive_outputs", "erk_integrator", "Y_NAMES", "DEFAULT_TOL",
           "MAX_STEP", "LEG_OUTPUTS", "output_names"]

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


@dataclass(frozen=True)
class MassiveStride:
    """One stride of a massive-leg template (section → section).

    state, inputs: the start x and the setpoints u; next: P(x, u); A, B: ∂P/∂x, ∂P/∂u (None without
    ``jacobian``); x_advance [m], stride_time [s]; gamma_td: the leg angle at touchdown [rad]
    (with several legs a tuple, in leg order); event names and impact losses carry the legs' suffixes
    (``touchdown_back``) with several legs;
    event_times: event name → time [s]; sequence: the events in order; impact_losses: event →
    kinetic energy lost [J] (``touchdown``, ``stop``); hip_work W_hip = ∫ τ φ̇ dt, damper_loss
    W_damp = ∫ b l̇² dt [J]; energy_start, energy_end [J]; outputs: every continuous output
    (:data:`Y_NAMES`) by name, and J_outputs its Jacobian along (x, u) (rows in that order).
    """

    model: str
    state: np.ndarray
    inputs: np.ndarray
    next: np.ndarray
    x_advance: float
    stride_time: float
    gamma_td: float
    event_times: dict
    sequence: tuple
    impact_losses: dict
    hip_work: float
    damper_loss: float
    energy_start: float
    energy_end: float
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    outputs: dict = field(default_factory=dict, repr=False)
    J_outputs: np.ndarray | None = field(default=None, repr=False)

    @property
    def impact_loss(self) -> float:
        """The kinetic energy lost at all impacts of the stride [J]."""
        return float(sum(self.impact_losses.values()))

    @property
    def energy_residual(self) -> float:
        """(E_end − E_start) − (W_hip − W_damp − impact losses) [J]: zero but for the integration error."""
        return (self.energy_end - self.energy_start) - (self.hip_work - self.damper_loss - self.impact_loss)


#: the per-leg outputs of a template with several legs (each name with the leg's suffix) and the
#: states they read
LEG_OUTPUTS = (("gamma_td", "gamma_td"), ("t_touchdown", "t_td"), ("t_stop", "t_stop"), ("t_liftoff", "t_lo"),
               ("impact_loss_touchdown", "dE_td"), ("impact_loss_stop", "dE_stop"), ("x_toe", "toe"))


def output_names(model: MassiveModel) -> tuple:
    """The continuous outputs after the next section state: :data:`Y_NAMES` with one leg; with
    several, ``x_advance``, ``stride_time``, per leg :data:`LEG_OUTPUTS` (``gamma_td_back``, ...),
    then ``hip_work``, ``damper_loss``, ``energy_start``, ``energy_end``."""
    if model.nlegs == 1:
        return Y_NAMES
    names = ["x_advance", "stride_time"]
    for leg in model.legs:
        names += [f"{n}{leg['suffix']}" for n, _ in LEG_OUTPUTS]
    return tuple(names + ["hip_work", "damper_loss", "energy_start", "energy_end"])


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


@lru_cache(maxsize=None)
def _functions(model: MassiveModel, tol: float, t_max: float, compiled: bool, max_step: float):
    """(hs, stride, stride_jac, stats) of ``model``: ``stride(x, u, p) -> (Y, D)``,
    ``stride_jac(x, u, p) -> (Y, D, dY/dx, dY/du)``; stats None on the interpreted path."""
    with BUILD_LOCK:
        hs = MassiveSystem(model)
        outputs = massive_outputs(hs)
        names = (f"{model.tag}_massive_c", f"{model.tag}_massive_jac_c")
        if compiled:
            c_stride, c_jac, c_stats = dop853.compile_stride(names, hs, outputs, tol, t_max, max_step=max_step)
            return hs, c_stride, c_jac, c_stats
        nx, nu = len(model.state_names), hs.n_inputs
        x, u, pv = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("p", model.n_param_vector)
        z0 = ca.vertcat(*hs.initial_state([x[i] for i in range(nx)], pv, u))
        p = ca.vertcat(u, pv)
        F = erk_integrator("massive_ode", hs, tol, t_max, max_step)
        Y, D, _, _ = outputs(F(x0=z0, p=p)["xf"], z0, pv)
        stride = ca.Function(f"{model.tag}_massive_stride", [x, u, pv], [Y, D], ["x", "u", "p"], ["Y", "D"])
        # forward sensitivities along w = (x, u) in one pass, mapped to dY/dx, dY/du by the chain rule
        w = ca.vertcat(x, u)
        dz0 = ca.DM(ca.evalf(ca.densify(ca.jacobian(z0, w))))
        dp = ca.DM(ca.evalf(ca.densify(ca.jacobian(p, w))))
        Fs = erk_integrator("massive_ode_fwd", hs, tol, t_max, max_step, nfwd=nx + nu)
        xf = Fs(x0=ca.horzcat(z0, dz0), p=ca.horzcat(p, dp))["xf"]
        Yj, Dj, dYdzf, dYdz0 = outputs(xf[:, 0], z0, pv)
        J = ca.mtimes(dYdzf, xf[:, 1:]) + ca.mtimes(dYdz0, dz0)
        jac = ca.Function(f"{model.tag}_massive_stride_jac", [x, u, pv],
                          [Yj, Dj, ca.densify(J[:, :nx]), ca.densify(J[:, nx:])],
                          ["x", "u", "p"], ["Y", "D", "dYdx", "dYdu"])
        return hs, stride, jac, None


class MassiveMap:
    """The return map P(x, u) of a massive-leg template (module docstring).

    model: a :class:`~stridemap.core.massive.MassiveModel`, its registered name or the path of its
        generated module; params: parameter overrides, name → value; tol: the integration
        tolerance; t_max: the horizon [s] (default the template's); compiled: the compiled DOP853
        driver (None: where a C compiler is available) or CasADi's ``erk``; max_step: the step cap
        [s] (default :data:`MAX_STEP` of the path).
    """

    def __init__(self, model, params=None, *, tol: float = DEFAULT_TOL, t_max: float | None = None,
                 compiled: bool | None = None, max_step: float | None = None):
        self.model = massive_model(model)
        self.params = dict(params or {})
        self.p = self.model.param_vector(self.params)
        self.tol = float(tol)
        self.t_max = self.model.t_max if t_max is None else float(t_max)
        self.compiled = compiler_available() if compiled is None else bool(compiled)
        #: [s] the step cap (default :data:`MAX_STEP` of the path)
        self.max_step = MAX_STEP["dop853" if self.compiled else "erk"] if max_step is None else float(max_step)
        self.hs, self._stride, self._jac, self._stats = _functions(self.model, self.tol, self.t_max, self.compiled,
                                                                   self.max_step)

    @property
    def nx(self) -> int:
        return len(self.model.state_names)

    @property
    def nu(self) -> int:
        return len(self.model.input_names)

    def __call__(self, x, u) -> np.ndarray:
        """The next section state P(x, u)."""
        return self.evaluate(x, u, jacobian=False).next

    def evaluate(self, x, u, *, jacobian: bool = True) -> MassiveStride:
        """One stride from ``x`` with setpoints ``u``; raises :class:`~stridemap.errors.StrideError`
        where it faults or reaches no apex within t_max."""
        x = np.asarray(x, float).reshape(-1)
        u = np.atleast_1d(np.asarray(u, float)).reshape(-1)
        if x.shape != (self.nx,) or u.shape != (self.nu,) or not (np.isfinite(x).all() and np.isfinite(u).all()):
            raise ValueError(f"{self.model.name}: x must be {self.nx} finite numbers {self.model.state_names}, "
                             f"u {self.nu} {self.model.input_names}")
        try:
            out = (self._jac if jacobian else self._stride)(x, u, self.p)
        except RuntimeError as exc:
            raise IntegrationError(f"{self.model.name}: the stride integration failed: {exc}") from exc
        Y, D = (np.asarray(o, float).ravel() for o in out[:2])
        mode, done, fault, ok = D
        nx = self.nx
        o = dict(zip(output_names(self.model), Y[nx:].tolist()))
        sfx = [leg["suffix"] for leg in self.model.legs]
        times = {f"{n}{s}": o[f"t_{n}{s}"] for s in sfx for n in ("touchdown", "stop", "liftoff")}
        if not ok:
            why = FAULT_NAMES.get(int(fault), f"fault {int(fault)}") if fault else f"no apex within t_max = {self.t_max} s"
            seen = sorted(((n, t) for n, t in times.items() if t >= 0), key=lambda e: e[1])
            raise StrideError(f"{self.model.name}: the stride from x = {x.tolist()}, u = {u.tolist()} fails: {why}",
                              time=o["stride_time"], events=seen)
        times["apex"] = o["stride_time"]
        seq = tuple(n for n, t in sorted(times.items(), key=lambda kv: kv[1]) if t >= 0)
        A = B = J = None
        if jacobian:
            dx, du = np.asarray(out[2], float), np.asarray(out[3], float)
            A, B, J = dx[:nx], du[:nx], np.hstack([dx, du])
        return MassiveStride(
            model=self.model.name, state=x, inputs=u, next=Y[:nx].copy(), x_advance=o["x_advance"],
            stride_time=o["stride_time"],
            gamma_td=o["gamma_td"] if len(sfx) == 1 else tuple(o[f"gamma_td{s}"] for s in sfx),
            event_times={n: times[n] for n in seq}, sequence=seq,
            impact_losses={f"{n}{s}": o[f"impact_loss_{n}{s}"] for s in sfx for n in ("touchdown", "stop")},
            hip_work=o["hip_work"], damper_loss=o["damper_loss"], energy_start=o["energy_start"],
            energy_end=o["energy_end"], A=A, B=B, outputs=o, J_outputs=J)

    def stats(self, x, u) -> dict:
        """The compiled driver's counters of one map + Jacobian evaluation (:data:`integrator.STATS`)."""
        if self._stats is None:
            raise ValueError("stats are counted by the compiled driver (compiled=True)")
        c = np.asarray(self._stats(np.asarray(x, float), np.atleast_1d(np.asarray(u, float)), self.p), float).ravel()
        return dict(zip(dop853.STATS, c.astype(int).tolist()))
