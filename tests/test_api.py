"""The public API: the user's vocabulary at the top level, imported on first use, old names deprecated."""
import subprocess
import sys
import warnings

import pytest

import stridemap


@pytest.mark.parametrize("name", stridemap.__all__)
def test_every_public_name_resolves_and_is_documented(name):
    obj = getattr(stridemap, name)
    assert obj.__doc__, name
    assert name in dir(stridemap)


def test_lazy_names_are_the_objects_of_their_modules():
    from stridemap.control import lqr
    from stridemap.robot.controlled import ControlledMap
    from stridemap.solvers.fixedpoint import fixed_touchdown
    assert stridemap.fixed_touchdown is fixed_touchdown
    assert stridemap.lqr is lqr
    assert stridemap.ControlledMap is ControlledMap


def test_import_stridemap_loads_no_solver_controller_or_robot():
    code = ("import sys, stridemap\n"
            "print(sorted(m for m in sys.modules if m.startswith(('stridemap.solvers', 'stridemap.control', "
            "'stridemap.robot', 'stridemap.sweeps', 'scipy.signal'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("name", ["Scout2Params", "SlipParams", "SCOUT2_BOUND", "SLIP_HOP"])
def test_former_thesis_names_are_deprecated_aliases(name):
    with pytest.warns(DeprecationWarning, match=f"stridemap.{name} is deprecated"):
        obj = getattr(stridemap, name)
    assert obj is not None
    assert name not in stridemap.__all__


def test_unknown_name_is_an_attribute_error():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(AttributeError, match="no attribute 'nope'"):
            stridemap.nope  # noqa: B018
