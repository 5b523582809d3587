"""Classical SOF baselines: Anderson-Moore / Moerder-Calise descent and Levine-Athans."""

from __future__ import annotations

from ...result import SOFResult
from ..frame import RunFrame
from .directions import anderson_moore_direction
from .driver import run_descent_method

__all__ = ["anderson_moore", "levine_athans"]


def anderson_moore(problem, G0=None, *, frame: RunFrame | None = None, tol: float = 1e-7,
                   maxiter: int = 5000, time_limit: float | None = None) -> SOFResult:
    """Anderson-Moore / Moerder-Calise descent with a stability-preserving Armijo search.

    Direction ``ΔG = Quu^{-1}(B'P + Qxu')SC'(CSC')^{-1} - G`` (the minimiser of
    the positive semidefinite part of the quadratic model), always a descent
    direction; convergence is linear. Same stopping rule as every descent method
    (``lmi_sof.solvers.descent.loop.stationarity``). ``time_limit`` is used only
    without a ``frame`` (called directly rather than through :func:`lmi_sof.solve`).
    """
    return run_descent_method(problem, G0, frame=frame, method="anderson-moore",
                              make_direction=anderson_moore_direction, tol=tol,
                              maxiter=maxiter, time_limit=time_limit)


def levine_athans(problem, G0=None, *, frame: RunFrame | None = None, tol: float = 1e-7,
                  maxiter: int = 2000, time_limit: float | None = None) -> SOFResult:
    """Levine-Athans fixed point ``G <- Quu^{-1}(B'P + Qxu')SC'(CSC')^{-1}``, no safeguard.

    The iteration is not guaranteed to converge or to keep the loop stable: it
    stops with status ``destabilized`` when a step leaves the stabilising set.
    """
    return run_descent_method(problem, G0, frame=frame, method="levine-athans",
                              make_direction=anderson_moore_direction, tol=tol,
                              maxiter=maxiter, time_limit=time_limit, line_search=False)
