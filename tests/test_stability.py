"""Stability analysis: energy eigenvalue, restriction to the energy level."""
import numpy as np
import pytest

from conftest import DEG
from stridemap.fixedpoint import fixed_touchdown, symmetric
from stridemap.stability import analyse, energy_gradient


def test_energy_level_eigenvalues_are_the_non_unit_ones(scout2):
    fp = symmetric(scout2, 0.35, 2.0, 150 * DEG)
    st = fp.stability
    others = np.delete(st.eigenvalues, st.unit_index)
    a = np.sort_complex(np.round(others, 7))
    b = np.sort_complex(np.round(st.eigenvalues_energy_level, 7))
    assert np.allclose(a, b, atol=1e-6)


def test_left_eigenvector_of_unit_eigenvalue_is_energy_gradient(scout2):
    fp = symmetric(scout2, 0.35, 2.0, 150 * DEG)
    g = energy_gradient("scout2", scout2.params, fp.state)
    # dE(P(x)) = dE(x): g^T A = g^T
    assert np.max(np.abs(g @ fp.stride.A - g)) / np.max(np.abs(g)) < 1e-8


def test_analyse_without_conservation():
    rep = analyse(np.diag([0.5, -0.2]), conservative=False)
    assert rep.unit_index is None and rep.spectral_radius == pytest.approx(0.5) and rep.stable


def test_one_mps_family_member_is_unstable(scout2):
    """Fig. 4.6: at 1 m/s, 0.35 m one eigenvalue stays outside the unit circle."""
    fp = symmetric(scout2, 0.35, 1.0, 90 * DEG)
    assert not fp.stability.stable and fp.stability.spectral_radius > 1.5


def test_no_energy_eigenvalue_removed_when_none_is_near_one():
    """Review finding: an unstable eigenvalue must never be dropped as 'the energy one'."""
    rep = analyse(np.diag([2.0, 0.5]), grad_energy=np.array([1.0, 0.0]))
    assert rep.unit_index is None and rep.spectral_radius == pytest.approx(2.0) and not rep.stable
