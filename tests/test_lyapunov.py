"""Lyapunov solves of every factorisation kind against scipy, and the modal form's cap."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

import lmi_sof
from lmi_sof.lyapunov import (
    BLOCKED_MIN_N,
    CLUSTER_KAPPA,
    MODAL_MAX_COND,
    ModalLyapunov,
    SchurLyapunov,
    closed_loop_factorization,
)

# relative (Frobenius) tolerance of every dense solve against solve_continuous_lyapunov
RTOL = 1e-9


def _rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


def _check_solves(fac, A, Q, rtol=RTOL):
    assert _rel(fac.solve_observability(Q), solve_continuous_lyapunov(A.T, -Q)) <= rtol
    assert _rel(fac.solve_controllability(Q), solve_continuous_lyapunov(A, -Q)) <= rtol


def _balanced_cond(fac):
    """Exact 2-norm condition number of the modal transformation of the balanced matrix."""
    V = fac.V if fac.scale is None else fac.V / fac.scale[:, None]
    return np.linalg.cond(V)


def _jordan_in_random(n=40, size=4, eps=1e-10, seed=3):
    """A stable random matrix with a nearly defective size-``size`` Jordan block inside."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.5 * np.eye(n)
    J = -2.0 * np.eye(size) + np.diag(np.ones(size - 1), 1)
    J[-1, 0] = eps  # eigenvalues -2 + eps^(1/4) * roots of unity: kappa ~ 1e7
    A[:size, :size] = J
    A[size:, :size] = 0.0  # block upper triangular: the Jordan block stays an exact cluster
    return A


def _actuators(seed=4):
    """Five identical second-order actuators (repeated poles) driving a random plant."""
    rng = np.random.default_rng(seed)
    act = np.kron(np.eye(5), np.array([[0.0, 1.0], [-400.0, -28.0]]))  # 20 rad/s, ζ = 0.7
    R = rng.standard_normal((40, 40)) / 7 - 2 * np.eye(40)
    return np.block([[act, np.zeros((10, 40))], [0.1 * rng.standard_normal((40, 10)), R]])


def _lightly_damped(seed=5):
    """Structural modes with damping ratios 1e-4 .. 1e-2 (eigenvalues next to the axis)."""
    rng = np.random.default_rng(seed)
    w = np.linspace(5.0, 80.0, 20)
    z = np.geomspace(1e-4, 1e-2, 20)
    blocks = [np.array([[0.0, 1.0], [-wi**2, -2 * zi * wi]]) for wi, zi in zip(w, z, strict=True)]
    A = np.zeros((40, 40))
    for i, b in enumerate(blocks):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = b
    T = np.eye(40) + 0.05 * rng.standard_normal((40, 40))  # a mild similarity
    return T @ A @ np.linalg.inv(T)


@pytest.fixture(scope="module")
def aircraft_loops():
    """The regional aircraft's closed loop (work coordinates) open and at a small gain."""
    prob = lmi_sof.models.aircraft().sof_problem()
    model = lmi_sof.CostModel(prob)
    w = model.work
    G = 5e-4 * np.array([[1.0, -0.5, 0.2, 0.0, 0.4, -0.1], [0.2, 0.1, -0.3, 0.5, 0.0, 0.2]])
    return [w.A, w.A - w.B @ prob.transformed_gain(G) @ w.C]


def _psd(n, seed=0, rank=3):
    F = np.random.default_rng(seed).standard_normal((rank, n))
    return F.T @ F + 1e-3 * np.eye(n)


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
    assert np.isclose(lyap.radius, np.max(np.abs(np.linalg.eigvals(A))), rtol=1e-12)
    assert lyap.nsolve == 2 and lyap.is_stable


