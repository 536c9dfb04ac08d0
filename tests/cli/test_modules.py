"""The command line's modules: one per command, the shared pieces imported by their public names,
no import cycle, and nothing below the top module importing it."""
from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import pytest

CLI = Path(__file__).resolve().parents[2] / "src" / "stridemap" / "cli"
MODULES = sorted(p.stem for p in CLI.glob("*.py"))
#: The top module (parser, dispatch, exit statuses) and the package that re-exports it.
TOP = {"app", "__init__", "__main__"}


def _tree(name):
    return ast.parse((CLI / f"{name}.py").read_text())


def _resolve(node: ast.ImportFrom) -> str:
    """The absolute module of a ``from ... import`` in a stridemap.cli module."""
    if node.level == 0:
        return node.module or ""
    base = ["stridemap", "cli"][: 3 - node.level]
    return ".".join(base + ([node.module] if node.module else []))


def _is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def _stridemap_imports(name):
    """(imported name, bound name, line) of every stridemap import in the module, function bodies
    included; for ``from X import Y`` the imported name is ``X.Y``."""
    for node in ast.walk(_tree(name)):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "stridemap":
                    yield a.name, a.asname or a.name.split(".")[0], node.lineno
        elif isinstance(node, ast.ImportFrom):
            mod = _resolve(node)
            if mod.split(".")[0] == "stridemap":
                for a in node.names:
                    yield f"{mod}.{a.name}", a.asname or a.name, node.lineno


def _private(part: str) -> bool:
    return part.startswith("_") and not (part.startswith("__") and part.endswith("__"))


def _cli_imports(name) -> set:
    """The stridemap.cli modules the module imports."""
    out = set()
    for full, _, _ in _stridemap_imports(name):
        parts = full.split(".")
        if parts[:2] == ["stridemap", "cli"] and len(parts) > 2 and parts[2] in MODULES:
            out.add(parts[2])
    return out - {name}


def test_every_command_has_its_module():
    from stridemap.cli.app import COMMANDS, build_parser
    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    assert [c.__name__.rsplit(".", 1)[1] for c in COMMANDS] == [
        "map", "solve", "family", "control", "simulate", "models", "derive", "sweep"]
    assert list(sub.choices) == ["map", "solve", "family", "control", "simulate", "models", "derive", "sweep"]
    assert all(callable(c.add_parser) for c in COMMANDS)


@pytest.mark.parametrize("name", MODULES)
def test_no_private_name_is_imported_from_another_module(name):
    """``from .x import _y``, ``from stridemap.m import _y`` and ``mod._y`` of an imported
    stridemap module: the shared pieces have public names."""
    offenders = []
    modules = {}
    for full, bound, line in _stridemap_imports(name):
        if any(_private(p) for p in full.split(".")[1:]):
            offenders.append(f"line {line}: imports {full}")
        if _is_module(full):
            modules[bound] = full
    for node in ast.walk(_tree(name)):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in modules and _private(node.attr)):
            offenders.append(f"line {node.lineno}: uses {modules[node.value.id]}.{node.attr}")
    assert offenders == []


def test_the_cli_modules_form_no_import_cycle():
    graph = {name: _cli_imports(name) for name in MODULES}
    done, path = set(), []

    def visit(name):
        if name in path:
            raise AssertionError("import cycle: " + " -> ".join(path[path.index(name):] + [name]))
        if name in done:
            return
        path.append(name)
        for dep in sorted(graph[name]):
            visit(dep)
        path.pop()
        done.add(name)

    for name in MODULES:
        visit(name)


@pytest.mark.parametrize("name", sorted(set(MODULES) - TOP))
def test_only_the_top_imports_app_and_no_command_imports_another(name):
    from stridemap.cli.app import COMMANDS
    commands = {c.__name__.rsplit(".", 1)[1] for c in COMMANDS}
    deps = _cli_imports(name)
    assert "app" not in deps
    if name in commands:
        assert deps & commands == set(), f"{name} imports the command module(s) {sorted(deps & commands)}"
