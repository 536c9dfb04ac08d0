"""The massive-leg hopper's return map (``ReturnMap`` of a model of kind ``"massive"``): its stride,
the impacts, exact A and B through them, the energy balance with impact losses, compiled against
interpreted, and the massless limit."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from stridemap import ReturnMap
from stridemap.core.compiled import compiler_available
from stridemap.core.impacts import kinetic_loss, plastic_impact, saltation_matrix
from stridemap.core.massive import MassiveSystem
from stridemap.core.model import massive_model
from stridemap.core.massivemap import MassiveMap, MassiveStride
from stridemap.core.model import available_models, get_model
from stridemap.core.stride import Stride
from stridemap.errors import StrideError
from conftest import central

G22 = np.radians(22.0)
X = np.array([1.3, 0.0, G22, 4.5, 0.0, 0.0])       # the template's example: the leg at rest at its setpoint
U = np.array([G22])
#: a start whose leg swings (γ ≠ γ_ref, γ̇ ≠ 0) and whose torso pitches
X_SWING = np.array([1.35, 0.03, np.radians(18.0), 4.0, 0.2, -0.5])
LEG = dict(mu=1.0, Iu=0.02, mf=0.5, If=0.01, kp=300.0, kd=15.0)

needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler")
#: every registered template with massive legs (the generic checks below run at each one's example)
MASSIVE = sorted(n for n, m in available_models().items() if m.massive)


def hopper(params=None, **kw) -> ReturnMap:
    """The hopper's map with parameter overrides (name → value)."""
    model = get_model("massive_hopper")
    return ReturnMap(model, model.params_type(**(params or {})), **kw)


@pytest.fixture(scope="module")
def interpreted():
    return hopper(compiled=False)


@pytest.fixture(scope="module")
def compiled():
    if not compiler_available():
        pytest.skip("no C compiler")
    return hopper(compiled=True)



def test_the_model_reads_the_generated_module():
    m = massive_model("massive_hopper")
    assert m.coordinates == ("x", "y", "theta", "phi", "l")
    assert m.state_names == ("y", "theta", "phi", "xdot", "thetadot", "phidot")
    assert m.input_names == ("gamma_ref",)
    assert m.param_names[:7] == ("m", "I", "d", "l0", "k", "b", "g")
    np.testing.assert_array_equal(m.example[0], X)
    assert [e.name for e in MassiveSystem(m).events] == ["touchdown", "stop", "liftoff", "stop", "apex", "ground",
                                                          "retouch"]


def test_the_example_stride(interpreted):
    s = interpreted.evaluate(X, U)
    assert s.sequence == ("touchdown", "stop", "apex")
    # the leg falls with the body at its setpoint: it touches down at γ_ref
    assert s.touchdown[0] == pytest.approx(G22, abs=1e-12)
    assert s.impact_loss_touchdown > 0 and s.impact_loss_stop > 0
    assert 0 < s.event_times["touchdown"] < s.event_times["stop"] < s.event_times["apex"] == s.stride_time
    assert s.next[0] > 1.0 and s.next[3] > 4.0
    assert s.damper_loss == 0.0           # b = 0


def test_the_spec_example_point_retouches(interpreted):
    """From 1.1 m the servo swings the leg through the vertical while the hip is below l0."""
    x = np.array([1.1, 0.0, G22, 4.5, 0.07, -0.07])
    with pytest.raises(StrideError, match="touched the ground again"):
        interpreted.evaluate(x, U, jacobian=False)


@pytest.mark.parametrize("params", [{}, {"b": 1.0}, {"tau_st": -5.0}, {"b": 1.0, "tau_st": 5.0}],
                         ids=["passive", "damped", "stance_torque", "all"])
def test_energy_balance_with_impact_losses(params):
    """E_end − E_start = W_hip − W_damp − ΔE_td − ΔE_stop to 1e-9 of E (with b = 1 N s/m the stride
    from X lifts off before the stop: the free-flight branch and its stop impact)."""
    P = hopper(params)
    for x in (X, X_SWING):
        s = P.evaluate(x, U, jacobian=False)
        assert abs(s.energy_residual) < 1e-9 * s.energy_start, (x, s.energy_residual)
        assert min(s.impact_loss_touchdown, s.impact_loss_stop) > 0
        if params.get("b"):
            assert s.damper_loss > 0


