"""One return map per process and setting: the cache that workers share.

Building a :class:`~stridemap.core.returnmap.ReturnMap` loads (and, the first time, compiles) the
model's functions, which costs far more than a stride; a worker process that evaluates many
cells (a sweep chunk, a basin cell, a terrain run, a thesis reproduction task) builds each map
once and reuses it. :func:`shared_map` returns the map of this process for a setting, built on
first use; the setting is what identifies a map:

* ``model`` — as given to :class:`~stridemap.core.returnmap.ReturnMap`: a model name, the path of a
  template or generated module, or a :class:`~stridemap.core.model.Model` (compared by identity);
* ``params`` — the parameter dataclass (compared by value; None: the model's defaults);
* ``tol`` — the integrator tolerance (None: the ReturnMap default);
* ``compiled`` — the compiled-driver setting (``"auto"``, True, False).

The cache is per process (module state; each dask or pool worker has its own) and thread-safe:
one lock guards lookup and construction, so two threads asking for the same setting get the
same object. A ReturnMap may be shared by threads: its methods give, bit for bit, the results of
a single-threaded call (its Notes).

Example
-------
>>> P = shared_map("slip", compiled=False)
>>> P is shared_map("slip", compiled=False), P.model.name
(True, 'slip')
>>> shared_map("slip", tol=1e-10, compiled=False) is P
False
"""
from __future__ import annotations

import threading

from .returnmap import ReturnMap

__all__ = ["MapCache", "SHARED_MAPS", "shared_map"]


class MapCache:
    """A thread-safe cache of :class:`~stridemap.core.returnmap.ReturnMap` objects, one per setting
    (model, params, tol, compiled); see the module docstring for what identifies a setting."""

    def __init__(self):
        self._maps: dict = {}
        self._lock = threading.Lock()

    @staticmethod
    def key(model, params=None, tol=None, compiled="auto") -> tuple:
        """The cache key of a setting: the arguments, with ``params`` by value (its ``repr`` if it is
        not hashable)."""
        try:
            hash(params)
        except TypeError:
            params = ("repr", type(params).__name__, repr(params))
        return (model, params, tol, compiled)

    def get(self, model, params=None, *, tol: float | None = None, compiled="auto") -> ReturnMap:
        """The map of the setting, built with ``ReturnMap(model, params, tol=tol, compiled=compiled)``
        the first time (``tol`` None: the ReturnMap default); the constructor's errors propagate
        and nothing is cached."""
        kw = {} if tol is None else {"tol": tol}
        return self.get_or_build(self.key(model, params, tol, compiled),
                                 lambda: ReturnMap(model, params, compiled=compiled, **kw))

    def get_or_build(self, key, build):
        """The map cached under the hashable ``key``, made by ``build()`` the first time (under the
        cache's lock: two threads asking for one key get one object). For maps that :meth:`get` does
        not describe, e.g. a controlled robot's (``key`` then names the kind of map as well as its
        setting); ``build``'s errors propagate and nothing is cached.

        >>> c = MapCache()
        >>> P = c.get_or_build(("plain", "slip"), lambda: ReturnMap("slip", compiled=False))
        >>> c.get_or_build(("plain", "slip"), lambda: None) is P, len(c)
        (True, 1)
        """
        with self._lock:
            P = self._maps.get(key)
            if P is None:
                P = self._maps[key] = build()
        return P

    def clear(self):
        """Forget every map (the next :meth:`get` builds anew)."""
        with self._lock:
            self._maps.clear()

    def __len__(self) -> int:
        with self._lock:
            return len(self._maps)


#: This process's maps (:func:`shared_map`).
SHARED_MAPS = MapCache()


def shared_map(model, params=None, *, tol: float | None = None, compiled="auto") -> ReturnMap:
    """This process's :class:`~stridemap.core.returnmap.ReturnMap` of a setting, built on first use.

    Parameters
    ----------
    model: model name, template path or :class:`~stridemap.core.model.Model`.
    params: the parameter dataclass (None: the model's defaults).
    tol: integrator tolerance (None: the ReturnMap default, 1e-12).
    compiled: ``"auto"``, True or False, as for ReturnMap.

    Returns
    -------
    The same object for the same setting, in every thread of this process (:data:`SHARED_MAPS`).
    """
    return SHARED_MAPS.get(model, params, tol=tol, compiled=compiled)
