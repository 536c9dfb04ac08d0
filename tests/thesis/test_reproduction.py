"""docs/make_reproduction.py runs (quick mode) and writes every section."""
import re
import subprocess
import sys

from conftest import ROOT


def test_reproduction_script_quick(tmp_path):
    out = tmp_path / "reproduction.md"
    p = subprocess.run([sys.executable, str(ROOT / "docs" / "make_reproduction.py"), "--quick", "--out", str(out),
                        "--no-progress"], capture_output=True, text=True, cwd=ROOT, timeout=180)
    assert p.returncode == 0, p.stderr
    text = out.read_text()
    for heading in ("## One parameter set", "## Stiffness convention", "## Summary", "## SLIP",
                    "## Scout II, touchdown angles fixed", "## Scout II, apex height and speed fixed",
                    "### Onset of passive stability", "## Figures", "## Thesis errata"):
        assert heading in text
    for cmd in ("stridemap solve slip --apex-height 1 --speed 7 --neutral",
                "stridemap solve scout2 --touchdown-deg 16 12 --guess 0.38,0,1.4,2.0944",
                "stridemap solve scout2 --apex-height 0.35 --speed 3 --pitch-rate-deg 120",
                "stridemap family scout2 --apex-height 0.35 --speed 1"):
        assert cmd in text
    assert "QUICK MODE" in text
    assert not re.search(r"\bnan\b", text, re.IGNORECASE)
    if (ROOT / "derive" / "THESIS_ERRATA.md").exists():
        assert "Errata in the thesis equations" in text
