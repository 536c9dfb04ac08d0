"""Fixed points of the return map: the search schemes of Sections 3.4.2 and 4.2.

Schemes
-------
``fixed_touchdown`` (Eqs. 3.19-3.24)
    Unknowns: the apex state x; touchdown angles u given. Residual P(x, u) − x
    with Jacobian A − I. Energy conservation makes I − A singular at every
    fixed point (families, Section 4.3), so steps are minimum-norm (truncated
    SVD); a ``pin`` (``energy``, ``y``, ``xdot``, ``thetadot``) adds one equation
    and picks the family member. The same scheme with any map's inputs fixed: for a
    template with massive legs u are the flight servo's setpoints and x the section
    state; the impacts take energy at every stride, so its fixed points are isolated
    (no family, nothing to pin).
``symmetric`` (Eqs. 4.1-4.4, Scout II)
    Given y, ẋ and θ̇ at the apex; unknowns θ, γ_b^td, γ_f^td from
    θ' = θ, θ̇' = θ̇, γ_b^td = −γ_f^lo, γ_f^td = −γ_b^lo. The solution is then
    checked to be a fixed point of the full map (Eq. 4.5: y' = y, ẋ' = ẋ, to
    ``FULL_RESIDUAL_TOL``); otherwise :class:`~stridemap.errors.NoConvergenceError`.
``neutral`` (SLIP, Section 3.3)
    Given the apex (y, ẋ); the touchdown angle with P(x, γ) = x (symmetric stance).

Each scheme reads the apex quantities it needs from the model by what they are, not by
position: the height y and the forward speed ẋ are the state entries that are q[1] and q̇[0]
(the template's Cartesian coordinates start with the centre of mass (x, y)), the pitch θ and
its rate θ̇ are q[p] and q̇[p] for the pitch index p the template declares
(:func:`symmetric_layout`, :func:`neutral_layout`); a template that lacks one refuses the
scheme with a ``ValueError`` saying what is missing. What a template declares also gives the
starting points: :func:`default_guess` (its declared guess, else its example) and the pronking
limit of :func:`pronking_guess` (its declared pronk reduction, else its own map on the pronk
subspace).

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> from stridemap.solvers.fixedpoint import neutral_angle
>>> fp = neutral_angle(ReturnMap("slip", compiled=False), y=1.0, xdot=7.0)
>>> round(float(np.degrees(fp.touchdown[0])), 2)
28.87
"""
from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import NoConvergenceError, StrideError
from .newton import gauss_newton
from ..core.model import Model, get_model
from ..core.returnmap import ReturnMap, Stride
from .stability import StabilityReport, analyse, energy_gradient
from ..util.validation import check_real, real_vector

__all__ = ["FixedPoint", "MAX_PITCH_RATE", "fixed_touchdown", "symmetric", "neutral_angle", "pronking_guess",
           "default_guess", "SymmetricLayout", "symmetric_layout", "neutral_layout", "symmetric_rows", "symmetric_residual",
           "finish_fixed_point", "check_apex", "check_guess", "check_pin", "check_energy_balance", "mirror_asymmetry", "state_slot",
           "NoFixedPointError"]

def default_guess(model) -> np.ndarray:
    """The initial section state of a fixed-touchdown solve when none is given: the template's
    declared guess (``Template(guess=...)``, :attr:`~stridemap.core.model.Model.guess`), else the
    state of its representative point (``Template(example=...)``).

    >>> from stridemap.core.model import get_model
    >>> default_guess(get_model("scout2"))        # the thesis's Fig. 3.10 guess (y, θ, ẋ, θ̇)
    array([0.38     , 0.       , 1.4      , 2.0943951])
    >>> default_guess(get_model("slip"))          # no guess declared: the example's state
    array([1., 5.])
    """
    model = get_model(model)
    if model.guess is not None:
        return model.guess
    if model.example is not None:
        return model.example[0]
    raise ValueError(f"{model.name}: the template declares neither a guess nor an example point; give the "
                     f"initial state ({', '.join(model.state_names)})")


