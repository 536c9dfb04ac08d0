"""Sweep specs: parsing, SI conversion, and bad specs rejected with their line number."""
import math

import pytest

from stridemap.core.params import Scout2Params
from stridemap.sweeps.spec import SpecError, load_spec, parse_spec

GOOD = """\
model = "scout2"
task = "symmetric"

[params]
k_b = 6000.0

[fixed]
y = 0.35

[axes]
xdot = { start = 2.0, stop = 3.0, num = 3 }
thetadot_deg = [60, 120]
j = [0.5, 1.0]
"""


def test_good_spec_si_values_and_cells():
    s = parse_spec(GOOD, source="good.toml")
    assert s.shape == (3, 2, 2) and s.ncells == 12
    assert [a.name for a in s.axes] == ["xdot", "thetadot", "j"]
    assert s.axes[1].values == (math.radians(60), math.radians(120))
    p = s.cell_params((0, 0, 1))
    assert p.k_b == 6000.0 and p.k_f == Scout2Params().k_f
    assert p.j == pytest.approx(1.0, rel=1e-14)       # I = j m L^2 at the default m, L
    assert s.cell_inputs((2, 1, 0)) == {"y": 0.35, "xdot": 3.0, "thetadot": math.radians(120)}


def test_digest_covers_the_spec():
    a = parse_spec(GOOD)
    assert a.digest() == parse_spec(GOOD.replace("k_b = 6000.0", "k_b = 6000")).digest()
    assert a.digest() != parse_spec(GOOD.replace("k_b = 6000.0", "k_b = 6001.0")).digest()
    assert a.digest() != parse_spec(GOOD + "[options]\nchunk_cells = 3\n").digest()


def _line_of(text, needle):
    return next(i for i, l in enumerate(text.splitlines(), 1) if needle in l)


@pytest.mark.parametrize("edit, needle, match", [
    (("k_b = 6000.0", "k_z = 6000.0"), "k_z", "unknown name 'k_z' in \\[params\\]"),
    (("j = [0.5, 1.0]", "pitch = [0.5, 1.0]"), "pitch", "unknown name 'pitch' in \\[axes\\]"),
    (("j = [0.5, 1.0]", "j = []"), "j = []", "axis j is empty"),
    (("num = 3", "num = 0"), "num = 0", "axis xdot is empty"),
    (("j = [0.5, 1.0]", "k_f = [-100.0, 7040.0]"), "k_f", "k_f value -100.0 leaves the admissible region"),
    (("j = [0.5, 1.0]", "j = [0.0, 1.0]"), "j = [0.0", "admissible region.*'j' must be > 0"),
    (("y = 0.35", "y = -0.35"), "y = -0.35", "apex height y must be > 0"),
    (("thetadot_deg = [60, 120]", "thetadot_deg = [60, 4000]"), "thetadot_deg", "within ±3600 deg/s"),
    (("y = 0.35", "y_deg = 20"), "y_deg", "only angles take the _deg suffix"),
    (("k_b = 6000.0", "k_b = \"stiff\""), "k_b", "k_b must be a number"),
    (("xdot = { start = 2.0, stop = 3.0, num = 3 }", "xdot = { start = 2.0, stop = 3.0 }"), "xdot",
     "a range is"),
    (("j = [0.5, 1.0]", "j = [0.5, 0.5]"), "j = [0.5, 0.5]", "repeats a value"),
    (("task = \"symmetric\"", "task = \"sideways\""), "sideways", "unknown task"),
    (("[fixed]", "[fixd]"), "[fixd]", "unknown key 'fixd'"),
])
def test_bad_spec_names_its_line(edit, needle, match):
    text = GOOD.replace(*edit)
    assert text != GOOD
    with pytest.raises(SpecError, match=match) as info:
        parse_spec(text, source="s.toml")
    assert info.value.line == _line_of(text, needle)
    assert str(info.value).startswith(f"s.toml line {info.value.line}: ")


def test_toml_syntax_error_has_its_line():
    text = GOOD.replace("y = 0.35", "y = = 0.35")
    with pytest.raises(SpecError, match="not valid TOML") as info:
        parse_spec(text)
    assert info.value.line == _line_of(text, "y = =")


