"""Classical SOF baselines: Anderson-Moore / Moerder-Calise descent and Levine-Athans."""

from __future__ import annotations

from ...result import SOFResult
from .. import register
from .directions import anderson_moore_direction
from .driver import run_descent_method

__all__ = ["anderson_moore", "levine_athans"]


@register("anderson-moore")
def anderson_moore(problem, G0=None, *, tol: float = 1e-8, maxiter: int = 5000,
                   time_limit: float | None = None) -> SOFResult:
    """Anderson-Moore / Moerder-Calise descent with a stability-preserving Armijo search.

    Direction ``ΔG = Quu^{-1}(B'P + Qxu')SC'(CSC')^{-1} - G`` (the minimiser of
    the positive semidefinite part of the quadratic model), always a descent
    direction; convergence is linear. Same stopping rule as Newton.
    """
    return run_descent_method(problem, G0, method="anderson-moore",
                              make_direction=anderson_moore_direction, tol=tol,
                              maxiter=maxiter, time_limit=time_limit)


@register("levine-athans")
def levine_athans(problem, G0=None, *, tol: float = 1e-8, maxiter: int = 2000,
                  time_limit: float | None = None) -> SOFResult:
    """Levine-Athans fixed point ``G <- Quu^{-1}(B'P + Qxu')SC'(CSC')^{-1}``, no safeguard.

    The iteration is not guaranteed to converge or to keep the loop stable: it
    stops with status ``destabilized`` when a step leaves the stabilising set.
    """
    return run_descent_method(problem, G0, method="levine-athans",
                              make_direction=anderson_moore_direction, tol=tol,
                              maxiter=maxiter, time_limit=time_limit, line_search=False)
