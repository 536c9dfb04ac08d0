"""The controlled robot's return map: bounding controller + drive + damped legs.

:class:`ControlledMap` is the engine's one :class:`~stridemap.core.returnmap.ReturnMap` with the
:class:`~stridemap.robot.controller.BoundingController` as its actuation
(``ReturnMap(model, params, actuation=controller)``), plus the robot's conveniences: a
constructor from the drive and the sweep reference, a controller (or its input vector) as the
input, :meth:`~ControlledMap.with_damping`, :attr:`~ControlledMap.template_map`. Its strides are
:class:`RobotStride` (a :class:`~stridemap.core.stride.Stride` with the drive and the damping).
Each leg's stance is a *sweep* (commanded
torque −T through the drive of :mod:`stridemap.robot.drive`) until its sweep-limit event, then a
*coast* (no torque). The drive's regime (current mode / voltage-limited, driving / back-driven)
is a discrete state switched by zero-crossing events, so the right-hand side is smooth between
events and the map's Jacobians are exact. The map input is the controller's vector

    u = (γ_td per leg, T per leg, γ_sweep per leg)           (BoundingController.input_names)

and ``B = ∂P/∂u`` has a column for each: ∂P/∂γ_td, ∂P/∂torque, ∂P/∂sweep-limit. The stride also
carries the energy flows W_hip = ∫ Σ τ_i φ̇_i dt (hip work on the legs), W_damp = ∫ Σ b l̇_i² dt
(damper loss; b the damping each leg declares) and W_el = ∫ V_b i_b dt (energy drawn at the
battery terminals, rule 1 of :class:`~stridemap.robot.controller.BoundingController`), with
E_end − E_start = W_hip − W_damp (``tests/robot/test_controlled.py`` checks it to 1e-9 relative).

By default (``compiled="auto"``) the map runs on the compiled DOP853 driver of
:mod:`stridemap.core.integrator`, as the template's :class:`~stridemap.core.returnmap.ReturnMap`
does: one step Function per contact configuration, in which the drive's regime flags are entries
of the state (the drive is linear in them), so the code does not grow with the combinations of
regimes; the sensitivities are carried along the six controller inputs only. Its library builds
once for every drive (≈ 6–10 s, cached on disk: the drive's constants are parameters), and a
stride with A and B takes about 0.3 ms, some 350 times less than on the interpreted path
(``benchmarks/robot_compiled.py``). Compiled and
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

from dataclasses import dataclass, fields
from functools import cached_property

import numpy as np

from .controller import BoundingController
from .drive import DriveParams
from .presets import DEFAULT as DEFAULT_PRESET
from ..core.actuated import leg_damping
from ..core.functions import METHODS
from ..core.massivemap import MassiveMap
from ..core.model import get_model
from ..core.returnmap import DEFAULT_TOL, ReturnMap
from ..core.stride import Stride
from ..util.validation import distinct_names

__all__ = ["ControlledMap", "ControlledMassiveMap", "RobotStride", "sensitivity_inputs"]


@dataclass(frozen=True)
class RobotStride(Stride):
    """One stride of the controlled robot: a :class:`~stridemap.core.stride.Stride` of the actuated
    map, with the drive and the damping it used.

    Attributes
    ----------
    state: start apex x_n; inputs: the controller vector u_n (``input_names`` order)
    next: next apex x_{n+1}; liftoff: lift-off angles [rad]; touchdown: the touchdown angles
    x_advance [m], stride_time [s], event_times (touchdown / lift-off / apex), sequence, label
    energy_start, energy_end [J]
    hip_work, damper_loss, battery_energy [J]: W_hip, W_damp, W_el over the stride (``flows``)
    sweep_time, limited_time: per leg, the time [s] spent sweeping and voltage-limited
    drive, damping: the drive constants and the leg damping b [N s/m] the stride used
    A = ∂P/∂x, B = ∂P/∂u (columns: touchdown angles, torques, sweep limits) when requested
    """

    drive: DriveParams | None = None
    damping: float | tuple | None = None

    @property
    def hip_work(self) -> float:
        """W_hip = ∫ Σ τ_i φ̇_i dt over the stride [J]."""
        return self.flows["hip_work"]

    @property
    def damper_loss(self) -> float:
        """W_damp = ∫ Σ b_i l̇_i² dt over the stride [J]."""
        return self.flows["damper_loss"]

    @property
    def battery_energy(self) -> float:
        """W_el = ∫ V_b i_b dt at the battery terminals over the whole stride [J]."""
        return self.flows["battery_energy"]

    @property
    def sweep_time(self) -> np.ndarray:
        """Per leg, the time spent sweeping [s]."""
        return self.flows["sweep_time"]

    @property
    def limited_time(self) -> np.ndarray:
        """Per leg, the time the drive is voltage-limited [s]."""
        return self.flows["limited_time"]


_STRIDE_FIELDS = tuple(f.name for f in fields(Stride))


def sensitivity_inputs(nlegs: int) -> list[int]:
    """The indices in the hybrid system's inputs (γ_td, ground height, torque, sweep limit per leg)
    of the controller inputs the compiled map is differentiated along: touchdown angles, torques,
    sweep limits (``HybridSystem.input_position`` of the bounding controller).

    >>> sensitivity_inputs(2)
    [0, 1, 4, 5, 6, 7]
    """
    return list(range(nlegs)) + list(range(2 * nlegs, 4 * nlegs))


def _template(m, drive, reference):
    legs = tuple(n or "leg" for n in m.gait.legs)
    n = len(legs)
    return BoundingController(touchdown=(0.1,) * n, torque=(0.0,) * n, sweep_limit=(0.0,) * n, drive=drive,
                              sweep_reference=reference, legs=legs)


class ControlledMap(ReturnMap):
    """Apex-to-apex map of the robot under the bounding controller, with exact A and B: the
    :class:`~stridemap.core.returnmap.ReturnMap` of ``model`` actuated by a
    :class:`~stridemap.robot.controller.BoundingController` of this drive and sweep reference.

    Parameters
    ----------
    params: the model's parameters (default: its defaults; Scout II:
        :class:`~stridemap.core.params.Scout2Params`). Its hip torques (``tau_b``, ``tau_f``) must
        be 0: the hip torques come from the controller and drive. The damping is each leg's
        declared damping parameter (Scout II: ``b`` per virtual leg, the template's
        ``virtual_damping`` = 90 N s/m for the robot).
    model: the template (default: the default robot preset's, :data:`stridemap.robot.presets.DEFAULT`):
        any template whose legs each declare a hip torque (refused by name otherwise).
    drive: :class:`~stridemap.robot.drive.DriveParams` (default: Section 2.6 and the stated motor defaults).
    sweep_reference: ``"body"`` or ``"ground"`` (see :mod:`stridemap.robot.controller`).
    tol, t_max: as for :class:`~stridemap.core.returnmap.ReturnMap`. A map may be shared by threads
        (each thread evaluates through its own buffers, as the passive map does).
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
        RuntimeError) or ``False`` (interpreted), as for the ReturnMap. Only the ``erk``
        integrator has a compiled counterpart: with ``integrator="cvodes"`` the map is interpreted
        (``compiled=True`` is refused). The compiled driver integrates the hybrid system without
        turning-point events (it checks in-step crossings itself) and differentiates along the
        controller inputs (:func:`sensitivity_inputs`); its library is built on first use (≈ 2.1 MB
        of C in three translation units compiled at the same time; the coinciding events'
        whole-transition Jacobians, 1.1 MB of it, at -O0) and cached on disk
        (:mod:`stridemap.core.compiled`), one library per sweep reference: the drive's constants
        are runtime parameters of the compiled functions
        (:class:`~stridemap.robot.drive.DriveCoefficients`, the controller's
        ``parameter_names``), as the damping is, so a map of another drive or damping
        (:meth:`with_damping`) reuses the library. ``trajectory`` samples the stride on ``erk``.
    """

    def __new__(cls, params=None, **kwargs):
        """A template of another kind than massless legs (``Model.kind``) gets the controlled map of
        its kind: legs with mass :class:`ControlledMassiveMap`."""
        if cls is ControlledMap:
            model = kwargs.get("model")
            kind = get_model(DEFAULT_PRESET.model if model is None else model).kind
            if kind != "massless":
                if kind not in CONTROLLED_KINDS:
                    raise ValueError(f"no controlled map is registered for models of kind {kind!r}")
                return super().__new__(CONTROLLED_KINDS[kind])
        return super().__new__(cls)

    def __init__(self, params=None, *, drive: DriveParams | None = None, sweep_reference: str = "body",
                 model=None, tol: float = DEFAULT_TOL, t_max: float | None = None, compiled="auto",
                 integrator: str = "erk"):
        model = get_model(DEFAULT_PRESET.model if model is None else model)
        params = model.default_params() if params is None else params
        if not isinstance(params, model.params_type):
            raise ValueError(f"params must be a {model.params_type.__name__}, got {type(params).__name__}")
        for n in (model.generated.INPUTS if model.kind == "massless" else ()):
            if getattr(params, n) != 0:
                raise ValueError(f"parameter {n!r} = {getattr(params, n)} must be 0 for the controlled robot: "
                                 f"the hip torques come from the controller through the drive")
        drive = DriveParams() if drive is None else drive
        if not isinstance(drive, DriveParams):
            raise ValueError(f"drive must be a DriveParams, got {type(drive).__name__}")
        if sweep_reference not in ("body", "ground"):
            raise ValueError(f"sweep_reference must be 'body' or 'ground', got {sweep_reference!r}")
        if not (isinstance(tol, (int, float)) and 1e-15 <= tol <= 1e-3):
            raise ValueError(f"tol must be in [1e-15, 1e-3], got {tol!r}")
        if not (isinstance(integrator, str) and integrator in METHODS):
            raise ValueError(f"integrator must be one of {', '.join(map(repr, METHODS))}, got {integrator!r}")
        #: the drive constants and the sweep reference of the controller
        self.drive, self.sweep_reference = drive, sweep_reference
        super().__init__(model, params, actuation=_template(model, drive, sweep_reference), tol=tol, t_max=t_max,
                         compiled=compiled, integrator=integrator)
        self._dampers = tuple(dict.fromkeys(leg_damping(self.model)))

    @property
    def damping(self):
        """The leg damping [N s/m]: the value of the legs' damping parameter (a tuple, one per
        parameter, where the legs declare several)."""
        vals = tuple(float(getattr(self.params, n)) for n in self._dampers)
        return vals[0] if len(vals) == 1 else vals

    def with_damping(self, b: float) -> "ControlledMap":
        """The same robot (drive, sweep reference, tolerances) with every leg's damping ``b`` [N s/m]."""
        return ControlledMap(self.params.replace(**{n: b for n in self._dampers}), drive=self.drive,
                             sweep_reference=self.sweep_reference, model=self.model, tol=self.tol, t_max=self.t_max,
                             integrator=self._method, compiled=self.compiled)

    @property
    def integrator(self) -> str:
        """The interpreted integrator chosen, ``"erk"`` or ``"cvodes"`` (:attr:`compiled` says whether the
        compiled driver evaluates the map; :attr:`ReturnMap.integrator` says ``"dop853"`` then)."""
        return self._method

    @property
    def nu(self) -> int:
        """Number of legs (each has a touchdown angle, a torque and a sweep limit; ``input_names``)."""
        return self.model.nlegs

    @cached_property
    def template_map(self) -> ReturnMap:
        """The template's :class:`~stridemap.core.returnmap.ReturnMap` with the same parameters and no
        damping (interpreted): the apex geometry (touchdown indicators) and energy of the same model."""
        return ReturnMap(self.model, self.params.replace(**{n: 0.0 for n in self._dampers}), tol=self.tol,
                         t_max=self.t_max, compiled=False)

    def controller(self, inputs) -> BoundingController:
        """The (validated) controller of an input vector or controller."""
        if isinstance(inputs, BoundingController):
            if inputs.drive != self.drive or inputs.sweep_reference != self.sweep_reference:
                raise ValueError("the controller's drive and sweep_reference must be those of the map")
            return inputs
        return self.actuation.with_inputs([float(v) for v in np.asarray(inputs, float).ravel()])

    def evaluate(self, x, controller, *, jacobian: bool = True, ground=None) -> RobotStride:
        """One stride from apex ``x`` under ``controller`` (a BoundingController or its input vector),
        on flat ground or the ground heights ``ground`` (as :meth:`ReturnMap.evaluate`)."""
        c = self.controller(controller)
        s = super().evaluate(x, np.asarray(c.inputs(), float), jacobian=jacobian, ground=ground)
        return RobotStride(**{n: getattr(s, n) for n in _STRIDE_FIELDS}, drive=self.drive, damping=self.damping)

    def parameter_sensitivities(self, x, controller, names=None) -> dict:
        """The exact ∂P/∂θ of the next apex along parameters θ of the robot: the template's (its
        masses, inertias, geometry, springs, the legs' damping ``"b"``...) and the drive's constants
        (fields of :class:`~stridemap.robot.drive.DriveParams`).

        The compiled driver carries the tangents along the template's parameters and along the
        drive's coefficients (:class:`~stridemap.robot.drive.DriveCoefficients`, runtime
        parameters of the map) as it does along the controller inputs — the variational equation
        and the event-time terms, on legs with mass also the impacts' jump maps differentiated
        along θ — and a drive field's column is the chain rule through the coefficients,
        ∂P/∂θ = Σ_k ∂P/∂c_k ∂c_k/∂θ (:meth:`DriveCoefficients.jacobian`; an integer field such as
        ``motors_per_leg`` is differentiated as a real). ``names``: default the damping and every
        drive field. Returns ``{name: ∂x_{n+1}/∂θ}`` (arrays over the apex states, per unit of the
        parameter, SI). Massless legs: compiled maps only; legs with mass: either path
        (:meth:`MassiveMap.parameter_columns
        <stridemap.core.massivemap.MassiveMap.parameter_columns>`). On the compiled path each set
        of template parameters asked for is a library of its own, built on first use (about as
        long as the map's); the drive's fields share one.

        >>> import numpy as np
        >>> from stridemap.core.params import Scout2Params
        >>> R = ControlledMap(Scout2Params(b=90.0))
        >>> d = R.parameter_sensitivities([0.33, 0.0, 1.0, 1.5], [*np.deg2rad([24, 10]), 15.0, 15.0, 0.0, 0.0],
        ...                               names=("b", "V_nom")) if R.compiled else {"b": np.zeros(4)}
        >>> d["b"].shape
        (4,)
        """
        from .drive import DriveCoefficients
        fields = DriveParams.names()
        template = tuple(self.model.generated.PARAMS)
        both = set(template) & set(fields)
        if names is None:
            names = (*self._dampers, *(n for n in fields if n not in both))
        names = distinct_names("parameter names", names)
        bad = [n for n in names if n not in template and n not in fields]
        if bad:
            raise ValueError(f"unknown parameter(s) {bad}: parameters of the template {self.model.name!r} "
                             f"({', '.join(template)}) or drive fields ({', '.join(fields)})")
        clash = [n for n in names if n in both]
        if clash:
            raise ValueError(f"{clash} name both a parameter of the template {self.model.name!r} and a drive field: "
                             f"rename the template's parameter to tell them apart")
        c = self.controller(controller)
        u = np.asarray(c.inputs(), float)
        self.check_inputs(x, u)
        if not names:
            return {}
        own = tuple(n for n in template if n in names)     # (in the template's order: one library per set)
        consts = tuple(self.actuation.parameter_names) if any(n in fields for n in names) else ()
        Jw = self._parameter_columns(x, c, (*own, *consts))
        nu, nt = len(u), len(own)
        out = {}
        dcoef = None
        for n in names:
            if n in template:
                out[n] = Jw[:, nu + own.index(n)].copy()
            else:
                if dcoef is None:
                    dcoef = DriveCoefficients.jacobian(self.drive)
                out[n] = Jw[:, nu + nt:] @ dcoef[:, fields.index(n)]
        return out

    def _parameter_columns(self, x, c, params) -> np.ndarray:
        """∂x_{n+1}/∂(u, θ): the columns of B, then those along ``params`` (model parameters or the
        drive's coefficients), from the compiled library of its own."""
        from ..core.functions import compiled_actuated_parameter_jacobian
        if not self.compiled:
            raise ValueError("parameter_sensitivities needs the compiled map (compiled=True or 'auto' with a C compiler)")
        self.evaluate(x, c, jacobian=False)   # (a failing stride raises its own error here)
        jac = compiled_actuated_parameter_jacobian(self.model, self.actuation, self.tol, self.t_max, params)
        _, _, _, Jw = jac(np.asarray(x, float), self._p_inputs(np.asarray(c.inputs(), float), self._flat), self._pv)
        return np.asarray(Jw)     # (the library's Y is the next apex only)

    def trajectory(self, x, controller, n: int = 400, *, ground=None) -> dict:
        """One stride sampled at ``n`` instants (for plots).

        Returns a dict of arrays: ``t`` [s]; ``q``, ``qd`` (Cartesian coordinates and rates, rows);
        ``leg_angle`` [rad] and ``leg_length`` [m] per leg (flight legs at rest length, at the
        touchdown angle before and the lift-off angle after their stance); ``contact``, ``sweeping``,
        ``limited`` per leg (booleans); ``W_hip``, ``W_damp``, ``W_el`` [J] accumulated from the apex;
        and ``stride``, the :class:`RobotStride` (:meth:`ReturnMap.trajectory` gives the same samples
        as a :class:`~stridemap.core.stride.Trajectory`).
        """
        tr = super().trajectory(x, self.controller(controller), n, ground=ground)
        st = tr.states
        return {"t": tr.t, "q": tr.q.copy(), "qd": tr.qd.copy(), "leg_angle": tr.leg_angle, "leg_length": tr.leg_length,
                "contact": tr.contact, "sweeping": st["sweep"], "limited": st["vlim"],
                "W_hip": st["W_hip"], "W_damp": st["W_damp"], "W_el": st["W_el"], "stride": tr.stride}


