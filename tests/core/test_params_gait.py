"""Parameter defaults and the gait table (parameter validation: tests/cli/test_bad_input.py)."""
import pytest

from stridemap import get_model
from stridemap.core.gait import SCOUT2_BOUND
from stridemap.core.params import Scout2Params


def test_defaults_and_dimensionless_inertia():
    p = Scout2Params()
    assert p.k_b == p.k_f == 7040.0
    assert p.j == pytest.approx(0.742, abs=5e-4)   # Eq. 4.12


def test_gait_table():
    assert SCOUT2_BOUND.phase_of((1, 1)) == "double_stance"
    seq = SCOUT2_BOUND.sequences["mid_flight"]
    assert SCOUT2_BOUND.phase_sequence(seq) == (
        "double_flight", "back_stance", "double_flight", "front_stance", "double_flight")
    with pytest.raises(ValueError, match="no phase"):
        SCOUT2_BOUND.phase_of((2, 0))


def test_virtual_leg_damping_and_the_power_of_b_and_tau_in_every_phase():
    """dE/dt = -b sum(l_dot^2) + sum(tau phi_dot) over the stance legs, in every phase of the
    generated Scout II equations: one damping b per virtual leg, hip power tau * phi_dot."""
    import casadi as ca
    import numpy as np

    model = get_model("scout2")
    c = model.constants
    assert c["virtual_damping"].value == 2 * c["table_damping"].value == 90.0
    params = Scout2Params(b=c["virtual_damping"].value, tau_b=3.0, tau_f=-5.0)
    pv = model.param_vector(params)
    nq = model.nq
    q, qd, toe = ca.SX.sym("q", nq), ca.SX.sym("qd", nq), ca.SX.sym("toe", 2)
    rng = np.random.default_rng(3)
    for pattern in [(0, 0), (1, 0), (0, 1), (1, 1)]:
        qdd = model.accelerations(q, qd, toe, pattern, pv, additive=False)
        E = model.energy(q, qd, toe, pattern, pv)
        dE = ca.jtimes(E, ca.vertcat(q, qd), ca.vertcat(qd, qdd))
        expected = 0
        for i in range(2):
            if pattern[i]:
                l, gamma, l_dot, gamma_dot = model.leg(i, q, qd, toe, pv)
                tau = (params.tau_b, params.tau_f)[i]
                expected = expected - params.b * l_dot ** 2 + tau * (gamma_dot - qd[model.pitch_index])
        f = ca.Function("f", [q, qd, toe], [dE, expected])
        qv = np.array([0.0, 0.3, 0.05])
        qdv = rng.normal(size=3)
        toev = np.array([-0.276 + 0.05, 0.276 + 0.02])
        a, b = (float(v) for v in f(qv, qdv, toev))
        assert a == pytest.approx(b, rel=1e-12, abs=1e-12)
        assert pattern == (0, 0) or abs(b) > 1e-3


def test_the_template_declares_its_constants_and_guess():
    """Table 2.3's constants and the thesis's Fig. 3.10 guess come from the template (TEMPLATE metadata),
    not from the machinery; the stiffness default is two physical legs in parallel."""
    import math

    import numpy as np

    model = get_model("scout2")
    c = model.constants
    assert {n: (v.value, v.unit, v.source) for n, v in c.items()} == {
        "table_stiffness": (3520.0, "N/m", "Table 2.3"), "table_damping": (45.0, "N s/m", "Table 2.3"),
        "virtual_damping": (90.0, "N s/m", "Table 2.3, Sec. 2.2")}
    assert Scout2Params().k_b == Scout2Params().k_f == 2 * c["table_stiffness"].value
    assert np.array_equal(model.guess, [0.38, 0.0, 1.4, math.radians(120.0)])
    assert get_model("slip").guess is None and get_model("slip").constants == {}
    assert get_model("slip").pronk is None and model.pronk.template == "slip"


def test_the_scout2_constants_live_in_the_template_only():
    import stridemap.core.params as params
    for gone in ("THESIS_DAMPING", "SCOUT2_TABLE_STIFFNESS", "SCOUT2_VIRTUAL_DAMPING"):
        assert not hasattr(params, gone)
    c = get_model("scout2").constants
    assert c["virtual_damping"].value == 2 * c["table_damping"].value == 90.0    # two physical legs
    assert get_model("scout2").default_params().k_b == 2 * c["table_stiffness"].value
