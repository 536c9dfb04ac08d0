"""The apex-to-apex return map P(x, u) with exact Jacobians A = ∂P/∂x, B = ∂P/∂u.

The hybrid ODE of :mod:`stridemap.core.hybrid` is integrated from one apex to the next
(Section 3.4.1, Eqs. 3.15-3.19) by one of two integrators of the same hybrid system:

* compiled (the default when a C compiler is present): the event-driven DOP853
  driver of :mod:`stridemap.core.integrator`, CasADi-generated C;
* interpreted (``compiled=False``, or no compiler): one CasADi ``erk`` integrator
  (adaptive Runge-Kutta 5(4)) with CasADi's zero-crossing events;
  ``integrator="cvodes"`` runs SUNDIALS CVODES (BDF) on the same events instead, a check
  that agrees with erk to ≈ 1e-9 in P, A, B (event times resolved to ≈ 1e-10 s;
  :func:`_cvodes_integrator`, ``tests/core/test_returnmap.py``).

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
import operator
import os
import sys
import tempfile
import threading
import warnings
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from . import integrator as _dop853
from ..errors import (ExtraTouchdownError, GroundContactError, IntegrationError, LegTensionError,
                     NoApexError, PitchOverError, NoLiftoffError, NonFiniteStateError,
                     NoTouchdownError, ToeStubError)
from .hybrid import (FAULT_DESCENDING, FAULT_GRAZE, FAULT_GROUND, FAULT_PITCH, FAULT_RETOUCH,
                     FAULT_TENSION, HybridSystem)
from .model import Model, get_model
from ..util.validation import check_int, is_real, real_vector

__all__ = ["ReturnMap", "Stride", "Trajectory"]

DEFAULT_TOL = 1e-12
#: Event times closer than this [s] (relative above 1 s) count as one instant when ordering events.
_COINCIDENT = 1e-14
_HALF_PI = math.pi / 2
_FLOAT = np.dtype(float)


#: The time of an (event name, time) pair: the sort key of the event order.
_TIME = operator.itemgetter(1)
#: ``FunctionBuffer.ret`` without its Python wrapper.
_ret = ca._casadi.FunctionBuffer_ret


@dataclass(frozen=True)
class Stride:
    """One evaluated stride (apex n → apex n+1).

    Attributes
    ----------
    state, touchdown: the start apex x_n and the touchdown angles u_n [SI, rad].
    next: the next apex x_{n+1} = P(x_n, u_n), Eq. (3.19).
    liftoff: lift-off angle of each leg [rad] (Eq. 4.3).
    x_advance: forward distance travelled [m]; stride_time: time to the next apex [s].
    event_times: event name → time [s] after the start apex.
    sequence: the realised event order; label: its name in the gait table (or None).
    phases: the phases visited.
    energy_start, energy_end [J]; energy_drift: (E_end − E_start)/E_start.
    A, B: ∂P/∂x, ∂P/∂u (Eq. 4.8) when requested; dliftoff_dx, dliftoff_du likewise;
    dtimes_dx/du: Jacobians of [x_advance, stride_time] rows.
    ground: the ground height under each leg's touchdown [m] when given (None: flat, 0).
    B_ground: ∂P/∂h, the exact columns of the ground heights, when ``ground`` was given with
    ``jacobian=True``.
    event_counts: for a general stride (a section other than the apex, cycling legs), how often
    each touchdown and lift-off happened (event_times and sequence hold each one's last time;
    a lift-off angle is 0 for a leg that did not lift off).
    """

    model: str
    state: np.ndarray
    touchdown: np.ndarray
    next: np.ndarray
    liftoff: np.ndarray
    x_advance: float
    stride_time: float
    event_times: dict
    sequence: tuple
    label: str | None
    phases: tuple
    energy_start: float
    energy_end: float
    energy_drift: float
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    dliftoff_dx: np.ndarray | None = None
    dliftoff_du: np.ndarray | None = None
    dtimes_dx: np.ndarray | None = field(default=None, repr=False)
    dtimes_du: np.ndarray | None = field(default=None, repr=False)
    ground: np.ndarray | None = None
    B_ground: np.ndarray | None = None
    event_counts: dict | None = None


@dataclass(frozen=True)
class Trajectory:
    """Dense samples of one stride: time, (q, q̇) rows, per-leg length/angle/contact."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    leg_length: np.ndarray
    leg_angle: np.ndarray
    contact: np.ndarray
    toe: np.ndarray
    stride: Stride


class _Layout:
    """Where the outputs of the stride Function live (continuous block Y, discrete D)."""

    def __init__(self, model: Model):
        nx, nl = len(model.state_names), model.nlegs
        self.nx, self.nl = nx, nl
        k = 0
        self.next = slice(k, k + nx); k += nx
        self.x_advance = k; k += 1
        self.stride_time = k; k += 1
        self.times = slice(k, k + 2 * nl + 1); k += 2 * nl + 1
        self.liftoff = slice(k, k + nl); k += nl
        self.energy = slice(k, k + 2); k += 2
        self.ny = k


