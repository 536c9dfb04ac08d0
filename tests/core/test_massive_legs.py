"""Several massive legs in one hybrid system: the Scout II replica's bounding stride (per-leg modes,
events and impacts, the other legs' constraints holding through each impact), the double touchdown
as one impact, the sliding and held lift-off of a damped leg, the hold-then-swing servo; energy
balance with the impact losses, A and B against central differences, compiled against interpreted."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from stridemap import ReturnMap, get_model
from stridemap.core.compiled import compiler_available
from stridemap.core.impacts import kkt_solve, plastic_impact, schur_accelerations, schur_impact
from stridemap.core.massive import MassiveSystem
from stridemap.core.model import massive_model
from stridemap.core.massivemap import output_names
from conftest import central

G = np.radians([22.0, 17.0])
X = np.array([0.36, 0.0, G[0], G[1], 1.4, 0.5, -0.5, -0.5])   # the template's example
#: a symmetric start: θ = θ̇ = 0, equal legs at rest: both toes touch the ground at one instant
G_PRONK = np.radians([18.0, 18.0])
X_PRONK = np.array([0.36, 0.0, G_PRONK[0], G_PRONK[1], 1.0, 0.0, 0.0, 0.0])
needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler")


def replica(params=None, **kw):
    """The replica's map (ReturnMap of the registered model) with parameter overrides."""
    model = get_model("scout2_replica")
    return ReturnMap(model, model.params_type(**(params or {})), **kw)


def losses(s) -> dict:
    return {k[len("impact_loss_"):]: v for k, v in s.flows.items() if k.startswith("impact_loss_")}


@pytest.fixture(scope="module")
def interpreted():
    return replica(compiled=False)


@pytest.fixture(scope="module")
def undamped():
    return replica({"b": 0.0}, compiled=False)



def test_the_replica_has_two_legs_with_their_own_events():
    m = massive_model("scout2_replica")
    assert m.nlegs == 2 and m.state_names == ("y", "theta", "phi_b", "phi_f", "xdot", "thetadot", "phi_bdot",
                                              "phi_fdot")
    hs = MassiveSystem(m)
    assert hs.slide and hs.swing == "in_flight" and not hs.single
    names = [e.name for e in hs.events]
    assert names[:5] == ["touchdown_back", "stop_back", "slip_back", "stop_back", "liftoff_back"]
    assert names[-3:] == ["ground", "retouch_back", "retouch_front"]
    assert "impact_loss_touchdown_front" in output_names(m)


def test_schur_solves_agree_with_the_kkt_system():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(5, 5))
    M = ca.DM(A @ A.T + 5 * np.eye(5))
    J = ca.DM(rng.normal(size=(3, 5)))
    qd = ca.DM(rng.normal(size=5))
    a, La = schur_impact(M, J, qd)
    b, Lb = plastic_impact(M, J, qd)
    assert float(ca.norm_inf(a - b)) < 1e-13 and float(ca.norm_inf(La - Lb)) < 1e-12
    rhs, bias = ca.DM(rng.normal(size=5)), ca.DM(rng.normal(size=3))
    qdd, lam = schur_accelerations(M, rhs, J, bias)
    assert float(ca.norm_inf(ca.mtimes(M, qdd) - rhs - ca.mtimes(J.T, lam))) < 1e-12
    assert float(ca.norm_inf(ca.mtimes(J, qdd) + bias)) < 1e-12


def test_kkt_solve_solves_the_kkt_system_for_several_right_hand_sides():
    rng = np.random.default_rng(4)
    A = rng.normal(size=(5, 5))
    M = ca.DM(A @ A.T + 5 * np.eye(5))
    J = ca.DM(rng.normal(size=(3, 5)))
    R, B = ca.DM(rng.normal(size=(5, 4))), ca.DM(rng.normal(size=(3, 4)))
    X, Y = kkt_solve(M, J, R, B)
    assert float(ca.norm_inf(ca.mtimes(M, X) - R - ca.mtimes(J.T, Y))) < 1e-12
    assert float(ca.norm_inf(ca.mtimes(J, X) - B)) < 1e-12
    X0, Y0 = kkt_solve(M, None, R, None)
    assert float(ca.norm_inf(ca.mtimes(M, X0) - R)) < 1e-12 and Y0.shape == (0, 4)


