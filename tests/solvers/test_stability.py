"""Stability analysis: energy eigenvalue, restriction to the energy level."""
import numpy as np
import pytest

from conftest import DEG
from stridemap.solvers.fixedpoint import fixed_touchdown, symmetric
from stridemap.solvers.stability import analyse, energy_gradient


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


@pytest.mark.parametrize("rho,expected", [
    (1 - 1e-12, "marginal"), (1 + 1e-12, "marginal"), (1.0, "marginal"),
    (1 - 1e-6, "stable"), (1 + 1e-6, "unstable"), (0.0, "stable"),
])
def test_verdict_near_the_unit_circle_is_not_decided_by_rounding(rho, expected):
    """Issue 10: a radius within MARGINAL_TOL of 1 is marginal, not stable or unstable."""
    from stridemap.solvers.stability import MARGINAL_TOL
    assert MARGINAL_TOL == 1e-9
    # a conservative 3x3 map: energy eigenvalue 1 (left eigenvector e_0), a rotation of radius rho
    c, s = rho * np.cos(0.7), rho * np.sin(0.7)
    A = np.array([[1.0, 0.0, 0.0], [0.2, c, -s], [0.1, s, c]])
    rep = analyse(A, grad_energy=np.array([1.0, 0.0, 0.0]))
    assert rep.unit_index is not None and rep.spectral_radius == pytest.approx(rho, abs=1e-14)
    assert rep.verdict == expected and rep.stable is (expected == "stable")
    # and without conservation, a real eigenvalue of modulus rho (sign -: the flip side of the circle)
    rep2 = analyse(np.diag([-rho, 0.3]), conservative=False)
    assert rep2.verdict == expected and rep2.stable is (expected == "stable")


def test_report_rejects_a_verdict_that_contradicts_its_radius():
    from stridemap.solvers.stability import StabilityReport
    z = np.array([0.5 + 0j])
    with pytest.raises(ValueError, match="verdict"):
        StabilityReport(z, None, None, z, 0.5, "unstable")
    from stridemap.solvers.stability import verdict
    with pytest.raises(ValueError, match="spectral_radius"):
        verdict(float("nan"))


def test_verdict_of_a_family_member_matches_stable(scout2):
    fp = symmetric(scout2, 0.35, 1.0, 90 * DEG)
    assert fp.stability.verdict == "unstable" and fp.stability.stable is False


def test_eig_is_numpys_through_lapack():
    """``_eig`` (LAPACK dgeev through scipy) returns what numpy.linalg.eig / eigvals return: the
    same eigenvalues to the last bit and the same dtype (real when every eigenvalue is real), and
    the same unit eigenvectors with the complex pairs unpacked (to rounding: the two LAPACK builds
    may round the back-transformation differently)."""
    from stridemap.solvers.stability import _eig
    rng = np.random.default_rng(7)
    kinds = set()
    for n in (1, 2, 3, 4, 6):
        for t in range(200):
            M = rng.standard_normal((n, n)) * [1e-3, 1.0, 1e3][t % 3]
            if t % 4 == 0:
                M = M @ M.T   # real eigenvalues
            w, v = np.linalg.eig(M)
            w2, v2 = _eig(M, vectors=True)
            w3, none = _eig(M, vectors=False)
            kinds.add(w.dtype.kind)
            assert none is None
            assert w2.dtype == w.dtype and v2.dtype == v.dtype and w3.dtype == w.dtype
            assert np.array_equal(w2, w) and np.array_equal(w3, np.linalg.eigvals(M))
            np.testing.assert_allclose(v2, v, rtol=0, atol=1e-13)
            np.testing.assert_allclose(M @ v2, v2 * w2, rtol=0, atol=1e-12 * max(1.0, np.abs(M).max()))
    assert kinds == {"f", "c"}


def test_eig_gives_numpys_bits_and_errors_where_dgeev_alone_would_not(capfd):
    """Beyond the plain case: the eigenvalues of numpy's eig to the last bit (signed zeros of a
    singular integer matrix with a complex pair included), also for matrices whose entries
    dgeev scales (scipy's returns the scaled eigenvalues: [[3e150]] → 1.49e138), and numpy's
    LinAlgError for NaN, inf, non-square, 0- and 1-dimensional input; analyse the same."""
    from stridemap.solvers.stability import _eig
    rng = np.random.default_rng(11)
    for t in range(400):
        n = int(rng.integers(1, 7))
        M = rng.standard_normal((n, n))
        M = np.round(M) if t % 2 else M * [1e150, 1e-300, 1e200, 1e-150][t % 4]
        for vectors in (True, False):
            w = np.linalg.eig(M)[0] if vectors else np.linalg.eigvals(M)
            w2 = _eig(M, vectors)[0]
            assert w2.dtype == w.dtype and w2.tobytes() == w.tobytes(), (M, w, w2)
        r = analyse(M)
        assert r.spectral_radius == float(np.abs(np.linalg.eig(M.T)[0]).max())   # (as analyse took it)
    assert analyse([[3e150]]).spectral_radius == 3e150
    for bad in ([[np.nan, 0.0], [0.0, 1.0]], [[np.inf, 0.0], [0.0, 1.0]], np.ones((2, 3)), [1.0, 2.0], 2.0):
        for vectors in (True, False):
            with pytest.raises(np.linalg.LinAlgError):
                _eig(np.asarray(bad, float), vectors)
        with pytest.raises(np.linalg.LinAlgError):
            analyse(bad)
    assert analyse(np.zeros((0, 0))).spectral_radius == 0.0
    assert "DGEEV" not in capfd.readouterr().err   # (LAPACK's complaint about an empty matrix)
