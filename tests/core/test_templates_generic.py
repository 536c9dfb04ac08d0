"""Generic checks of every registered template (issue 11, item 7).

Parametrised by template name over :func:`stridemap.core.model.available_models` — the built-ins and
every ``stridemap.templates`` entry point, the examples of ``examples/`` included — so a new
template is covered with no edit here. Each template states a representative point
``TEMPLATE["example"]`` (``Template(example=(state, input))``); at that point:

* the exact A = ∂P/∂x, B = ∂P/∂u (and the lift-off Jacobians) against central finite
  differences of the map (finite differences in tests only);
* the compiled driver (DOP853 in C) against the interpreted CasADi ``erk`` integrator: the same
  events, next section state, Jacobians;
* energy over one stride at the passive parameters (damping and hip torques zero): conserved,
  both as the integrator's drift and as the energy of the two section states; with massive legs
  (whose impacts take energy at any parameters) the balance with the stride's flows instead.

Templates with massive legs are registered and checked like the others: their map inputs are the
flight servo's setpoints, and the leg angle at touchdown is their stride's result where a massless
stride has its lift-off angles.

Over every template whose source is in the repository (``derive/templates/*.py`` →
``generated/``, ``examples/templates/*.py`` → ``examples/generated/``): deriving twice, in two
processes under different hash seeds, gives byte-identical files, and they are the committed
ones (not stale: rerun ``make derive``).
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stridemap import ReturnMap
from stridemap.core.model import available_models

ROOT = Path(__file__).resolve().parents[2]
#: (template sources, where their generated modules are committed)
TEMPLATE_DIRS = ((ROOT / "derive" / "templates", ROOT / "generated"),
                 (ROOT / "examples" / "templates", ROOT / "examples" / "generated"))
#: file stem → (template file, generated directory), for every template whose source is in the repository
SOURCES = {p.stem: (p, gen) for src, gen in TEMPLATE_DIRS for p in sorted(src.glob("*.py")) if p.name != "__init__.py"}

_LOAD_ERRORS: list = []
REGISTERED = available_models(_LOAD_ERRORS)
NAMES = list(REGISTERED)

FD_STEP = 1e-6


def rel_err(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) / max(1.0, float(np.max(np.abs(b))))


_MAPS: dict = {}


def the_map(name, compiled=True, passive=False) -> ReturnMap:
    """One ReturnMap per (template, integrator, parameters) for the whole module."""
    key = (name, compiled, passive)
    if key not in _MAPS:
        model = REGISTERED[name]
        params = None
        if passive:
            zero = (*model.damping, *model.torque_names)
            params = model.params_type(**{n: 0.0 for n in zero})
        _MAPS[key] = ReturnMap(model, params, compiled=compiled)
    return _MAPS[key]


def example(name):
    ex = REGISTERED[name].example
    assert ex is not None, (f"template {name!r} states no representative point: add example=(state, input) "
                            f"to its Template (a section state and one touchdown angle per leg [rad] from which "
                            f"one stride succeeds) and derive it again")
    return ex


# -- the registry covers the repository -------------------------------------------------------------
def test_every_registered_template_loads():
    assert _LOAD_ERRORS == [], f"entry points that fail to load are left out of every generic test: {_LOAD_ERRORS}"
    assert {"slip", "scout2"} <= set(NAMES)


def test_every_template_of_the_repository_is_registered():
    """A template in the repository that is not registered would escape every test below
    (the examples are registered by `pip install -e ./examples`, part of the Makefile's set-up)."""
    names = set(SOURCES)                       # template files are named after their template
    missing = sorted(names - set(NAMES))
    assert missing == [], f"not registered: {missing}; install the examples: pip install -e ./examples"
    assert {"slip", "scout2", "damped_slip", "massive_hopper"} <= names
    assert REGISTERED["massive_hopper"].kind == "massive" and REGISTERED["slip"].kind == "massless"


@pytest.mark.parametrize("gen", [g for _, g in TEMPLATE_DIRS], ids=lambda g: str(g.relative_to(ROOT)))
def test_every_generated_module_has_its_template_file(gen):
    """Every committed generated module comes from a template file next to it in the repository,
    so the staleness test below covers all of them."""
    src = dict((g, s) for s, g in TEMPLATE_DIRS)[gen]
    stems = sorted(p.stem for p in src.glob("*.py") if p.name != "__init__.py")
    modules = sorted(p.stem for p in gen.glob("*.py") if not p.name.startswith("_"))
    equations = sorted(p.stem for p in (gen / "equations").glob("*.json"))
    assert modules == equations == stems


@pytest.mark.parametrize("name", NAMES)
def test_example_point_is_in_the_metadata(name):
    model = REGISTERED[name]
    x, u = example(name)
    assert x.shape == (len(model.state_names),) and u.shape == (len(model.input_names),)
    assert np.isfinite(x).all() and np.isfinite(u).all()


# -- the numbers at the example point ----------------------------------------------------------------
def results(s):
    """A stride's angles other than its next state: the lift-off angles, or with massive legs the
    touchdown angle (their lift-off angle is not recorded)."""
    return s.touchdown if s.outputs is not None else s.liftoff


def result_jacobians(s):
    """(∂results/∂x, ∂results/∂u) of :func:`results`."""
    if s.outputs is None:
        return s.dliftoff_dx, s.dliftoff_du
    nx, names = s.state.size, list(s.outputs)   # (the outputs in the order of J_outputs' rows, after the state)
    rows = s.J_outputs[[nx + names.index(n) for n in names if n.startswith("gamma_td")]]
    return rows[:, :nx], rows[:, nx:]


@pytest.mark.parametrize("name", NAMES)
def test_exact_jacobians_match_central_differences(name):
    P = the_map(name)
    x, u = example(name)
    s = P.evaluate(x, u)

    def col(z, j, at):
        e = np.zeros_like(z)
        e[j] = FD_STEP * max(1.0, abs(z[j]))
        lo, hi = at(z - e), at(z + e)
        assert lo.sequence == hi.sequence == s.sequence, (
            f"{name}: the event sequence changes within ±{e[j]:.1e} of the example point; choose one away "
            f"from coinciding events")
        return np.concatenate([hi.next - lo.next, results(hi) - results(lo)]) / (2 * e[j])

    Jx = np.column_stack([col(x, j, lambda z: P.evaluate(z, u, jacobian=False)) for j in range(x.size)])
    Ju = np.column_stack([col(u, j, lambda w: P.evaluate(x, w, jacobian=False)) for j in range(u.size)])
    n = P.nx
    assert rel_err(s.A, Jx[:n]) < 1e-6, (s.A, Jx[:n])
    assert rel_err(s.B, Ju[:n]) < 1e-6, (s.B, Ju[:n])
    Rx, Ru = result_jacobians(s)
    assert rel_err(Rx, Jx[n:]) < 1e-6
    assert rel_err(Ru, Ju[n:]) < 1e-6
    assert np.abs(s.A).max() > 0 and np.abs(s.B).max() > 0     # a point where the map actually moves


@pytest.mark.parametrize("name", NAMES)
def test_compiled_matches_interpreted(name):
    """Two integrators, one hybrid system: the C DOP853 driver and CasADi's erk."""
    a = the_map(name, compiled=True)
    b = the_map(name, compiled=False)
    assert a.compiled and not b.compiled
    x, u = example(name)
    sa, sb = a.evaluate(x, u), b.evaluate(x, u)
    assert sa.sequence == sb.sequence and sa.phases == sb.phases
    assert np.max(np.abs(sa.next - sb.next)) < 1e-10
    assert max(abs(sa.event_times[k] - sb.event_times[k]) for k in sb.event_times) < 1e-10
    for key in ("A", "B", "dliftoff_dx", "dliftoff_du"):
        ref = getattr(sb, key)
        if ref is None:   # (massive legs: no lift-off angle)
            assert getattr(sa, key) is None and sb.outputs is not None, key
            continue
        assert np.max(np.abs(getattr(sa, key) - ref)) < 1e-8 * max(1.0, np.max(np.abs(ref))), key


@pytest.mark.parametrize("name", NAMES)
def test_energy_is_conserved_over_a_stride_when_passive(name):
    if REGISTERED[name].massive:   # the impacts take energy: the balance with the stride's flows
        P = the_map(name)
        x, u = example(name)
        s = P.evaluate(x, u, jacobian=False)
        assert s.impact_loss > 0 and abs(s.energy_residual) < 1e-9 * abs(s.energy_start)
        assert s.energy_start == P.energy(x)           # (the end state's ẏ is zero to the event tolerance)
        assert abs(s.energy_end - P.energy(s.next)) <= 1e-12 * s.energy_end
        return
    P = the_map(name, passive=True)
    assert P.model.is_passive(P.params)
    x, u = example(name)
    s = P.evaluate(x, u, jacobian=False)
    assert abs(s.energy_drift) < 1e-10
    E0 = P.energy(x)
    assert abs(P.energy(s.next) - E0) <= 1e-10 * abs(E0)
    assert np.max(np.abs(s.next - x)) > 1e-6                      # a stride, not the identity


# -- derive: deterministic and committed ---------------------------------------------------------------
def _derive(path: Path, out: Path, seed: str) -> list[str]:
    env = dict(os.environ, PYTHONHASHSEED=seed)
    r = subprocess.run([sys.executable, "-m", "stridemap", "derive", str(path), "--out", str(out)],
                       capture_output=True, text=True, env=env, cwd=out.parent)
    assert r.returncode == 0, r.stderr
    return sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())


@pytest.mark.slow
@pytest.mark.parametrize("stem", sorted(SOURCES))
def test_derive_is_deterministic_and_the_committed_output_is_current(stem, tmp_path):
    """Derived twice (two processes, two hash seeds): byte-identical, and equal to what is committed."""
    path, gen = SOURCES[stem]
    first = _derive(path, tmp_path / "a", "1")
    second = _derive(path, tmp_path / "b", "4242")
    assert first == second == sorted([f"{stem}.py", f"equations/{stem}.json"])
    for rel in first:
        data = (tmp_path / "a" / rel).read_bytes()
        assert data == (tmp_path / "b" / rel).read_bytes(), f"{rel}: two derivations differ"
        committed = gen / rel
        assert committed.is_file() and data == committed.read_bytes(), (
            f"{committed.relative_to(ROOT)} is stale: run `make derive`")
