"""The engine: templates at run time and the stride-to-stride return map.

One concept per module:

* :mod:`~stridemap.core.model` — the registry of templates (built-in, entry points, files) and
  :class:`~stridemap.core.model.Model`, the run-time description a generated module carries;
* :mod:`~stridemap.core.gait` — gaits and Poincaré sections;
* :mod:`~stridemap.core.params` — parameter sets, frozen dataclasses built from the template;
* :mod:`~stridemap.core.hybrid` — the hybrid system: its state, field, event indicators and
  transitions, composed of :mod:`~stridemap.core.modes` (leg modes, events, fault codes),
  :mod:`~stridemap.core.coincidence` (coinciding events), :mod:`~stridemap.core.turning` (the
  interpreted path's turning points), :mod:`~stridemap.core.sections` (general sections) and
  :mod:`~stridemap.core.actuated` (an actuated stride: hip torques from an
  :class:`~stridemap.core.actuation.Actuation`, the interface of :mod:`~stridemap.core.actuation`);
* :mod:`~stridemap.core.functions` — the CasADi Functions of a stride (integrators, Jacobians,
  compiled), :mod:`~stridemap.core.calls` — calling them through per-thread buffers,
  :mod:`~stridemap.core.capture` — CasADi's stderr, :mod:`~stridemap.core.stride` —
  :class:`~stridemap.core.stride.Stride` and the layout of the outputs;
* :mod:`~stridemap.core.integrator` and :mod:`~stridemap.core.compiled` — the DOP853 stride
  integrator and its compiled C form;
* :mod:`~stridemap.core.mapcache` — one ReturnMap per process and setting, shared by workers;
* :mod:`~stridemap.core.returnmap` — :class:`~stridemap.core.returnmap.ReturnMap`, the map
  P(x, u) with its exact Jacobians A = ∂P/∂x and B = ∂P/∂u;
* legs with mass: :mod:`~stridemap.core.massive` (the hybrid system with impacts),
  :mod:`~stridemap.core.impacts` (the plastic impacts and their Jacobians) and
  :mod:`~stridemap.core.massivemap` (the ReturnMap of a massive model).

Example
-------
>>> import numpy as np
>>> from stridemap.core import ReturnMap, available_models
>>> {"slip", "scout2"} <= set(available_models())
True
>>> P = ReturnMap("slip", compiled=False)
>>> s = P.evaluate([1.0, 7.0], np.deg2rad([28.0]))        # one stride from the apex (y, ẋ)
>>> s.sequence
('touchdown', 'liftoff', 'apex')

The engine imports no solver, controller, robot, sweep or command-line code.
"""
from .gait import Gait, Section, gait_of
from .model import Model, available_models, get_model
from .returnmap import ReturnMap, Stride, Trajectory
from . import massivemap   # registers the map of legs with mass (ReturnMap of a massive model)

__all__ = ["ReturnMap", "Stride", "Trajectory", "Model", "get_model", "available_models", "Gait", "Section",
           "gait_of"]
