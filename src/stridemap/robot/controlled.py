"""The controlled robot's return map: bounding controller + drive + damped legs.

The hybrid ODE is :class:`~stridemap.core.hybrid.HybridSystem` with a
:class:`~stridemap.robot.controller.BoundingController`: each leg's stance is a *sweep* (commanded
torque −T through the drive of :mod:`stridemap.robot.drive`) until its sweep-limit event, then a
*coast* (no torque). The drive's regime (current mode / voltage-limited, driving / back-driven)
is a discrete state switched by zero-crossing events, so the right-hand side is smooth between
events and the map's Jacobians are exact. The map input is the controller's vector

    u = (γ_td per leg, T per leg, γ_sweep per leg)           (BoundingController.input_names)

and ``B = ∂P/∂u`` has a column for each: ∂P/∂γ_td, ∂P/∂torque, ∂P/∂sweep-limit. The stride also
carries the energy flows W_hip = ∫ Σ τ_i φ̇_i dt (hip work on the legs), W_damp = ∫ Σ b l̇_i² dt
(damper loss) and W_el = ∫ V_b i_b dt (energy drawn at the battery terminals), with
E_end − E_start = W_hip − W_damp (``tests/robot/test_controlled.py`` checks it to 1e-9 relative).

By default (``compiled="auto"``) the map runs on the compiled DOP853 driver of
:mod:`stridemap.core.integrator`, as the template's :class:`~stridemap.core.returnmap.ReturnMap`
does: one step Function per contact configuration, in which the drive's regime flags are entries
of the state (the drive is linear in them), so the code does not grow with the combinations of
regimes; the sensitivities are carried along the six controller inputs only. Its library builds
once (≈ 10 s, cached on disk), and a stride with A and B takes about 0.4 ms, some 400 times less
than on the interpreted path (``benchmarks/robot_compiled.py``). Compiled and
interpreted agree to ≈ 1e-11 (next apex, A, B, event times, energy flows) on every event sequence
(``tests/robot/test_robot_compiled.py``). Without a C compiler, or with ``compiled=False``, one of
two CasADi integrators of the same hybrid system, events and forward sensitivities runs
(``integrator=``): ``erk`` (the default; error control on every state at ``tol``) and SUNDIALS
``cvodes`` (BDF, steps capped at ``functions.CVODES_STEP`` = 0.5 ms so that CasADi can locate each
event within CVODES's last step). They agree to ≈ 1e-8 — the next apex, the event sequence and
times, A and all six columns of B — limited by CVODES's event-time resolution (≈ 1e-10 s), and
both agree with central differences (``tests/robot/test_robot_integrators.py``).

Example
-------
>>> import numpy as np
>>> from stridemap.robot.controller import BoundingController
>>> from stridemap.core.params import Scout2Params
>>> from stridemap.robot.controlled import ControlledMap
>>> c = BoundingController(touchdown=np.deg2rad([24, 10]), torque=[15.0, 15.0], sweep_limit=[0.0, 0.0])
>>> R = ControlledMap(Scout2Params(b=90.0))            # Table 2.3 damping, 90 N s/m per virtual leg
>>> s = R.evaluate([0.33, 0.0, 1.0, 1.5], c)
>>> s.label, s.A.shape, s.B.shape
('double_stance', (4, 4), (4, 6))
>>> round(s.hip_work, 3), round(s.damper_loss, 3), round(s.battery_energy, 3)   # J
(6.336, 8.113, 27.298)
>>> abs(s.energy_end - s.energy_start - (s.hip_work - s.damper_loss)) < 1e-9 * s.energy_start
True
>>> Rc = ControlledMap(Scout2Params(b=90.0), integrator="cvodes")    # the second integrator
>>> sc = Rc.evaluate([0.33, 0.0, 1.0, 1.5], c)
>>> sc.sequence == s.sequence, bool(abs(sc.next - s.next).max() < 1e-7), bool(abs(sc.B - s.B).max() < 1e-7)
(True, True, True)
"""
from __future__ import annotations

