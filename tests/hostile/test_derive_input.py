"""Hostile input to `stridemap derive` and to the template vocabulary: refused in one line, never a traceback,
never an overwrite of a file derive did not write or of a built-in.

Each row of CASES is a command line (run in-process through ``stridemap.cli.app.main``), the expected exit
status and a regex of the one-line message; ``{tmp}`` is the row's scratch folder, ``{pkg}`` the built-in
templates' package folder, and a row's ``files`` are written into ``{tmp}`` first (template variants are the
example damped SLIP or biped walker with one text replacement, so the message names a known line).

The property-based tests draw random gait sequences of a two-legged template (permutations, omissions,
duplications of its events, unknown names) and check that derive's validation accepts exactly the sequences
an independent rule says the runtime can run, that an accepted one builds the runtime gait, and that a refused
one is a TemplateError of one line naming the template line. They run a fixed, derandomised sample in seconds;
for a longer search set ``STRIDEMAP_HYPOTHESIS_EXAMPLES`` (e.g. ``STRIDEMAP_HYPOTHESIS_EXAMPLES=5000 pytest
tests/hostile/test_derive_input.py -k property``).
"""
from __future__ import annotations

import dataclasses
import os
import re
import shutil
from pathlib import Path

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from stridemap.cli.app import main
from stridemap.core import model as model_mod
from stridemap.core.gait import Gait, Section as RuntimeSection, gait_of
from stridemap.derive import TemplateError, load_template
from stridemap.derive.output import builtin_package

ROOT = Path(__file__).resolve().parents[2]
DAMPED = ROOT / "examples" / "templates" / "damped_slip.py"
BIPED = ROOT / "examples" / "templates" / "biped_walk.py"
EXAMPLES = int(os.environ.get("STRIDEMAP_HYPOTHESIS_EXAMPLES", "60"))


def _line(path: Path, text: str) -> int:
    """The line of ``path`` that contains ``text`` (the template line a message must name)."""
    (n,) = [i for i, s in enumerate(path.read_text().splitlines(), 1) if text in s]
    return n


def _variant(src: Path, old: str, new: str) -> str:
    text = src.read_text()
    assert old in text, old
    return text.replace(old, new)


SEQ = _line(DAMPED, "sequences=")
T_MAX = _line(DAMPED, "t_max=")
NAME = _line(DAMPED, 'name="damped_slip"')
B_SEQ = _line(BIPED, "sequences=")
B_SECTION = _line(BIPED, "section=")
HOP = '"hop": ("touchdown", "liftoff", "apex")'


def _hop(seq: str) -> dict:
    return {"t.py": _variant(DAMPED, HOP, f'"hop": {seq}')}


def _damped(old: str, new: str) -> dict:
    return {"t.py": _variant(DAMPED, old, new)}


def _generated_copy(name: str = "other.py") -> dict:
    return {name: (ROOT / "generated" / "slip.py").read_text()}


