"""Many Lyapunov solves from one real Schur form of the closed-loop matrix.

``scipy.linalg.solve_continuous_lyapunov`` refactorises its matrix on every call;
a Newton iteration needs ``2 + k`` solves with the same ``A_cl``, so the Schur
form ``A_cl = Z T Z'`` is computed once and each solve is one LAPACK ``trsyl``
on the quasi-triangular ``T`` (Bartels-Stewart).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import schur
from scipy.linalg.lapack import dtrsyl

__all__ = ["SchurLyapunov"]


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

    def __init__(self, A: np.ndarray):
        self.T, self.Z = schur(np.asarray(A, dtype=float), output="real")
        # LAPACK's standardised real Schur form puts Re(λ) of each 2x2 block on its diagonal
        self.abscissa = float(np.max(np.diag(self.T)))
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
        X, scale, info = dtrsyl(self.T, self.T, rhs, trana=trana, tranb=tranb, isgn=1)
        self.nsolve += 1
        if info < 0:
            raise ValueError(f"dtrsyl argument {-info} is illegal")
        # info == 1: eigenvalues of T and -T nearly collide (A close to the imaginary
        # axis); the perturbed solution is still returned, the caller checks stability
        if scale != 1.0:
            X = X / scale
        return X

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
