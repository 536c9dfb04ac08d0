"""The controlled Scout II robot: the bounding controller (Section 1.4), the drive (Section 2.6),
the controlled return map, its limit cycles and its configuration files.
"""
from .config import RobotConfig
from .controlled import ControlledMap, RobotStride
from .controller import BoundingController
from .drive import DriveParams
from .limitcycle import LimitCycle, limit_cycle

__all__ = ["BoundingController", "DriveParams", "ControlledMap", "RobotStride", "LimitCycle", "limit_cycle",
           "RobotConfig"]
