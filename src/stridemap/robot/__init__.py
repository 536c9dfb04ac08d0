"""The controlled Scout II robot: the bounding controller (Section 1.4), the drive (Section 2.6),
the controlled return map, its limit cycles and its configuration files.

Example
-------
>>> from stridemap.robot import BoundingController, DriveParams, RobotConfig
>>> from stridemap.robot.config import build
>>> cfg = build({})                  # the defaults: a limit cycle at b = 90 N s/m
>>> isinstance(cfg, RobotConfig), isinstance(cfg.controller, BoundingController), cfg.drive == DriveParams()
(True, True, True)
>>> cfg.params, cfg.controller.torque, cfg.start
({'b': 90.0}, (27.0, 29.3), (0.3501, 0.02557, 1.4, -0.2003))
"""
from .config import RobotConfig
from .controlled import ControlledMap, RobotStride
from .controller import BoundingController
from .drive import DriveParams
from .limitcycle import LimitCycle, limit_cycle

__all__ = ["BoundingController", "DriveParams", "ControlledMap", "RobotStride", "LimitCycle", "limit_cycle",
           "RobotConfig"]
