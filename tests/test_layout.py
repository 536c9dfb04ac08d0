"""The layout shows the architecture: subpackages on layers, lower layers never importing higher ones;
the core computes without the thesis and without plotting; the examples are a package of their own.
"""
from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from stridemap import ReturnMap
from stridemap.solvers.fixedpoint import fixed_touchdown, neutral_angle

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "src" / "stridemap"

#: The layers, bottom up: a subpackage may import its own layer's shared modules and anything below
#: it, never a layer above, nor a sibling of its own layer. The thesis is an application on top.
LAYERS = (
    {"errors", "util"},
    {"derive"},
    {"core"},
    {"solvers"},
    {"control", "robot"},
    {"sweeps"},
    {"cli"},
    {"thesis"},
)
LAYER = {name: k for k, names in enumerate(LAYERS) for name in names}
PLOTTING = ("matplotlib", "PIL")


def _imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            yield ("." * node.level) + (node.module or "")


def _subpackage_imports(path: Path):
    """(imported subpackage, line) of every stridemap import in ``path``, relative ones resolved."""
    here = list(path.relative_to(SRC.parent).with_suffix("").parts)[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = ([] if node.level == 0 else here[: len(here) - node.level + 1])
            mod = ".".join(base + ([node.module] if node.module else []))
            names = [mod] if node.module else [f"{mod}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            parts = name.split(".")
            if parts[0] == "stridemap" and len(parts) > 1:
                yield parts[1], node.lineno


def _subpackage(path: Path) -> str:
    parts = path.relative_to(SRC).parts
    return parts[0] if len(parts) > 1 else parts[0].removesuffix(".py")


def test_every_subpackage_has_a_layer():
    subs = {p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").exists()} | {"errors"}
    assert subs == set(LAYER)


@pytest.mark.parametrize("path", sorted(p for p in SRC.rglob("*.py") if len(p.relative_to(SRC).parts) > 1
                                        or p.name == "errors.py"), ids=lambda p: p.relative_to(SRC).as_posix())
def test_lower_layers_never_import_higher_ones(path):
    own = _subpackage(path)
    offenders = [f"line {line}: imports stridemap.{sub} (layer {LAYER[sub]}) from layer {LAYER[own]}"
                 for sub, line in _subpackage_imports(path)
                 if sub in LAYER and sub != own and LAYER[sub] >= LAYER[own]]
    assert offenders == []


def test_the_engine_imports_no_controller_drive_or_robot():
    for f in (SRC / "core").glob("*.py"):
        assert {sub for sub, _ in _subpackage_imports(f)} <= {"core", "errors", "util", "derive", "_generated"}, f


def test_plotting_is_an_optional_extra():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = [re.split(r"[<>=\[ ]", d)[0].lower() for d in meta["dependencies"]]
    assert "matplotlib" not in core and "pillow" not in core
    extras = meta["optional-dependencies"]
    assert {re.split(r"[<>=\[ ]", d)[0].lower() for d in extras["plot"]} == {"matplotlib", "pillow"}
    assert any("plot" in d for d in extras["test"] if d.startswith("stridemap["))


def test_map_and_solve_never_import_matplotlib():
    """`pip install stridemap` alone computes: importing every core module, a map and a fixed-point
    solve, with matplotlib and pillow made unimportable."""
    code = (
        "import sys, importlib, pkgutil\n"
        "for m in ('matplotlib', 'PIL'):\n"
        "    sys.modules[m] = None\n"
        "import numpy as np, stridemap\n"
        "for info in pkgutil.iter_modules(stridemap.__path__, 'stridemap.'):\n"
        "    if not info.ispkg and not info.name.endswith('__main__'):\n"
        "        importlib.import_module(info.name)\n"
        "from stridemap.solvers.fixedpoint import fixed_touchdown\n"
        "from stridemap.cli.app import main\n"
        "P = stridemap.ReturnMap('scout2')\n"
        "s = P.evaluate([0.36, 0.01, 2.2, 1.9], np.deg2rad([22, 17]))\n"
        "fp = fixed_touchdown(P, np.deg2rad([16, 12]), [0.38, 0, 1.4, 2.0944])\n"
        "assert fp.residual < 1e-11 and s.A.shape == (4, 4)\n"
        "assert main(['solve', 'slip', '--apex-height', '1', '--speed', '5', '--neutral', '--json']) == 0\n"
        "loaded = sorted(k for k in sys.modules if k.split('.')[0] in ('matplotlib', 'PIL')\n"
        "                and sys.modules[k] is not None)\n"
        "print('plotting modules:', loaded, file=sys.stderr)\n"
        "sys.exit(1 if loaded else 0)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       env={k: v for k, v in os.environ.items() if k != "MPLBACKEND"})
    assert r.returncode == 0, r.stderr
    assert "plotting modules: []" in r.stderr


def test_figures_without_matplotlib_say_what_to_install(tmp_path):
    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "from stridemap.thesis.figures import main\n"
            f"sys.exit(main(['--out', {str(tmp_path / 'f')!r}, '--quick', '--no-progress']))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip() == ("error: the figures need the plot extra (matplotlib is missing): "
                                "pip install 'stridemap[plot]'")
    assert not (tmp_path / "f").exists()                      # nothing computed or written


# -- examples/ --------------------------------------------------------------------------------------
def test_examples_distribution_follows_the_convention():
    meta = tomllib.loads((ROOT / "examples" / "pyproject.toml").read_text())
    assert meta["project"]["name"] == "stridemap-examples"
    assert meta["tool"]["setuptools"]["package-dir"] == {"stridemap_examples": "generated"}
    groups = meta["project"]["entry-points"]   # one group: massless and massive templates alike
    assert list(groups) == ["stridemap.templates"]
    eps = groups["stridemap.templates"]
    stems = sorted(p.stem for p in (ROOT / "examples" / "templates").glob("*.py"))
    assert sorted(eps) == stems and all(eps[s] == f"stridemap_examples.{s}" for s in stems)
    makefile = (ROOT / "Makefile").read_text()
    assert "pip install --quiet -e ./examples" in makefile and "examples/pyproject.toml" in makefile


def test_example_templates_use_only_the_public_api():
    for f in sorted((ROOT / "examples").rglob("*.py")):
        if "generated" in f.parts:
            continue
        private = [m for m in _imports(f) if m.startswith("stridemap") and any(
            part.startswith("_") for part in m.split("."))]
        assert private == [], f


def test_damped_slip_is_the_slip_with_a_leg_damper():
    """Independent check of the example template: the built-in SLIP (same equations, other file)."""
    x, u = [1.1, 6.0], np.deg2rad([27.0])
    for c in (0.0, 40.0):
        mine = ReturnMap("damped_slip", ReturnMap("damped_slip").model.params_type(c=c)).evaluate(x, u)
        ref = ReturnMap("slip", ReturnMap("slip").model.params_type(b=c)).evaluate(x, u)
        np.testing.assert_allclose(mine.next, ref.next, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(mine.A, ref.A, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(mine.B, ref.B, rtol=1e-10, atol=1e-10)
        assert (mine.energy_drift < -1e-3) == (c > 0)


def test_solve_fixed_point_example_script():
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "solve_fixed_point.py")],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    out = r.stdout
    slip = ReturnMap("slip")
    neutral = neutral_angle(slip, 1.0, 5.0)
    assert f"{np.rad2deg(neutral.touchdown[0]):.6f} deg" in out
    fp = fixed_touchdown(slip, np.deg2rad([23.0]), [1.0, 5.0], pin=("energy", slip.energy([1.0, 5.0])))
    assert f"y = {fp.state[0]:.6f} m, xdot = {fp.state[1]:.6f} m/s" in out
    assert f"eigenvalues: {', '.join(f'{abs(v):.6f}' for v in fp.stability.eigenvalues)} (stable)" in out
    drifts = [float(v) for v in re.findall(r"energy change (-?[0-9.]+) %", out)]
    assert len(drifts) == 5 and all(d < -0.5 for d in drifts)  # 25 N s/m dissipates 0.7-0.8 % a stride


# -- private names stay in their module ------------------------------------------------------------
#: Imports of another module's private name that are allowed (file, imported module, name): none. A
#: name one module shares with another is public and has a docstring.
PRIVATE_IMPORTS_ALLOWED: set = set()


def _private_imports(source: str, package: list):
    """(imported module, name, line) of every name starting with ``_`` that the module ``source``
    of the package ``package`` (e.g. ``["stridemap", "core"]``) imports from a stridemap module
    (relative imports resolved; dunder names, ``__future__`` and the generated modules of
    ``stridemap._generated`` are not counted). An alias (``import x as _x``) is not a private
    name: what counts is the name in the module it comes from."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            base = [] if node.level == 0 else package[: len(package) - node.level + 1]
            mod = ".".join(base + ([node.module] if node.module else []))
            names = [(mod, a.name) for a in node.names]
        elif isinstance(node, ast.Import):
            names = [(a.name.rpartition(".")[0], a.name.rpartition(".")[2]) for a in node.names]
        else:
            continue
        for mod, name in names:
            if mod.split(".")[0] != "stridemap" or "_generated" in mod.split(".") or name == "_generated":
                continue
            if name.startswith("_") and not (name.startswith("__") and name.endswith("__")):
                yield mod, name, node.lineno


def test_no_module_imports_a_private_name_of_another():
    """What a module shares is public (a name without ``_``, with a docstring); a private name stays
    in its module. Only the listed existing imports are tolerated, and the list holds no stale entry."""
    found = {}
    for p in sorted(SRC.rglob("*.py")):
        if "_generated" in p.relative_to(SRC).parts:
            continue
        package = list(p.relative_to(SRC.parent).with_suffix("").parts)[:-1]
        for mod, name, line in _private_imports(p.read_text(), package):
            found[(p.relative_to(SRC).as_posix(), mod, name)] = line
    new = [f"{f}:{line}: from {mod} import {name}" for (f, mod, name), line in sorted(found.items())
           if (f, mod, name) not in PRIVATE_IMPORTS_ALLOWED]
    assert new == [], "private names imported from another module (make them public, with a docstring)"
    assert sorted(PRIVATE_IMPORTS_ALLOWED - set(found)) == [], "fixed: remove them from PRIVATE_IMPORTS_ALLOWED"


def test_the_private_import_check_resolves_relative_imports_and_ignores_aliases():
    code = ("from __future__ import annotations\n"
            "from .returnmap import _ret, ReturnMap\n"
            "from stridemap.core.functions import _x as y\n"
            "from ..control.laws import _gain\n"
            "import stridemap.core._hidden\n"
            "import stridemap.core.calls as _calls\n"
            "from . import integrator as _dop853\n"
            "from ..control import __all__ as _all\n"
            "from stridemap._generated._support import _col\n"
            "import numpy._core as _np\n")
    found = sorted((m, n) for m, n, _ in _private_imports(code, ["stridemap", "core"]))
    assert found == [("stridemap.control.laws", "_gain"), ("stridemap.core", "_hidden"),
                     ("stridemap.core.functions", "_x"), ("stridemap.core.returnmap", "_ret")]