#: (id, argv, files to write into {tmp}, exit status, regex of the one line on stderr)
CASES = [
    # -- output files kept safe -----------------------------------------------------------------
    ("builtin-name", ["derive", str(DAMPED), "--name", "slip", "--out", "{tmp}/gen"], {}, 2,
     rf"^error: slip is a built-in template; choose another --name \(or rename the template, .*damped_slip\.py:{NAME}\)$"),
    ("builtin-name-into-generated", ["derive", str(DAMPED), "--name", "slip", "--out", "{pkg}"], {}, 2,
     r"^error: slip is a built-in template; choose another --name"),
    ("builtin-name-scout2", ["derive", str(DAMPED), "--name", "scout2", "--out", "{tmp}"], {}, 2,
     r"^error: scout2 is a built-in template; choose another --name"),
    ("builtin-package", ["derive", str(DAMPED), "--name", "my_hopper", "--out", "{pkg}"], {}, 2,
     r"^error: .* is the built-in templates' package \(stridemap\._generated\), written only from their own "
     r"template files \(make derive\); choose another --out$"),
    ("foreign-file", ["derive", str(DAMPED), "--out", "{tmp}"], {"damped_slip.py": "print('mine')\n"}, 2,
     r"^error: .*damped_slip\.py exists and was not written by stridemap derive \(no generated-module header\); "
     r"not overwriting it: choose another --out or --name, or pass --force$"),
    ("another-templates-module", ["derive", str(DAMPED), "--name", "other", "--out", "{tmp}"], _generated_copy(), 2,
     r"^error: .*other\.py was generated for the template 'slip', not 'other'; not overwriting it"),
    ("equations-without-module", ["derive", str(DAMPED), "--out", "{tmp}"],
     {"equations/damped_slip.json": "{}\n"}, 2, r"^error: .*damped_slip\.json exists without its module damped_slip\.py"),
    ("out-is-a-file", ["derive", str(DAMPED), "--out", "{tmp}/afile"], {"afile": "x\n"}, 2,
     r"^error: --out .*afile is a file, not a folder; give a folder$"),
    # -- the template path ----------------------------------------------------------------------
    ("toml-template", ["derive", str(ROOT / "pyproject.toml"), "--out", "{tmp}"], {}, 2,
     r"^error: .*pyproject\.toml is not a template file \(a \.toml file\): a template file is a \.py file defining "
     r"template\(\) returning a stridemap\.derive\.Template$"),
    ("no-suffix", ["derive", "{tmp}/Makefile", "--out", "{tmp}"], {"Makefile": "all:\n"}, 2,
     r"is not a template file \(a file without a suffix\)"),
    ("folder-template", ["derive", str(ROOT / "examples" / "templates"), "--out", "{tmp}"], {}, 2,
     r"^error: .*templates is a folder; give a template file \(a \.py file defining template\(\)\)$"),
    ("generated-module-as-template", ["derive", str(ROOT / "generated" / "slip.py"), "--out", "{tmp}"], {}, 2,
     r"^error: .*slip\.py is a module generated by stridemap derive, not a template file"),
    # -- event sequences, refused at derive time naming the template line ----------------------
    ("missing-liftoff", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"], _hop('("touchdown", "apex")'), 2,
     rf"^error: .*t\.py:{SEQ}: damped_slip: sequence 'hop' is incomplete: liftoff is missing"),
    ("missing-touchdown", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"], _hop('("liftoff", "apex")'), 2,
     rf"^error: .*t\.py:{SEQ}: damped_slip: sequence 'hop': 'liftoff' before 'touchdown': a leg lifts off only "
     rf"from stance$"),
    ("unknown-event", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"], _hop('("touchdown", "lift_off", "apex")'), 2,
     rf"^error: .*t\.py:{SEQ}: damped_slip: sequence 'hop': unknown event 'lift_off'; a sequence must be made of "
     rf"the events touchdown, liftoff, apex$"),
    ("duplicated-events", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"],
     _hop('("touchdown", "liftoff", "touchdown", "liftoff", "apex")'), 2,
     rf"t\.py:{SEQ}: damped_slip: sequence 'hop': 'touchdown' after 'liftoff': without cycle a leg touches down "
     rf"once per stride$"),
    ("apex-not-last", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"], _hop('("touchdown", "liftoff", "apex", "touchdown")'),
     2, rf"t\.py:{SEQ}: damped_slip: sequence 'hop' must be a tuple ending with 'apex'"),
    ("apex-twice", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"], _hop('("touchdown", "apex", "liftoff", "apex")'), 2,
     rf"t\.py:{SEQ}: damped_slip: sequence 'hop': 'apex' ends the stride, so it comes once, last"),
    ("sequence-not-a-tuple", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"], _hop('"touchdown liftoff apex"'), 2,
     rf"t\.py:{SEQ}: damped_slip: sequence 'hop' must be a tuple of event names ending with 'apex'"),
    ("cycle-with-apex", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"], _damped("t_max=4.0,", "t_max=4.0, cycle=True,"),
     2, rf"t\.py:{T_MAX}: damped_slip: cycle with the flight-apex section needs the leg that steps next: give "
        rf"section=Section\('apex', next_leg=NAME\) \(one stride is that leg's step\), or a stance-leg section "
        rf"\(Section\('vertical', leg=NAME\)\), or drop cycle$"),
    ("relabel-with-apex", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"],
     _damped("t_max=4.0,", 't_max=4.0, relabel={"": ""},'), 2,
     rf"t\.py:{T_MAX}: damped_slip: relabel with the flight-apex section needs the leg that steps next"),
    ("biped-relabel-without-its-section", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"],
     {"t.py": _variant(BIPED, 'section=Section("vertical", leg="left"),', "")}, 2,
     r"t\.py:\d+: biped_walk: (cycle|relabel) with the flight-apex section needs the leg that steps next"),
    ("biped-ends-in-double-stance", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"],
     {"t.py": _variant(BIPED, '"walking": ("right_touchdown", "left_liftoff", "right_vertical")',
                       '"walking": ("right_touchdown", "right_vertical")')}, 2,
     rf"t\.py:{B_SEQ}: biped_walk: sequence 'walking' reaches 'right_vertical' with left, right in stance; the "
     rf"section needs right in stance"),
    ("biped-apex-event-at-a-vertical-section", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"],
     {"t.py": _variant(BIPED, '"right_touchdown", "left_liftoff", "right_vertical")',
                       '"right_touchdown", "left_liftoff", "apex")')}, 2,
     rf"t\.py:{B_SEQ}: biped_walk: sequence 'walking' must be a tuple ending with 'right_vertical'"),
    ("phase-names-unknown-pattern", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"],
     _damped("t_max=4.0,", 't_max=4.0, phase_names={(1, 1): "both"},'), 2,
     rf"t\.py:{T_MAX}: damped_slip: phase_names: \(1, 1\) is not a contact pattern of the legs \[''\]"),
    ("phase-names-collide", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"],
     _damped("t_max=4.0,", 't_max=4.0, phase_names={(1,): "flight"},'), 2,
     rf"t\.py:{T_MAX}: damped_slip: phase names must be distinct, got \['flight', 'flight'\]"),
    ("section-constructor-names-its-line", ["derive", "{tmp}/t.py", "--out", "{tmp}/o"],
     {"t.py": _variant(BIPED, 'Section("vertical", leg="left")', 'Section("sideways", leg="left")')}, 2,
     rf"t\.py:{B_SECTION}: section kind must be one of apex, vertical, stance_apex, got 'sideways'$"),
    # -- the same rules at run time ------------------------------------------------------------
    ("map-of-a-bad-template-file", ["map", "{tmp}/t.py", "--state", "1,5", "--touchdown-deg", "25"],
     _hop('("touchdown", "apex")'), 2, rf"t\.py:{SEQ}: damped_slip: sequence 'hop' is incomplete"),
    ("map-of-an-edited-generated-module", ["map", "{tmp}/edited.py", "--state", "1,5", "--touchdown-deg", "25"],
     {"edited.py": (ROOT / "generated" / "slip.py").read_text().replace(
         "'sequences': {'hop': ('touchdown', 'liftoff', 'apex')}", "'sequences': {'hop': ('touchdown', 'apex')}")},
     2, r"^error: sequence 'hop' is incomplete: liftoff is missing"),
]


