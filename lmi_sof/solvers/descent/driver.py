"""The run driver shared by the descent methods (Newton, Anderson-Moore, Levine-Athans).

:func:`run_descent_method` does the start handling (given ``G0`` or shift continuation),
the optional control-weight continuation, the safeguarded descent loop and the result,
inside the method's :class:`~lmi_sof.solvers.frame.RunFrame`. A descent method supplies
only its direction (and an optional fallback direction)::

    def newton(problem, G0=None, *, frame, tol, maxiter, delta, continuation):
        return run_descent_method(problem, G0, frame=frame, make_direction=...,
                                  tol=tol, maxiter=maxiter, continuation=continuation)

History: the common columns of the frame (``phase`` is ``"continuation"``,
``"weight continuation"`` or ``"main"``; ``iteration`` counts within each loop) plus
:data:`DESCENT_COLUMNS`.
"""

from __future__ import annotations

import numpy as np

from ...cost import CostModel
from ...errors import OptionError
from ...result import SOFResult, Status
from ..frame import RunFrame
from .common import start_parameters
from .continuation import weight_continuation
from .loop import descent

__all__ = ["run_descent_method", "DESCENT_COLUMNS"]

#: Method-specific history columns of the descent methods: continuation ``stage``
#: label, the stopping measure ``stationarity`` (see ``loop.stationarity``), ``step``
#: (line-search step length, a number), ``step_norm``, ``lam_min`` (smallest Hessian
#: eigenvalue, Newton), ``modified`` (Hessian eigenvalues modified), ``abscissa``
#: (spectral abscissa of the iterate's closed loop), ``nfev``.
DESCENT_COLUMNS = ("stage", "stationarity", "step", "step_norm", "lam_min", "modified",
                   "abscissa", "nfev")


def replay(frame: RunFrame, rows: list, phase: str) -> None:
    """Copy the loop's history rows (dicts from :func:`~.loop.descent`) into ``frame``."""
    for h in rows:
        frame.record(phase=phase, iteration=h.get("iter"), J=h.get("J", np.nan),
                     grad_norm=h.get("grad_norm", np.nan), nlyap=h.get("nlyap", np.nan),
                     time=h.get("time"),
                     **{c: h.get(c, np.nan) for c in DESCENT_COLUMNS})


def run_descent_method(problem, G0, *, make_direction, tol: float, maxiter: int,
                       frame: RunFrame | None = None, method: str | None = None,
                       make_fallback=None, time_limit: float | None = None,
                       line_search: bool = True, continuation: str = "shift",
                       extra_info: dict | None = None) -> SOFResult:
    """Start handling, optional weight continuation, the descent loop and the result.

    Parameters
    ----------
    problem : SOFProblem
    G0 : ndarray or None
    make_direction, make_fallback : callable
        ``make(model) -> direction(point, grad)`` (see :mod:`.directions`).
    tol, maxiter : float, int
        Stopping tolerance (``loop.stationarity``) and iteration cap of the main loop.
    frame : RunFrame, optional
        The run's frame (from :func:`lmi_sof.solve`). Without it (old calling
        convention) one is made from ``method`` and ``time_limit``.
    line_search : bool
        ``False``: the unsafeguarded full step (Levine-Athans).
    continuation : {"shift", "weight"}
    """
    if frame is None:
        frame = RunFrame(problem, method=method or "descent", G0=G0, time_limit=time_limit)
    frame.add_columns(*DESCENT_COLUMNS)
    if continuation not in ("shift", "weight"):
        raise OptionError("continuation", "one of 'shift', 'weight'", continuation)
    if frame.expired():
        return frame.finish(G=G0, status=Status.TIME_LIMIT, message=frame.time_limit_message(),
                            nit=0)
    theta0, init = start_parameters(problem, G0, time_limit=frame.remaining())
    replay(frame, init.history, "continuation")
    frame.info.update({"continuation": init.stages, "continuation_iterations": init.nit,
                       "continuation_message": init.message, **(extra_info or {})})
    if theta0 is None:
        return frame.finish(G=None, status=init.status, message=init.message, nit=0)
    if continuation == "weight":
        wc = weight_continuation(problem, theta0, time_limit=frame.remaining())
        replay(frame, wc.history, "weight continuation")
        frame.info["weight_stages"] = wc.stages
        frame.info["continuation_iterations"] += wc.nit
        if wc.success:
            theta0 = wc.theta
    G_start = problem.parametrization.gain(theta0)
    frame.info["first_stabilizing_gain"] = G_start
    model = CostModel(problem)
    main: list = []
    out = descent(model, theta0, make_direction(model), tol=tol, maxiter=maxiter,
                  time_limit=frame.time_limit, line_search=line_search,
                  fallback=None if make_fallback is None else make_fallback(model),
                  t_start=frame.t0, stage="main", history=main)  # the frame's clock
    replay(frame, main, "main")
    pt = out.point
    if out.status == Status.NOT_STABILIZING and G0 is not None:
        msg = f"G0 does not stabilise the closed loop (spectral abscissa {pt.abscissa:.4g})"
    else:
        msg = out.message
    return frame.finish(
        G=problem.parametrization.gain(out.theta) if pt.stable else None,
        J=pt.J, status=out.status, message=msg, nit=out.nit, x=out.theta,
        jac=model.grad(pt) if pt.stable else None, nfev=model.nfev, nlyap=model.nlyap)