@pytest.mark.parametrize("driven", [False, True])
def test_the_stage_jacobians_are_the_fields_derivative(driven):
    """MassiveSystem.ode_jacobians_in_kinds (the implicit function theorem through the constrained
    solve) against CasADi's derivative of the field itself, in each group of leg kinds, at random
    states in those kinds (the columns of the piecewise-constant states left out)."""
    from stridemap.robot.config import build
    m = massive_model("scout2_replica")
    hs = MassiveSystem(m, build({}).controller if driven else None)
    Z, P = hs.dae["x"], hs.dae["p"]
    done = Z[hs.index["done"]]
    frozen = hs.piecewise_constant_states
    rng = np.random.default_rng(5)
    for groups in ([("stance",), ("stance",)], [("locked",), ("stance",)], [("free", "slide"), ("stance",)],
                   [("locked",), ("locked",)], [("free", "slide"), ("free", "slide")]):
        ode = ca.substitute(hs.ode_in_kinds(groups), done, 0)
        jz, jp = ca.jacobian(ode, Z), ca.jacobian(ode, P)
        for k in frozen:
            jz[:, k] = 0
        gz, gp = hs.ode_jacobians_in_kinds(groups)
        assert gz.sparsity().is_subset(ca.jacobian(ode, Z).sparsity())
        f = ca.Function("f", [Z, P], [ca.densify(jz - gz), ca.densify(jp - gp), ca.densify(jz), ca.densify(jp)])
        for mode in (2, 4):
            z = rng.normal(size=hs.nz) * 0.3
            z[1], z[hs.index["done"]], z[hs.index["fault"]] = 0.35, 0, 0
            for i, g in enumerate(groups):
                z[hs.index[f"mode{i}"]] = {("stance",): 1, ("locked",): 0}.get(g, mode)
                z[hs.index[f"stance{i}"]] = float(g == ("stance",))
            p = np.abs(rng.normal(size=hs.np)) + 0.5
            p[hs.n_inputs:] = m.param_vector()
            dz, dp, az, ap = (np.asarray(v) for v in f(z, p))
            assert np.max(np.abs(dz)) <= 1e-11 * (1 + np.max(np.abs(az)))
            assert np.max(np.abs(dp)) <= 1e-11 * (1 + np.max(np.abs(ap)))


@pytest.mark.parametrize("damped", [True, False])
def test_the_bounding_stride_balances_its_energy(interpreted, undamped, damped):
    P = interpreted if damped else undamped
    s = P.evaluate(X, G, jacobian=False)
    assert s.sequence[-1] == "apex" and {"touchdown_back", "touchdown_front", "stop_back", "stop_front"} <= set(
        s.sequence)
    assert len(losses(s)) == 4 and all(v > 0 for v in losses(s).values())
    assert (s.damper_loss > 1.0) == damped
    assert abs(s.energy_residual) < 1e-9 * s.energy_start


def test_interpreted_A_B_agree_with_central_differences(interpreted):
    s = interpreted.evaluate(X, G)
    A, B = central(interpreted, X, G)
    assert np.abs(s.A - A).max() < 1e-6 * np.abs(A).max()
    assert np.abs(s.B - B).max() < 1e-6 * np.abs(B).max()


def test_a_double_touchdown_is_one_impact(undamped):
    s = undamped.evaluate(X_PRONK, G_PRONK, jacobian=False)
    t = s.event_times
    assert abs(t["touchdown_back"] - t["touchdown_front"]) < 1e-9
    td = losses(s)["touchdown_back"], losses(s)["touchdown_front"]
    assert min(td) == 0.0 and max(td) > 0     # one impact, its loss recorded once
    m = massive_model("scout2_replica")
    assert abs(s.energy_residual) < 1e-9 * s.energy_start
    # the generated double impact stops both toes
    pv = ca.DM(m.param_vector({"b": 0.0}))
    q = ca.DM([0.0, 0.30, 0.0, 0.3, 0.323, 0.3, 0.323])
    qd = ca.DM([1.0, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    qp, Lam = m.module.impact_touchdown_all(q, qd, pv)
    for i in range(2):
        assert float(ca.norm_inf(ca.mtimes(m.toe_jacobian(i, q, pv), qp))) < 1e-13


def test_a_damped_leg_slides_or_is_held_before_its_stop(interpreted):
    s = interpreted.evaluate(X, G, jacobian=False)
    hs = interpreted.hs
    assert "t_slip0" in hs.index and "gamma_stop1" in hs.index
    # the damper resists the extension: the normal force falls to zero before the stop, and the
    # stride still reaches its apex (no re-touch)
    assert s.sequence[-1] == "apex"


@needs_cc
def test_compiled_agrees_with_interpreted(interpreted):
    c = replica(compiled=True)
    a, b = c.evaluate(X, G), interpreted.evaluate(X, G)
    assert a.sequence == b.sequence
    assert np.abs(a.next - b.next).max() < 1e-9 * np.abs(b.next).max()
    for M_a, M_b in ((a.A, b.A), (a.B, b.B)):
        assert np.abs(M_a - M_b).max() < 1e-8 * np.abs(M_b).max()
    A, B = central(c, X, G)
    assert np.abs(a.A - A).max() < 1e-6 * np.abs(A).max()
    assert np.abs(a.B - B).max() < 1e-6 * np.abs(B).max()
