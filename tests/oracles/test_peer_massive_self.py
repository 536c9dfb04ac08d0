"""Self-checks of the massive-leg hopper's scipy peer (tests/oracles/peer_massive.py).

The peer is the oracle the engine's massive-leg hopper is compared against, so it is checked
here on its own, against physics rather than against stridemap:

* its equations of motion against a from-scratch sympy Euler-Lagrange derivation of the
  spec's kinetic and potential energies (mass matrix, velocity terms, forces, toe kinematics);
* the energy balance ``E_end - E_start = W_hip - W_damp - sum(losses)`` over whole strides;
* what each impact conserves (angular momentum about the toe at touchdown; linear momentum and
  angular momentum about any point at the stop), with non-negative losses;
* a second integrator (LSODA; Radau in the slow set) agreeing on the next apex to 1e-8;
* the massless limit: mu, Iu, mf, If, kp, kd scaled by eps tend to the massless monopod of the
  same file, the difference falling linearly in eps; that massless stride itself against the
  numbers of docs/monopod.md.

Two points are used. The spec's example point (apex y = 1.1 m) ends in a re-touch: the hip is
then exactly l0 above the ground at the apex, and the servo swings the locked leg through the
vertical soon after the lift-off, so the toe scuffs the ground whatever the gains. The
"clearing" point, the same state with the apex at y = 1.3 m, completes the stride.
"""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import peer_massive as pm  # noqa: E402

S_SPEC, GAMMA = pm.EXAMPLE
S_CLEAR, _ = pm.EXAMPLE_CLEAR

VARIANTS = {"passive": {}, "torque": {"tau_st": 5.0}, "damped": {"b": 50.0},
            "damped-torque": {"b": 50.0, "tau_st": -5.0}}


def _balance(r):
    lhs = r["E_end"] - r["E_start"]
    rhs = r["W_hip"] - r["W_damp"] - sum(r["losses"].values())
    return lhs, rhs


# ---------------------------------------------------------------------------
# Equations of motion against an independent sympy derivation
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def lagrange():
    """Euler-Lagrange equations of the spec's Tk and V, derived with sympy from the positions."""
    sp = pytest.importorskip("sympy")
    q = sp.symbols("x y theta phi l")
    qd = sp.symbols("xd yd thd phd ld")
    qdd = sp.symbols("xdd ydd thdd phdd ldd")
    names = list(pm.DEFAULTS)
    P = dict(zip(names, sp.symbols(names)))
    tau = sp.Symbol("tau")
    x, y, th, ph, l = q
    gam = th + ph
    C = sp.Matrix([x, y])
    H = C - P["d"] * sp.Matrix([-sp.sin(th), sp.cos(th)])
    e = sp.Matrix([sp.sin(gam), -sp.cos(gam)])
    Pu = H + P["ru"] * e
    Pf = H + (l - P["cf"]) * e
    T = H + l * e
    qv, qdv = sp.Matrix(q), sp.Matrix(qd)

    def vel(r):
        return r.jacobian(qv) * qdv

    gd = qd[2] + qd[3]
    Tk = (P["m"] * vel(C).dot(vel(C)) + P["I"] * qd[2] ** 2 + P["mu"] * vel(Pu).dot(vel(Pu))
          + P["mf"] * vel(Pf).dot(vel(Pf)) + (P["Iu"] + P["If"]) * gd ** 2) / 2
    V = P["g"] * (P["m"] * y + P["mu"] * Pu[1] + P["mf"] * Pf[1]) + P["k"] * (P["l0"] - l) ** 2 / 2
    Lag = Tk - V
    Qnc = [0, 0, 0, tau, -P["b"] * qd[4]]
    eom = []
    for i in range(5):
        p_i = sp.diff(Lag, qd[i])
        dt_p = sum(sp.diff(p_i, q[j]) * qd[j] + sp.diff(p_i, qd[j]) * qdd[j] for j in range(5))
        eom.append(dt_p - sp.diff(Lag, q[i]) - Qnc[i])
    Msym = sp.hessian(Tk, qd)
    Jt = T.jacobian(qv)
    Tbias = (Jt * qdv).jacobian(qv) * qdv
    args = (q, qd, qdd, tau, [P[n] for n in names])
    return {
        "eom": sp.lambdify(args, eom, "numpy"),
        "M": sp.lambdify(args, Msym, "numpy"),
        "E": sp.lambdify(args, Tk + V, "numpy"),
        "J": sp.lambdify(args, Jt, "numpy"),
        "bias": sp.lambdify(args, Tbias, "numpy"),
        "names": names,
    }


