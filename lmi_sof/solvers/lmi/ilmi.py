"""Iterative LMI (ILMI) SOF design: state-feedback initialisation, then convex–concave steps.

Method ``"ilmi"`` (see ``notes/ilmi.md`` §0, §5):

* **Phase 0** — LQR/H2 state feedback from the Riccati equation
  (:func:`lmi_sof.bounds.lqr_solution`): ``K_lqr``, ``X_lqr`` and the lower bound ``J_lqr``.
* **Phase 1** — one S-variable SDP (Peaucelle–Arzelier type, §3e-3) with
  ``K_ref = K_lqr`` fixed; ``G1 = S^-1 L`` with a certified bound. If it fails, the
  Cao–Lam–Sun α-ILMI from ``X_lqr`` in LQ form (bisection on α, §3a).
* **Phase 2** — the convex–concave (linearised Riccati) step

  ``min tr(B1'P B1)  s.t.  [[Φ_X(P), Ψ(P,G)'], [Ψ(P,G), -R]] <= -εI,  P >= εI``

  with ``X <- P`` after each step. ``Φ_X`` majorises the concave term of the
  Riccati form, so every feasible ``(P, G)`` certifies ``J(G) <= tr(P W3(G))`` and
  the bound never increases. With noise in the measurement (``D21 != 0``) the
  objective is ``tr Z`` with ``[[Z, (X B_cl)'], [X B_cl, 2X - P]] >= 0`` (the
  tangent inequality ``P^-1 >= 2X^-1 - X^-1 P X^-1`` after a congruence with ``X``),
  again an upper bound tight at ``P = X``.

A Clarabel answer that is not ``optimal`` is retried once with
:data:`~lmi_sof.solvers.lmi.lmi_blocks.CLARABEL_RETRY_SETTINGS` (more static
regularisation, no presolve, more iterations; both attempts are history rows and
count as SDPs). A failed phase-2 step keeps the best certified point and
re-linearises there with a larger inflation; ``solver_error`` only after
``MAX_PHASE2_FAILURES`` failures in a row.

Every SDP answer is re-checked in numpy (:mod:`lmi_sof.solvers.lmi.certify`); a
failed check ends the run with status ``uncertified`` and the size of the
violation. Structure masks are linear constraints on ``G`` (the gain is an affine
function of its free parameters); with ``Dyu != 0`` the LMIs are in the
transformed gain, where a mask on the physical gain is not linear: such problems
get status ``unsupported``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import cvxpy as cp
import numpy as np
from scipy.linalg import solve_continuous_are

from ...bounds import lqr_solution
from ...cost import CostModel, cost
from ...errors import OptionError, ShapeError
from ...result import SOFResult, Status, make_result
from .. import register
from .certify import DEFAULT_RTOL, Certificate, certify
from .lmi_blocks import (
    CLARABEL_RETRY_SETTINGS,
    SDP,
    ScaledData,
    SDPOutcome,
    linearisation,
    riccati_lmi,
    riccati_margin,
    scale_problem,
    solver_settings,
    sym,
)

__all__ = ["ilmi", "Context", "Iterate", "initialise", "start_run", "finish", "STATIONARITY_TOL"]

#: A run whose bound stopped decreasing is reported ``converged`` only if the limit
#: is (nearly) a local minimum of the true cost: the Hessian is positive definite and
#: a Newton step would lower ``J`` by at most ``STATIONARITY_TOL`` (relative,
#: ``g'H^-1 g / 2J``); otherwise ``stalled``.
STATIONARITY_TOL = 1e-5

#: Phase 2 stops with ``solver_error`` after this many failed SDP steps in a row
#: (each failure restarts from the best certified point, see :func:`_phase2`).
MAX_PHASE2_FAILURES = 3

#: After the ``j``-th consecutive phase-2 failure the linearisation point is the
#: Lyapunov matrix of the best gain inflated by ``δ = 10 margin RELINEARISE_FACTOR^j``.
RELINEARISE_FACTOR = 100.0

#: When the accelerated phase 2 stalls at a non-stationary point, the Riccati margin
#: is divided by MARGIN_REDUCTION, at most MAX_MARGIN_REDUCTIONS times.
MARGIN_REDUCTION = 10.0
MAX_MARGIN_REDUCTIONS = 3


def predicted_decrease(problem, G_hat: np.ndarray) -> float:
    """Relative decrease ``g'H^-1 g / (2J)`` a Newton step on the true cost would give.

    ``inf`` if the Hessian is not positive definite (and the gradient is nonzero).
    """
    model = CostModel(problem)
    pt = model.point(G_hat)
    jac = model.grad(pt)
    H = model.hess(pt)
    lam = np.linalg.eigvalsh(0.5 * (H + H.T)) if H.size else np.zeros(0)
    if lam.size and lam[0] > 0:
        return float(jac @ np.linalg.solve(H, jac)) / (2.0 * max(abs(pt.J), 1e-300))
    return np.inf if np.linalg.norm(jac) > 0 else 0.0


# --------------------------------------------------------------------------- run state
@dataclass
class Iterate:
    """A certified point: scaled gain/Lyapunov matrix and their physical meaning."""

    Gs: np.ndarray
    Ps: np.ndarray
    G_hat: np.ndarray
    bound: float
    J: float
    cert: Certificate | None = None


@dataclass
class Context:
    """Options, counters and the history of one run (shared by ``ilmi`` and ``ilmi-vk``)."""

    problem: object
    method: str
    max_sdp: int
    tol: float
    patience: int
    time_limit: float | None
    solver: str
    settings: dict
    margin: float
    cert_rtol: float
    verbose: bool
    t0: float = field(default_factory=time.perf_counter)
    history: list = field(default_factory=list)
    nsdp: int = 0
    n_violations: int = 0
    max_violation: float = 0.0
    max_violation_any: float = 0.0
    best: Iterate | None = None
    info: dict = field(default_factory=dict)
    #: the user's ``solver_options`` (a retry never overrides them)
    user_options: dict = field(default_factory=dict)
    #: phase-2 margin reductions so far (the Riccati margin is ``margin / 10^level``)
    margin_level: int = 0

    @property
    def certified_solver(self) -> bool:
        """Only Clarabel answers count as certificates (SCS is flagged uncertified)."""
        return self.solver == "CLARABEL"

    def elapsed(self) -> float:
        """Seconds since the start of the run."""
        return time.perf_counter() - self.t0

    def time_left(self) -> float | None:
        """Remaining time budget (``None``: unlimited)."""
        if self.time_limit is None:
            return None
        return self.time_limit - self.elapsed()

    def out_of_time(self) -> bool:
        """Whether the time budget is used up."""
        left = self.time_left()
        return left is not None and left <= 0

    def out_of_sdps(self) -> bool:
        """Whether the SDP cap is reached."""
        return self.nsdp >= self.max_sdp

    def run_sdp(self, sdp: SDP, *, phase: str | None = None,
                retry_on: tuple[str, ...] | None = None) -> SDPOutcome:
        """Solve one SDP and count it; retry a failure once with :data:`CLARABEL_RETRY_SETTINGS`.

        ``phase``: history label; with it, a Clarabel answer that is not ``optimal``
        (or, with ``retry_on``, whose status is in ``retry_on``) is recorded as a
        failed attempt and the SDP re-solved once with more regularisation (a second
        counted SDP). Of the two answers the better one (:attr:`SDPOutcome.rank`) is
        kept; its ``retry`` field says what happened.
        """
        out = sdp.solve(time_left=self.time_left())
        self.nsdp += 1
        want = out.status != "optimal" if retry_on is None else out.status in retry_on
        if (phase is None or not want or not self.certified_solver or self.out_of_time()
                or self.out_of_sdps()):
            return out
        saved = ({v: v.value for v in sdp.problem.variables()} if out.solved else None)
        self.record(phase=phase, out=out, cert=None, accepted=False,
                    retry="failed; retried with more regularisation")
        self.info["sdp_retries"] = self.info.get("sdp_retries", 0) + 1
        retry = {k: v for k, v in CLARABEL_RETRY_SETTINGS.items() if k not in self.user_options}
        out2 = sdp.solve(time_left=self.time_left(), overrides=retry)
        self.nsdp += 1
        if out2.rank >= out.rank:
            if out2.solved:
                self.info["sdp_retries_solved"] = self.info.get("sdp_retries_solved", 0) + 1
            return replace(out2, retry=f"retry ({out.status} -> {out2.status})")
        for v, val in (saved or {}).items():  # the first answer was better: restore it
            v.value = val
        return replace(out, retry=f"retry worse ({out2.status}); first answer kept")

    def record(self, *, phase: str, out: SDPOutcome | None, cert: Certificate | None,
               accepted: bool, **extra) -> None:
        """Append one history row (``bound``/``J`` are those of the best certified point)."""
        best = self.best
        row = {
            "phase": phase,
            "nsdp": self.nsdp,
            "bound": best.bound if best is not None else np.nan,
            "J": best.J if best is not None else np.inf,
            "sdp_bound": cert.bound if cert is not None else np.nan,
            "sdp_J": cert.J if cert is not None else np.nan,
            "step_bound": cert.bound if cert is not None else np.nan,
            "step_J": cert.J if cert is not None else np.nan,
            "violation": cert.violation if cert is not None else np.nan,
            "accepted": accepted,
            "sdp_time": out.time if out is not None else 0.0,
            "solver_time": out.solve_time if out is not None else None,
            "solver_status": out.status if out is not None else "none",
            "solver_iterations": out.iterations if out is not None else 0,
            "time": self.elapsed(),
            "retry": out.retry if out is not None else None,
            "margin_level": self.margin_level,
        }
        row.update(extra)
        self.history.append(row)
        if self.verbose:
            print(f"[{self.method}] {phase:>7s} sdp {self.nsdp:4d}  bound {row['bound']:.10g}  "
                  f"J {row['J']:.10g}  cand {row['sdp_bound']:.6g}  {row['solver_status']}  "
                  f"{row['sdp_time']:.3f}s")

    def check(self, sd: ScaledData, Gs: np.ndarray, Ps: np.ndarray, *,
              claimed: bool = True) -> Certificate:
        """Numpy certificate of a scaled answer; counted as a violation when ``claimed``.

        ``claimed=False``: the solver flagged the answer inaccurate, so it never
        claimed to be a certificate; a failed check only rejects it.
        """
        cert = certify(self.problem, sd.physical(Gs), sd.P_physical(Ps), rtol=self.cert_rtol)
        if np.isfinite(cert.violation):
            self.max_violation_any = max(self.max_violation_any, cert.violation)
        if not cert.ok and claimed:
            v = cert.violation if np.isfinite(cert.violation) else np.inf
            self.n_violations += 1
            self.max_violation = max(self.max_violation, v)
        return cert

    def acceptable(self, cert: Certificate) -> bool:
        """A certified answer (Clarabel), or at least a stabilising one (SCS, uncertified)."""
        if self.certified_solver:
            return cert.ok
        return bool(np.isfinite(cert.J) and cert.P_min_eig > 0)

    def offer(self, sd: ScaledData, Gs: np.ndarray, Ps: np.ndarray, cert: Certificate) -> bool:
        """Make ``(Gs, Ps)`` the best point if its bound is lower; return whether it was."""
        if self.best is None or cert.bound <= self.best.bound:
            self.best = Iterate(Gs=Gs, Ps=Ps, G_hat=sd.physical(Gs), bound=cert.bound,
                                J=cert.J, cert=cert)
            return True
        return False

    def converged(self, phase: str) -> bool:
        """Relative bound decrease over the last ``patience`` steps of ``phase`` below ``tol``."""
        # only completed steps count (not failed attempts, retries or restarts)
        b = [h["bound"] for h in self.history
             if h["phase"] == phase and h.get("step") is not None
             and h.get("margin_level", 0) == self.margin_level]
        if len(b) <= self.patience:
            return False
        old, new = b[-1 - self.patience], b[-1]
        return bool(old - new <= self.tol * abs(new))


def _theta_value(theta, k: int) -> np.ndarray:
    return np.zeros(0) if k == 0 else np.asarray(theta.value, dtype=float).ravel()


# --------------------------------------------------------------------------- phase 1: SV
class SVStep:
    """Phase-1 S-variable SDP in ``(P, S, L)`` with the reference state feedback as a parameter.

    ``[[A_f'P + P A_f, C_f', PB + Σ'], [C_f, -I, F_u], [B'P + Σ, F_u', -(S + S')]] <= -εI``,
    ``Σ = S K_ref - L C``, ``A_f = A - B K_ref``, ``C_f = F_x - F_u K_ref``, ``G = S^-1 L``.
    The congruence with ``[I 0; 0 I; Δ 0]``, ``Δ = K_ref - G C``, gives
    ``[[A_cl'P + P A_cl, C_cl'], [C_cl, -I]] < 0``, i.e. ``J(G) <= tr(P W3(G))``.
    ``S`` is diagonal for a zero pattern (so ``S^-1 L`` keeps it) and ``s I`` for a
    general affine gain set (then ``L = s G`` stays affine in ``(s, θ)``).
    """

    def __init__(self, sd: ScaledData, *, margin: float, solver: str, settings: dict):
        n, m, k = sd.n, sd.m, sd.k
        r = sd.Fx.shape[0]
        self.sd = sd
        self.P = P = cp.Variable((n, n), symmetric=True)
        self.Kref = cp.Parameter((m, sd.n))
        if sd.structure == "full":
            self.S = S = cp.Variable((m, m))
            self.s = None
        elif sd.structure == "mask":
            self.s = cp.Variable(m)
            S = cp.diag(self.s)
        else:
            self.s = cp.Variable()
            S = self.s * np.eye(m)
        self.S_expr = S
        self.theta = cp.Variable(k)
        Lvec = sd.Mmap @ self.theta
        if sd.structure == "affine":
            Lvec = Lvec + self.s * sd.cmap
        L = cp.reshape(Lvec, (m, sd.p), order="C")
        Af = sd.A - sd.B @ self.Kref
        Cf = sd.Fx - sd.Fu @ self.Kref
        Sig = S @ self.Kref - L @ sd.C
        PAf = P @ Af
        M = cp.bmat([
            [PAf + PAf.T, Cf.T, P @ sd.B + Sig.T],
            [Cf, -np.eye(r), sd.Fu],
            [sd.B.T @ P + Sig, sd.Fu.T, -(S + S.T)],
        ])
        cons = [sym(M) << -margin * np.eye(n + r + m), P >> margin * np.eye(n)]
        obj = cp.Minimize(cp.trace(sd.B1.T @ P @ sd.B1))
        self.sdp = SDP(cp.Problem(obj, cons), solver=solver, settings=settings, name="SV")

    def gain(self) -> np.ndarray:
        """``G~ = S^-1 L`` from the current solution."""
        sd = self.sd
        Sv = np.asarray(self.S_expr.value, dtype=float).reshape(sd.m, sd.m)
        Lvec = sd.Mmap @ _theta_value(self.theta, sd.k)
        if sd.structure == "affine":
            Lvec = Lvec + float(self.s.value) * sd.cmap
        L = Lvec.reshape(sd.m, sd.p)
        Gs = np.linalg.solve(Sv, L)
        # back onto the admissible set exactly (S^-1 L is in it up to rounding)
        return sd.gain_of(sd.theta_of(Gs))


# --------------------------------------------------------------------------- Riccati steps
class RiccatiStep:
    """The linearised Riccati-form SDP, parameters ``F, H`` (and ``X``) at the point ``X``.

    ``mode="ccp"``: phase 2, objective the H2 bound. ``mode="cao"``: Cao–Lam–Sun α-step,
    ``-αP`` in the (1,1) block (α a parameter) and objective ``tr P`` (the trace step).
    """

    def __init__(self, sd: ScaledData, *, margin: float, solver: str, settings: dict,
                 mode: str = "ccp"):
        n, m, k = sd.n, sd.m, sd.k
        self.sd, self.mode = sd, mode
        self.P = P = cp.Variable((n, n), symmetric=True)
        self.theta = cp.Variable(k)
        Gs = sd.gain_expr(self.theta)
        self.F = cp.Parameter((n, m))
        self.H = cp.Parameter((n, n), symmetric=True)
        self.alpha = cp.Parameter() if mode == "cao" else None
        self.margin = margin
        # margin relative to the LMI data at X (a parameter: re-set with X, still DPP)
        self.eps = cp.Parameter(nonneg=True)
        M = riccati_lmi(sd, P, Gs, self.F, self.H, shift=self.alpha)
        cons = [M << -self.eps * riccati_margin(sd, 1.0), P >> margin * np.eye(n)]
        self.X = None
        if mode == "cao":
            obj = cp.trace(P)
        elif sd.has_d21:
            q = sd.B1.shape[1]
            self.X = cp.Parameter((n, n), symmetric=True)
            Z = cp.Variable((q, q), symmetric=True)
            XBcl = self.X @ (sd.B1 - sd.B @ Gs @ sd.D21)
            cons.append(sym(cp.bmat([[Z, XBcl.T], [XBcl, 2 * self.X - P]])) >> 0)
            obj = cp.trace(Z)
        else:
            obj = cp.trace(sd.B1.T @ P @ sd.B1)
        self.sdp = SDP(cp.Problem(cp.Minimize(obj), cons), solver=solver, settings=settings,
                       name=mode.upper())

    def set_point(self, X: np.ndarray, alpha: float | None = None) -> None:
        """Linearise at ``X`` (scaled)."""
        F, H = linearisation(self.sd, X)
        self.eps.value = self.margin * self.sd.lmi_scale(X)
        self.F.value = F
        self.H.value = H
        if self.X is not None:
            self.X.value = 0.5 * (X + X.T)
        if self.alpha is not None:
            self.alpha.value = 0.0 if alpha is None else float(alpha)

    def solution(self) -> tuple[np.ndarray, np.ndarray]:
        """``(G~, P~)`` of the current solution."""
        Ps = np.asarray(self.P.value, dtype=float)
        return self.sd.gain_of(_theta_value(self.theta, self.sd.k)), 0.5 * (Ps + Ps.T)


# --------------------------------------------------------------------------- phase 0/1
@dataclass
class Start:
    """Outcome of the initialisation: a certified point or the reason why there is none."""

    X: np.ndarray | None
    status: Status | None
    message: str
    phase1: str


def _cao(ctx: Context, sd: ScaledData, X0: np.ndarray, *, max_outer: int,
         bisect_tol: float = 1e-3, real: ScaledData | None = None) -> Start:
    """Cao–Lam–Sun α-ILMI in LQ form from ``X0`` (bisection on α, trace step at the best α).

    ``real``: ``sd`` is the stabilisation surrogate of ``real``; a gain found is then
    certified for the real problem by its Lyapunov matrix.
    """
    label = "cao" if real is None else "cao-surr"
    step = RiccatiStep(sd, margin=ctx.margin, solver=ctx.solver, settings=ctx.settings,
                       mode="cao")
    ctx.info["cao_alpha"] = []
    X = X0
    abscissa = float(np.max(np.linalg.eigvals(sd.A).real))

    def trial(alpha: float):
        step.set_point(X, alpha)
        out = ctx.run_sdp(step.sdp, phase=label,
                          retry_on=("solver_error", "optimal_inaccurate", "infeasible_inaccurate"))
        if not out.solved:
            ctx.record(phase=label, out=out, cert=None, accepted=False, alpha=alpha)
            return out, None, None, None
        Gs, Ps = step.solution()
        cert = ctx.check(sd, Gs, Ps) if alpha <= 0 and real is None else None
        accepted = cert is not None and ctx.acceptable(cert)
        if accepted:
            ctx.offer(sd, Gs, Ps, cert)
        ctx.record(phase=label, out=out, cert=cert, accepted=accepted, alpha=alpha)
        return out, Gs, Ps, cert

    for outer in range(max_outer):
        # α = 0 feasible  <=>  a stabilising G with a Riccati certificate at this X
        if ctx.out_of_time() or ctx.out_of_sdps():
            break
        out, Gs, Ps, cert = trial(0.0)
        if real is not None and Gs is not None:
            st = _start_from_gain(ctx, real, Gs, "cao-surrogate", "the surrogate α-ILMI gain")
            if st.status is None:
                st.message = f"Cao α-ILMI on the surrogate: stabilising after {outer + 1} outer " \
                             "iteration(s)"
                return st
        if Gs is not None and cert is not None and ctx.acceptable(cert):
            return Start(Ps, None, f"Cao α-ILMI: stabilising after {outer + 1} outer "
                                   "iteration(s)", "cao")
        lo, hi, P_hi = 0.0, max(1.0, 2.0 * abscissa + 1.0), None
        for _ in range(30):  # find a feasible α
            if ctx.out_of_time() or ctx.out_of_sdps():
                break
            out, Gs, Ps, _ = trial(hi)
            if Gs is not None:
                P_hi = Ps
                break
            lo, hi = hi, 2.0 * hi
        if P_hi is None:
            break
        while hi - lo > bisect_tol * max(1.0, abs(hi)):
            if ctx.out_of_time() or ctx.out_of_sdps():
                break
            mid = 0.5 * (lo + hi)
            out, Gs, Ps, _ = trial(mid)
            if Gs is not None:
                hi, P_hi = mid, Ps
            else:
                lo = mid
        ctx.info["cao_alpha"].append(hi)
        move = np.linalg.norm((X - P_hi) @ sd.B) / max(np.linalg.norm(X @ sd.B), 1e-300)
        X = P_hi
        if move < 1e-6:  # X stopped moving with α* > 0: the method cannot decide
            return Start(None, Status.NO_STABILIZING_GAIN,
                         f"Cao α-ILMI stalled at α* = {hi:.4g} > 0 (X no longer moves): no "
                         "stabilising gain found (not a proof that none exists)", "cao")
    if ctx.out_of_time():
        return Start(None, Status.TIME_LIMIT, "time limit reached in the Cao α-ILMI", "cao")
    if ctx.out_of_sdps():
        return Start(None, Status.MAX_ITERATIONS, "SDP cap reached in the Cao α-ILMI", "cao")
    alphas = ctx.info["cao_alpha"]
    tail = f" (α* = {alphas[-1]:.4g} > 0)" if alphas else ""
    return Start(None, Status.NO_STABILIZING_GAIN,
                 f"Cao α-ILMI found no stabilising gain in {max_outer} outer iterations{tail}; "
                 "not a proof that none exists", "cao")


def _surrogate(sd: ScaledData) -> tuple[ScaledData, np.ndarray, np.ndarray]:
    """Stabilisation surrogate: the scaled plant with weights ``Q = I, N = 0, R = I``.

    Used when phase 1 fails with the problem's own weights (a singular state weight,
    as in HE1 (h2), can make both the S-variable SDP and the α-ILMI fail). Returns
    the surrogate data, its LQR gain and Riccati solution.
    """
    n, m = sd.n, sd.m
    su = replace(sd, Qxx=np.eye(n), Qxu=np.zeros((n, m)), Quu=np.eye(m), Rinv=np.eye(m),
                 Fx=np.vstack([np.eye(n), np.zeros((m, n))]),
                 Fu=np.vstack([np.zeros((n, m)), np.eye(m)]),
                 B1=np.eye(n) / np.sqrt(n), D21=np.zeros((sd.p, n)))
    X = solve_continuous_are(su.A, su.B, su.Qxx, su.Quu)
    X = 0.5 * (X + X.T)
    return su, su.B.T @ X, X


def _start_from_gain(ctx: Context, sd: ScaledData, Gs: np.ndarray, phase: str,
                     what: str) -> Start:
    """Certify a stabilising scaled gain by its Lyapunov matrix; start phase 2 there."""
    X_lin = sd.inflated_lyapunov(Gs, ctx.margin)
    if X_lin is None:
        return Start(None, Status.NOT_STABILIZING, f"{what} does not stabilise the closed loop",
                     phase)
    cert = ctx.check(sd, Gs, sd.inflated_lyapunov(Gs, ctx.margin, relative=False))
    ok = ctx.acceptable(cert)
    if ok:
        ctx.offer(sd, Gs, X_lin, cert)
    ctx.record(phase="start", out=None, cert=cert, accepted=ok)
    if not ok:
        return Start(None, Status.UNCERTIFIED,
                     f"the Lyapunov certificate of {what} failed the re-check: {cert.message}",
                     phase)
    return Start(X_lin, None, f"started from {what}", phase)


def _sv(ctx: Context, sd: ScaledData, K: np.ndarray, *, label: str):
    """One S-variable SDP; returns ``(Gs, Ps, cert, why)`` (``Gs`` None on failure)."""
    sv = SVStep(sd, margin=ctx.margin, solver=ctx.solver, settings=ctx.settings)
    sv.Kref.value = K
    out = ctx.run_sdp(sv.sdp, phase=label)
    if not out.solved:
        ctx.record(phase=label, out=out, cert=None, accepted=False)
        return None, None, None, out, (f"solver status {out.status}"
                                       + (f": {out.error}" if out.error else ""))
    try:
        Gs = sv.gain()
    except np.linalg.LinAlgError as exc:  # singular S: no gain
        ctx.record(phase=label, out=out, cert=None, accepted=False)
        return None, None, None, out, f"S is singular ({exc})"
    Ps = np.asarray(sv.P.value, dtype=float)
    return Gs, 0.5 * (Ps + Ps.T), None, out, ""


def initialise(ctx: Context, sd: ScaledData, G0, lqr, *, fallback: bool,
               cao_max_outer: int) -> Start:
    """Phase 1 (or the given ``G0``): a certified starting point ``X`` (scaled), best set in ctx.

    Order: S-variable SDP from ``K_lqr`` with the problem's weights; then (fallback)
    the same SDP on the stabilisation surrogate (``Q = I, R = I``), then the
    Cao–Lam–Sun α-ILMI from ``X_lqr``, then the α-ILMI on the surrogate. A surrogate
    gain is certified for the real problem by its Lyapunov matrix.
    """
    pr = ctx.problem
    if G0 is not None:
        if not np.isfinite(cost(pr, G0)):
            return Start(None, Status.NOT_STABILIZING,
                         "G0 does not stabilise the closed loop", "G0")
        Gs = sd.to_scaled_gain(pr.transformed_gain(G0))
        return _start_from_gain(ctx, sd, sd.gain_of(sd.theta_of(Gs)), "G0", "G0")
    if lqr is None:
        return Start(None, Status.NO_STABILIZING_GAIN, ctx.info.get("lqr_reason", "no LQR"),
                     "none")
    if ctx.out_of_time():
        return Start(None, Status.TIME_LIMIT, "time limit reached before phase 1", "sv")
    Xs = sd.P_scaled(lqr.X)
    Ks = lqr.K / sd.du[:, None] * sd.t[None, :]
    Gs, Ps, _, out, why = _sv(ctx, sd, Ks, label="sv")
    if Gs is not None:
        cert = ctx.check(sd, Gs, Ps)
        ok = ctx.acceptable(cert)
        if ok:
            ctx.offer(sd, Gs, Ps, cert)
        ctx.record(phase="sv", out=out, cert=cert, accepted=ok)
        if ok:
            return Start(Ps, None, "phase 1: S-variable SDP from K_lqr", "sv")
        why = f"its answer failed the re-check ({cert.message})"
    notes = [f"S-variable SDP from K_lqr failed ({why})"]
    ctx.info["sv_failure"] = why
    if ctx.out_of_time():
        return Start(None, Status.TIME_LIMIT, "time limit reached in phase 1", "sv")
    if not fallback:
        status = (Status.INFEASIBLE if out.status.startswith("infeasible")
                  else Status.UNCERTIFIED if out.solved else Status.SOLVER_ERROR)
        return Start(None, status, f"phase 1: {notes[0]}", "sv")
    try:
        su, Ksu, Xsu = _surrogate(sd)
    except (np.linalg.LinAlgError, ValueError) as exc:
        su = None
        notes.append(f"no surrogate LQR ({exc})")
    if su is not None and not ctx.out_of_sdps():
        Gs, _, _, out, why = _sv(ctx, su, Ksu, label="sv-surr")
        if Gs is not None:
            stable = np.max(np.linalg.eigvals(sd.closed_loop(Gs)[0]).real) < 0
            ctx.record(phase="sv-surr", out=out, cert=None, accepted=bool(stable))
            if stable:
                st = _start_from_gain(ctx, sd, Gs, "sv-surrogate",
                                      "the surrogate S-variable gain")
                if st.status is None:
                    st.message = f"phase 1: {notes[0]}; S-variable SDP on the Q = I, R = I " \
                                 "surrogate gave a stabilising gain"
                    return st
            why = "its gain does not stabilise"
        notes.append(f"surrogate S-variable SDP failed ({why})")
    start = _cao(ctx, sd, Xs, max_outer=cao_max_outer)
    if start.status is None or start.status == Status.TIME_LIMIT or su is None:
        start.message = f"phase 1: {'; '.join(notes)}; {start.message}"
        return start
    notes.append(start.message)
    start = _cao(ctx, su, Xsu, max_outer=cao_max_outer, real=sd)
    start.message = f"phase 1: {'; '.join(notes)}; surrogate: {start.message}"
    statuses = {h["solver_status"] for h in ctx.history}
    if start.status == Status.NO_STABILIZING_GAIN and not statuses & {
            "optimal", "optimal_inaccurate", "infeasible", "infeasible_inaccurate"}:
        # no SDP of phase 1 was solved at all: a solver failure, not a negative answer
        start.status = Status.SOLVER_ERROR
        start.message = (f"phase 1: every SDP failed in the solver (statuses "
                         f"{sorted(statuses)}); {start.message}")
    return start


# --------------------------------------------------------------------------- result
def finish(ctx: Context, *, status: Status, message: str, G0, nit: int) -> SOFResult:
    """Build the :class:`SOFResult` from the best certified point."""
    pr = ctx.problem
    best = ctx.best
    if ctx.n_violations and status in (Status.CONVERGED, Status.MAX_ITERATIONS,
                                       Status.TIME_LIMIT):
        status = Status.UNCERTIFIED
        message += (f"; {ctx.n_violations} SDP answer(s) failed the numpy re-check "
                    f"(max relative violation {ctx.max_violation:.3g})")
    if not ctx.certified_solver and best is not None:
        status = Status.UNCERTIFIED
        message = (f"solver {ctx.solver} is not trusted for certificates: the bound is not "
                   f"certified (max relative violation J > bound seen: "
                   f"{ctx.max_violation_any:.3g}; of the returned point: "
                   f"{best.cert.violation if best.cert is not None else 0.0:.3g}); " + message)
    ctx.info.update({
        "solver": ctx.solver, "solver_settings": ctx.settings, "margin": ctx.margin,
        "cert_rtol": ctx.cert_rtol, "certificate_violations": ctx.n_violations,
        "max_certificate_violation": ctx.max_violation,
    })
    if best is not None:
        ctx.info["certificate"] = best.cert.as_dict() if best.cert is not None else None
        jl = ctx.info.get("J_lqr")
        if jl:
            ctx.info["gap_to_lqr"] = best.J / jl - 1.0
    x = jac = None
    if best is not None:
        x = pr.parametrization.params(best.G_hat)
        model = CostModel(pr)
        pt = model.point(best.G_hat)
        jac = model.grad(pt)
        # second-order check of the limit: the bound can stop decreasing at a
        # non-stationary point (P-K alternation, ill-conditioned SDPs); that is a stall.
        # Predicted remaining decrease of a Newton step, relative: g'H^-1 g / (2 J).
        H = model.hess(pt)
        lam = np.linalg.eigvalsh(0.5 * (H + H.T)) if H.size else np.zeros(0)
        if lam.size and lam[0] > 0:
            pred = float(jac @ np.linalg.solve(H, jac)) / (2.0 * max(abs(best.J), 1e-300))
        else:  # not locally convex: no model of the remaining decrease
            pred = np.inf if np.linalg.norm(jac) > 0 else 0.0
        ctx.info["predicted_decrease"] = pred
        if status == Status.CONVERGED and pred > STATIONARITY_TOL:
            status = Status.STALLED
            message += (f"; but the limit is not stationary: a Newton step would lower J by "
                        f"{pred:.3g} (relative) > {STATIONARITY_TOL:g}")
    return make_result(
        problem=pr, method=ctx.method, G=None if best is None else best.G_hat,
        J=np.inf if best is None else best.J, status=status, message=message, nit=nit,
        history=ctx.history, time=ctx.elapsed(), x=x, jac=jac, nsdp=ctx.nsdp, nlyap=0, G0=G0,
        bound=None if best is None else best.bound, info=ctx.info)


def make_context(problem, method: str, *, max_sdp: int, tol: float, patience: int,
                 time_limit: float | None, solver: str, margin: float, cert_rtol: float,
                 verbose: bool, solver_options: dict | None) -> Context:
    """Validate the common options and create the run context."""
    solver = str(solver).upper()
    settings = solver_settings(solver, solver_options)
    if max_sdp < 1 or patience < 1 or not tol >= 0 or not margin > 0:
        raise OptionError("need max_sdp >= 1, patience >= 1, tol >= 0 and margin > 0")
    return Context(problem=problem, method=method, max_sdp=int(max_sdp), tol=float(tol),
                   patience=int(patience), time_limit=time_limit, solver=solver,
                   settings=settings, margin=float(margin), cert_rtol=float(cert_rtol),
                   verbose=bool(verbose), user_options=dict(solver_options or {}))


def prepare(ctx: Context, *, scaling: bool, G0):
    """Phase 0 and scaling: ``(sd, lqr)``; ``lqr`` is ``None`` when the Riccati equation fails."""
    pr = ctx.problem
    if G0 is not None:
        res = pr.parametrization.residual(G0)
        if res > 1e-8 * max(1.0, float(np.abs(G0).max())):
            raise ShapeError("G0", pr.gain_shape, np.shape(G0),
                             f"G0 is off the admissible gain set by {res:.3g} (structure mask "
                             "zeros or the finite-cost condition D11 - D12 G D21 = 0)")
    try:
        lqr = lqr_solution(pr)
    except (np.linalg.LinAlgError, ValueError) as exc:
        lqr = None
        ctx.info["lqr_reason"] = (f"phase 0: no stabilising state feedback ({exc}); (A, B) is "
                                  "not stabilisable, so no static output feedback exists")
    ctx.info["J_lqr"] = None if lqr is None else lqr.J
    sd = scale_problem(pr, scaling=scaling, J_lqr=None if lqr is None else lqr.J,
                       X_lqr=None if lqr is None else lqr.X)
    ctx.info["scaling"] = sd.info
    return sd, lqr


# --------------------------------------------------------------------------- method
@register("ilmi")
def ilmi(problem, G0=None, *, max_sdp: int = 300, tol: float = 1e-7, patience: int = 3,
         time_limit: float | None = None, solver: str = "CLARABEL", margin: float = 1e-8,
         verbose: bool = False, fallback: bool = True, cao_max_outer: int = 10,
         scaling: bool = True, cert_rtol: float = DEFAULT_RTOL, accelerate: bool = True,
         solver_options: dict | None = None) -> SOFResult:
    """Iterative-LMI SOF design (LQR → S-variable SDP → convex–concave Riccati steps).

    Parameters
    ----------
    problem : SOFProblem
    G0 : (m, p) array_like, optional
        Stabilising physical start gain; phase 1 is skipped and phase 2 starts at
        ``X = P(G0) + δY`` (its Lyapunov matrix, inflated to be strictly feasible).
    max_sdp : int
        Cap on the number of SDPs (all phases).
    tol : float
        Stop when the bound decreased by at most ``tol`` (relative) over the last
        ``patience`` phase-2 steps.
    patience : int
    time_limit : float, optional
        Wall-clock budget in seconds (passed on to Clarabel for the running SDP).
    solver : {"CLARABEL", "SCS"}
        ``"SCS"`` is allowed, but its answers are not certificates: the result gets
        status ``uncertified``.
    margin : float
        Strictness margin of the LMIs: ``ε = margin`` in the scaled (O(1))
        coordinates for ``P >= εI`` and the phase-1 SDP, ``ε = margin * (size of the
        LMI data at X)`` on the Riccati inequality of the linearised steps.
    verbose : bool
        Print one line per SDP.
    fallback : bool
        Run the Cao–Lam–Sun α-ILMI when the S-variable SDP fails (otherwise the
        run ends with status ``infeasible``/``solver_error``).
    cao_max_outer : int
        Outer iterations (linearisation updates) of the α-ILMI.
    scaling : bool
        State/input/output/weight scaling (see :mod:`lmi_sof.solvers.lmi.lmi_blocks`).
    cert_rtol : float
        Relative tolerance of the certificate check ``J(G) <= bound (1 + cert_rtol)``.
    accelerate : bool
        Accelerate phase 2: Anderson extrapolation of the SDP fixed-point map and a
        doubling line search, both safeguarded by the true cost, the new gain
        certified by its (inflated) Lyapunov matrix. ``False`` is the plain
        convex–concave iteration ``X <- P``: monotone too, but on HE1 (lq) still
        ~1e-3 relative above the optimum after 300 SDPs.
    solver_options : dict, optional
        Overrides of the pinned solver settings (recorded in ``result.info``).

    Returns
    -------
    SOFResult
        ``G``, ``J`` (Lyapunov re-check), ``bound`` (certified), ``nsdp``, ``status``,
        ``history`` with columns ``phase, bound, J, sdp_bound, sdp_J, sdp_time,
        solver_status, solver_iterations, time, ...`` (``bound``/``J``: best certified
        point so far, non-increasing).
    """
    ctx = make_context(problem, "ilmi", max_sdp=max_sdp, tol=tol, patience=patience,
                       time_limit=time_limit, solver=solver, margin=margin,
                       cert_rtol=cert_rtol, verbose=verbose, solver_options=solver_options)
    sd, start, done = start_run(ctx, G0, scaling=scaling, fallback=fallback,
                                cao_max_outer=cao_max_outer)
    if done is not None:
        return done
    ctx.info["bound1"] = ctx.best.bound
    status, message, nit = _phase2(ctx, sd, start.X, accelerate=accelerate)
    return finish(ctx, status=status, message=f"{start.message}; {message}", G0=G0, nit=nit)


def start_run(ctx: Context, G0, *, scaling: bool, fallback: bool, cao_max_outer: int):
    """Scaling, phase 0 and phase 1 shared by ``ilmi`` and ``ilmi-vk``.

    Returns ``(scaled_data, start, done)``; ``done`` is the finished result when the run
    ends here (no free gain parameter, or no certified stabilising start).
    """
    sd, lqr = prepare(ctx, scaling=scaling, G0=G0)
    if sd.k == 0:
        return sd, None, _no_freedom(ctx, sd, G0)
    start = initialise(ctx, sd, G0, lqr, fallback=fallback, cao_max_outer=cao_max_outer)
    ctx.info["phase1"] = start.phase1
    ctx.info["phase1_message"] = start.message
    if start.status is not None:
        return sd, start, finish(ctx, status=start.status, message=start.message, G0=G0, nit=0)
    ctx.info["G1"] = ctx.best.G_hat.copy()
    ctx.info["J1"] = ctx.best.J
    return sd, start, None


def _line_search(ctx: Context, sd: ScaledData, G_from: np.ndarray, G_to: np.ndarray,
                 J_to: float, *, max_doublings: int = 30) -> tuple[float, np.ndarray, float]:
    """Extrapolate along a step: ``G(ω) = G_from + ω (G_to - G_from)``, ω = 2, 4, ...

    Doubles ω while the true cost (a Lyapunov solve each) decreases. Returns
    ``(ω, G(ω), J(G(ω)))`` (``ω = 1`` when no extrapolation helped).
    """
    d = G_to - G_from
    best = (1.0, G_to, J_to)
    if not np.isfinite(J_to) or not np.any(d):
        return best
    omega = 2.0
    for _ in range(max_doublings):
        G = G_from + omega * d
        J = cost(ctx.problem, sd.physical(G))
        if not J < best[2]:
            break
        best = (omega, G, J)
        omega *= 2.0
    return best


class _Anderson:
    """Anderson acceleration (type II, memory ``depth``) of the fixed-point map θ -> T(θ).

    The map is one convex–concave SDP step from the linearisation point of θ. The
    accelerated point is only a *candidate*: it is kept when its true cost is lower
    than that of the plain step (safeguard), otherwise the memory is cleared.
    """

    def __init__(self, depth: int = 4):
        self.depth = depth
        self.theta: list[np.ndarray] = []
        self.image: list[np.ndarray] = []

    def reset(self) -> None:
        """Forget the memory."""
        self.theta.clear()
        self.image.clear()

    def propose(self, theta: np.ndarray, image: np.ndarray) -> np.ndarray | None:
        """Store ``(θ, T(θ))`` and return the extrapolated point (``None`` with < 2 pairs)."""
        self.theta.append(theta)
        self.image.append(image)
        if len(self.theta) > self.depth + 1:
            self.theta.pop(0)
            self.image.pop(0)
        if len(self.theta) < 2:
            return None
        F = np.array([t - x for x, t in zip(self.theta, self.image, strict=True)]).T
        T = np.array(self.image).T
        dF, dT = np.diff(F, axis=1), np.diff(T, axis=1)
        gamma = np.linalg.lstsq(dF, F[:, -1], rcond=None)[0]
        out = T[:, -1] - dT @ gamma
        return out if np.all(np.isfinite(out)) else None


def _phase2(ctx: Context, sd: ScaledData, X: np.ndarray, *, accelerate: bool
            ) -> tuple[Status, str, int]:
    """Convex–concave iterations from the linearisation point ``X``.

    Plain (``accelerate=False``): ``X <- P`` after each SDP. Accelerated: each SDP
    answer ``G_k+1 = T(G_k)`` is a step of a fixed-point map; the next gain is the best
    (true cost, one Lyapunov solve each) of the plain step, an Anderson-extrapolated
    point, and a doubling line search along the chosen step. Its certificate is its
    own Lyapunov matrix ``P_L(G) + δ_c Y`` (tiny inflation) and the next
    linearisation point is ``P_L(G) + δ Y``, strictly feasible for the next SDP. Of
    the SDP's own certificate and the new one, the lower bound is kept, so the
    bound history is non-increasing in both variants.
    """
    step = RiccatiStep(sd, margin=ctx.margin, solver=ctx.solver, settings=ctx.settings,
                       mode="ccp")
    aa = _Anderson()
    G_cur = ctx.best.Gs
    nit = fails = 0
    while True:
        if ctx.out_of_sdps():
            return Status.MAX_ITERATIONS, f"SDP cap {ctx.max_sdp} reached", nit
        if ctx.out_of_time():
            return Status.TIME_LIMIT, f"time limit {ctx.time_limit:g} s reached", nit
        step.margin = ctx.margin * MARGIN_REDUCTION ** -ctx.margin_level
        step.set_point(X)
        out = ctx.run_sdp(step.sdp, phase="ccp")
        nit += 1
        why = None
        if not out.solved:
            ctx.record(phase="ccp", out=out, cert=None, accepted=False)
            if ctx.out_of_time():
                return Status.TIME_LIMIT, f"time limit {ctx.time_limit:g} s reached", nit
            why = (f"phase-2 SDP {nit} failed (status {out.status}"
                   + (f": {out.error}" if out.error else "") + ")")
        else:
            Gs, Ps = step.solution()
            # below the user's margin the SDP's P is only a proposal (its gain is
            # certified by its own Lyapunov matrix below), never a claimed certificate
            claimed = out.status == "optimal" and ctx.margin_level == 0
            cert = ctx.check(sd, Gs, Ps, claimed=claimed)
            if not ctx.acceptable(cert):
                if claimed:
                    ctx.record(phase="ccp", out=out, cert=cert, accepted=False)
                    return (Status.UNCERTIFIED,
                            f"phase-2 SDP {nit}: the answer failed the numpy re-check "
                            f"({cert.message}); returning the last certified iterate", nit)
                # an answer the solver itself flags as inaccurate is no certificate; with
                # acceleration its gain can still serve as a proposal (certified below by
                # its own Lyapunov matrix), otherwise it is a failed step
                ctx.info["inaccurate_rejected"] = ctx.info.get("inaccurate_rejected", 0) + 1
                if not accelerate or not np.isfinite(cert.J):
                    ctx.record(phase="ccp", out=out, cert=cert, accepted=False)
                    why = (f"phase-2 SDP {nit}: inaccurate solver answer failed the re-check "
                           f"({cert.message})")
                else:
                    cert = replace(cert, bound=np.inf)
        if why is not None:
            # keep the best certified point and re-linearise there with a larger
            # inflation δ (a changed, more interior linearisation point); give up only
            # after MAX_PHASE2_FAILURES failures in a row
            fails += 1
            ctx.info["phase2_failures"] = ctx.info.get("phase2_failures", 0) + 1
            best = ctx.best
            X_new = sd.inflated_lyapunov(best.Gs, ctx.margin * RELINEARISE_FACTOR ** fails)
            if fails >= MAX_PHASE2_FAILURES or X_new is None:
                return (Status.SOLVER_ERROR,
                        f"{why}; {fails} phase-2 failures in a row; returning the best "
                        "certified iterate", nit)
            ctx.info.setdefault("phase2_restarts", []).append(
                {"nsdp": ctx.nsdp, "reason": why, "inflation": RELINEARISE_FACTOR ** fails})
            X, G_cur = X_new, best.Gs
            aa.reset()
            continue
        extra = {"sdp_bound": cert.bound, "sdp_J": cert.J, "step": "sdp", "omega": 1.0}
        if not accelerate:
            accepted = ctx.offer(sd, Gs, Ps, cert)
            G_cur, X = Gs, Ps
            ctx.record(phase="ccp", out=out, cert=cert, accepted=accepted, **extra)
        else:
            th_cur, th_new = sd.theta_of(G_cur), sd.theta_of(Gs)
            G_next, J_next, kind = Gs, cert.J, "sdp"
            th_aa = aa.propose(th_cur, th_new)
            if th_aa is not None:
                G_aa = sd.gain_of(th_aa)
                J_aa = cost(ctx.problem, sd.physical(G_aa))
                if J_aa < J_next:
                    G_next, J_next, kind = G_aa, J_aa, "anderson"
                else:
                    aa.reset()
            omega, G_next, J_next = _line_search(ctx, sd, G_cur, G_next, J_next)
            if omega > 1:
                kind += "+ls"
            chosen = (Gs, Ps, cert)
            X_lin = sd.inflated_lyapunov(G_next, step.margin)
            X_cert = sd.inflated_lyapunov(G_next, ctx.margin, relative=False)
            if X_lin is None or X_cert is None:  # cannot happen for a finite J; be safe
                X_lin, G_next, kind = Ps, Gs, "sdp"
            else:
                cert_l = ctx.check(sd, G_next, X_cert)
                if not ctx.acceptable(cert_l):
                    ctx.record(phase="ccp", out=out, cert=cert_l, accepted=False, **extra)
                    return (Status.UNCERTIFIED,
                            f"phase-2 step {nit}: the Lyapunov certificate of the new gain "
                            f"failed the re-check ({cert_l.message})", nit)
                if cert_l.bound < cert.bound:
                    chosen = (G_next, X_cert, cert_l)
            accepted = ctx.offer(sd, *chosen)
            G_cur, X = G_next, X_lin
            extra.update(step=kind, omega=omega)
            ctx.record(phase="ccp", out=out, cert=chosen[2], accepted=accepted, **extra)
        if accepted:  # only progress clears the failure count (no failure/no-gain loops)
            fails = 0
        if ctx.converged("ccp"):
            if (accelerate and ctx.margin_level < MAX_MARGIN_REDUCTIONS
                    and predicted_decrease(ctx.problem, ctx.best.G_hat) > STATIONARITY_TOL):
                # the bound stalls at a non-stationary point: the relative Riccati margin
                # (ε ~ margin * ||LMI data||) shifts the fixed point of the step map; go on
                # with a smaller one (answers then only proposals, see above)
                ctx.margin_level += 1
                ctx.info.setdefault("margin_reductions", []).append(
                    {"nsdp": ctx.nsdp, "margin": ctx.margin * MARGIN_REDUCTION
                     ** -ctx.margin_level, "J": ctx.best.J})
                aa.reset()
                continue
            return (Status.CONVERGED,
                    f"bound decreased by less than {ctx.tol:g} (relative) over "
                    f"{ctx.patience} steps", nit)


def _no_freedom(ctx: Context, sd: ScaledData, G0) -> SOFResult:
    """No free gain parameter: the only admissible gain is evaluated."""
    pr = ctx.problem
    G = pr.parametrization.gain(np.zeros(0))
    J = cost(pr, G)
    if np.isfinite(J):
        ctx.best = Iterate(Gs=sd.to_scaled_gain(pr.transformed_gain(G)), Ps=np.eye(sd.n),
                           G_hat=G, bound=J, J=J)
        return finish(ctx, status=Status.CONVERGED,
                      message="no free gain parameter: the only admissible gain is returned",
                      G0=G0, nit=0)
    return finish(ctx, status=Status.NO_STABILIZING_GAIN,
                  message="no free gain parameter and the only admissible gain does not "
                          "stabilise", G0=G0, nit=0)
