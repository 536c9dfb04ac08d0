"""docs/make_studies.py runs (quick mode: tiny grids, no dask) and writes every section and figure."""
import re
import subprocess
import sys

from conftest import ROOT


def test_studies_document_quick(tmp_path):
    out, figs, work = tmp_path / "studies.md", tmp_path / "figures", tmp_path / "work"
    cmd = [sys.executable, str(ROOT / "docs" / "make_studies.py"), "--quick", "--quiet", "--out", str(out),
           "--figures", str(figs), "--work", str(work)]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    text = out.read_text()
    assert "QUICK MODE" in text
    for heading in ("## The stability atlas", "## Leg stiffness", "## Inertia", "### Bounding or pronking",
                    "## Hip spacing", "## Design guidelines", "## Commands"):
        assert heading in text, heading
    assert "**Do our numbers support the thesis's explanation?**" in text
    assert not re.search(r"\bnan\b", text, re.IGNORECASE)
    for name in ("atlas", "stiffness", "inertia", "length", "design", "pronk_vs_bound"):
        png = figs / f"{name}.png"
        assert png.exists() and png.read_bytes()[:4] == b"\x89PNG"
        assert f"figures/{name}.png" in text
    # one store per study, complete; a second run reads them and recomputes nothing
    stores = sorted(work.glob("quick/*.zarr"))
    assert len(stores) == 5 and all((s / ".sweep" / "complete.json").exists() for s in stores)
    p2 = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert p2.returncode == 0, p2.stderr[-3000:]
    assert p2.stderr.count("already complete, nothing recomputed") == 5
    # the numbers are those of the stores: both runs write the same tables (the load line aside)
    strip = lambda t: "\n".join(ln for ln in t.splitlines() if not ln.startswith(("Machine:", "| atlas", "| stiff",
                                                                                    "| inertia", "| pronk", "| length")))
    assert strip(out.read_text()) == strip(text)