@dataclass(frozen=True)
class SymmetricLayout:
    """Where the symmetric scheme's apex quantities sit in a model's state vector x.

    height, pitch, speed, pitch_rate: the indices in x of y, θ, ẋ and θ̇ (Eq. 3.19 orders them
    (0, 1, 2, 3); another template may order its state otherwise). ``names``: the state names.
    """

    height: int
    pitch: int
    speed: int
    pitch_rate: int
    names: tuple

    def state(self, y, theta, xdot, thetadot) -> np.ndarray:
        """The apex state x with these values (and nothing else: the scheme's state is just these four)."""
        x = np.empty(4)
        x[self.height], x[self.pitch], x[self.speed], x[self.pitch_rate] = y, theta, xdot, thetadot
        return x

    def family_point(self, state, touchdown) -> np.ndarray:
        """w = (θ, γ_b^td, γ_f^td, θ̇) of a fixed point (the continuation's unknowns)."""
        return np.array([state[self.pitch], *touchdown, state[self.pitch_rate]])


def state_slot(model: Model, slot: int):
    """Index in x of the entry that is slot ``slot`` of [q; q̇] (None if the state has none): slot 1
    is the height y, slot ``model.nq`` the forward speed ẋ.

    >>> from stridemap.core.model import get_model
    >>> state_slot(get_model("scout2"), 1), state_slot(get_model("scout2"), get_model("scout2").nq)
    (0, 2)
    """
    return model.apex_index.index(slot) if slot in model.apex_index else None


def symmetric_layout(model) -> SymmetricLayout:
    """The :class:`SymmetricLayout` of a model, or a ``ValueError`` saying why the symmetric scheme
    (Eqs. 4.1-4.4) does not apply: it needs two legs, a declared pitch coordinate, the flight-apex
    section and an apex state of exactly the height, pitch, forward speed and pitch rate.

    >>> from stridemap.core.model import get_model
    >>> symmetric_layout(get_model("scout2"))
    SymmetricLayout(height=0, pitch=1, speed=2, pitch_rate=3, names=('y', 'theta', 'xdot', 'thetadot'))
    """
    return _symmetric_layout(get_model(model))


@functools.lru_cache(maxsize=None)
def _symmetric_layout(model: Model) -> SymmetricLayout:
    why = []
    if model.nlegs != 2:
        why.append(f"{model.nlegs} leg(s), not two")
    if model.pitch_index is None:
        why.append("no pitch coordinate (Template(pitch=...))")
    if model.general:
        why.append("a section other than the flight apex" if model.gait.section.kind != "apex"
                   else "a stride of one leg's step (the apex with next_leg)")
    if not why:
        nq, p = model.nq, model.pitch_index
        slots = {"height y (q[1])": 1, "pitch (q[pitch])": p, "forward speed (qdot[0])": nq,
                 "pitch rate (qdot[pitch])": nq + p}
        missing = [n for n, k in slots.items() if state_slot(model, k) is None]
        if missing:
            why.append(f"no {', no '.join(missing)} in its apex state")
        elif len(model.state_names) != 4:
            extra = [n for n, k in zip(model.state_names, model.apex_index) if k not in slots.values()]
            why.append(f"apex states beyond y, pitch, forward speed and pitch rate ({', '.join(extra)})")
    if why:
        hint = "; use neutral_angle" if model.has_neutral_angle else ""
        raise ValueError(f"the symmetric scheme (Eqs. 4.1-4.4) needs two legs on a pitching body; {model.name} has "
                         f"{'; '.join(why)} (the scheme's apex state is y, pitch, xdot, pitch rate){hint}")
    nq, p = model.nq, model.pitch_index
    return SymmetricLayout(height=state_slot(model, 1), pitch=state_slot(model, p), speed=state_slot(model, nq),
                           pitch_rate=state_slot(model, nq + p), names=tuple(model.state_names))


