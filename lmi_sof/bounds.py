"""Lower bounds on the SOF cost: full-state LQR and the full-order H2 (LQG) controller.

Every static output feedback is a full-information controller and a dynamic
output-feedback controller, so ``J_LQR <= J_LQG <= J_SOF``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from .lyapunov import closed_loop_factorization
from .stability import is_stable, spectral_abscissa

__all__ = ["Bounds", "bounds", "lqr_solution", "QZ_MAX_N"]

#: Largest ``n`` for which :func:`lqr_solution` solves the Riccati equation through the
#: ordered QZ decomposition of its ``2n`` pencil (``scipy.linalg.solve_continuous_are``).
#: Above it, for a stable ``A``, Newton-Kleinman from ``K = 0`` (one Lyapunov solve per
#: iteration, quadratic convergence). Measured, one thread: the regional aircraft (n = 115)
#: QZ 0.15 s, Newton-Kleinman 0.23 s (11 solves); the CRM (n = 277) 1.9 s against 0.7 s
#: (10 solves); COMPleib NN18 (n = 1006) 180 s against 18 s (12 solves).
QZ_MAX_N = 200

#: Newton-Kleinman stops when the gain changes by at most this much (relative, Frobenius)
_NK_RTOL = 1e-12
#: ... or when it stops contracting below this (the rounding floor of the Lyapunov solves)
_NK_FLOOR = 1e-8
_NK_MAX_IT = 60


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
    """Control Riccati solution ``X``, gain ``K`` and cost ``tr(X Sxx)``.

    ``method``: ``"qz"`` (the ordered QZ of the Hamiltonian pencil) or
    ``"newton-kleinman"`` (with ``iterations`` Lyapunov solves).
    """

    X: np.ndarray
    K: np.ndarray
    J: float
    method: str = "qz"
    iterations: int = 0


def lqr_solution(problem, *, method: str = "auto") -> LQRSolution:
    """Solve ``A'X + XA - (XB + Qxu) Quu^{-1} (B'X + Qxu') + Qxx = 0``.

    Parameters
    ----------
    problem : SOFProblem
    method : {"auto", "qz", "newton-kleinman"}
        ``"qz"``: ``scipy.linalg.solve_continuous_are`` (the ordered QZ decomposition of
        the ``2n`` pencil); ``"newton-kleinman"``: Kleinman's iteration from ``K = 0``
        (``A`` must be stable), ``K <- Quu^-1 (B'X + Qxu')`` with ``X`` the Lyapunov
        matrix of ``A - B K``; ``"auto"``: Newton-Kleinman above :data:`QZ_MAX_N` states
        when ``A`` is stable, the QZ otherwise.

    Raises
    ------
    numpy.linalg.LinAlgError
        No stabilising solution (``(A, B)`` not stabilisable, ``Quu`` singular, ...), or
        Newton-Kleinman asked for with an unstable ``A`` or not converging.
    """
    pr = problem
    if method not in ("auto", "qz", "newton-kleinman"):
        raise ValueError(f"method must be 'auto', 'qz' or 'newton-kleinman', got {method!r}")
    lam = np.linalg.eigvalsh(pr.Quu)
    if lam[0] <= 1e-12 * max(1.0, lam[-1]):
        raise np.linalg.LinAlgError("the control weight Quu = D12'D12 is singular")
    if method == "auto":
        method = ("newton-kleinman" if pr.n > QZ_MAX_N and spectral_abscissa(pr.A) < 0
                  else "qz")
    if method == "newton-kleinman":
        return _newton_kleinman(pr)
    X = solve_continuous_are(pr.A, pr.B, pr.Qxx, pr.Quu, s=pr.Qxu)
    X = 0.5 * (X + X.T)
    K = np.linalg.solve(pr.Quu, pr.B.T @ X + pr.Qxu.T)
    if not is_stable(pr.A - pr.B @ K):
        raise np.linalg.LinAlgError("the Riccati solution is not stabilising")
    return LQRSolution(X=X, K=K, J=float(np.sum(X * pr.Sxx)))


def _newton_kleinman(pr) -> LQRSolution:
    """Kleinman's iteration from ``K = 0``: every iterate stabilising, quadratic near ``X``.

    With ``F = C1 - D12 K`` the Lyapunov matrix ``X_k`` of ``A - B K_k`` with weight
    ``F'F`` (formed as a square: PSD by construction) gives ``K_{k+1} = Quu^-1 (B'X_k +
    Qxu')``; the iterates decrease monotonically to the stabilising solution.
    """
    K = np.zeros((pr.m, pr.n))
    X = None
    last = np.inf
    for it in range(1, _NK_MAX_IT + 1):
        Ak = pr.A - pr.B @ K
        # the first factorisation is that of A itself (K = 0): its stability test is the
        # precondition's
        lyap = closed_loop_factorization(Ak)
        if not lyap.is_stable:
            raise np.linalg.LinAlgError("Newton-Kleinman from K = 0 needs a stable A" if it == 1
                                        else f"Newton-Kleinman iterate {it} is not stabilising")
        F = pr.C1 - pr.D12 @ K
        X = lyap.solve_observability(F.T @ F)
        K_new = np.linalg.solve(pr.Quu, pr.B.T @ X + pr.Qxu.T)
        if not np.all(np.isfinite(K_new)):
            raise np.linalg.LinAlgError("Newton-Kleinman diverged")
        step = float(np.linalg.norm(K_new - K))
        K = K_new
        scale = float(np.linalg.norm(K))
        # converged, or at the rounding floor of the solves (the step no longer contracts
        # once it is far below the gain)
        if step <= _NK_RTOL * scale or (step > 0.5 * last and step <= _NK_FLOOR * scale):
            break
        last = step
    else:
        raise np.linalg.LinAlgError(f"Newton-Kleinman did not converge in {_NK_MAX_IT} "
                                    "iterations")
    if not is_stable(pr.A - pr.B @ K):
        raise np.linalg.LinAlgError("the Riccati solution is not stabilising")
    return LQRSolution(X=X, K=K, J=float(np.sum(X * pr.Sxx)), method="newton-kleinman",
                       iterations=it)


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