def test_unstable_matrix_is_flagged():
    A = np.array([[0.1, 1.0], [-1.0, 0.1]])  # complex pair with positive real part
    lyap = SchurLyapunov(A)
    assert not lyap.is_stable
    assert np.isclose(lyap.abscissa, 0.1)
    rng = np.random.default_rng(7)
    big = rng.standard_normal((40, 40)) / np.sqrt(40) - 0.5 * np.eye(40)
    big[0, 0] = 3.0
    for hint in (None, "eigen"):
        fac = closed_loop_factorization(big, hint=hint)
        assert not fac.is_stable
        assert np.isclose(fac.abscissa, np.max(np.linalg.eigvals(big).real), rtol=1e-10)


def test_eigen_solves_match_scipy_on_a_diagonalisable_matrix():
    rng = np.random.default_rng(1)
    n = 40
    A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.5 * np.eye(n)
    Q = _psd(n)
    for hint in (None, "eigen"):
        fac = closed_loop_factorization(A, hint=hint)
        assert fac.kind == "eigen" and fac.c == 0 and fac.is_stable
        _check_solves(fac, A, Q, rtol=1e-12)
    assert closed_loop_factorization(A, path="schur").kind == "schur"
    assert closed_loop_factorization(A[:10, :10]).kind == "schur"  # below MODAL_MIN_N
    assert closed_loop_factorization(A[:10, :10], path="eigen").kind == "eigen"


@pytest.mark.parametrize("make", [_jordan_in_random, _actuators, _lightly_damped],
                         ids=["jordan-block", "repeated-actuator-poles", "lightly-damped"])
def test_modal_solves_on_nearly_defective_and_lightly_damped_matrices(make):
    A = make()
    fac = closed_loop_factorization(A)
    assert fac.kind in ("eigen", "block")
    _check_solves(fac, A, _psd(A.shape[0]))
    assert fac.cond <= MODAL_MAX_COND
    assert _balanced_cond(fac) <= 1.5 * MODAL_MAX_COND  # the estimate is a power iteration
    if make is _jordan_in_random:
        # the four nearly coalescing eigenvalues are in the triangular cluster block (with
        # at most a neighbour they make ill conditioned)
        assert fac.kind == "block" and 4 <= fac.c <= 6
        assert np.sum(np.abs(np.diag(fac.DC) + 2.0) < 1e-2) == 4


def test_aircraft_loops_take_the_block_form_within_the_cap(aircraft_loops):
    for A in aircraft_loops:
        fac = closed_loop_factorization(A)
        # the aerodynamic lag roots are nearly defective clusters (eigenvalue condition
        # numbers up to 1e9): a triangular block, the rest 1x1 modal blocks
        assert fac.kind == "block" and 0 < fac.c < A.shape[0] // 2
        assert np.max(fac.kappa) > 1e6 > CLUSTER_KAPPA
        assert fac.cond <= MODAL_MAX_COND
        assert _balanced_cond(fac) <= 1.5 * MODAL_MAX_COND
        _check_solves(fac, A, _psd(A.shape[0]))


def test_cap_sends_an_ill_conditioned_loop_to_the_schur_form(aircraft_loops):
    A = aircraft_loops[1]
    # a cap below what any cluster choice reaches: never an inaccurate modal form
    fac = closed_loop_factorization(A, max_cond=10.0)
    assert fac.kind == "schur"
    _check_solves(fac, A, _psd(A.shape[0]))


def test_jordan_block_takes_the_schur_path():
    n = 35
    A = -np.eye(n) + np.diag(np.ones(n - 1), 1)  # one defective eigenvalue -1
    fac = closed_loop_factorization(A, path="eigen")
    assert fac.kind == "schur" and fac.is_stable
    X = fac.solve_observability(np.eye(n))
    np.testing.assert_allclose(X, solve_continuous_lyapunov(A.T, -np.eye(n)), rtol=1e-9,
                               atol=1e-9)


