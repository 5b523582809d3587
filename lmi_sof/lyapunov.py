"""Many Lyapunov solves from one factorisation of the closed-loop matrix.

``scipy.linalg.solve_continuous_lyapunov`` refactorises its matrix on every call;
a Newton iteration needs ``2 + k`` solves with the same ``A_cl``, so ``A_cl`` is
factorised once per iterate, in one of two ways:

* :class:`SchurLyapunov`: the real Schur form ``A_cl = Z T Z'``; each solve is one
  LAPACK ``trsyl`` on the quasi-triangular ``T`` (Bartels-Stewart). Backward stable
  for any matrix, but ``trsyl`` is level-2 BLAS: at ``n = 1000`` one solve costs
  almost as much as the Schur decomposition itself.
* :class:`EigenLyapunov`: the eigendecomposition ``A_cl = V Λ V^{-1}``; a solve is
  a congruence by ``V`` (or ``V^{-1}``) and an elementwise division by
  ``λ_i + conj(λ_j)``, and with a low-rank right-hand side (the cost weights, the
  Hessian directions) everything is ``O(n^2)`` per rank. Its rounding error is
  amplified by ``κ(V)^2`` relative to the Schur path, so it is only used when the
  eigenvector matrix is well conditioned (:func:`closed_loop_factorization`).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import eig, schur
from scipy.linalg.lapack import dtrsyl

__all__ = ["SchurLyapunov", "EigenLyapunov", "closed_loop_factorization",
           "EIGEN_MAX_COND", "EIGEN_MIN_N"]

# κ2(V) above which the eigen path is refused. Its solves carry a relative error of about
# eps * κ(V)^2 beyond the Schur path's (one congruence by V, one by V^{-1}); 1e3 keeps
# that below ~2e-10, two orders under the 1e-8 relative gradient tolerance of the
# descent methods. A Jordan-like (defective or nearly so) closed loop has κ(V) of
# 1e7 and more and always takes the Schur path.
EIGEN_MAX_COND = 1e3
# below this size both paths cost microseconds; the backward-stable Schur path is kept
EIGEN_MIN_N = 30
# from this size on V^-1 comes from the left eigenvectors instead of an inverse
_LEFT_MIN_N = 300


# above this size the triangular Sylvester solves use the recursive blocked algorithm
# (level-3 BLAS); LAPACK's dtrsyl is level 2 and at n = 1000 costs almost a Schur form
BLOCKED_MIN_N = 128
_LEAF = 64


def _trsyl_leaf(A, B, C, trana, tranb):
    """``op(A) X + X op(B) = C`` by LAPACK ``dtrsyl`` (quasi-triangular ``A``, ``B``)."""
    X, scale, info = dtrsyl(A, B, C, trana=trana, tranb=tranb, isgn=1)
    if info < 0:
        raise ValueError(f"dtrsyl argument {-info} is illegal")
    # info == 1: eigenvalues of A and -B nearly collide (a matrix close to the imaginary
    # axis); the perturbed solution is still returned, the caller checks stability
    return X / scale if scale != 1.0 else X


def _split(T: np.ndarray) -> int:
    """Middle index of a quasi-triangular ``T`` that does not cut a 2x2 block."""
    k = T.shape[0] // 2
    if T[k, k - 1] != 0.0:
        k += 1
    return k


def _trsyl_blocked(A, B, C, trana, tranb):
    """Recursive blocked Bartels-Stewart for ``op(A) X + X op(B) = C`` (Jonsson & Kagstrom).

    Splits the larger of ``A``, ``B`` in two (never inside a 2x2 block), solves the two
    half-size equations in the order the triangular coupling allows and updates the
    right-hand side by a matrix product; ``dtrsyl`` at the leaves. Supports
    ``(trana, tranb) = ("T", "N")`` (``A'X + XA``) and ``("N", "T")`` (``AX + XA'``).
    """
    m, n = C.shape
    if max(m, n) <= _LEAF or min(m, n) == 0:
        return _trsyl_leaf(A, B, C, trana, tranb)
    X = np.empty_like(C)
    if m >= n:
        k = _split(A)
        if k >= m:
            return _trsyl_leaf(A, B, C, trana, tranb)
        A11, A12, A22 = A[:k, :k], A[:k, k:], A[k:, k:]
        if trana == "T":  # rows 1 first: A11' X1 + X1 op(B) = C1
            X[:k] = _trsyl_blocked(A11, B, C[:k], trana, tranb)
            X[k:] = _trsyl_blocked(A22, B, C[k:] - A12.T @ X[:k], trana, tranb)
        else:  # rows 2 first: A22 X2 + X2 op(B) = C2
            X[k:] = _trsyl_blocked(A22, B, C[k:], trana, tranb)
            X[:k] = _trsyl_blocked(A11, B, C[:k] - A12 @ X[k:], trana, tranb)
    else:
        k = _split(B)
        if k >= n:
            return _trsyl_leaf(A, B, C, trana, tranb)
        B11, B12, B22 = B[:k, :k], B[:k, k:], B[k:, k:]
        if tranb == "N":  # columns 1 first: op(A) X1 + X1 B11 = C1
            X[:, :k] = _trsyl_blocked(A, B11, C[:, :k], trana, tranb)
            X[:, k:] = _trsyl_blocked(A, B22, C[:, k:] - X[:, :k] @ B12, trana, tranb)
        else:  # columns 2 first: op(A) X2 + X2 B22' = C2
            X[:, k:] = _trsyl_blocked(A, B22, C[:, k:], trana, tranb)
            X[:, :k] = _trsyl_blocked(A, B11, C[:, :k] - X[:, k:] @ B12.T, trana, tranb)
    return X


class SchurLyapunov:
    """Real Schur form of ``A`` and the continuous Lyapunov solves it enables.

    Parameters
    ----------
    A : (n, n) ndarray
        The (closed-loop) matrix.

    Attributes
    ----------
    T, Z : ndarray
        ``A = Z T Z'`` with ``T`` quasi upper triangular (standardised 2x2 blocks).
    abscissa : float
        Spectral abscissa ``max Re λ(A)``, read off ``diag(T)``.
    nsolve : int
        Number of triangular solves done so far.
    """

    kind = "schur"

    def __init__(self, A: np.ndarray):
        self.T, self.Z = schur(np.asarray(A, dtype=float), output="real")
        # LAPACK's standardised real Schur form puts Re(λ) of each 2x2 block on its diagonal
        d = np.diag(self.T)
        self.abscissa = float(np.max(d))
        # spectral radius from the 1x1 and 2x2 diagonal blocks (|λ|^2 = det of a 2x2 block)
        mod = np.abs(d)
        for i in np.flatnonzero(np.diag(self.T, -1)):
            blk = self.T[i:i + 2, i:i + 2]
            mod[i] = mod[i + 1] = np.sqrt(abs(np.linalg.det(blk)))
        self.radius = float(np.max(mod)) if mod.size else 0.0
        self.nsolve = 0

    @property
    def is_stable(self) -> bool:
        """Whether ``A`` is Hurwitz."""
        return self.abscissa < 0.0

    def to_schur(self, M: np.ndarray) -> np.ndarray:
        """``Z' M Z``."""
        return self.Z.T @ M @ self.Z

    def from_schur(self, Mt: np.ndarray) -> np.ndarray:
        """``Z Mt Z'``."""
        return self.Z @ Mt @ self.Z.T

    def _trsyl(self, rhs: np.ndarray, trana: str, tranb: str) -> np.ndarray:
        self.nsolve += 1
        if self.T.shape[0] > BLOCKED_MIN_N:
            return _trsyl_blocked(self.T, self.T, rhs, trana, tranb)
        return _trsyl_leaf(self.T, self.T, rhs, trana, tranb)

    def solve_observability_schur(self, Qt: np.ndarray) -> np.ndarray:
        """In Schur coordinates: ``T' X + X T + Qt = 0``."""
        return self._trsyl(-Qt, "T", "N")

    def solve_controllability_schur(self, Wt: np.ndarray) -> np.ndarray:
        """In Schur coordinates: ``T X + X T' + Wt = 0``."""
        return self._trsyl(-Wt, "N", "T")

    def solve_observability(self, Q: np.ndarray) -> np.ndarray:
        """``A' P + P A + Q = 0`` (symmetric ``Q`` gives symmetric ``P``)."""
        X = self.from_schur(self.solve_observability_schur(self.to_schur(Q)))
        return 0.5 * (X + X.T)

    def solve_controllability(self, W: np.ndarray) -> np.ndarray:
        """``A S + S A' + W = 0``."""
        X = self.from_schur(self.solve_controllability_schur(self.to_schur(W)))
        return 0.5 * (X + X.T)


