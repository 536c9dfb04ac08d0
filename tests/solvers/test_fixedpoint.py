"""Fixed points against the published numbers and the independent scipy peer."""
import math

import numpy as np
import pytest

from conftest import DEG
from stridemap import NoConvergenceError, ReturnMap
from stridemap.solvers.fixedpoint import fixed_touchdown, neutral_angle, pronking_guess, symmetric

THESIS_GUESS = [0.38, 0.0, 1.4, 120 * DEG]


@pytest.fixture(scope="module")
def fig310(scout2):
    return fixed_touchdown(scout2, [16 * DEG, 12 * DEG], THESIS_GUESS)


def test_slip_neutral_angle_at_7_mps(slip, peer):
    fp = neutral_angle(slip, 1.0, 7.0)
    deg = math.degrees(fp.touchdown[0])
    ref = math.degrees(peer.slip_neutral_angle(1.0, 7.0)["gamma"] if isinstance(
        peer.slip_neutral_angle(1.0, 7.0), dict) else peer.slip_neutral_angle(1.0, 7.0))
    assert abs(deg - ref) < 1e-6
    # thesis prints 28.75 deg (a 0.25 deg grid); we compute 28.8678 deg
    assert abs(deg - 28.75) < 0.25
    assert fp.full_residual < 1e-12
    assert fp.liftoff[0] == pytest.approx(-fp.touchdown[0], abs=1e-10)  # symmetric stance


def test_fig_3_10_fixed_point(fig310):
    y, th, xd, thd = fig310.state
    assert fig310.residual <= 1e-12
    assert y == pytest.approx(0.32, abs=0.01)
    assert xd == pytest.approx(1.42, abs=0.02)
    assert math.degrees(thd) == pytest.approx(143.75, abs=0.5)
    assert abs(th) < 1e-10
    gb, gf = fig310.touchdown
    gb_lo, gf_lo = fig310.liftoff
    assert abs(gb + gf_lo) < 1e-10 and abs(gf + gb_lo) < 1e-10  # Eq. 3.26
    assert fig310.stride.label == "double_stance"
    assert fig310.stability.unit_eigenvalue == pytest.approx(1.0, abs=1e-8)


def test_fig_3_10_converges_quadratically(fig310):
    h = fig310.history
    assert fig310.iterations <= 8
    # quadratic: once small, each residual is at most ~ C * previous^2
    small = [r for r in h if r < 1e-2]
    for a, b in zip(small, small[1:]):
        assert b <= max(1e-12, 50 * a * a)


def test_fig_3_10_agrees_with_the_scipy_peer(scout2, peer, fig310):
    ref = peer.scout2_map(fig310.state, fig310.touchdown)
    assert np.max(np.abs(np.asarray(ref["next"]) - fig310.state)) < 1e-9


@pytest.mark.parametrize("pin", [("y", 0.33), ("xdot", 1.40), ("energy", 85.5), ("thetadot", 2.45)])
def test_pins_select_the_family_member(scout2, pin):
    fp = fixed_touchdown(scout2, [16 * DEG, 12 * DEG], THESIS_GUESS, pin=pin)
    name, value = pin
    got = fp.energy if name == "energy" else fp.state[scout2.model.state_names.index(name)]
    assert got == pytest.approx(value, abs=1e-10)
    assert fp.full_residual < 1e-11


def test_symmetric_scheme_is_a_true_fixed_point(scout2):
    fp = symmetric(scout2, 0.35, 3.0, 120 * DEG)
    assert fp.residual < 1e-11
    assert fp.full_residual < 1e-9  # Eq. 4.5: y' = y and xdot' = xdot follow
    assert fp.touchdown[0] > fp.touchdown[1]
    assert fp.stability.unit_eigenvalue == pytest.approx(1.0, abs=1e-8)


def test_pronking_limit_is_an_exact_fixed_point(scout2):
    th, gb, gf = pronking_guess(scout2, 0.35, 2.0)
    s = scout2.evaluate([0.35, 0.0, 2.0, 0.0], [gb, gf], jacobian=False)
    assert np.max(np.abs(s.next - [0.35, 0.0, 2.0, 0.0])) < 1e-9


