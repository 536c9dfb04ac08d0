"""Templates written outside the package: derive, load, register, map, solve, list (issue 11, items 1-3).

The independent check of a user template's numbers is the built-in SLIP: a SLIP variant with a
renamed leg and its own damping parameter must give the built-in map, Jacobians and fixed
points exactly (same equations, other names).
"""
from __future__ import annotations

import doctest
import json
import os
import pickle
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stridemap import ReturnMap, get_model
from stridemap.core import model as model_mod
from stridemap.cli.app import main
from stridemap.core.gait import APEX, SCOUT2_BOUND, SLIP_HOP
from stridemap.core.model import MODELS
from stridemap.core.params import Scout2Params, SlipParams

ROOT = Path(__file__).resolve().parents[2]

SPRINGY = '''\
"""A SLIP whose leg is called "spring", with its own damping parameter c and a softer spring."""
import sympy as sp
from sympy.physics.mechanics import Particle, Point, ReferenceFrame, dynamicsymbols

from stridemap.derive import Parameter, SpringLeg, Template


def template():
    x, y, l, gamma = dynamicsymbols("x y l gamma")
    m, l0, k, c, g = sp.symbols("m l0 k c g")
    N = ReferenceFrame("N")
    O = Point("O")
    P = O.locatenew("P", x * N.x + y * N.y)
    P.set_vel(N, P.pos_from(O).dt(N))
    leg = SpringLeg("spring", hip=P, length=l, angle=gamma, stiffness=k, rest_length=l0, damping=c)
    return Template(
        name="springy", title="SLIP with a named leg.", reference="a test",
        inertial=N, origin=O, bodies=[Particle("mass", P, m)], cartesian=[x, y], legs=[leg],
        parameters=[
            Parameter(m, 80.0, "kg", "positive", "point mass"),
            Parameter(l0, 1.0, "m", "positive", "leg rest length"),
            Parameter(k, 15000.0, "N/m", "positive", "leg stiffness"),
            Parameter(c, 0.0, "N s/m", "nonnegative", "leg damping"),
            Parameter(g, 9.81, "m/s^2", "positive", "gravitational acceleration"),
        ],
        gravity=g, gait="hop", sequences={"hop": ("spring_touchdown", "spring_liftoff", "apex")}, t_max=4.0)
'''


@pytest.fixture(scope="module")
def user_dir(tmp_path_factory):
    """A directory outside the repository with the template file and its derived module."""
    d = tmp_path_factory.mktemp("user")
    (d / "springy.py").write_text(SPRINGY)
    env = dict(os.environ, PYTHONHASHSEED="1")
    r = subprocess.run([sys.executable, "-m", "stridemap", "derive", str(d / "springy.py"), "--out", str(d / "gen")],
                       capture_output=True, text=True, env=env, cwd=d)
    assert r.returncode == 0, r.stderr
    return d


def _json(capsys, argv):
    code = main(argv)
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


