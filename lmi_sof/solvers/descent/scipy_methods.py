"""scipy.optimize baselines: BFGS with the analytic gradient, trust-exact with our Hessian.

Both stop on the rule every descent method uses (``loop.stationarity <= tol``, checked
in scipy's callback), not on scipy's own ``gtol`` (an absolute inf-norm of the gradient).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from ...cost import CostModel
from ...result import SOFResult, Status
from ..frame import RunFrame
from .common import start_parameters
from .driver import replay
from .loop import STOPPING_RULE, stationarity

__all__ = ["bfgs", "trust_exact"]

#: History columns of the scipy methods besides the common ones.
SCIPY_COLUMNS = ("stage", "stationarity", "abscissa", "nfev")


def _run_scipy(problem, G0, *, frame: RunFrame, scipy_method: str, tol: float, maxiter: int,
               use_hessian: bool) -> SOFResult:
    frame.add_columns(*SCIPY_COLUMNS, "step", "step_norm", "lam_min", "modified")
    frame.info["scipy_method"] = scipy_method
    if frame.expired():
        return frame.finish(G=G0, status=Status.TIME_LIMIT, message=frame.time_limit_message(),
                            nit=0)
    theta0, init = start_parameters(problem, G0, time_limit=frame.remaining())
    replay(frame, init.history, "continuation")
    frame.info.update(continuation=init.stages, continuation_iterations=init.nit)
    if theta0 is None:
        return frame.finish(G=None, status=init.status, message=init.message, nit=0)
    model = CostModel(problem)
    frame.info["first_stabilizing_gain"] = problem.parametrization.gain(theta0)
    first = model.point_theta(theta0)
    if not first.stable:
        return frame.finish(G=None, status=Status.NOT_STABILIZING,
                            message=f"G0 does not stabilise (abscissa {first.abscissa:.4g})",
                            nit=0)
    # scipy's line searches cannot use inf: an unstable trial gets a large finite J,
    # relative to the start so that it means the same at any scaling of the cost
    big = 1e6 * max(abs(first.J), np.finfo(float).tiny)

    def fun(theta):
        pt = model.point_theta(theta)
        # a J that is rounding, not a value (lmi_sof.accuracy), is a wall like instability
        if pt.stable and pt.trusted:
            return pt.J, model.grad(pt)
        return big, np.zeros_like(theta)

    def hess(theta):
        pt = model.point_theta(theta)
        return model.hess(pt) if pt.stable else np.eye(theta.size)

    state = {"status": Status.MAX_ITERATIONS, "message": f"{maxiter} iterations reached",
             "k": 0}

    def record(theta):
        pt = model.point_theta(theta)
        g = model.grad(pt) if pt.stable else None
        gn = float(np.linalg.norm(g)) if g is not None else np.inf
        r = stationarity(model, pt, g)
        frame.record(phase="main", iteration=state["k"], J=pt.J, grad_norm=gn,
                     nlyap=model.nlyap, stationarity=r, abscissa=pt.abscissa,
                     nfev=model.nfev)
        state["k"] += 1
        return pt, r

    def callback(intermediate_result):
        pt, r = record(intermediate_result.x)
        if pt.stable and r <= tol:
            state.update(status=Status.CONVERGED,
                         message=f"stationary: {r:.3g} <= tol = {tol:g} (rule {STOPPING_RULE})")
            raise StopIteration
        if frame.expired():
            state.update(status=Status.TIME_LIMIT, message=frame.time_limit_message())
            raise StopIteration

    _, r0 = record(theta0)
    if r0 <= tol:
        state.update(status=Status.CONVERGED,
                     message=f"the start is stationary: {r0:.3g} <= tol = {tol:g}")
        theta = theta0
    elif maxiter == 0:
        theta = theta0
    else:
        # scipy's own gtol test is an absolute inf-norm: disabled, our callback stops
        options = {"maxiter": maxiter, "gtol": 0.0}
        res = minimize(fun, theta0, jac=True, hess=hess if use_hessian else None,
                       method=scipy_method, callback=callback, options=options)
        theta = res.x
        if state["status"] == Status.MAX_ITERATIONS and res.nit < maxiter:
            state.update(status=Status.STALLED, message=f"scipy stopped: {res.message}")
            pt_end = model.point_theta(theta)
            # only a J that is a value has a precision (an untrusted one, J_rel_err = inf,
            # would make any r "converged": the GLA study's BFGS at G = 0, r = 4)
            if pt_end.stable and pt_end.trusted:
                r_end = stationarity(model, pt_end)
                resolution = PRECISION_FACTOR * max(float(pt_end.J_rel_err),
                                                    np.finfo(float).eps)
                if 0.5 * r_end**2 <= resolution:
                    # the decrease the quadratic model still predicts, r^2 J / 2, is within
                    # the error of J: no line search can resolve it (HE1 with the weights
                    # x 1e6: r = 1.6e-7 > tol = 1e-7, predicted 1.2e-14 J, J known to 5e-15)
                    state.update(status=Status.CONVERGED,
                                 message=f"stationary to the precision of J: r = {r_end:.3g} "
                                         f"(predicted decrease r^2/2 = {0.5 * r_end**2:.2g} "
                                         f"<= {PRECISION_FACTOR:g} x the relative error of J "
                                         f"= {resolution:.2g}); scipy: {res.message}")
    pt = model.point_theta(theta)
    if not pt.stable:
        state.update(status=Status.DESTABILIZED, message="scipy ended at an unstable gain")
    return frame.finish(
        G=problem.parametrization.gain(theta) if pt.stable else None, J=pt.J,
        status=state["status"], message=state["message"], nit=state["k"] - 1, x=theta,
        jac=model.grad(pt) if pt.stable else None, nfev=model.nfev, nlyap=model.nlyap)


#: a predicted relative decrease within this many times J's relative error is unresolvable
PRECISION_FACTOR = 10.0


def _frame(problem, G0, frame, method, time_limit):
    return frame if frame is not None else RunFrame(problem, method=method, G0=G0,
                                                    time_limit=time_limit)


def bfgs(problem, G0=None, *, frame: RunFrame | None = None, tol: float = 1e-7,
         maxiter: int = 2000, time_limit: float | None = None) -> SOFResult:
    """scipy BFGS on ``J(θ)`` with the analytic gradient (Schur-reused Lyapunov solves).

    Unstable trial points get a large finite cost so scipy's Wolfe search backs
    off; stops on the rule of every descent method (``loop.stationarity <= tol``;
    default 1e-7, see ``registry.BASELINE_TOL``).
    ``time_limit`` is used only without a ``frame`` (a direct call).
    """
    return _run_scipy(problem, G0, frame=_frame(problem, G0, frame, "bfgs", time_limit),
                      scipy_method="BFGS", tol=tol, maxiter=maxiter, use_hessian=False)


def trust_exact(problem, G0=None, *, frame: RunFrame | None = None, tol: float = 1e-7,
                maxiter: int = 500, time_limit: float | None = None) -> SOFResult:
    """scipy ``trust-exact`` (Moré-Sorensen trust region) with our exact Hessian."""
    return _run_scipy(problem, G0, frame=_frame(problem, G0, frame, "trust-exact", time_limit),
                      scipy_method="trust-exact", tol=tol, maxiter=maxiter, use_hessian=True)
