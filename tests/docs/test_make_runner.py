"""docs/make_runner.py runs (quick mode), writes every section and its figure, and the committed
docs/runner.md is the full run's output."""
import re
import subprocess
import sys

from conftest import ROOT

HEADINGS = ("## The model", "## The stable region at 5 m/s", "## Speed",
            "## Compared with Seyfarth, Geyer, Günther & Blickhan (2002)")


def test_runner_document_quick(tmp_path):
    out, figs = tmp_path / "runner.md", tmp_path / "figures"
    p = subprocess.run([sys.executable, str(ROOT / "docs" / "make_runner.py"), "--quick", "--out", str(out),
                        "--figures", str(figs)], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr
    text = out.read_text()
    for heading in HEADINGS:
        assert heading in text
    assert "$ stridemap solve examples/generated/biped_run.py --touchdown-deg 22" in text
    assert "spectral radius (without the energy eigenvalue) 0.029658: stable" in text
    assert "E = m g y + ½ m ẋ² = 1784.8 J" in text and "not* checked against its text" in text
    assert not re.search(r"\bnan\b", text, re.IGNORECASE)
    png = figs / "region.png"
    assert png.exists() and png.read_bytes()[:4] == b"\x89PNG"


def test_committed_document_is_a_full_run():
    text = (ROOT / "docs" / "runner.md").read_text()
    assert "make_runner.py`" in text and "steps of 0.5°" in text
    for heading in HEADINGS:
        assert heading in text
    assert "| 68.0 | 22.0 |" in text          # the angle of the paper's example has a stable band
    assert (ROOT / "docs" / "figures" / "runner" / "region.png").exists()