# -- the built-ins read from their metadata equal the tables they replace -----------------------------
def test_builtin_metadata_equals_the_former_hand_kept_tables():
    s, sc = MODELS["slip"], MODELS["scout2"]
    assert (s.state_names, s.apex_index, s.leg_suffix, s.hip_functions, s.additive_legs, s.pitch_index,
            s.t_max) == (("y", "xdot"), (1, 2), ("",), (None,), True, None, 4.0)
    assert (sc.state_names, sc.apex_index, sc.leg_suffix, sc.hip_functions, sc.additive_legs, sc.pitch_index,
            sc.t_max) == (("y", "theta", "xdot", "thetadot"), (1, 2, 3, 5), ("_back", "_front"),
                          ("hip_back", "hip_front"), True, 2, 2.0)
    assert s.params_type is SlipParams and sc.params_type is Scout2Params
    assert s.gait == SLIP_HOP and sc.gait == SCOUT2_BOUND
    assert dict(SLIP_HOP.phases) == {(0,): "flight", (1,): "stance"} and SLIP_HOP.legs == ("",)
    assert dict(SCOUT2_BOUND.phases) == {(0, 0): "double_flight", (1, 0): "back_stance",
                                         (1, 1): "double_stance", (0, 1): "front_stance"}
    assert SCOUT2_BOUND.sequences["double_stance"] == (
        "back_touchdown", "front_touchdown", "back_liftoff", "front_liftoff", APEX)
    assert len(SCOUT2_BOUND.sequences) == 6
    assert SlipParams().as_dict() == {"m": 80.0, "l0": 1.0, "k": 20000.0, "b": 0.0, "g": 9.81}
    assert Scout2Params().as_dict() == {"m": 19.32, "I": 1.092, "L": 0.276, "l0": 0.323, "k_b": 7040.0,
                                        "k_f": 7040.0, "b": 0.0, "g": 9.81, "tau_b": 0.0, "tau_f": 0.0}
    assert Scout2Params().j == pytest.approx(1.092 / (19.32 * 0.276 ** 2), rel=1e-15)
    assert Scout2Params.units["I"] == "kg m^2" and SlipParams.units["b"] == "N s/m"


def test_parameter_classes_stay_frozen_validated_and_picklable():
    p = Scout2Params(tau_b=-1.5)
    with pytest.raises(Exception):
        p.m = 1.0
    with pytest.raises(ValueError, match=r"parameter 'k_b' must be > 0, got -1.0"):
        Scout2Params(k_b=-1)
    with pytest.raises(ValueError, match=r"parameter 'b' must be >= 0"):
        SlipParams(b=-0.1)
    assert pickle.loads(pickle.dumps(p)) == p and type(pickle.loads(pickle.dumps(p))) is Scout2Params