def test_missing_task_inputs_and_task_rules():
    with pytest.raises(SpecError, match="task 'symmetric' needs y"):
        parse_spec(GOOD.replace("y = 0.35", ""))
    with pytest.raises(SpecError, match="fixed and an axis"):
        parse_spec(GOOD.replace("j = [0.5, 1.0]", "y = [0.3, 0.35]"))
    fam = GOOD.replace('task = "symmetric"', 'task = "family"')
    with pytest.raises(SpecError, match="unknown name .thetadot_deg. in \\[axes\\]; valid for model .scout2., task .family.") as info:
        parse_spec(fam)
    assert info.value.line == _line_of(fam, "thetadot_deg")
    slip = 'model = "slip"\ntask = "symmetric"\n'
    with pytest.raises(SpecError, match="needs a model with pitch") as info:
        parse_spec(slip)
    assert info.value.line == 2
    ft = ('model = "scout2"\ntask = "fixed_touchdown"\n[fixed]\ny = 0.38\ntheta = 0.0\nxdot = 1.4\n'
          'thetadot = 2.0\nback_touchdown_angle_deg = 16\nfront_touchdown_angle_deg = 12\n'
          '[options]\npin = "z"\n')
    with pytest.raises(SpecError, match="pin must be one of the apex states") as info:
        parse_spec(ft)
    assert info.value.line == 11
    assert parse_spec(ft.replace('"z"', '"y"')).option("pin") == "y"
    with pytest.raises(SpecError, match="unknown option 'thetadot_max_deg'"):
        parse_spec(ft.replace('pin = "z"', "thetadot_max_deg = 100"))


def test_load_spec_reads_a_file(tmp_path):
    p = tmp_path / "a.toml"
    p.write_text(GOOD.replace("num = 3", "num = -1"))
    with pytest.raises(SpecError, match=f"{p} line 11: axis xdot is empty"):
        load_spec(p)
    with pytest.raises(SpecError, match="cannot read the spec"):
        load_spec(tmp_path / "missing.toml")


BASIN = """\
model = "scout2"
task = "basin"
[target]
y = 0.38
theta = 0.0
xdot = 1.4
thetadot_deg = 120
back_touchdown_angle_deg = 16
front_touchdown_angle_deg = 12
[axes]
thetadot = [2.0, 2.5]
y = [0.32, 0.33]
[options]
controller = "lqr"
q = [2500, 400, 25]
"""


def test_basin_spec_and_its_errors():
    spec = parse_spec(BASIN)
    assert spec.option("q") == (2500.0, 400.0, 25.0) and spec.option("controller") == "lqr"
    assert dict(spec.target)["thetadot"] == pytest.approx(math.radians(120))
    assert spec.digest() != parse_spec(BASIN.replace("q = [2500, 400, 25]", "q = [2500, 400, 26]")).digest()
    assert spec.normalized()["target"]["y"] == 0.38
    for edit, match in [
        (("theta = 0.0\n", ""), "needs the fixed point in \\[target\\]: missing theta"),
        (('controller = "lqr"', 'controller = "pid"'), "controller must be one of"),
        (("q = [2500, 400, 25]", 'q = ["a"]'), "q must be a non-empty list"),
        (("y = [0.32, 0.33]\n", ""), "exactly two axes"),
        (("y = [0.32, 0.33]", "k_b = [7000.0, 7040.0]"), "exactly two axes over apex states"),
        (("y = [0.32, 0.33]", "xdot = [1.3, 1.4]"), "solve_for \\(xdot\\) is solved from the energy"),
        (('controller = "lqr"\nq = [2500, 400, 25]', 'controller = "place"'), "needs poles"),
        (('controller = "lqr"', 'controller = "deadbeat"'), "only for controller = 'lqr'"),
        (("[axes]", "[fixed]\ntheta = 0.0\n[axes]"), "takes no \\[fixed\\]"),
        (("y = 0.38", "y = -0.38"), "\\[target\\] apex height y must be > 0"),
    ]:
        with pytest.raises(SpecError, match=match):
            parse_spec(BASIN.replace(*edit))
    with pytest.raises(SpecError, match="\\[target\\] belongs to task 'basin' or task 'robot_basin' only"):
        parse_spec(GOOD + "[target]\ny = 0.3\n")

def test_derived_stiffness_axis_sets_both_legs_and_rejects_bad_values():
    text = ('model = "scout2"\ntask = "family"\n[params]\nj = 1.2\n[fixed]\ny = 0.35\n[axes]\n'
            'xdot = [3.0]\nk = [3520.0, 28160.0]\nL = [0.25, 0.3]\n')
    s = parse_spec(text)
    p = s.cell_params((0, 1, 1))
    assert p.k_b == p.k_f == 28160.0
    assert p.I == pytest.approx(1.2 * p.m * 0.3 ** 2, rel=1e-14)   # j applied at the cell's L
    assert s.cell_params((0, 0, 0)).k_b == 3520.0 and s.cell_params((0, 0, 0)).k_f == 3520.0
    with pytest.raises(SpecError, match=r"line 9: axis k value -1.0 leaves the admissible region.*'k' must be > 0"):
        parse_spec(text.replace("k = [3520.0, 28160.0]", "k = [-1.0, 7040.0]"))
