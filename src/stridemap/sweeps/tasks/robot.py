"""The ``robot_cycle`` task: a limit cycle of the controlled robot per cell, continued across the grid.

A cell is a setting of the controlled robot (:class:`~stridemap.robot.controlled.ControlledMap`, built
by :func:`stridemap.sweeps.tasks.robotmap.robot_map`): the bounding controller's inputs, the drive and
the leg damping. Its cell inputs (``[fixed]`` or ``[axes]``, all optional, the rest at the model's
robot preset, :func:`stridemap.robot.presets.preset_for`):

* controller inputs per leg — ``back_touchdown_angle``, ``front_touchdown_angle`` (rad, or ``_deg``),
  ``back_torque``, ``front_torque`` (N m), ``back_sweep_limit``, ``front_sweep_limit`` (rad, or
  ``_deg``); for both legs together the same value (``touchdown_angle``, ``torque``,
  ``sweep_limit``) or the same offset from the preset's (``touchdown_angle_offset``,
  ``torque_offset``, ``sweep_limit_offset``, the Δ of :func:`stridemap.robot.limitcycle.input_family`);
* drive parameters — any field of :class:`~stridemap.robot.drive.DriveParams` (``V_nom``, ``R_in``,
  ``i_max``, …; integer fields rounded);
* the leg damping ``b`` [N s/m per virtual leg] and every other template parameter are parameters
  (``[params]`` or a parameter axis), as in every sweep; ``b`` defaults to the preset's damping.

Each cell solves x* = P(x*, u) by Newton on the apex state with the exact A at the cell's fixed
controller (:func:`stridemap.robot.limitcycle.limit_cycle`) and stores the cycle's apex, controller,
all eigenvalues of A (an isolated cycle: none is removed; at b = 0 without torque the family case
removes the energy eigenvalue), spectral radius and verdict, average speed, stride time and advance,
hip work W_hip, damper loss W_damp and battery energy W_el per stride, the mechanical and electrical
specific resistance ε = P / (m g v) (P = W / t_s), each leg's sweep time, voltage-limited time and its
share of the sweep, the event-sequence label, the residual and the Newton counts.

**Continuation across the grid.** The guess of a cell comes from solved cells of its own chunk
(option ``guess = "neighbour"``, the default): the cells of a chunk are computed in C order, so the
previous cell along each axis (last axis first) has been tried; a solved one gives its apex state
as the guess, extrapolated along the axis (secant) when the cell before it is solved too, then
the plain neighbour. A cell with no solved neighbour — the first of a chunk, or one whose
neighbours all failed — is reached from the *seed*, the limit cycle of the model's preset
(:func:`~stridemap.sweeps.tasks.robotmap.seed_cycle`): its setting (controller, damping, drive) is
moved to the cell's in steps (``seed_steps``, halved on failure down to :data:`MIN_SEED_STEP` of the
way), Newton at each from the secant prediction of the last two. Only
cells of the same chunk are used, so a chunk's results do not depend on which worker computed which
other chunk, nor on a resume. ``guess = "fixed"`` is the baseline: every cell from the preset's start
apex directly, no continuation. ``guess_from`` records what gave the cell's cycle (``seed`` |
``neighbour:AXIS`` | ``fixed``).

**Status.** ``status`` = ``converged``; ``newton_failed`` — Newton at the cell's own setting ran and
did not converge from any guess (NoConvergenceError: the residual stalled or the iterations ran out;
``residual`` is the smallest reached); ``no_limit_cycle`` — no limit cycle found: every stride from
every guess failed (the robot falls or leaves the gait table: a StrideError) or the path from the
seed stopped short of the cell (the branch of cycles through the preset does not reach it). A
controller that the drive or the controller refuses (a torque beyond the drive's reach, a sweep
limit ahead of the touchdown angle) is the cell's error (ValueError), as a bad setting is in any task.

Example
-------
>>> from stridemap.sweeps.tasks import get_task
>>> t = get_task("robot_cycle")
>>> "torque_offset" in t.inputs("scout2"), "V_nom" in t.inputs("scout2"), t.options["guess"].choices
(True, True, ('neighbour', 'fixed'))
"""
from __future__ import annotations

