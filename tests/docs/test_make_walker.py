"""docs/make_walker.py runs (quick mode), writes every section and figure, and the committed
docs/walker.md is the full run's output (its stable fixed point is the one the test suite checks)."""
import re
import subprocess
import sys

from conftest import ROOT


def test_walker_document_quick(tmp_path):
    out, figs = tmp_path / "walker.md", tmp_path / "figures"
    p = subprocess.run([sys.executable, str(ROOT / "docs" / "make_walker.py"), "--quick", "--out", str(out),
                        "--figures", str(figs)], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr
    text = out.read_text()
    for heading in ("## Walking fixed points at E = 820 J, k = 20 kN/m", "## A stable walking fixed point",
                    "## The region of stable walking at E = 820 J", "## Compared with the published results"):
        assert heading in text
    assert "--quick" in text and "$ stridemap solve biped_walk --touchdown-deg 20" in text
    assert "spectral radius (without the energy eigenvalue) 0.917708: stable" in text
    assert not re.search(r"\bnan\b", text, re.IGNORECASE)
    for name in ("region", "stride"):
        png = figs / f"{name}.png"
        assert png.exists() and png.read_bytes()[:4] == b"\x89PNG"


def test_committed_document_is_a_full_run():
    text = (ROOT / "docs" / "walker.md").read_text()
    assert "make_walker.py`)" in text and "--quick" not in text
    assert "spectral radius without the energy eigenvalue 0.917708: **stable**" in text
    # the k = 19 kN/m gap of the 0.5-degree grid is resolved by the finer search (tests/oracles/test_walker_peer.py)
    assert re.search(r"k = 19 kN/m has no stable cell on the grid .* finds stable symmetric walking for "
                     r"γ_td = 16\.7\d° to 16\.9\d°.* not a hole in the band", text)
    for name in ("region", "stride"):
        assert (ROOT / "docs" / "figures" / "walker" / f"{name}.png").exists()
