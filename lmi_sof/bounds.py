"""Lower bounds on the SOF cost: full-state LQR and the full-order H2 (LQG) controller.

Every static output feedback is a full-information controller and a dynamic
output-feedback controller, so ``J_LQR <= J_LQG <= J_SOF``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from .stability import is_stable

__all__ = ["Bounds", "bounds", "lqr_solution"]


@dataclass(frozen=True)
class Bounds:
    """Lower bounds of one problem.

    Attributes
    ----------
    lqr : float
        ``tr(X Sxx)`` with ``X`` the control Riccati solution (``nan`` if unavailable).
    lqg : float
        Squared H2 norm of the loop with the H2-optimal full-order controller
        (``nan`` if unavailable; see ``lqg_reason``).
    K_lqr : ndarray or None
        Optimal state feedback, ``u = -K_lqr x``.
    X_lqr : ndarray or None
        Stabilising solution of the control Riccati equation.
    lqr_reason, lqg_reason : str or None
        Why a bound is unavailable.
    """

    lqr: float
    lqg: float
    K_lqr: np.ndarray | None = None
    X_lqr: np.ndarray | None = None
    lqr_reason: str | None = None
    lqg_reason: str | None = None


@dataclass(frozen=True)
class LQRSolution:
    """Control Riccati solution ``X``, gain ``K`` and cost ``tr(X Sxx)``."""

    X: np.ndarray
    K: np.ndarray
    J: float


def lqr_solution(problem) -> LQRSolution:
    """Solve ``A'X + XA - (XB + Qxu) Quu^{-1} (B'X + Qxu') + Qxx = 0``.

    Raises
    ------
    numpy.linalg.LinAlgError
        No stabilising solution (``(A, B)`` not stabilisable, ``Quu`` singular, ...).
    """
    pr = problem
    lam = np.linalg.eigvalsh(pr.Quu)
    if lam[0] <= 1e-12 * max(1.0, lam[-1]):
        raise np.linalg.LinAlgError("the control weight Quu = D12'D12 is singular")
    X = solve_continuous_are(pr.A, pr.B, pr.Qxx, pr.Quu, s=pr.Qxu)
    X = 0.5 * (X + X.T)
    K = np.linalg.solve(pr.Quu, pr.B.T @ X + pr.Qxu.T)
    if not is_stable(pr.A - pr.B @ K):
        raise np.linalg.LinAlgError("the Riccati solution is not stabilising")
    return LQRSolution(X=X, K=K, J=float(np.sum(X * pr.Sxx)))


def bounds(problem) -> Bounds:
    """LQR and LQG lower bounds of ``problem``'s cost.

    The LQG bound needs nonsingular measurement noise ``Syy = D21 D21'`` and no
    direct feedthrough ``D11``; otherwise it is ``nan`` with a reason. With
    ``feedthrough="ignore"`` both numbers bound the strictly proper part only
    approximately (the SOF cost drops terms the bounds' controllers keep).
    """
    pr = problem
    try:
        sol = lqr_solution(pr)
    except (np.linalg.LinAlgError, ValueError) as exc:
        reason = f"LQR unavailable: {exc}"
        return Bounds(np.nan, np.nan, lqr_reason=reason, lqg_reason=reason)
    lqg, why = np.nan, None
    lam = np.linalg.eigvalsh(pr.Syy)
    if np.any(pr.D11):
        why = "D11 != 0: no strictly proper controller gives a finite H2 cost"
    elif lam[0] <= 1e-12 * max(1.0, lam[-1], 1e-300):
        why = "measurement noise covariance Syy = D21 D21' is singular (no LQG filter)"
    else:
        try:
            Y = solve_continuous_are(pr.A.T, pr.C.T, pr.Sxx, pr.Syy, s=pr.Syx.T)
            L = np.linalg.solve(pr.Syy, pr.C @ Y + pr.Syx).T
            lqg = _lqg_cost(pr, sol.K, L)
        except (np.linalg.LinAlgError, ValueError) as exc:
            why = f"filter Riccati equation failed: {exc}"
    return Bounds(lqr=sol.J, lqg=lqg, K_lqr=sol.K, X_lqr=sol.X, lqg_reason=why)


def _lqg_cost(pr, K: np.ndarray, L: np.ndarray) -> float:
    """Closed-loop squared H2 norm with the observer-based controller ``(K, L)``."""
    n = pr.n
    Acl = np.block([[pr.A, -pr.B @ K], [L @ pr.C, pr.A - pr.B @ K - L @ pr.C]])
    if not is_stable(Acl):
        raise np.linalg.LinAlgError("the LQG loop is not stable")
    Bcl = np.vstack([pr.B1, L @ pr.D21])
    Ccl = np.hstack([pr.C1, -pr.D12 @ K])
    S = solve_continuous_lyapunov(Acl, -Bcl @ Bcl.T)
    assert S.shape == (2 * n, 2 * n)
    return float(np.trace(Ccl @ S @ Ccl.T))