class ControlledMassiveMap(ControlledMap, MassiveMap):
    """The controlled robot on legs with mass: the :class:`~stridemap.core.massivemap.MassiveMap`
    of a massive-leg template driven by the :class:`~stridemap.robot.controller.BoundingController`
    and its drive (:mod:`stridemap.core.massiveactuated`), with the robot's conveniences of
    :class:`ControlledMap` (the controller or its vector as the input, :class:`RobotStride`,
    :meth:`~ControlledMap.with_damping`, the damping), so that the robot's solvers
    (:mod:`stridemap.robot.limitcycle`) and sweep tasks take it as they take the massless robot.

    ``ControlledMap(params, model=...)`` of a massive-leg template is one of these. The controller's
    touchdown angles are the flight servo's setpoints (the leg swings there; the angle at touchdown
    is a result, ``RobotStride.touchdown``); its sweep torques and sweep limits drive the hips on
    the ground. The template's own stance torques are not used. The map runs on the compiled
    DOP853 driver or CasADi's ``erk`` (``integrator="erk"`` only).

    Example
    -------
    >>> import numpy as np
    >>> from stridemap.robot.controlled import ControlledMap
    >>> R = ControlledMap(model="scout2_replica", compiled=False)
    >>> type(R).__name__, R.damping, R.nu, R.input_names[:2]
    ('ControlledMassiveMap', 90.0, 2, ('back_touchdown_angle', 'front_touchdown_angle'))
    """

    def _parameter_columns(self, x, c, params) -> np.ndarray:
        """∂x_{n+1}/∂(u, θ) on legs with mass (:meth:`MassiveMap.parameter_columns
        <stridemap.core.massivemap.MassiveMap.parameter_columns>`, either path)."""
        return MassiveMap.parameter_columns(self, x, np.asarray(c.inputs(), float), params)

    def trajectory(self, x, controller, n: int = 400, *, ground=None):
        """One stride sampled at ``n`` instants: the
        :class:`~stridemap.core.stride.Trajectory` of :meth:`MassiveMap.trajectory`."""
        return MassiveMap.trajectory(self, x, self.controller(controller), n, ground=ground)


#: The controlled map of each model kind other than massless legs (``ControlledMap(model=...)``
#: dispatches on ``Model.kind``).
CONTROLLED_KINDS = {"massive": ControlledMassiveMap}
