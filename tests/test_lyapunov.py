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