def neutral_layout(model) -> tuple[int, int]:
    """(index of y, index of ẋ) in the apex state of a model the neutral-angle scheme (Section 3.3)
    applies to — one leg, no pitch, the flight apex, apex state exactly (y, ẋ) — else a ``ValueError``.

    >>> from stridemap.core.model import get_model
    >>> neutral_layout(get_model("slip"))
    (0, 1)
    """
    model = get_model(model)
    ok = model.has_neutral_angle and len(model.state_names) == 2
    iy, ix = (state_slot(model, 1), state_slot(model, model.nq)) if ok else (None, None)
    if iy is None or ix is None:
        raise ValueError(f"neutral_angle needs one leg and no pitch; {model.name} has {model.nlegs} leg(s) and the "
                         f"apex state ({', '.join(model.state_names)}), the scheme's is (y, xdot) at the flight apex"
                         f"{'; use symmetric()' if model.has_symmetric_scheme else ''}")
    return iy, ix



@dataclass
class NoFixedPointError(NoConvergenceError):
    """A search that found no fixed point at all (a scan of a level, :mod:`stridemap.solvers.scan`):
    unlike a Newton that did not converge from its guess, there is none to converge to in the
    region searched. A :class:`~stridemap.errors.NoConvergenceError`, so callers that catch that
    catch this too; its message is the ``reason``."""

    def __post_init__(self):
        RuntimeError.__init__(self, f"no fixed point: {self.reason}")


@dataclass(frozen=True)
class FixedPoint:
    """A converged fixed point with its stride and stability.

    scheme: ``fixed_touchdown`` | ``symmetric`` | ``neutral``; state, touchdown, liftoff
    (SI, rad); residual: max-norm of the scheme's residual; full_residual: ‖P(x,u) − x‖∞;
    iterations, evaluations (return-map calls), history (residual per iteration);
    energy [J]; stride: the :class:`~stridemap.core.returnmap.Stride` with A and B;
    stability: :class:`~stridemap.solvers.stability.StabilityReport`; inputs: the map inputs
    where they are not the touchdown angles (the setpoints of massive legs, whose touchdown
    angle is a result; an actuated map's inputs), else None (``Stride.inputs``).
    """

    model: str
    scheme: str
    state: np.ndarray
    touchdown: np.ndarray
    liftoff: np.ndarray
    residual: float
    full_residual: float
    iterations: int
    evaluations: int
    history: list
    energy: float
    stride: Stride
    stability: StabilityReport
    inputs: np.ndarray | None = None


def _same(a: np.ndarray, b) -> bool:
    """``np.array_equal(a, b)`` for a 1-D float array ``a`` and a 1-D array or sequence ``b``."""
    b = np.asarray(b)
    return a.shape == b.shape and bool((a == b).all())


def finish_fixed_point(P: ReturnMap, scheme, res, x, u, stride: Stride | None = None) -> FixedPoint:
    """The :class:`FixedPoint` of a converged solve (``res``: its :class:`~stridemap.solvers.newton.NewtonResult`)
    at apex state x and touchdown angles u: the stride with A and B at (x, u) (``stride``, the last
    Newton evaluation, when it was at exactly (x, u); else evaluated once more) and its stability
    (:func:`~stridemap.solvers.stability.analyse` with the exact energy gradient, Eq. 4.9)."""
    extra = 0
    given = None if stride is None else stride.inputs if P.model.massive else stride.touchdown   # (massive: setpoints)
    if stride is None or not (_same(stride.state, x) and _same(given, u)):
        stride = P.evaluate(x, u, jacobian=True)
        extra = 1
    g = P.energy_and_gradient(stride.state)[1]   # = energy_gradient(P.model, P.params, stride.state)
    st = analyse(stride.A, g, conservative=P.passive)
    return FixedPoint(
        model=P.model.name, scheme=scheme, state=stride.state, touchdown=stride.touchdown,
        liftoff=stride.liftoff, residual=res.residual,
        full_residual=float(np.abs(stride.next - stride.state).max()), iterations=res.iterations,
        evaluations=res.evaluations + extra, history=res.history, energy=stride.energy_start,
        stride=stride, stability=st, inputs=stride.inputs)