import hashlib
import threading
import warnings
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from .controller import BoundingController
from .drive import DriveParams
from .presets import DEFAULT as DEFAULT_PRESET
from ..errors import IntegrationError
from ..core.hybrid import HybridSystem
from ..core.model import get_model
from ..core.params import Scout2Params
from ..core import integrator as dop853
from ..core.calls import BufferedCall
from ..core.compiled import compiler_available
from ..core.capture import captured_stderr
from ..core.functions import (CVODES_COINCIDENT, METHODS, casadi_integrator, cvodes_failure, hybrid_options,
                              jacobian_function)
from ..core.returnmap import DEFAULT_TOL, ReturnMap
from ..core.stride import OutputLayout, diagnose, ordered_events, stride_outputs

__all__ = ["ControlledMap", "RobotStride", "sensitivity_inputs"]


@dataclass(frozen=True)
class RobotStride:
    """One stride of the controlled robot.

    Attributes
    ----------
    state: start apex x_n; inputs: the controller vector u_n (``input_names`` order)
    next: next apex x_{n+1}; liftoff: lift-off angles [rad]
    x_advance [m], stride_time [s], event_times (touchdown / lift-off / apex), sequence, label
    energy_start, energy_end [J]
    hip_work, damper_loss, battery_energy [J]: W_hip, W_damp, W_el over the stride
    sweep_time, limited_time: per leg, the time [s] spent sweeping and voltage-limited
    drive, damping: the drive constants and the leg damping b [N s/m] the stride used
    A = ∂P/∂x, B = ∂P/∂u (columns: touchdown angles, torques, sweep limits) when requested
    """

    state: np.ndarray
    inputs: np.ndarray
    next: np.ndarray
    liftoff: np.ndarray
    x_advance: float
    stride_time: float
    event_times: dict
    sequence: tuple
    label: str | None
    energy_start: float
    energy_end: float
    hip_work: float
    damper_loss: float
    battery_energy: float
    sweep_time: np.ndarray
    limited_time: np.ndarray
    drive: DriveParams
    damping: float
    A: np.ndarray | None = None
    B: np.ndarray | None = None

    @property
    def speed(self) -> float:
        """Average forward speed x_advance / stride_time [m/s]."""
        return self.x_advance / self.stride_time


def _robot_outputs(hs):
    """The return map's outputs (:func:`~stridemap.core.stride.stride_outputs`) followed by W_hip, W_damp, W_el."""
    base, _ = stride_outputs(hs)
    zf, z0, pv = base.sx_in()
    Y, D, _, _ = base(zf, z0, pv)
    nl = hs.model.nlegs
    extra = ["W_hip", "W_damp", "W_el"] + [f"t_sweep{i}" for i in range(nl)] + [f"t_vlim{i}" for i in range(nl)]
    Yr = ca.vertcat(Y, *[zf[hs.index[n]] for n in extra])
    return ca.Function("outputs", [zf, z0, pv], [Yr, D, ca.jacobian(Yr, zf), ca.jacobian(Yr, z0)])


def _template(m, drive, reference):
    legs = tuple(n or "leg" for n in m.gait.legs)
    n = len(legs)
    return BoundingController(touchdown=(0.1,) * n, torque=(0.0,) * n, sweep_limit=(0.0,) * n, drive=drive,
                              sweep_reference=reference, legs=legs)


@lru_cache(maxsize=None)
def _functions(model, drive: DriveParams, reference: str, tol: float, t_max: float,
               method: str = "erk"):
    """(hybrid system, stride, stride_jac) of the controlled ``model`` (a Model: one object per
    generated content, so two models of one name never share Functions) on CasADi's ``method``
    (``"erk"`` or ``"cvodes"``), built once per drive."""
    ctrl = _template(model, drive, reference)
    hs = HybridSystem(model, controller=ctrl, turning_points=True, **hybrid_options(method))
    out = _robot_outputs(hs)
    nx = len(model.state_names)
    x, u, pv = ca.MX.sym("x", nx), ca.MX.sym("u", hs.n_inputs), ca.MX.sym("p", model.n_param_vector)
    z0 = ca.vertcat(*hs.initial_state([x[i] for i in range(nx)], pv))
    tag = "" if method == "erk" else f"_{method}"
    F = casadi_integrator("robot_ode" + tag, hs, tol, t_max, method=method)
    Y, D, _, _ = out(F(x0=z0, p=ca.vertcat(u, pv))["xf"], z0, pv)
    stride = ca.Function("robot_stride" + tag, [x, u, pv], [Y, D], ["x", "u", "p"], ["Y", "D"])
    jac = jacobian_function("robot_stride_jac" + tag, hs, out, tol, t_max, hs.n_inputs, method=method)
    return hs, stride, jac


