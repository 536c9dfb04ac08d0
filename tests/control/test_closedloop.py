"""stridemap.control.closedloop: the iterated closed loop, its record, and the ground heights it validates
(rough ground in depth: test_terrain.py)."""
import numpy as np
import pytest

from stridemap import ReturnMap
from stridemap.control import PassiveController, simulate


def test_run_records_states_inputs_and_convergence(scout2, fig310, ctrl):
    x0 = fig310.state + [0.0, 0.0, 0.0, 0.01]
    run = simulate(scout2, ctrl, x0, 3)
    assert run.strides == 3 and run.states.shape == (4, 4) and run.inputs.shape == (3, 2)
    np.testing.assert_array_equal(run.states[0], x0)
    for n in range(3):
        np.testing.assert_array_equal(run.states[n + 1], scout2(run.states[n], run.inputs[n]))
    at = simulate(scout2, PassiveController(fig310.touchdown), fig310.state, 5, target=fig310.state,
                  stop_when_converged=True)
    assert at.converged_at == 0 and at.strides == 0 and at.ground is None


def test_ground_heights_are_validated_by_the_map(slip):
    """The closed loop's heights are the map's own (ReturnMap.ground_heights): one per leg."""
    np.testing.assert_array_equal(slip.ground_heights(-0.05), [-0.05])
    flat = slip.ground_heights(None)
    assert flat.tolist() == [0.0] and not flat.flags.writeable
    run = simulate(slip, PassiveController(np.deg2rad([28.0])), [1.0, 7.0], 2, ground=[[-0.01], [0.02]])
    np.testing.assert_array_equal(run.ground, [[-0.01], [0.02]])
    with pytest.raises(ValueError, match="within"):
        slip.ground_heights(2 * slip.params.l0)
    with pytest.raises(ValueError, match="must be finite"):
        simulate(slip, PassiveController(np.deg2rad([28.0])), [1.0, 7.0], 2, ground=[0.0, np.nan])


def test_bad_inputs(scout2, fig310):
    with pytest.raises(ValueError, match="strides"):
        simulate(scout2, PassiveController(fig310.touchdown), fig310.state, -1)
    with pytest.raises(ValueError, match="x0 must have 4 values"):
        simulate(scout2, PassiveController(fig310.touchdown), fig310.state[:3], 1)


def test_a_failing_stride_ends_the_run_and_is_recorded():
    P = ReturnMap("slip")
    run = simulate(P, PassiveController(np.deg2rad([60.0])), [0.5, 7.0], 3)   # the toe starts below the ground
    assert run.failure is not None and run.failure_stride == 0 and run.strides == 0 and run.message