def _pin_row(P: ReturnMap, pin, x):
    name, value = pin
    names = P.model.state_names
    if name == "energy":
        E, g = P.energy_and_gradient(x)   # = P.energy(x), energy_gradient(P.model, P.params, x)
        return E - value, g
    k = names.index(name)
    e = np.zeros(len(names))
    e[k] = 1.0
    return x[k] - value, e


#: Largest |pitch rate| θ̇ a scheme, a family and a sweep cell take [rad/s] (3600°/s, ten turns a
#: second: far beyond any bounding gait); ``solve``, ``family`` and the sweep specs share it.
MAX_PITCH_RATE = math.radians(3600.0)

#: Default residual bound: 1e-12 relative to the size of the apex state (absolute below 1).
REL_TOL = 1e-12


def _tol(tol, *scale):
    """``tol`` if given, else REL_TOL · max(1, |state|∞): the integration floor grows with the state."""
    if tol is not None:
        return tol
    return REL_TOL * max([1.0] + [abs(float(v)) for v in np.ravel(scale)])


def check_apex(P: ReturnMap, **values):
    """The apex quantities a scheme is given, by name (``y``, ``xdot``, ``thetadot``), as floats:
    finite real numbers, y > 0, ẋ > 0, |θ̇| ≤ 3600°/s (clear errors before any map evaluation)."""
    values = {n: check_real(n, v, what="") for n, v in values.items()}
    if "y" in values and values["y"] <= 0:
        raise ValueError(f"apex height y must be > 0 m, got {values['y']}")
    if "xdot" in values and values["xdot"] <= 0:
        raise ValueError(f"forward speed xdot must be > 0 m/s (the legs are placed ahead in the direction of "
                         f"travel, +x), got {values['xdot']}")
    if "thetadot" in values and abs(values["thetadot"]) > MAX_PITCH_RATE:
        raise ValueError(f"pitch rate must be within ±{math.degrees(MAX_PITCH_RATE):g} deg/s, got {math.degrees(values['thetadot']):.4g} deg/s")
    return values


def mirror_asymmetry(P: ReturnMap) -> str | None:
    """Why the body of ``P`` (its model with ``P.params``) is not symmetric front to back, or None.

    The symmetric scheme (Eqs. 4.1-4.4) rests on the time-reversal symmetry of the bound, which
    holds for a body that is its own mirror image with the legs exchanged: under the reflection
    x → −x, θ → −θ the back leg's single stance must be the front leg's. Checked numerically on
    the generated stance equations at one state: the front stance at the mirrored state has the
    mirrored accelerations (ẍ, ÿ, θ̈) → (−ẍ, ÿ, −θ̈), to 1e-9 relative. A difference in the
    legs' stiffness, rest length or damping, in the hips' distances from the centre of mass, or
    in the hip torques fails it; the message names the parameters that differ between the legs.

    >>> from stridemap import ReturnMap
    >>> from stridemap.core.params import Scout2Params
    >>> mirror_asymmetry(ReturnMap("scout2", compiled=False)) is None
    True
    >>> print(mirror_asymmetry(ReturnMap("scout2", Scout2Params(k_f=5000.0), compiled=False)))
    the back leg's stance is not the mirror image of the front leg's (k_b = 7040, k_f = 5000)
    """
    m = P.model
    if m.nlegs != 2 or m.nq != 3 or m.pitch_index != 2:
        return None
    pv = m.param_vector(P.params)
    p, tau = m.split_param_vector(pv)
    q, qd = [0.0, 0.3, 0.05], [1.0, -0.2, 0.3]
    hx = float(m.hip(0, ca.DM(q), ca.DM(pv))[0])
    toe = [hx + 0.05, 0.0]
    back = np.asarray(m.phase_function(m.gait.phase_of((1, 0)))(q, qd, toe, p, tau)["qdd"]).ravel()
    mq, mqd = [-q[0], q[1], -q[2]], [-qd[0], qd[1], -qd[2]]
    front = np.asarray(m.phase_function(m.gait.phase_of((0, 1)))(mq, mqd, [0.0, -toe[0]], p, tau)["qdd"]).ravel()
    mirrored = np.array([-back[0], back[1], -back[2]])
    if np.abs(front - mirrored).max() <= 1e-9 * max(1.0, np.abs(back).max()):
        return None
    values = dataclasses.asdict(P.params)
    pairs = [(a, b) for a in values for b in values
             if a < b and a[:-1] == b[:-1] and len(a) > 1 and a[-1] in "bf" and b[-1] in "bf"
             and values[a] != values[b]]
    differ = "; ".join(f"{a} = {values[a]:g}, {b} = {values[b]:g}" for a, b in pairs)
    if not differ and any(t != 0 for t in tau):
        differ = (", ".join(f"{n} = {values[n]:g}" for n in m.generated.INPUTS)
                  + ": the mirror image of a hip torque is its negative")
    return ("the back leg's stance is not the mirror image of the front leg's"
            + (f" ({differ})" if differ else " (the legs or the hips' distances from the centre of mass differ)"))


