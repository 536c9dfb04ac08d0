"""The monopod example template (examples/templates/monopod.py).

A rigid torso on one spring leg whose hip is a distance d below the centre of mass, used only
through the public API and the registered name ``monopod`` (package ``stridemap-examples``).
Independent checks: exact A, B against central finite differences; compiled against
interpreted; energy conservation; one stride against hand-written Newton–Euler equations
integrated by scipy; the fixed point's eigenvalues against those of a finite-difference A;
at d = 0 the thesis's SLIP (Sec. 3.3 neutral angle 28.75°, a 0.25° grid) and the built-in
``slip``; at d ≠ 0 Hyon & Emura's statement that passive one-legged running is unstable with
the instability growing with speed (docs/monopod.md, Sec. 4).
"""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import ROOT
from stridemap import ReturnMap, get_model
from stridemap.cli.app import main
from stridemap.solvers.fixedpoint import fixed_touchdown, neutral_angle
from stridemap.solvers.stability import analyse

DEG = math.pi / 180
TEMPLATE = ROOT / "examples" / "templates" / "monopod.py"
GENERATED = ROOT / "examples" / "generated"
STRIDES = [([1.1, 0.0, 5.0, 0.0], [25 * DEG]), ([1.12, 0.03, 3.5, -0.4], [19 * DEG]),
           ([1.05, -0.05, 4.2, 0.6], [24 * DEG])]
#: the default-parameter fixed point of docs/monopod.md Sec. 3 (touchdown 22°, apex height 1.1 m)
FP22 = dict(touchdown=22 * DEG, y=1.1)


@pytest.fixture(scope="module")
def model():
    return get_model("monopod")


@pytest.fixture(scope="module")
def P(model):
    return ReturnMap(model)


@pytest.fixture(scope="module")
def fp22(P):
    return fixed_touchdown(P, [FP22["touchdown"]], [1.1, 0.0, 4.5, 0.07], pin=("y", FP22["y"]))


def _json(capsys, argv):
    code = main(argv)
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


# -- registration and the command line ----------------------------------------------------------------
def test_registered_by_name_through_the_examples_package(model):
    assert model.source == "entry point stridemap_examples.monopod"
    assert model.state_names == ("y", "theta", "xdot", "thetadot")
    assert model.input_names == ("touchdown_angle",)
    assert model.pitch_state == "theta" and model.nlegs == 1
    # capabilities, not names: one leg on a pitching body has neither the neutral nor the symmetric scheme
    assert not model.has_neutral_angle and not model.has_symmetric_scheme
    assert str(model.params_type()) == "MonopodParams(m=80.0, I=7.2, d=0.1, l0=1.0, k=20000.0, b=0.0, g=9.81, tau=0.0)"
    with pytest.raises(ValueError, match="'I'"):
        model.params_type(I=-1.0)


def test_models_lists_the_monopod(capsys):
    d = {m["name"]: m for m in _json(capsys, ["models", "--json"])["models"]}
    m = d["monopod"]
    assert m["source"] == "entry point stridemap_examples.monopod"
    assert [p["name"] for p in m["params"]] == ["m", "I", "d", "l0", "k", "b", "g", "tau"]
    assert m["neutral_angle"] is False and m["symmetric_scheme"] is False


def test_map_by_name_by_template_path_and_by_generated_path_agree(capsys):
    common = ["--state", "1.1,0,5,0", "--touchdown-deg", "25", "--json"]
    ref = _json(capsys, ["map", "monopod", *common])
    for path in (TEMPLATE, GENERATED / "monopod.py"):
        got = _json(capsys, ["map", str(path), *common])
        np.testing.assert_allclose(list(got["next"].values()), list(ref["next"].values()), rtol=0, atol=1e-12)
        np.testing.assert_allclose(got["A"], ref["A"], rtol=0, atol=1e-10)
    assert ref["sequence"] == ["touchdown", "liftoff", "apex"] and ref["sequence_label"] == "hop"
    assert np.shape(ref["A"]) == (4, 4) and np.shape(ref["B"]) == (4, 1)


