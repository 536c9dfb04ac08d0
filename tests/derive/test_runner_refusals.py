"""Derive-time refusals of the flight-apex section that names the leg stepping next, each naming
the template line where the offending word is written (variants of examples/templates/biped_run.py)."""
import re
from pathlib import Path

import pytest

from stridemap.cli.app import main
from stridemap.derive import TemplateError, load_template

ROOT = Path(__file__).resolve().parents[2]
RUNNER = ROOT / "examples" / "templates" / "biped_run.py"
SOURCE = RUNNER.read_text()
SECTION = 'section=Section("apex", next_leg="right"),'
SEQUENCES = 'sequences={"running": ("right_touchdown", "right_liftoff", "apex")},'


def _line(src: str, text: str) -> int:
    return next(n for n, line in enumerate(src.splitlines(), 1) if text in line)


def _variant(tmp_path, old, new) -> tuple[Path, str]:
    assert old in SOURCE, old
    src = SOURCE.replace(old, new)
    path = tmp_path / "t.py"
    path.write_text(src)
    return path, src


#: name -> (old text, new text, text on the line the message names, message regex)
CASES = {
    "next-leg-without-cycle": ("cycle=True,", "cycle=False,", SECTION,
                               r"Section\('apex', next_leg='right'\) needs cycle=True"),
    "next-leg-without-relabel": ('relabel={"left": "right", "right": "left"},', "", SECTION,
                                 r"needs a relabel that moves 'right' .*steps every stride"),
    "relabel-that-keeps-the-next-leg": ('relabel={"left": "right", "right": "left"},',
                                        'relabel={"left": "left", "right": "right"},', "relabel=",
                                        r"needs a relabel that moves 'right'"),
    "unknown-next-leg": (SECTION, 'section=Section("apex", next_leg="middle"),', SECTION[:8],
                         r"section next_leg 'middle' is not one of the legs \['left', 'right'\]"),
    "relabel-at-the-apex-without-next-leg": (SECTION + "\n        cycle=True,", 'section="apex",', "relabel=",
                                             r"relabel with the flight-apex section needs the leg that steps next"),
    "cycle-at-the-apex-without-next-leg": (SECTION + "\n", "", "cycle=True",
                                           r"cycle with the flight-apex section needs the leg that steps next"),
    "the-next-legs-step-left-out": (SEQUENCES, 'sequences={"running": ("apex",)},', "sequences=",
                                    r"sequence 'running' is incomplete: right_touchdown is missing \(the stride is "
                                    r"a step of the right leg, next_leg"),
    "the-other-leg-first": (SEQUENCES, 'sequences={"running": ("left_touchdown", "left_liftoff", "apex")},',
                            "sequences=", r"'left_touchdown' before 'right_touchdown': the stride is a step of the "
                                          r"right leg \(next_leg\)"),
    "ends-in-stance": (SEQUENCES, 'sequences={"running": ("right_touchdown", "apex")},', "sequences=",
                       r"reaches 'apex' with right in stance; the section needs no leg in stance"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_refused_naming_the_line(tmp_path, case):
    old, new, where, regex = CASES[case]
    path, src = _variant(tmp_path, old, new)
    with pytest.raises(TemplateError) as exc:
        load_template(path)
    msg = str(exc.value)
    assert len(msg.splitlines()) == 1
    assert msg.startswith(f"{path}:{_line(src, where)}: biped_run: "), msg
    assert re.search(regex, msg), msg


def test_next_leg_is_for_the_flight_apex(tmp_path):
    path, src = _variant(tmp_path, SECTION, 'section=Section("vertical", leg="left", next_leg="right"),')
    with pytest.raises(TemplateError, match=r"t\.py:\d+: .*next_leg is for the flight apex; a 'vertical' section "
                                            r"names its stance leg"):
        load_template(path)


def test_the_command_line_refusal_is_one_line_with_the_line(tmp_path, capsys):
    path, src = _variant(tmp_path, "cycle=True,", "cycle=False,")
    code = main(["derive", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert f"t.py:{_line(src, SECTION)}: biped_run: " in err and not (tmp_path / "out").exists()


def test_shared_touchdown_at_the_apex_without_a_next_leg_is_the_apex_stride(tmp_path):
    """One shared angle and every leg stepping once, apex to apex: not a general stride (no relabel)."""
    path, _ = _variant(tmp_path, SECTION + "\n        cycle=True,\n        relabel={\"left\": \"right\", \"right\": \"left\"},",
                       'section="apex",')
    src = path.read_text().replace(SEQUENCES, 'sequences={"pronk": ("left_touchdown", "right_touchdown", '
                                              '"left_liftoff", "right_liftoff", "apex")},')
    path.write_text(src)
    t = load_template(path)
    meta = t.metadata()
    assert meta["section"]["kind"] == "apex" and meta["relabel"] is None and not meta["cycle"]
    assert meta["touchdown_inputs"] == (0, 0)