def check_energy_balance(P: ReturnMap) -> None:
    """ValueError if the map has no fixed point because it only loses energy. A damped leg with no hip torque loses energy at every stance (W_damp = ∫ b l̇² dt > 0) and
    nothing puts it back, so no periodic gait exists: refuse before any Newton step stalls."""
    m, p = P.model, P.params
    if m.massive:   # the impacts take energy at any damping; the servo and stance torques may put it back
        return
    damped = {n: getattr(p, n) for n in m.damping if getattr(p, n) != 0}
    driven = any(getattr(p, n) != 0 for n in m.torque_names)
    if damped and not driven:
        what = ", ".join(f"{n} = {v:g}" for n, v in damped.items())
        raise ValueError(f"{m.name}: leg damping {what} dissipates energy at every stance and no hip torque "
                         f"puts it back, so the map has no fixed point; set the damping to 0 for the passive "
                         f"gait, or add energy (hip torques, or the controlled robot: stridemap.robot.limitcycle)")


def _angles(P: ReturnMap, touchdown) -> np.ndarray:
    """Touchdown angles u [rad] as a 1-D float array (ValueError naming ``touchdown``)."""
    return real_vector("touchdown", touchdown, P.nu, labels=P.model.input_names, scalar_ok=True)


def check_guess(name, guess, labels) -> np.ndarray:
    """A finite initial guess as a 1-D float array of ``len(labels)`` entries (``ValueError`` naming
    ``name`` and the entry, by its label)."""
    g = real_vector(name, guess, len(labels), labels=labels, scalar_ok=len(labels) == 1)
    for n, v in zip(labels, g):
        if not math.isfinite(v):
            raise ValueError(f"{name} {n} must be finite, got {v}")
    return g


def check_pin(P: ReturnMap, pin) -> tuple:
    """A pin as ``(name, float value)``: ``name`` one of the model's ``pins`` (``energy`` or a state),
    the value finite, and > 0 for the energy, y and ẋ (ValueError saying why otherwise).

    >>> from stridemap import ReturnMap
    >>> check_pin(ReturnMap("slip", compiled=False), ("energy", 1200))
    ('energy', 1200.0)
    """
    if not (isinstance(pin, tuple) and len(pin) == 2):
        raise ValueError("pin must be a (name, value) pair, e.g. ('energy', 150.0)")
    if P.model.massive:
        raise ValueError(f"{P.model.name}: a fixed point of a template with massive legs is isolated (its impacts "
                         f"take energy at every stride): there is no family member to pin")
    if pin[0] not in P.model.pins:
        raise ValueError(f"unknown pin {pin[0]!r} for {P.model.name}; valid: {', '.join(P.model.pins)}")
    pin = (pin[0], check_real(f"pin {pin[0]!r} value", pin[1], what=""))
    if pin[0] in ("energy", "y", "xdot") and pin[1] <= 0:
        unit = {"energy": "J (kinetic plus potential above the ground)", "y": "m", "xdot": "m/s"}[pin[0]]
        raise ValueError(f"pin {pin[0]} = {pin[1]:g} cannot hold at a gait: it must be > 0 {unit}")
    return pin


