"""`make figures` (quick subset): every figure is written, non-empty, with its data."""
import csv
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import DEG, ROOT

EXPECTED = [
    "fig3_4_slip_convergence", "fig3_5_slip_leg", "fig3_7_slip_speed_vs_angle", "fig3_10_states", "fig3_11_legs",
    "fig4_1_family_1mps", "fig4_2_snapshots", "fig4_3_families", "fig4_4_families_angles",
    "fig4_5_energy_ellipses", "fig4_6_root_locus", "fig4_7_eigenvalue_vs_speed", "fig4_8_eigenvalue_vs_height",
    "stability_map",
]


@pytest.fixture(scope="module")
def quick_figures(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "stridemap.thesis.figures", "--out", str(out), "--quick", "--no-progress"],
                       capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr
    return out, time.perf_counter() - t0


@pytest.mark.parametrize("stem", EXPECTED)
def test_png_and_csv_written(quick_figures, stem):
    out, _ = quick_figures
    png, data = out / f"{stem}.png", out / f"{stem}.csv"
    assert png.stat().st_size > 5000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(data) as fh:
        rows = list(csv.reader(fh))
    assert len(rows) >= 3 and all(len(r) == len(rows[0]) for r in rows)


def test_animation_has_frames(quick_figures):
    from PIL import Image
    out, _ = quick_figures
    with Image.open(out / "bound_stable.gif") as im:
        assert im.n_frames >= 8
    assert (out / "bound_stable.csv").stat().st_size > 0


def test_fig37_simulated_data(quick_figures):
    out, _ = quick_figures
    with open(out / "fig3_7_slip_speed_vs_angle_simulated.csv") as fh:
        rows = list(csv.DictReader(fh))
    conv = [r for r in rows if r["outcome"] == "converged"]
    assert conv and all(float(r["xdot_converged_mps"]) > 4 for r in conv)


def test_family_data_locates_sequence_switch(scout2):
    from stridemap.solvers.continuation import symmetric_family
    from stridemap.thesis.reproduction import FamilyData
    fam = symmetric_family(scout2, 0.35, 1.0, thetadot_start=150 * DEG, thetadot_max=190 * DEG, max_points=12,
                           step_max=0.1)
    fd = FamilyData.from_family(fam)
    sw = [s for s in fd.switches if s["frm"] == "double_stance" and s["to"] == "mid_flight"]
    assert len(sw) == 1
    k = sw[0]["index"]
    assert fd.thetadot[k - 1] <= sw[0]["thetadot"] <= fd.thetadot[k]
    # the coincidence of front touchdown and back lift-off (bisected in the peer findings: 164.7625 deg/s)
    assert abs(sw[0]["thetadot"] / DEG - 164.7625) < 0.5


def test_slip_energy_curve_stable_branch(slip):
    from stridemap.thesis.reproduction import slip_energy_curve
    c = slip_energy_curve(slip, 7.0, dv=0.05)
    lo, hi = np.degrees(c.stable_range)
    assert 24 < lo < 25 and 30 < hi < 30.2          # stable from lambda = -1 to lambda = +1
    assert abs(np.degrees(c.fold[0]) - hi) < 0.01
    assert c.check_pin < 1e-8                       # the energy pin gives the same fixed points