@needs_cc
@pytest.mark.parametrize("x", [X, X_SWING], ids=["at_rest", "swinging"])
def test_compiled_A_B_agree_with_central_differences(compiled, x):
    s = compiled.evaluate(x, U)
    A, B = central(compiled, x, U)
    assert np.abs(s.A - A).max() < 1e-6 * np.abs(A).max()
    assert np.abs(s.B - B).max() < 1e-6 * np.abs(B).max()


@pytest.mark.slow
@pytest.mark.parametrize("x", [X, X_SWING], ids=["at_rest", "swinging"])
def test_interpreted_A_B_agree_with_central_differences(interpreted, x):
    s = interpreted.evaluate(x, U)
    A, B = central(interpreted, x, U)
    assert np.abs(s.A - A).max() < 1e-6 * np.abs(A).max()
    assert np.abs(s.B - B).max() < 1e-6 * np.abs(B).max()


@needs_cc
@pytest.mark.parametrize("x", [X, X_SWING], ids=["at_rest", "swinging"])
def test_compiled_agrees_with_interpreted(compiled, interpreted, x):
    a, b = compiled.evaluate(x, U), interpreted.evaluate(x, U)
    assert a.sequence == b.sequence
    np.testing.assert_allclose(a.next, b.next, rtol=0, atol=1e-9 * np.abs(b.next).max())
    for k, v in b.outputs.items():
        assert abs(a.outputs[k] - v) <= 1e-9 * max(1.0, abs(v)), k
    for M_a, M_b in ((a.A, b.A), (a.B, b.B)):
        assert np.abs(M_a - M_b).max() < 1e-9 * np.abs(M_b).max() * 10


@needs_cc
def test_the_compiled_map_is_the_drivers_call_from_any_thread(compiled):
    """evaluate calls the driver through this thread's buffers: the Function's own values, bit for
    bit, and the same from other threads at once."""
    from concurrent.futures import ThreadPoolExecutor
    Y, D, dYdx, dYdu = (np.asarray(o, float) for o in compiled._jac(X_SWING, U, compiled._pv))
    s = compiled.evaluate(X_SWING, U)
    assert np.array_equal(s.next, Y.ravel()[:compiled.nx]) and np.array_equal(s.A, dYdx[:compiled.nx])
    assert np.array_equal(s.B, dYdu[:compiled.nx])
    assert np.array_equal(compiled.evaluate(X_SWING, U, jacobian=False).next, s.next)
    with ThreadPoolExecutor(3) as pool:
        runs = list(pool.map(lambda _: compiled.evaluate(X_SWING, U), range(6)))
    assert all(np.array_equal(r.A, s.A) and np.array_equal(r.next, s.next) for r in runs)


def test_the_impacts_make_the_constraints_hold_and_lose_energy():
    m = massive_model("massive_hopper")
    pv = ca.DM(m.defaults)
    q = ca.DM([0.3, 0.93, 0.05, 0.3, 1.0])
    qd = ca.DM([4.3, -1.1, 0.2, -0.6, 0.0])
    M = m.mass_matrix(q, pv)
    J = m.toe_jacobian(0, q, pv)
    qp, Lam = plastic_impact(M, J, qd)
    assert float(ca.norm_inf(ca.mtimes(J, qp))) < 1e-13                       # the toe stops
    np.testing.assert_allclose(np.asarray(ca.mtimes(M, qp - qd)), np.asarray(ca.mtimes(J.T, Lam)), atol=1e-12)
    assert float(kinetic_loss(M, qd, qp)) > 0
    # the stop: an impulse on l only, so M q̇ is conserved in the rows of x, y, θ, φ (linear momentum too)
    qd2 = ca.vertcat(qp[:4], 0.8)
    s_l = ca.DM([[0, 0, 0, 0, 1]])
    qp2, _ = plastic_impact(M, s_l, qd2)
    assert abs(float(qp2[4])) < 1e-14
    np.testing.assert_allclose(np.asarray(ca.mtimes(M, qp2))[:4], np.asarray(ca.mtimes(M, qd2))[:4], rtol=1e-13,
                               atol=1e-12)
    assert float(kinetic_loss(M, qd2, qp2)) > 0


