"""The derivation layer of stridemap: templates → generated CasADi modules (needs sympy).

Install with ``pip install stridemap[derive]``. A template is written with
``sympy.physics.mechanics`` objects and the vocabulary of :mod:`stridemap.derive.template`
(:class:`Template`, :class:`SpringLeg`, :class:`Parameter`, :class:`Constant`,
:class:`Reduction`); :func:`build` (``stridemap derive``) writes ``<out>/<name>.py`` and
``<out>/equations/<name>.json``, never over a file it did not write nor under a built-in's name
(:class:`OverwriteError`, :mod:`stridemap.derive.output`). The built-in templates are template files of the repository's
``derive/templates/`` (:mod:`stridemap.derive.models`). Nothing outside this
subpackage imports sympy.

Example
-------
>>> from stridemap.derive import SpringLeg, Template, load_template
>>> from stridemap.derive.models import TEMPLATE_DIR
>>> t = load_template(TEMPLATE_DIR / "slip.py")     # the built-in SLIP template, written with this vocabulary
>>> isinstance(t, Template), all(isinstance(leg, SpringLeg) for leg in t.legs), t.gait
(True, True, 'slip_hop')
"""
try:
    import sympy  # noqa: F401
except ImportError as exc:  # pragma: no cover - exercised without the extra
    raise ImportError("stridemap derive needs sympy: install the derive extra (pip install -e '.[derive]' in a "
                      "checkout, pip install 'stridemap[derive]' otherwise)") from exc

from .core import DerivationError, Leg, Model, Phase, PhaseEquations
from .template import Constant, Parameter, Reduction, Section, SpringLeg, Template, TemplateError
from .massiveleg import MassiveLeg, MassiveTemplate, SetPoint

from .generate import build  # noqa: E402
from .loading import load_template  # noqa: E402
from .output import OverwriteError  # noqa: E402

__all__ = ["Constant", "DerivationError", "Leg", "MassiveLeg", "MassiveTemplate", "Model", "Phase", "PhaseEquations",
           "Parameter", "Reduction", "SetPoint",
           "OverwriteError", "Section", "SpringLeg", "Template", "TemplateError", "build", "load_template"]