def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_hostile_derive_input_is_refused_in_one_line(case, tmp_path, capsys, monkeypatch):
    name, argv, files, status, regex = case
    monkeypatch.setattr(model_mod, "_cache_dir", lambda: tmp_path / "cache")
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    pkg = builtin_package()
    before = {p: p.read_bytes() for p in pkg.rglob("*") if p.is_file() and "__pycache__" not in p.parts}
    argv = [a.format(tmp=tmp_path, pkg=pkg) for a in argv]
    try:
        code, out, err = _run(argv, capsys)
    finally:     # the built-in package is never touched (restored should a refusal ever fail)
        after = {p for p in pkg.rglob("*") if p.is_file() and "__pycache__" not in p.parts}
        for p in after - set(before):
            p.unlink()
        changed = [p for p, b in before.items() if p.read_bytes() != b]
        for p in changed:
            p.write_bytes(before[p])
    assert not changed and after == set(before), (changed, after - set(before))
    assert "Traceback" not in err and "Traceback" not in out
    assert code == status, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert re.search(regex, lines[0]), lines[0]
    for rel, text in files.items():      # a refused derive leaves what was there
        assert (tmp_path / rel).read_text() == text


def test_force_overwrites_a_foreign_file_and_a_rerun_needs_no_force(tmp_path, capsys):
    """--force writes over a file derive did not write; derive may then rewrite its own module for the same
    template without --force (deriving again), byte for byte."""
    target = tmp_path / "damped_slip.py"
    target.write_text("print('mine')\n")
    assert main(["derive", str(DAMPED), "--out", str(tmp_path), "--json"]) == 2
    assert "not written by stridemap derive" in capsys.readouterr().err
    assert main(["derive", str(DAMPED), "--out", str(tmp_path), "--json", "--force"]) == 0
    capsys.readouterr()
    first = target.read_bytes()
    assert first == (ROOT / "examples" / "generated" / "damped_slip.py").read_bytes()
    assert main(["derive", str(DAMPED), "--out", str(tmp_path), "--json"]) == 0
    assert capsys.readouterr().err == "" and target.read_bytes() == first


