"""scipy.optimize baselines: BFGS with the analytic gradient, trust-exact with our Hessian."""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import minimize

from ...cost import CostModel
from ...result import SOFResult, Status, make_result
from .. import register
from .common import start_parameters

__all__ = ["bfgs", "trust_exact"]


def _run_scipy(problem, G0, *, method: str, scipy_method: str, tol: float, maxiter: int,
               time_limit: float | None, use_hessian: bool) -> SOFResult:
    t0 = time.perf_counter()
    theta0, init = start_parameters(problem, G0, time_limit=time_limit)
    info = {"continuation": init.stages, "continuation_iterations": init.nit,
            "scipy_method": scipy_method}
    if theta0 is None:
        return make_result(problem=problem, method=method, G=None, J=np.inf,
                           status=init.status, message=init.message, nit=0, history=[],
                           time=time.perf_counter() - t0, G0=G0, info=info)
    model = CostModel(problem)
    start = time.perf_counter()
    history: list = []
    big = None  # scipy's line searches cannot use inf: an unstable trial gets a large finite J

    def fun(theta):
        pt = model.point_theta(theta)
        if pt.stable:
            return pt.J, model.grad(pt)
        return big, np.zeros_like(theta)

    def hess(theta):
        pt = model.point_theta(theta)
        return model.hess(pt) if pt.stable else np.eye(theta.size)

    first = model.point_theta(theta0)
    if not first.stable:
        return make_result(problem=problem, method=method, G=None, J=np.inf,
                           status=Status.NOT_STABILIZING,
                           message=f"G0 does not stabilise (abscissa {first.abscissa:.4g})",
                           nit=0, history=[], time=time.perf_counter() - t0, G0=G0, info=info)
    big = 1e6 * max(1.0, abs(first.J))
    state = {"status": Status.MAX_ITERATIONS, "message": f"{maxiter} iterations reached"}

    def record(theta):
        pt = model.point_theta(theta)
        gn = float(np.linalg.norm(model.grad(pt))) if pt.stable else np.inf
        history.append({"iter": len(history), "J": pt.J, "grad_norm": gn,
                        "abscissa": pt.abscissa, "time": time.perf_counter() - start,
                        "nlyap": model.nlyap, "nfev": model.nfev})
        return pt, gn

    def callback(intermediate_result):
        pt, gn = record(intermediate_result.x)
        # the same stopping rule as every other method, not scipy's own gtol
        if pt.stable and gn <= tol * max(1.0, pt.J):
            state.update(status=Status.CONVERGED,
                         message=f"||grad J|| = {gn:.3g} <= tol * max(1, J)")
            raise StopIteration
        if time_limit is not None and time.perf_counter() - t0 > time_limit:
            state.update(status=Status.TIME_LIMIT, message=f"time limit {time_limit:g} s")
            raise StopIteration

    pt0, gn0 = record(theta0)
    if gn0 <= tol * max(1.0, pt0.J):
        state.update(status=Status.CONVERGED, message="start already stationary")
        theta = theta0
    else:
        # our callback stops on the common rule; scipy's own gtol test is an inf-norm
        options = {"maxiter": maxiter, "gtol": 1e-300}
        res = minimize(fun, theta0, jac=True, hess=hess if use_hessian else None,
                       method=scipy_method, callback=callback, options=options)
        theta = res.x
        if state["status"] == Status.MAX_ITERATIONS and res.nit < maxiter:
            state.update(status=Status.STALLED, message=f"scipy stopped: {res.message}")
    pt = model.point_theta(theta)
    if not pt.stable:
        state.update(status=Status.DESTABILIZED, message="scipy ended at an unstable gain")
    return make_result(
        problem=problem, method=method,
        G=problem.parametrization.gain(theta) if pt.stable else None, J=pt.J,
        status=state["status"], message=state["message"], nit=len(history) - 1,
        history=history, time=time.perf_counter() - t0, x=theta,
        jac=model.grad(pt) if pt.stable else None, nfev=model.nfev, nlyap=model.nlyap,
        G0=G0, info=info)


@register("bfgs")
def bfgs(problem, G0=None, *, tol: float = 1e-8, maxiter: int = 2000,
         time_limit: float | None = None) -> SOFResult:
    """scipy BFGS on ``J(θ)`` with the analytic gradient (Schur-reused Lyapunov solves).

    Unstable trial points get a large finite cost so scipy's Wolfe search backs
    off; stops on the same rule as Newton, ``||∇J|| <= tol max(1, J)``.
    """
    return _run_scipy(problem, G0, method="bfgs", scipy_method="BFGS", tol=tol,
                      maxiter=maxiter, time_limit=time_limit, use_hessian=False)


@register("trust-exact")
def trust_exact(problem, G0=None, *, tol: float = 1e-8, maxiter: int = 500,
                time_limit: float | None = None) -> SOFResult:
    """scipy ``trust-exact`` (Moré-Sorensen trust region) with our exact Hessian."""
    return _run_scipy(problem, G0, method="trust-exact", scipy_method="trust-exact", tol=tol,
                      maxiter=maxiter, time_limit=time_limit, use_hessian=True)