def test_a_double_touchdown_is_one_impact_with_both_toes():
    """Two contacts in one impact: both rows blocks in J, both velocities zero after it."""
    M = ca.DM(np.diag([2.0, 1.0, 3.0]))
    J = ca.DM([[1.0, 0.0, 0.0], [0.0, 1.0, -1.0]])
    qp, Lam = plastic_impact(M, J, ca.DM([1.0, -2.0, 0.5]))
    assert float(ca.norm_inf(ca.mtimes(J, qp))) < 1e-15 and Lam.numel() == 2
    assert float(kinetic_loss(M, ca.DM([1.0, -2.0, 0.5]), qp)) > 0


def test_saltation_matrix_of_a_bouncing_ball():
    """z = (y, v), f = (v, −g), h = y, Δ(y, v) = (y, −e v): Ξ's known closed form."""
    g, e, v = 9.81, 0.5, -3.0
    D = np.diag([1.0, -e])
    fm, fp = np.array([v, -g]), np.array([-e * v, -g])
    Xi = saltation_matrix(D, fm, fp, np.array([1.0, 0.0]))
    np.testing.assert_allclose(Xi, [[-e, 0.0], [-g * (1 + e) / v, -e]], rtol=1e-15)


@pytest.mark.parametrize("eps", [1e-2, 1e-3])
def test_the_massless_limit_is_the_monopod(eps):
    """Leg masses, inertias and servo gains → 0: the torso's next apex → the massless monopod's,
    linearly in eps, with the impact losses."""
    mono = ReturnMap("monopod").evaluate([1.3, 0.0, 4.5, 0.0], [G22])
    P = hopper({k: v * eps for k, v in LEG.items()})
    s = P.evaluate(X, U, jacobian=False)
    diff = np.abs(s.next[[0, 1, 3, 4]] - mono.next).max()
    assert diff < 0.2 * eps and s.impact_loss < 11 * eps


# -- generic: every registered template with massive legs, at its example point ------------------------
def test_the_examples_template_is_registered():
    assert "massive_hopper" in MASSIVE
    assert get_model("massive_hopper").kind == "massive" and get_model("monopod").kind == "massless"


def test_one_map_and_one_stride_type():
    """ReturnMap of a massive model is its MassiveMap; the stride is the one Stride, with the
    setpoints as inputs, the touchdown angle a result and the impact losses among the flows."""
    P = ReturnMap("massive_hopper", compiled=False)
    assert isinstance(P, MassiveMap) and isinstance(P, ReturnMap) and MassiveStride is Stride
    assert P.input_names == ("gamma_ref",) and P.nx == 6 and P.nu == 1
    s = P.evaluate(X_SWING, U)
    assert type(s) is Stride and s.label == "hop"
    assert s.phases == ("locked flight", "stance", "locked flight after the stop")
    assert set(s.flows) == {"hip_work", "damper_loss", "impact_loss_touchdown", "impact_loss_stop"}
    assert s.impact_loss == s.impact_loss_touchdown + s.impact_loss_stop
    np.testing.assert_array_equal(s.inputs, U)
    assert s.touchdown[0] == s.outputs["gamma_td"] and s.dtimes_dx.shape == (2, 6)
    assert s.energy_start == P.energy(X_SWING)
    E, g = P.energy_and_gradient(X_SWING)
    assert E == s.energy_start and g.shape == (6,)
    np.testing.assert_array_equal(P(X_SWING, U), s.next)
    assert P.iterate(X_SWING, U, 1).shape == (2, 6)


@pytest.mark.parametrize("kw, match", [({"actuation": object()}, "actuation must be a stridemap.core.actuation.Actuation"),
                                        ({"integrator": "cvodes"}, "integrator"),
                                        ({"compiled": "yes"}, "compiled must be")])
