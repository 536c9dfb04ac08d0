"""The ``robot_basin`` task: a basin of attraction of a limit cycle of the controlled robot.

The robot's counterpart of the ``basin`` task (:mod:`stridemap.sweeps.tasks.basin`), through the same
cell function :func:`stridemap.control.basin.run_cell` on the controlled robot's map
(:class:`~stridemap.control.basin.BasinSpec` with ``stride_map`` = the cell's
:class:`~stridemap.sweeps.tasks.robotmap.RobotMapSpec`). The ``[target]`` table gives the robot and the
Newton guess of its cycle, every key optional (defaults: the default preset
:data:`stridemap.robot.presets.DEFAULT`): the apex states (the guess), the controller inputs and
drive fields of the ``robot_cycle`` task (:mod:`stridemap.sweeps.tasks.robot`); the damping ``b`` is
a ``[params]`` key. The cycle x* = P(x*, u*) is solved once per worker process
(:func:`stridemap.robot.limitcycle.limit_cycle`; with ``solve_target = false`` the target apex is
taken as x*). ``[axes]``: exactly two apex states; the other states stay at x* (a damped, forced map
has no energy level). ``controller``: ``fixed`` (the cycle's constant controller u*) or ``lqr``
(:func:`stridemap.control.linear.lqr` on the robot's map at the cycle, with the inputs
``lqr_inputs`` = ``touchdown`` | ``torque`` | ``both`` and the diagonals ``q`` (4 states) and ``r``
(one per designed input); defaults: 1 cm, 0.02 rad, 5 cm/s, 0.2 rad/s and 5°, 5 N m by Bryson's
rule). Every cell iterates the closed loop from its start apex for at most ``max_strides``,
converged at the relative bound ``converge_tol``, and stores ``outcome``, ``strides`` and ``start``
as the ``basin`` task does.

Example
-------
>>> from stridemap.sweeps.tasks import get_task
>>> t = get_task("robot_basin")
>>> t.inputs("scout2"), "torque_offset" in t.target_names("scout2")
(('y', 'theta', 'xdot', 'thetadot'), True)
"""
from __future__ import annotations

import math

import numpy as np

from ...core.model import get_model
from .basin import designed_once
from .base import LABEL_LEN, Cell, Option, SweepTask
from .robot import controller_names, robot_angle_names, robot_setting
from ...robot.presets import preset_for
from .robotmap import DRIVE_NAMES, robot_map

__all__ = ["RobotBasinTask", "robot_basin_spec", "LQR_INPUTS", "DEFAULT_SCALES"]

#: The inputs an LQR design of the robot basin may use.
LQR_INPUTS = {"touchdown": ("touchdown_angle",), "torque": ("torque",), "both": ("touchdown_angle", "torque")}
#: Bryson's-rule scales of the default LQR weights: per apex state (y, θ, ẋ, θ̇) and per input kind.
DEFAULT_SCALES = {"state": (0.01, 0.02, 0.05, 0.2), "touchdown_angle": math.radians(5.0), "torque": 5.0}


def robot_basin_spec(spec):
    """The :class:`~stridemap.control.basin.BasinSpec` of a robot basin sweep: the robot of ``[target]``
    and ``[params]``, its limit cycle (Newton from the target apex with ``solve_target``), the
    controller of the options designed there, the two axes and the convergence settings."""
    from ...control import lqr
    from ...control.basin import BasinSpec
    from ...robot.limitcycle import limit_cycle
    if spec.task != "robot_basin":
        raise ValueError(f"robot_basin_spec needs a robot_basin spec, got task {spec.task!r}")
    target = dict(spec.target)
    setting = robot_setting(spec, spec.cell_params(()), target)
    R = robot_map(setting.map_spec)
    m = R.model
    x = np.array([target.get(n, v) for n, v in zip(m.state_names, preset_for(m).start)], float)
    u = setting.u
    if spec.option("solve_target"):
        c = limit_cycle(R, u, x, maxiter=spec.option("maxiter"))
        x = c.state
    ctrl = None
    if spec.option("controller") == "lqr":
        kinds = LQR_INPUTS[spec.option("lqr_inputs")]
        names = [n for k in kinds for n in R.input_names if n.endswith("_" + k)]
        q, r = spec.option("q"), spec.option("r")
        Q = np.diag(q) if q is not None else np.diag(1 / np.asarray(DEFAULT_SCALES["state"]) ** 2)
        if r is not None:
            Rw = np.diag(r)
        else:
            Rw = np.diag([1 / DEFAULT_SCALES[next(k for k in kinds if n.endswith(k))] ** 2 for n in names])
        ctrl = lqr(R, x, u, Q=Q, R=Rw, inputs=tuple(names))
    return BasinSpec(spec.model, setting.map_spec.params, tuple(x), tuple(u), axes=tuple(a.name for a in spec.axes),
                     controller=ctrl, max_strides=spec.option("max_strides"), tol=spec.option("converge_tol"),
                     stride_map=setting.map_spec)


