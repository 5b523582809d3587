"""Trust-region Newton on ``J(θ)`` with the exact subproblem (Moré-Sorensen).

The Hessian of ``J`` in the free gain entries is at most a few hundred square, so its
eigendecomposition gives the trust-region step for every radius at once (Moré & Sorensen,
"Computing a trust region step", SIAM J. Sci. Stat. Comput. 4, 1983; Conn, Gould & Toint,
*Trust-Region Methods*, 2000, ch. 7): the interior Newton step when the Hessian is positive
definite and the step fits, otherwise the boundary step ``(H + σM) p = -g`` with the
secular equation ``||p||_M = Δ`` solved by Newton's method on ``1/||p(σ)|| - 1/Δ``, and the
*hard case* (the gradient orthogonal to the eigenvectors of the smallest eigenvalue) by an
added multiple of such an eigenvector. Negative curvature is used: along a direction of
negative curvature the step goes to the boundary.

The region is measured in the metric ``M`` of the common stopping rule (the Gauss-Newton /
Anderson-Moore part of the Hessian, or ``|H|`` where that is degenerate; see
:func:`~lmi_sof.solvers.descent.loop.stationarity`), so steps and radii do not depend on
the units of the gain entries. A trial point that is not stabilising (or whose cost is not
trusted) counts as a failed step: the region shrinks and the closed loop never leaves the
stabilising set. A trial point's factorisation is the next iterate's when it is accepted.

Choices measured on the aircraft, the CRM (common starts 1-3) and random n = 100 plants
(iterations / cost evaluations summed over the nine runs): the metric ``M`` (83 / 107)
against the Euclidean norm in the gain entries (117 / 149, the aircraft's gains differ by
orders of magnitude) and ``|H|`` (137 / 175); a first radius of the Anderson-Moore step
length (0.5x and 2x cost 7 more iterations); after a poor step the radius of the minimiser
of the quadratic through ``J`` along the step (Conn, Gould & Toint §17.1) rather than a fixed
quarter; the predicted decrease capped at ``PRED_CAP J`` (below).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...result import Status
from ..frame import clock as cpu_clock
from .loop import DescentOutcome, Metric, Termination, decrement, metric, start

__all__ = ["Subproblem", "SubproblemStep", "solve_subproblem", "trust_region_descent"]

# ratio thresholds of the radius update and of acceptance (Conn, Gould & Toint, alg. 6.1.1)
_ETA_ACCEPT, _ETA_GOOD, _ETA_VERY_GOOD = 1e-4, 0.25, 0.75
# relative accuracy of J: decreases below this (times |J|) are rounding, so a step whose
# predicted and actual changes are both below it is accepted on the model's word (the
# Newton step at the solution cannot show a decrease of J)
_J_NOISE = 1e-11
# trials per iteration before the loop gives up (the radius shrinks 4x per failure)
_MAX_TRIALS = 40
#: largest predicted decrease of a trial, relative to J (J >= 0 bounds any true decrease).
#: Measured against no cap, 0.5 and 1 on the aircraft, the CRM and random n = 100 plants
#: (common starts 1-3): 0.25 needs the fewest cost evaluations in total (103 against
#: 104-107) and 7 iterations from every CRM start (8 without it, and with a cap of 0.25
#: on indefinite models only: from CRM start 3 the full Newton step of a positive definite
#: model lowers J from 2.23 to 2.09 only, the capped step to 1.57)
PRED_CAP = 0.25


@dataclass
class SubproblemStep:
    """Minimiser of ``g'p + p'Hp / 2`` over ``||p||_M <= radius``.

    Attributes
    ----------
    p : ndarray
        The step.
    pred : float
        Predicted decrease ``-(g'p + p'Hp / 2) >= 0``.
    norm : float
        ``||p||_M``.
    sigma : float
        Multiplier: ``(H + σM) p = -g`` with ``H + σM`` positive semidefinite.
    boundary, hard : bool
        The step is on the boundary; the hard case occurred.
    """

    p: np.ndarray
    pred: float
    norm: float
    sigma: float
    boundary: bool
    hard: bool


def _secular(lam0: np.ndarray, a: np.ndarray, radius: float, hi: float) -> float:
    """``μ`` in ``(0, hi]`` with ``||a / (λ0 + μ)|| = radius``, ``λ0 >= 0`` (``λ0 = λ + shift``).

    Newton's method on ``1/||q(μ)|| - 1/radius`` (concave, increasing), safeguarded by
    bisection. Working with the shifted ``λ0`` keeps ``λ0 + μ`` free of cancellation next to
    the pole (``σ`` close to ``-λ_min``, the near-hard case).
    """
    lo, mu = 0.0, hi
    for _ in range(200):
        d = lam0 + mu
        q2 = float(np.sum((a / d) ** 2))
        qn = np.sqrt(q2)
        phi = 1.0 / qn - 1.0 / radius
        if abs(phi) <= 1e-14 / radius:
            return mu
        if phi < 0:
            lo = mu
        else:
            hi = mu
        dq2 = -2.0 * float(np.sum(a**2 / d**3))
        nxt = mu - phi / (-0.5 * dq2 / (q2 * qn))
        if not (lo < nxt < hi):  # safeguard: bisect when Newton leaves the bracket
            nxt = 0.5 * (lo + hi)
        if nxt == mu:
            return mu
        mu = nxt
    return mu


class Subproblem:
    """The quadratic model ``g'p + p'Hp / 2`` in the metric ``M``, eigendecomposed once.

    :meth:`step` gives the exact trust-region step for any radius in ``O(k^2)``.
    """

    def __init__(self, H: np.ndarray, g: np.ndarray, metric: Metric | None = None):
        self.metric = metric
        if metric is None:
            Hs, gs = 0.5 * (H + H.T), g
        else:
            # in q = diag(s) V' p the norm is Euclidean and H becomes diag(1/s) V'HV diag(1/s)
            T = metric.V / metric.s[None, :]
            Hs = T.T @ H @ T
            Hs = 0.5 * (Hs + Hs.T)
            gs = metric.scaled(g)
        self.lam, self.Q = np.linalg.eigh(Hs) if g.size else (np.zeros(0), np.zeros((0, 0)))
        self.a = self.Q.T @ gs

    @property
    def lam_min(self) -> float:
        """Smallest eigenvalue of the scaled Hessian ``M^{-1/2} H M^{-1/2}``."""
        return float(self.lam[0]) if self.lam.size else np.nan

    def step(self, radius: float) -> SubproblemStep:
        """The minimiser over ``||p||_M <= radius`` (interior, boundary or hard case)."""
        lam, Q, a, metric = self.lam, self.Q, self.a, self.metric
        k = a.size
        if k == 0:
            return SubproblemStep(np.zeros(0), 0.0, 0.0, 0.0, False, False)
        scale = max(float(np.max(np.abs(lam))), np.finfo(float).tiny)
        lam1 = float(lam[0])
        if lam1 > _INTERIOR_RTOL * scale:
            qN = -a / lam
            if np.linalg.norm(qN) <= radius:
                return _step(qN, lam, a, Q, metric, 0.0, False, False)
        # boundary: σ > max(0, -λ1) with ||a / (λ + σ)|| = radius
        low = max(0.0, -lam1)
        tied = lam <= lam1 + 1e-12 * scale  # the eigenspace of the smallest eigenvalue
        gnorm = float(np.linalg.norm(a))
        if np.linalg.norm(a[tied]) <= 1e-12 * max(gnorm, np.finfo(float).tiny):
            # hard-case candidate: the gradient has (numerically) no component along the
            # smallest eigenvector; if even σ = -λ1 leaves the step inside, add that
            # eigenvector up to the boundary
            d = np.where(tied, 1.0, lam - lam1)
            q = np.where(tied, 0.0, -a / d)
            qn = float(np.linalg.norm(q))
            if lam1 <= 0.0 and qn < radius:
                u = np.zeros(k)
                u[np.flatnonzero(tied)[0]] = 1.0
                tau = np.sqrt(radius**2 - qn**2)
                return _step(q + tau * u, lam, a, Q, metric, low, True, True)
        lam0 = lam + low  # >= 0, exactly 0 on the smallest eigenvalue when it is negative
        lam0[0] = max(lam0[0], 0.0)
        mu = _secular(lam0, a, radius, gnorm / radius + np.finfo(float).tiny)
        q = -a / (lam0 + mu)
        q *= radius / np.linalg.norm(q)  # on the boundary to rounding
        return _step(q, lam, a, Q, metric, low + mu, True, False)

    def radius_for_decrease(self, radius: float, cap: float) -> float:
        """The largest radius ``<= radius`` whose step predicts a decrease ``<= cap``.

        The predicted decrease grows with the radius; bisection in ``log(radius)``.
        """
        if self.step(radius).pred <= cap:
            return radius
        lo, hi = 0.0, radius
        for _ in range(60):
            mid = 0.5 * (lo + hi) if lo > 0 else hi / 16.0
            if self.step(mid).pred <= cap:
                lo = mid
            else:
                hi = mid
            if lo > 0 and hi - lo <= 1e-3 * hi:
                break
        return lo if lo > 0 else hi


def solve_subproblem(H: np.ndarray, g: np.ndarray, radius: float, *,
                     metric: Metric | None = None) -> SubproblemStep:
    """Exact trust-region step: ``min g'p + p'Hp/2`` subject to ``||p||_M <= radius``.

    Parameters
    ----------
    H : (k, k) ndarray
        Symmetric (possibly indefinite) Hessian.
    g : (k,) ndarray
        Gradient.
    radius : float
        Trust radius, ``> 0`` (``inf``: the Newton step if ``H`` is positive definite).
    metric : Metric, optional
        ``M = V diag(s^2) V'`` defines ``||p||_M = ||diag(s) V' p||`` (identity if omitted).

    Returns
    -------
    SubproblemStep
    """
    return Subproblem(H, g, metric).step(radius)


def _step(q, lam, a, Q, metric, sigma, boundary, hard) -> SubproblemStep:
    pred = -(float(a @ q) + 0.5 * float(np.sum(lam * q * q)))
    y = Q @ q
    p = y if metric is None else metric.V @ (y / metric.s)
    return SubproblemStep(p, max(pred, 0.0), float(np.linalg.norm(q)), float(sigma),
                          bool(boundary), bool(hard))


def _acceptable(pt) -> bool:
    """A trial point whose cost may be compared: stabilising and trusted."""
    return bool(pt.stable and getattr(pt, "trusted", True))


def trust_region_descent(model, theta0: np.ndarray, *, tol: float = 1e-8, maxiter: int = 100,
                         time_limit: float | None = None, t_start: float | None = None,
                         stage: str = "", history: list | None = None, clock=None):
    """Minimise ``J`` from ``theta0`` by trust-region Newton (see the module docstring).

    Same interface and outcome as :func:`~lmi_sof.solvers.descent.loop.descent`.
    """
    clock = cpu_clock if clock is None else clock
    t0 = clock() if t_start is None else t_start
    theta, pt, hist, refused = start(model, theta0, history)
    if refused is not None:
        return refused
    k = 0
    radius = None
    term = Termination(tol=tol, maxiter=maxiter, time_limit=time_limit, rel_noise=_J_NOISE)
    rec = {"step": np.nan, "step_norm": np.nan, "lam_min": np.nan, "modified": False}
    while True:
        g = model.grad(pt)
        gn = float(np.linalg.norm(g))
        noise = term.noise(pt)
        met = metric(model, pt)
        J = float(pt.J)
        if met is None:  # no curvature along any free direction
            r = 0.0 if not np.any(g) else np.inf
        else:
            r = decrement(met, pt, g)
        hist.append({"stage": stage, "iter": k, "J": pt.J, "grad_norm": gn,
                     "stationarity": r, **rec, "abscissa": pt.abscissa,
                     "time": clock() - t0, "nlyap": model.nlyap, "nfev": model.nfev})
        ended = term.verdict(pt, gn, r, k, clock() - t0)
        if ended is not None:
            return DescentOutcome(theta, pt, *ended, k, hist)
        H = model.hess(pt)
        if not np.all(np.isfinite(H)):
            return DescentOutcome(theta, pt, Status.STALLED,
                                  "the Hessian is not finite at this gain", k, hist)
        sub = Subproblem(H, g, met)
        if radius is None:
            radius = _initial_radius(sub, met, g, gn)
        # J >= 0: a model that predicts a decrease beyond a fraction of J is not trusted
        # that far (on the aircraft from common start 2 it predicts 3e4 for J = 2.5, and
        # five trials left the stabilising set before the radius had shrunk enough)
        radius = sub.radius_for_decrease(radius, PRED_CAP * J)
        accepted = None
        for _ in range(_MAX_TRIALS):
            step = sub.step(radius)
            trial = theta + step.p
            new = model.point_theta(trial)
            if not _acceptable(new):  # destabilising or untrusted: a failed step
                radius = SHRINK * step.norm
                continue
            ared = J - float(new.J)
            # both values carry rounding: their difference resolves only changes above the
            # sum (the aircraft at its optimum: J to 2e-11 relative at either point; with one
            # point's noise the Newton step at r = 7e-7 was refused and the region collapsed)
            both = noise + term.noise(new)
            if step.pred <= both:
                # below the resolution of J: the model's step is taken unless J rose for real,
                # and the region keeps its size (J cannot say the model is wrong there)
                if ared >= -both:
                    accepted = (trial, new, step)
                    radius = max(radius, 2.0 * step.norm)
                    break
                radius = 0.25 * step.norm
                continue
            rho = ared / step.pred
            if rho < _ETA_GOOD:
                radius = _shrunk(step, g, ared)
            elif rho > _ETA_VERY_GOOD:
                radius = max(radius, 2.0 * step.norm)
            if rho > _ETA_ACCEPT:
                accepted = (trial, new, step)
                break
        if accepted is None:
            return DescentOutcome(theta, pt, Status.STALLED,
                                  f"trust region found no decrease in {_MAX_TRIALS} trials "
                                  f"(||grad J|| = {gn:.3g}, J = {pt.J:.10g})", k, hist)
        theta, pt, step = accepted
        rec = {"step": float(step.norm),
               "step_norm": float(np.linalg.norm(step.p)),
               "lam_min": float(np.linalg.eigvalsh(0.5 * (H + H.T))[0]),
               "modified": bool(step.boundary)}
        k += 1


#: smallest eigenvalue (relative to the largest) for which the interior Newton step is taken
_INTERIOR_RTOL = 1e-14

#: radius factor after a destabilising trial (no J to interpolate)
SHRINK = 0.25


def _initial_radius(sub: Subproblem, met, g, gn) -> float:
    """The Anderson-Moore (metric) step length ``sqrt(g'M^-1 g)``, or the Newton step's
    when the Hessian is positive definite and that is longer."""
    radius = float(np.linalg.norm(met.scaled(g))) if met is not None else gn
    # the interior Newton step exists where step() takes it (lam_min above its rounding
    # threshold); below it an infinite radius has no boundary step (AC1 near J = 0)
    if sub.lam.size and sub.lam_min > _INTERIOR_RTOL * float(np.max(np.abs(sub.lam))):
        step = sub.step(np.inf)
        if np.isfinite(step.norm):
            radius = max(radius, step.norm)
    return radius


def _shrunk(step: SubproblemStep, g: np.ndarray, ared: float) -> float:
    """Radius after a poor step: the minimiser of the quadratic through ``J`` along the step.

    ``φ(t) = J(θ + t p)`` with ``φ(0) = J``, ``φ'(0) = g'p`` and ``φ(1) = J - ared``; its
    minimiser ``t*``, kept in ``[0.1, 0.5]``, times ``||p||_M`` (Conn, Gould & Toint §17.1).
    """
    slope = float(g @ step.p)
    curv = -ared - slope
    if slope < 0 and curv > 0:
        t = float(np.clip(-slope / (2.0 * curv), 0.1, 0.5))
    else:
        t = SHRINK
    return t * step.norm