def test_what_massive_legs_do_not_take_is_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        ReturnMap("massive_hopper", **kw)


def test_bad_inputs_are_refused_by_name(interpreted):
    with pytest.raises(ValueError, match="section state x"):
        interpreted.evaluate(X[:5], U)
    with pytest.raises(ValueError, match="gamma_ref must be finite"):
        interpreted.evaluate(X, [np.nan])
    with pytest.raises(ValueError, match="apex height y must be > 0"):
        interpreted.evaluate(np.r_[-1.0, X[1:]], U)
    with pytest.raises(ValueError, match="uneven ground needs massless legs"):
        interpreted.evaluate(X, U, ground=[0.01])
    with pytest.raises(ValueError, match="massless legs"):
        MassiveMap("monopod")


def test_the_trajectory_samples_the_stride(interpreted):
    """Dense samples end at the stride's next apex, with the leg in contact from touchdown to the stop
    and the hip work accumulated to the stride's."""
    tr = interpreted.trajectory(X_SWING, U, 300)
    s = tr.stride
    m = interpreted.model
    end = np.r_[tr.q[-1], tr.qd[-1]][list(m.apex_index)]
    np.testing.assert_allclose(end, s.next, rtol=0, atol=1e-9)
    inside = (tr.t > s.event_times["touchdown"]) & (tr.t < s.event_times["stop"])
    assert tr.contact[inside, 0].all() and not tr.contact[~inside & (tr.t < s.event_times["touchdown"]), 0].any()
    assert tr.states["W_hip"][-1] == pytest.approx(s.hip_work, abs=1e-9)
    assert (tr.leg_length <= m.default_params().l0 + 1e-12).all()


def test_the_old_massive_model_lookup_is_the_registrys():
    assert massive_model("massive_hopper") is get_model("massive_hopper").massive_model
    with pytest.raises(ValueError, match="not a template with massive legs"):
        massive_model("monopod")


@pytest.mark.parametrize("name", MASSIVE)
def test_generic_energy_balance_and_jacobians_at_the_example(name):
    P = ReturnMap(name)
    x, u = P.model.example
    s = P.evaluate(x, u)
    assert abs(s.energy_residual) < 1e-9 * abs(s.energy_start)
    A, B = central(P, x, u)
    assert np.abs(s.A - A).max() < 1e-6 * np.abs(A).max()
    assert np.abs(s.B - B).max() < 1e-6 * np.abs(B).max()


@needs_cc
@pytest.mark.slow
@pytest.mark.parametrize("name", MASSIVE)
def test_generic_compiled_agrees_with_interpreted_at_the_example(name):
    a, b = ReturnMap(name, compiled=True), ReturnMap(name, compiled=False)
    x, u = a.model.example
    sa, sb = a.evaluate(x, u), b.evaluate(x, u)
    assert sa.sequence == sb.sequence
    assert np.abs(sa.next - sb.next).max() < 1e-9 * np.abs(sb.next).max()
    assert np.abs(sa.A - sb.A).max() < 1e-8 * np.abs(sb.A).max()


def test_one_map_shared_by_threads_gives_the_single_threaded_strides(interpreted):
    from concurrent.futures import ThreadPoolExecutor
    xs = [X_SWING * (1 + 0.002 * k) for k in range(4)]
    ref = [interpreted.evaluate(x, U) for x in xs]
    n = interpreted.n_evaluations
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda x: interpreted.evaluate(x, U), xs * 2))
    assert all(a.next.tobytes() == b.next.tobytes() and a.A.tobytes() == b.A.tobytes() for a, b in zip(ref * 2, got))
    assert interpreted.n_evaluations == n + 8


#: the hopper's parameters whose sensitivities are checked: the leg's masses, inertias and
#: geometry (through the mass matrix and the impacts), the spring, damper and servo, the body
SENSITIVITY_PARAMS = ("k", "b", "mu", "Iu", "mf", "If", "cf", "ru", "kp", "kd", "m", "I", "l0", "d", "tau_st", "g")


