"""The run driver shared by the descent methods (Newton, Anderson-Moore, Levine-Athans).

:func:`run_descent_method` does the start handling (given ``G0`` or shift continuation),
the optional control-weight continuation, the safeguarded descent loop and the result.
A descent method supplies only its direction (and an optional fallback direction).
"""

from __future__ import annotations

import time

import numpy as np

from ...cost import CostModel
from ...errors import OptionError
from ...result import SOFResult, Status, make_result
from .common import start_parameters
from .continuation import weight_continuation
from .loop import descent

__all__ = ["run_descent_method"]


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
