"""docs/make_massive.py runs, writes every section and its figure, and the committed docs/massive.md is
its output (the fixed point, its eigenvalues and the massless-limit table are regression numbers)."""
import re
import subprocess
import sys

from conftest import ROOT


def _section(text, heading):
    return text.split(heading, 1)[1].split("\n## ", 1)[0]


def test_massive_document(tmp_path):
    out, figs = tmp_path / "massive.md", tmp_path / "figures"
    p = subprocess.run([sys.executable, str(ROOT / "docs" / "make_massive.py"), "--out", str(out),
                        "--figures", str(figs)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert p.returncode == 0, p.stderr
    text = out.read_text()
    for heading in ("## One stride", "## Exact Jacobians through the impacts", "## A hopping cycle and its stability",
                    "## The massless limit", "## Where strides fail"):
        assert heading in text
    assert not re.search(r"\bnan\b", text, re.IGNORECASE)
    assert (figs / "limit.png").read_bytes()[:4] == b"\x89PNG"
    committed = (ROOT / "docs" / "massive.md").read_text()
    for heading in ("## A hopping cycle and its stability", "## The massless limit", "## Where strides fail"):
        assert _section(text, heading) == _section(committed, heading)
    assert "the cycle is unstable" in committed and "A has rank 5" in committed