def _spectral_norm(M: np.ndarray, iterations: int = 6) -> float:
    """``||M||_2`` by power iteration on ``M^H M`` (a lower bound, tight within a few %)."""
    x = np.cos(np.arange(M.shape[1]) + 1.0)  # deterministic, not orthogonal to anything special
    x = x / np.linalg.norm(x)
    s = 0.0
    for _ in range(iterations):
        y = M.conj().T @ (M @ x)
        s_new = float(np.sqrt(np.linalg.norm(y)))
        nrm = np.linalg.norm(y)
        if nrm == 0.0:
            return 0.0
        x = y / nrm
        # a 1 % estimate is plenty for a threshold test on κ(V)
        if abs(s_new - s) <= 1e-2 * s_new:
            return s_new
        s = s_new
    return s


class EigenLyapunov:
    """Eigendecomposition ``A = V Λ W`` (``W = V^{-1}``) and the Lyapunov solves it enables.

    With ``Lo[a, b] = conj(λ_a) + λ_b``:

    * ``A' X + X A + Q = 0``  <=>  ``X = W^H Y W``, ``Y = -(V^H Q V) / Lo``;
    * ``A X + X A' + Q = 0``  <=>  ``X = V Y V^H``, ``Y = -(W Q W^H) / conj(Lo)``.

    With ``Q = F^H F`` (``F`` thin) the transformed right-hand side is
    ``(F V)^H (F V)``: ``O(n^2)`` per row of ``F``. The eigen-coordinate solutions are
    exposed (:meth:`observability_eig`, :meth:`controllability_eig`) so that callers
    can apply them to thin matrices without forming the dense ``n x n`` solution.

    Attributes
    ----------
    lam : (n,) complex ndarray
    V, W : (n, n) complex ndarray
        Unit-norm eigenvectors and their inverse.
    cond : float
        ``||V||_2 ||W||_2`` (power-iteration estimates).
    abscissa : float
    nsolve : int
    """

    kind = "eigen"

    def __init__(self, A: np.ndarray, *, lam=None, V=None):
        A = np.asarray(A, dtype=float)
        U = None
        if lam is None and A.shape[0] >= _LEFT_MIN_N:
            # left eigenvectors cost less than inverting V at large n (0.1 vs 0.25 Schur at
            # n = 1000); at small n the complex inverse is the cheaper one
            lam, U, V = eig(A, left=True, right=True, check_finite=False)
        elif lam is None:
            lam, V = eig(A, check_finite=False)
        self.lam, self.V = lam, V
        self.abscissa = float(np.max(lam.real))
        self.radius = float(np.max(np.abs(lam)))
        self.W = None
        if U is not None:
            # W = V^-1 has rows u_i^H / (u_i^H v_i) for distinct eigenvalues
            d = np.einsum("ij,ij->j", U.conj(), V)
            if np.all(np.abs(d) > 1e-8):
                W = U.conj().T / d[:, None]
                # repeated eigenvalues: LAPACK's left and right vectors need not be
                # biorthogonal within an eigenspace; a probe W V x = x catches that in O(n^2)
                x = np.cos(np.arange(V.shape[1]) + 0.5)
                if np.linalg.norm(W @ (V @ x) - x) <= 1e-10 * np.linalg.norm(x):
                    self.W = W
        try:
            if self.W is None:
                self.W = np.linalg.inv(V)
            self.cond = _spectral_norm(V) * _spectral_norm(self.W)
        except np.linalg.LinAlgError:  # exactly defective
            self.W, self.cond = None, np.inf
        # reciprocal once: a Newton iterate does 2 + k divisions by it
        self.iLo = 1.0 / (np.conj(lam)[:, None] + lam[None, :])
        self.nsolve = 0

    @property
    def is_stable(self) -> bool:
        """Whether ``A`` is Hurwitz."""
        return self.abscissa < 0.0

    # eigen-coordinate solutions
    def observability_eig(self, Qe: np.ndarray) -> np.ndarray:
        """``Y`` of ``A'X + XA + Q = 0`` from ``Qe = V^H Q V``."""
        self.nsolve += 1
        return -Qe * self.iLo

    def controllability_eig(self, We: np.ndarray) -> np.ndarray:
        """``Y`` of ``AX + XA' + W = 0`` from ``We = W W W^H`` (``W`` the inverse of ``V``)."""
        self.nsolve += 1
        return -We * np.conj(self.iLo)

    def solve_observability(self, Q: np.ndarray) -> np.ndarray:
        """``A' P + P A + Q = 0`` (dense)."""
        V, W = self.V, self.W
        Y = self.observability_eig(V.conj().T @ Q @ V)
        X = (W.conj().T @ Y @ W).real
        return 0.5 * (X + X.T)

    def solve_controllability(self, Q: np.ndarray) -> np.ndarray:
        """``A S + S A' + Q = 0`` (dense)."""
        V, W = self.V, self.W
        Y = self.controllability_eig(W @ Q @ W.conj().T)
        X = (V @ Y @ V.conj().T).real
        return 0.5 * (X + X.T)