def _random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.array([rng.uniform(-1, 1), rng.uniform(0.5, 1.5), rng.uniform(-0.5, 0.5),
                      rng.uniform(-1, 1), rng.uniform(0.6, 1.0)])
        yield q, rng.normal(size=5), rng.normal(size=5), rng.normal()


def test_equations_of_motion_match_a_sympy_lagrangian(lagrange):
    p = pm.params_with(b=30.0, tau_st=2.0)
    pv = [p[n] for n in lagrange["names"]]
    for q, qd, qdd, tau in _random_states(20):
        mine = (pm.mass_matrix(q, p) @ qdd + pm.bias(q, qd, p)
                - pm.generalized_forces(q, qd, tau, p))
        ref = np.array(lagrange["eom"](q, qd, qdd, tau, pv), float)
        np.testing.assert_allclose(mine, ref, rtol=0, atol=1e-10 * (1 + np.abs(ref).max()))
        np.testing.assert_allclose(pm.mass_matrix(q, p), lagrange["M"](q, qd, qdd, tau, pv),
                                   rtol=0, atol=1e-12)
        assert pm.energy(q, qd, p) == pytest.approx(float(lagrange["E"](q, qd, qdd, tau, pv)),
                                                    rel=1e-13)
        np.testing.assert_allclose(pm.toe_jacobian(q, p), lagrange["J"](q, qd, qdd, tau, pv),
                                   rtol=0, atol=1e-13)
        np.testing.assert_allclose(pm.toe_bias(q, qd, p),
                                   np.ravel(lagrange["bias"](q, qd, qdd, tau, pv)), rtol=0, atol=1e-12)


def test_mass_matrix_is_symmetric_positive_definite():
    for q, *_ in _random_states(10, seed=1):
        M = pm.mass_matrix(q)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0


def test_modes_respect_their_constraints():
    p = pm.params_with(b=10.0, tau_st=3.0)
    for q, qd, _, tau in _random_states(10, seed=2):
        qd_l = qd.copy()
        qd_l[4] = 0.0
        qdd, _ = pm.accelerations("L", q, qd_l, tau, p)
        assert qdd[4] == 0.0
        qd_s = qd - np.linalg.pinv(pm.toe_jacobian(q, p)) @ (pm.toe_jacobian(q, p) @ qd)
        qdd, lam = pm.accelerations("S", q, qd_s, tau, p)
        np.testing.assert_allclose(pm.toe_jacobian(q, p) @ qdd + pm.toe_bias(q, qd_s, p), 0,
                                   atol=1e-9)
        M = pm.mass_matrix(q, p)
        rhs = pm.generalized_forces(q, qd_s, tau, p) - pm.bias(q, qd_s, p)
        np.testing.assert_allclose(M @ qdd, rhs + pm.toe_jacobian(q, p).T @ lam, atol=1e-9)


# ---------------------------------------------------------------------------
# Energy balance
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("variant", sorted(VARIANTS))
@pytest.mark.parametrize("point", ["spec", "clear"])
def test_energy_balance(variant, point):
    s = S_SPEC if point == "spec" else S_CLEAR
    r = pm.stride(s, GAMMA, VARIANTS[variant])
    lhs, rhs = _balance(r)
    assert abs(lhs - rhs) <= 1e-9 * abs(r["E_start"])
    if point == "clear" and not VARIANTS[variant].get("b"):
        assert r["fault"] is None
        assert [n for n, _ in r["events"]][-1] == "apex"
    elif point == "clear":     # the damper lifts the toe before the stop; the spring drives it back down
        assert r["fault"] == "retouch" and [n for n, _ in r["events"]][-2:] == ["liftoff", "retouch"]
    if VARIANTS[variant].get("b"):
        assert r["W_damp"] > 1.0
    assert all(v >= 0 for v in r["losses"].values())


def test_the_spec_example_point_retouches():
    """The locked leg, servoed through the vertical, scuffs the ground after the lift-off."""
    r = pm.stride(S_SPEC, GAMMA)
    assert r["fault"] == "retouch" and r["next"] is None
    assert [n for n, _ in r["events"]] == ["touchdown", "stop", "retouch"]
    # held off gamma_ref by the hip's centripetal load d theta_dot^2 (see the unsettled-leg test)
    assert 1e-7 < GAMMA - r["gamma_td"] < 1e-6
    # the retouch comes after the leg has passed the vertical
    t_stop, t_re = r["events"][1][1], r["events"][2][1]
    assert 0 < t_re - t_stop < 0.05