def test_slip_fixed_point_on_an_energy_level(slip):
    E = slip.energy([1.0, 7.0])
    fp = fixed_touchdown(slip, [26 * DEG], [1.0, 7.0], pin=("energy", E))
    assert fp.energy == pytest.approx(E, rel=1e-12)
    assert fp.state[1] == pytest.approx(7.1, abs=0.05)   # Fig. 3.4 speed at convergence
    assert fp.stability.stable


def test_inadmissible_guess_is_reported(scout2):
    with pytest.raises(NoConvergenceError, match="initial guess is not admissible.*toe stub") as ei:
        fixed_touchdown(scout2, [16 * DEG, 12 * DEG], [0.2, 0.0, 1.4, 2.0])
    assert ei.value.iterations == 0


def test_non_convergence_carries_history(scout2):
    with pytest.raises(NoConvergenceError, match="after 2 iterations") as ei:
        fixed_touchdown(scout2, [16 * DEG, 12 * DEG], THESIS_GUESS, maxiter=2)
    assert len(ei.value.residuals) == 3 and ei.value.residuals[-1] < ei.value.residuals[0]


def test_symmetric_falls_back_to_continuation_and_counts_evaluations(scout2, monkeypatch):
    import stridemap.solvers.fixedpoint as fpm
    real, calls = fpm._symmetric, {"n": 0}

    def flaky(P, y, xdot, thetadot, guess, tol, maxiter):
        calls["n"] += 1
        if calls["n"] == 1:
            raise NoConvergenceError("forced", 0, [], None)
        return real(P, y, xdot, thetadot, guess, tol, maxiter)

    monkeypatch.setattr(fpm, "_symmetric", flaky)
    n0 = scout2.n_evaluations
    fp = fpm.symmetric(scout2, 0.35, 3.0, 120 * DEG)
    assert calls["n"] > 3 and fp.full_residual < 1e-9
    assert fp.evaluations == scout2.n_evaluations - n0


@pytest.mark.parametrize("y,xdot", [(0.35, 1.0), (0.35, 3.0), (0.32, 4.0)])
def test_pronk_of_the_map_itself_equals_the_slip_reduction(y, xdot, monkeypatch):
    """Two independent pronks: the thesis's SLIP of stiffness k_b + k_f (the template's declared
    pronk reduction), and the neutral angle of the Scout II map itself on θ = θ̇ = 0 with both legs
    at one angle (coinciding touchdowns and lift-offs, applied by the event cascade). A template
    that declares no reduction gets the second one, so it must agree."""
    import stridemap.solvers.fixedpoint as fpm
    from stridemap.core.model import Model
    P = ReturnMap("scout2")
    assert P.model.pronk.template == "slip"          # the template declares the reduction
    slip = fpm.pronking_guess(P, y, xdot)
    monkeypatch.setattr(Model, "pronk", property(lambda self: None))   # a template that declares none
    own = fpm.pronking_guess(P, y, xdot)
    assert own[0] == 0.0 and own[1] == own[2]
    assert abs(own[1] - slip[1]) < 1e-11


def test_a_damped_leg_without_torque_has_no_fixed_point_and_says_so():
    """b > 0 with zero hip torques loses ∫ b l̇² dt > 0 every stance: refused before any Newton
    step (was a NoConvergenceError blaming the integration accuracy floor)."""
    from stridemap.core.params import Scout2Params, SlipParams
    P = ReturnMap("slip", SlipParams(b=10.0), compiled=False)
    with pytest.raises(ValueError, match=r"leg damping b = 10 dissipates energy.*no fixed point"):
        neutral_angle(P, 1.0, 5.0)
    with pytest.raises(ValueError, match="no fixed point"):
        fixed_touchdown(P, 25 * DEG, [1.0, 5.0])
    Q = ReturnMap("scout2", Scout2Params(b=90.0), compiled=False)
    with pytest.raises(ValueError, match="no fixed point"):
        symmetric(Q, 0.35, 1.0, 1.0)


@pytest.mark.parametrize("xdot", [0.0, -7.0])
def test_a_speed_that_is_not_forward_is_refused(xdot):
    with pytest.raises(ValueError, match="forward speed xdot must be > 0"):
        neutral_angle(ReturnMap("slip", compiled=False), 1.0, xdot)