def fixed_touchdown(P: ReturnMap, touchdown, guess=None, *, pin=None, tol=None, maxiter=40) -> FixedPoint:
    """Fixed point x = P(x, u) at fixed touchdown angles u (Eq. 3.20, Newton Eq. 3.24).

    ``guess``: the initial apex state (default: :func:`default_guess`, the template's declared
    guess or its example). ``pin=("energy", E)`` (or ``("y", v)``, ``("xdot", v)``,
    ``("thetadot", v)``: any of the model's ``pins``) selects the family member; without a pin the
    minimum-norm step converges to the member nearest ``guess``. ``tol`` bounds max|P(x) − x|
    (and the pin residual); default 1e-12 · max(1, |guess|∞).
    """
    check_energy_balance(P)
    u = _angles(P, touchdown)
    x0 = check_guess("guess", default_guess(P.model) if guess is None else guess, P.model.state_names)
    if pin is not None:
        pin = check_pin(P, pin)

    eye = np.eye(P.nx)

    def fun(x):
        s = P.evaluate(x, u, jacobian=True)
        r = s.next - x
        J = s.A - eye
        if pin is not None:
            rp, gp = _pin_row(P, pin, x)
            r = np.append(r, rp)
            J = np.vstack([J, gp])
        return r, J, s

    res = gauss_newton(fun, x0, tol=_tol(tol, x0), maxiter=maxiter)
    return finish_fixed_point(P, "fixed_touchdown", res, res.z, u, res.data)


def symmetric(P: ReturnMap, y, xdot, thetadot, guess=None, *, tol=None, maxiter=40) -> FixedPoint:
    """Symmetric fixed point at given apex height, speed and pitch rate (Eqs. 4.1-4.4).

    ``guess`` = (θ, γ_b^td, γ_f^td); default: the pronking limit (see
    :func:`pronking_guess`), continued in pitch rate if the direct solve fails.
    """
    lay = symmetric_layout(P.model)
    check_energy_balance(P)
    why = mirror_asymmetry(P)
    if why:
        raise ValueError(f"the symmetric scheme (Eqs. 4.1-4.4) needs a body symmetric front to back: {why}; "
                         f"for this body solve at fixed touchdown angles (fixed_touchdown; solve --touchdown-deg)")
    a = check_apex(P, y=y, xdot=xdot, thetadot=thetadot)
    y, xdot, thetadot = a["y"], a["xdot"], a["thetadot"]
    tol = _tol(tol, y, xdot, thetadot)
    if guess is None:
        g = pronking_guess(P, y, xdot)
        try:
            return _symmetric(P, y, xdot, thetadot, g, tol, maxiter)
        except NoConvergenceError:
            # continue from the pronk in pitch rate, in steps of at most 0.25 rad/s
            fp = _symmetric(P, y, xdot, 0.0, g, tol, maxiter)
            evals = fp.evaluations
            steps = int(abs(thetadot) / 0.25) + 1
            for w in np.linspace(0.0, thetadot, steps + 1)[1:]:
                gz = np.array([fp.state[lay.pitch], *fp.touchdown])
                fp = _symmetric(P, y, xdot, w, gz, tol, maxiter)
                evals += fp.evaluations
            return dataclasses.replace(fp, evaluations=evals)
    labels = (lay.names[lay.pitch],) + P.model.input_names
    return _symmetric(P, y, xdot, thetadot, check_guess("guess", guess, labels), tol, maxiter)


