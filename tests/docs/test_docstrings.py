"""The runnable examples in the public docstrings (every module of src/stridemap, subpackages included)."""
import doctest
import importlib
import pkgutil

import pytest

import stridemap

MODULES = sorted(m.name for m in pkgutil.walk_packages(stridemap.__path__, "stridemap.")
                 if not m.name.endswith("__main__") and not m.name.startswith("stridemap._generated"))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    mod = importlib.import_module(name)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