def test_a_builtins_own_template_file_derives_under_its_name(tmp_path, capsys):
    """`make derive` and the staleness tests derive derive/templates/<name>.py under its built-in name."""
    assert main(["derive", str(ROOT / "derive" / "templates" / "slip.py"), "--out", str(tmp_path), "--json"]) == 0
    capsys.readouterr()
    assert (tmp_path / "slip.py").read_bytes() == (ROOT / "generated" / "slip.py").read_bytes()
    # but under another built-in's name it is refused
    assert main(["derive", str(ROOT / "derive" / "templates" / "slip.py"), "--name", "scout2", "--out",
                 str(tmp_path)]) == 2
    assert "scout2 is a built-in template; choose another --name" in capsys.readouterr().err


class _EntryPoint:
    def __init__(self, name, value):
        self.name, self.value = name, value

    def load(self):          # never called for a shadowing entry point
        raise AssertionError(f"{self.name} was loaded")


def test_an_entry_point_named_like_a_builtin_is_listed_as_shadowing(monkeypatch, capsys):
    """The registry refuses it (the name means the built-in) and `stridemap models` says so with its source."""
    monkeypatch.setattr(model_mod, "_entry_points", lambda: {"slip": _EntryPoint("slip", "evil_pkg.slip")})
    assert model_mod.get_model("slip") is model_mod.MODELS["slip"]
    code, out, err = _run(["models"], capsys)
    assert code == 0 and "Traceback" not in err
    assert ("slip: shadowing refused (entry point evil_pkg.slip): an entry point may not take the built-in name "
            "'slip'; the built-in is used (rename the entry point)") in out.splitlines()
    import json
    code, out, err = _run(["models", "--json"], capsys)
    rows = json.loads(out)
    assert [r["source"] for r in rows["models"] if r["name"] == "slip"] == ["built-in"]
    assert rows["shadowed"] == [{"name": "slip", "source": "entry point evil_pkg.slip",
                                 "reason": "an entry point may not take the built-in name 'slip'; the built-in is "
                                           "used (rename the entry point)"}]


# -- property-based: derive's validation accepts exactly what the runtime can run -----------------------
@pytest.fixture(scope="module")
def biped():
    return load_template(BIPED)