def symmetric_residual(P: ReturnMap, y, xdot, thetadot, z):
    """Residual and Jacobian of Eqs. (4.3)-(4.4) at z = (θ, γ_b, γ_f)."""
    r, rows, s = symmetric_rows(P, y, xdot, thetadot, z)
    return r, np.array([row[:3] for row in rows]), s


def symmetric_rows(P: ReturnMap, y, xdot, thetadot, z):
    """(r, rows, stride) of Eqs. (4.3)-(4.4) at z = (θ, γ_b, γ_f) with y, ẋ, θ̇ given:

        r = (θ' − θ, θ̇' − θ̇, γ_b^td + γ_f^lo, γ_f^td + γ_b^lo),

    ``rows`` the rows of its Jacobian as lists, along (θ, γ_b, γ_f, θ̇) (the last column for
    continuation in θ̇), from the exact A, B and lift-off Jacobians of the stride. The apex
    entries are read where :func:`symmetric_layout` places them (legs 0 and 1 are back and
    front, in the template's leg order)."""
    lay = symmetric_layout(P.model)
    i, w = lay.pitch, lay.pitch_rate
    th, gb, gf = z
    s = P.evaluate(lay.state(y, th, xdot, thetadot), np.array([gb, gf]), jacobian=True)
    nxt, lo = s.next.tolist(), s.liftoff.tolist()
    A, B, Lx, Lu = s.A.tolist(), s.B.tolist(), s.dliftoff_dx.tolist(), s.dliftoff_du.tolist()
    r = np.array([nxt[i] - th, nxt[w] - thetadot, gb + lo[1], gf + lo[0]])
    rows = [[A[i][i] - 1, B[i][0], B[i][1], A[i][w]],
            [A[w][i], B[w][0], B[w][1], A[w][w] - 1],
            [Lx[1][i], 1 + Lu[1][0], Lu[1][1], Lx[1][w]],
            [Lx[0][i], Lu[0][0], 1 + Lu[0][1], Lx[0][w]]]
    return r, rows, s


#: A symmetric solution must also be a fixed point of the full map (Eq. 4.5) to this bound.
FULL_RESIDUAL_TOL = 1e-8


def _symmetric(P, y, xdot, thetadot, guess, tol, maxiter):
    res = gauss_newton(lambda z: symmetric_residual(P, y, xdot, thetadot, z), guess, tol=tol, maxiter=maxiter)
    th, gb, gf = res.z
    x = symmetric_layout(P.model).state(y, th, xdot, thetadot)
    fp = finish_fixed_point(P, "symmetric", res, x, np.array([gb, gf]), res.data)
    if fp.full_residual > max(FULL_RESIDUAL_TOL, 1e3 * tol):
        raise NoConvergenceError(
            f"the symmetric solution is not a fixed point of the full map (Eq. 4.5): "
            f"max|P(x) - x| = {fp.full_residual:.3g}", res.iterations, res.history, res.z)
    return fp


def _neutral_slip(P: ReturnMap, y, xdot, tol=None, maxiter=40, guess=None, layout=None):
    """SLIP neutral angle: scan for a sign change of ẋ' − ẋ, then Gauss-Newton (``P``: a map with the
    apex state (y, ẋ) at ``layout`` = (index of y, index of ẋ), default :func:`neutral_layout`)."""
    iy, ix = neutral_layout(P.model) if layout is None else layout
    x = np.empty(2)
    x[iy], x[ix] = y, xdot

    def fun(z):
        s = P.evaluate(x, z, jacobian=True)
        return s.next - x, s.B, s

    if guess is None:
        lo = math.acos(min(1.0, y / P.params.l0)) if y < P.params.l0 else 0.0
        grid = np.linspace(lo + 1e-3, math.radians(80), 80)
        prev = None
        for gmm in grid:
            try:
                d = P.evaluate(x, [gmm], jacobian=False).next[ix] - xdot
            except StrideError:
                prev = None
                continue
            if prev is not None and np.sign(d) != np.sign(prev[1]):
                guess = [prev[0] - prev[1] * (gmm - prev[0]) / (d - prev[1])]
                break
            prev = (gmm, d)
        if guess is None:
            raise NoConvergenceError(f"no neutral touchdown angle found for apex (y={y}, xdot={xdot}) "
                                     f"between {math.degrees(lo):.1f}° and 80°", 0, [], None)
    res = gauss_newton(fun, np.atleast_1d(np.asarray(guess, float)), tol=_tol(tol, y, xdot), maxiter=maxiter)
    return res