def test_clearing_point_sequence_and_section():
    r = pm.stride(S_CLEAR, GAMMA)
    assert [n for n, _ in r["events"]] == ["touchdown", "stop", "apex"]
    assert r["mode_sequence"] == ["L", "S", "L"]
    assert r["lam_y_td"] > 0 and r["drift"] < 1e-10
    assert r["next"].shape == (6,)
    # the damper's pull takes the normal force to zero before the stop; released there, the
    # compressed spring drives the light lower leg back into the ground within microseconds: a
    # toe that sinks 1 nm below the ground is a re-touch (the engine reports the same, at b = 20)
    for b in (20.0, 50.0):
        r = pm.stride(S_CLEAR, GAMMA, {"b": b})
        names = [n for n, _ in r["events"]]
        assert names == ["touchdown", "liftoff", "retouch"] and r["fault"] == "retouch", (b, names)
        assert r["mode_sequence"] == ["L", "S", "F"]
        assert 0 < r["events"][2][1] - r["events"][1][1] < 1e-4


@pytest.mark.parametrize("s, params, fault, names", [
    ([100.0, 0.0, GAMMA, 4.5, 0.0, 0.0], {}, "t_max", ["t_max"]),
    # a free leg spinning backwards: the toe hits the ground moving so that the stop would open
    ([1.3, 0.0, GAMMA, 0.0, 0.0, -10.0], {"kp": 0.0, "kd": 0.0}, "stop at touchdown",
     ["touchdown", "stop at touchdown"]),
    # ... and spinning slower: the torso falls to the ground before the toe comes round
    ([1.3, 0.0, GAMMA, 4.5, 0.0, -5.0], {"kp": 0.0, "kd": 0.0}, "torso on the ground", ["ground"]),
])
def test_faults_end_the_stride(s, params, fault, names):
    r = pm.stride(s, GAMMA, params)
    assert r["fault"] == fault and r["next"] is None
    assert [n for n, _ in r["events"]] == names
    lhs, rhs = _balance(r)
    assert abs(lhs - rhs) <= 1e-9 * abs(r["E_start"])


def test_clearing_point_regression():
    """The peer's own numbers at the clearing point (handed to the engine's comparison); a guard on edits."""
    r = pm.stride(S_CLEAR, GAMMA)
    np.testing.assert_allclose(r["next"], [1.243615584912536, -0.06621202054231123, 0.47546123193559414,
                                           4.593208707811465, 0.02582813591378211, -0.6451867443590776],
                               rtol=0, atol=1e-10)
    assert r["gamma_td"] == pytest.approx(0.38397202601531444, abs=1e-12)
    assert r["losses"]["touchdown"] == pytest.approx(6.082198926502997, rel=1e-9)
    assert r["losses"]["stop"] == pytest.approx(3.6929189687016333, rel=1e-8)
    assert r["W_hip"] == pytest.approx(-2.484777392953017, rel=1e-8)
    assert [t for _, t in r["events"]] == pytest.approx(
        [0.23584466332469115, 0.41839537293408563, 0.6357743373319155], abs=1e-10)


# ---------------------------------------------------------------------------
# Impacts
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def impacts():
    return {v: pm.stride(S_CLEAR, GAMMA, VARIANTS[v])["impact_states"] for v in VARIANTS}