class RobotBasinTask(SweepTask):
    """A basin of attraction of a robot limit cycle on a slice of two apex states."""

    name = "robot_basin"
    chunk_cells = 8
    options = {"controller": Option("fixed", "choice", ("fixed", "lqr")),
               "lqr_inputs": Option("both", "choice", tuple(LQR_INPUTS)), "q": Option(None, "numbers"),
               "r": Option(None, "numbers"), "max_strides": Option(30, "count"), "converge_tol": Option(1e-6),
               "solve_target": Option(True, "flag"), "compiled": Option(True, "flag")}
    target = "the robot and the guess of its limit cycle"
    tallies = {"outcomes": "outcome"}

    def inputs(self, model_name):
        """The apex states (the two axes; the others stay at the cycle's)."""
        m = get_model(model_name)
        if "b" not in m.params_type.names():
            raise ValueError(f"task 'robot_basin' needs a template with leg damping b; {model_name!r} has none")
        return tuple(m.state_names)

    def target_names(self, model_name):
        return tuple(get_model(model_name).state_names) + controller_names(model_name) + DRIVE_NAMES

    def angle_inputs(self, model_name):
        """The target keys given in degrees with ``_deg``: touchdown angles and sweep limits."""
        return robot_angle_names(model_name)

    def check_fields(self, spec, where):
        """Two apex-state axes, no [fixed], LQR options only with ``controller = "lqr"``."""
        m = get_model(spec.model)
        if spec.fixed:
            raise where.at("task 'robot_basin' takes no [fixed]: the states off the axes stay at the cycle's",
                           where.of("fixed"))
        if len(spec.axes) != 2 or any(a.kind != "input" for a in spec.axes):
            raise where.at(f"task 'robot_basin' needs exactly two axes over apex states ({', '.join(m.state_names)}), "
                           f"got {[a.name for a in spec.axes]} (parameters go in [params], the robot in [target])",
                           where.of("axes") or where.of("task"))
        opts = dict(spec.options)
        if opts["controller"] != "lqr" and (opts["q"] is not None or opts["r"] is not None):
            raise where.at("q and r are the LQR weights: only for controller = 'lqr'", where.of("options"))
        if opts["q"] is not None and len(opts["q"]) != len(m.state_names):
            raise where.at(f"q must have {len(m.state_names)} values (one per apex state)", where.of("options", "q"))
        nd = len(LQR_INPUTS[opts["lqr_inputs"]]) * m.nlegs
        if opts["r"] is not None and len(opts["r"]) != nd:
            raise where.at(f"r must have {nd} values (one per designed input)", where.of("options", "r"))
        if any(v < 0 for v in opts["q"] or ()) or any(v <= 0 for v in opts["r"] or ()):
            raise where.at("q must be >= 0 and r > 0", where.of("options"))
        if not 1 <= opts["max_strides"] <= 10000:
            raise where.at("max_strides must be in [1, 10000]", where.of("options", "max_strides"))
        if not 0 < opts["converge_tol"] < 1:
            raise where.at("converge_tol must be a relative bound in (0, 1)", where.of("options", "converge_tol"))

    def variables(self, spec):
        from .basin import BasinTask
        return BasinTask().variables(spec)

    def compute(self, cell: Cell) -> dict:
        from ...control.basin import BasinCell, run_cell
        bs = designed_once(cell.spec, robot_basin_spec)
        i = cell.inputs
        r = run_cell(bs, BasinCell(int(cell.index[0]), int(cell.index[1]), i[bs.axes[0]], i[bs.axes[1]]))
        rec = {"outcome": r.outcome[:LABEL_LEN], "strides": r.strides}
        if r.start is not None:
            rec["start"] = r.start
        return rec
