"""General strides: the section as data, legs cycling back to swing, relabelling.

The independent check of the machinery: the same SLIP gait cut at another Poincaré section.
A template file outside the repository puts the SLIP's section at vertical leg orientation
(midstance) with the leg cycling back to swing after lift-off; the eigenvalues of a periodic
orbit do not depend on the section, so the midstance map's fixed point must have the apex map's
eigenvalue and stride time (plus the eigenvalue 0 of the extra coordinate, ẏ, and 1 of energy).
The built-in apex-to-apex strides are unchanged (tests/core/test_ground.py holds them to their digits).
"""
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from stridemap import ReturnMap, get_model
from stridemap.derive import Section, TemplateError
from stridemap.core.hybrid import HybridSystem
from stridemap.solvers.fixedpoint import fixed_touchdown
from stridemap.core.gait import Gait, Section as RuntimeSection

DEG = math.pi / 180
ROOT = Path(__file__).resolve().parents[2]

SLIP_MID = textwrap.dedent('''
    """The SLIP with its Poincare section at vertical leg orientation (midstance)."""
    import sympy as sp
    from sympy.physics.mechanics import Particle, Point, ReferenceFrame, dynamicsymbols

    from stridemap.derive import Parameter, Section, SpringLeg, Template


    def template():
        x, y, l, gamma = dynamicsymbols("x y l gamma")
        m, l0, k, b, g = sp.symbols("m l0 k b g")
        N = ReferenceFrame("N")
        O = Point("O")
        P = O.locatenew("P", x * N.x + y * N.y)
        P.set_vel(N, P.pos_from(O).dt(N))
        leg = SpringLeg("", hip=P, length=l, angle=gamma, stiffness=k, rest_length=l0, damping=b,
                        joint=(l, gamma))
        return Template(
            name="slip_mid", title="SLIP, section at midstance.", reference="the SLIP of thesis Sec. 2.4",
            inertial=N, origin=O, bodies=[Particle("mass", P, m)], cartesian=[x, y], legs=[leg],
            parameters=[Parameter(m, 80.0, "kg"), Parameter(l0, 1.0, "m"), Parameter(k, 20000.0, "N/m"),
                        Parameter(b, 0.0, "N s/m", "nonnegative"), Parameter(g, 9.81, "m/s^2")],
            gravity=g, gait="hop", sequences={"hop": ("liftoff", "touchdown", "vertical")},
            section=Section("vertical", leg=""), cycle=True, t_max=4.0)
''')


@pytest.fixture(scope="module")
def slip_mid(tmp_path_factory):
    d = tmp_path_factory.mktemp("slip_mid")
    (d / "slip_mid.py").write_text(SLIP_MID)
    from stridemap.derive import build, load_template
    build(load_template(d / "slip_mid.py"), d / "gen", log=lambda *a: None)
    return get_model(d / "gen" / "slip_mid.py")


def test_the_metadata_of_a_general_stride(slip_mid):
    meta = slip_mid.metadata
    assert meta["section"] == {"kind": "vertical", "leg": "", "event": "vertical", "end_leg": ""}
    assert meta["cycle"] is True and meta["state_names"] == ("y", "xdot", "ydot")
    assert slip_mid.gait.event_names() == ("touchdown", "liftoff", "vertical")
    assert slip_mid.gait.phase_sequence(("liftoff", "touchdown", "vertical")) == ("stance", "flight", "stance")
    hs = HybridSystem(slip_mid)
    assert [e.kind for e in hs.events] == ["touchdown", "liftoff", "section", "ground", "rearm"]
    # the built-ins keep the apex stride and its events
    assert [e.kind for e in HybridSystem(get_model("slip")).events] == ["touchdown", "liftoff", "apex", "ground",
                                                                        "retouch"]
    assert not get_model("slip").general and "cycle" not in get_model("slip").metadata


