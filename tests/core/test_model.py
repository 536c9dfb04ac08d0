"""Model layer: the additive-legs shortcut equals the phase-by-phase equations of motion."""
import itertools

import casadi as ca
import numpy as np
import pytest

from stridemap import get_model


@pytest.mark.parametrize("name", ["slip", "scout2"])
def test_additive_leg_forces_equal_blended_phases(name):
    m = get_model(name)
    nq, nl = m.nq, m.nlegs
    q, qd, toe = ca.SX.sym("q", nq), ca.SX.sym("qd", nq), ca.SX.sym("toe", nl)
    c = ca.SX.sym("c", nl)
    pv = ca.SX.sym("p", m.n_param_vector)
    contact = [c[i] == 1 for i in range(nl)]
    f = ca.Function("f", [q, qd, toe, c, pv], [m.accelerations(q, qd, toe, contact, pv, additive=True),
                                               m.accelerations(q, qd, toe, contact, pv, additive=False)])
    rng = np.random.default_rng(1)
    p = m.param_vector(m.default_params())
    p = np.array(p)
    p[m.generated.PARAMS.index("b")] = 40.0           # damping and torques on: still additive
    p[len(m.generated.PARAMS):] = rng.normal(size=len(m.generated.INPUTS))
    for _ in range(20):
        qv = np.array([0.1, 0.3, 0.05][:nq]) + 0.02 * rng.normal(size=nq)
        qdv = rng.normal(size=nq)
        tv = qv[0] + rng.uniform(-0.3, 0.3, size=nl)
        for pattern in itertools.product((0, 1), repeat=nl):
            a, b = f(qv, qdv, tv, pattern, p)
            a, b = np.asarray(a).ravel(), np.asarray(b).ravel()
            assert np.max(np.abs(a - b)) <= 1e-11 * max(1.0, np.max(np.abs(b)))


def test_passive_vector_zeroes_damping_and_torques():
    m = get_model("scout2")
    pv = ca.SX.sym("p", m.n_param_vector)
    out = m.passive_vector(pv)
    b = m.generated.PARAMS.index("b")
    assert out[b].is_zero() and all(out[len(m.generated.PARAMS) + i].is_zero() for i in range(2))
    assert m.is_passive(m.default_params()) and not m.is_passive(m.default_params().replace(b=45.0))