def test_solve_by_name_and_by_path(capsys):
    common = ["--touchdown-deg", "22", "--guess", "1.1,0,4.5,0.07", "--pin", "y=1.1", "--json"]
    a = _json(capsys, ["solve", "monopod", *common])
    b = _json(capsys, ["solve", str(TEMPLATE), *common])
    np.testing.assert_allclose(list(a["state"].values()), list(b["state"].values()), rtol=0, atol=1e-10)
    assert list(a["state"]) == ["y", "theta", "xdot", "thetadot"]
    assert a["scheme"] == "fixed_touchdown" and a["verdict"] == "unstable"


def test_template_docstring_example_runs():
    import doctest
    from stridemap.core.model import load_module
    mod = load_module(TEMPLATE)
    assert doctest.testmod(mod, optionflags=doctest.ELLIPSIS).failed == 0 and mod.template.__doc__


def test_generated_module_is_byte_identical_on_rerun(tmp_path):
    env = dict(os.environ, PYTHONHASHSEED="321")
    r = subprocess.run([sys.executable, "-m", "stridemap", "derive", str(TEMPLATE), "--out", str(tmp_path)],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    for rel in ("monopod.py", "equations/monopod.json"):
        assert (tmp_path / rel).read_bytes() == (GENERATED / rel).read_bytes(), f"examples/generated/{rel} is stale"


# -- the map: exact Jacobians, both paths, energy, an independent integration --------------------------
@pytest.mark.parametrize("x, u", STRIDES)
def test_A_and_B_against_central_differences(P, x, u):
    s = P.evaluate(x, u)
    h = 1e-6
    A = np.empty((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        A[:, j] = (P.evaluate(np.add(x, e), u, jacobian=False).next
                   - P.evaluate(np.subtract(x, e), u, jacobian=False).next) / (2 * h)
    B = (P.evaluate(x, [u[0] + h], jacobian=False).next - P.evaluate(x, [u[0] - h], jacobian=False).next) / (2 * h)
    np.testing.assert_allclose(s.A, A, rtol=0, atol=2e-6 * max(1.0, np.abs(A).max()))
    np.testing.assert_allclose(s.B[:, 0], B, rtol=0, atol=2e-6 * max(1.0, np.abs(B).max()))


@pytest.mark.parametrize("x, u", STRIDES[:2])
def test_compiled_equals_interpreted(model, P, x, u):
    if not P.compiled:
        pytest.fail("the compiled driver is not available (a C compiler is needed for this test)")
    Q = ReturnMap(model, compiled=False)
    a, b = P.evaluate(x, u), Q.evaluate(x, u)
    np.testing.assert_allclose(a.next, b.next, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.A, b.A, rtol=0, atol=1e-7)
    np.testing.assert_allclose(a.B, b.B, rtol=0, atol=1e-7)
    assert a.sequence == b.sequence


@pytest.mark.parametrize("x, u", STRIDES)
def test_energy_is_conserved_without_damping_and_lost_with_it(model, P, x, u):
    s = P.evaluate(x, u)
    assert abs(P.energy(s.next) - P.energy(x)) < 1e-9 * P.energy(x)
    assert abs(s.energy_drift) < 1e-9
    D = ReturnMap(model, model.params_type(b=20.0))
    sd = D.evaluate(x, u)
    assert D.energy(sd.next) < D.energy(x) - 1.0       # the damper takes energy out


def _newton_euler_stride(x, gamma, p):
    """One apex-to-apex stride from hand-written Newton–Euler equations (scipy DOP853).

    Torso C = (x, y), pitch θ; hip H = C − d (−sin θ, cos θ); in stance the toe T is pinned and
    the leg force F = k (l0 − |H − T|) acts along u = (H − T)/|H − T|:
    m ẍ = F u_x, m ÿ = F u_y − m g, I θ̈ = (H − C) × F u = F d (sin θ u_y + cos θ u_x).
    """
    m, I, d, l0, k, g = p.m, p.I, p.d, p.l0, p.k, p.g
    y, th, xd, thd = x
    z0 = np.array([0.0, y, th, xd, 0.0, thd])
    opts = dict(method="DOP853", rtol=1e-12, atol=1e-12, max_step=0.01)

    def flight(t, z):
        return [z[3], z[4], z[5], 0.0, -g, 0.0]

    def touchdown(t, z):
        return z[1] - d * math.cos(z[2]) - l0 * math.cos(gamma)
    touchdown.terminal, touchdown.direction = True, -1
    r = solve_ivp(flight, (0, 2), z0, events=touchdown, **opts)
    z1 = r.y_events[0][0]
    toe = z1[0] + d * math.sin(z1[2]) + l0 * math.sin(gamma)

    def hip(z):
        return np.array([z[0] + d * math.sin(z[2]), z[1] - d * math.cos(z[2])])

    def stance(t, z):
        hx, hy = hip(z)
        rx, ry = hx - toe, hy
        ln = math.hypot(rx, ry)
        F = k * (l0 - ln)
        ux, uy = rx / ln, ry / ln
        return [z[3], z[4], z[5], F * ux / m, F * uy / m - g, F * d * (math.sin(z[2]) * uy + math.cos(z[2]) * ux) / I]

    def liftoff(t, z):
        hx, hy = hip(z)
        return math.hypot(hx - toe, hy) - l0
    liftoff.terminal, liftoff.direction = True, 1
    r = solve_ivp(stance, (0, 2), z1, events=liftoff, **opts)
    z2 = r.y_events[0][0]

    def apex(t, z):
        return z[4]
    apex.terminal, apex.direction = True, -1
    r = solve_ivp(flight, (0, 2), z2, events=apex, **opts)
    z3 = r.y_events[0][0]
    return np.array([z3[1], z3[2], z3[3], z3[5]])


@pytest.mark.parametrize("x, u", STRIDES)
def test_stride_equals_hand_written_newton_euler(P, x, u):
    np.testing.assert_allclose(P.evaluate(x, u, jacobian=False).next, _newton_euler_stride(x, u[0], P.params),
                               rtol=0, atol=1e-8)


# -- passive fixed points --------------------------------------------------------------------------------
def test_fixed_point_and_its_eigenvalues(P, fp22):
    fp = fp22
    assert fp.full_residual < 1e-11
    np.testing.assert_allclose(fp.state, [1.1, 0.0, 4.4773416, 4.05832 * DEG], rtol=0, atol=2e-7)
    assert abs(fp.liftoff[0] + fp.touchdown[0]) < 1e-10      # symmetric stance: lift-off = −touchdown
    ev = np.sort(np.abs(fp.stability.eigenvalues))[::-1]
    np.testing.assert_allclose(ev, [3.832315, 1.0, 0.929761, 0.267918], rtol=0, atol=2e-6)
    assert fp.stability.verdict == "unstable"
    # the eigenvalues of a finite-difference A at the fixed point (independent of the exact A)
    x, u, h = fp.state, fp.touchdown, 1e-6
    A = np.column_stack([(P.evaluate(x + h * e, u, jacobian=False).next
                          - P.evaluate(x - h * e, u, jacobian=False).next) / (2 * h) for e in np.eye(4)])
    fd = np.sort(np.abs(np.linalg.eigvals(A)))[::-1]
    np.testing.assert_allclose(fd, ev, rtol=0, atol=5e-5)


# -- the comparison with the sources -------------------------------------------------------------------
def test_hip_at_the_centre_of_mass_is_the_thesis_slip(model):
    """d = 0: the neutral angle from (1 m, 0, 7 m/s, 0) is the SLIP's (thesis Sec. 3.3: 28.75°, a
    0.25° grid; exact 28.8678°, docs/reproduction.md) and the pitch block of A is [[1, T], [0, 1]]."""
    P0 = ReturnMap(model, model.params_type(d=0.0))
    x = np.array([1.0, 0.0, 7.0, 0.0])
    g = 28.0 * DEG
    for _ in range(12):                                    # Newton on xdot' - xdot with the exact B
        s = P0.evaluate(x, [g])
        g -= (s.next[2] - x[2]) / s.B[2, 0]
    s = P0.evaluate(x, [g])
    np.testing.assert_allclose(s.next, x, rtol=0, atol=1e-10)
    slip = float(neutral_angle(ReturnMap("slip"), 1.0, 7.0).touchdown[0])
    assert abs(g - slip) < 1e-9
    assert abs(g / DEG - 28.8678) < 5e-5
    assert abs(g / DEG - 28.75) < 0.125                    # the thesis's value is the nearest 0.25° grid point
    np.testing.assert_allclose(s.A[np.ix_([1, 3], [1, 3])], [[1.0, s.stride_time], [0.0, 1.0]], rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def families(model):
    out = {}
    for d in (0.1, 0.05):
        P = ReturnMap(model, model.params_type(d=d))
        guess, rows = [1.1, 0.0, 2.0, 0.0], []
        for a in range(14, 27, 2):
            fp = fixed_touchdown(P, [a * DEG], guess, pin=("y", 1.1))
            rows.append((fp.state[2], fp.stability.spectral_radius))
            guess = fp.state
        out[d] = np.array(rows)
    return out


@pytest.mark.parametrize("d", [0.1, 0.05])
def test_offset_hip_running_is_unstable_and_more_so_when_faster(families, d):
    """Hyon & Emura: passive one-legged running gaits are unstable and the instability grows with
    speed. Here with the hip below the centre of mass (docs/monopod.md, Sec. 4.2)."""
    v, rho = families[d].T
    assert np.all(np.diff(v) > 0)
    assert np.all(rho > 1.5)
    assert np.all(np.diff(rho) > 0)


def test_offset_is_what_destabilises_the_pitch(model):
    """At d = 0 the pitch pair is exactly (1, 1) and the SLIP's eigenvalue is stable at 6.2 m/s;
    the offset turns the same gait unstable."""
    rho = {}
    for d in (0.0, 0.1):
        P = ReturnMap(model, model.params_type(d=d))
        fp = fixed_touchdown(P, [28 * DEG], [1.1, 0.0, 6.5, 0.0], pin=("y", 1.1))
        rho[d] = fp.stability
    assert rho[0.0].verdict == "marginal" and rho[0.1].verdict == "unstable"
    lam = np.sort(np.abs(rho[0.0].eigenvalues))
    np.testing.assert_allclose(lam[1:], 1.0, atol=1e-7)   # energy + the pitch pair
    assert lam[0] < 0.9                                   # the SLIP's own eigenvalue


# -- the generated document ------------------------------------------------------------------------------
def test_make_monopod_writes_the_document(tmp_path):
    out, figs = tmp_path / "monopod.md", tmp_path / "figures" / "monopod"
    r = subprocess.run([sys.executable, str(ROOT / "docs" / "make_monopod.py"), "--out", str(out),
                        "--figures", str(figs)], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    for heading in ("## 1. The template", "## 2. By name and by path", "## 3. Passive fixed points",
                    "### 4.1 Hip at the centre of mass", "### 4.2 Offset hip"):
        assert heading in text
    assert "| neutral angle at (1 m, 7 m/s) | 28.75° | 28.867830° | 28.867830° |" in text
    assert "**Unstable: agrees.**" in text and "nan" not in text.lower()
    assert (figs / "spectral_radius.png").read_bytes()[:4] == b"\x89PNG"
    assert "](figures/monopod/spectral_radius.png)" in text
    committed = (ROOT / "docs" / "monopod.md").read_text()
    assert committed.split("## 2.")[0] == text.split("## 2.")[0]      # docs/monopod.md is not stale
