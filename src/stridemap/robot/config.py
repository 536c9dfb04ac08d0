"""The controlled robot's configuration: controller, drive, leg damping and start apex, from TOML.

A configuration file (``stridemap simulate MODEL --config FILE.toml``, ``stridemap solve MODEL
--robot --config FILE.toml``) has up to four tables, every key optional (defaults below)::

    [params]                       # model parameters (SI); the robot's damping per virtual leg
    b = 90.0
    [drive]                        # any field of stridemap.robot.drive.DriveParams (SI)
    R_in = 0.15
    [controller]                   # stridemap.robot.controller.BoundingController, one value per leg
    touchdown_deg = [25.065, 23.728]
    torque = [27.0, 29.3]          # N m, the backward sweep torque
    sweep_limit_deg = [-5.0, -5.0]
    sweep_reference = "body"
    [start]
    state = [0.3501, 0.02557, 1.4, -0.2003]      # apex y, theta, xdot, thetadot (SI, rad)

Every value is validated where it is read: an error names the file, the table and key and
the parameter's own message (``[drive] R_in: drive parameter 'R_in' must be >= 0, got -0.1``);
unknown tables or keys are refused. The defaults are those of a robot preset
(:mod:`stridemap.robot.presets`; :data:`~stridemap.robot.presets.DEFAULT` is the Scout II robot,
a limit cycle at b = 90 N s/m found by :func:`stridemap.robot.limitcycle.damping_homotopy`,
docs/robot.md).

Example
-------
>>> from stridemap.robot.config import RobotConfig, from_toml_text
>>> cfg = from_toml_text('[controller]\\ntorque = [20.0, 20.0]\\n[params]\\nb = 45.0')
>>> cfg.controller.torque, cfg.params["b"]
((20.0, 20.0), 45.0)
>>> from_toml_text('[drive]\\nR_in = -0.1')
Traceback (most recent call last):
...
ValueError: config [drive] R_in: drive parameter 'R_in' must be >= 0, got -0.1
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field

from .controller import BoundingController
from .drive import DriveParams
from .presets import DEFAULT, PRESETS, RobotPreset

__all__ = ["RobotConfig", "DEFAULT_CONTROLLER", "DEFAULT_START", "DEFAULT_DAMPING", "load", "from_toml_text",
           "build"]

#: Default controller (degrees, N m): the default preset's (a stable limit cycle, docs/robot.md).
DEFAULT_CONTROLLER = DEFAULT.controller
#: Default start apex (y, θ, ẋ, θ̇) near that cycle [SI, rad]: the default preset's.
DEFAULT_START = DEFAULT.start
#: Default leg damping of the robot [N s/m per virtual leg]: the default preset's (Table 2.3, docs/conventions.md,
#: "Stiffness and damping").
DEFAULT_DAMPING = DEFAULT.damping

_CONTROLLER_KEYS = ("touchdown_deg", "torque", "sweep_limit_deg", "sweep_reference")


@dataclass(frozen=True)
class RobotConfig:
    """A validated robot configuration.

    params: model-parameter overrides (dict, SI; ``b`` defaults to :data:`DEFAULT_DAMPING`);
    drive: :class:`~stridemap.robot.drive.DriveParams`; controller: :class:`~stridemap.robot.controller.BoundingController`
    (validated against the drive); start: apex state (tuple, SI/rad).
    """

    params: dict
    drive: DriveParams
    controller: BoundingController
    start: tuple = field(default=DEFAULT_START)


def _where(src, table, key):
    return f"{src}[{table}] {key}" if key else f"{src}[{table}]"


def _num(src, table, key, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"{_where(src, table, key)} must be a finite number, got {v!r}")
    return float(v)


def _pair(src, table, key, v, n):
    if not isinstance(v, list) or len(v) != n:
        raise ValueError(f"{_where(src, table, key)} must be a list of {n} numbers (one per leg), got {v!r}")
    return tuple(_num(src, table, key, x) for x in v)


def _preset_models() -> str:
    return ", ".join(repr(n) for n in sorted(PRESETS))


def build(data: dict, *, source: str = "config ", legs=("back", "front"), nstate: int = 4,
          overrides: dict | None = None, params_type=None, preset: RobotPreset | None = DEFAULT) -> RobotConfig:
    """A :class:`RobotConfig` from parsed TOML ``data`` with command-line ``overrides``, on the
    defaults of ``preset`` (:class:`~stridemap.robot.presets.RobotPreset`: damping, controller, start).
    With ``preset=None`` (a model no preset is for) there are no defaults: the controller's
    touchdown angles, torques and sweep limits and the start apex must be given.

    ``params_type`` (the model's parameter dataclass), if given, validates ``[params]`` in full;
    the damping ``b`` >= 0 is checked in any case.

    ``overrides`` may hold ``params`` (dict), ``drive`` (dict), ``controller`` (dict with the
    controller keys) and ``start`` (sequence); they replace the file's values key by key.
    """
    src = source
    ov = overrides or {}
    unknown = set(data) - {"params", "drive", "controller", "start"}
    if unknown:
        raise ValueError(f"{src}unknown table(s) {sorted(unknown)}: use [params], [drive], [controller], [start]")
    for t in data:
        if not isinstance(data[t], dict):
            raise ValueError(f"{src}{t} must be a table ([{t}]), got {data[t]!r}")
    n = len(legs)
    params = {} if preset is None else {"b": preset.damping, **dict(preset.params)}
    for k, v in {**data.get("params", {}), **ov.get("params", {})}.items():
        params[k] = _num(src, "params", k, v)
    if params.get("b", 0.0) < 0:
        raise ValueError(f"{_where(src, 'params', 'b')}: damping 'b' must be >= 0 N s/m per virtual leg, "
                         f"got {params['b']}")
    if params_type is not None:
        try:
            params_type().replace(**params)
        except ValueError as exc:
            key = next((k for k in params if f"'{k}'" in str(exc)), "")
            raise ValueError(f"{_where(src, 'params', key)}: {exc}") from None
    drive_kw = {**data.get("drive", {}), **ov.get("drive", {})}
    names = {f.name: f for f in dataclasses.fields(DriveParams)}
    for k, v in drive_kw.items():
        if k not in names:
            raise ValueError(f"{_where(src, 'drive', k)}: unknown drive parameter; valid: {', '.join(names)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{_where(src, 'drive', k)} must be a number, got {v!r}")
    try:
        drive = DriveParams(**drive_kw)
    except (TypeError, ValueError) as exc:
        key = next((k for k in drive_kw if f"'{k}'" in str(exc)), "")
        raise ValueError(f"{_where(src, 'drive', key)}: {exc}") from None
    ctrl = {"sweep_reference": "body"} if preset is None else dict(preset.controller)
    file_ctrl = data.get("controller", {})
    for k in file_ctrl:
        if k not in _CONTROLLER_KEYS:
            raise ValueError(f"{_where(src, 'controller', k)}: unknown controller key; valid: {', '.join(_CONTROLLER_KEYS)}")
    ctrl.update(file_ctrl)
    ctrl.update(ov.get("controller", {}))
    vals = {}
    for k in ("touchdown_deg", "torque", "sweep_limit_deg"):
        if k not in ctrl:
            raise ValueError(f"{_where(src, 'controller', k)} is required: the robot presets' defaults are for "
                             f"{_preset_models()} only (give [controller] {k} in the configuration file, or "
                             f"--{k.replace('_', '-')} on the command line)")
        v = ctrl[k]
        vals[k] = _pair(src, "controller", k, list(v), n)
    ref = ctrl["sweep_reference"]
    if ref not in ("body", "ground"):
        raise ValueError(f"{_where(src, 'controller', 'sweep_reference')} must be \"body\" or \"ground\", got {ref!r}")
    keymap = {"touchdown": "touchdown_deg", "torque": "torque", "sweep_limit": "sweep_limit_deg"}
    try:
        controller = BoundingController(touchdown=tuple(math.radians(v) for v in vals["touchdown_deg"]),
                                        torque=vals["torque"],
                                        sweep_limit=tuple(math.radians(v) for v in vals["sweep_limit_deg"]),
                                        drive=drive, sweep_reference=ref, legs=tuple(legs))
    except ValueError as exc:
        msg = str(exc)
        key = next((keymap[k] for k in ("sweep_limit", "touchdown", "torque") if f"'{k}[" in msg), "")
        raise ValueError(f"{_where(src, 'controller', key)}: {msg}") from None
    start = ov.get("start", data.get("start", {}).get("state", None if preset is None else preset.start))
    if start is None:
        raise ValueError(f"{_where(src, 'start', 'state')} is required: the robot presets' defaults are for "
                         f"{_preset_models()} only (give [start] state in the configuration file, or --state on "
                         f"the command line)")
    extra = set(data.get("start", {})) - {"state"}
    if extra:
        raise ValueError(f"{_where(src, 'start', sorted(extra)[0])}: unknown key; [start] has only 'state'")
    if not isinstance(start, (list, tuple)) or len(start) != nstate:
        raise ValueError(f"{_where(src, 'start', 'state')} must be a list of {nstate} numbers, got {start!r}")
    start = tuple(_num(src, "start", "state", v) for v in start)
    if start[0] <= 0:
        raise ValueError(f"{_where(src, 'start', 'state')}: apex height y must be > 0 m, got {start[0]}")
    return RobotConfig(params=params, drive=drive, controller=controller, start=start)


def from_toml_text(text: str, *, source: str = "config ", **kw) -> RobotConfig:
    """:func:`build` from TOML text (errors name ``source``)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}is not valid TOML: {exc}") from None
    return build(data, source=source, **kw)


def load(path, **kw) -> RobotConfig:
    """:func:`build` from a TOML file (errors name the file)."""
    try:
        with open(path, "rb") as fh:
            text = fh.read().decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read the config file {path}: {exc}") from None
    return from_toml_text(text, source=f"{path}: ", **kw)