@pytest.mark.parametrize("pin", [("energy", -5.0), ("y", -1.0), ("xdot", 0.0)])
def test_a_pin_no_gait_can_satisfy_is_refused(pin):
    with pytest.raises(ValueError, match=rf"pin {pin[0]} = .* must be > 0"):
        fixed_touchdown(ReturnMap("slip", compiled=False), 25 * DEG, [1.0, 5.0], pin=pin)


# -- the schemes read the state by what each entry is, not by its position ---------------------------
PERM = (3, 0, 2, 1)   # the permuted model's state is (thetadot, y, xdot, theta)


@pytest.fixture(scope="module")
def permuted():
    """Scout II with its apex state in another order, (θ̇, y, ẋ, θ): the same generated equations,
    the state names and their slots in [q; q̇] permuted together (a template file cannot reorder
    them: its section state is always q without x, then q̇ without ẏ). Interpreted maps of both."""
    import dataclasses

    from stridemap.core.model import get_model
    m = get_model("scout2")
    pm = dataclasses.replace(m, state_names=tuple(m.state_names[k] for k in PERM),
                             apex_index=tuple(m.apex_index[k] for k in PERM))
    return ReturnMap(m, compiled=False), ReturnMap(pm, compiled=False)


def test_a_permuted_state_is_the_same_map(permuted):
    P, Q = permuted
    x, u = np.array([0.35, 0.01, 3.0, 2.0]), np.deg2rad([27.0, 22.0])
    a, b = P.evaluate(x, u), Q.evaluate(x[list(PERM)], u)
    assert np.array_equal(b.next, a.next[list(PERM)])
    assert np.array_equal(b.A, a.A[np.ix_(PERM, PERM)]) and np.array_equal(b.B, a.B[list(PERM)])


def test_the_symmetric_scheme_and_its_family_are_not_positional(permuted):
    from stridemap.solvers.continuation import symmetric_family
    from stridemap.solvers.fixedpoint import symmetric_layout
    P, Q = permuted
    lay = symmetric_layout(Q.model)
    assert (lay.height, lay.pitch, lay.speed, lay.pitch_rate) == (1, 3, 2, 0)
    a, b = symmetric(P, 0.35, 3.0, 120 * DEG), symmetric(Q, 0.35, 3.0, 120 * DEG)
    assert np.array_equal(b.state, a.state[list(PERM)]) and np.array_equal(b.touchdown, a.touchdown)
    assert b.full_residual < 1e-9
    pa, pb = pronking_guess(P, 0.35, 2.0), pronking_guess(Q, 0.35, 2.0)
    assert np.array_equal(pa, pb)
    fa = symmetric_family(P, 0.35, 3.0, thetadot_max=1.0, max_points=3)
    fb = symmetric_family(Q, 0.35, 3.0, thetadot_max=1.0, max_points=3)
    assert len(fa.points) == len(fb.points) == 3
    assert np.array_equal(fa.thetadot, fb.thetadot)
    for p, q in zip(fa.points, fb.points):
        assert np.array_equal(q.state, p.state[list(PERM)]) and np.array_equal(q.touchdown, p.touchdown)


def test_fixed_touchdown_is_not_positional(permuted):
    P, Q = permuted
    g = np.array(THESIS_GUESS)
    a = fixed_touchdown(P, [16 * DEG, 12 * DEG], g, pin=("thetadot", 2.45))
    b = fixed_touchdown(Q, [16 * DEG, 12 * DEG], g[list(PERM)], pin=("thetadot", 2.45))
    # the same solve up to rounding (the SVD of a permuted A - I rounds otherwise)
    assert np.max(np.abs(b.state - a.state[list(PERM)])) < 1e-11 and b.full_residual < 1e-11