@pytest.mark.slow
def test_midstance_map_has_the_apex_maps_eigenvalues(slip_mid):
    u = [28 * DEG]
    S = ReturnMap("slip")
    apex = fixed_touchdown(S, u, [1.0, 7.0], pin=("energy", S.energy([1.0, 7.0])))
    tr = S.trajectory(apex.state, u, n=2000)        # a midstance guess on the apex orbit
    i = int(np.argmin(np.abs(tr.q[:, 0] - tr.toe[:, 0]) + 10 * (~tr.contact[:, 0])))
    guess = [tr.q[i, 1], tr.qd[i, 0], tr.qd[i, 1]]
    (lam_apex,) = [z for z in apex.stability.eigenvalues if abs(z - 1) > 1e-6]   # the non-energy one
    out = {}
    for compiled in (True, False):
        M = ReturnMap(slip_mid, compiled=compiled)
        fp = fixed_touchdown(M, u, guess, pin=("energy", apex.energy))
        assert fp.stride.sequence == ("liftoff", "touchdown", "vertical") and fp.stride.label == "hop"
        assert fp.stride.event_counts == {"touchdown": 1, "liftoff": 1}
        assert fp.stride.stride_time == pytest.approx(apex.stride.stride_time, abs=1e-10)
        assert fp.stride.x_advance == pytest.approx(apex.stride.x_advance, abs=1e-10)
        ev = np.sort(np.abs(fp.stability.eigenvalues))
        assert ev[0] < 1e-8 and abs(ev[2] - 1) < 1e-8                      # ydot collapses; energy
        assert ev[1] == pytest.approx(abs(lam_apex), abs=1e-8)               # section-independent
        assert fp.stability.spectral_radius == pytest.approx(apex.stability.spectral_radius, abs=1e-8)
        assert abs(fp.stride.energy_drift) < 1e-11
        x = fp.state
        h = 1e-6
        A = np.column_stack([(M(x + h * e, u) - M(x - h * e, u)) / (2 * h) for e in np.eye(3)])
        B = (M(x, [u[0] + h]) - M(x, [u[0] - h])) / (2 * h)
        assert np.abs(fp.stride.A - A).max() < 1e-6 and np.abs(fp.stride.B[:, 0] - B).max() < 1e-6
        out[compiled] = fp
    assert np.abs(out[True].state - out[False].state).max() < 1e-10
    assert np.abs(out[True].stride.A - out[False].stride.A).max() < 1e-7


def test_section_vocabulary_errors():
    with pytest.raises(TemplateError, match="section kind must be one of apex, vertical, stance_apex"):
        Section("sideways", leg="left")
    with pytest.raises(TemplateError, match="names its stance leg"):
        Section("vertical")
    with pytest.raises(TemplateError, match="has no leg"):
        Section("apex", leg="left")


def _template(**kw):
    from stridemap.derive import load_template
    from stridemap.derive.models import TEMPLATE_DIR
    t = load_template(TEMPLATE_DIR / "slip.py")
    args = {f: getattr(t, f) for f in ("name", "title", "reference", "inertial", "origin", "bodies", "cartesian",
                                       "legs", "parameters", "gravity", "sequences", "gait", "t_max")}
    args.update(kw)
    from stridemap.derive import Template
    return Template(**args)


def test_template_errors_name_what_to_change():
    with pytest.raises(TemplateError, match="section leg 'left' is not one of the legs"):
        _template(section=Section("vertical", leg="left"), sequences={})
    with pytest.raises(TemplateError, match="relabel must map every leg name"):
        _template(relabel={"": "x"})
    with pytest.raises(TemplateError, match="must be a tuple ending with 'vertical'"):
        _template(section=Section("vertical", leg=""))
    with pytest.raises(TemplateError, match="section 'midstance' is not supported"):
        _template(section="midstance")
    assert not _template().is_general and "cycle" not in _template().metadata()