def _parameter_differences(P, x, u, names, rel=1e-5):
    """∂x_{n+1}/∂θ of the hopper by differences of its map with θ moved (central; second-order
    one-sided at a parameter that is 0 and must stay >= 0)."""
    out = {}
    for n in names:
        v = float(getattr(P.params, n))
        h = rel * max(abs(v), 1e-3)

        def nxt(val):
            return hopper({**{f: getattr(P.params, f) for f in P.params.names()}, n: val},
                          compiled=P.compiled).evaluate(x, u, jacobian=False).next

        out[n] = ((nxt(v + h) - nxt(v - h)) / (2 * h) if v != 0
                  else (-3 * nxt(v) + 4 * nxt(v + h) - nxt(v + 2 * h)) / (2 * h))
    return out


@pytest.mark.parametrize("x", [X, X_SWING], ids=["at_rest", "swinging"])
def test_parameter_sensitivities_agree_with_differences(interpreted, x):
    """The exact ∂P/∂θ through the impacts (the jump maps differentiated along the masses and
    inertias) against differences of the map, parameter by parameter."""
    d = interpreted.parameter_sensitivities(x, U, SENSITIVITY_PARAMS)
    fd = _parameter_differences(interpreted, x, U, SENSITIVITY_PARAMS)
    for n in SENSITIVITY_PARAMS:
        assert np.abs(d[n]).max() > 0, n
        assert np.abs(d[n] - fd[n]).max() <= 5e-5 * max(1.0, np.abs(fd[n]).max()), (n, d[n], fd[n])


@needs_cc
@pytest.mark.parametrize("x", [X, X_SWING], ids=["at_rest", "swinging"])
def test_compiled_parameter_sensitivities_agree_with_interpreted(compiled, interpreted, x):
    """The compiled library along the parameters (the tangents and jump Jacobians in C) and CasADi's
    erk with its event sensitivities: two implementations of the same derivative."""
    a = compiled.parameter_sensitivities(x, U)
    b = interpreted.parameter_sensitivities(x, U)
    assert list(a) == list(compiled.model.generated.PARAMS)
    scale = max(np.abs(v).max() for v in b.values())
    for n in a:
        assert np.abs(a[n] - b[n]).max() <= 1e-8 * scale, (n, a[n], b[n])
    # the columns of B come with them, equal to the map's own B
    J = compiled.parameter_columns(x, U, ("k",))
    np.testing.assert_allclose(J[:, :1], compiled.evaluate(x, U).B, rtol=0, atol=1e-12 * np.abs(J).max())


def test_parameter_sensitivities_refuse_unknown_names(interpreted):
    with pytest.raises(ValueError, match=r"'k_leg' is neither a parameter of model 'massive_hopper' \(m, I"):
        interpreted.parameter_sensitivities(X, U, ("k", "k_leg"))
    with pytest.raises(ValueError, match="parameter names must be distinct"):
        interpreted.parameter_sensitivities(X, U, ("k", "k"))
    with pytest.raises(ValueError, match="parameter names must be distinct"):
        interpreted.parameter_columns(X, U, ("k", "k"))
    assert interpreted.parameter_sensitivities(X, U, ()) == {}
    with pytest.raises(ValueError, match="must be finite"):
        interpreted.parameter_sensitivities([np.nan, *X[1:]], U, ())    # (x is checked even then)


def test_parameter_names_in_any_order_or_one_string(interpreted):
    """The same parameters in another order are the same columns (one library per set), and a
    single name may be a string (not its letters)."""
    a = interpreted.parameter_sensitivities(X_SWING, U, ("mu", "k"))
    b = interpreted.parameter_sensitivities(X_SWING, U, ("k", "mu"))
    assert list(a) == ["mu", "k"] and list(b) == ["k", "mu"]
    assert all(np.array_equal(a[n], b[n]) for n in a)
    J = interpreted.parameter_columns(X_SWING, U, ("mu", "k"))
    assert np.array_equal(J[:, 1], a["mu"]) and np.array_equal(J[:, 2], a["k"])
    assert interpreted.parameter_sensitivities(X_SWING, U, "k").keys() == {"k"}
