"""Schur-reusing Lyapunov solves against scipy."""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from lmi_sof.lyapunov import SchurLyapunov


def test_solves_match_scipy_and_abscissa_matches_eigenvalues():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((12, 12)) - 4 * np.eye(12)
    Q = rng.standard_normal((12, 12))
    Q = Q @ Q.T
    lyap = SchurLyapunov(A)
    np.testing.assert_allclose(lyap.solve_observability(Q),
                               solve_continuous_lyapunov(A.T, -Q), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(lyap.solve_controllability(Q),
                               solve_continuous_lyapunov(A, -Q), rtol=1e-10, atol=1e-12)
    assert np.isclose(lyap.abscissa, np.max(np.linalg.eigvals(A).real), atol=1e-12)
    assert lyap.nsolve == 2 and lyap.is_stable


def test_unstable_matrix_is_flagged():
    A = np.array([[0.1, 1.0], [-1.0, 0.1]])  # complex pair with positive real part
    lyap = SchurLyapunov(A)
    assert not lyap.is_stable
    assert np.isclose(lyap.abscissa, 0.1)


def test_eigen_solves_match_scipy_on_a_diagonalisable_matrix():
    from lmi_sof.lyapunov import EigenLyapunov, closed_loop_factorization

    rng = np.random.default_rng(1)
    n = 40
    A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.5 * np.eye(n)
    Q = rng.standard_normal((n, 3))
    Q = Q @ Q.T
    ev = EigenLyapunov(A)
    assert ev.cond < 1e3 and ev.is_stable
    for got, ref in [(ev.solve_observability(Q), solve_continuous_lyapunov(A.T, -Q)),
                     (ev.solve_controllability(Q), solve_continuous_lyapunov(A, -Q))]:
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10 * np.abs(ref).max())
    assert closed_loop_factorization(A).kind == "eigen"
    assert closed_loop_factorization(A, path="schur").kind == "schur"
    assert closed_loop_factorization(A[:10, :10]).kind == "schur"  # below EIGEN_MIN_N


def test_jordan_block_takes_the_schur_path():
    from lmi_sof.lyapunov import closed_loop_factorization

    n = 35
    A = -np.eye(n) + np.diag(np.ones(n - 1), 1)  # one defective eigenvalue -1
    fac = closed_loop_factorization(A, path="eigen")
    assert fac.kind == "schur" and fac.is_stable
    X = fac.solve_observability(np.eye(n))
    np.testing.assert_allclose(X, solve_continuous_lyapunov(A.T, -np.eye(n)), rtol=1e-9,
                               atol=1e-9)


def test_blocked_triangular_solves_match_scipy_above_the_blocking_size():
    from lmi_sof.lyapunov import BLOCKED_MIN_N

    rng = np.random.default_rng(2)
    n = BLOCKED_MIN_N + 37  # odd split points, many 2x2 blocks (complex pairs)
    A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.2 * np.eye(n)
    assert np.sum(np.abs(np.linalg.eigvals(A).imag) > 0) > 10
    Q = rng.standard_normal((n, n))
    Q = Q @ Q.T
    lyap = SchurLyapunov(A)
    for got, ref in [(lyap.solve_observability(Q), solve_continuous_lyapunov(A.T, -Q)),
                     (lyap.solve_controllability(Q), solve_continuous_lyapunov(A, -Q))]:
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10 * np.abs(ref).max())
