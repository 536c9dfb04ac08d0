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

__all__ = ["RobotPreset", "SCOUT2", "SCOUT2_REPLICA", "DEFAULT", "PRESETS", "preset_for"]


@dataclass(frozen=True)
class RobotPreset:
    """The defaults of a controlled robot.

    model: the registered template name; touchdown_deg, torque, sweep_limit_deg: the bounding
    controller's touchdown angle [deg], backward sweep torque [N m] and sweep limit [deg], one per
    leg; sweep_reference: ``"body"`` or ``"ground"``; start: the start apex state (SI, rad, in the
    template's state order); damping: the leg damping b [N s/m per virtual leg]; params: other
    template parameters the preset changes from the template's defaults, ``((name, value), ...)``
    in the template's units (a robot configuration's ``[params]`` and a robot sweep's parameters
    default to them).
    """

    model: str
    touchdown_deg: tuple
    torque: tuple
    sweep_limit_deg: tuple
    sweep_reference: str
    start: tuple
    damping: float
    params: tuple = ()

    @property
    def controller(self) -> dict:
        """The controller settings as the ``[controller]`` table of a configuration file reads them."""
        return {"touchdown_deg": self.touchdown_deg, "torque": self.torque, "sweep_limit_deg": self.sweep_limit_deg,
                "sweep_reference": self.sweep_reference}


#: The Scout II robot (docs/robot.md): a stable limit cycle at b = 90 N s/m, 1.36 m/s.
SCOUT2 = RobotPreset(model="scout2", touchdown_deg=(25.065, 23.728), torque=(27.0, 29.3),
                     sweep_limit_deg=(-5.0, -5.0), sweep_reference="body",
                     start=(0.3501, 0.02557, 1.4, -0.2003), damping=90.0)

#: The Scout II Working Model replica (docs/replica.md): legs with 0.4 of Table 2.3's mass and
#: inertia (mu = mf = 0.4 x 0.97 kg, Iu = If = 0.4 x 0.007231 kg m^2 per virtual leg), the flight
#: servo at 8 Hz with a damping ratio of 0.7 for that leg (kp = I_hip ω², kd = 2 ζ I_hip ω,
#: I_hip = 0.4 x 0.0724 kg m^2), b = 90 N s/m and the Scout II preset's controller: a stable limit
#: cycle (ρ = 0.56) at an apex speed of 1.14 m/s reached from the massless robot's by a homotopy in
#: the leg mass, with the flight servo through the drive (Newton from the cycle with the servo
#: acting directly).
SCOUT2_REPLICA = RobotPreset(model="scout2_replica", touchdown_deg=SCOUT2.touchdown_deg, torque=SCOUT2.torque,
                             sweep_limit_deg=SCOUT2.sweep_limit_deg, sweep_reference="body",
                             start=(0.3558384513531549, 0.015295969349714562, 0.2645125906725895, 0.37510067804938324,
                                    1.1384118754755088, -0.4029239411634133, 6.116203116611454, 1.5985404476441023),
                             damping=90.0,
                             params=(("mu", 0.388), ("mf", 0.388), ("Iu", 0.002892487), ("If", 0.002892487),
                                     ("kp", 73.1704386929618), ("kd", 2.0379514760827866)))

#: The preset used when none is named.
DEFAULT = SCOUT2

#: The presets by model name: what a robot sweep on that model starts from (its seed cycle).
PRESETS: dict = {p.model: p for p in (SCOUT2, SCOUT2_REPLICA)}


def preset_for(model) -> RobotPreset:
    """The robot preset of ``model`` (a name or :class:`~stridemap.core.model.Model`): its own
    (:data:`PRESETS`), else :data:`DEFAULT` where that fits the model (the same section state
    size and number of legs), else a ValueError naming the presets.

    >>> preset_for("scout2") is SCOUT2
    True
    """
    from ..core.model import get_model
    m = get_model(model)
    if m.name in PRESETS:
        return PRESETS[m.name]
    if len(DEFAULT.start) == len(m.state_names) and len(DEFAULT.torque) == m.nlegs:
        return DEFAULT
    raise ValueError(f"model {m.name!r} has no robot preset (a controller, start apex and damping to start "
                     f"from; presets: {', '.join(sorted(PRESETS))}): add one to stridemap.robot.presets.PRESETS")
