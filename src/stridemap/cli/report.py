"""Strides and fixed points as the commands print them: JSON values (SI units, radians) and the
angle lists of the text output (degrees).

The shapes of the JSON schema (:data:`~stridemap.cli.output.SCHEMA_VERSION`) are made here, one
function each: a state is {state name: value} (:func:`state_dict`), the map inputs are {input
name: value} with the model's input names (:func:`input_dict`), a per-leg quantity is {leg name:
value} (:func:`leg_dict`; an unnamed single leg is ``leg``), eigenvalues are [re, im] pairs
(:func:`eigenvalue_pairs`), a matrix is a list of rows (:func:`as_list`).

Example
-------
>>> import math
>>> degree_list([math.radians(16), None])
'16.000000, —'
>>> as_list([[1, 2], [3, 4]])
[[1.0, 2.0], [3.0, 4.0]]
>>> eigenvalue_pairs([0.5 + 0.25j, 1])
[[0.5, 0.25], [1.0, 0.0]]
>>> from stridemap.core.model import get_model
>>> input_dict(get_model("scout2"), [0.28, 0.21])
{'back_touchdown_angle': 0.28, 'front_touchdown_angle': 0.21}
>>> leg_dict(get_model("slip"), [-0.45])
{'leg': -0.45}
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["as_list", "state_dict", "input_dict", "leg_names", "leg_dict", "eigenvalue_pairs", "liftoff_angles",
           "massive_json",
           "degree_list", "fixed_point_json"]


def as_list(a) -> list:
    """An array (any shape) as nested lists of floats, for JSON."""
    return np.asarray(a, float).tolist()


def state_dict(model, x) -> dict:
    """The state ``x`` keyed by the model's state names."""
    return {n: float(v) for n, v in zip(model.state_names, x)}


def input_dict(model, u) -> dict:
    """The map inputs ``u`` (touchdown angles [rad]) keyed by the model's input names
    (``stridemap models`` lists them)."""
    return {n: float(v) for n, v in zip(model.input_names, u)}


def leg_names(model) -> list[str]:
    """The model's leg names, ``leg`` for an unnamed single leg: the keys of :func:`leg_dict`."""
    return [n or "leg" for n in model.gait.legs]


def leg_dict(model, values) -> dict:
    """One value per leg keyed by :func:`leg_names` (a float, or None where the leg has none)."""
    return {leg: None if v is None else float(v) for leg, v in zip(leg_names(model), values)}


def eigenvalue_pairs(values) -> list:
    """Complex numbers as [re, im] pairs of floats."""
    return [[float(complex(z).real), float(complex(z).imag)] for z in values]


def liftoff_angles(model, stride) -> list:
    """Each leg's lift-off angle [rad], or None for a leg that did not lift off in the stride (a
    general stride: the stance leg at the section that is still in stance at its end)."""
    counts = stride.event_counts
    return [None if (counts is not None and counts.get(model.gait.event_name(i, "liftoff"), 1) == 0) or v != v
            else float(v) for i, v in enumerate(stride.liftoff)]   # (v != v: NaN, not recorded: massive legs)


def degree_list(values) -> str:
    """Angles [rad] in degrees for the text output; ``—`` for a missing one."""
    return ", ".join("—" if v is None else f"{math.degrees(v):.6f}" for v in values)


def fixed_point_json(model, fp, wall=None) -> dict:
    """A fixed point as JSON: the state by name, the touchdown angles by input name, the lift-off
    angles by leg, the energy of the start and of the next section state [J], the stride's
    sequence and event times, the eigenvalues of A (all, and on the energy level), the spectral
    radius and verdict, A and B; ``params`` is None (the caller gives it); ``wall_time`` when
    ``wall`` is given."""
    st = fp.stability
    out = {
        "model": model.name, "params": None, "scheme": fp.scheme, "converged": True,
        "iterations": fp.iterations, "residual": fp.residual, "full_residual": fp.full_residual,
        "evaluations": fp.evaluations,
        "state": state_dict(model, fp.state),
        "touchdown": input_dict(model, fp.inputs if model.massive else fp.touchdown),
        "liftoff": leg_dict(model, liftoff_angles(model, fp.stride)),
        "energy": fp.energy, "energy_next": fp.stride.energy_end, "stride_time": fp.stride.stride_time,
        "x_advance": fp.stride.x_advance, "sequence": list(fp.stride.sequence), "sequence_label": fp.stride.label,
        "event_times": fp.stride.event_times,
        "eigenvalues": eigenvalue_pairs(st.eigenvalues),
        "eigenvalues_energy_level": eigenvalue_pairs(st.eigenvalues_energy_level),
        "spectral_radius": st.spectral_radius, "stable": st.stable, "verdict": st.verdict,
        "A": as_list(fp.stride.A), "B": as_list(fp.stride.B),
    }
    if model.massive:
        out.update(massive_json(model, fp.stride))
    if wall is not None:
        out["wall_time"] = wall
    return out


def massive_json(model, stride) -> dict:
    """What a stride of a template with massive legs adds to the JSON: the leg angle at touchdown
    (a result) by leg, and the flows [J] (hip work, damper loss, each impact's loss) by name."""
    return {"touchdown_angle": leg_dict(model, [float(v) for v in stride.touchdown]),
            "flows": {k: float(v) for k, v in stride.flows.items()}}
