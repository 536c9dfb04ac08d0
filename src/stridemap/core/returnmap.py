"""The apex-to-apex return map P(x, u) with exact Jacobians A = ∂P/∂x, B = ∂P/∂u.

The hybrid ODE of :mod:`stridemap.core.hybrid` is integrated from one apex to the next
(Section 3.4.1, Eqs. 3.15-3.19) by one of two integrators of the same hybrid system:

* compiled (the default when a C compiler is present): the event-driven DOP853
  driver of :mod:`stridemap.core.integrator`, CasADi-generated C;
* interpreted (``compiled=False``, or no compiler): one CasADi ``erk`` integrator
  (adaptive Runge-Kutta 5(4)) with CasADi's zero-crossing events;
  ``integrator="cvodes"`` runs SUNDIALS CVODES (BDF) on the same events instead, a check
  that agrees with erk to ≈ 1e-9 in P, A, B (event times resolved to ≈ 1e-10 s;
  :func:`~stridemap.core.functions.cvodes_integrator`, ``tests/core/test_returnmap.py``).

Either way the forward sensitivities are the exact derivatives of the discrete
solution *including the event times* (the saltation terms), so A and B (Eq. 4.8)
come from algorithmic differentiation, not from difference quotients. The two agree to
~1e-12 in P and ~1e-10 in A, B at the default tolerance (``tests/core/test_integrator.py``).

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> P = ReturnMap("slip", compiled=False)
>>> s = P.evaluate([1.0, 7.0], [np.deg2rad(28.0)])
>>> s.sequence
('touchdown', 'liftoff', 'apex')
>>> s.A.shape, s.B.shape
((2, 2), (2, 1))
"""
from __future__ import annotations

import contextlib
import math
import threading
import warnings

import casadi as ca
import numpy as np

from . import integrator as dop853
from ..errors import IntegrationError, NonFiniteStateError, ToeStubError
from .calls import BufferedCall, StrideBuffers
from .capture import captured_stderr, quiet_casadi_event_warning
from .actuated import check_actuated
from .actuation import DAMPER_LOSS, HIP_WORK
from .compiled import compiler_available
from .functions import (BUILD_LOCK, CVODES_COINCIDENT, METHODS, PROBE_LOCK, actuated_functions, apex_energy_function,
                        casadi_integrator, compiled_actuated_functions, compiled_functions, cvodes_failure,
                        probe_integrator, stride_functions, terrain_jacobian)
from .model import get_model
from .stride import COINCIDENT, Stride, Trajectory, diagnose, ordered_events
from ..util.validation import check_int, is_real, real_vector

__all__ = ["ReturnMap", "Stride", "Trajectory", "DEFAULT_TOL", "METHODS", "CVODES_COINCIDENT", "MAP_KINDS",
           "register_map_kind"]

#: The default absolute and relative tolerance of the integrators.
DEFAULT_TOL = 1e-12
_HALF_PI = math.pi / 2
_FLOAT = np.dtype(float)
#: ``FunctionBuffer.ret`` without its Python wrapper.
_ret = ca._casadi.FunctionBuffer_ret


def _plain_vector(v, n: int):
    """``v`` as a fresh float64 array if it is the common kind of vector — a 1-D float64 array, or a
    list/tuple of Python floats and ints — of size ``n``; else None (the caller's detailed checks
    then name what is wrong)."""
    if type(v) is np.ndarray:
        return v.copy() if v.dtype is _FLOAT and v.shape == (n,) else None
    if type(v) is not list and type(v) is not tuple or len(v) != n:
        return None
    for e in v:
        if type(e) is not float and type(e) is not int:   # (not bool, not a NumPy scalar)
            return None
    try:
        return np.array(v, dtype=float)
    except OverflowError:   # an int too large for a float
        return None


#: The map class of each model kind other than the massless legs' (``Model.kind`` → a ReturnMap
#: subclass); :func:`register_map_kind` fills it, ``ReturnMap(model)`` reads it.
MAP_KINDS: dict = {}


def register_map_kind(kind: str, cls) -> None:
    """Make ``ReturnMap(model)`` of a model of ``kind`` an instance of ``cls`` (a ReturnMap subclass).

    The massive-leg map registers itself (``register_map_kind("massive", MassiveMap)`` in
    :mod:`stridemap.core.massivemap`, imported with :mod:`stridemap.core`), so this module needs
    no knowledge of it.
    """
    if not (isinstance(cls, type) and issubclass(cls, ReturnMap)):
        raise ValueError(f"a map kind's class must be a ReturnMap subclass, got {cls!r}")
    MAP_KINDS[kind] = cls


