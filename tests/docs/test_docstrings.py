"""The runnable examples in the public docstrings (every module of src/stridemap, subpackages included).

Every module has at least one example, so a module whose examples are lost fails here instead
of passing with nothing run.
"""
import doctest
import importlib
import pkgutil

import pytest

import stridemap

MODULES = ["stridemap"] + sorted(m.name for m in pkgutil.walk_packages(stridemap.__path__, "stridemap.")
                                 if not m.name.endswith("__main__") and not m.name.startswith("stridemap._generated"))

#: Modules allowed to have no runnable example: none (the test fails for a listed module that has one).
WITHOUT_EXAMPLES: frozenset = frozenset()


def test_the_list_of_modules_without_examples_names_real_modules():
    assert WITHOUT_EXAMPLES <= set(MODULES), sorted(WITHOUT_EXAMPLES - set(MODULES))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    mod = importlib.import_module(name)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
    if name in WITHOUT_EXAMPLES:
        assert result.attempted == 0, f"{name} has examples now: remove it from WITHOUT_EXAMPLES"
    else:
        assert result.attempted > 0, f"{name} has no runnable example (>>>) in its docstrings"
