"""Robot presets: a controlled robot's defaults, named.

A :class:`RobotPreset` states what the controlled robot runs with when nothing else is given:
the template it is built on, the bounding controller's settings, the start apex and the leg
damping. :data:`SCOUT2` is the Scout II robot of docs/robot.md: a stable limit cycle at
b = 90 N s/m per virtual leg (the Scout II template's declared ``virtual_damping``, Table 2.3)
and 1.36 m/s, found by :func:`stridemap.robot.limitcycle.damping_homotopy`. :data:`DEFAULT` is
the preset :mod:`stridemap.robot.config` and :class:`~stridemap.robot.controlled.ControlledMap`
use.

Example
-------
>>> from stridemap.robot.presets import SCOUT2
>>> SCOUT2.model, SCOUT2.damping, SCOUT2.controller["torque"]
('scout2', 90.0, (27.0, 29.3))
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["RobotPreset", "SCOUT2", "DEFAULT"]


@dataclass(frozen=True)
class RobotPreset:
    """The defaults of a controlled robot.

    model: the registered template name; touchdown_deg, torque, sweep_limit_deg: the bounding
    controller's touchdown angle [deg], backward sweep torque [N m] and sweep limit [deg], one per
    leg; sweep_reference: ``"body"`` or ``"ground"``; start: the start apex state (SI, rad, in the
    template's state order); damping: the leg damping b [N s/m per virtual leg].
    """

    model: str
    touchdown_deg: tuple
    torque: tuple
    sweep_limit_deg: tuple
    sweep_reference: str
    start: tuple
    damping: float

    @property
    def controller(self) -> dict:
        """The controller settings as the ``[controller]`` table of a configuration file reads them."""
        return {"touchdown_deg": self.touchdown_deg, "torque": self.torque, "sweep_limit_deg": self.sweep_limit_deg,
                "sweep_reference": self.sweep_reference}


#: The Scout II robot (docs/robot.md): a stable limit cycle at b = 90 N s/m, 1.36 m/s.
SCOUT2 = RobotPreset(model="scout2", touchdown_deg=(25.065, 23.728), torque=(27.0, 29.3),
                     sweep_limit_deg=(-5.0, -5.0), sweep_reference="body",
                     start=(0.3501, 0.02557, 1.4, -0.2003), damping=90.0)

#: The preset used when none is named.
DEFAULT = SCOUT2
