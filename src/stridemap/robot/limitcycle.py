"""Limit cycles of the controlled robot: fixed points of :class:`~stridemap.robot.controlled.ControlledMap`.

With leg damping and hip torques the apex energy is no longer conserved, so a fixed point
x* = P(x*, u) of the controlled map is **isolated** (``case = "isolated"``): I − A is regular,
plain Newton on all four apex states (y, θ, ẋ, θ̇) converges quadratically, and all four
eigenvalues of A = ∂P/∂x decide its stability (no energy eigenvalue is removed; Section 4.3's
reduction applies only to the conservative map). With b = 0 and no torque the controlled map
*is* the passive template's, its fixed points come in one-parameter families
(``case = "family"``), the minimum-norm Newton step of :mod:`stridemap.solvers.newton` picks the
member nearest the guess and :func:`stridemap.solvers.stability.analyse` removes the energy
eigenvalue, as for :func:`stridemap.solvers.fixedpoint.fixed_touchdown`.

Reaching a limit cycle. The template's passive bounds are unstable (Fig. 3.10: ρ = 1.57),
so iterating the controlled map forward does not find them, and Newton needs a guess close
to the cycle. :func:`damping_homotopy` starts at a passive fixed point (b = 0, T = 0, where
the controlled map equals the template's) and raises the damping b in steps to its target;
at each step it solves the fixed-point equations P(x, u) − x = 0 together with one pin
(the speed ẋ, say) for the state and the *free* controller inputs (e.g. the sweep torques and
touchdown angles): an underdetermined system whose minimum-norm Gauss–Newton step (exact
A and B, :func:`stridemap.solvers.newton.gauss_newton`) follows the cycle of least controller change.
The step is predicted by secant extrapolation and halved on failure. The end point is a
controller u and its isolated cycle; :func:`input_family` continues such a cycle in one
controller input (natural-parameter continuation, Newton on the four states at each value).

Example
-------
>>> import numpy as np
>>> from stridemap.core.params import Scout2Params
>>> from stridemap.robot.controlled import ControlledMap
>>> from stridemap.robot.limitcycle import limit_cycle
>>> R = ControlledMap(Scout2Params(b=0.0))
>>> u = np.r_[np.deg2rad([16, 12]), 0.0, 0.0, 0.0, 0.0]     # no torque, no damping: the template
>>> c = limit_cycle(R, u, [0.38, 0.0, 1.4, np.deg2rad(120.0)])
>>> c.case, round(float(c.state[2]), 4), c.stability.unit_index is not None
('family', 1.411, True)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import NoConvergenceError, StrideError
from ..solvers.newton import gauss_newton
from .controlled import ControlledMap, RobotStride
from ..solvers.stability import StabilityReport, analyse, energy_gradient
from ..util.validation import real_vector

__all__ = ["LimitCycle", "limit_cycle", "attract", "damping_homotopy", "input_family", "robot_mass", "CASES"]

#: What a controlled fixed point can be: an isolated fixed point of a dissipative or forced map,
#: or a member of a one-parameter family of the conservative (passive, undamped) map.
CASES = ("isolated", "family")


@dataclass(frozen=True)
class LimitCycle:
    """A fixed point of the controlled map (a limit cycle of the robot) with its stability.

    Attributes
    ----------
    case: ``"isolated"`` (dissipation or torque) | ``"family"`` (b = 0, no torque)
    state: apex state x* (y [m], θ [rad], ẋ [m/s], θ̇ [rad/s]); inputs: the controller vector u
        (``BoundingController.input_names`` order: touchdown [rad], torque [N m], sweep limit [rad])
    residual: ‖P(x*, u) − x*‖∞ of the last Newton evaluation; iterations, evaluations, history
    stride: the :class:`~stridemap.robot.controlled.RobotStride` at x* with A and B
    stability: :class:`~stridemap.solvers.stability.StabilityReport`: all four eigenvalues of A
    damping: b [N s/m] per virtual leg
    """

    case: str
    state: np.ndarray
    inputs: np.ndarray
    residual: float
    iterations: int
    evaluations: int
    history: list
    stride: RobotStride
    stability: StabilityReport
    damping: float

    @property
    def speed(self) -> float:
        """Average forward speed over the stride, x_advance / stride_time [m/s]."""
        return self.stride.speed

    @property
    def mechanical_power(self) -> float:
        """Hip work per stride over the stride time, W_hip / t_s [W]."""
        return self.stride.hip_work / self.stride.stride_time

    @property
    def electrical_power(self) -> float:
        """Battery energy per stride over the stride time, W_el / t_s [W]."""
        return self.stride.battery_energy / self.stride.stride_time

    def specific_resistance(self, mass: float, g: float) -> float:
        """ε = P_el / (m g v) [-], the electrical power over weight times the average speed."""
        return self.electrical_power / (mass * g * self.speed)


def robot_mass(R: ControlledMap) -> float:
    """The mass [kg] a specific resistance P / (m g v) of ``R``'s robot divides by: the template's
    mass ``m`` where the legs are massless (all of the robot's mass is the torso's); with legs with
    mass the whole robot's, torso and every leg part (the x, x entry of the mass matrix M(q)).

    >>> from stridemap.robot.controlled import ControlledMap
    >>> robot_mass(ControlledMap(compiled=False)), round(robot_mass(ControlledMap(model="scout2_replica", compiled=False)), 2)
    (19.32, 23.2)
    """
    if not R.model.massive:
        return float(R.params.m)
    import casadi as ca
    mm = R.massive_model
    return float(ca.DM(mm.mass_matrix(ca.DM.zeros(mm.nq), ca.DM(R.model.param_vector(R.params))))[0, 0])


def _case(R: ControlledMap, u) -> str:
    nl = R.nu
    passive = R.damping == 0 and not np.any(np.asarray(u, float)[nl:2 * nl])
    return "family" if passive else "isolated"


def _report(R: ControlledMap, s: RobotStride, case: str) -> StabilityReport:
    if case == "family":
        return analyse(s.A, energy_gradient(R.model, R.params, s.state), conservative=True)
    return analyse(s.A, conservative=False)


def limit_cycle(R: ControlledMap, controller, guess, *, tol: float = 1e-10, maxiter: int = 30) -> LimitCycle:
    """Newton on x = P(x, u) with the exact A at a fixed controller ``controller``.

    ``controller``: a :class:`~stridemap.robot.controller.BoundingController` or its input vector;
    ``guess``: an apex state. ``tol`` bounds max|P(x) − x|. Raises
    :class:`~stridemap.errors.NoConvergenceError` (with the residual history) when Newton fails.
    """
    c = R.controller(controller)
    u = np.asarray(c.inputs(), float)
    x0 = real_vector("guess", guess, len(R.model.state_names), labels=R.model.state_names)
    case = _case(R, u)
    n = x0.size

    def fun(x):
        s = R.evaluate(x, c)
        return s.next - x, s.A - np.eye(n), s

    res = gauss_newton(fun, x0, tol=tol, maxiter=maxiter)
    s = res.data
    if not np.array_equal(s.state, res.z):
        s = R.evaluate(res.z, c)
    return LimitCycle(case=case, state=s.state.copy(), inputs=u, residual=res.residual, iterations=res.iterations,
                      evaluations=res.evaluations, history=res.history, stride=s, stability=_report(R, s, case),
                      damping=float(R.damping))


def attract(R: ControlledMap, controller, x0, *, strides: int = 60, switch_tol: float = 1e-4, tol: float = 1e-10):
    """Iterate the map forward from ``x0`` (a stable cycle attracts), then polish with :func:`limit_cycle`.

    Newton takes over once two successive apexes differ by less than ``switch_tol`` (max-norm)
    or after ``strides`` strides. Raises the stride's :class:`~stridemap.errors.StrideError` if
    the robot falls on the way.
    """
    c = R.controller(controller)
    x = real_vector("x0", x0, len(R.model.state_names), labels=R.model.state_names)
    for _ in range(int(strides)):
        s = R.evaluate(x, c, jacobian=False)
        step = float(np.max(np.abs(s.next - x)))
        x = s.next
        if step < switch_tol:
            break
    return limit_cycle(R, c, x, tol=tol)


def _free_index(R: ControlledMap, free) -> list[int]:
    names = R.controller(np.zeros(3 * R.nu) + _neutral(R)).input_names
    idx = []
    for f in free:
        if f not in names:
            raise ValueError(f"free controller input {f!r} is not one of {', '.join(names)}")
        idx.append(names.index(f))
    return idx


def _neutral(R):
    nl = R.nu
    return np.r_[np.full(nl, 0.2), np.zeros(nl), np.zeros(nl)]


#: Scales of the unknowns in the minimum-norm step: apex state, then per input kind.
_STATE_SCALE = {"y": 0.01, "theta": 0.02, "xdot": 0.1, "thetadot": 0.2}
_INPUT_SCALE = {"touchdown_angle": 0.03, "torque": 1.0, "sweep_limit": 0.03}


def damping_homotopy(R: ControlledMap, start_state, start_inputs, *, free, pin=("xdot", None),
                     step: float = 2.0, min_step: float = 0.05, tol: float = 1e-10, on_step=None) -> LimitCycle:
    """Limit cycle of ``R`` (damping b = ``R.damping``) reached from a passive fixed point.

    Parameters
    ----------
    R: the target :class:`ControlledMap`.
    start_state, start_inputs: a fixed point of the map at b = 0 (e.g. a passive template fixed
        point with zero torque and any sweep limits behind the touchdown angles).
    free: names of the controller inputs solved for (e.g. ``("back_torque", "front_torque")``).
    pin: (state name, value) held fixed along the way (value None: the start's), e.g. the speed.
    step, min_step: first and smallest damping step [N s/m]; ``on_step(b, cycle)`` is called at
        each converged step.

    The torques are kept >= 1e-3 N m in the predictor (a zero torque switches the amplifier off,
    a different drive regime). Raises :class:`~stridemap.errors.NoConvergenceError` naming the
    damping reached when the step falls below ``min_step``.
    """
    names = R.model.state_names
    x = np.array(real_vector("start_state", start_state, len(names), labels=names))
    u = np.array(np.asarray(start_inputs, float))
    idx = _free_index(R, free)
    if pin[0] not in names:
        raise ValueError(f"pin {pin[0]!r} must be one of the apex states {', '.join(names)}")
    k_pin = names.index(pin[0])
    v_pin = float(x[k_pin] if pin[1] is None else pin[1])
    nl = R.nu
    in_names = R.controller(_neutral(R)).input_names
    scale = np.r_[[_STATE_SCALE.get(n, 0.1) for n in names],
                  [next(v for k, v in _INPUT_SCALE.items() if in_names[i].endswith(k)) for i in idx]]
    torque_pos = [j for j, i in enumerate(idx) if nl <= i < 2 * nl]
    target = float(R.damping)
    b, db, prev, cycle = 0.0, float(step), None, None
    while b < target:
        bt = min(target, b + db)
        Rb = R.with_damping(bt)
        z0 = np.r_[x, u[idx]]
        if prev is not None:
            z0 = z0 + (z0 - prev[1]) / (b - prev[0]) * (bt - b)
        for j in torque_pos:
            z0[x.size + j] = max(z0[x.size + j], 1e-3)

        def fun(z, Rb=Rb):
            uu = u.copy()
            uu[idx] = z[x.size:]
            s = Rb.evaluate(z[:x.size], uu)
            r = np.r_[s.next - z[:x.size], z[k_pin] - v_pin]
            J = np.zeros((x.size + 1, z.size))
            J[:x.size, :x.size] = s.A - np.eye(x.size)
            J[:x.size, x.size:] = s.B[:, idx]
            J[x.size, k_pin] = 1.0
            return r, J, s

        try:
            res = gauss_newton(fun, z0, tol=tol, maxiter=12, scale=scale)
        except NoConvergenceError as exc:
            db /= 2
            if db < min_step:
                raise NoConvergenceError(f"damping homotopy stopped at b = {b:.4g} N s/m (target {target:g}): "
                                         f"{exc}", exc.iterations, exc.residuals, exc.last) from exc
            continue
        prev = (b, np.r_[x, u[idx]])
        x, b = res.z[:x.size].copy(), bt
        u[idx] = res.z[x.size:]
        s = res.data
        cycle = LimitCycle(case=_case(Rb, u), state=s.state.copy(), inputs=u.copy(), residual=res.residual,
                           iterations=res.iterations, evaluations=res.evaluations, history=res.history, stride=s,
                           stability=_report(Rb, s, _case(Rb, u)), damping=bt)
        if on_step is not None:
            on_step(bt, cycle)
        if res.iterations <= 3:
            db *= 1.5
    if cycle is None:   # target b = 0: the start itself
        return limit_cycle(R, u, x, tol=tol)
    return limit_cycle(R, cycle.inputs, cycle.state, tol=tol)


def input_family(R: ControlledMap, cycle: LimitCycle, names, offsets, *, tol: float = 1e-10):
    """Continue ``cycle`` in controller inputs: u(Δ) = u* + Δ on each input in ``names``.

    ``names``: one input name or several (e.g. both torques, moved together); ``offsets``: the
    values of Δ in order (SI: N m, rad). Natural-parameter continuation: at each Δ, Newton on the
    four states (:func:`limit_cycle`) from the secant extrapolation of the last two cycles.
    Returns a list of (Δ, LimitCycle or the exception that ended the family); it stops at the
    first failure.
    """
    names = (names,) if isinstance(names, str) else tuple(names)
    idx = _free_index(R, names)
    out = []
    pts = [(0.0, cycle.state)]
    for d in offsets:
        d = float(d)
        u = cycle.inputs.copy()
        u[idx] += d
        if len(pts) >= 2 and pts[-1][0] != pts[-2][0]:
            (a0, x0), (a1, x1) = pts[-2], pts[-1]
            guess = x1 + (x1 - x0) * (d - a1) / (a1 - a0)
        else:
            guess = pts[-1][1]
        try:
            c = limit_cycle(R, u, guess, tol=tol)
        except (NoConvergenceError, StrideError, ValueError) as exc:
            out.append((d, exc))
            break
        out.append((d, c))
        pts.append((d, c.state))
    return out
