"""The runtime gait of a flight apex that names the leg stepping next (Section.next_leg): the
section as data, the sequence rule shared with derive, the contact state at the start."""
import math
from pathlib import Path

import numpy as np
import pytest

from stridemap import get_model
from stridemap.core.gait import Gait, Section, gait_of
from stridemap.core.hybrid import HybridSystem
from stridemap.util.sequence import sequence_problem

ROOT = Path(__file__).resolve().parents[2]
PHASES = {(0, 0): "flight", (1, 0): "left_stance", (1, 1): "double_stance", (0, 1): "right_stance"}
LEGS = ("left", "right")
STEP = ("right_touchdown", "right_liftoff", "apex")


def _gait(seq, **kw):
    sec = Section("apex", next_leg=1, end_next_leg=0)
    return Gait("run", LEGS, PHASES, {"s": seq}, section=sec, cycle=kw.get("cycle", True), relabel=(1, 0))


def test_the_section_names_the_next_leg_only_at_an_apex():
    sec = Section("apex", next_leg=1, end_next_leg=0)
    assert sec.start_pattern(2) == (0, 0) == sec.end_pattern(2)
    assert [sec.waiting(i) for i in range(2)] == [True, False] and not Section().waiting(0)
    with pytest.raises(ValueError, match="only an apex section names the leg that steps next"):
        Section("vertical", leg=0, end_leg=1, event="right_vertical", next_leg=1, end_next_leg=0)
    with pytest.raises(ValueError, match="only an apex section"):
        Section("apex", next_leg=1)


def test_a_runners_step_is_a_gait_and_the_rule_refuses_what_derive_refuses():
    g = _gait(STEP)
    assert g.general and g.classify(STEP) == "s"
    assert g.phase_sequence(STEP) == ("flight", "right_stance", "flight")
    with pytest.raises(ValueError, match="incomplete: right_touchdown is missing"):
        _gait(("apex",))
    with pytest.raises(ValueError, match="'left_touchdown' before 'right_touchdown'"):
        _gait(("left_touchdown", "left_liftoff", "apex"))
    with pytest.raises(ValueError, match="with right in stance"):
        _gait(("right_touchdown", "apex"))
    # two steps in one stride (the other leg armed again after the right one touched down)
    two = ("right_touchdown", "right_liftoff", "left_touchdown", "left_liftoff", "apex")
    assert _gait(two).classify(two) == "s"


def test_sequence_problem_without_next_leg_is_unchanged():
    apex = ("left_touchdown", "left_liftoff", "right_touchdown", "right_liftoff", "apex")
    assert sequence_problem("a", apex, LEGS) is None
    assert "incomplete: right_touchdown, right_liftoff are missing" in sequence_problem("a", apex[:2] + ("apex",), LEGS)
    assert sequence_problem("a", STEP, LEGS, cycle=True, complete=False, next_leg=1) is None


def test_the_metadata_gives_the_gait_and_the_start_state():
    model = get_model(ROOT / "examples" / "generated" / "biped_run.py")
    g = gait_of(model.metadata)
    assert g == model.gait and g.section == Section("apex", None, None, "apex", 1, 0)
    hs = HybridSystem(model)
    assert [e.name for e in hs.events if e.kind == "section"] == ["apex"]
    pv = model.param_vector(model.params_type())
    z = hs.initial_vector([1.0, 5.0], pv, [22 * math.pi / 180, 0.0, 0.0])
    modes = [z[hs.index[f"mode{i}"]] for i in range(2)]
    assert modes == [2, 0]                         # the left leg waits, the right one is armed
    assert [z[hs.index[f"t_lo{i}"]] for i in range(2)] == [-1, -1]
    assert np.allclose(z[:4], [0, 1.0, 5.0, 0])


def test_shared_touchdown_at_the_apex_runs_both_legs_as_one(tmp_path):
    """The runner's template cut at the flight apex with no next leg, cycling or relabelling and one
    shared angle (the combination derive once accepted and the runtime could not read: the section
    names no leg): both legs at the one hip touch down and lift off together, the SLIP with 2 k."""
    from stridemap import ReturnMap
    from stridemap.derive import build, load_template
    src = (ROOT / "examples" / "templates" / "biped_run.py").read_text()
    src = (src.replace('name="biped_run"', 'name="biped_pronk"')
              .replace('section=Section("apex", next_leg="right"),', 'section="apex",')
              .replace("cycle=True,", "").replace('relabel={"left": "right", "right": "left"},', "")
              .replace('sequences={"running": ("right_touchdown", "right_liftoff", "apex")},',
                       'sequences={"pronk": ("left_touchdown", "right_touchdown", "left_liftoff", "right_liftoff", '
                       '"apex")},'))
    (tmp_path / "biped_pronk.py").write_text(src)
    build(load_template(tmp_path / "biped_pronk.py"), tmp_path / "out", log=lambda *a: None)
    model = get_model(tmp_path / "out" / "biped_pronk.py")
    assert not model.gait.general and model.gait.section == Section() and model.touchdown_inputs == (0, 0)
    slip = get_model("slip")
    x, u = [1.0, 5.0], [20 * math.pi / 180]
    s = ReturnMap(model, model.params_type(k=10000.0)).evaluate(x, u)
    r = ReturnMap(slip, slip.params_type(k=20000.0, m=80.0, l0=1.0)).evaluate(x, u)
    assert np.abs(s.next - r.next).max() < 1e-12 and np.abs(s.A - r.A).max() < 1e-8 and s.B.shape == (2, 1)