_EXPERIMENTAL = "Event support is experimental"
#: File descriptor 2 is process-wide: one redirection at a time (else a thread restores another's).
_STDERR_LOCK = threading.RLock()
#: Building the CasADi Functions of a model (and compiling them) happens once, in one thread.
_BUILD_LOCK = threading.RLock()
#: The shared probe integrator of ``integrator_stats``: one call and its ``stats()`` at a time.
_PROBE_LOCK = threading.Lock()


@contextlib.contextmanager
def _quiet_casadi_event_warning():
    """Drop CasADi's 'Event support is experimental' notice (printed by C++ on stderr).

    Event support is experimental in casadi 3.8; the project pins the version and
    guards the known traps with tests, so the notice is noise for users. Any
    other stderr output is passed through. Redirections are serialised
    (``_STDERR_LOCK``): fd 2 belongs to the whole process.
    """
    with _STDERR_LOCK:
        with _redirect_stderr():
            yield


@contextlib.contextmanager
def _redirect_stderr():
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), fd)
        try:
            yield
        finally:
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            rest = [ln for ln in tmp.read().decode(errors="replace").splitlines(True) if _EXPERIMENTAL not in ln]
            if rest:
                sys.stderr.write("".join(rest))


#: The CasADi integrators of the interpreted path (``method`` of ``_integrator``).
METHODS = ("erk", "cvodes")
#: Step cap and output-grid spacing [s] of the ``cvodes`` path (see ``_cvodes_integrator``).
CVODES_STEP = 5e-4
#: Event times of the ``cvodes`` path closer than this [s] count as one instant when ordering
#: events (CVODES resolves event times to ≈ 1e-10 s; coinciding events may come out 1e-12 apart).
CVODES_COINCIDENT = 1e-10
#: The ``HybridSystem.coincident_time`` [s] of the ``cvodes`` path: another leg's event within it
#: is applied in the same transition. Wider than erk's COINCIDENT_TIME because CasADi's CVODES
#: interface does not advance by less than 1e-9 s, so an event that follows within that is never
#: reached by integration (its indicator would start the next search at or below zero).
CVODES_CASCADE_TIME = 5e-9


@contextlib.contextmanager
def _captured_stderr():
    """Capture fd 2 (serialised with the other redirections); yields a list ``[text, forward]``:
    after the block ``text`` holds what was written. Unless the block raised or set ``forward``
    to False (a failure it reports itself), the text without CasADi's experimental-event notice
    is passed on to stderr."""
    out = ["", True]
    with _STDERR_LOCK:
        try:
            fd = sys.stderr.fileno()
        except (AttributeError, OSError, ValueError):
            yield out
            return
        sys.stderr.flush()
        saved = os.dup(fd)
        ok = False
        with tempfile.TemporaryFile(mode="w+b") as tmp:
            os.dup2(tmp.fileno(), fd)
            try:
                yield out
                ok = True
            finally:
                os.dup2(saved, fd)
                os.close(saved)
                tmp.seek(0)
                out[0] = tmp.read().decode(errors="replace")
    rest = [ln for ln in out[0].splitlines(True) if _EXPERIMENTAL not in ln]
    if ok and out[1] and rest:
        sys.stderr.write("".join(rest))


def _hybrid_options(method: str) -> dict:
    """The HybridSystem options an integrator ``method`` needs (the cascade window of cvodes)."""
    return {"coincident_time": CVODES_CASCADE_TIME} if method == "cvodes" else {}


def _cvodes_failure(err: str, exc: Exception) -> IntegrationError:
    """The IntegrationError of a failed CVODES stride: SUNDIALS's own message from the captured
    stderr ``err`` (CasADi's dump of the failed call's inputs left out), else the exception's."""
    lines = [ln.strip() for ln in err.splitlines()
             if ln.strip() and not ln.startswith((" ", "[", "Function ", "Input ", "Output "))]
    why = "; ".join(lines[:2]) or str(exc.args[0]).splitlines()[-1][:200]
    return IntegrationError(f"CVODES failed on this stride ({why}): CasADi locates an event only within "
                            f"CVODES's last step; integrator='erk' evaluates it")