def neutral_angle(P: ReturnMap, y, xdot, *, guess=None, tol=None, maxiter=40) -> FixedPoint:
    """SLIP touchdown angle with no transient from apex (y, ẋ): P(x, γ) = x (Section 3.3)."""
    iy, ix = neutral_layout(P.model)
    check_energy_balance(P)
    a = check_apex(P, y=y, xdot=xdot)
    y, xdot = a["y"], a["xdot"]
    if guess is not None:
        guess = check_guess("guess", guess, P.model.input_names)
    res = _neutral_slip(P, y, xdot, tol, maxiter, guess)
    x = np.empty(2)
    x[iy], x[ix] = y, xdot
    return finish_fixed_point(P, "neutral", res, x, res.z, res.data)


def pronking_guess(P: ReturnMap, y, xdot) -> np.ndarray:
    """(θ, γ_b, γ_f) of the pronking limit θ̇ → 0, a guess for :func:`symmetric` (thesis Sec. 4.1).

    With θ = θ̇ = 0 and equal angles both legs touch down and lift off together and their
    torques about the centre of mass cancel, so the neutral angle of the equivalent point-mass
    hopper is an exact symmetric fixed point at zero pitch rate. The hopper is the one the
    template declares (its pronk :class:`~stridemap.core.model.Reduction`: Scout II's is the SLIP
    of stiffness k_b + k_f), evaluated at the parameters the declaration builds from ``P``'s; a
    template that declares none gets the neutral angle of its own map on the pronk subspace
    (θ = θ̇ = 0, one angle for both legs; :func:`_pronk_neutral`).
    """
    lay = symmetric_layout(P.model)
    a = check_apex(P, y=y, xdot=xdot)
    y, xdot = a["y"], a["xdot"]
    red = P.model.pronk
    if red is None:
        g = _pronk_neutral(P, y, xdot, lay)
        return np.array([0.0, g, g])
    hopper = get_model(red.template)
    neutral_layout(hopper)
    H = ReturnMap(hopper, hopper.params_type(**red.params_of(P.params)), tol=min(P.tol, 1e-12),
                  compiled=P.compiled)
    g = _neutral_slip(H, y, xdot).z[0]
    return np.array([0.0, g, g])


class _PronkMap:
    """``P`` on the pronk subspace: apex (y, ẋ) with θ = θ̇ = 0 and one touchdown angle for
    both legs; B is the sum of the two angle columns (both legs move together)."""

    def __init__(self, P: ReturnMap, lay: SymmetricLayout):
        self.P, self.params, self.lay = P, P.params, lay

    def evaluate(self, x, u, jacobian=True):
        y, xdot = x
        g = float(np.atleast_1d(u)[0])
        s = self.P.evaluate(self.lay.state(y, 0.0, xdot, 0.0), np.array([g, g]), jacobian=jacobian)
        keep = [self.lay.height, self.lay.speed]
        B = None if s.B is None else (s.B[keep, 0] + s.B[keep, 1]).reshape(2, 1)
        return dataclasses.replace(s, next=s.next[keep], B=B) if jacobian else _Next(s.next[keep])


@dataclasses.dataclass(frozen=True)
class _Next:
    next: np.ndarray


def _pronk_neutral(P: ReturnMap, y, xdot, lay: SymmetricLayout | None = None) -> float:
    """Neutral angle of ``P`` on the pronk subspace (see :class:`_PronkMap`) [rad]."""
    return float(_neutral_slip(_PronkMap(P, lay or symmetric_layout(P.model)), y, xdot, layout=(0, 1)).z[0])