def sensitivity_inputs(nlegs: int) -> list[int]:
    """The indices in the hybrid system's inputs (γ_td, ground height, torque, sweep limit per leg)
    of the controller inputs the map is differentiated along: touchdown angles, torques, sweep limits.

    >>> sensitivity_inputs(2)
    [0, 1, 4, 5, 6, 7]
    """
    return list(range(nlegs)) + list(range(2 * nlegs, 4 * nlegs))


@lru_cache(maxsize=None)
def _compiled_functions(model, drive: DriveParams, reference: str, tol: float, t_max: float):
    """(stride, stride_jac, stats) of the controlled ``model`` on the compiled DOP853 driver
    (:func:`stridemap.core.integrator.compile_stride`), built (or loaded from the compile cache)
    once per drive. The hybrid system has no turning-point events (the driver checks in-step
    crossings itself); dY/du has the columns of :func:`sensitivity_inputs`. RuntimeError
    without a C compiler."""
    ctrl = _template(model, drive, reference)
    hs = HybridSystem(model, controller=ctrl)
    out = _robot_outputs(hs)
    tag = hashlib.sha256(repr((drive, reference)).encode()).hexdigest()[:8]
    names = (f"{model.tag}_robot_{tag}", f"{model.tag}_robot_jac_{tag}")
    return dop853.compile_stride(names, hs, out, tol, t_max, inputs=sensitivity_inputs(model.nlegs),
                                 light_events=True)