def test_runtime_gait_checks():
    phases = {(0, 0): "f", (1, 0): "a", (0, 1): "b", (1, 1): "d"}
    sec = RuntimeSection("vertical", leg=0, end_leg=1, event="b_vertical")
    g = Gait("w", ("a", "b"), phases, {"walk": ("b_touchdown", "a_liftoff", "b_vertical")}, section=sec,
             cycle=True, relabel=(1, 0))
    assert g.general and g.section.start_pattern(2) == (1, 0) and g.section.end_pattern(2) == (0, 1)
    with pytest.raises(ValueError, match="must be made of the events"):
        Gait("w", ("a", "b"), phases, {"walk": ("b_touchdown", "apex")}, section=sec, cycle=True)
    with pytest.raises(ValueError, match="permutation"):
        Gait("w", ("a", "b"), phases, {}, section=sec, relabel=(0, 0))
    with pytest.raises(ValueError, match="section kind"):
        RuntimeSection("sideways")


@pytest.fixture(scope="module")
def biped_apex(tmp_path_factory):
    """The walker with its section at the apex of the single stance instead of vertical orientation."""
    from stridemap.derive import build, load_template
    d = tmp_path_factory.mktemp("biped_apex")
    src = (ROOT / "examples" / "templates" / "biped_walk.py").read_text()
    src = (src.replace('name="biped_walk"', 'name="biped_apex"')
           .replace('Section("vertical", leg="left")', 'Section("stance_apex", leg="left")')
           .replace('"right_vertical")', '"right_stance_apex")'))
    (d / "biped_apex.py").write_text(src)
    build(load_template(d / "biped_apex.py"), d / "gen", log=lambda *a: None)
    return get_model(d / "gen" / "biped_apex.py")


@pytest.mark.slow
def test_stance_apex_section_has_the_vertical_sections_eigenvalues(biped_apex):
    """A stance apex section: state (y, toe offset, xdot); its walking fixed point has the
    eigenvalues and step time of the same orbit cut at vertical leg orientation."""
    assert biped_apex.state_names == ("y", "left_toe_offset", "xdot")
    walk = get_model(ROOT / "examples" / "generated" / "biped_walk.py")
    u = [20 * DEG]
    ref = fixed_touchdown(ReturnMap(walk, walk.params_type(k=15000.0)), u, [0.976, 1.11, 0.0], pin=("energy", 820.0))
    x = np.array([0.975, 0.01, 1.11])          # a stride that starts with the toe 1 cm ahead of the hip
    out = {}
    for compiled in (True, False):
        P = ReturnMap(biped_apex, biped_apex.params_type(k=15000.0), compiled=compiled)
        p = P.params
        l = math.hypot(0.01, 0.975)
        assert P.energy(x) == pytest.approx(0.5 * p.m * 1.11 ** 2 + p.m * p.g * 0.975 + 0.5 * p.k * (1 - l) ** 2)
        s = P.evaluate(x, u)
        assert s.sequence == ("right_touchdown", "left_liftoff", "right_stance_apex") and abs(s.energy_drift) < 1e-11
        h = 1e-6
        A = np.column_stack([(P(x + h * e, u) - P(x - h * e, u)) / (2 * h) for e in np.eye(3)])
        B = (P(x, [u[0] + h]) - P(x, [u[0] - h])) / (2 * h)
        assert np.abs(s.A - A).max() < 1e-6 and np.abs(s.B[:, 0] - B).max() < 1e-6
        fp = fixed_touchdown(P, u, [0.976, 0.0, 1.11], pin=("energy", 820.0))
        assert abs(fp.state[1]) < 1e-10                   # symmetric walking: the stance apex is at vertical
        assert np.sort_complex(fp.stability.eigenvalues) == pytest.approx(
            np.sort_complex(ref.stability.eigenvalues), abs=1e-8)
        assert fp.stride.stride_time == pytest.approx(ref.stride.stride_time, abs=1e-10)
        out[compiled] = s
    assert np.abs(out[True].next - out[False].next).max() < 1e-10
    assert np.abs(out[True].A - out[False].A).max() < 1e-7
