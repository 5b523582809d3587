"""Result objects and the status vocabulary shared by every method."""

from __future__ import annotations

from enum import Enum

import numpy as np
import pandas as pd
from scipy.optimize import OptimizeResult

from .stability import stability_margin

__all__ = ["Status", "SOFResult", "History"]


class Status(str, Enum):
    """Why a method stopped. ``str`` subclass: compares equal to its value."""

    CONVERGED = "converged"                  # stopping test met
    MAX_ITERATIONS = "max_iterations"        # iteration / SDP cap reached
    TIME_LIMIT = "time_limit"                # time budget used up
    STALLED = "stalled"                      # no acceptable step / no progress
    NOT_STABILIZING = "not_stabilizing"      # the given G0 does not stabilise
    NO_STABILIZING_GAIN = "no_stabilizing_gain"  # initialisation found none
    INFINITE_COST = "infinite_cost"          # no gain gives a finite H2 cost
    DESTABILIZED = "destabilized"            # an unsafeguarded iteration left the set
    INFEASIBLE = "infeasible"                # an SDP was infeasible
    SOLVER_ERROR = "solver_error"            # an external solver failed
    UNCERTIFIED = "uncertified"              # an SDP answer failed the numpy re-check
    UNSUPPORTED = "unsupported"              # the method cannot handle this problem
    INFIMUM_NOT_ATTAINED = "infimum_not_attained"  # J approaches its infimum only at the
    # stability boundary (hidden mode) or as ||G|| -> inf; the result holds the value approached

    def __str__(self) -> str:
        return self.value

    @property
    def is_success(self) -> bool:
        """Only :attr:`CONVERGED` counts as success."""
        return self is Status.CONVERGED


class History(list):
    """Per-iteration records (dicts); ``.frame()`` gives a pandas DataFrame."""

    def frame(self) -> pd.DataFrame:
        """The history as a DataFrame, one row per iteration."""
        return pd.DataFrame(list(self))


class SOFResult(OptimizeResult):
    """Outcome of :func:`lmi_sof.solve`, following scipy's ``OptimizeResult``.

    Attributes
    ----------
    G : (m, p) ndarray
        Physical gain, ``u = -G y`` (the best stabilising gain found; ``nan`` if none).
    J : float
        Cost ``J(G)`` recomputed by a Lyapunov solve (``inf`` if not stabilising).
    status : Status
        Why the method stopped (see :class:`Status`).
    success : bool
        ``status == "converged"``.
    message : str
        Human-readable reason.
    nit : int
        Iterations of the main loop (Newton steps, SDPs, ...).
    history : pandas.DataFrame
        Per-iteration trace; columns depend on the method (``J``, ``grad_norm``,
        ``time`` always; ``bound`` for LMI methods).
    x : ndarray
        Free gain parameters (scipy convention).
    jac : ndarray
        Gradient with respect to ``x`` at the end.
    grad_norm : float
        ``||jac||``.
    nfev, nlyap, nsdp : int
        Cost evaluations, Lyapunov solves, SDP solves.
    time : float
        Wall-clock seconds.
    method : str
    bound : float, optional
        Certified upper bound on ``J`` (LMI methods).
    G0 : ndarray or None
        The start actually used.
    marginal : bool
        The returned closed loop is stable but has no stability margin worth the name
        (spectral abscissa within ``sqrt(eps)`` of the spectral radius from 0, see
        :mod:`lmi_sof.stability`); the message says so too.
    abscissa : float
        Spectral abscissa of the returned closed loop (``nan`` without a gain).
    J_rel_err : float
        Estimated relative error of ``J``, from the independent high-accuracy evaluation
        of ``G`` (:func:`lmi_sof.accuracy.evaluate`) the run frame does for every result;
        at most :data:`lmi_sof.accuracy.TRUST_RTOL` (``1e-8``) unless the message says
        ``J not reproducible`` (``nan`` without a gain). Details in ``info["J_accuracy"]``.
    info : dict
        Method-specific extras (solver settings, continuation stages, the traceback of
        a ``solver_error``, ...).
    """

    def __repr__(self) -> str:
        keys = ["method", "status", "J", "nit", "time"]
        body = ", ".join(f"{k}={self.get(k)!r}" for k in keys if k in self)
        return f"SOFResult({body})"


def make_result(
    *,
    problem,
    method: str,
    G,
    J: float,
    status: Status,
    message: str,
    nit: int,
    history: list,
    time: float,
    x=None,
    jac=None,
    nfev: int = 0,
    nlyap: int = 0,
    nsdp: int = 0,
    G0=None,
    bound: float | None = None,
    info: dict | None = None,
    marginal: bool | None = None,
    abscissa: float | None = None,
    J_rel_err: float = np.nan,
) -> SOFResult:
    """Assemble an :class:`SOFResult` with every field present (internal helper).

    Prefer :meth:`lmi_sof.solvers.frame.RunFrame.finish`, which also recomputes ``J``.
    Here ``J`` is only guarded (a rounding-level negative value becomes 0, the raw
    value in ``info["J_raw"]``) and the ``marginal`` flag is computed when not given.
    """
    m, p = problem.gain_shape
    info = dict(info or {})
    has_gain = G is not None and np.all(np.isfinite(G))
    G = np.full((m, p), np.nan) if G is None else np.asarray(G, dtype=float)
    jac = np.full(problem.n_free, np.nan) if jac is None else np.asarray(jac, dtype=float)
    status = Status(status)
    J = float(J)
    if J < 0:
        info["J_raw"] = J
        J = 0.0
    if marginal is None or abscissa is None:
        marginal, abscissa = False, np.nan
        if has_gain:
            try:
                sm = stability_margin(problem.closed_loop_matrix(G))
            except Exception:  # noqa: BLE001 - ill-posed loop
                sm = None
            if sm is not None:
                marginal, abscissa = sm.marginal, sm.abscissa
                if marginal:
                    message = f"{message}; marginal: {sm.describe()}"
    if isinstance(history, pd.DataFrame):
        hist = history
    else:
        hist = pd.DataFrame(list(history))
    res = SOFResult(
        G=G, J=J, status=status, success=status.is_success, message=message,
        nit=int(nit), history=hist, x=x, jac=jac,
        grad_norm=float(np.linalg.norm(jac)) if jac.size else 0.0, fun=J,
        nfev=int(nfev), nlyap=int(nlyap), nsdp=int(nsdp), time=float(time), method=method,
        G0=None if G0 is None else np.asarray(G0, dtype=float), info=info,
        problem=problem.name, marginal=bool(marginal), abscissa=float(abscissa),
        J_rel_err=float(J_rel_err),
    )
    if bound is not None:
        res["bound"] = float(bound)
    return res