class ReturnMap:
    """Apex-to-apex return map of a model, Eq. (3.17)/(3.19), with exact Jacobians.

    Parameters
    ----------
    model: a registered template name (:func:`~stridemap.core.model.available_models`), the path of a
        template file or of a generated module, or a :class:`~stridemap.core.model.Model` (required).
        A model whose legs have mass (``Model.kind == "massive"``) gets its
        :class:`~stridemap.core.massivemap.MassiveMap`, a ReturnMap of the hybrid system with
        impacts: its inputs are the flight servo's setpoints, and it takes ``max_step`` too.
    params: parameter dataclass (defaults: Table 3.1 / Table 2.3; docs/conventions.md).
    actuation: an :class:`~stridemap.core.actuation.Actuation` driving the hips (None: the
        template's own constant τ). The map's inputs u are then the actuation's
        (:attr:`input_names`: e.g. touchdown angle, torque and sweep limit per leg), B has a
        column for each, and every stride carries its integrated quantities (``Stride.flows``:
        the hip work W_hip = ∫ Σ τ_i φ̇_i dt and the damper loss W_damp = ∫ Σ b_i l̇_i² dt, with
        E_end − E_start = W_hip − W_damp, and the actuation's own, e.g. the battery energy).
        The template's legs must each declare a hip torque (refused by name otherwise) and the
        parameters' constant torques must be 0. Compiled, the driver differentiates along the
        actuation's inputs (the regime flags entries of the state, one step Function per contact
        configuration: :func:`~stridemap.core.functions.compiled_actuated_functions`).
    tol: absolute and relative tolerance of the integrator (default 1e-12; DOP853 controls
        the error of q, q̇ as scipy does, erk that of every state).
    t_max: integration horizon [s]; a stride that has not reached its apex by
        then raises a :class:`~stridemap.errors.StrideError` naming what is missing.
    compiled: ``"auto"`` (the compiled DOP853 driver when a C compiler is present, else the
        interpreted erk integrator), ``True`` or ``False``.
    integrator: the interpreted integrator, ``"erk"`` (default) or ``"cvodes"`` (SUNDIALS
        CVODES with the same events, steps capped at :data:`~stridemap.core.functions.CVODES_STEP`; agrees with erk to
        ≈ 1e-9 in P, A, B: a check, ≈ 5–20× slower). ``"cvodes"`` is always interpreted: it
        needs ``compiled`` = ``"auto"`` or ``False``; its evaluations are serialised across
        threads (stderr is captured around each, to report a failure without CasADi's dump).

    State x and input u are in the thesis order: SLIP x = (y, ẋ), u = (γ_td,);
    Scout II x = (y, θ, ẋ, θ̇) (Eq. 3.19), u = (γ_b^td, γ_f^td). SI units, radians.
    Each is a 1-D sequence of real numbers (a single number is accepted for a model with
    one input); anything else — a 2-D array, ``bool``, strings, complex — is a
    ``ValueError`` naming the argument, never a silent conversion.

    Notes
    -----
    Thread safety: one ``ReturnMap`` may be shared by any number of threads (a thread pool, Dask
    workers): every method gives exactly, bit for bit, the result of a single-threaded
    call. Each thread evaluates through its own ``casadi.FunctionBuffer`` (own arguments,
    results, work vectors and CasADi memory, created on the thread's first call and freed
    with the thread), so the compiled and the interpreted paths run concurrently; CasADi
    releases the GIL while it integrates. ``n_evaluations`` is counted under a lock and
    is exact. ``integrator_stats`` of the interpreted path shares one probe integrator
    and is serialised.

    Example
    -------
    >>> import numpy as np
    >>> from stridemap import ReturnMap
    >>> P = ReturnMap("scout2", compiled=False)
    >>> s = P.evaluate([0.32, 0.0, 1.42, 2.5], np.deg2rad([16, 12]))
    >>> s.label
    'double_stance'
    >>> from concurrent.futures import ThreadPoolExecutor   # one map, shared by threads
    >>> states = [[0.32, 0.0, 1.42, w] for w in (2.3, 2.4, 2.5, 2.6)]
    >>> with ThreadPoolExecutor(4) as pool:
    ...     nexts = list(pool.map(lambda x: P(x, np.deg2rad([16, 12])), states))
    >>> all((a == P(x, np.deg2rad([16, 12]))).all() for a, x in zip(nexts, states))
    True
    """

    def __new__(cls, *args, **kwargs):
        """A model of another kind than the thesis's massless legs (``Model.kind``, e.g. legs with
        mass) gets the map registered for its kind (:func:`register_map_kind`; the massive-leg map
        :class:`~stridemap.core.massivemap.MassiveMap`, a ReturnMap)."""
        if cls is ReturnMap:
            model = args[0] if args else kwargs.get("model")
            kind = "massless" if model is None else get_model(model).kind
            if kind != "massless":
                if kind not in MAP_KINDS:
                    raise ValueError(f"no return map is registered for models of kind {kind!r} "
                                     f"(stridemap.core.returnmap.register_map_kind)")
                return super().__new__(MAP_KINDS[kind])
        return super().__new__(cls)

    def __reduce__(self):
        raise TypeError("a ReturnMap cannot be pickled (it holds CasADi functions, per-thread buffers and its "
                        "generated model module): build one per process, e.g. with "
                        "stridemap.core.mapcache.shared_map(model, params)")

    def __init__(self, model, params=None, *, actuation=None, tol: float = DEFAULT_TOL,
                 t_max: float | None = None, compiled="auto", integrator: str = "erk"):
        self.model = get_model(model)   # a Model is used as given; a name or path is looked up
        self.params = self.model.default_params() if params is None else params
        if not isinstance(self.params, self.model.params_type):
            raise ValueError(f"params for {self.model.name!r} must be a "
                             f"{self.model.params_type.__name__}, got {type(self.params).__name__}")
        #: the :class:`~stridemap.core.actuation.Actuation` driving the hips (None: passive or the template's τ)
        self.actuation = actuation
        if actuation is not None:
            check_actuated(self.model, actuation)
            for n in self.model.generated.INPUTS:
                if getattr(self.params, n) != 0:
                    raise ValueError(f"parameter {n!r} = {getattr(self.params, n)} must be 0 for an actuated map: "
                                     f"the hip torques come from {actuation.name}")
        if not (is_real(tol) and 1e-15 <= tol <= 1e-3):
            raise ValueError(f"tol must be a number in [1e-15, 1e-3], got {tol!r}")
        self.tol = float(tol)
        t_max = self.model.t_max if t_max is None else t_max
        if not (is_real(t_max) and 0 < t_max < 1e3):
            raise ValueError(f"t_max must be a positive time in seconds below 1000, got {t_max!r}")
        self.t_max = float(t_max)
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
        self._method = integrator
        self._pv = np.asarray(self.model.param_vector(self.params), float)
        self.passive = self.model.is_passive(self.params) and actuation is None
        with BUILD_LOCK:
            if actuation is None:
                self.hybrid, self.layout, self._stride_i, self._jac_i, self._start, _, _ = stride_functions(
                    self.model, self.tol, self.t_max, self.passive, self._method)
            else:
                self.hybrid, self.layout, self._stride_i, self._jac_i, self._start, _ = actuated_functions(
                    self.model, actuation, self.tol, self.t_max, self._method)
        self._stride, self._jac = self._stride_i, self._jac_i
        self._stats = None
        self.compiled = False
        if compiled:
            try:
                with BUILD_LOCK:
                    if actuation is None:
                        self._stride, self._jac, self._stats, self._start = compiled_functions(
                            self.model, self.tol, self.t_max, self.passive)
                    else:   # (the start-apex check stays the interpreted one)
                        if not compiler_available():
                            raise RuntimeError("no C compiler found (set CC or install gcc) for compiled evaluation")
                        self._stride, self._jac, self._stats = compiled_actuated_functions(
                            self.model, actuation, self.tol, self.t_max)
                self.compiled = True
            except RuntimeError as exc:
                if compiled is True:
                    raise
                warnings.warn(f"compiled evaluation unavailable, using interpreted CasADi: {exc}")
        self._count_lock = threading.Lock()
        self._n_evaluations = 0
        self._event_names = self.model.gait.event_names()
        self._event_order = {n: k for k, n in enumerate(self._event_names)}
        self._flat = np.zeros(self.model.nlegs)
        self._flat.flags.writeable = False
        pitch = self.model.pitch_state        # the apex state that is the pitch angle (by the model)
        self._theta_index = None if pitch is None else self.model.state_names.index(pitch)
        self._seq_cache = {}
        # the fast path of evaluate (flat ground, an apex section, CasADi's erk or the compiled driver)
        self._fast = self._method == "erk" and not self.hybrid.general and actuation is None
        hs = self.hybrid
        #: the positions in p of the inputs u, and of the ground heights
        self._u_position = (np.arange(hs.n_td) if actuation is None else np.asarray(hs.input_position))
        self._h_position = np.arange(hs.n_td, hs.n_td + self.model.nlegs)
        self._a_position = np.asarray(list(hs.parameter_position.values()) if actuation is not None else [], int)
        self._a_values = np.asarray(actuation.parameter_values if actuation is not None else [], float)
        self._flow_rows = self._flow_layout()
        self._fast_sizes = (self.layout.nx, self.nu, self._theta_index, self.model.nlegs)
        lay = self.layout   # the rows [x_advance, stride_time] of dtimes_dx/du (adjacent: a slice)
        self._time_rows = (slice(lay.x_advance, lay.x_advance + 2) if lay.stride_time == lay.x_advance + 1
                           else [lay.x_advance, lay.stride_time])
        self._model_name = self.model.name
        self._local = threading.local()
        self._calls()   # this thread's buffers now; other threads make theirs on first use

    @property
    def integrator(self) -> str:
        """The integrator evaluating the map: ``"dop853"`` (compiled), ``"erk"`` or ``"cvodes"``."""
        return "dop853" if self.compiled else self._method

    def _calls(self):
        """This thread's ``(stride, stride_jac, start)`` :class:`BufferedCall` buffers (made on first use)."""
        try:
            return self._local.calls
        except AttributeError:
            calls = self._local.calls = StrideBuffers(self._stride, self._jac, self._start)
            return calls

    @property
    def n_evaluations(self) -> int:
        """Strides evaluated so far (calls of :meth:`evaluate` that passed the input checks), all threads."""
        return self._n_evaluations

    @n_evaluations.setter
    def n_evaluations(self, value):
        with self._count_lock:
            self._n_evaluations = check_int("n_evaluations", value, minimum=0)

    def _count(self):
        with self._count_lock:
            self._n_evaluations += 1

    # -- inputs -----------------------------------------------------------------------
    @property
    def nx(self) -> int:
        return self.layout.nx

    @property
    def nu(self) -> int:
        """Number of map inputs (touchdown angles: one per leg, or one shared; an actuated map: the
        actuation's inputs)."""
        return self.hybrid.n_td if self.actuation is None else len(self.actuation.input_names)

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the map inputs u (the columns of B)."""
        return self.model.input_names if self.actuation is None else tuple(self.actuation.input_names)

    def _flow_layout(self):
        """(name on the stride, row or rows of Y) of each integrated quantity of an actuated map."""
        if self.actuation is None:
            return ()
        k, nl = self.layout.ny, self.model.nlegs
        rows = [("hip_work", k), ("damper_loss", k + 1)]
        k += 2
        for f in self.actuation.flows:
            rows.append((f.name, slice(k, k + nl) if f.per_leg else k))
            k += nl if f.per_leg else 1
        return tuple(rows)

    def _p_inputs(self, u, h):
        """The map inputs of p (touchdown angles, ground heights, an actuation's other inputs) of u, h."""
        if self.actuation is None:
            return np.concatenate([u, h])
        p = np.empty(self.hybrid.n_inputs)
        p[self._u_position] = u
        p[self._h_position] = h
        p[self._a_position] = self._a_values   # the actuation's runtime constants
        return p

    def _ground(self, ground):
        """The ground height under each leg [m] (zeros for flat ground), validated."""
        nl = self.model.nlegs
        if ground is None:
            return self._flat
        legs = tuple(f"{self._leg(i)}leg".strip() for i in range(nl))
        g = real_vector("ground heights (one height per leg)", ground, nl, labels=legs, scalar_ok=True)
        l0 = self.params.l0
        for i, h in enumerate(g):
            if not (math.isfinite(h) and abs(h) < l0):
                raise ValueError(f"ground height under the {self._leg(i)}leg must be finite and within "
                                 f"(-l0, l0) = (-{l0}, {l0}) m, got {h}")
        if g.any():
            self.model.check_terrain()
        return g

    def ground_heights(self, ground) -> np.ndarray:
        """The validated ground height under each leg's touchdown [m]: ``ground`` None (flat: read-only
        zeros), one height for every leg or one per leg, each finite and in (−l0, l0) (ValueError otherwise)."""
        return self._ground(ground)

    def _state(self, x) -> np.ndarray:
        """x as a fresh 1-D float array of finite numbers (ValueError naming the bad entry)."""
        names = self.model.state_names
        where = "section state x" if self.model.general else "apex state x"
        x = real_vector(f"{self.model.name} {where}", x, len(names), labels=names)
        if not np.isfinite(x).all():
            for n, v in zip(names, x):
                if not math.isfinite(v):
                    raise ValueError(f"apex state {n} must be finite, got {v}")
        return x

    def check_inputs(self, x, u, ground=None):
        """The apex state x and touchdown angles u, validated, as fresh 1-D float arrays.

        Raises ValueError naming the bad argument or entry (a wrong size or type, a non-finite
        number, y <= 0, |θ| or |γ_td| >= 90°, a hip at or below the ground, a general stride's
        stance leg not compressed) and :class:`~stridemap.errors.ToeStubError` where a hip
        starts below its touchdown height over the ground ``ground`` (None: flat): exactly the
        checks :meth:`evaluate` makes before it integrates.

        >>> import numpy as np
        >>> from stridemap import ReturnMap
        >>> ReturnMap("slip", compiled=False).check_inputs([1, 7], 0.5)
        (array([1., 7.]), array([0.5]))
        """
        x = self._state(x)
        if self.actuation is None:
            u = real_vector(f"{self.model.name} touchdown angles u", u, self.nu, labels=self.model.input_names,
                            scalar_ok=True)
            td, td_names = u, self.model.input_names
        else:
            u = self.actuation.check_inputs(u)
            k = list(self.actuation.touchdown_inputs)
            td, td_names = u[k], [self.actuation.input_names[i] for i in k]
        if not (np.isfinite(td).all() and (np.abs(td) < math.pi / 2).all()):
            for n, v in zip(td_names, td):
                if not math.isfinite(v) or abs(v) >= math.pi / 2:
                    raise ValueError(f"{n} must be a finite angle in (-90°, 90°) from the vertical, "
                                     f"got {math.degrees(v) if math.isfinite(v) else v}°")
        if x[0] <= 0:
            raise ValueError(f"apex height y must be > 0 m, got {x[0]}")
        k = self._theta_index
        if k is not None and abs(x[k]) >= math.pi / 2:
            raise ValueError(f"pitch angle theta must be within (-pi/2, pi/2) rad, got {x[k]}")
        chk = self._calls()[2](x, self._p_inputs(u, self._ground(ground)), self._pv)[0]
        if (chk > 0).all():
            return x, u
        nl = self.model.nlegs
        sec = self.model.gait.section
        for i in range(nl):
            if chk[nl + i] <= 0:
                raise ValueError(f"the {self._leg(i)}hip is at or below the ground at the start apex "
                                 f"(hip height {chk[nl + i]:.4g} m); raise y or reduce |theta|")
        for i in range(nl):
            if chk[i] <= 0 and self.hybrid.general and i == sec.leg:
                raise ValueError(f"the {self._leg(i)}leg is in stance at the section but not compressed "
                                 f"(leg length {self.params.l0 - chk[i]:.6g} m >= l0 = {self.params.l0} m); "
                                 f"lower y")
            if chk[i] <= 0:
                raise ToeStubError(
                    f"toe stub: the {self._leg(i)}hip starts {abs(chk[i]):.4g} m below its touchdown height "
                    f"(l0 cos(gamma_td) above the ground under it) at the apex; raise the apex height or increase "
                    f"|{self.input_names[self._u_position.tolist().index(self.hybrid.td_index[i])]}|", time=0.0)
        return x, u

    def _leg(self, i):
        name = self.model.gait.legs[i]
        return f"{name} " if name else ""

    # -- evaluation ----------------------------------------------------------------------
    def __call__(self, x, u):
        """P(x, u): the next apex state (NumPy array)."""
        return self.evaluate(x, u, jacobian=False).next

    def evaluate(self, x, u, *, jacobian: bool = True, ground=None) -> Stride:
        """Evaluate one stride; with ``jacobian`` also A, B and the lift-off Jacobians.

        ``ground``: the height h_i [m] of the ground under each leg's next touchdown (default:
        flat ground at 0, which gives exactly the map without it). A leg touches down when its
        hip is l0 cos γ_td above its ground, and its toe stays there in stance. With
        ``jacobian`` the stride then also carries ``B_ground`` = ∂P/∂h (exact, like B).

        The common call — x and u float64 arrays or lists/tuples of floats (and ints), flat ground,
        in range — is checked and packaged in a few microseconds (:meth:`_evaluate_fast`); any
        other input goes through the detailed checks. Both give the same stride, bit for bit, and
        the same error for every bad input (``tests/core/test_returnmap_fast.py``).
        """
        if ground is None and self._fast:
            calls = self._calls()
            if type(calls) is StrideBuffers:   # (a benchmark may replace _calls with a locked set)
                stride = self._evaluate_fast(calls, x, u, jacobian)
                if stride is not None:
                    return stride
        x, u = self.check_inputs(x, u, ground)
        h = self._ground(ground)
        uh = self._p_inputs(u, h)
        self._count()
        call_stride, call_jac, _ = self._calls()
        # built outside the capture (an actuated map's Jacobian has the ground columns already)
        terrain = self._terrain_call() if jacobian and ground is not None and self.actuation is None else None
        Jx = Ju = Jh = None
        with contextlib.ExitStack() as stack:
            if self._method == "cvodes":   # a failure: SUNDIALS's message, without CasADi's input dump
                err = stack.enter_context(captured_stderr())
            try:
                if jacobian and self.actuation is not None and self.compiled and ground is None:
                    Y, D, Jx, Ju = call_jac(x, uh, self._pv)   # (the driver's columns: the inputs u)
                elif jacobian and self.actuation is not None:   # every column of p's inputs
                    Y, D, Jx, Jw = (self._interpreted_jac() if self.compiled else call_jac)(x, uh, self._pv)
                    Ju, Jh = Jw[:, self._u_position], Jw[:, self._h_position]
                elif jacobian and ground is not None:
                    Y, D, Jx, Jw = terrain(x, uh, self._pv)
                    Ju, Jh = Jw[:, :self.nu], Jw[:, self.nu:]
                elif jacobian:
                    Y, D, Jx, Ju = call_jac(x, uh, self._pv)
                else:
                    Y, D = call_stride(x, uh, self._pv)
                failed = None
            except (IntegrationError, RuntimeError) as exc:
                if self._method != "cvodes":
                    raise
                failed, err[1] = exc, False
        if failed is not None:
            raise cvodes_failure(err[0], failed) from None
        return self._stride_from(x, u, h if ground is not None else None, Y, D, Jx, Ju, Jh)

    def _stride_from(self, x, u, h, Y, D, Jx=None, Ju=None, Jh=None) -> Stride:
        """The :class:`Stride` of the outputs Y, D (and Jacobians) of one evaluation at (x, u) on the
        ground heights ``h`` (None: flat), or the specific error of a failed stride."""
        lay = self.layout
        jacobian = Jx is not None
        events = self._events(Y, CVODES_COINCIDENT if self._method == "cvodes" else COINCIDENT)
        if self.hybrid.general:  # a repeated event keeps its last time: say how often it happened
            counts = self._counts(D)
            events_err = [(n if counts.get(n, 1) <= 1 else f"{n} ({counts[n]} times, last)", t) for n, t in events]
        else:
            events_err = events
        self._diagnose(Y[:lay.ny] if self.actuation is not None else Y, D, events_err)
        if jacobian and not (np.isfinite(Jx).all() and np.isfinite(Ju).all()):
            raise NonFiniteStateError("the Jacobian of the stride is not finite", events=events)
        seq = tuple(n for n, _ in events)
        label, phases = self._sequence_info(seq)
        E0, E1 = Y[lay.energy]
        kw = {}
        if jacobian:
            kw = dict(A=Jx[lay.next], B=Ju[lay.next], dliftoff_dx=Jx[lay.liftoff], dliftoff_du=Ju[lay.liftoff],
                      dtimes_dx=Jx[[lay.x_advance, lay.stride_time]], dtimes_du=Ju[[lay.x_advance, lay.stride_time]])
            if h is not None:
                kw["B_ground"] = Jh[lay.next]
        if h is not None:
            kw["ground"] = h
        if self.hybrid.general:
            kw["event_counts"] = self._counts(D)
        td = u
        if self.actuation is not None:
            kw["inputs"] = u
            td = u[list(self.actuation.touchdown_inputs)]
            kw["flows"] = {n: (Y[r].copy() if isinstance(r, slice) else float(Y[r])) for n, r in self._flow_rows}
        return Stride(
            model=self.model.name, state=x, touchdown=td, next=Y[lay.next].copy(),
            liftoff=Y[lay.liftoff].copy(), x_advance=float(Y[lay.x_advance]),
            stride_time=float(Y[lay.stride_time]), event_times=dict(events), sequence=seq,
            label=label, phases=phases,
            energy_start=float(E0), energy_end=float(E1), energy_drift=float((E1 - E0) / E0), **kw)

    def _evaluate_fast(self, b: StrideBuffers, x, u, jacobian: bool):
        """:meth:`evaluate` on flat ground for the common case, or None (nothing done) for anything else.

        The common case: x and u each a 1-D float64 array or a list/tuple of Python floats of the
        right size, finite and in range, with a start apex that passes the start-apex checks.
        Anything else returns None before counting or integrating, and :meth:`evaluate` takes the
        detailed path, which gives the specific error. The stride is then integrated in this
        thread's buffers ``b``; a stride whose outputs are all finite, that ended at the apex
        without a fault, is packaged here (the same floats and arrays as
        :meth:`_stride_from`, which gets every other stride and reports its error).
        """
        nx, nu, k_theta, nl = self._fast_sizes
        xa, ua = _plain_vector(x, nx), _plain_vector(u, nu)
        if xa is None or ua is None:
            return None
        xl, ul = xa.tolist(), ua.tolist()
        # finite (a finite sum has no inf or NaN term), y > 0, |theta| < pi/2, |gamma_td| < pi/2
        if not (xl[0] > 0 and math.isfinite(sum(xl))):
            return None
        if k_theta is not None and not -_HALF_PI < xl[k_theta] < _HALF_PI:
            return None
        for v in ul:
            if not -_HALF_PI < v < _HALF_PI:
                return None
        call_stride, call_jac, call_start = b
        b.x[:] = xa
        b.u[:nu] = ua
        b.u[nu:] = 0.0     # flat ground
        b.p[:] = self._pv
        call = call_jac if jacobian else call_stride
        if self.compiled:   # the driver checks the start apex first (START_REFUSED: nothing done)
            call.run()
            rc = _ret(call.buf)
            if rc == dop853.START_REFUSED:
                return None
            self._count()
        else:
            call_start.run()
            if _ret(call_start.buf):
                return None
            for c in call_start.flat.tolist():   # touchdown indicators and hip heights
                if not c > 0:
                    return None
            self._count()
            call.run()
            rc = _ret(call.buf)
        if rc:
            raise call.failure(rc)
        res = call.res
        Yl, Dl = res[0].tolist(), res[1].tolist()
        lay = self.layout
        E0 = Yl[lay.energy.start]
        if not (Dl[nl] == 1 and Dl[nl + 1] == 0 and E0 != 0 and math.isfinite(call.flat.sum())):
            out = [r.copy() if i < 2 else r.reshape(shape, order="F").copy()
                   for i, (r, shape) in enumerate(zip(res, call.shapes))]
            return self._stride_from(xa, ua, None, *out)
        ev = self._events(Yl)
        seq = tuple([e[0] for e in ev])
        info = self._seq_cache.get(seq)
        label, phases = info if info is not None else self._sequence_info(seq)
        E1 = Yl[lay.energy.start + 1]
        Y = res[0]
        if jacobian:
            Jx = res[2].reshape(call.shapes[2], order="F").copy()
            Ju = res[3].reshape(call.shapes[3], order="F").copy()
            rows = self._time_rows
            A, B, dlx, dlu = Jx[lay.next], Ju[lay.next], Jx[lay.liftoff], Ju[lay.liftoff]
            dtx, dtu = Jx[rows].copy(), Ju[rows].copy()
        else:
            A = B = dlx = dlu = dtx = dtu = None
        s = object.__new__(Stride)   # a frozen dataclass without __post_init__: its fields, set at once
        s.__dict__.update(
            model=self._model_name, state=xa, touchdown=ua, next=Y[lay.next].copy(), liftoff=Y[lay.liftoff].copy(),
            x_advance=Yl[lay.x_advance], stride_time=Yl[lay.stride_time], event_times=dict(ev), sequence=seq,
            label=label, phases=phases, energy_start=E0, energy_end=E1, energy_drift=(E1 - E0) / E0,
            A=A, B=B, dliftoff_dx=dlx, dliftoff_du=dlu, dtimes_dx=dtx, dtimes_du=dtu,
            ground=None, B_ground=None, event_counts=None, inputs=None, flows=None, outputs=None, J_outputs=None)
        return s

    def _interpreted_jac(self):
        """This thread's call of the interpreted Jacobian (an actuated compiled map on uneven ground:
        the driver differentiates along the inputs u only)."""
        try:
            return self._local.interpreted_jac
        except AttributeError:
            call = self._local.interpreted_jac = BufferedCall(self._jac_i, 2)
            return call

    def _terrain_call(self):
        """This thread's Jacobian call along (x, γ_td, h) (the Function is built on first use)."""
        try:
            return self._local.terrain
        except AttributeError:
            with BUILD_LOCK:
                f = terrain_jacobian(self.model, self.tol, self.t_max, self.passive, self.compiled, self._method)
            call = self._local.terrain = BufferedCall(f, 2)
            return call

    def _sequence_info(self, seq):
        """(label, phases) of a realised event sequence, memoised (a gait has few sequences)."""
        info = self._seq_cache.get(seq)
        if info is None:   # a race computes the same value twice; setdefault keeps one
            gait = self.model.gait
            info = self._seq_cache.setdefault(seq, (gait.classify(seq), gait.phase_sequence(seq)))
        return info

    def _events(self, Y, window=COINCIDENT):
        """(name, time) of the events that happened, in time order, from the outputs Y (array or list)."""
        return ordered_events(self._event_names, self._event_order, Y[self.layout.times], window)

    def _counts(self, D):
        """Event name → how often it happened in the stride (general strides)."""
        nl, gait = self.model.nlegs, self.model.gait
        c = D[nl + 3:]
        return {gait.event_name(i, kind): int(round(c[2 * i + j])) for i in range(nl)
                for j, kind in enumerate(("touchdown", "liftoff"))}

    def _diagnose(self, Y, D, events):
        """The specific error of a failed stride (:func:`~stridemap.core.stride.diagnose`)."""
        diagnose(self.model, self.t_max, Y, D, events)

    def integrator_stats(self, x, u) -> dict:
        """Work done by the integrator for one map + Jacobian evaluation at (x, u).

        Compiled (DOP853 driver): the counters of :data:`stridemap.core.integrator.STATS`.
        Interpreted (CasADi ``erk``, nominal map): steps, rejected steps, events and
        right-hand-side evaluations from the integrator's ``stats()`` (one probe integrator per
        model, shared: its call and ``stats()`` are serialised under a lock).
        """
        x, u = self.check_inputs(x, u)
        if self._stats is not None:
            try:
                vals = np.asarray(self._stats(x, self._p_inputs(u, self._ground(None)), self._pv)).ravel()
            except RuntimeError as exc:   # the driver's return code, as evaluate reports it
                raise IntegrationError(f"the compiled integrator failed at this stride ({exc.args[0].splitlines()[0][:200]}); "
                                       f"evaluate() gives the specific error") from None
            return {"method": "dop853", **{k: int(v) for k, v in zip(dop853.STATS, vals)}}
        with BUILD_LOCK:
            if self.actuation is None:
                F = probe_integrator(self.model, self.tol, self.t_max, self.passive, self._method)
            else:
                F = getattr(self, "_probe", None) or casadi_integrator("probe", self.hybrid, self.tol, self.t_max,
                                                                       method=self._method, raw=True)
                self._probe = F
        pin = self._p_inputs(u, self._ground(None))
        with PROBE_LOCK:
            with quiet_casadi_event_warning():
                F(x0=self.hybrid.initial_vector(x, self._pv, pin), p=np.concatenate([pin, self._pv]))
            st = F.stats()
        if self._method == "cvodes":
            return {"method": "cvodes", "steps": int(st["nsteps"]), "rejected": int(st["netfails"]),
                    "events": int(st["n_call_transition"]), "rhs_evaluations": int(st["nfevals"])}
        return {"method": "erk", "steps": int(st["n_steps"]), "rejected": int(st["n_reject"]),
                "events": int(st["n_events"]), "rhs_evaluations": int(st["n_rhs"])}

    def energy(self, x) -> float:
        """Total energy at an apex state [J], E = ½mẋ² + ½Iθ̇² + mgy (Eq. 4.9)."""
        return self.model.apex_energy(self._state(x), self._pv)[0]

    def energy_and_gradient(self, x: np.ndarray):
        """(E [J], ∇E) at an apex state x (a 1-D float array, **not checked**: for solvers and sweep
        tasks that evaluate it per iterate or per cell): :meth:`Model.apex_energy` with this map's
        parameters, the same floats as ``energy(x)`` and
        :func:`~stridemap.solvers.stability.energy_gradient`, through this thread's buffered call."""
        try:
            call = self._local.energy
        except AttributeError:
            with BUILD_LOCK:
                f = apex_energy_function(self.model)
            call = self._local.energy = BufferedCall(f, 2)
        E, g = call(x, self._pv)
        return float(E[0]), g

    def iterate(self, x, u, n: int):
        """Apply the map ``n`` times at fixed u; returns the list of apex states (n + 1 rows)."""
        n = check_int("n (the number of strides)", n, minimum=0)
        x, u = self.check_inputs(x, u)
        out = [x]
        for _ in range(n):
            out.append(self(out[-1], u))
        return np.array(out)

    # -- dense output ------------------------------------------------------------------------
    def trajectory(self, x, u, n: int = 400, *, ground=None) -> Trajectory:
        """States, leg lengths, angles and contacts sampled over one stride (for plots); an actuated
        map's trajectory also has its flags and integrated quantities (``Trajectory.states``)."""
        if not (isinstance(n, (int, np.integer)) and 2 <= n <= 100000):
            raise ValueError(f"trajectory needs 2 <= n <= 100000 samples, got {n!r}")
        stride = self.evaluate(x, u, jacobian=False, ground=ground)
        x, u = stride.state, stride.touchdown if self.actuation is None else stride.inputs
        hs, model = self.hybrid, self.model
        grid = list(np.linspace(0.0, stride.stride_time, int(n)))
        F = casadi_integrator("stride_dense", hs, self.tol, grid, method=self._method)
        pin = self._p_inputs(u, self._ground(ground))
        Zs = np.asarray(F(x0=hs.initial_vector(x, self._pv, pin), p=np.concatenate([pin, self._pv]))["xf"])
        nq, nl = model.nq, model.nlegs
        z = ca.SX.sym("z", hs.nz)
        pv = ca.SX.sym("p", model.n_param_vector)
        toe = ca.vertcat(*[z[hs.index[f"toe{i}"]] for i in range(nl)])
        h = self._ground(ground)
        legs = [model.leg(i, ca.vertcat(z[0], z[1] - h[i], z[2:nq]), z[nq:2 * nq], toe, pv) for i in range(nl)]
        kin = ca.Function("kin", [z, pv], [ca.vertcat(*[lg[0] for lg in legs]),
                                            ca.vertcat(*[lg[1] for lg in legs])])
        L, G = kin.map(Zs.shape[1])(Zs, self._pv)
        L, G = np.asarray(L).T, np.asarray(G).T
        modes = np.stack([Zs[hs.index[f"mode{i}"]] for i in range(nl)], axis=1)
        contact = modes == 1
        l0 = self.params.l0
        td = stride.touchdown
        # legs in flight are at rest length, at the touchdown angle before and lift-off angle after
        for i in range(nl):
            L[~contact[:, i], i] = l0
            G[modes[:, i] == 0, i] = td[i] if self.actuation is not None else u[hs.td_index[i]]
            # a waiting cycling leg has swung forward to its touchdown angle
            G[modes[:, i] == 2, i] = u[hs.td_index[i]] if hs.cycle else stride.liftoff[i]
        toes = np.stack([Zs[hs.index[f"toe{i}"]] for i in range(nl)], axis=1)
        states = None
        if self.actuation is not None:   # the flags (per leg, booleans) and the integrated quantities
            states = {name: np.stack([Zs[hs.index[f"{name}{i}"]] for i in range(nl)], axis=1) > 0.5
                      for name in self.actuation.flags}
            states[HIP_WORK], states[DAMPER_LOSS] = Zs[hs.index[HIP_WORK]].copy(), Zs[hs.index[DAMPER_LOSS]].copy()
            for f in self.actuation.flows:
                states[f.state] = (np.stack([Zs[hs.index[f"{f.state}{i}"]] for i in range(nl)], axis=1)
                                   if f.per_leg else Zs[hs.index[f.state]].copy())
        return Trajectory(t=np.array(grid), q=Zs[0:nq].T, qd=Zs[nq:2 * nq].T, leg_length=L,
                          leg_angle=G, contact=contact, toe=toes, stride=stride, states=states)
