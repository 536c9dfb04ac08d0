"""stridemap.control.energy: the energy-level coordinates (Eqs. 4.9-4.11) and the projection onto a level."""
import numpy as np
import pytest

from stridemap.control import energy_and_gradient, energy_level, project_to_energy_level


def test_energy_level_basis_is_tangent(scout2, fig310):
    lev = energy_level(scout2, fig310.state)
    assert lev.eliminated == 0 and lev.coordinates == ("theta", "xdot", "thetadot")
    np.testing.assert_allclose(lev.gradient @ lev.basis, 0, atol=1e-12)
    np.testing.assert_allclose(lev.coordinate_map @ lev.basis, np.eye(3), atol=0)
    # ∇E against central differences of P.energy (FD only in tests)
    h = 1e-6
    fd = [(scout2.energy(fig310.state + h * e) - scout2.energy(fig310.state - h * e)) / (2 * h) for e in np.eye(4)]
    np.testing.assert_allclose(lev.gradient, fd, rtol=1e-7, atol=1e-7)


def test_projection_reaches_the_energy_and_keeps_the_other_states(scout2, fig310):
    x = fig310.state + [0.0, 0.01, 0.0, 0.1]
    x0 = project_to_energy_level(scout2, x, fig310.energy)
    assert abs(scout2.energy(x0) - fig310.energy) <= 1e-13 * fig310.energy
    np.testing.assert_array_equal(x0[[0, 1, 3]], x[[0, 1, 3]])            # only xdot moved
    E, g = energy_and_gradient(scout2, x0)
    assert E == scout2.energy(x0) and g.shape == (4,)


def test_bad_inputs(scout2, fig310):
    x = fig310.state
    with pytest.raises(ValueError, match="no apex state with energy"):
        project_to_energy_level(scout2, x, 1.0)
    with pytest.raises(ValueError, match="solve_for must be one of"):
        project_to_energy_level(scout2, x, fig310.energy, "z")
    with pytest.raises(ValueError, match="finite number"):
        project_to_energy_level(scout2, x, float("nan"))