# -- stridemap derive --------------------------------------------------------------------------------
def test_derive_is_byte_identical_under_another_hash_seed(user_dir, tmp_path):
    env = dict(os.environ, PYTHONHASHSEED="987")
    r = subprocess.run([sys.executable, "-m", "stridemap", "derive", str(user_dir / "springy.py"), "--out",
                        str(tmp_path), "--json"], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == {"schema_version": "stridemap/1", "command": "derive", "name": "springy",
                                    "module": str(tmp_path / "springy.py"),
                                    "equations": str(tmp_path / "equations" / "springy.json")}
    for rel in ("springy.py", "equations/springy.json"):
        assert (tmp_path / rel).read_bytes() == (user_dir / "gen" / rel).read_bytes(), rel


def test_derived_metadata(user_dir):
    m = get_model(str(user_dir / "gen" / "springy.py"))
    assert m.name == "springy" and m.source == str((user_dir / "gen" / "springy.py").resolve())
    assert m.gait.legs == ("spring",) and m.input_names == ("spring_touchdown_angle",)
    assert m.state_names == ("y", "xdot") and m.leg_suffix == ("_spring",) and m.hip_functions == (None,)
    assert m.damping == ("c",) and m.additive_legs and m.has_neutral_angle and not m.has_symmetric_scheme
    assert m.params_type.__name__ == "SpringyParams" and m.params_type().k == 15000.0
    assert m.pins == ("energy", "y", "xdot")
    assert m.is_passive(m.params_type()) and not m.is_passive(m.params_type(c=1.0))
    # the same content gives the same model object (one set of caches), wherever it was loaded from
    assert get_model(user_dir / "gen" / "springy.py") is m


def test_derive_errors_are_one_clear_line(tmp_path, capsys):
    bad = tmp_path / "bad.py"
    bad.write_text(SPRINGY.replace("Parameter(c, 0.0,", "Parameter(sp.Symbol('d'), 0.0,"))
    assert main(["derive", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "leg spring damping 'c' is not one of the parameters" in capsys.readouterr().err
    empty = tmp_path / "empty.py"
    empty.write_text("x = 1\n")
    assert main(["derive", str(empty), "--out", str(tmp_path / "o")]) == 2
    assert "defines template() returning a stridemap.derive.Template" in capsys.readouterr().err
    rng = tmp_path / "rng.py"
    rng.write_text(SPRINGY.replace('Parameter(k, 15000.0, "N/m", "positive"', 'Parameter(k, -1.0, "N/m", "positive"'))
    assert main(["derive", str(rng), "--out", str(tmp_path / "o")]) == 2
    assert "parameter 'k': default -1.0 is outside its range positive (0, inf)" in capsys.readouterr().err
    ex = tmp_path / "ex.py"
    ex.write_text(SPRINGY.replace("t_max=4.0)", "t_max=4.0, example=((1.0, 5.0, 0.0), (0.4,)))"))
    assert main(["derive", str(ex), "--out", str(tmp_path / "o")]) == 2
    assert ("springy: example must be (state, input): 2 state values (y, xdot) and 1 touchdown angle(s) [rad], "
            "got ((1.0, 5.0, 0.0), (0.4,))") in capsys.readouterr().err
    ex.write_text(SPRINGY.replace("t_max=4.0)", "t_max=4.0, example=((1.0, float('nan')), (0.4,)))"))
    assert main(["derive", str(ex), "--out", str(tmp_path / "o")]) == 2
    assert "springy: example must be (state, input)" in capsys.readouterr().err
    assert main(["map", str(tmp_path / "missing.py"), "--state", "1,5", "--touchdown-deg", "25"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_a_template_file_that_fails_to_import_is_a_clear_error(tmp_path, capsys):
    """A syntax error, an import error or an exception in template(): file:line and the error,
    exit 2, no traceback (all three once were tracebacks)."""
    cases = {"syntax.py": ("def template(:\n    pass\n", "syntax.py:1: syntax error: "),
             "imports.py": ("import a_module_that_is_not_there\n",
                            "imports.py:1: the template file raised ModuleNotFoundError: "),
             "raises.py": ("def template():\n    raise RuntimeError('boom')\n",
                           "raises.py:2: the template file raised RuntimeError: boom")}
    for name, (text, msg) in cases.items():
        (tmp_path / name).write_text(text)
        for argv in (["derive", str(tmp_path / name), "--out", str(tmp_path / "o")],
                     ["map", str(tmp_path / name), "--state", "1,5", "--touchdown-deg", "25"]):
            assert main(argv) == 2, argv
            err = capsys.readouterr().err
            assert msg in err and "Traceback" not in err, err


# -- map and solve: a user's template gives the built-in SLIP's numbers ------------------------------------
def test_map_of_a_template_file_equals_the_builtin_slip(user_dir, capsys, monkeypatch):
    monkeypatch.setattr(model_mod, "_cache_dir", lambda: user_dir / "cache")
    common = ["--state", "1,5", "--touchdown-deg", "25", "--json", "--no-compile"]
    mine = _json(capsys, ["map", str(user_dir / "springy.py"), *common])     # derived on the fly
    ref = _json(capsys, ["map", "slip", *common, "--param", "k=15000"])
    assert mine["model"] == "springy" and mine["sequence"] == ["spring_touchdown", "spring_liftoff", "apex"]
    assert mine["sequence_label"] == "hop"
    for key in ("next", "A", "B", "liftoff", "stride_time"):
        a, b = ((list(d[key].values()) if isinstance(d[key], dict) else d[key]) for d in (mine, ref))
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=key)
    damped = _json(capsys, ["map", str(user_dir / "gen" / "springy.py"), *common, "--param", "c=10"])
    ref_damped = _json(capsys, ["map", "slip", *common, "--param", "k=15000", "--param", "b=10"])
    np.testing.assert_allclose(damped["A"], ref_damped["A"], rtol=1e-12, atol=1e-12)
    assert damped["energy_drift"] < -1e-3            # the leg dissipates


def test_solve_of_a_template_file_equals_the_builtin_slip(user_dir, capsys):
    path = str(user_dir / "gen" / "springy.py")
    for extra in (["--neutral"], ["--touchdown-deg", "25"]):
        mine = _json(capsys, ["solve", path, "--apex-height", "1", "--speed", "5", "--json", "--no-compile", *extra])
        ref = _json(capsys, ["solve", "slip", "--apex-height", "1", "--speed", "5", "--json", "--no-compile",
                             "--param", "k=15000", *extra])
        assert mine["converged"] and mine["touchdown"].keys() == {"spring_touchdown_angle"}
        np.testing.assert_allclose(list(mine["state"].values()), list(ref["state"].values()), rtol=1e-10)
        np.testing.assert_allclose(mine["spectral_radius"], ref["spectral_radius"], rtol=1e-9)


def _reordered_variant(tmp_path):
    """The springy template with its parameter vector reordered (k first): other generated code,
    so a model looked up by its name instead of used as given computes garbage."""
    k_line = '            Parameter(k, 15000.0, "N/m", "positive", "leg stiffness"),\n'
    text = SPRINGY.replace(k_line, "").replace("        parameters=[\n", "        parameters=[\n" + k_line)
    assert text != SPRINGY
    (tmp_path / "variant.py").write_text(text)
    from stridemap.derive import build, load_template
    py, _ = build(load_template(tmp_path / "variant.py"), tmp_path / "gen", name="slip", log=lambda *a: None,
                  force=True)                      # a built-in's name: only with force
    assert get_model(py).generated.PARAMS == ("k", "m", "l0", "c", "g")
    return py


def test_a_variant_called_slip_never_collides_with_the_builtin(tmp_path):
    py = _reordered_variant(tmp_path)
    variant = get_model(py)
    builtin = get_model("slip")
    assert variant.name == builtin.name == "slip" and variant is not builtin and variant.tag != builtin.tag
    x, u = [1.0, 5.0], np.deg2rad([25.0])
    before = ReturnMap("slip", compiled=False).evaluate(x, u).next
    mine = ReturnMap(variant, compiled=False)
    assert mine.model is variant and isinstance(mine.params, variant.params_type)
    ours = mine.evaluate(x, u).next
    ref = ReturnMap("slip", SlipParams(k=15000.0), compiled=False).evaluate(x, u).next
    np.testing.assert_allclose(ours, ref, rtol=1e-12)                    # the variant's k = 15000 N/m
    assert abs(ours - before).max() > 1e-3                               # not the built-in's 20000 N/m
    assert (ReturnMap("slip", compiled=False).evaluate(x, u).next == before).all()


@pytest.mark.slow
def test_compiled_libraries_of_same_named_models_are_distinct(tmp_path):
    py = _reordered_variant(tmp_path)
    x, u = [1.0, 5.0], np.deg2rad([25.0])
    a, b = ReturnMap(get_model(py), compiled=True), ReturnMap("slip", compiled=True)
    assert a._stride.name() != b._stride.name()
    for P, k in ((a, 15000.0), (b, 20000.0)):
        ref = ReturnMap("slip", SlipParams(k=k), compiled=False).evaluate(x, u)
        s = P.evaluate(x, u)
        np.testing.assert_allclose(s.next, ref.next, rtol=1e-8)
        np.testing.assert_allclose(s.A, ref.A, rtol=1e-6, atol=1e-8)


# -- registration and stridemap models ---------------------------------------------------------------
def test_models_lists_builtins_with_their_metadata(capsys):
    d = _json(capsys, ["models", "--json"])
    rows = {r["name"]: r for r in d["models"]}
    assert list(rows)[:2] == ["slip", "scout2"] and d["errors"] == []
    assert rows["scout2"]["states"] == ["y", "theta", "xdot", "thetadot"]
    assert rows["scout2"]["inputs"] == ["back_touchdown_angle", "front_touchdown_angle"]
    assert rows["slip"]["source"] == "built-in" and rows["scout2"]["symmetric_scheme"]
    k_b = [p for p in rows["scout2"]["params"] if p["name"] == "k_b"][0]
    assert k_b == {"name": "k_b", "default": 7040.0, "unit": "N/m", "range": "positive", "interval": "(0, inf)",
                   "description": "back virtual-leg stiffness"}
    assert main(["models"]) == 0
    assert "slip: SLIP template" in capsys.readouterr().out


def test_entry_point_registration(user_dir, tmp_path):
    """An installed package registers a template through the `stridemap.templates` entry points."""
    site = tmp_path / "site"
    pkg = site / "springy_pkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "springy.py").write_text(SPRINGY)
    dist = site / "springy_pkg-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: springy_pkg\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[stridemap.templates]\nspringy = springy_pkg.springy\n"
                                           "broken = springy_pkg.missing\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]),
               STRIDEMAP_CACHE=str(tmp_path / "cache"))
    r = subprocess.run([sys.executable, "-m", "stridemap", "models", "--json"], capture_output=True, text=True,
                       env=env)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    rows = {m["name"]: m for m in out["models"]}
    assert rows["springy"]["source"] == "entry point springy_pkg.springy"
    assert rows["springy"]["inputs"] == ["spring_touchdown_angle"]
    assert [p["name"] for p in rows["springy"]["params"]] == ["m", "l0", "k", "c", "g"]
    assert [e["name"] for e in out["errors"]] == ["broken"]          # reported, not fatal
    r = subprocess.run([sys.executable, "-m", "stridemap", "solve", "springy", "--apex-height", "1", "--speed", "5",
                        "--neutral", "--json", "--no-compile"], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["model"] == "springy"


# -- docs/templates.md is executed ---------------------------------------------------------------------------
def _blocks(text):
    return re.findall(r"```(\w+)\n(.*?)```", text, flags=re.S)


@pytest.mark.slow
def test_templates_guide_runs(tmp_path, monkeypatch, capsys):
    """Every block of docs/templates.md: files written, console commands run (outputs compared with
    ELLIPSIS), pycon sessions run as doctests."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(model_mod, "_cache_dir", lambda: tmp_path / "cache")
    checker = doctest.OutputChecker()
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    kinds = []
    for lang, body in _blocks((ROOT / "docs" / "templates.md").read_text()):
        kinds.append(lang)
        if lang == "python":
            first, rest = body.split("\n", 1)
            assert first.startswith("# file: "), first
            Path(first[len("# file: "):]).write_text(rest)
        elif lang == "console":
            cmds = re.split(r"^\$ ", body, flags=re.M)[1:]
            for cmd in cmds:
                line, _, expected = cmd.partition("\n")
                argv = shlex.split(line)
                assert argv[0] == "stridemap"
                code = main(argv[1:])
                out = capsys.readouterr().out
                assert code == 0, line
                assert checker.check_output(expected, out, flags), f"{line}\nexpected:\n{expected}\ngot:\n{out}"
        elif lang == "pycon":
            test = doctest.DocTestParser().get_doctest(body, {}, "templates.md", "templates.md", 0)
            runner = doctest.DocTestRunner(optionflags=flags)
            runner.run(test)
            assert runner.failures == 0
    assert {"python", "console", "pycon"} <= set(kinds)


def test_template_file_without_sympy_is_one_clear_error(user_dir, tmp_path):
    code = ("import sys; sys.modules['sympy'] = None\n"
            "from stridemap.cli.app import main\n"
            f"code = main(['map', {str(user_dir / 'springy.py')!r}, '--state', '1,5', '--touchdown-deg', '25',"
            " '--no-compile'])\n"
            f"assert main(['map', {str(user_dir / 'gen' / 'springy.py')!r}, '--state', '1,5', '--touchdown-deg',"
            " '25', '--no-compile']) == 0\n"
            "sys.exit(code)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env=dict(os.environ, STRIDEMAP_CACHE=str(tmp_path)))
    assert r.returncode == 2, r.stderr
    assert "is a template file; deriving it needs sympy: pip install 'stridemap[derive]'" in r.stderr
    assert r.stderr.count("\n") == 1


# -- declared knowledge: guess, constants, pronk reduction -------------------------------------------
DECLARED = SPRINGY.replace("from stridemap.derive import Parameter, SpringLeg, Template",
                           "from stridemap.derive import Constant, Parameter, SpringLeg, Template").replace(
    "t_max=4.0)", 't_max=4.0, guess=(1.0, 6.0), constants=[Constant("leg_mass", 1.5, "kg", "a datasheet", '
                  '"the mass of the real leg, not modelled")])')


def test_declared_guess_and_constants_reach_the_runtime(tmp_path):
    from stridemap.derive import build, load_template
    (tmp_path / "springy.py").write_text(DECLARED)
    tpl = load_template(tmp_path / "springy.py")
    meta = tpl.metadata()
    assert meta["guess"] == (1.0, 6.0) and "pronk" not in meta
    assert meta["constants"] == ({"name": "leg_mass", "value": 1.5, "unit": "kg", "source": "a datasheet",
                                  "description": "the mass of the real leg, not modelled"},)
    py, _ = build(tpl, tmp_path / "gen", log=lambda *a: None)
    m = get_model(py)
    assert np.array_equal(m.guess, [1.0, 6.0]) and m.pronk is None
    c = m.constants["leg_mass"]
    assert (c.value, c.unit, c.source) == (1.5, "kg", "a datasheet")
    from stridemap.solvers.fixedpoint import default_guess
    assert np.array_equal(default_guess(m), [1.0, 6.0])


@pytest.mark.parametrize("change,message", [
    ('guess=(1.0, 6.0)', None),
    ('guess=(1.0, 6.0, 0.0)', "springy: guess must be 2 state values (y, xdot), got (1.0, 6.0, 0.0)"),
    ('guess=(1.0, float("inf"))', "springy: guess must be 2 state values (y, xdot)"),
    ('constants=[Constant("k", 1.0, "N/m", "x")]', "constants ['k'] have the names of parameters"),
    ('constants=[Constant("a", 1.0, "m", "x"), Constant("a", 2.0, "m", "y")]', "constant names must be distinct"),
    ('constants=[Constant("a", "one", "m", "x")]', "constant 'a': value must be a finite number, got 'one'"),
    ('constants=[Constant("a", True, "m", "x")]', "constant 'a': value must be a finite number, got True"),
    ('constants=[("a", 1.0)]', "constants must be a list of Constant"),
    ('pronk=Reduction("slip", {"k": "k"})', "a pronk reduction needs a pitch coordinate and two or more legs"),
    ('pronk=Reduction("slip", {"k": 3})', "reduction parameter 'k': give a parameter name or a tuple of names"),
])
def test_declared_knowledge_is_validated(tmp_path, change, message):
    from stridemap.derive import TemplateError, load_template
    src = SPRINGY.replace("from stridemap.derive import Parameter, SpringLeg, Template",
                          "from stridemap.derive import Constant, Parameter, Reduction, SpringLeg, Template")
    (tmp_path / "t.py").write_text(src.replace("t_max=4.0)", f"t_max=4.0, {change})"))
    if message is None:
        assert load_template(tmp_path / "t.py").guess == (1.0, 6.0)
        return
    with pytest.raises(TemplateError, match=re.escape(message)):
        load_template(tmp_path / "t.py")


def test_a_pronk_reduction_names_parameters_of_the_template():
    from stridemap.derive import Reduction, TemplateError, load_template
    from stridemap.derive.models import TEMPLATE_DIR
    t = load_template(TEMPLATE_DIR / "scout2.py")
    assert t.pronk == Reduction("slip", {"m": "m", "l0": "l0", "k": ("k_b", "k_f"), "b": "b", "g": "g"})
    import dataclasses
    with pytest.raises(TemplateError, match="pronk parameter 'k' reads 'k_c', which is not one of the parameters"):
        dataclasses.replace(t, pronk=Reduction("slip", {"k": ("k_b", "k_c")}))