def _integrator(name, hs, tol, grid, nfwd=0, method="erk", raw=False):
    """CasADi integrator of the hybrid ODE ``hs`` with its zero-crossing events, on ``grid``
    (the horizon t_max, or a list of output times), ``nfwd`` forward sensitivity directions.
    ``method``: ``"erk"`` (adaptive explicit Runge-Kutta) or ``"cvodes"`` (SUNDIALS CVODES, BDF;
    :func:`_cvodes_integrator`; with ``raw`` its gridded integrator itself, whose ``stats()``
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
        return _cvodes_integrator(name, hs, opts, grid, nfwd, raw)
    with _quiet_casadi_event_warning():
        return ca.integrator(name, "erk", hs.dae, 0.0, grid, opts)


def _cvodes_integrator(name, hs, opts, grid, nfwd, raw=False):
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
    with _quiet_casadi_event_warning():
        F = ca.integrator(name + "_grid", "cvodes", hs.dae, 0.0, list(full), opts)
    if raw:
        return F
    x0, p = ca.MX.sym("x0", F.size_in("x0")), ca.MX.sym("p", F.size_in("p"))
    xf = F(x0=x0, p=p)["xf"]
    k = 1 + nfwd
    return ca.Function(name, [x0, p], [ca.horzcat(*[xf[:, j * k:(j + 1) * k] for j in pick])], ["x0", "p"], ["xf"])


def _outputs_function(hs):
    """(zf, z0, pv) -> (Y, D, ∂Y/∂zf, ∂Y/∂z0): the stride outputs from the final hybrid state."""
    model = hs.model
    nl, nz, nq = model.nlegs, hs.nz, model.nq
    I = hs.index
    # outputs as a function of the final and initial hybrid states
    zs, z0s, ps = ca.SX.sym("zf", nz), ca.SX.sym("z0", nz), ca.SX.sym("pv", model.n_param_vector)
    qs, qds = ca.SX.sym("q", nq), ca.SX.sym("qd", nq)
    efun_sx = ca.Function("energy", [qs, qds, ps],
                          [model.energy(qs, qds, ca.SX.zeros(nl), (0,) * nl, ps)])
    times = []
    for i in range(nl):
        times += [zs[I[f"t_td{i}"]], zs[I[f"t_lo{i}"]]]
    ended = zs[I["done"]] == 1
    times.append(ca.if_else(ca.logic_and(ended, zs[I["fault"]] == 0), zs[I["clock"]], -1))
    if hs.general:  # the energy in the contact states at the section (stance springs included)
        sec = model.gait.section

        def energy_at(z, pattern):
            toe = ca.vertcat(*[z[I[f"toe{i}"]] for i in range(nl)])
            return model.energy(z[0:nq], z[nq:2 * nq], toe, pattern, ps)
        energies = (energy_at(z0s, sec.start_pattern(nl)), energy_at(zs, sec.end_pattern(nl)))
    else:
        energies = (efun_sx(z0s[0:nq], z0s[nq:2 * nq], ps), efun_sx(zs[0:nq], zs[nq:2 * nq], ps))
    def state_out(j):   # a toe-offset state (slot >= 2 nq): the end leg's, which becomes the section leg's
        if j < 2 * nq:
            return zs[j]
        e = model.gait.section.end_leg
        return zs[I[f"toe{e}"]] - model.hip(e, zs[0:nq], ps)[0]
    Ys = ca.vertcat(*[state_out(j) for j in model.apex_index], zs[0], zs[I["clock"]], *times,
                    *[zs[I[f"gamma_lo{i}"]] for i in range(nl)], *energies)
    Ds = ca.vertcat(*[zs[I[f"mode{i}"]] for i in range(nl)], zs[I["done"]], zs[I["fault"]], zs[I["clock"]])
    if hs.general:  # how often each leg touched down and lifted off
        Ds = ca.vertcat(Ds, *[zs[I[f"n_{kind}{i}"]] for i in range(nl) for kind in ("td", "lo")])
    outputs = ca.Function("outputs", [zs, z0s, ps], [Ys, Ds, ca.jacobian(Ys, zs), ca.jacobian(Ys, z0s)])
    return outputs, efun_sx


def _erk_jacobian(name, hs, outputs, tol, t_max, n_dir, method="erk"):
    """``name(x, u, p) -> (Y, D, dY/dx, dY/du)``: erk (or another ``method`` of
    :func:`_integrator`) with forward sensitivities along w = (x, u[:n_dir]) in one pass (the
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
    Fs = _integrator("stride_ode_fwd", hs, tol, t_max, nfwd=nx + n_dir, method=method)
    xf = Fs(x0=ca.horzcat(z0, dz0), p=ca.horzcat(p, dp))["xf"]
    Yj, Dj, dYdzf, dYdz0 = outputs(xf[:, 0], z0, pv)
    J = ca.mtimes(dYdzf, xf[:, 1:]) + ca.mtimes(dYdz0, dz0)
    return ca.Function(name, [x, u, pv], [Yj, Dj, ca.densify(J[:, :nx]), ca.densify(J[:, nx:])],
                       ["x", "u", "p"], ["Y", "D", "dYdx", "dYdu"])


@lru_cache(maxsize=None)
def _functions(model: Model, tol: float, t_max: float, passive: bool = False, method: str = "erk"):
    """Build (once per process) the interpreted stride Functions of a model (CasADi ``erk``, or
    the ``method`` of :func:`_integrator`).

    ``stride(x, u, p) -> (Y, D)`` integrates once; ``stride_jac`` integrates the nominal
    trajectory and its forward sensitivities along the directions of (x, γ_td) in one
    pass. u holds every map input: the touchdown angles, then the ground height under each
    leg (0 on flat ground); ``_terrain_jacobian`` differentiates along the heights too.
    ``passive`` builds the right-hand side with b = τ = 0 substituted (Section 3.4).
    The hybrid system has turning-point events (``HybridSystem(turning_points=True)``):
    erk detects a crossing only from a sign change at its step ends, so every indicator
    that starts at zero (lift-off after touchdown, re-touch after lift-off) is armed only
    after the turning point that makes it positive, and a hip's lowest point checks that no
    touchdown height was stepped over.
    """
    hs = HybridSystem(model, passive=passive, turning_points=True, **_hybrid_options(method))
    lay = _Layout(model)
    nx, nl = lay.nx, lay.nl
    nq = model.nq
    x = ca.MX.sym("x", nx)
    u = ca.MX.sym("u", hs.n_inputs)
    pv = ca.MX.sym("p", model.n_param_vector)
    z0 = ca.vertcat(*hs.initial_state([x[i] for i in range(nx)], pv, u))
    p = ca.vertcat(u, pv)
    outputs, efun_sx = _outputs_function(hs)
    qs, ps = ca.SX.sym("q", nq), ca.SX.sym("pv", model.n_param_vector)
    tag = ("_passive" if passive else "") + ("" if method == "erk" else f"_{method}")
    F = _integrator("stride_ode", hs, tol, t_max, method=method)
    Y, D, _, _ = outputs(F(x0=z0, p=p)["xf"], z0, pv)
    stride = ca.Function(f"{model.tag}_stride{tag}", [x, u, pv], [Y, D], ["x", "u", "p"], ["Y", "D"])
    jac = _erk_jacobian(f"{model.tag}_stride_jac{tag}", hs, outputs, tol, t_max, hs.n_td, method=method)
    # start-apex checks: touchdown indicators and hip heights, over the ground under each leg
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
            elif hs.cycle:
                checks[i] = ca.SX(1)
    checks += [model.hip(i, on[i], ps)[1] for i in range(nl)]
    start_q = ca.Function("start_q", [qs, us, ps, toes], [ca.vertcat(*checks)])
    toe0 = ca.vertcat(*[z0[hs.index[f"toe{i}"]] for i in range(nl)])
    start = ca.Function(f"{model.tag}_start", [x, u, pv], [start_q(z0[0:nq], u, pv, toe0)])
    return hs, lay, stride, jac, start, efun_sx, outputs


@lru_cache(maxsize=None)
def _probe_integrator(model: Model, tol: float, t_max: float, passive: bool = False, method: str = "erk"):
    """The nominal erk (or ``method``) integrator of the stride (built once; for ``integrator_stats``)."""
    return _integrator("probe", _functions(model, tol, t_max, passive, method)[0], tol, t_max, method=method,
                       raw=True)


@lru_cache(maxsize=None)
def _compiled_hybrid(model: Model, passive: bool):
    """The hybrid system and outputs of the compiled driver, which checks in-step crossings
    itself (cubic Hermite, post-event step cap): no turning-point events."""
    hs = HybridSystem(model, passive=passive)
    return hs, _outputs_function(hs)[0]


@lru_cache(maxsize=None)
def _compiled_functions(model: Model, tol: float, t_max: float, passive: bool = False):
    """The stride Functions compiled to C: the DOP853 driver of :mod:`stridemap.core.integrator`."""
    _, _, stride, jac, start, _, _ = _functions(model, tol, t_max, passive)
    hs, outputs = _compiled_hybrid(model, passive)
    # the start-apex check in the same library, which the drivers evaluate first: the CasADi VM's
    # evaluation of it was a fifth of evaluate's time right after other work had filled the
    # caches (22 of 145 µs, Scout II)
    return _dop853.compile_stride((stride.name(), jac.name()), hs, outputs, tol, t_max, start=start)


@lru_cache(maxsize=None)
def _terrain_jacobian(model: Model, tol: float, t_max: float, passive: bool, compiled: bool, method: str = "erk"):
    """``stride_jac`` along (x, γ_td, h): with the columns ∂Y/∂h of the ground heights (built
    on first use, compiled or interpreted on ``method``)."""
    hs, _, stride, jac, _, _, outputs = _functions(model, tol, t_max, passive, method)
    n_dir = hs.n_inputs
    if compiled:
        hs_c, outputs_c = _compiled_hybrid(model, passive)
        return _dop853.compile_stride((stride.name() + "_terrain", jac.name() + "_terrain"), hs_c, outputs_c,
                                      tol, t_max, n_dir=n_dir)[1]
    return _erk_jacobian(jac.name() + "_terrain", hs, outputs, tol, t_max, n_dir, method=method)


@lru_cache(maxsize=None)
def _apex_energy_function(model: Model) -> ca.Function:
    """``(x, p) -> (E, ∇E)``: :meth:`Model.apex_energy`'s Function with a dense gradient (the same
    evaluation, for a FunctionBuffer; a structural zero of ∇E is a stored 0)."""
    f = model._apex_energy
    x, p = ca.MX.sym("x", f.sparsity_in(0)), ca.MX.sym("p", f.sparsity_in(1))
    E, g = f(x, p)
    return ca.Function(f"{f.name()}_dense", [x, p], [ca.densify(E), ca.densify(g)], ["x", "p"], ["E", "gradE"])


class _Call:
    """Evaluate a CasADi Function on NumPy vectors through a ``casadi.FunctionBuffer``.

    Avoids the DM conversions of the generic call path (≈0.2 ms per stride). Outputs are
    dense and returned as fresh arrays: the first ``n_vectors`` flat, the others as matrices
    (column-major). One buffer per instance, holding its own result arrays (slices of one
    array, ``flat``), work vectors and CasADi memory (``FunctionBuffer`` checks out its own),
    and its argument arrays (its own, or ``args`` shared with the other buffers of one thread,
    :class:`_Buffers`): not for concurrent use, so :class:`ReturnMap` keeps one set per thread.
    """

    def __init__(self, f: ca.Function, n_vectors: int, args=None):
        self.f = f
        self.n_vectors = n_vectors  # the first n_vectors outputs are returned flat
        # ``args``: argument arrays shared with other buffers of the same thread (see _Buffers)
        self.args = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())] if args is None else args
        # the results live in one array (one finiteness check covers them all), one slice each
        sizes = [f.nnz_out(i) for i in range(f.n_out())]
        self.flat = np.zeros(sum(sizes))
        ends = np.cumsum([0] + sizes)
        self.res = [self.flat[a:b] for a, b in zip(ends[:-1], ends[1:])]
        self.shapes = [f.size_out(i) for i in range(f.n_out())]
        for i in range(f.n_out()):
            if f.nnz_out(i) != f.numel_out(i):
                raise ValueError(f"output {i} of {f.name()} must be dense for a FunctionBuffer")
        if [a.size for a in self.args] != [f.nnz_in(i) for i in range(f.n_in())]:
            raise ValueError(f"shared arguments do not fit the inputs of {f.name()}")
        self.buf, self._eval = f.buffer()
        for i, a in enumerate(self.args):
            self.buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self.buf.set_res(i, memoryview(r))

    def failure(self, rc: int) -> IntegrationError:
        """The error of a call that returned ``rc`` != 0."""
        why = _dop853.RETURN_CODES.get(rc, "e.g. too many steps for a very stiff or heavily damped leg")
        return IntegrationError(f"CasADi could not evaluate {self.f.name()} (the integrator failed: {why})")

    def __call__(self, *values):
        for a, v in zip(self.args, values):
            a[:] = v
        self._eval()
        rc = self.buf.ret()
        if rc:
            raise self.failure(rc)
        return [r.copy() if i < self.n_vectors else r.reshape(shape, order="F").copy()
                for i, (r, shape) in enumerate(zip(self.res, self.shapes))]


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


