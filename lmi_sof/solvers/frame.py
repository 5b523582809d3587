"""The run frame every method works in: budget, history recorder and the one ``finish``.

Use inside a method (see :mod:`lmi_sof.solvers.registry` for the method contract)::

    def my_method(problem, G0=None, *, frame: RunFrame, tol, maxiter):
        ...
        for k in range(maxiter):
            if frame.expired():
                return frame.finish(G=G, status=Status.TIME_LIMIT, message="...", nit=k)
            ...
            frame.record(phase="main", iteration=k, J=J, grad_norm=gn, nlyap=model.nlyap,
                         step=t)                  # "step" declared in extra_columns
        return frame.finish(G=G, status=Status.CONVERGED, message="...", nit=k,
                            x=theta, jac=g, nfev=model.nfev, nlyap=model.nlyap)

``solve`` creates the frame (``RunFrame(problem, method=name, G0=G0,
time_limit=options["time_limit"], extra_columns=...)``) and starts its clock just
before calling the method.

History columns: the common ones, always present and meaning the same for every method,

``phase`` (str: "continuation", "main", "phase1", "vk-P", ...), ``iteration`` (int,
counted within the run), ``J`` (cost of the current iterate), ``grad_norm``
(``||dJ/dtheta||``), ``time`` (seconds since the start, set by ``record``), ``nlyap``,
``nsdp`` (cumulative solves), ``bound`` (certified upper bound, LMI methods),

then the method-specific ones declared in ``extra_columns`` or by
:meth:`RunFrame.add_columns`. A value not given is
NaN (``None`` for ``phase``). Undeclared keywords raise ``ValueError`` (a programming
error; inside ``solve`` it becomes ``solver_error``).

Clock: every budget is **CPU seconds of the run's process** (:func:`clock`,
``time.process_time``: user + system time of all the process' threads), not wall time,
so a run on a loaded machine reaches the same iterate at its limit as on a quiet one,
only later. Methods read time only through the frame (:meth:`RunFrame.elapsed`,
:meth:`~RunFrame.remaining`, :meth:`~RunFrame.expired`), or through :func:`clock` in
helpers that receive a plain ``time_limit``; never ``time.perf_counter`` or
``time.time`` for a budget. Work done in other processes (a process-pool ``executor``)
is not counted.

``finish`` recomputes ``J`` from ``G`` by an independent, high-accuracy evaluation
(:func:`lmi_sof.accuracy.evaluate`: the problem's own coordinates, iteratively refined
Gramians, extended-precision residuals), states its accuracy (``res.J_rel_err`` and
``info["J_accuracy"]``; the method's own value is kept in ``info["J_method"]`` when it
differs), clamps rounding-level negatives to 0 (``J`` is a squared norm), and flags
``marginal`` when the returned closed loop has no stability margin worth the name
(:mod:`lmi_sof.stability`), saying so in the message. A run that reports
``converged`` at a gain whose ``J`` that evaluation cannot reproduce to
:data:`lmi_sof.accuracy.TRUST_RTOL` ends ``uncertified`` instead.
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from ..accuracy import TRUST_RTOL, CostEvaluation, evaluate
from ..errors import NotStabilizingError
from ..result import SOFResult, Status, make_result
from ..stability import stability_margin

__all__ = ["RunFrame", "COMMON_COLUMNS", "clock"]

#: The history columns shared by every method, in order.
COMMON_COLUMNS = ("phase", "iteration", "J", "grad_norm", "time", "nlyap", "nsdp", "bound")


def clock() -> float:
    """CPU seconds of this process (``time.process_time``): the clock of every budget.

    Only differences are meaningful. CPU time does not advance while the process waits
    for a core, so a budget in it gives the same result at any machine load (up to the
    small slowdown a busy machine's shared caches cause).
    """
    return time.process_time()


class RunFrame:
    """Budget, history and result assembly of one run.

    Parameters
    ----------
    problem : SOFProblem
    method : str
        Method name (stored in the result).
    G0 : ndarray, optional
        The start gain given to the method (stored in the result).
    time_limit : float, optional
        CPU seconds of this process from the frame's start (see :func:`clock`);
        ``None`` is unlimited.
    extra_columns : sequence of str
        Method-specific history columns accepted by :meth:`record`.
    """

    def __init__(self, problem, *, method: str, G0=None, time_limit: float | None = None,
                 extra_columns=()):
        self.problem = problem
        self.method = method
        self.G0 = None if G0 is None else np.asarray(G0, dtype=float)
        self.time_limit = None if time_limit is None else float(time_limit)
        clash = set(extra_columns) & set(COMMON_COLUMNS)
        if clash:
            raise ValueError(f"extra columns {sorted(clash)} are common columns already")
        self.extra_columns = tuple(extra_columns)
        self._columns = COMMON_COLUMNS + self.extra_columns
        self._allowed = frozenset(self._columns) - {"time"}
        self.rows: list[dict] = []
        self.info: dict = {}
        self.t0 = clock()

    # ------------------------------------------------------------ budget
    def restart_clock(self) -> None:
        """Start the clock now (``solve`` calls this just before the method)."""
        self.t0 = clock()

    def elapsed(self) -> float:
        """CPU seconds of this process since the start (:func:`clock`)."""
        return clock() - self.t0

    def remaining(self) -> float | None:
        """CPU seconds left (never negative), ``None`` when unlimited."""
        if self.time_limit is None:
            return None
        return max(0.0, self.time_limit - self.elapsed())

    def expired(self) -> bool:
        """Whether the time limit is used up (``time_limit=0`` is expired at once)."""
        return self.time_limit is not None and self.elapsed() >= self.time_limit

    def time_limit_message(self) -> str:
        """The message of a ``time_limit`` status."""
        return f"time limit {self.time_limit:g} s reached after {self.elapsed():.3g} s"

    # ----------------------------------------------------------- history
    def add_columns(self, *names: str) -> None:
        """Declare more method-specific history columns (names already known are skipped)."""
        new = tuple(c for c in names if c not in self._columns)
        self.extra_columns += new
        self._columns += new
        self._allowed = frozenset(self._columns) - {"time"}

    def record(self, *, phase: str | None = None, iteration: int | None = None,
               J: float = np.nan, grad_norm: float = np.nan, nlyap: float = np.nan,
               nsdp: float = np.nan, bound: float = np.nan, time: float | None = None,
               **extra) -> dict:
        """Append one history row. Returns the row.

        ``time`` defaults to :meth:`elapsed` (pass it only when replaying rows recorded
        elsewhere, in seconds since the frame's start).
        """
        bad = set(extra) - self._allowed
        if bad:
            raise ValueError(f"history columns {sorted(bad)} were not declared in "
                             f"extra_columns={self.extra_columns}")
        row = {"phase": phase, "iteration": np.nan if iteration is None else iteration,
               "J": J, "grad_norm": grad_norm,
               "time": self.elapsed() if time is None else float(time), "nlyap": nlyap,
               "nsdp": nsdp, "bound": bound}
        row.update(extra)
        self.rows.append(row)
        return row

    def history(self) -> pd.DataFrame:
        """The rows so far as a DataFrame with every declared column, in order."""
        if not self.rows:
            return pd.DataFrame(columns=list(self._columns))
        return pd.DataFrame(self.rows).reindex(columns=list(self._columns))

    # ------------------------------------------------------------ result
    def finish(self, *, G, status, message: str, nit: int, x=None, jac=None, nfev: int = 0,
               nlyap: int = 0, nsdp: int = 0, bound: float | None = None, certificate=None,
               info: dict | None = None, J: float | None = None) -> SOFResult:
        """Build the :class:`~lmi_sof.result.SOFResult` of the run.

        Parameters
        ----------
        G : (m, p) array_like or None
            The returned physical gain (``None``: no stabilising gain found).
        status : Status or str
        message : str
        nit : int
            Iterations of the main loop.
        x, jac : ndarray, optional
            Free parameters and gradient at the end (scipy conventions).
        nfev, nlyap, nsdp : int
            Counters.
        bound : float, optional
            Certified upper bound on ``J``.
        certificate : object, optional
            Stored in ``info["certificate"]``.
        info : dict, optional
            Method-specific extras, merged into the frame's ``info``.
        J : float, optional
            The method's own value of ``J(G)``; ``finish`` recomputes it regardless.

        Notes
        -----
        ``J`` is recomputed from ``G`` by :func:`lmi_sof.accuracy.evaluate`, so every
        method reports the same quantity with a stated accuracy (``J_rel_err``), and is
        never negative: a squared H2 norm computed as ``tr(P W3)`` can come out at
        ``-1e-11`` at an optimum ``J* = 0``; that is rounding, reported as ``0`` with the
        raw value in ``info["J_raw"]``. ``time`` is the method's time up to this call
        (the independent evaluation is the frame's, not the method's; its CPU time is in
        ``info["J_accuracy"]["time"]``).
        """
        status = Status(status)
        t_method = self.elapsed()
        inf = dict(self.info)
        inf.update(info or {})
        if certificate is not None:
            inf["certificate"] = certificate
        marginal = False
        abscissa = np.nan
        J_rel_err = np.nan
        if G is not None and np.all(np.isfinite(G)):
            G = self.problem.check_gain(G, "G")
            t_check = time.process_time()
            try:
                ev = evaluate(self.problem, G)
            except NotStabilizingError:  # I + G Dyu singular: no loop
                ev = CostEvaluation(np.inf, 0.0, 0.0, False, False, 0, True)
            J_true = float(ev.J) if ev.stable else np.inf
            J_rel_err = float(ev.rel_err) if ev.stable else 0.0
            inf["J_accuracy"] = {"rel_err": J_rel_err, "abs_err": float(ev.abs_err),
                                 "trusted": bool(ev.trusted or not ev.stable),
                                 "refinement_steps": int(ev.steps),
                                 "how": "independent evaluation: refined Gramians, "
                                        + ("double-precision residuals far below the "
                                           "tolerance" if ev.how == "refined (double)" else
                                           "extended-precision residuals")
                                        + " (lmi_sof.accuracy)",
                                 "time": time.process_time() - t_check}
            if ev.stable and not ev.trusted:
                why = ("stability is not resolved (an eigenvalue within its rounding of "
                       "the axis)" if not np.isfinite(ev.J) else
                       f"J = {ev.J:.10g} is accurate only to {ev.rel_err:.2g} relative")
                message = (f"{message}; J not reproducible to {TRUST_RTOL:g}: {why}")
                if not np.isfinite(ev.J):
                    J_true = np.nan
                if status == Status.CONVERGED:
                    status = Status.UNCERTIFIED
            elif not ev.stable and J is not None and np.isfinite(J):
                message = (f"{message}; the independent evaluation finds the returned loop "
                           "unstable")
                if status == Status.CONVERGED:
                    status = Status.UNCERTIFIED
            try:
                # the eigenvalues of the evaluation's own Schur form (the same loop up to
                # an exact diagonal scaling): no second eigendecomposition
                sm = stability_margin(self.problem.closed_loop_matrix(G),
                                      eigenvalues=ev.eigenvalues)
            except Exception:  # noqa: BLE001 - an ill-posed loop (I + G Dyu singular)
                sm = None
            if sm is not None:
                abscissa = sm.abscissa
                marginal = sm.marginal
                inf["stability"] = {"abscissa": sm.abscissa, "radius": sm.radius,
                                    "relative_margin": sm.relative_margin}
                if marginal:
                    message = f"{message}; marginal: {sm.describe()}"
            if J is not None and np.isfinite(J) and J != J_true:
                inf["J_method"] = float(J)
            if J_true < 0:
                inf["J_raw"] = J_true
                J_true = 0.0
        else:
            G, J_true = None, np.inf
        return make_result(problem=self.problem, method=self.method, G=G, J=J_true,
                           status=status, message=message, nit=nit, history=self.history(),
                           time=t_method,
                           x=x, jac=jac, nfev=nfev, nlyap=nlyap, nsdp=nsdp, G0=self.G0,
                           bound=bound, info=inf, marginal=marginal, abscissa=abscissa,
                           J_rel_err=J_rel_err)