import math

import numpy as np

from ...core.model import get_model
from ...errors import NoConvergenceError, StrideError
from .base import LABEL_LEN, Cell, Option, StoreVariable, SweepTask
from .records import eig_record, verdict
from ...robot.presets import preset_for
from .robotmap import DRIVE_NAMES, RobotMapSpec, preset_inputs, robot_map, seed_cycle

__all__ = ["RobotCycleTask", "CONTROLLER_KINDS", "STATUSES", "controller_names", "robot_angle_names", "robot_setting",
           "RobotSetting", "MIN_SEED_STEP", "SEED_MAXITER"]

#: The controller's inputs per leg (``<leg>_<kind>``) and for both legs (``<kind>``, ``<kind>_offset``).
CONTROLLER_KINDS = ("touchdown_angle", "torque", "sweep_limit")
#: The statuses of a cell (see the module docstring).
STATUSES = ("converged", "newton_failed", "no_limit_cycle")
#: The smallest step of the path from the seed, as a fraction of the way.
MIN_SEED_STEP = 1.0 / 16.0
#: Newton iterations at the intermediate settings of the path from the seed (at most the spec's maxiter).
SEED_MAXITER = 12

_ANGLE_KINDS = ("touchdown_angle", "sweep_limit")


def controller_names(model_name: str) -> tuple[str, ...]:
    """Every controller cell input of the robot tasks on a model: per leg, both legs, both-legs offsets."""
    legs = [n or "leg" for n in get_model(model_name).gait.legs]
    per_leg = tuple(f"{leg}_{k}" for k in CONTROLLER_KINDS for leg in legs)
    return per_leg + CONTROLLER_KINDS + tuple(f"{k}_offset" for k in CONTROLLER_KINDS)


def robot_angle_names(model_name: str) -> tuple[str, ...]:
    """The controller inputs that are angles (they take the ``_deg`` suffix in a spec)."""
    return tuple(n for n in controller_names(model_name) if any(k in n for k in _ANGLE_KINDS))


class RobotSetting:
    """A cell's robot: its map spec (:class:`~stridemap.sweeps.tasks.robotmap.RobotMapSpec`) and
    controller vector ``u`` (touchdown angles, torques, sweep limits)."""

    def __init__(self, map_spec: RobotMapSpec, u):
        self.map_spec = map_spec
        self.u = np.asarray(u, float)

    def vector(self) -> np.ndarray:
        """The numbers a path from the seed interpolates: u, then b, then the drive's fields."""
        d = self.map_spec.drive
        return np.r_[self.u, self.map_spec.params.b, [float(getattr(d, n)) for n in DRIVE_NAMES]]

    def at(self, v) -> "RobotSetting":
        """The setting of the interpolated vector ``v`` (:meth:`vector`'s layout)."""
        n = self.u.size
        drive = {name: v[n + 1 + k] for k, name in enumerate(DRIVE_NAMES)}
        ms = self.map_spec
        return RobotSetting(RobotMapSpec.of(model=ms.model, params=ms.params, b=v[n], drive=drive,
                                            sweep_reference=ms.sweep_reference, tol=ms.tol, compiled=ms.compiled),
                            v[:n])


def robot_setting(spec, params, inputs: dict) -> RobotSetting:
    """The :class:`RobotSetting` of a cell: its template ``params`` (damping included; a spec that does
    not set ``b`` has the preset's), the drive fields among ``inputs`` and the controller vector (preset
    values, replaced by the both-legs values, shifted by the offsets, replaced by the per-leg values)."""
    m = get_model(spec.model)
    if "b" not in {n for n, _ in spec.params} | {a.name for a in spec.axes}:
        params = params.replace(b=preset_for(m).damping)
    compiled = spec.option("compiled")
    ms = RobotMapSpec.of(model=spec.model, params=params, drive={n: inputs[n] for n in DRIVE_NAMES if n in inputs},
                         tol=spec.option("tol"), compiled=compiled)
    R = robot_map(ms)
    names = R.input_names
    u = preset_inputs(R)
    legs = [n or "leg" for n in m.gait.legs]
    for kind in CONTROLLER_KINDS:
        idx = [names.index(f"{leg}_{kind}") for leg in legs]
        if kind in inputs:
            u[idx] = inputs[kind]
        if f"{kind}_offset" in inputs:
            u[idx] += inputs[f"{kind}_offset"]
        for i, leg in zip(idx, legs):
            if f"{leg}_{kind}" in inputs:
                u[i] = inputs[f"{leg}_{kind}"]
    return RobotSetting(ms, u)


