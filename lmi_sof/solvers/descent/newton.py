"""Newton-LQ: exact Hessian, eigenvalue modification, stability-preserving line search."""

from __future__ import annotations

from ...result import SOFResult
from .. import register
from .directions import anderson_moore_direction, newton_direction
from .driver import run_descent_method

__all__ = ["newton"]


@register("newton")
def newton(problem, G0=None, *, tol: float = 1e-8, maxiter: int = 100,
           time_limit: float | None = None, delta: float = 1e-12,
           continuation: str = "shift") -> SOFResult:
    """Newton's method on ``J(θ)`` with the analytic Hessian.

    Parameters
    ----------
    problem : SOFProblem
    G0 : (m, p) array_like, optional
        Stabilising start; without it the shift homotopy finds one.
    tol : float
        Stop when ``||∇J|| <= tol * max(1, J)``.
    maxiter : int
        Newton iterations after the first stabilising gain (0 returns that gain).
    time_limit : float, optional
        Seconds.
    delta : float
        Eigenvalue floor of the Hessian modification, relative to ``max |λ|``.
    continuation : {"shift", "weight"}
        ``"weight"`` adds a control-weight homotopy after stabilisation.

    Notes
    -----
    Each iteration: one real Schur form of ``A_cl``; 2 Lyapunov solves for
    ``J`` and ``∇J``; ``k`` triangular solves for the full Hessian (``k`` free
    gain entries); an eigen-decomposition of the ``k x k`` Hessian whose
    negative or tiny eigenvalues are replaced by ``max(|λ|, δ λ_max)``; Armijo
    backtracking on ``J`` where an unstable trial counts as ``J = inf``. If that
    fails, the Anderson-Moore direction is tried before giving up (``stalled``).
    The history records ``J``, ``grad_norm``, ``step``, ``lam_min`` (smallest
    Hessian eigenvalue), ``modified``, ``abscissa``, ``time`` and ``nlyap``.
    """
    return run_descent_method(problem, G0, method="newton",
                              make_direction=lambda m: newton_direction(m, delta=delta),
                              make_fallback=anderson_moore_direction, tol=tol, maxiter=maxiter,
                              time_limit=time_limit, continuation=continuation)
