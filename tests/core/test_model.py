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


def test_a_massive_template_is_a_model_of_the_one_registry():
    """Its kind comes from the generated module's TEMPLATE, not from its name; the registry lists it,
    by name, by the path of its generated module and of its template file alike."""
    from stridemap.core.model import available_models
    root = __import__("pathlib").Path(__file__).resolve().parents[2]
    m = get_model("massive_hopper")
    assert m.kind == "massive" and m.massive and "massive_hopper" in available_models()
    assert get_model("slip").kind == "massless" and not get_model("slip").massive
    assert get_model(str(root / "examples" / "generated" / "massive_hopper.py")).digest == m.digest
    assert m.state_names == ("y", "theta", "phi", "xdot", "thetadot", "phidot") and m.input_names == ("gamma_ref",)
    assert m.nq == 5 and m.apex_index == (1, 2, 3, 5, 7, 8) and m.torque_names == () and m.pins == ()
    assert m.params_type.__name__ == "MassiveHopperParams" and m.default_params().tau_st == 0.0
    assert m.param_vector(m.params_type(tau_st=-12.0)) == list(m.massive_model.param_vector({"tau_st": -12.0}))
    assert not m.is_passive(m.default_params()) and not m.has_neutral_angle and not m.has_symmetric_scheme
    d = m.describe()
    assert d["kind"] == "massive" and d["inputs"] == ["gamma_ref"] and d["phases"] == ["flight", "stance"]
    x, _ = m.example
    E, g = m.apex_energy(x, np.asarray(m.param_vector(m.default_params())))
    assert E > 0 and g.shape == (6,)
    with pytest.raises(ValueError, match="massless legs"):
        get_model("slip").massive_model