class _Buffers(tuple):
    """One thread's ``(stride, stride_jac, start)`` :class:`_Call` buffers of a :class:`ReturnMap`.

    The three share their argument arrays ``x``, ``u`` (touchdown angles, then the ground
    heights) and ``p``, so that :meth:`ReturnMap._evaluate_fast` writes a stride's arguments
    once for the start-apex check and the integration. A tuple, so ``stride, jac, start =
    P._calls()`` unpacks it as before.
    """

    def __new__(cls, stride: ca.Function, jac: ca.Function, start: ca.Function):
        first = _Call(stride, 2)
        self = super().__new__(cls, (first, _Call(jac, 2, first.args), _Call(start, 1, first.args)))
        self.x, self.u, self.p = first.args
        return self

class ReturnMap:
    """Apex-to-apex return map of a model, Eq. (3.17)/(3.19), with exact Jacobians.

    Parameters
    ----------
    model: a registered template name (:func:`~stridemap.core.model.available_models`), the path of a
        template file or of a generated module, or a :class:`~stridemap.core.model.Model` (required).
    params: parameter dataclass (defaults: Table 3.1 / Table 2.3, see README).
    tol: absolute and relative tolerance of the integrator (default 1e-12; DOP853 controls
        the error of q, q̇ as scipy does, erk that of every state).
    t_max: integration horizon [s]; a stride that has not reached its apex by
        then raises a :class:`~stridemap.errors.StrideError` naming what is missing.
    compiled: ``"auto"`` (the compiled DOP853 driver when a C compiler is present, else the
        interpreted erk integrator), ``True`` or ``False``.
    integrator: the interpreted integrator, ``"erk"`` (default) or ``"cvodes"`` (SUNDIALS
        CVODES with the same events, steps capped at :data:`CVODES_STEP`; agrees with erk to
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

    def __init__(self, model, params=None, *, tol: float = DEFAULT_TOL,
                 t_max: float | None = None, compiled="auto", integrator: str = "erk"):
        self.model = get_model(model)   # a Model is used as given; a name or path is looked up
        self.params = self.model.default_params() if params is None else params
        if not isinstance(self.params, self.model.params_type):
            raise ValueError(f"params for {self.model.name!r} must be a "
                             f"{self.model.params_type.__name__}, got {type(self.params).__name__}")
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
        self.passive = self.model.is_passive(self.params)
        with _BUILD_LOCK:
            self.hybrid, self.layout, self._stride_i, self._jac_i, self._start, _, _ = _functions(
                self.model, self.tol, self.t_max, self.passive, self._method)
        self._stride, self._jac = self._stride_i, self._jac_i
        self._stats = None
        self.compiled = False
        if compiled:
            try:
                with _BUILD_LOCK:
                    self._stride, self._jac, self._stats, self._start = _compiled_functions(
                        self.model, self.tol, self.t_max, self.passive)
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
        self._theta_index = (self.model.state_names.index("theta")
                             if self.model.pitch_index is not None else None)
        self._seq_cache = {}
        # the fast path of evaluate (flat ground, an apex section, CasADi's erk or the compiled driver)
        self._fast = self._method == "erk" and not self.hybrid.general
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
        """This thread's ``(stride, stride_jac, start)`` :class:`_Call` buffers (made on first use)."""
        try:
            return self._local.calls
        except AttributeError:
            calls = self._local.calls = _Buffers(self._stride, self._jac, self._start)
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
        """Number of map inputs (touchdown angles: one per leg, or one shared)."""
        return self.hybrid.n_td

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

    def _check(self, x, u, ground=None):
        x = self._state(x)
        u = real_vector(f"{self.model.name} touchdown angles u", u, self.nu, labels=self.model.input_names,
                        scalar_ok=True)
        if not (np.isfinite(u).all() and (np.abs(u) < math.pi / 2).all()):
            for n, v in zip(self.model.input_names, u):
                if not math.isfinite(v) or abs(v) >= math.pi / 2:
                    raise ValueError(f"{n} must be a finite angle in (-90°, 90°) from the vertical, "
                                     f"got {math.degrees(v) if math.isfinite(v) else v}°")
        if x[0] <= 0:
            raise ValueError(f"apex height y must be > 0 m, got {x[0]}")
        k = self._theta_index
        if k is not None and abs(x[k]) >= math.pi / 2:
            raise ValueError(f"pitch angle theta must be within (-pi/2, pi/2) rad, got {x[k]}")
        chk = self._calls()[2](x, np.concatenate([u, self._ground(ground)]), self._pv)[0]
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
                    f"|{self.model.input_names[self.hybrid.td_index[i]]}|", time=0.0)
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
            if type(calls) is _Buffers:   # (a benchmark may replace _calls with a locked set)
                stride = self._evaluate_fast(calls, x, u, jacobian)
                if stride is not None:
                    return stride
        x, u = self._check(x, u, ground)
        h = self._ground(ground)
        uh = np.concatenate([u, h])
        self._count()
        call_stride, call_jac, _ = self._calls()
        terrain = self._terrain_call() if jacobian and ground is not None else None   # built outside the capture
        Jx = Ju = Jh = None
        with contextlib.ExitStack() as stack:
            if self._method == "cvodes":   # a failure: SUNDIALS's message, without CasADi's input dump
                err = stack.enter_context(_captured_stderr())
            try:
                if jacobian and ground is not None:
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
            raise _cvodes_failure(err[0], failed) from None
        return self._stride_from(x, u, h if ground is not None else None, Y, D, Jx, Ju, Jh)

    def _stride_from(self, x, u, h, Y, D, Jx=None, Ju=None, Jh=None) -> Stride:
        """The :class:`Stride` of the outputs Y, D (and Jacobians) of one evaluation at (x, u) on the
        ground heights ``h`` (None: flat), or the specific error of a failed stride."""
        lay = self.layout
        jacobian = Jx is not None
        events = self._events(Y, CVODES_COINCIDENT if self._method == "cvodes" else _COINCIDENT)
        if self.hybrid.general:  # a repeated event keeps its last time: say how often it happened
            counts = self._counts(D)
            events_err = [(n if counts.get(n, 1) <= 1 else f"{n} ({counts[n]} times, last)", t) for n, t in events]
        else:
            events_err = events
        self._diagnose(Y, D, events_err)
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
        return Stride(
            model=self.model.name, state=x, touchdown=u, next=Y[lay.next].copy(),
            liftoff=Y[lay.liftoff].copy(), x_advance=float(Y[lay.x_advance]),
            stride_time=float(Y[lay.stride_time]), event_times=dict(events), sequence=seq,
            label=label, phases=phases,
            energy_start=float(E0), energy_end=float(E1), energy_drift=float((E1 - E0) / E0), **kw)

    def _evaluate_fast(self, b: _Buffers, x, u, jacobian: bool):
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
            call._eval()
            rc = _ret(call.buf)
            if rc == _dop853.START_REFUSED:
                return None
            self._count()
        else:
            call_start._eval()
            if _ret(call_start.buf):
                return None
            for c in call_start.flat.tolist():   # touchdown indicators and hip heights
                if not c > 0:
                    return None
            self._count()
            call._eval()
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
            ground=None, B_ground=None, event_counts=None)
        return s

    def _terrain_call(self):
        """This thread's Jacobian call along (x, γ_td, h) (the Function is built on first use)."""
        try:
            return self._local.terrain
        except AttributeError:
            with _BUILD_LOCK:
                f = _terrain_jacobian(self.model, self.tol, self.t_max, self.passive, self.compiled, self._method)
            call = self._local.terrain = _Call(f, 2)
            return call

    def _sequence_info(self, seq):
        """(label, phases) of a realised event sequence, memoised (a gait has few sequences)."""
        info = self._seq_cache.get(seq)
        if info is None:   # a race computes the same value twice; setdefault keeps one
            gait = self.model.gait
            info = self._seq_cache.setdefault(seq, (gait.classify(seq), gait.phase_sequence(seq)))
        return info

    def _events(self, Y, window=_COINCIDENT):
        """(name, time) of the events that happened, in time order, from the outputs Y (array or list)."""
        names = self._event_names  # the order of the event-time outputs
        times = Y[self.layout.times]
        ev = sorted([e for e in zip(names, times if type(times) is list else times.tolist()) if e[1] >= 0],
                    key=_TIME)
        # coinciding events (applied in one transition, times equal to rounding) keep the gait
        # table's order, so that the sequence label does not depend on the last bit
        order = self._event_order
        for k in range(1, len(ev)):
            if ev[k][1] - ev[k - 1][1] > window * max(1.0, ev[k][1]):
                continue
            j = k
            while (j > 0 and ev[j][1] - ev[j - 1][1] <= window * max(1.0, ev[j][1])
                   and order[ev[j][0]] < order[ev[j - 1][0]]):
                ev[j - 1], ev[j] = ev[j], ev[j - 1]
                j -= 1
        return ev

    def _counts(self, D):
        """Event name → how often it happened in the stride (general strides)."""
        nl, gait = self.model.nlegs, self.model.gait
        c = D[nl + 3:]
        return {gait.event_name(i, kind): int(round(c[2 * i + j])) for i in range(nl)
                for j, kind in enumerate(("touchdown", "liftoff"))}

    def _diagnose(self, Y, D, events):
        nl = self.model.nlegs
        modes, done, fault, t_fault = D[:nl], D[nl], D[nl + 1], D[nl + 2]
        if not (np.isfinite(Y).all() and np.isfinite(D).all()):
            raise NonFiniteStateError("the integration produced a non-finite state", events=events)
        if fault >= FAULT_RETOUCH:
            i = int(round(fault)) - FAULT_RETOUCH
            raise ExtraTouchdownError(f"the {self._leg(i)}leg, held at its lift-off angle, would touch "
                                      f"the ground again before the apex", time=float(t_fault), events=events)
        if fault >= FAULT_GROUND:
            i = int(round(fault)) - FAULT_GROUND
            raise GroundContactError(f"the {self._leg(i)}hip hit the ground", time=float(t_fault),
                                     events=events)
        if fault == FAULT_PITCH:
            raise PitchOverError("the torso pitched past the vertical (|theta| = 90 deg)",
                                 time=float(t_fault), events=events)
        if fault == FAULT_TENSION:
            raise LegTensionError("at touchdown the hip moves away from the toe (leg would pull); "
                                  "use a touchdown angle with the toe ahead of the hip",
                                  time=float(t_fault), events=events)
        if fault == FAULT_GRAZE:
            raise IntegrationError(
                f"the interpreted (erk) integrator stepped over a grazing touchdown (a hip dipped below its "
                f"touchdown height and rose again within one step, before t = {float(t_fault):.6g} s) and "
                f"cannot locate it; use the compiled integrator (compiled=True, needs a C compiler), which "
                f"resolves such dips, or a tighter tol", events=events)
        if fault == FAULT_DESCENDING:
            raise NoApexError("the last lift-off happened while descending (ydot < 0): no apex follows",
                              time=float(t_fault), events=events)
        if done != 1 and self.hybrid.general:
            raise NoApexError(f"no {self.model.gait.section.event} (the end of the stride) within t_max = "
                              f"{self.t_max} s", time=self.t_max, events=events)
        if done != 1:
            for i in range(nl):
                if modes[i] == 0:
                    raise NoTouchdownError(f"the {self._leg(i)}leg did not touch down within "
                                           f"t_max = {self.t_max} s", time=self.t_max, events=events)
            for i in range(nl):
                if modes[i] == 1:
                    raise NoLiftoffError(f"the {self._leg(i)}leg did not lift off within "
                                         f"t_max = {self.t_max} s", time=self.t_max, events=events)
            raise NoApexError(f"no apex within t_max = {self.t_max} s", time=self.t_max, events=events)

    def integrator_stats(self, x, u) -> dict:
        """Work done by the integrator for one map + Jacobian evaluation at (x, u).

        Compiled (DOP853 driver): the counters of :data:`stridemap.core.integrator.STATS`.
        Interpreted (CasADi ``erk``, nominal map): steps, rejected steps, events and
        right-hand-side evaluations from the integrator's ``stats()`` (one probe integrator per
        model, shared: its call and ``stats()`` are serialised under a lock).
        """
        x, u = self._check(x, u)
        if self._stats is not None:
            try:
                vals = np.asarray(self._stats(x, np.concatenate([u, self._ground(None)]), self._pv)).ravel()
            except RuntimeError as exc:   # the driver's return code, as evaluate reports it
                raise IntegrationError(f"the compiled integrator failed at this stride ({exc.args[0].splitlines()[0][:200]}); "
                                       f"evaluate() gives the specific error") from None
            return {"method": "dop853", **{k: int(v) for k, v in zip(_dop853.STATS, vals)}}
        with _BUILD_LOCK:
            F = _probe_integrator(self.model, self.tol, self.t_max, self.passive, self._method)
        with _PROBE_LOCK:
            with _quiet_casadi_event_warning():
                F(x0=self.hybrid.initial_vector(x, self._pv, np.concatenate([u, self._ground(None)])),
                  p=np.concatenate([u, self._ground(None), self._pv]))
            st = F.stats()
        if self._method == "cvodes":
            return {"method": "cvodes", "steps": int(st["nsteps"]), "rejected": int(st["netfails"]),
                    "events": int(st["n_call_transition"]), "rhs_evaluations": int(st["nfevals"])}
        return {"method": "erk", "steps": int(st["n_steps"]), "rejected": int(st["n_reject"]),
                "events": int(st["n_events"]), "rhs_evaluations": int(st["n_rhs"])}

    def energy(self, x) -> float:
        """Total energy at an apex state [J], E = ½mẋ² + ½Iθ̇² + mgy (Eq. 4.9)."""
        return self.model.apex_energy(self._state(x), self._pv)[0]

    def _apex_energy(self, x: np.ndarray):
        """(E, ∇E) at an apex state x (a 1-D float array, not checked): :meth:`Model.apex_energy`
        with this map's parameters, the same floats, through this thread's FunctionBuffer."""
        try:
            call = self._local.energy
        except AttributeError:
            with _BUILD_LOCK:
                f = _apex_energy_function(self.model)
            call = self._local.energy = _Call(f, 2)
        E, g = call(x, self._pv)
        return float(E[0]), g

    def iterate(self, x, u, n: int):
        """Apply the map ``n`` times at fixed u; returns the list of apex states (n + 1 rows)."""
        n = check_int("n (the number of strides)", n, minimum=0)
        x, u = self._check(x, u)
        out = [x]
        for _ in range(n):
            out.append(self(out[-1], u))
        return np.array(out)

    # -- dense output ------------------------------------------------------------------------
    def trajectory(self, x, u, n: int = 400, *, ground=None) -> Trajectory:
        """States, leg lengths, angles and contacts sampled over one stride (for plots)."""
        if not (isinstance(n, (int, np.integer)) and 2 <= n <= 100000):
            raise ValueError(f"trajectory needs 2 <= n <= 100000 samples, got {n!r}")
        stride = self.evaluate(x, u, jacobian=False, ground=ground)
        x, u = stride.state, stride.touchdown
        hs, model = self.hybrid, self.model
        grid = list(np.linspace(0.0, stride.stride_time, int(n)))
        F = _integrator("stride_dense", hs, self.tol, grid, method=self._method)
        Zs = np.asarray(F(x0=hs.initial_vector(x, self._pv, np.concatenate([u, self._ground(ground)])),
                          p=np.concatenate([u, self._ground(ground), self._pv]))["xf"])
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
        # legs in flight are at rest length, at the touchdown angle before and lift-off angle after
        for i in range(nl):
            L[~contact[:, i], i] = l0
            G[modes[:, i] == 0, i] = u[hs.td_index[i]]
            # a waiting cycling leg has swung forward to its touchdown angle
            G[modes[:, i] == 2, i] = u[hs.td_index[i]] if hs.cycle else stride.liftoff[i]
        toes = np.stack([Zs[hs.index[f"toe{i}"]] for i in range(nl)], axis=1)
        return Trajectory(t=np.array(grid), q=Zs[0:nq].T, qd=Zs[nq:2 * nq].T, leg_length=L,
                          leg_angle=G, contact=contact, toe=toes, stride=stride)