@pytest.mark.parametrize("make", [_jordan_in_random, _lightly_damped])
def test_coordinate_solves_of_every_kind(make):
    """``A = V D W``: coordinate solves, stacked and Hermitian, give the dense solutions."""
    A = make()
    n = A.shape[0]
    rng = np.random.default_rng(8)
    Qs = [_psd(n, seed=s) for s in range(3)]
    for fac in (closed_loop_factorization(A), closed_loop_factorization(A, path="schur")):
        V, W = fac.V, fac.W
        assert np.linalg.norm(W @ V - np.eye(n)) <= 1e-8
        # thin products in real arithmetic equal the complex ones
        F, Fw = rng.standard_normal((3, n)), rng.standard_normal((n, 2))
        for got, ref in [(fac.right(F), F @ V), (fac.left(Fw), W @ Fw),
                         (fac.gram_right(F), (F @ V).conj().T @ (F @ V)),
                         (fac.gram_right(np.eye(n)), V.conj().T @ V),
                         (fac.gram_left(Fw), (W @ Fw) @ (W @ Fw).conj().T),
                         (fac.gram_left(np.eye(n)), W @ W.conj().T)]:
            assert np.linalg.norm(got - ref) <= 1e-12 * np.linalg.norm(ref)
        Qc = np.stack([V.conj().T @ Q @ V for Q in Qs])
        Wc = np.stack([W @ Q @ W.conj().T for Q in Qs])
        Y = fac.solve_observability_coords(Qc, hermitian=True)
        Z = fac.solve_controllability_coords(Wc, hermitian=True)
        for i, Q in enumerate(Qs):
            assert _rel((W.conj().T @ Y[i] @ W).real, solve_continuous_lyapunov(A.T, -Q)) <= RTOL
            assert _rel((V @ Z[i] @ V.conj().T).real, solve_continuous_lyapunov(A, -Q)) <= RTOL
        # a non-Hermitian right-hand side (general Sylvester form in coordinates)
        R = rng.standard_normal((n, n))
        Yg = fac.solve_observability_coords(V.conj().T @ R @ V)
        assert _rel((W.conj().T @ Yg @ W).real, solve_continuous_lyapunov(A.T, -R)) <= RTOL
        Zg = fac.solve_controllability_coords(W @ R @ W.conj().T)
        assert _rel((V @ Zg @ V.conj().T).real, solve_continuous_lyapunov(A, -R)) <= RTOL


def test_modal_build_refuses_what_it_cannot_do_accurately():
    n = 40
    A = -np.eye(n) + np.diag(np.ones(n - 1), 1)  # a single defective eigenvalue, size n
    assert ModalLyapunov.build(A) is None  # the cluster would be the whole matrix


def test_blocked_triangular_solves_match_scipy_above_the_blocking_size():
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


@pytest.mark.parametrize("make", [_jordan_in_random, _lightly_damped, "aircraft"])
def test_real_congruences_equal_the_complex_products(make, aircraft_loops):
    """``V^H Q V``, ``W Q W^H`` and back to dense in real arithmetic (block ``T`` factors)."""
    A = aircraft_loops[1] if make == "aircraft" else make()
    n = A.shape[0]
    rng = np.random.default_rng(9)
    fac = closed_loop_factorization(A)
    assert fac.kind in ("eigen", "block")
    if make == "aircraft":  # the block kind, balanced coordinates
        assert fac.kind == "block" and fac.scale is not None
    V, W = fac.V, fac.W
    Q = rng.standard_normal((n, n))
    Q = Q + Q.T
    H = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    H = H + H.conj().T
    for got, ref in [(fac.observability_coords(Q), V.conj().T @ Q @ V),
                     (fac.controllability_coords(Q), W @ Q @ W.conj().T),
                     (fac.observability_dense(H), (W.conj().T @ H @ W).real),
                     (fac.controllability_dense(H), (V @ H @ V.conj().T).real)]:
        assert np.linalg.norm(got - ref) <= 1e-12 * np.linalg.norm(ref)
    schur_fac = closed_loop_factorization(A, path="schur")
    Z = schur_fac.Z
    assert np.allclose(schur_fac.observability_coords(Q), Z.T @ Q @ Z, rtol=0, atol=1e-12 * n)
    assert np.allclose(schur_fac.controllability_dense(Q), Z @ Q @ Z.T, rtol=0, atol=1e-12 * n)
