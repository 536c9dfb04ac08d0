"""Which fixed-point scheme the options of ``solve`` and ``control`` choose, and the option
combinations refused because the scheme would ignore one of them.

The schemes (:mod:`stridemap.solvers.fixedpoint`):

* ``--neutral`` (one leg without pitch): the touchdown angle is solved from ``--apex-height`` and
  ``--speed`` alone;
* ``--touchdown-deg`` (fixed touchdown angles): the state is solved from ``--guess`` (for a model
  whose state starts ``y, xdot`` and only in ``solve``: from ``--apex-height --speed`` instead),
  on the family member ``--pin``;
* ``--apex-height --speed --pitch-rate-deg`` (the symmetric scheme, two legs on a pitching body):
  the touchdown angles are solved; it starts from the pronking limit and takes no ``--guess``.

An option the chosen scheme does not read is refused together with the option that chose it,
both named, never silently dropped (:func:`check_scheme_options`).

Example
-------
>>> import argparse
>>> from stridemap.core.model import get_model
>>> args = argparse.Namespace(touchdown_deg=[16, 12], apex_height=0.35, speed=1.0, pitch_rate_deg=120.0)
>>> check_scheme_options(args, get_model("scout2"))
Traceback (most recent call last):
...
stridemap.cli.parsing.UsageError: --touchdown-deg and --apex-height/--speed/--pitch-rate-deg cannot be given together: ...
"""
from __future__ import annotations

from .parsing import refuse_together

__all__ = ["TARGET_OPTIONS", "check_scheme_options"]

#: The options (argparse dests) of the symmetric scheme's target: apex height, speed, pitch rate.
TARGET_OPTIONS = ("apex_height", "speed", "pitch_rate_deg")


def check_scheme_options(args, model, *, target_as_guess: bool = False) -> None:
    """Refuse, naming both options, an option the scheme chosen by ``args`` would ignore.

    ``target_as_guess``: with fixed touchdown angles on a model without the symmetric scheme,
    ``--apex-height`` and ``--speed`` are the initial guess (``solve``), so they conflict with
    ``--guess`` instead of with ``--touchdown-deg``. Options ``args`` lacks count as not given.
    """
    if getattr(args, "neutral", False):
        refuse_together(args, "neutral", ["touchdown_deg"], "--neutral computes the touchdown angle")
        refuse_together(args, "neutral", ["pitch_rate_deg", "guess", "pin"],
                        "the neutral angle is solved from --apex-height and --speed alone")
        return
    if getattr(args, "touchdown_deg", None):
        if model.has_symmetric_scheme or not target_as_guess:
            refuse_together(args, "touchdown_deg", TARGET_OPTIONS,
                            "the touchdown angles are either fixed (--touchdown-deg with --guess or --pin) or "
                            "solved for the symmetric target (--apex-height --speed --pitch-rate-deg); give one")
        else:
            refuse_together(args, "touchdown_deg", ["pitch_rate_deg"],
                            f"{model.name} has no symmetric scheme (two legs on a pitching body)")
            refuse_together(args, "guess", ["apex_height", "speed"],
                            "both give the initial state of the fixed-touchdown search; give one")
        return
    if model.has_symmetric_scheme:
        refuse_together(args, "guess", TARGET_OPTIONS,
                        "the symmetric scheme starts from the pronking limit; --guess is for --touchdown-deg")
        refuse_together(args, "pin", TARGET_OPTIONS,
                        "the symmetric target fixes the family member; --pin is for --touchdown-deg")