def closed_loop_factorization(A: np.ndarray, *, path: str = "auto",
                              max_cond: float = EIGEN_MAX_COND, min_n: int = EIGEN_MIN_N):
    """The factorisation used for every Lyapunov solve at one closed-loop matrix.

    Parameters
    ----------
    A : (n, n) ndarray
    path : {"auto", "eigen", "schur"}
        ``"auto"``: the eigen path when ``n >= min_n`` and ``κ2(V) <= max_cond``,
        the Schur path otherwise. ``"eigen"`` still falls back to Schur when
        ``κ2(V) > max_cond`` (never returns an inaccurate factorisation).
    max_cond : float
        Largest accepted ``κ2(V)`` (see ``EIGEN_MAX_COND``).
    min_n : int
        Smallest ``n`` for which ``"auto"`` tries the eigen path.

    Returns
    -------
    SchurLyapunov or EigenLyapunov
    """
    if path not in ("auto", "eigen", "schur"):
        raise ValueError(f"path must be 'auto', 'eigen' or 'schur', got {path!r}")
    A = np.asarray(A, dtype=float)
    if path == "schur" or (path == "auto" and A.shape[0] < min_n):
        return SchurLyapunov(A)
    ev = EigenLyapunov(A)
    if not ev.is_stable:
        # unstable: no solve will be done, the abscissa is all that is needed
        return ev
    if ev.cond <= max_cond:
        return ev
    return SchurLyapunov(A)