LEGS = ("left", "right")
APEX_EVENTS = ("left_touchdown", "left_liftoff", "right_touchdown", "right_liftoff", "apex")
WALK_EVENTS = ("left_touchdown", "left_liftoff", "right_touchdown", "right_liftoff", "right_vertical")
UNKNOWN = ("touchdown", "liftoff", "left_lift_off", "back_touchdown", "Apex", "vertical", "left_vertical", "")


def _apex_template(base, seq):
    """The two-legged walker cut at the flight apex, no cycling or relabelling, with one sequence."""
    return dataclasses.replace(
        base, name="two_leg", section="apex", cycle=False, relabel=None, shared_touchdown=False, example=None,
        sequences={"s": seq})


APEX_SEQ_LINE = _apex_template.__code__.co_firstlineno + 4      # the `sequences=` line above


def _runs_apex(seq) -> bool:
    """The independent rule of an apex-to-apex stride: each leg's touchdown then its lift-off, once, then apex."""
    seq = tuple(seq)
    if not seq or seq[-1] != "apex" or sorted(seq) != sorted(APEX_EVENTS):
        return False
    return all(seq.index(f"{leg}_touchdown") < seq.index(f"{leg}_liftoff") for leg in LEGS)


def _runs_walk(seq) -> bool:
    """The independent rule of the walker's step (left in stance at the start, right alone in stance at the
    end, legs cycling back to swing): replay the contacts."""
    seq = tuple(seq)
    if not seq or seq[-1] != "right_vertical" or any(e not in WALK_EVENTS for e in seq) or \
            "right_vertical" in seq[:-1]:
        return False
    contact = {"left": 1, "right": 0}
    for ev in seq[:-1]:
        leg, kind = ev.split("_")
        if contact[leg] == (kind == "touchdown"):
            return False
        contact[leg] = int(kind == "touchdown")
    return contact == {"left": 0, "right": 1}


def _contact_walk(start, end_event, legs=st.lists(st.sampled_from(LEGS), max_size=6)):
    """Legal-looking strides: a random list of legs (``legs``), each toggling its contact (touchdown from
    swing, lift-off from stance), then the section event; the end state may or may not be the section's."""
    def walk(legs):
        contact, out = dict(start), []
        for leg in legs:
            out.append(f"{leg}_{'liftoff' if contact[leg] else 'touchdown'}")
            contact[leg] = 1 - contact[leg]
        return tuple(out) + (end_event,)
    return legs.map(walk)


def _sequences(events, start):
    pick = st.sampled_from(events + UNKNOWN)
    return st.one_of(
        _contact_walk(start, events[-1]),
        _contact_walk(start, events[-1], st.permutations(LEGS * 2)),                 # each leg twice
        st.permutations(events),                                                      # reorderings
        st.permutations(events).flatmap(lambda p: st.sets(st.integers(0, len(p) - 1)).map(  # omissions
            lambda drop: tuple(e for i, e in enumerate(p) if i not in drop))),
        st.permutations(events).flatmap(lambda p: st.lists(st.sampled_from(events), max_size=3).map(  # duplicates
            lambda extra: tuple(extra) + tuple(p))),
        st.lists(pick, max_size=7).map(tuple),                                        # anything, unknown names too
        st.lists(st.sampled_from(events[:-1]), max_size=6).map(lambda s: tuple(s) + (events[-1],)),
    )


def _check_refusal(exc: TemplateError, line: int):
    msg = str(exc)
    assert "\n" not in msg
    assert msg.startswith(f"{__file__}:{line}: "), msg


@settings(derandomize=True, max_examples=EXAMPLES, deadline=None)
@given(seq=_sequences(APEX_EVENTS, {"left": 0, "right": 0}))
def test_property_apex_sequences_accepted_exactly_when_the_runtime_runs_them(biped, seq):
    try:
        t = _apex_template(biped, seq)
    except TemplateError as exc:
        assert not _runs_apex(seq), (seq, str(exc))
        _check_refusal(exc, APEX_SEQ_LINE)
        event("refused")
        return
    assert _runs_apex(seq), seq
    event("accepted")
    gait = gait_of(t.metadata())                      # the runtime gait builds, and names the sequence
    assert gait.classify(seq) == "s" and len(gait.phase_sequence(seq)) == len(seq)
    assert gait.phase_sequence(seq)[-1] == "flight"


