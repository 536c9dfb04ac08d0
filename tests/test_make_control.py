"""docs/make_control.py runs (quick mode) and writes every section and figure."""
import re
import subprocess
import sys

from conftest import ROOT


def test_control_document_quick(tmp_path):
    out, figs = tmp_path / "control.md", tmp_path / "figures"
    p = subprocess.run([sys.executable, str(ROOT / "docs" / "make_control.py"), "--quick", "--out", str(out),
                        "--figures", str(figs)], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr
    text = out.read_text()
    for heading in ("## What holds only for the massless-leg template", "## The Fig. 3.10 fixed point",
                    "### Perturbations of 5 % on the energy level", "## The 1 m/s family", "## Basins of attraction",
                    "## Commands"):
        assert heading in text
    assert "stridemap control scout2 --touchdown-deg 16 12" in text and "QUICK MODE" in text
    assert not re.search(r"\bnan\b", text, re.IGNORECASE)
    for name in ("eigenvalues", "basin_fig310_passive", "basin_fig310_lqr", "basin_fast_passive", "basin_slow_lqr"):
        png = figs / f"{name}.png"
        assert png.exists() and png.read_bytes()[:4] == b"\x89PNG"
    # the closed-loop Fig. 3.10 LQR row: exact and finite-difference eigenvalues printed identically
    row = next(ln for ln in text.splitlines() if ln.startswith("| LQR | Q = diag"))
    cells = [c.strip() for c in row.split("|")]
    assert cells[3] == cells[5]
