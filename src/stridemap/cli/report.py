"""Strides and fixed points as the commands print them: JSON values (SI units, radians) and the
angle lists of the text output (degrees).

Example
-------
>>> import math
>>> degree_list([math.radians(16), None])
'16.000000, —'
>>> as_list([[1, 2], [3, 4]])
[[1.0, 2.0], [3.0, 4.0]]
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["as_list", "state_dict", "liftoff_angles", "degree_list", "fixed_point_json"]


def as_list(a) -> list:
    """An array (any shape) as nested lists of floats, for JSON."""
    return np.asarray(a, float).tolist()


def state_dict(model, x) -> dict:
    """The state ``x`` keyed by the model's state names."""
    return {n: float(v) for n, v in zip(model.state_names, x)}


def _angles(model, u):
    """Angles keyed by leg name (``angle`` for an unnamed single leg); inputs shared by several
    legs are keyed by the input's name."""
    if len(u) != model.nlegs:
        return {n: float(v) for n, v in zip(model.input_names, u)}
    return {(leg or "angle"): float(v) for leg, v in zip(model.gait.legs, u)}


def liftoff_angles(model, stride) -> list:
    """Each leg's lift-off angle [rad], or None for a leg that did not lift off in the stride (a
    general stride: the stance leg at the section that is still in stance at its end)."""
    counts = stride.event_counts
    return [None if counts is not None and counts.get(model.gait.event_name(i, "liftoff"), 1) == 0
            else float(v) for i, v in enumerate(stride.liftoff)]


def degree_list(values) -> str:
    """Angles [rad] in degrees for the text output; ``—`` for a missing one."""
    return ", ".join("—" if v is None else f"{math.degrees(v):.6f}" for v in values)


def fixed_point_json(model, fp, wall=None) -> dict:
    """A fixed point as JSON: state, touchdown and lift-off angles by leg, energy, the stride's
    sequence and event times, the eigenvalues of A (all, and on the energy level), the spectral
    radius and verdict, A and B; ``params`` is None (the caller gives it); ``wall_time`` when
    ``wall`` is given."""
    st = fp.stability
    out = {
        "model": model.name, "params": None, "scheme": fp.scheme, "converged": True,
        "iterations": fp.iterations, "residual": fp.residual, "full_residual": fp.full_residual,
        "evaluations": fp.evaluations,
        "state": state_dict(model, fp.state), "touchdown": _angles(model, fp.touchdown),
        "liftoff": {(leg or "angle"): v for leg, v in zip(model.gait.legs, liftoff_angles(model, fp.stride))},
        "energy": fp.energy, "stride_time": fp.stride.stride_time,
        "x_advance": fp.stride.x_advance, "sequence": list(fp.stride.sequence), "sequence_label": fp.stride.label,
        "event_times": fp.stride.event_times,
        "eigenvalues": [[float(z.real), float(z.imag)] for z in st.eigenvalues],
        "eigenvalues_energy_level": [[float(z.real), float(z.imag)] for z in st.eigenvalues_energy_level],
        "spectral_radius": st.spectral_radius, "stable": st.stable, "verdict": st.verdict,
        "A": as_list(fp.stride.A), "B": as_list(fp.stride.B),
    }
    if wall is not None:
        out["wall_time"] = wall
    return out