def _walk_template(base, seq):
    return dataclasses.replace(base, name="walker", example=None, sequences={"s": seq})


WALK_SEQ_LINE = _walk_template.__code__.co_firstlineno + 1


@settings(derandomize=True, max_examples=EXAMPLES, deadline=None)
@given(seq=_sequences(WALK_EVENTS, {"left": 1, "right": 0}))
def test_property_walker_sequences_accepted_exactly_when_the_runtime_runs_them(biped, seq):
    """The general stride (vertical section, cycling legs, relabelling): derive, the runtime gait built
    directly and the independent rule agree."""
    phases = {(0, 0): "flight", (1, 0): "left_stance", (1, 1): "double_stance", (0, 1): "right_stance"}
    section = RuntimeSection("vertical", leg=0, end_leg=1, event="right_vertical")
    try:
        Gait("walk", LEGS, phases, {"s": tuple(seq)}, section=section, cycle=True, relabel=(1, 0))
        runtime = True
    except ValueError:
        runtime = False
    try:
        t = _walk_template(biped, seq)
    except TemplateError as exc:
        assert not runtime and not _runs_walk(seq), (seq, str(exc))
        _check_refusal(exc, WALK_SEQ_LINE)
        event("refused")
        return
    assert runtime and _runs_walk(seq), seq
    event("accepted")
    assert gait_of(t.metadata()).classify(seq) == "s"


def test_property_examples_include_both_outcomes(biped):
    """The fixed sample covers accepted and refused sequences of both templates (the properties are not vacuous)."""
    for seq in (APEX_EVENTS, ("left_touchdown", "right_touchdown", "left_liftoff", "right_liftoff", "apex")):
        assert _runs_apex(seq) and _apex_template(biped, seq).sequences["s"] == seq
    with pytest.raises(TemplateError) as exc:
        _apex_template(biped, ("left_touchdown", "right_touchdown", "left_liftoff", "apex"))
    _check_refusal(exc.value, APEX_SEQ_LINE)
    assert "is incomplete: right_liftoff is missing" in str(exc.value)
    assert _runs_walk(("right_touchdown", "left_liftoff", "right_vertical"))
    assert _runs_walk(("left_liftoff", "right_touchdown", "left_touchdown", "left_liftoff", "right_vertical"))


def test_an_entry_point_whose_module_is_named_like_a_builtin_is_listed_as_shadowing(monkeypatch, capsys, tmp_path):
    """Registered as `hopper`, its generated module calls itself `slip`: `slip` stays the built-in, the module
    stays usable as `hopper`, and `stridemap models` lists the clash with the module's source."""
    edited = tmp_path / "hopper_module.py"
    edited.write_text((ROOT / "generated" / "slip.py").read_text() + "# another module, same name\n")
    module = model_mod.load_module(edited)

    class _Loads(_EntryPoint):
        def load(self):
            return module

    monkeypatch.setattr(model_mod, "_entry_points", lambda: {"hopper": _Loads("hopper", "other_pkg.hopper")})
    assert model_mod.get_model("slip") is model_mod.MODELS["slip"]
    assert model_mod.get_model("hopper").name == "slip" and model_mod.get_model("hopper") is not model_mod.MODELS["slip"]
    code, out, err = _run(["models"], capsys)
    assert code == 0 and "Traceback" not in err
    assert ("slip: shadowing refused (entry point other_pkg.hopper): registered as 'hopper', its generated module is "
            "named like the built-in 'slip'; 'slip' is the built-in (derive it again under another --name)"
            ) in out.splitlines()
