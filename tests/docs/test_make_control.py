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
                    "## Rough ground", "### Step limits (k = 10 strides)", "### Random terrain",
                    "### Linear prediction from B_h", "## Energy control with the robot's hip torques",
                    "### Controllability", "### Designs and closed-loop eigenvalues",
                    "### Closed loop on the ControlledMap from perturbed states", "### Basins (θ̇ × y", "## Commands"):
        assert heading in text
    assert "stridemap control scout2 --touchdown-deg 16 12" in text and "QUICK MODE" in text
    assert not re.search(r"\bnan\b", text, re.IGNORECASE)
    assert "through the sweep engine" in text and "in this process (`run_sweep(..., local=True)`, quick mode)" in text
    assert (tmp_path / "specs" / "basin_fig310_lqr.toml").exists()   # the specs the document quotes
    assert "--step-limits 20" in text
    for name in ("eigenvalues", "basin_fig310_passive", "basin_fig310_lqr", "basin_fast_passive", "basin_slow_lqr",
                 "rough_steps", "rough_random", "robot_basins"):
        png = figs / f"{name}.png"
        assert png.exists() and png.read_bytes()[:4] == b"\x89PNG"
    # the closed-loop Fig. 3.10 LQR row: exact and finite-difference eigenvalues printed identically
    row = next(ln for ln in text.splitlines() if ln.startswith("| LQR | Q = diag"))
    cells = [c.strip() for c in row.split("|")]
    assert cells[3] == cells[5]
    # the robot's angles + torques LQR at cycle B: exact and finite-difference eigenvalues agree to the print
    row = next(ln for ln in text.splitlines() if ln.startswith("| cycle B") and "| LQR, angles + torques |" in ln)
    cells = [c.strip() for c in row.split("|")]
    assert cells[3] == cells[5] and float(cells[4]) < 1
    # the template's energy is uncontrollable (rank 3), the robot's is not (rank 4)
    assert "| template, Fig. 3.10 (passive) | touchdown angles | 3 |" in text
    assert "| robot, cycle B (unstable, ≈ 0.9 m/s) | angles + torques | 4 |" in text
