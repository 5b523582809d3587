"""Multi-model iterative LMI: one Riccati-eliminated block per flight point, one common gain.

For flight points ``k = 1..K`` (problems with the same gain shape and structure) and
weights ``c_k``, the robust design minimises ``Σ_k c_k J_k(G)``. The convex step of the
iterative LMI extends block by block: each point has its own linearisation point
``X_k = P_σ,k(G)``, its own Lyapunov variable ``P_k`` and its own splitting ``τ_k``; the
gain is common. The step

    min_{G, P_1..P_K} Σ_k c_k tr(W3_k P_k)  s.t.  the step inequality of point k holds for (P_k, G)

is jointly convex, and eliminating every ``P_k`` by its Riccati equation
(:mod:`~lmi_sof.solvers.lmi.riccati_step`; the tangent-bound step of
:mod:`~lmi_sof.solvers.lmi.fractional_step` where ``D21 != 0``) leaves the sum of the
points' convex step objectives ``Σ_k c_k φ_k(G)``, minimised by a damped Newton method
on the common gain parameters (gradient and Hessian the sums of the blocks', mapped
through each point's scaling). Every accepted gain is a feasible point of that step with
one certificate per point, ``J_k(G) <= tr(W3_k P_k)``; the summed bound never increases.
The multi-point Newton method on the same sum is
:func:`lmi_sof.gla.multipoint.multipoint_newton`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ...cost import cost
from ...errors import NotStabilizingError, OptionError
from ...result import Status
from ..anderson import AndersonMixer
from ..frame import clock
from .certify import certify
from .fractional_step import FractionalRiccatiStep
from .lmi_blocks import scale_problem
from .riccati_step import RiccatiConvexStep
from .splitting import TAU_MAX, choose_tau

__all__ = ["MultiModelResult", "multimodel_ilmi"]


@dataclass
class MultiModelResult:
    """Outcome of :func:`multimodel_ilmi`.

    Attributes
    ----------
    G : (m, p) ndarray
        The common physical gain (the last accepted one).
    J : float
        ``Σ c_k J_k(G)``, each ``J_k`` recomputed by :func:`lmi_sof.cost`.
    J_points : ndarray
        ``J_k(G)``.
    bound, bound_points :
        The certified bound ``Σ c_k tr(W3_k P_k)`` and its terms (rounded upwards).
    certificates : list of ndarray
        ``P_k`` in each problem's own state coordinates.
    proved : list of bool
        Whether each returned certificate passes the rigorous test
        (:func:`lmi_sof.verify.lyapunov_certificate`).
    status, message, nit, time :
        Status, why it stopped, convex steps, CPU seconds.
    history : pandas.DataFrame
        One row per convex step (``bound``, ``J``, ``kind``, ``accepted``, ...).
    """

    G: np.ndarray
    J: float
    J_points: np.ndarray
    bound: float
    bound_points: np.ndarray
    certificates: list
    proved: list
    status: Status
    message: str
    nit: int
    time: float
    history: pd.DataFrame = field(repr=False, default=None)

    @property
    def success(self) -> bool:
        """Converged, every point stable and its certificate proved."""
        return (self.status == Status.CONVERGED and bool(np.isfinite(self.J))
                and all(self.proved))


class _Block:
    """One flight point: its scaled data, its step and the map of the common parameters."""

    def __init__(self, problem, param, G0, weight, riccati_margin, definite_margin):
        self.problem = problem
        self.sd = sd = scale_problem(problem)
        self.step = st = (FractionalRiccatiStep(sd) if sd.has_d21 else RiccatiConvexStep(sd))
        self.weight = float(weight) * sd.J_scale
        # θ_k = T θ + c: the common physical parameters -> this point's scaled ones
        k = param.size

        def local(theta):
            return sd.theta_of(sd.to_scaled_gain(param.gain(theta)))

        self.c = local(np.zeros(k))
        self.T = np.column_stack([local(e) - self.c for e in np.eye(k)]) if k else \
            np.zeros((sd.k, 0))
        Gs = sd.gain_of(self.local(param.params(G0)))
        Acl, W1 = st.closed_loop(Gs)
        st.shift = 0.5 * riccati_margin * float(np.linalg.norm(Acl))
        st.eps = definite_margin * float(np.linalg.norm(W1))
        self.tau = 1.0
        self.lin = None
        self.pt = None

    def local(self, theta):
        return self.T @ theta + self.c


def _evaluate(blocks, theta, warm=None):
    pts = []
    for i, b in enumerate(blocks):
        pt = b.step.evaluate(b.local(theta), None if warm is None else warm[i])
        if not pt.feasible:
            return None
        pts.append(pt)
    return pts


def _phi(blocks, pts) -> float:
    return float(sum(b.weight * pt.phi for b, pt in zip(blocks, pts, strict=True)))


def _newton_step(blocks, theta0, *, rtol, forcing, maxit, choose, expired):
    """Damped Newton on ``Σ c_k φ_k`` from ``θ0`` (every point feasible there)."""
    pts = _evaluate(blocks, theta0)
    if pts is None:
        return None, theta0, 0, np.nan, "start infeasible"
    theta, dec0, t_last = np.array(theta0, dtype=float), np.nan, 1.0
    for it in range(maxit):
        g = sum(b.weight * (b.T.T @ b.step.grad(pt)) for b, pt in zip(blocks, pts, strict=True))
        Hs = []
        for b, pt in zip(blocks, pts, strict=True):
            H = b.step.hess(pt)
            if it == 0 and choose and b.step.center is not None:
                t = min(max(choose_tau(pt._parts)[0], 1.0), TAU_MAX)
                b.step._set_tau(t)
                b.tau = t
                H = b.step._assemble(pt._parts)
            Hs.append(b.weight * (b.T.T @ H @ b.T))
        H = sum(Hs)
        lam, U = np.linalg.eigh(0.5 * (H + H.T))
        lam = np.maximum(lam, max(lam[-1], 1e-300) * 1e-12)
        step = -U @ ((U.T @ g) / lam)
        dec = float(-g @ step) / 2.0
        phi = _phi(blocks, pts)
        if it == 0:
            dec0 = dec
        if not np.isfinite(dec) or dec <= rtol * abs(phi):
            return pts, theta, it, dec0, "Newton decrement below tolerance"
        if it > 0 and dec <= forcing * dec0:
            return pts, theta, it, dec0, "inexact step (forcing rule)"
        dDs = [b.step._dD(pt, b.T @ step) for b, pt in zip(blocks, pts, strict=True)]
        t, new = min(1.0, 2.0 * t_last), None
        for _ in range(40):
            if expired():
                return pts, theta, it, dec0, "time limit inside the step"
            if t * dec <= rtol * abs(phi):
                break
            warm = [[pt.D + t * dD, pt.D] for pt, dD in zip(pts, dDs, strict=True)]
            cand = _evaluate(blocks, theta + t * step, warm)
            if cand is not None and _phi(blocks, cand) <= phi - 0.5 * t * dec + 1e-15 * abs(phi):
                new, t_last = cand, t
                break
            t *= 0.5 if cand is not None else 0.25
        if new is None:
            return pts, theta, it + 1, dec0, "no further decrease of the step objective"
        theta, pts = theta + t * step, new
    return pts, theta, maxit, dec0, f"inner cap {maxit}"


def multimodel_ilmi(problems, G0, *, weights=None, max_steps: int = 300, tol: float = 1e-9,
                    patience: int = 5, forcing: float = 0.3, accelerate: bool = True,
                    anderson_depth: int = 5, riccati_margin: float = 1e-12,
                    definite_margin: float = 1e-14, inner_tol: float = 1e-13,
                    time_limit: float | None = None) -> MultiModelResult:
    """The iterative LMI on ``Σ_k c_k J_k(G)``: one Riccati-eliminated block per point.

    Parameters
    ----------
    problems : sequence of SOFProblem
        The flight points: the same gain shape and structure (mask), ``Dyu = 0``.
    G0 : (m, p) array_like
        Physical start gain stabilising every point (e.g. the nominal design).
    weights : sequence of float, optional
        ``c_k > 0`` (default 1 each).
    max_steps, tol, patience :
        Cap on convex steps; stop when the summed bound decreased by at most ``tol``
        (relative) over ``patience`` accepted steps, or when an accepted step predicts a
        relative decrease below ``1e-13``.
    forcing : float
        Forcing rule of the inexact steps (as for ``ilmi``).
    accelerate, anderson_depth :
        Anderson extrapolation of the common linearisation gain (a mixed step is kept
        only if its summed bound decreases).
    riccati_margin, definite_margin, inner_tol :
        As for ``ilmi``, per point.
    time_limit : float, optional
        CPU seconds.

    Returns
    -------
    MultiModelResult

    Raises
    ------
    OptionError
        No problem, different gain shapes or structures, ``Dyu != 0``, bad weights.
    NotStabilizingError
        ``G0`` does not stabilise every point.
    """
    t0 = clock()
    problems = list(problems)
    if not problems:
        raise OptionError("problems", "at least one flight point", problems)
    param = problems[0].parametrization
    for k, pr in enumerate(problems):
        if pr.gain_shape != problems[0].gain_shape or pr.parametrization.N.shape != \
                param.N.shape or not np.allclose(pr.parametrization.N, param.N):
            raise OptionError(f"problems[{k}]", "the gain shape and structure (mask) of "
                              "point 0", pr.gain_shape)
        if pr.has_dyu:
            raise OptionError(f"problems[{k}]", "Dyu = 0 (the change of variable of Dyu "
                              "differs per point)", "Dyu != 0")
    c = np.ones(len(problems)) if weights is None else np.asarray(weights, float).ravel()
    if c.shape != (len(problems),) or np.any(~np.isfinite(c)) or np.any(c <= 0):
        raise OptionError("weights", "one positive weight per flight point", weights)
    G0 = problems[0].check_gain(G0)
    J0 = np.array([cost(pr, G0) for pr in problems])
    if not np.all(np.isfinite(J0)):
        bad = int(np.flatnonzero(~np.isfinite(J0))[0])
        raise NotStabilizingError(f"G0 does not stabilise flight point {bad}")
    blocks = [_Block(pr, param, G0, ck, riccati_margin, definite_margin)
              for pr, ck in zip(problems, c, strict=True)]

    def expired():
        return time_limit is not None and clock() - t0 >= time_limit

    def cost_of(lins):
        # the weighted true cost of the gain the linearisations were made at (physical)
        return float(sum(ck * lin.J * b.sd.J_scale
                         for ck, lin, b in zip(c, lins, blocks, strict=True)))

    def linearise(theta):
        lins = []
        for b in blocks:
            lin = b.step.linearisation(b.sd.gain_of(b.local(theta)))
            if lin is None:
                return None
            lins.append(lin)
        return lins

    theta_best = param.params(G0)
    lins_best = linearise(theta_best)
    bound_best = float(np.sum(c * J0)) * (1 + 1e-9)  # the start: its own Lyapunov matrices
    certs_best = None
    x, lins, mixed = theta_best, lins_best, False
    J_best = start_J = float(np.sum(c * J0))  # weighted true costs: best, step start
    mixer = AndersonMixer(anderson_depth) if accelerate else None
    rows, bounds, nit, screened = [], [bound_best], 0, 0
    status, message = Status.MAX_ITERATIONS, f"convex-step cap {max_steps} reached"
    while nit < max_steps:
        if expired():
            status, message = Status.TIME_LIMIT, f"time limit {time_limit:g} s reached"
            break
        for b, lin in zip(blocks, lins, strict=True):
            b.step.set_point(lin.X, center=lin.G, tau=1.0)
            b.step.use(lin)
        pts, theta_new, inner, dec0, why = _newton_step(blocks, x, rtol=inner_tol, forcing=forcing,
                                             maxit=30, choose=True, expired=expired)
        nit += 1
        certs = None
        if pts is not None:
            G_new = param.gain(theta_new)
            certs = [certify(b.problem, G_new, b.sd.P_physical(pt.P),
                             state_scaling=b.sd.t, prove=False, diagnostics=False)
                     for b, pt in zip(blocks, pts, strict=True)]
        ok = certs is not None and all(ce.ok for ce in certs)
        bound = float(np.sum(c * [ce.bound for ce in certs])) if ok else np.inf
        accepted = ok and bound <= bounds[-1]
        rows.append({"iteration": nit, "kind": "anderson" if mixed else "plain",
                     "accepted": accepted, "step_bound": bound, "start_J": start_J,
                     "bound": bound if accepted else bounds[-1],
                     "J": float(np.sum(c * [ce.J for ce in certs])) if ok else np.nan,
                     "inner_iterations": inner, "start_decrement": dec0,
                     "time": clock() - t0, "message": why})
        if not accepted:
            if not mixed:
                status, message = Status.CONVERGED, (
                    f"no further decrease after {nit} steps ({why})")
                break
            mixer.reset()
            x, lins, mixed, start_J = theta_best, lins_best, False, J_best
            continue
        bounds.append(bound)
        theta_best, certs_best = theta_new, (certs, [pt.P for pt in pts])
        J_best = rows[-1]["J"]
        lins_best = linearise(theta_best)
        if lins_best is None:
            status, message = Status.CONVERGED, "a point reached its decay margin"
            break
        phi = sum(b.weight * pt.phi for b, pt in zip(blocks, pts, strict=True))
        if np.isfinite(dec0) and dec0 <= 1e-13 * abs(phi):
            status, message = Status.CONVERGED, (
                f"the convex step predicts a relative decrease {dec0 / abs(phi):.2g} <= 1e-13 "
                f"({nit} steps)")
            break
        if len(bounds) > patience and bounds[-1 - patience] - bounds[-1] <= tol * bounds[-1]:
            status, message = Status.CONVERGED, (
                f"bound decreased by at most {tol:g} over {patience} steps ({nit} steps)")
            break
        nxt = mixer.push(x, theta_best) if mixer is not None else None
        if nxt is not None:
            lm = linearise(nxt)
            # the extrapolation's merit test (as in ilmi): a mixed gain whose weighted
            # cost is above the certified bound gets no convex step
            if lm is not None and cost_of(lm) <= bounds[-1]:
                x, lins, mixed, start_J = nxt, lm, True, cost_of(lm)
                continue
            screened += 1
            mixer.reset()
        x, lins, mixed, start_J = theta_best, lins_best, False, J_best
    if screened:
        message = f"{message}; {screened} extrapolated gains above the bound got no step"
    G = param.gain(theta_best)
    J_points = np.array([cost(pr, G) for pr in problems])
    P_phys, proved, bpts = [], [], []
    if certs_best is not None:
        certs, Ps = certs_best
        for b, ce, P in zip(blocks, certs, Ps, strict=True):
            Pp = b.sd.P_physical(P)
            full = certify(b.problem, G, Pp, state_scaling=b.sd.t, J=ce.J)
            P_phys.append(Pp)
            proved.append(bool(full.proved))
            bpts.append(full.bound)
    else:  # no step accepted: the start's own Lyapunov matrices
        for b, lin in zip(blocks, lins_best or [], strict=False):
            Pp = b.sd.P_physical(lin.P_L)
            full = certify(b.problem, G, Pp, state_scaling=b.sd.t)
            P_phys.append(Pp)
            proved.append(bool(full.proved))
            bpts.append(full.bound)
    bpts = np.array(bpts, dtype=float)
    return MultiModelResult(G=G, J=float(np.sum(c * J_points)), J_points=J_points,
                            bound=float(np.sum(c * bpts)) if bpts.size else np.inf,
                            bound_points=bpts, certificates=P_phys, proved=proved,
                            status=status, message=message, nit=nit,
                            time=clock() - t0, history=pd.DataFrame(rows))
