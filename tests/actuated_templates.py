"""Templates that can take an actuation, for the generic tests of actuated maps: every registered
template whose legs each declare a hip torque (Scout II, the example monopod and damped SLIP),
or else the examples with a hip torque added here; each at a start apex and a touchdown angle
per leg."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from stridemap import available_models, get_model

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples" / "templates"


def capable(model) -> bool:
    """The legs are massless, each declares a hip torque and the stride is apex to apex."""
    return not model.massive and len(model.torque_names) == model.nlegs and not model.general


def _with_torque(src: str, name: str, symbols: tuple[str, str], leg: tuple[str, str], param: tuple[str, str]) -> str:
    for old, new in ((f'name="{name}"', f'name="{name}_hip"'), symbols, leg, param):
        assert src.count(old) == 1, old
        src = src.replace(old, new)
    return src


def write_templates(folder: Path) -> list[Path]:
    """The monopod and the damped SLIP of examples/templates with a hip torque ``tau`` on their leg."""
    mono = _with_torque((EXAMPLES / "monopod.py").read_text(), "monopod",
                        ('m, I, d, l0, k, b, g = sp.symbols("m I d l0 k b g")',
                         'm, I, d, l0, k, b, g, tau = sp.symbols("m I d l0 k b g tau")'),
                        ("damping=b, label=", "damping=b, torque=tau, label="),
                        ('Parameter(g, 9.81, "m/s^2", "positive", "gravitational acceleration"),',
                         'Parameter(g, 9.81, "m/s^2", "positive", "gravitational acceleration"),\n'
                         '            Parameter(tau, 0.0, "N m", "real", "hip torque in stance"),'))
    dslip = _with_torque((EXAMPLES / "damped_slip.py").read_text(), "damped_slip",
                         ('m, l0, k, c, g = sp.symbols("m l0 k c g")', 'm, l0, k, c, g, tau = sp.symbols("m l0 k c g tau")'),
                         ("damping=c,\n", "damping=c, torque=tau,\n"),
                         ('Parameter(g, 9.81, "m/s^2", "positive", "gravitational acceleration"),',
                          'Parameter(g, 9.81, "m/s^2", "positive", "gravitational acceleration"),\n'
                          '            Parameter(tau, 0.0, "N m", "real", "hip torque in stance"),'))
    paths = []
    for n, src in (("monopod_hip", mono), ("damped_slip_hip", dslip)):
        p = folder / f"{n}.py"
        p.write_text(src)
        paths.append(p)
    return paths


#: Per template name: (start apex, touchdown angle per leg [deg], damping parameter value).
POINTS = {
    "scout2": ((0.33, 0.0, 1.0, 1.5), (24.0, 10.0), 90.0),
    "monopod": ((1.1, 0.0, 4.5, 0.07), (22.0,), 150.0),
    "monopod_hip": ((1.1, 0.0, 4.5, 0.07), (22.0,), 150.0),
    "damped_slip": ((1.1, 6.0), (27.0,), 253.0),
    "damped_slip_hip": ((1.1, 6.0), (27.0,), 253.0),
}


def actuated_models(folder: Path) -> list:
    """Every registered template that can take an actuation, and those of :func:`write_templates`
    whose registered example (the monopod, the damped SLIP) cannot."""
    models = [m for m in (get_model(n) for n in available_models()) if capable(m)]
    names = {m.name for m in models}
    if not {"monopod", "damped_slip"} <= names:
        models += [m for m in (get_model(p) for p in write_templates(folder))
                   if m.name.removesuffix("_hip") not in names]
    return models


def point(model):
    """(start apex, touchdown angles [rad], damping) of ``model``: POINTS, or its declared example."""
    if model.name in POINTS:
        x, td, b = POINTS[model.name]
        return np.array(x, float), np.deg2rad(td), b
    x, u = model.example
    return x, u, 50.0
