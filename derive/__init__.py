"""Symbolic derivation layer of stridemap (sympy only; never imported at run time).

See derive/README.md. Entry point: ``python derive/build.py --out generated``.
"""
from .core import DerivationError, Leg, Model, Phase, PhaseEquations
from .models import MODELS, phase, phases

__all__ = ["DerivationError", "Leg", "Model", "Phase", "PhaseEquations", "MODELS", "phase", "phases"]