def test_touchdown_conserves_angular_momentum_about_the_toe(impacts):
    for states in impacts.values():
        q, qm, qp = states["touchdown"]
        toe = pm.points(q, pm.DEFAULTS)["T"]
        h_m, h_p = pm.angular_momentum(q, qm, toe), pm.angular_momentum(q, qp, toe)
        assert h_p == pytest.approx(h_m, rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(pm.toe_jacobian(q) @ qp, 0, atol=1e-12)
        assert pm.kinetic_energy(q, qm) - pm.kinetic_energy(q, qp) > 0
        # the impulse is at the toe only: angular momentum about another point is not conserved
        assert abs(pm.angular_momentum(q, qp, [0.0, 0.0]) - pm.angular_momentum(q, qm, [0.0, 0.0])) > 1e-3


def test_stop_conserves_linear_and_angular_momentum(impacts):
    reached = [states for states in impacts.values() if "stop" in states]   # the damped strides re-touch first
    assert len(reached) >= 2
    for states in reached:
        q, qm, qp = states["stop"]
        np.testing.assert_allclose(pm.linear_momentum(q, qp), pm.linear_momentum(q, qm),
                                   rtol=1e-13, atol=1e-12)
        for point in ([0.0, 0.0], [3.0, -2.0], pm.points(q, pm.DEFAULTS)["T"]):
            assert pm.angular_momentum(q, qp, point) == pytest.approx(
                pm.angular_momentum(q, qm, point), rel=1e-12, abs=1e-11)
        assert qp[4] == 0.0 or abs(qp[4]) < 1e-15
        assert pm.kinetic_energy(q, qm) - pm.kinetic_energy(q, qp) >= 0


def test_impacts_on_random_states_lose_energy_and_conserve():
    for q, qd, _, _ in _random_states(20, seed=3):
        qp, _ = pm.impact_stop(q, qd)
        assert pm.kinetic_energy(q, qd) - pm.kinetic_energy(q, qp) >= -1e-12
        np.testing.assert_allclose(pm.linear_momentum(q, qp), pm.linear_momentum(q, qd), atol=1e-12)
        assert pm.angular_momentum(q, qp, [0.3, 0.1]) == pytest.approx(
            pm.angular_momentum(q, qd, [0.3, 0.1]), abs=1e-12)
        qp, Lam = pm.impact_touchdown(q, qd)
        toe = pm.points(q, pm.DEFAULTS)["T"]
        assert pm.kinetic_energy(q, qd) - pm.kinetic_energy(q, qp) >= -1e-12
        assert pm.angular_momentum(q, qp, toe) == pytest.approx(pm.angular_momentum(q, qd, toe),
                                                                abs=1e-12)
        # the toe impulse is the change of the linear momentum
        np.testing.assert_allclose(pm.linear_momentum(q, qp) - pm.linear_momentum(q, qd), Lam,
                                   atol=1e-12)


def test_impacts_match_the_null_space_projection():
    """The KKT solutions equal ``q_dot+ = Z (Z^T M Z)^-1 Z^T M q_dot-`` with ``Z`` spanning ker(constraint)."""
    from scipy.linalg import null_space

    for q, qd, _, _ in _random_states(10, seed=4):
        M = pm.mass_matrix(q)
        for G, impact in ((pm.toe_jacobian(q), pm.impact_touchdown),
                          (np.array([[0.0, 0.0, 0.0, 0.0, 1.0]]), pm.impact_stop)):
            Z = null_space(G)
            ref = Z @ np.linalg.solve(Z.T @ M @ Z, Z.T @ M @ qd)
            np.testing.assert_allclose(impact(q, qd)[0], ref, rtol=0, atol=1e-11)


# ---------------------------------------------------------------------------
# A second integrator
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_lsoda_agrees(variant):
    r = pm.stride(S_CLEAR, GAMMA, VARIANTS[variant])
    r2 = pm.stride(S_CLEAR, GAMMA, VARIANTS[variant], rtol=1e-12, atol=1e-12, method="LSODA")
    assert [n for n, _ in r2["events"]] == [n for n, _ in r["events"]]
    if r["fault"] is None:
        np.testing.assert_allclose(r2["next"], r["next"], rtol=0, atol=1e-8)
    for (_, t), (_, t2) in zip(r["events"], r2["events"]):
        assert t2 == pytest.approx(t, abs=1e-8)


@pytest.mark.slow
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_radau_agrees(variant):
    r = pm.stride(S_CLEAR, GAMMA, VARIANTS[variant])
    r2 = pm.stride(S_CLEAR, GAMMA, VARIANTS[variant], rtol=1e-12, atol=1e-12, method="Radau")
    assert [n for n, _ in r2["events"]] == [n for n, _ in r["events"]]
    if r["fault"] is None:
        np.testing.assert_allclose(r2["next"], r["next"], rtol=0, atol=1e-8)


# ---------------------------------------------------------------------------
# The massless limit
# ---------------------------------------------------------------------------


def test_massless_stride_matches_docs_monopod():
    """docs/monopod.md: ``stridemap map monopod --state 1.1,0,5,0 --touchdown-deg 25`` and its 22 deg fixed point."""
    r = pm.massless_stride([1.1, 0.0, 5.0, 0.0], math.radians(25.0))
    np.testing.assert_allclose(r["next"], [1.155850655, -0.09220856561, 4.888678559, -0.2364573473],
                               rtol=0, atol=2e-9)
    assert r["events"][-1][1] == pytest.approx(0.470250, abs=1e-6)
    fp = [1.1, 0.0, 4.4773416, math.radians(4.05832)]
    r = pm.massless_stride(fp, math.radians(22.0))
    np.testing.assert_allclose(r["next"], fp, rtol=0, atol=2e-7)
    assert r["events"][-1][1] == pytest.approx(0.417584, abs=1e-6)


def test_massless_stride_conserves_energy():
    p = pm.params_with()
    s = [1.2, 0.05, 4.0, 0.3]
    r = pm.massless_stride(s, math.radians(20.0), p)

    def e(y, thd, xd):
        return p["m"] * p["g"] * y + 0.5 * p["m"] * xd ** 2 + 0.5 * p["I"] * thd ** 2

    n = r["next"]
    assert e(n[0], n[3], n[2]) == pytest.approx(e(s[0], s[3], s[2]), rel=1e-11)


#: the leg settled at gamma_ref: theta_dot = phi_dot = 0 at the apex (see the test below)
S_SETTLED = np.array([1.3, 0.0, GAMMA, 4.5, 0.0, 0.0])


@pytest.mark.parametrize("torque", [0.0, 5.0])
def test_massless_limit_is_linear_in_eps(torque):
    base = {"tau_st": torque}
    ref = pm.massless_stride(S_SETTLED, GAMMA, pm.params_with(base))["next"]
    epss = [1e-2, 1e-3, 1e-4]
    diffs = []
    for eps in epss:
        r = pm.stride(S_SETTLED, GAMMA, pm.scaled(eps, base))
        assert r["fault"] is None
        diffs.append(np.abs(r["next"][[0, 1, 3, 4]] - ref).max())
    rates = [dd / eps for dd, eps in zip(diffs, epss)]
    # linear: the difference over eps is the same constant (~0.145) to a few per cent
    assert max(rates) / min(rates) < 1.1, rates
    assert diffs[-1] < 2e-5


def test_massless_limit_with_an_unsettled_leg_keeps_an_offset():
    """With theta_dot != 0 the servo holds the leg off gamma_ref by an eps-independent angle.

    The hip's centripetal acceleration ``d theta_dot^2`` loads the leg like a pseudo-gravity,
    and both that load and the servo's stiffness scale with eps: the leg settles at
    ``gamma_ref - O(d theta_dot^2 (mu ru + mf rf) sin(gamma) / kp)`` (4.2e-7 rad here), unchanged as
    eps -> 0, so the limit with touchdown at gamma_ref holds only for a settled leg (the spec's
    proviso): the difference stops falling at ~3e-6. Against the massless stride with the
    touchdown at the massive leg's actual angle gamma_td, it is linear in eps again.
    """
    ref = pm.massless_stride(S_CLEAR, GAMMA)["next"]
    at_ref, at_td = [], []
    epss = (1e-3, 1e-4, 1e-5, 1e-6)
    for eps in epss:
        r = pm.stride(S_CLEAR, GAMMA, pm.scaled(eps))
        assert 4.1e-7 < GAMMA - r["gamma_td"] < 4.3e-7
        at_ref.append(np.abs(r["next"][[0, 1, 3, 4]] - ref).max())
        at_td.append(np.abs(r["next"][[0, 1, 3, 4]]
                            - pm.massless_stride(S_CLEAR, r["gamma_td"])["next"]).max())
    assert at_ref[0] > 5 * at_ref[1]                      # the linear part
    assert 1e-6 < at_ref[2] < 1e-5 and 1e-6 < at_ref[3] < 1e-5    # the floor
    rates = [dd / eps for dd, eps in zip(at_td, epss)]
    assert max(rates) / min(rates) < 1.05, rates


# ---------------------------------------------------------------------------
# Jacobians
# ---------------------------------------------------------------------------


@pytest.mark.slow
def test_jacobians_are_step_independent():
    A, B = pm.jacobians(S_CLEAR, GAMMA)
    A2, B2 = pm.jacobians(S_CLEAR, GAMMA, h=1e-5)
    assert A.shape == (6, 6) and B.shape == (6, 3)
    np.testing.assert_allclose(A, A2, rtol=0, atol=1e-5 * (1 + np.abs(A).max()))
    np.testing.assert_allclose(B, B2, rtol=0, atol=1e-5 * (1 + np.abs(B).max()))
    # the servo's gains act only in flight; the stance torque only in stance
    assert np.abs(B[:, 1]).max() > 1e-4 and np.abs(B[:, 2]).max() > 1e-6
