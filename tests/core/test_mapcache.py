"""The per-process map cache: one ReturnMap per setting, the same object in every thread."""
import threading
import time

import pytest

from stridemap.core import mapcache
from stridemap.core.mapcache import MapCache, shared_map


def test_one_map_per_setting():
    P = shared_map("slip", compiled=False)
    assert shared_map("slip", compiled=False) is P
    assert shared_map("slip", P.params, compiled=False) is not P          # params None and given: two keys
    assert shared_map("slip", P.params, compiled=False) is shared_map("slip", P.params.replace(), compiled=False)
    assert shared_map("slip", tol=1e-10, compiled=False) is not P
    assert shared_map("slip", P.params.replace(k=P.params.k * 2), compiled=False).params.k == 2 * P.params.k


def test_threads_get_one_object_built_once(monkeypatch):
    built = []

    class Slow:
        def __init__(self, model, params=None, *, compiled="auto", tol=None):
            time.sleep(0.05)
            built.append((model, params, compiled, tol))

    monkeypatch.setattr(mapcache, "ReturnMap", Slow)
    cache = MapCache()
    got = []
    threads = [threading.Thread(target=lambda: got.append(cache.get("slip", tol=1e-9))) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(built) == 1 and built[0] == ("slip", None, "auto", 1e-9)
    assert len(got) == 8 and all(g is got[0] for g in got) and len(cache) == 1
    cache.clear()
    assert len(cache) == 0


def test_unhashable_params_are_keyed_by_value():
    assert MapCache.key("slip", [1.0, 2.0]) == MapCache.key("slip", [1.0, 2.0])
    assert MapCache.key("slip", [1.0, 2.0]) != MapCache.key("slip", [1.0, 3.0])


def test_a_failed_construction_is_not_cached():
    cache = MapCache()
    with pytest.raises(ValueError, match="tol must be"):
        cache.get("slip", tol=1.0, compiled=False)
    assert len(cache) == 0


def test_the_workers_share_it():
    from stridemap.control import basin, terrain
    from stridemap.control.basin import BasinSpec
    from stridemap.thesis import reproduction
    spec = BasinSpec("slip", None, state=(1.0, 7.0), input=(0.5,), axes=("y", "xdot"), compiled=False)
    assert basin._map(spec) is shared_map("slip", None, tol=spec.map_tol, compiled=False)
    assert terrain._map(("slip", None, spec.map_tol, False)) is basin._map(spec)
    assert reproduction._map("slip") is shared_map("slip")