#: Per process: (spec digest, chunk origin) → {cell index: apex state of its cycle}; reset at the
#: chunk's first cell so that a recomputed chunk sees only its own cells of this pass.
_SOLVED: dict = {}


def _chunk_origin(spec, index):
    cs = spec.chunk_shape
    return tuple((i // c) * c for i, c in zip(index, cs))


class _Attempts:
    """The outcome of the tries at one cell: the first cycle, or the best failure."""

    def __init__(self):
        self.newton = None       # the NoConvergenceError with the smallest residual at the cell
        self.other = None        # the last other failure
        self.tries = 0

    def note(self, exc):
        """Keep a failure: a Newton that ran (NoConvergenceError with a residual) or another one (the
        guess's own stride failed: NoConvergenceError without iterations, StrideError, ValueError)."""
        if isinstance(exc, NoConvergenceError) and exc.residuals:
            last = exc.residuals[-1] if exc.residuals else math.inf
            best = self.newton.residuals[-1] if self.newton is not None and self.newton.residuals else math.inf
            if self.newton is None or last < best:
                self.newton = exc
        else:
            self.other = exc


def _newton(setting: RobotSetting, guess, maxiter: int):
    from ...robot.limitcycle import limit_cycle
    return limit_cycle(robot_map(setting.map_spec), setting.u, guess, maxiter=maxiter)


def _from_seed(setting: RobotSetting, steps: int, maxiter: int, att: _Attempts):
    """The cell's cycle reached from the seed cycle along the straight path of settings (see the
    module docstring); None if the path stops short (the failure noted in ``att``)."""
    seed = seed_cycle(setting.map_spec.tol, setting.map_spec.compiled, setting.map_spec.model)
    start = RobotSetting(RobotMapSpec.of(model=setting.map_spec.model, params=setting.map_spec.params,
                                         b=preset_for(setting.map_spec.model).damping, sweep_reference=setting.map_spec.sweep_reference,
                                         tol=setting.map_spec.tol, compiled=setting.map_spec.compiled), seed.inputs)
    v0, v1 = start.vector(), setting.vector()
    if np.array_equal(v0, v1):
        return seed
    t, dt = 0.0, 1.0 / steps
    pts = [(0.0, seed.state)]
    while t < 1.0:
        tn = min(1.0, t + dt)
        if len(pts) >= 2:
            (a0, x0), (a1, x1) = pts[-2], pts[-1]
            guess = x1 + (x1 - x0) * (tn - a1) / (a1 - a0)
        else:
            guess = pts[-1][1]
        att.tries += 1
        try:
            c = (_newton(setting, guess, maxiter) if tn == 1.0 else
                 _newton(start.at(v0 + tn * (v1 - v0)), guess, min(maxiter, SEED_MAXITER)))
        except (NoConvergenceError, StrideError, ValueError) as exc:
            if tn == 1.0:
                att.note(exc)
            dt /= 2
            if dt < MIN_SEED_STEP:
                if tn != 1.0:
                    att.other = exc
                return None
            continue
        pts.append((tn, c.state))
        t = tn
        dt *= 1.5
    return c


class RobotCycleTask(SweepTask):
    """A limit cycle of the controlled robot at the cell's controller, drive and damping."""

    name = "robot_cycle"
    chunk_cells = 16
    options = {"guess": Option("neighbour", "choice", ("neighbour", "fixed")), "seed_steps": Option(4, "count"),
               "compiled": Option(True, "flag")}
    tallies = {"verdicts": "verdict", "outcomes": "status"}

    def inputs(self, model_name):
        """Controller inputs (per leg, both legs, offsets) and drive fields, all optional."""
        m = get_model(model_name)
        if "b" not in m.params_type.names():
            raise ValueError(f"task 'robot_cycle' needs a template with leg damping b; {model_name!r} has none")
        return controller_names(model_name) + DRIVE_NAMES

    def angle_inputs(self, model_name):
        """The inputs given in degrees with ``_deg``: touchdown angles and sweep limits."""
        return robot_angle_names(model_name)

    def check_fields(self, spec, where):
        """Every input optional; a leg's input not set both per leg and for both legs."""
        given = {n: (where.of("fixed", n) or where.of("axes", n) or where.of("axes", n + "_deg")
                     or where.of("fixed", n + "_deg"))
                 for n in [k for k, _ in spec.fixed] + [a.name for a in spec.axes if a.kind == "input"]}
        legs = [n or "leg" for n in get_model(spec.model).gait.legs]
        for kind in CONTROLLER_KINDS:
            both = [n for n in (kind,) if n in given]
            leg = [f"{lg}_{kind}" for lg in legs if f"{lg}_{kind}" in given]
            if both and leg:
                raise where.at(f"{both[0]} sets every leg's {kind}: it cannot be given with {', '.join(leg)}",
                               given[leg[0]])
            if kind in given and f"{kind}_offset" in given:
                raise where.at(f"{kind} and {kind}_offset both set every leg's {kind}: keep one",
                               given[f"{kind}_offset"])

    def variables(self, spec):
        f8, i4, lab = np.dtype("f8"), np.dtype("i4"), np.dtype(f"<U{LABEL_LEN}")
        nan = np.nan
        V = StoreVariable
        return {
            "status": V((), lab, "", {"description": " | ".join(STATUSES)}),
            "guess_from": V((), lab, "", {"description": "seed | neighbour:AXIS | fixed"}),
            "apex": V(("state",), f8, nan, {"units": "SI (m, rad, m/s, rad/s)", "description": "apex x* of the cycle"}),
            "touchdown": V(("leg",), f8, nan, {"units": "rad"}),
            "torque": V(("leg",), f8, nan, {"units": "N m", "description": "commanded sweep torque"}),
            "sweep_limit": V(("leg",), f8, nan, {"units": "rad"}),
            "damping": V((), f8, nan, {"units": "N s/m", "description": "leg damping b per virtual leg"}),
            "speed": V((), f8, nan, {"units": "m/s", "description": "x_advance / stride_time"}),
            "stride_time": V((), f8, nan, {"units": "s"}),
            "x_advance": V((), f8, nan, {"units": "m"}),
            "hip_work": V((), f8, nan, {"units": "J", "description": "W_hip per stride"}),
            "damper_loss": V((), f8, nan, {"units": "J", "description": "W_damp per stride"}),
            "battery_energy": V((), f8, nan, {"units": "J", "description": "W_el per stride"}),
            "sr_mech": V((), f8, nan, {"description": "W_hip / (t_s m g v)"}),
            "sr_el": V((), f8, nan, {"description": "W_el / (t_s m g v)"}),
            "sweep_time": V(("leg",), f8, nan, {"units": "s"}),
            "limited_time": V(("leg",), f8, nan, {"units": "s", "description": "time voltage-limited"}),
            "limited_share": V(("leg",), f8, nan, {"description": "limited_time / sweep_time"}),
            "sequence": V((), lab, "", {"description": "event-sequence label ('' unnamed)"}),
            "eig_real": V(("eig",), f8, nan, {"description": "eigenvalues of A = dP/dx, real part"}),
            "eig_imag": V(("eig",), f8, nan, {"description": "eigenvalues of A, imaginary part"}),
            "spectral_radius": V((), f8, nan,
                                 {"description": "largest |eigenvalue| (family case: energy one removed)"}),
            "verdict": V((), lab, "", {"description": "stable | unstable | marginal"}),
            "residual": V((), f8, nan, {"description": "max |P(x) - x| (newton_failed: the smallest reached)"}),
            "iterations": V((), i4, -1, {}),
            "evaluations": V((), i4, -1, {"description": "map evaluations of the cell's last Newton"}),
            "attempts": V((), i4, -1, {"description": "Newton solves tried at the cell (seed path steps included)"}),
        }

    def _guesses(self, cell: Cell):
        """(label, apex guess) from solved earlier cells of the chunk, last axis first."""
        spec, idx = cell.spec, cell.index
        solved = _SOLVED.get((spec.digest(), _chunk_origin(spec, idx)), {})
        origin = _chunk_origin(spec, idx)
        out = []
        for k in reversed(range(len(idx))):
            if idx[k] - 1 < origin[k]:
                continue
            j1 = idx[:k] + (idx[k] - 1,) + idx[k + 1:]
            if j1 not in solved:
                continue
            x1 = solved[j1]
            j0 = idx[:k] + (idx[k] - 2,) + idx[k + 1:]
            ax = spec.axes[k]
            if idx[k] - 2 >= origin[k] and j0 in solved:
                v0, v1, v = ax.values[idx[k] - 2], ax.values[idx[k] - 1], ax.values[idx[k]]
                out.append((f"neighbour:{ax.name}", x1 + (x1 - solved[j0]) * (v - v1) / (v1 - v0)))
            out.append((f"neighbour:{ax.name}", x1))
        return out

    def compute(self, cell: Cell) -> dict:
        spec = cell.spec
        setting = robot_setting(spec, cell.map.params if cell.map is not None else spec.cell_params(cell.index),
                                cell.inputs)
        R = robot_map(setting.map_spec)
        R.controller(setting.u)                      # a refused controller is the cell's error
        key = (spec.digest(), _chunk_origin(spec, cell.index))
        if cell.index == key[1]:
            _SOLVED[key] = {}
            for k in [k for k in _SOLVED if k[0] == key[0] and k != key][:-4]:
                del _SOLVED[k]                       # keep the last few chunks of a spec
        solved = _SOLVED.setdefault(key, {})
        maxiter = spec.option("maxiter")
        att = _Attempts()
        cycle, source = None, ""
        if spec.option("guess") == "fixed":
            tries = [("fixed", np.asarray(preset_for(spec.model).start, float))]
        else:
            tries = self._guesses(cell)
        for label, guess in tries:
            att.tries += 1
            try:
                cycle, source = _newton(setting, guess, maxiter), label
                break
            except (NoConvergenceError, StrideError, ValueError) as exc:
                att.note(exc)
        if cycle is None and not tries:
            cycle = _from_seed(setting, spec.option("seed_steps"), maxiter, att)
            source = "seed"
        rec = {"attempts": att.tries, "damping": float(setting.map_spec.params.b)}
        nl = R.nu
        rec["touchdown"], rec["torque"], rec["sweep_limit"] = setting.u[:nl], setting.u[nl:2 * nl], setting.u[2 * nl:]
        if cycle is None:
            if att.newton is not None:
                rec["status"] = "newton_failed"
                if att.newton.residuals:
                    rec["residual"] = float(att.newton.residuals[-1])
            else:
                rec["status"] = "no_limit_cycle"
            return rec
        solved[cell.index] = cycle.state.copy()
        s, p = cycle.stride, setting.map_spec.params
        weight_speed = p.m * p.g * cycle.speed
        rec.update({
            "status": "converged", "guess_from": source[:LABEL_LEN], "apex": cycle.state, "speed": cycle.speed,
            "stride_time": s.stride_time, "x_advance": s.x_advance, "hip_work": s.hip_work,
            "damper_loss": s.damper_loss, "battery_energy": s.battery_energy,
            "sr_mech": cycle.mechanical_power / weight_speed, "sr_el": cycle.electrical_power / weight_speed,
            "sweep_time": s.sweep_time, "limited_time": s.limited_time,
            "limited_share": s.limited_time / np.maximum(s.sweep_time, 1e-300),
            "sequence": (s.label or "")[:LABEL_LEN], "spectral_radius": cycle.stability.spectral_radius,
            "verdict": verdict(cycle.stability), "residual": cycle.residual, "iterations": cycle.iterations,
            "evaluations": cycle.evaluations,
        })
        rec.update(eig_record("eig", cycle.stability.eigenvalues, len(cycle.state)))
        return rec