def test_schemes_refuse_a_template_that_lacks_what_they_need(slip):
    from stridemap.core.model import get_model
    from stridemap.solvers.continuation import symmetric_family
    from stridemap.solvers.fixedpoint import neutral_layout, symmetric_layout
    with pytest.raises(ValueError, match=r"symmetric scheme .* slip has 1 leg\(s\), not two; no pitch coordinate"
                                         r".*use neutral_angle"):
        symmetric(slip, 0.35, 2.0, 0.0)
    with pytest.raises(ValueError, match="symmetric families need two legs"):
        symmetric_family(slip, 0.35, 2.0)
    with pytest.raises(ValueError, match="symmetric scheme"):
        pronking_guess(slip, 0.35, 2.0)
    biped = get_model("biped_walk")       # two legs, no pitch, a vertical section
    with pytest.raises(ValueError, match="biped_walk has no pitch coordinate.*; a section other than the flight apex"):
        symmetric_layout(biped)
    with pytest.raises(ValueError, match=r"neutral_angle needs one leg and no pitch; scout2 has 2 leg\(s\).*symmetric"):
        neutral_layout(get_model("scout2"))


def test_the_default_guess_is_the_templates():
    """fixed_touchdown without a guess starts from the template's declared guess (Scout II: the
    thesis's Fig. 3.10 guess) or, without one, from its example point."""
    from stridemap.core.model import get_model
    from stridemap.solvers.fixedpoint import default_guess
    assert np.array_equal(default_guess("scout2"), THESIS_GUESS)
    assert np.array_equal(default_guess(get_model("monopod")), get_model("monopod").example[0])
    P = ReturnMap("scout2", compiled=False)
    a = fixed_touchdown(P, [16 * DEG, 12 * DEG])
    b = fixed_touchdown(P, [16 * DEG, 12 * DEG], THESIS_GUESS)
    assert np.array_equal(a.state, b.state)


@pytest.mark.parametrize("change, words", [({"k_f": 5000.0}, "k_b = 7040, k_f = 5000"),
                                           ({"tau_b": 1.0}, "tau_b = 1, tau_f = 0"),
                                           ({"tau_b": 1.0, "tau_f": 1.0}, "hip torque is its negative")])
def test_the_symmetric_scheme_refuses_a_body_that_is_not_its_own_mirror_image(change, words):
    from stridemap.core.params import Scout2Params
    from stridemap.solvers.fixedpoint import mirror_asymmetry, symmetric
    P = ReturnMap("scout2", Scout2Params(**change), compiled=False)
    assert words in mirror_asymmetry(P)
    with pytest.raises(ValueError, match="needs a body symmetric front to back"):
        symmetric(P, 0.35, 3.0, np.deg2rad(120.0))


def test_a_symmetric_body_passes_the_mirror_check_and_a_mirrored_torque_pair_too():
    from stridemap.core.params import Scout2Params
    from stridemap.solvers.fixedpoint import mirror_asymmetry
    assert mirror_asymmetry(ReturnMap("scout2", compiled=False)) is None
    assert mirror_asymmetry(ReturnMap("scout2", Scout2Params(L=0.3, k_b=5000.0, k_f=5000.0), compiled=False)) is None
    assert mirror_asymmetry(ReturnMap("scout2", Scout2Params(tau_b=1.0, tau_f=-1.0), compiled=False)) is None
    assert mirror_asymmetry(ReturnMap("slip", compiled=False)) is None      # one leg: not the scheme's


def test_a_fixed_point_of_a_template_with_massive_legs():
    """The setpoint fixed, the state solved (docs/massive.md's hopping cycle): the fixed point records
    the setpoints as its inputs and the touchdown angle as a result; a pin is refused."""
    from stridemap import ReturnMap, get_model
    from stridemap.solvers.fixedpoint import fixed_touchdown
    m = get_model("massive_hopper")
    P = ReturnMap(m, m.params_type(tau_st=-12.0))
    guess = [1.29, -0.05, 0.38, 3.2, 0.14, -0.6]
    fp = fixed_touchdown(P, [np.radians(18.0)], guess)
    assert fp.full_residual < 1e-12 and abs(fp.state[0] - 1.288026726) < 1e-9
    assert fp.inputs.tolist() == [np.radians(18.0)] and abs(np.degrees(fp.touchdown[0]) - 18.000824) < 1e-6
    assert fp.stability.unit_index is None and abs(fp.stability.spectral_radius - 7.168929) < 1e-6
    with pytest.raises(ValueError, match="no family member to pin"):
        fixed_touchdown(P, [np.radians(18.0)], guess, pin=("energy", 1400.0))
