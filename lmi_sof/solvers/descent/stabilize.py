"""A first stabilising static gain: shift continuation, then spectral-abscissa minimisation.

:func:`stabilize` looks for an admissible gain ``Ĝ`` (structure mask and finite-cost
condition respected: it works on the free parameters ``θ`` of the affine gain set)
with ``α(θ) = max Re λ(A - B G(θ) C) < 0``:

1. the start gain (zero, or the given ``theta0``) if it already stabilises;
2. the shift homotopy of :func:`~lmi_sof.solvers.descent.continuation.find_stabilizing_gain`
   (smooth, cheap, and its answer is a good Newton start);
3. when that stalls, direct minimisation of the spectral abscissa ``α(θ)``. ``α`` is
   nonsmooth (not differentiable where the rightmost eigenvalue is multiple) and
   nonconvex, but differentiable almost everywhere with the gradient
   ``∂α/∂G = -Re(B' conj(u) (C v)') / (u^H v)`` from the right and left
   eigenvectors ``v, u`` of the rightmost eigenvalue. BFGS with a weak Wolfe line
   search works well on such functions (Lewis & Overton, *Nonsmooth optimization via
   quasi-Newton methods*, Math. Programming 2013; it is the first phase of HIFOO,
   Burke, Henrion, Lewis & Overton 2006). Runs start from the continuation's last
   gain, from the start gain and from seeded random gains, each followed by gradient
   sampling (Burke, Lewis & Overton 2005) when BFGS stalls above 0, until one reaches
   ``α < 0`` with a margin or the budget is spent; the lowest ``α`` found is reported
   when none is negative.

A BFGS run stops when ``α <= -margin`` with ``margin = 1e-3 ρ(A)`` (``ρ`` the spectral
radius, a coordinate-invariant scale in the plant's time units), or when it stalls; a
stall with ``α < 0`` still counts as success (a small margin), since the cost
minimisation that follows moves away from the boundary anyway.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import eig

from ...result import Status
from ..frame import clock
from .continuation import find_stabilizing_gain

__all__ = ["StabilizationResult", "stabilize", "abscissa_and_gradient", "fixed_unstable_modes"]


@dataclass
class StabilizationResult:
    """Outcome of :func:`stabilize`.

    Attributes
    ----------
    G : (m, p) ndarray
        Best admissible physical gain found (stabilising when ``success``).
    theta : ndarray
        Its free parameters.
    abscissa : float
        Spectral abscissa of the closed loop at ``G`` (the lowest reached).
    success : bool
        ``abscissa < 0``.
    status : Status
        ``converged``, ``no_stabilizing_gain`` or ``time_limit``.
    message : str
    method : str
        What produced ``G``: ``"start"``, ``"shift continuation"`` or
        ``"abscissa-bfgs"`` (with the start it ran from in ``message``).
    nit : int
        Continuation Newton iterations plus BFGS iterations.
    time : float
        Seconds.
    runs : list of dict
        One record per abscissa-minimisation run (start, iterations, final abscissa).
    continuation_stages : list of dict
    fixed_modes : list of complex
        Eigenvalues with ``Re >= 0`` that no admissible gain moves (when none stabilises).
    """

    G: np.ndarray
    theta: np.ndarray
    abscissa: float
    success: bool
    status: Status
    message: str
    method: str
    nit: int = 0
    time: float = 0.0
    runs: list = field(default_factory=list)
    continuation_stages: list = field(default_factory=list)
    fixed_modes: list = field(default_factory=list)


def abscissa_and_gradient(problem, theta: np.ndarray) -> tuple[float, np.ndarray]:
    """``α(θ)`` and its gradient in ``θ`` (``(inf, nan)`` where the loop is ill posed).

    The gradient is that of the rightmost eigenvalue (either member of a complex
    pair gives the same real-part gradient); where that eigenvalue is multiple ``α``
    is not differentiable and this is one element of its Clarke subdifferential's
    neighbourhood, which is what the BFGS of Lewis & Overton needs.
    """
    param = problem.parametrization
    G_hat = param.gain(theta)
    try:
        G = problem.transformed_gain(G_hat)
    except Exception:  # noqa: BLE001 - I + Ĝ Dyu singular: no loop
        return np.inf, np.full(param.size, np.nan)
    Acl = problem.A - problem.B @ G @ problem.C
    if not np.all(np.isfinite(Acl)):
        return np.inf, np.full(param.size, np.nan)
    lam, ul, vr = eig(Acl, left=True, right=True, check_finite=False)
    i = int(np.argmax(lam.real))
    u, v = ul[:, i], vr[:, i]
    uv = np.vdot(u, v)
    if abs(uv) < 1e-300:
        return float(lam[i].real), np.full(param.size, np.nan)
    gG = -np.real(np.outer(problem.B.T @ np.conj(u), problem.C @ v) / uv)
    if problem.has_dyu:
        T = np.linalg.inv(np.eye(problem.m) + G_hat @ problem.Dyu)
        U = np.eye(problem.p) - problem.Dyu @ G
        gG = T.T @ gG @ U.T
    return float(lam[i].real), param.N.T @ gG.ravel()


def _weak_wolfe(f, x, fx, gx, d, *, c1=1e-4, c2=0.9, max_steps=40):
    """Weak Wolfe bracketing (bisection / doubling) line search for nonsmooth ``f``."""
    slope = float(gx @ d)
    lo, hi, t = 0.0, np.inf, 1.0
    best = (fx, x, gx, 0.0)
    for _ in range(max_steps):
        xt = x + t * d
        ft, gt = f(xt)
        if np.isfinite(ft) and ft < best[0]:
            best = (ft, xt, gt, t)
        if not np.isfinite(ft) or not np.all(np.isfinite(gt)) or ft > fx + c1 * t * slope:
            hi = t
        elif float(gt @ d) < c2 * slope:
            lo = t
        else:
            return ft, xt, gt, t, True
        t = 0.5 * (lo + hi) if np.isfinite(hi) else 2.0 * lo
    return best[0], best[1], best[2], best[3], False


def _bfgs_abscissa(problem, theta0, *, target, maxiter, deadline):
    """Minimise ``α`` from ``theta0`` until ``α <= target``; returns (theta, α, nit, why)."""
    def f(th):
        return abscissa_and_gradient(problem, th)

    x = np.asarray(theta0, float).copy()
    fx, gx = f(x)
    if not np.isfinite(fx) or not np.all(np.isfinite(gx)):
        return x, fx, 0, "ill-posed start"
    k = x.size
    H = np.eye(k)
    gn = float(np.linalg.norm(gx))
    if gn == 0.0:
        return x, fx, 0, "zero gradient at the start"
    # first step: the linear model's step to α = 0 (units of θ), at least a unit-free 1e-3
    H *= max(abs(fx), 1e-3 * max(1.0, float(np.linalg.norm(x))) * gn) / gn**2
    it = 0
    why = f"{maxiter} iterations"
    fails = 0
    while it < maxiter:
        it += 1
        if fx <= target:
            why = "target margin reached"
            break
        if deadline is not None and clock() > deadline:
            why = "time limit"
            break
        with np.errstate(all="ignore"):
            d = -H @ gx
            if not float(gx @ d) < 0 or not np.all(np.isfinite(d)):
                gg = float(gx @ gx)
                c = max(abs(fx), 1e-300) / gg if gg > 0 else np.inf
                H = np.eye(k) * (c if np.isfinite(c) and c > 0 else 1.0)
                d = -H @ gx
        if not np.all(np.isfinite(d)) or not float(gx @ d) < 0:
            why = "no descent direction (gradient numerically zero)"
            break
        fn, xn, gnew, t, ok = _weak_wolfe(f, x, fx, gx, d)
        if t == 0.0:
            fails += 1
            if fails >= 2:
                why = "line search found no decrease"
                break
            H = np.eye(k) * max(float(np.trace(H)) / k, 1e-300)
            continue
        fails = 0
        s, y = xn - x, gnew - gx
        sy = float(s @ y)
        if ok and sy > 0:
            rho = 1.0 / sy
            Vm = np.eye(k) - rho * np.outer(s, y)
            H = Vm @ H @ Vm.T + rho * np.outer(s, s)
        if abs(fn - fx) <= 1e-14 * max(abs(fx), 1e-300) and np.linalg.norm(s) <= 1e-14 * (
                1.0 + np.linalg.norm(x)):
            x, fx, gx = xn, fn, gnew
            why = "no progress"
            break
        x, fx, gx = xn, fn, gnew
    return x, fx, it, why


def _min_norm_hull(Gm: np.ndarray) -> np.ndarray:
    """Minimum-norm element of the convex hull of the rows of ``Gm`` (small QP, SLSQP)."""
    from scipy.optimize import minimize

    k = Gm.shape[0]
    Q = Gm @ Gm.T
    res = minimize(lambda w: float(w @ Q @ w), np.full(k, 1.0 / k),
                   jac=lambda w: 2.0 * Q @ w, bounds=[(0.0, 1.0)] * k,
                   constraints=[{"type": "eq", "fun": lambda w: np.sum(w) - 1.0,
                                 "jac": lambda w: np.ones_like(w)}],
                   method="SLSQP", options={"maxiter": 200, "ftol": 1e-14})
    w = np.clip(res.x, 0.0, None)
    w = w / w.sum() if w.sum() > 0 else np.full(k, 1.0 / k)
    return w @ Gm


def _gradient_sampling(problem, theta0, *, target, maxiter, deadline, rng):
    """Gradient sampling (Burke, Lewis & Overton 2005) on ``α`` from ``theta0``.

    At radius ``ε`` the gradients at ``k + 1`` points sampled in the ``ε``-ball approximate
    the Clarke ``ε``-subdifferential; minus its minimum-norm element is a descent direction
    even where ``α`` is nonsmooth (several rightmost eigenvalues), which is where BFGS stalls.
    ``ε`` starts at a tenth of ``||θ||`` (the gain's own scale) and shrinks tenfold whenever
    that element is shorter than ``1e-6`` of the first one seen.
    """
    x = np.asarray(theta0, float).copy()
    fx, gx = abscissa_and_gradient(problem, x)
    k = x.size
    eps = 0.1 * max(float(np.linalg.norm(x)), 1e-8)
    g_ref = None
    it = 0
    while it < maxiter and fx > target and eps > 1e-10 * max(float(np.linalg.norm(x)), 1.0):
        it += 1
        if deadline is not None and clock() > deadline:
            break
        grads = [gx]
        for _ in range(k + 1):
            u = rng.standard_normal(k)
            u *= eps * rng.uniform() ** (1.0 / k) / np.linalg.norm(u)
            _, g = abscissa_and_gradient(problem, x + u)
            if np.all(np.isfinite(g)):
                grads.append(g)
        gstar = _min_norm_hull(np.array(grads))
        gn = float(np.linalg.norm(gstar))
        g_ref = gn if g_ref is None else g_ref
        if gn <= 1e-6 * g_ref:
            eps *= 0.1
            continue
        d = -gstar / gn
        t = eps
        moved = False
        for _ in range(30):
            ft, gt = abscissa_and_gradient(problem, x + t * d)
            if np.isfinite(ft) and ft < fx - 1e-8 * t * gn:
                x, fx, gx = x + t * d, ft, gt
                moved = True
                break
            t *= 0.5
        if not moved:
            eps *= 0.1
    return x, fx, it


def stabilize(problem, *, time_limit: float | None = None, seed: int = 0,
              theta0: np.ndarray | None = None, max_runs: int = 8,
              maxiter: int = 300, use_continuation: bool = True) -> StabilizationResult:
    """Find an admissible stabilising static gain ``u = -Ĝ y``, or the best abscissa.

    Parameters
    ----------
    problem : SOFProblem
    time_limit : float, optional
        Seconds for the whole search (``None``: no limit, the run count bounds it).
    seed : int
        Seed of the random starts (the result is reproducible for a given seed).
    theta0 : ndarray, optional
        Free parameters of a start gain (default: the zero / particular gain).
    max_runs : int
        Abscissa-minimisation runs at most (continuation start, given start, then random).
    maxiter : int
        BFGS iterations per run.
    use_continuation : bool
        Try the shift homotopy before minimising the abscissa.

    Returns
    -------
    StabilizationResult
    """
    t0 = clock()
    deadline = None if time_limit is None else t0 + time_limit
    param = problem.parametrization
    k = param.size
    start = np.zeros(k) if theta0 is None else np.asarray(theta0, float).copy()
    a_start, _ = abscissa_and_gradient(problem, start)

    def done(theta, alpha, status, message, method, nit=0, runs=(), stages=()):
        return StabilizationResult(G=param.gain(theta), theta=theta, abscissa=float(alpha),
                                   success=bool(alpha < 0), status=status, message=message,
                                   method=method, nit=nit, time=clock() - t0,
                                   runs=list(runs), continuation_stages=list(stages))

    if a_start < 0:
        return done(start, a_start, Status.CONVERGED, "the start gain stabilises", "start")
    if k == 0:
        return done(start, a_start, Status.NO_STABILIZING_GAIN,
                    "the finite-cost condition D11 - D12 G D21 = 0 fixes the gain completely, "
                    f"and that gain does not stabilise (abscissa {a_start:.4g})", "start")
    best_theta, best_alpha = start, a_start
    nit, stages = 0, []
    starts: list[tuple[str, np.ndarray]] = []
    if use_continuation:
        left = None if deadline is None else 0.5 * (deadline - clock())
        init = find_stabilizing_gain(problem, start, time_limit=left)
        nit += init.nit
        stages = init.stages
        a_c, _ = abscissa_and_gradient(problem, init.theta)
        if init.success and a_c < 0:
            return done(init.theta, a_c, Status.CONVERGED, init.message, "shift continuation",
                        nit, (), stages)
        if a_c < best_alpha:
            best_theta, best_alpha = init.theta, a_c
        starts.append(("continuation", init.theta))
    starts.append(("start gain", start))
    rho = float(np.max(np.abs(np.linalg.eigvals(problem.A))))
    margin = 1e-3 * rho if rho > 0 else 1e-3
    rng = np.random.default_rng(seed)
    # random starts around the best point so far, at the scale of the gains seen
    scale = max(float(np.linalg.norm(best_theta)), float(np.linalg.norm(start))) / np.sqrt(k)
    runs = []
    for r in range(max_runs):
        if deadline is not None and clock() > deadline:
            break
        if r < len(starts):
            label, th0 = starts[r]
        else:
            s = scale if scale > 0 else 1.0
            label = f"random {r - len(starts)}"
            th0 = best_theta + s * rng.standard_normal(k) * 10.0 ** rng.uniform(-1, 1)
        # near a defective eigenvalue the abscissa gradient is huge (it is infinite at the
        # defective point): its norm may overflow, which the searches treat as no progress
        # -- information, not a warning for the user (nor an error under python -W error)
        with np.errstate(over="ignore", invalid="ignore"):
            th, alpha, it, why = _bfgs_abscissa(problem, th0, target=-margin,
                                                maxiter=maxiter, deadline=deadline)
        if np.isfinite(alpha) and alpha >= 0:
            # BFGS stalled at a nonsmooth point: gradient sampling from there
            with np.errstate(over="ignore", invalid="ignore"):
                th_gs, a_gs, it_gs = _gradient_sampling(problem, th, target=-margin,
                                                        maxiter=maxiter // 3,
                                                        deadline=deadline, rng=rng)
            if a_gs < alpha:
                th, alpha, why = th_gs, a_gs, f"{why}, then gradient sampling"
            it += it_gs
        nit += it
        runs.append({"start": label, "iterations": it, "abscissa": alpha, "stop": why})
        if np.isfinite(alpha) and alpha < best_alpha:
            best_theta, best_alpha = th, alpha
        if best_alpha < 0:
            return done(best_theta, best_alpha, Status.CONVERGED,
                        f"abscissa {best_alpha:.4g} < 0 by BFGS on the spectral abscissa from "
                        f"the {label} ({it} iterations, {why})", "abscissa-bfgs", nit, runs,
                        stages)
    status = (Status.TIME_LIMIT if deadline is not None and clock() > deadline
              else Status.NO_STABILIZING_GAIN)
    fixed = fixed_unstable_modes(problem, rng=rng)
    why = ("the plant may not be stabilisable by static output feedback" if not fixed else
           "no static gain stabilises: closed-loop eigenvalue(s) "
           + ", ".join(f"{lam:.4g}" for lam in fixed)
           + " with Re >= 0 are the same for every admissible gain (fixed modes)")
    res = done(best_theta, best_alpha, status,
               f"no stabilising gain found: the lowest spectral abscissa reached is "
               f"{best_alpha:.4g} over {len(runs)} abscissa-minimisation runs ({why})",
               "abscissa-bfgs", nit, runs, stages)
    res.fixed_modes = fixed
    return res


def fixed_unstable_modes(problem, *, rng=None, trials: int = 3) -> list:
    """Eigenvalues with ``Re >= 0`` shared by ``A - B G C`` at random admissible gains.

    A mode uncontrollable from ``u`` or unobservable from ``y`` (or pinned by the gain
    structure) is an eigenvalue of the closed loop for every gain; if such a mode has
    ``Re >= 0`` nothing stabilises. Shared means equal to ``1e-6`` relative at ``trials``
    independent random gains (a necessary test, exact for such modes up to rounding).
    """
    rng = np.random.default_rng(0) if rng is None else rng
    param = problem.parametrization
    sets = []
    for _ in range(trials):
        th = 3.0 * rng.standard_normal(param.size)
        try:
            sets.append(np.linalg.eigvals(problem.closed_loop_matrix(param.gain(th))))
        except Exception:  # noqa: BLE001 - an ill-posed draw: skip it
            continue
    if len(sets) < 2:
        return []
    out = []
    for lam in sets[0]:
        if lam.real >= 0 and all(np.min(np.abs(s - lam)) <= 1e-6 * max(1.0, abs(lam))
                                 for s in sets[1:]):
            out.append(complex(lam))
    return out