class ControlledMap:
    """Apex-to-apex map of the robot under the bounding controller, with exact A and B.

    Parameters
    ----------
    params: :class:`~stridemap.core.params.Scout2Params` (its ``tau_b``, ``tau_f`` must be 0: the hip
        torques come from the controller and drive); ``b`` is the damping per virtual leg
        (the template's ``virtual_damping`` = 90 N s/m for the robot).
    model: the template (default: the default robot preset's, :data:`stridemap.robot.presets.DEFAULT`).
    drive: :class:`~stridemap.robot.drive.DriveParams` (default: Section 2.6 and the stated motor defaults).
    sweep_reference: ``"body"`` or ``"ground"`` (see :mod:`stridemap.robot.controller`).
    tol, t_max: as for :class:`~stridemap.core.returnmap.ReturnMap`. A map may be shared by threads
        (its evaluations are serialised).
    integrator: the CasADi integrator of the hybrid ODE, events and forward sensitivities:

        * ``"erk"`` (default): adaptive explicit Runge-Kutta with turning-point-armed events
          (:mod:`stridemap.core.hybrid`), error control on every state at ``tol``;
        * ``"cvodes"``: SUNDIALS CVODES (BDF) on the same hybrid system, an independent second
          integrator for checking the first. CasADi can locate an event only within CVODES's
          last internal step, so its steps are capped at ``functions.CVODES_STEP`` = 0.5 ms and
          it reports on a grid of that spacing (``functions.cvodes_integrator``); ≈ 10–20× slower
          than ``erk`` per stride, 4–6× with A and B (``benchmarks/robot_integrators.py``). CVODES's event times are resolved to ≈ 1e-10 s, not to
          ``event_tol``, so at tol = 1e-12 the two agree to ≈ 1e-8, not 1e-12: over 34 random
          strides near the test cases at most 1.2e-8 in the next apex, 4.9e-8 in A and B
          (relative to max(1, |entry|)) and 7.8e-10 s in the event times
          (``tests/robot/test_robot_integrators.py`` asserts 1e-7 and 1e-8 s). Events of another leg
          within ``functions.CVODES_CASCADE_TIME`` = 5 ns are applied in one transition and
          events within 0.1 ns are ordered as in the gait table. A failed event location (seen
          where a stride fails anyway) is an :class:`~stridemap.errors.IntegrationError`.
    compiled: ``"auto"`` (default: the compiled DOP853 driver when a C compiler is present, else
        the interpreted ``integrator``, with a warning), ``True`` (the compiled driver or a
        RuntimeError) or ``False`` (interpreted). Only the ``erk`` integrator has a compiled
        counterpart: with ``integrator="cvodes"`` the map is interpreted (``compiled=True`` is
        refused). The compiled driver integrates the hybrid system without turning-point events
        (it checks in-step crossings itself) and differentiates along the controller inputs
        (:func:`sensitivity_inputs`); its library is built on first use (≈ 2.1 MB of C in three
        translation units compiled at the same time; the coinciding events' whole-transition
        Jacobians, 1.1 MB of it, at -O0) and cached on disk (:mod:`stridemap.core.compiled`),
        one library per drive and sweep reference (the drive's constants are compiled in; the
        damping ``b`` is a parameter: :meth:`with_damping` reuses the library). ``trajectory`` samples the stride on ``erk``.
    """

    def __init__(self, params=None, *, drive: DriveParams | None = None, sweep_reference: str = "body",
                 model=None, tol: float = DEFAULT_TOL, t_max: float | None = None, compiled="auto",
                 integrator: str = "erk"):
        self.model = get_model(DEFAULT_PRESET.model if model is None else model)
        self.params = self.model.default_params() if params is None else params
        if not isinstance(self.params, self.model.params_type):
            raise ValueError(f"params must be a {self.model.params_type.__name__}, got {type(self.params).__name__}")
        for n in self.model.generated.INPUTS:
            if getattr(self.params, n) != 0:
                raise ValueError(f"parameter {n!r} = {getattr(self.params, n)} must be 0 for the controlled robot: "
                                 f"the hip torques come from the controller through the drive")
        self.drive = DriveParams() if drive is None else drive
        if not isinstance(self.drive, DriveParams):
            raise ValueError(f"drive must be a DriveParams, got {type(self.drive).__name__}")
        if sweep_reference not in ("body", "ground"):
            raise ValueError(f"sweep_reference must be 'body' or 'ground', got {sweep_reference!r}")
        self.sweep_reference = sweep_reference
        if not (isinstance(tol, (int, float)) and 1e-15 <= tol <= 1e-3):
            raise ValueError(f"tol must be in [1e-15, 1e-3], got {tol!r}")
        self.tol = float(tol)
        self.t_max = float(self.model.t_max if t_max is None else t_max)
        if isinstance(compiled, np.bool_):
            compiled = bool(compiled)
        if not (compiled is True or compiled is False or (isinstance(compiled, str) and compiled == "auto")):
            raise ValueError(f"compiled must be 'auto', True or False, got {compiled!r}")
        if not (isinstance(integrator, str) and integrator in METHODS):
            raise ValueError(f"integrator must be one of {', '.join(map(repr, METHODS))}, got {integrator!r}")
        if integrator != "erk":
            if compiled is True:
                raise ValueError(f"integrator={integrator!r} is interpreted: use compiled=False (or 'auto'), "
                                 f"not compiled=True")
            compiled = False
        self.integrator = integrator
        self.hybrid, stride, jac = _functions(self.model, self.drive, sweep_reference, self.tol, self.t_max,
                                              integrator)
        self.compiled = False
        if compiled:
            try:
                if not compiler_available():
                    raise RuntimeError("no C compiler found (set CC or install gcc) for compiled evaluation")
                stride, jac, _ = _compiled_functions(self.model, self.drive, sweep_reference, self.tol, self.t_max)
                self.compiled = True
            except RuntimeError as exc:
                if compiled is True:
                    raise
                warnings.warn(f"compiled evaluation unavailable, using interpreted CasADi: {exc}")
        self._call_stride, self._call_jac = BufferedCall(stride, 2), BufferedCall(jac, 2)
        self._lock = threading.Lock()  # the call buffers are per map: one evaluation at a time
        self._pv = np.asarray(self.model.param_vector(self.params), float)
        self.layout = OutputLayout(self.model)
        self._event_names = self.model.gait.event_names()
        self._event_order = {n: k for k, n in enumerate(self._event_names)}
        self._seq_cache = {}
        self._plain = ReturnMap(self.model, self.params.replace(b=0.0), tol=self.tol, t_max=self.t_max,
                                compiled=False)

    def with_damping(self, b: float) -> "ControlledMap":
        """The same robot (drive, sweep reference, tolerances) with leg damping ``b`` [N s/m] per virtual leg."""
        return ControlledMap(self.params.replace(b=b), drive=self.drive, sweep_reference=self.sweep_reference,
                             model=self.model, tol=self.tol, t_max=self.t_max, integrator=self.integrator,
                             compiled=self.compiled)

    @property
    def nu(self) -> int:
        """Number of legs (each has a touchdown angle, a torque and a sweep limit; ``input_names``)."""
        return self.model.nlegs

    @property
    def nx(self) -> int:
        """Number of apex states."""
        return len(self.model.state_names)

    @property
    def input_names(self) -> tuple:
        """Names of the map's inputs u (touchdown angles, torques, sweep limits: 3 per leg)."""
        return _template(self.model, self.drive, self.sweep_reference).input_names

    @property
    def template_map(self) -> ReturnMap:
        """The template's :class:`~stridemap.core.returnmap.ReturnMap` with the same parameters and b = 0
        (interpreted): the apex geometry (touchdown indicators) and energy of the same model."""
        return self._plain

    def __call__(self, x, controller) -> np.ndarray:
        """P(x, u): the next apex state (no Jacobians; the stride-map protocol of :mod:`stridemap.control.protocol`)."""
        return self.evaluate(x, controller, jacobian=False).next

    def _leg(self, i):
        name = self.model.gait.legs[i]
        return f"{name} " if name else ""

    def controller(self, inputs) -> BoundingController:
        """The (validated) controller of an input vector or controller."""
        if isinstance(inputs, BoundingController):
            if inputs.drive != self.drive or inputs.sweep_reference != self.sweep_reference:
                raise ValueError("the controller's drive and sweep_reference must be those of the map")
            return inputs
        return _template(self.model, self.drive, self.sweep_reference).with_inputs(
            [float(v) for v in np.asarray(inputs, float).ravel()])

    def evaluate(self, x, controller, *, jacobian: bool = True) -> RobotStride:
        """One stride from apex ``x`` under ``controller`` (a BoundingController or its input vector)."""
        c = self.controller(controller)
        nl = self.nu
        x, _ = self._plain.check_inputs(x, np.asarray(c.touchdown))
        u = np.asarray(c.inputs(), float)
        p_in = np.concatenate([u[:nl], np.zeros(nl), u[nl:]])  # ground heights: flat
        with self._lock:
            if self.integrator == "cvodes":
                Y, D, *J = self._cvodes_call(x, p_in, jacobian)
                Jx, Jw = J if jacobian else (None, None)
            elif jacobian:
                Y, D, Jx, Jw = self._call_jac(x, p_in, self._pv)
            else:
                Y, D = self._call_stride(x, p_in, self._pv)

        if jacobian:   # (the compiled driver differentiates along the controller inputs only)
            Ju = Jw if self.compiled else np.concatenate([Jw[:, :nl], Jw[:, 2 * nl:]], axis=1)
        lay = self.layout
        events = ordered_events(self._event_names, self._event_order, Y[lay.times],
                                *([CVODES_COINCIDENT] if self.integrator == "cvodes" else []))
        diagnose(self.model, self.t_max, Y[:lay.ny], D, events)
        seq = tuple(n for n, _ in events)
        label = self.model.gait.classify(seq)
        E0, E1 = Y[lay.energy]
        W = Y[lay.ny:lay.ny + 3]
        ts = Y[lay.ny + 3:lay.ny + 3 + 2 * nl]
        kw = {}
        if jacobian:
            kw = dict(A=Jx[lay.next], B=Ju[lay.next])
        return RobotStride(state=x, inputs=u, next=Y[lay.next].copy(), liftoff=Y[lay.liftoff].copy(),
                           x_advance=float(Y[lay.x_advance]), stride_time=float(Y[lay.stride_time]),
                           event_times=dict(events), sequence=seq, label=label, energy_start=float(E0),
                           energy_end=float(E1), hip_work=float(W[0]), damper_loss=float(W[1]),
                           battery_energy=float(W[2]), sweep_time=ts[:nl].copy(), limited_time=ts[nl:].copy(),
                           drive=self.drive, damping=float(self.params.b), **kw)

    def _cvodes_call(self, x, p_in, jacobian):
        """The CVODES stride: a failure is an IntegrationError carrying SUNDIALS's own message
        (CasADi's dump of the failed call's inputs on stderr is dropped; other output passes)."""
        call = self._call_jac if jacobian else self._call_stride
        with captured_stderr() as err:
            try:
                return call(x, p_in, self._pv)
            except (IntegrationError, RuntimeError) as exc:
                failed, err[1] = exc, False
        raise cvodes_failure(err[0], failed) from None

    def trajectory(self, x, controller, n: int = 400) -> dict:
        """One stride sampled at ``n`` instants (for plots).

        Returns a dict of arrays: ``t`` [s]; ``q``, ``qd`` (Cartesian coordinates and rates, rows);
        ``leg_angle`` [rad] and ``leg_length`` [m] per leg (flight legs at rest length, at the
        touchdown angle before and the lift-off angle after their stance); ``contact``, ``sweeping``,
        ``limited`` per leg (booleans); ``W_hip``, ``W_damp``, ``W_el`` [J] accumulated from the apex;
        and ``stride``, the :class:`RobotStride`.
        """
        if not (isinstance(n, (int, np.integer)) and 2 <= n <= 100000):
            raise ValueError(f"trajectory needs 2 <= n <= 100000 samples, got {n!r}")
        c = self.controller(controller)
        stride = self.evaluate(x, c, jacobian=False)
        hs, model, nl = self.hybrid, self.model, self.nu
        u = np.asarray(c.inputs(), float)
        grid = list(np.linspace(0.0, stride.stride_time, int(n)))
        F = casadi_integrator("robot_dense", hs, self.tol, grid, method=self.integrator)
        p_in = np.concatenate([u[:nl], np.zeros(nl), u[nl:], self._pv])
        Zs = np.asarray(F(x0=hs.initial_vector(stride.state, self._pv), p=p_in)["xf"])
        nq = model.nq
        z = ca.SX.sym("z", hs.nz)
        pv = ca.SX.sym("p", model.n_param_vector)
        toe = ca.vertcat(*[z[hs.index[f"toe{i}"]] for i in range(nl)])
        legs = [model.leg(i, z[0:nq], z[nq:2 * nq], toe, pv) for i in range(nl)]
        kin = ca.Function("kin", [z, pv], [ca.vertcat(*[lg[0] for lg in legs]), ca.vertcat(*[lg[1] for lg in legs])])
        L, G = kin.map(Zs.shape[1])(Zs, self._pv)
        L, G = np.asarray(L).T, np.asarray(G).T
        modes = np.stack([Zs[hs.index[f"mode{i}"]] for i in range(nl)], axis=1)
        contact = modes == 1
        for i in range(nl):
            L[~contact[:, i], i] = self.params.l0
            G[modes[:, i] == 0, i] = u[i]
            G[modes[:, i] == 2, i] = stride.liftoff[i]
        row = lambda name: Zs[hs.index[name]].copy()
        return {"t": np.array(grid), "q": Zs[0:nq].T.copy(), "qd": Zs[nq:2 * nq].T.copy(), "leg_angle": G,
                "leg_length": L, "contact": contact,
                "sweeping": np.stack([row(f"sweep{i}") for i in range(nl)], axis=1) > 0.5,
                "limited": np.stack([row(f"vlim{i}") for i in range(nl)], axis=1) > 0.5,
                "W_hip": row("W_hip"), "W_damp": row("W_damp"), "W_el": row("W_el"), "stride": stride}
