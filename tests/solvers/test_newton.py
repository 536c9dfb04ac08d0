"""Gauss-Newton with minimum-norm steps (stridemap.solvers.newton)."""
import math

import numpy as np
import pytest

from stridemap.errors import NoConvergenceError
from stridemap.solvers.newton import _max_abs, gauss_newton, min_norm_step


def test_min_norm_step_is_the_truncated_pseudo_inverse():
    rng = np.random.default_rng(3)
    for rank in (4, 3, 2):
        U, _ = np.linalg.qr(rng.standard_normal((5, 5)))
        V, _ = np.linalg.qr(rng.standard_normal((4, 4)))
        s = np.array([3.0, 1.0, 0.5, 0.2])
        s[rank:] = 1e-13          # below rcond * s_max: dropped
        J = U[:, :4] @ np.diag(s) @ V.T
        r = rng.standard_normal(5)
        s_kept = np.where(s > 1e-9 * s[0], s, np.inf)
        expected = -(V @ ((U[:, :4].T @ r) / s_kept))
        np.testing.assert_allclose(min_norm_step(J, r), expected, rtol=0, atol=1e-12)
        # a list of lists gives the same step
        np.testing.assert_array_equal(min_norm_step(J.tolist(), r), min_norm_step(J, r))


def test_max_abs_is_numpys_including_nan_and_inf():
    cases = [np.array([1.0, -3.0, 2.0]), np.array([-0.0]), np.array([1.0, np.nan, 5.0]),
             np.array([np.nan, 1.0]), np.array([1.0, -np.inf]), np.array([1e308, 1e308]),
             np.array([2, -7]), [1.0, -4.0], np.array([[1.0, -2.0]])]
    for r in cases:
        got, want = _max_abs(r), float(np.abs(r).max())
        assert (math.isnan(got) and math.isnan(want)) or got == want, (r, got, want)
    with pytest.raises(ValueError):
        _max_abs(np.array([]))


def test_gauss_newton_converges_quadratically_on_a_consistent_overdetermined_system():
    f = lambda z: (np.array([z[0] ** 2 - 2.0, z[0] ** 2 - 2.0]), np.array([[2 * z[0]], [2 * z[0]]]), None)
    res = gauss_newton(f, [1.0])
    assert res.z[0] == pytest.approx(math.sqrt(2), abs=1e-15)
    h = res.history
    # (down to the rounding floor, 1e-15)
    assert all(h[k + 1] <= max(2 * h[k] ** 2, 1e-15) for k in range(len(h) - 1) if h[k] < 1e-2)


def test_gauss_newton_reports_a_non_finite_residual_as_no_convergence():
    f = lambda z: (np.array([np.nan]), np.array([[1.0]]), None)
    with pytest.raises(NoConvergenceError):
        gauss_newton(f, [1.0], maxiter=3)


def test_a_non_finite_jacobian_is_refused_at_once():
    """LAPACK's dgesdd never returns on some matrices with an inf entry (this 4x5 one): the
    step refuses a non-finite J with the entry named, in a child process with a deadline (a
    regression would hang, not fail)."""
    import subprocess
    import sys
    code = ("import numpy as np; from stridemap.solvers.newton import min_norm_step\n"
            "J = np.random.default_rng(1).standard_normal((4, 5)); J[0, 3] = np.inf\n"
            "try:\n    min_norm_step(J, np.ones(4))\nexcept ValueError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert "must be finite" in out.stdout and "(0, 3)" in out.stdout, (out.stdout, out.stderr)
    for bad in (np.nan, -np.inf):
        J = np.eye(3)
        J[2, 0] = bad
        with pytest.raises(ValueError, match="must be finite"):
            min_norm_step(J, np.ones(3))
