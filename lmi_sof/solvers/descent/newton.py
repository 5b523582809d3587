"""Newton-LQ: exact Hessian, eigenvalue modification, stability-preserving line search."""

from __future__ import annotations

import time

import numpy as np

from ...cost import CostModel
from ...errors import OptionError
from ...result import SOFResult, Status, make_result
from .. import register
from .common import start_parameters
from .continuation import weight_continuation
from .directions import anderson_moore_direction, newton_direction
from .loop import descent

__all__ = ["newton"]


def run_descent_method(problem, G0, *, method: str, make_direction, make_fallback=None,
                       tol: float, maxiter: int, time_limit: float | None,
                       line_search: bool = True, continuation: str = "shift",
                       extra_info: dict | None = None) -> SOFResult:
    """Start handling, optional weight continuation, the descent loop and the result."""
    t0 = time.perf_counter()
    theta0, init = start_parameters(problem, G0, time_limit=time_limit)
    history = [dict(h, phase="continuation") for h in init.history]
    info = {"continuation": init.stages, "continuation_iterations": init.nit,
            "continuation_message": init.message, **(extra_info or {})}
    if theta0 is None:
        return make_result(problem=problem, method=method, G=None, J=np.inf,
                           status=init.status, message=init.message, nit=0, history=history,
                           time=time.perf_counter() - t0, G0=G0, info=info)
    if continuation == "weight":
        wc = weight_continuation(problem, theta0, time_limit=time_limit)
        history += [dict(h, phase="weight continuation") for h in wc.history]
        info["weight_stages"] = wc.stages
        info["continuation_iterations"] += wc.nit
        if wc.success:
            theta0 = wc.theta
    elif continuation != "shift":
        raise OptionError(f"continuation must be 'shift' or 'weight', got {continuation!r}")
    G_start = problem.parametrization.gain(theta0)
    model = CostModel(problem)
    remaining = None if time_limit is None else max(0.0, time_limit - (time.perf_counter() - t0))
    main: list = []
    out = descent(model, theta0, make_direction(model), tol=tol, maxiter=maxiter,
                  time_limit=remaining, line_search=line_search,
                  fallback=None if make_fallback is None else make_fallback(model),
                  t_start=time.perf_counter(), stage="main", history=main)
    history += [dict(h, phase="main") for h in main]
    if out.status == Status.NOT_STABILIZING and G0 is not None:
        msg = f"G0 does not stabilise the closed loop (spectral abscissa {out.point.abscissa:.4g})"
    else:
        msg = out.message
    pt = out.point
    info["first_stabilizing_gain"] = G_start
    return make_result(
        problem=problem, method=method,
        G=problem.parametrization.gain(out.theta) if pt.stable else None,
        J=pt.J, status=out.status, message=msg, nit=out.nit, history=history,
        time=time.perf_counter() - t0, x=out.theta, jac=model.grad(pt) if pt.stable else None,
        nfev=model.nfev, nlyap=model.nlyap, G0=G0, info=info)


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
