"""A safeguarded descent loop on ``J(θ)`` shared by Newton, Anderson-Moore and Levine-Athans.

Every trial point is checked for closed-loop stability (``J = inf`` outside the
stabilising set), so backtracking never accepts a destabilising step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ...cost import CostModel, CostPoint
from ...lyapunov import symmetric_part
from ...result import Status
from ..frame import clock

__all__ = ["DescentOutcome", "descent", "stationarity", "metric", "decrement", "Metric",
           "STOPPING_RULE", "Termination", "start"]

# Armijo slack for the full step: near the optimum J (a trace of Lyapunov solutions) is
# only accurate to about cond * eps relative, so the exact Newton step may not show a
# decrease; accepting it costs nothing when the gradient keeps falling. The point's own
# accuracy estimate (CostPoint.J_rel_err) raises it where that is larger.
_FULL_STEP_SLACK = 1e-12


# iterations with neither a measurable change of J nor of ||grad J|| before "stalled"
_NO_PROGRESS = 3


#: The stopping rule in words (used in result messages and the documentation).
STOPPING_RULE = "sqrt(g' M^-1 g / J) <= tol"


class Termination:
    """The checks every descent loop makes at each iterate, in order: stationary (the
    common rule), stalled (neither ``J`` nor ``||grad J||`` changed measurably for
    ``_NO_PROGRESS`` iterations), iteration and CPU budgets.

    ``rel_noise``: changes of ``J`` below ``max(rel_noise, J_rel_err) |J|`` are rounding.
    """

    def __init__(self, *, tol: float, maxiter: int, time_limit: float | None,
                 rel_noise: float):
        self.tol, self.maxiter, self.time_limit = tol, maxiter, time_limit
        self.rel_noise = rel_noise
        self.stuck, self.last_J, self.last_gn = 0, np.inf, np.inf

    def noise(self, pt) -> float:
        """Changes of ``J`` below this are rounding at ``pt`` (absolute)."""
        return max(self.rel_noise, float(getattr(pt, "J_rel_err", 0.0))) * abs(float(pt.J))

    def verdict(self, pt, gn: float, r: float, k: int, elapsed: float
                ) -> tuple[Status, str] | None:
        """``(status, message)`` if the loop ends at this iterate, else ``None``."""
        noise = self.noise(pt)
        if abs(self.last_J - pt.J) <= noise and gn >= 0.99 * self.last_gn:
            self.stuck += 1
        else:
            self.stuck = 0
        self.last_J, self.last_gn = pt.J, gn
        if r <= self.tol:
            return Status.CONVERGED, (f"stationary: {r:.3g} <= tol = {self.tol:g} "
                                      f"(rule {STOPPING_RULE})")
        if self.stuck >= _NO_PROGRESS:
            return Status.STALLED, (f"precision limit: J has not changed measurably in "
                                    f"{_NO_PROGRESS} iterations (||grad J|| = {gn:.3g}, "
                                    f"J = {pt.J:.12g})")
        if k >= self.maxiter:
            return Status.MAX_ITERATIONS, (f"{self.maxiter} iterations reached "
                                           f"(||grad J|| = {gn:.3g})")
        if self.time_limit is not None and elapsed >= self.time_limit:
            return Status.TIME_LIMIT, f"time limit {self.time_limit:g} s reached"
        return None
# M is the Gauss-Newton part of the Hessian unless that is this ill-conditioned: then the
# eigenvalue-modified Hessian |H| (COMPleib problems without control weight and without
# measurement noise, Quu = Syy = 0, have M = 0)
_METRIC_COND = 1e8
# eigenvalue floor of either metric, relative to its largest eigenvalue: gradient noise
# along directions J does not depend on (curvature at rounding level) is not a reason
# to keep iterating
_METRIC_FLOOR = 1e-12


@dataclass
class Metric:
    """The metric ``M = V diag(s^2) V'`` of the stopping rule (positive definite).

    ``scaled(x) = diag(1/s) V' x`` is ``L^{-1} x`` for ``M = L L'``, ``L = V diag(s)``.
    """

    V: np.ndarray
    s: np.ndarray

    def scaled(self, x: np.ndarray) -> np.ndarray:
        return (self.V.T @ x) / self.s


def metric(model, pt) -> Metric | None:
    """The metric ``M`` of :func:`stationarity` at a stabilising point (see there).

    ``None`` when ``J`` has no curvature at all along the free directions.
    """
    lam, V = np.linalg.eigh(symmetric_part(model.gauss_newton_part(pt)))
    if not lam.size:  # no free parameters
        return None
    if not lam[-1] > 0 or lam[0] < lam[-1] / _METRIC_COND:
        lam, V = np.linalg.eigh(symmetric_part(model.hess(pt)))
        lam = np.abs(lam)
    top = float(np.max(lam, initial=0.0))
    if not top > 0:
        return None
    return Metric(V, np.sqrt(np.maximum(lam, _METRIC_FLOOR * top)))


def stationarity(model, pt, g: np.ndarray | None = None) -> float:
    """The stopping measure of every descent method: ``r = sqrt(g' M^-1 g / J)``.

    Parameters
    ----------
    model : CostModel
    pt : CostPoint
    g : ndarray, optional
        ``dJ/dθ`` at ``pt`` (computed if not given).

    Returns
    -------
    float
        ``r``; ``inf`` at a non-stabilising point, ``0`` without free parameters.

    Notes
    -----
    Every method (Newton, Anderson-Moore, Levine-Athans, BFGS, trust-exact, each
    continuation stage) stops when ``r <= tol``. ``M`` is the positive semidefinite
    (Gauss-Newton, Anderson-Moore) part of the Hessian,
    ``2 (Quu ⊗ CSC' + B'PB ⊗ Syy)`` in ``θ``, when its condition number is below
    ``1e8``; otherwise the Hessian with its eigenvalues replaced by their absolute
    values. Eigenvalues of ``M`` are floored at ``1e-12`` of the largest.

    * ``g' M^-1 g`` is the decrease predicted by the quadratic model with curvature
      ``M`` (times 2): ``r^2`` is that predicted decrease relative to ``J`` and ``r``,
      to first order, the relative distance of the gain from a stationary point.
    * **Invariant to scaling the cost**: ``J -> cJ`` scales ``g`` and ``M`` by ``c``.
      (The former test ``||g|| <= tol max(1, J)`` was absolute for ``J < 1``: with
      ``Q, R, X0`` scaled by 1e-4 it stopped at the start gain.)
    * **Invariant to the units of the gains**: a change of parameters ``θ -> Tθ``
      maps ``g -> T^-T g`` and ``M -> T^-T M T^-1``.
    * ``M`` costs no Lyapunov solve (it uses the ``P`` and ``S`` of the gradient),
      so the gradient-only methods apply exactly the same test as Newton; the
      Hessian is needed only where ``M`` is degenerate (then it is cached on ``pt``).
    * At a minimiser where ``M`` is near the Hessian ``H``, ``r`` is the relative
      Newton decrement ``sqrt(g'H^-1 g / J)``.

    ``J = 0`` (only possible with ``g = 0`` inside the stabilising set) gives ``r = 0``.
    """
    if not pt.stable:
        return np.inf
    g = model.grad(pt) if g is None else np.asarray(g, dtype=float)
    if g.size == 0:
        return 0.0
    if not np.all(np.isfinite(g)):
        return np.inf
    met = metric(model, pt)
    if met is None:
        return 0.0 if not np.any(g) else np.inf
    return decrement(met, pt, g)


def decrement(met: Metric, pt, g: np.ndarray) -> float:
    """``sqrt(g' M^-1 g / J)`` (the stopping measure) for a given metric."""
    gs = met.scaled(g)
    dec = float(gs @ gs)
    J = float(pt.J)
    if J <= 0:
        return 0.0 if dec == 0 else np.inf
    return float(np.sqrt(dec / J))


@dataclass
class Direction:
    """A search direction and what the Hessian looked like when it was made."""

    d: np.ndarray
    lam_min: float = np.nan
    modified: bool = False


@dataclass
class DescentOutcome:
    """Where a descent loop ended."""

    theta: np.ndarray
    point: CostPoint
    status: Status
    message: str
    nit: int
    history: list = field(default_factory=list)


def start(model: CostModel, theta0: np.ndarray, history: list | None
          ) -> tuple[np.ndarray, CostPoint, list, DescentOutcome | None]:
    """The opening of every descent loop: ``(theta, point, history, refusal)``, where
    ``refusal`` is the ``not_stabilizing`` outcome of a start gain that does not stabilise
    (else ``None``)."""
    hist = [] if history is None else history
    theta = np.asarray(theta0, dtype=float).copy()
    pt = model.point_theta(theta)
    if pt.stable:
        return theta, pt, hist, None
    return theta, pt, hist, DescentOutcome(
        theta, pt, Status.NOT_STABILIZING,
        f"the start gain does not stabilise (abscissa {pt.abscissa:.3g})", 0, hist)


def descent(
    model: CostModel,
    theta0: np.ndarray,
    direction: Callable[[CostPoint, np.ndarray], Direction],
    *,
    tol: float = 1e-8,
    maxiter: int = 100,
    time_limit: float | None = None,
    line_search: bool = True,
    c1: float = 1e-4,
    max_backtrack: int = 60,
    t_min: float = 1e-10,
    fallback: Callable[[CostPoint, np.ndarray], Direction] | None = None,
    t_start: float | None = None,
    stage: str = "",
    history: list | None = None,
) -> DescentOutcome:
    """Minimise ``J`` from ``theta0`` along ``direction`` with a stability-preserving search.

    Parameters
    ----------
    model : CostModel
    theta0 : ndarray
        Start; must be stabilising.
    direction : callable
        ``direction(point, grad) -> Direction``.
    tol : float
        Stop when :func:`stationarity` ``<= tol`` (relative, invariant to scaling the cost).
    line_search : bool
        ``False``: take the full step and stop with ``destabilized`` if it leaves
        the stabilising set (the unsafeguarded Levine-Athans iteration).
    t_min : float
        Smallest step length tried; a search that needs less has hit the
        precision limit of ``J`` and the loop stops with ``stalled``.
    fallback : callable, optional
        A direction tried when the line search fails along the main one.
    """
    runner = getattr(direction, "descent", None)
    if runner is not None and line_search:
        # a direction that brings its own globalisation (Newton: the trust region)
        return runner(model, theta0, tol=tol, maxiter=maxiter, time_limit=time_limit,
                      t_start=t_start, stage=stage, history=history)
    t0 = clock() if t_start is None else t_start
    theta, pt, hist, refused = start(model, theta0, history)
    if refused is not None:
        return refused
    k = 0
    step_t, step_norm, info = np.nan, np.nan, Direction(np.zeros(0))
    term = Termination(tol=tol, maxiter=maxiter, time_limit=time_limit,
                       rel_noise=_FULL_STEP_SLACK)
    while True:
        g = model.grad(pt)
        gn = float(np.linalg.norm(g))
        noise = term.noise(pt)
        r = stationarity(model, pt, g)
        hist.append({"stage": stage, "iter": k, "J": pt.J, "grad_norm": gn,
                     "stationarity": r, "step": step_t,
                     "step_norm": step_norm, "lam_min": info.lam_min, "modified": info.modified,
                     "abscissa": pt.abscissa, "time": clock() - t0,
                     "nlyap": model.nlyap, "nfev": model.nfev})
        ended = term.verdict(pt, gn, r, k, clock() - t0)
        if ended is not None:
            return DescentOutcome(theta, pt, *ended, k, hist)
        info = direction(pt, g)
        slope = float(g @ info.d)
        if not line_search:
            trial = theta + info.d
            new = model.point_theta(trial)
            if not new.stable:
                return DescentOutcome(theta, pt, Status.DESTABILIZED,
                                      "the full step left the stabilising set", k, hist)
            if not new.trusted:
                return DescentOutcome(theta, pt, Status.STALLED,
                                      "the full step reached a gain whose J is not "
                                      f"accurate (estimated relative error "
                                      f"{new.J_rel_err:.2g})", k, hist)
            theta, pt, step_t, step_norm = trial, new, 1.0, float(np.linalg.norm(info.d))
            k += 1
            continue
        accepted = None
        for cand in (info, None):
            if cand is None:
                if fallback is None:
                    break
                cand = fallback(pt, g)
                slope = float(g @ cand.d)
                info = cand
            if not slope < 0:
                continue
            t = 1.0
            for _ in range(max_backtrack):
                if t < t_min:  # below this J's rounding noise decides, not the model
                    break
                trial = theta + t * cand.d
                new = model.point_theta(trial)
                # the rounding slack only for the full step: near the optimum the Newton
                # step is right even when J cannot resolve its decrease; a shortened step
                # must decrease J for real, or the loop would creep on rounding noise
                # (within the rounding of both values: the trial's J may be the less accurate)
                full = t == 1.0 and new.stable
                bound = pt.J + c1 * t * slope
                # a J that is rounding, not a value, is never a decrease (the accuracy
                # test is the dearest check, so it comes last: the trial's own noise is
                # read only where the current point's does not already decide)
                decrease = new.stable and (
                    new.J <= bound + (noise if full else 0.0)
                    or (full and new.J <= bound + noise + term.noise(new)))
                if decrease and new.trusted:
                    accepted = (trial, new, t, float(np.linalg.norm(t * cand.d)))
                    break
                if new.stable:  # safeguarded quadratic interpolation of J along the ray
                    denom = 2.0 * (new.J - pt.J - slope * t)
                    t_q = -slope * t * t / denom if denom > 0 else 0.5 * t
                    t = float(np.clip(t_q, 0.1 * t, 0.5 * t))
                else:
                    t *= 0.5
            if accepted is not None:
                break
        if accepted is None:
            return DescentOutcome(theta, pt, Status.STALLED,
                                  f"line search found no decrease (||grad J|| = {gn:.3g}, "
                                  f"J = {pt.J:.10g})", k, hist)
        theta, pt, step_t, step_norm = accepted
        k += 1
