"""Run state and the phases every iterative-LMI method shares (phase 0, phase 1, result).

* **Phase 0**: LQR/H2 state feedback from the Riccati equation
  (:func:`lmi_sof.bounds.lqr_solution`): ``K_lqr``, ``X_lqr`` and the lower bound ``J_lqr``,
  at every size: above :data:`~lmi_sof.bounds.QZ_MAX_N` states by Newton-Kleinman from
  ``K = 0`` (the QZ decomposition of order ``2n`` alone outlasts a run's budget at n = 1006:
  180 s, Newton-Kleinman 12 Lyapunov solves, 18 s); skipped only for an unstable plant of
  more than :data:`UNSTABLE_LQR_MAX_N` states (no Newton-Kleinman start ``K = 0``).
* **Phase 1**: a certified stabilising static gain. A given ``G0`` is certified by its
  Lyapunov matrix; otherwise one S-variable SDP (Peaucelle–Arzelier type) with
  ``K_ref = K_lqr`` fixed, ``G1 = S^-1 L``; if it fails, the same SDP on a
  ``Q = I, R = I`` surrogate, then the Cao–Lam–Sun α-ILMI from ``X_lqr`` (bisection on
  α). For an open-loop stable plant of more than :data:`SDP_PHASE1_MAX_N` states the
  gain ``G = 0`` (stabilising) is the start: phase-1 SDPs in ``n(n+1)/2`` variables
  are out of reach there (hours at n = 127), and the convex steps of phase 2 only
  need a stabilising gain.
* :class:`Context` holds options, counters, the history and the best certified point;
  every SDP answer goes through :meth:`Context.check` (numpy re-check by Cholesky,
  :mod:`lmi_sof.solvers.lmi.certify`).
* :func:`finish` builds the :class:`~lmi_sof.result.SOFResult` (``bound``,
  ``certificate`` = ``P`` in the problem's own coordinates).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from ...bounds import lqr_solution
from ...cost import CostModel, cost
from ...errors import OptionError, ShapeError
from ...result import SOFResult, Status
from ...stability import spectral_abscissa
from ..descent.common import start_parameters
from ..frame import COMMON_COLUMNS, RunFrame
from .certify import Certificate, certify
from .lmi_blocks import (
    CLARABEL_RETRY_SETTINGS,
    SDP,
    ScaledData,
    SDPOutcome,
    scale_problem,
    solver_settings,
)
from .sdp_step import ConvexConcaveSDP, SVStep

__all__ = ["Context", "Iterate", "Start", "initialise", "start_run", "finish", "make_context",
           "prepare", "predicted_decrease", "STATIONARITY_TOL", "SDP_PHASE1_MAX_N"]

#: Above this many states an open-loop stable plant starts phase 2 from ``G = 0``
#: instead of running the phase-1 SDP (see the module docstring).
SDP_PHASE1_MAX_N = 40

#: Above this many states phase 0 is skipped for an open-loop unstable plant: Newton-Kleinman
#: needs a stabilising start (``K = 0`` is one only for a stable ``A``), and the QZ of order
#: ``2n`` alone outlasts a run's budget (180 s at n = 1006).
UNSTABLE_LQR_MAX_N = 300


#: A solver answer whose Lyapunov inequality fails by at most this much (relative, as in
#: :func:`~lmi_sof.solvers.lmi.certify.certify`) is repaired: ``P + c Y`` with
#: ``A_cl'Y + Y A_cl = -I`` and ``c`` twice the violation (the repair is recorded).
REPAIR_MAX = 1e-5


#: A run whose bound stopped decreasing is reported ``converged`` only if the limit
#: is (nearly) a local minimum of the true cost: the Hessian is positive definite and
#: a Newton step would lower ``J`` by at most ``STATIONARITY_TOL`` (relative,
#: ``g'H^-1 g / 2J``); otherwise ``stalled``.
STATIONARITY_TOL = 1e-5

#: Up to this many states every accepted iterate gets the rigorous test of
#: :mod:`lmi_sof.verify` (``info["certificates"]`` counts the proved ones); above, the
#: working-precision check (its cost is ``~10`` dense products per iterate) and the
#: rigorous test of the returned certificate only (:func:`prove_returned`).
PROVE_EACH_MAX_N = 60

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
    #: the certificate ``P`` in the problem's own state coordinates
    P_phys: np.ndarray | None = None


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
    #: the run frame of :func:`lmi_sof.solve` (clock, budget, history, result)
    frame: object = None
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
    #: run the rigorous test (:mod:`lmi_sof.verify`) on every accepted iterate (else only
    #: on the returned one, :func:`finish`)
    prove_each: bool = True
    #: the scaled data of the run (set by :func:`start_run`)
    sd: ScaledData | None = None
    #: phase 1 without ``G0``: ``"state-feedback"`` (the design card: from the LQR state
    #: feedback) or ``"zero"`` (``G = 0``, or the shift continuation if unstable)
    start: str = "state-feedback"

    @property
    def certified_solver(self) -> bool:
        """Only Clarabel answers count as certificates (SCS is flagged uncertified)."""
        return self.solver == "CLARABEL"

    def elapsed(self) -> float:
        """Seconds since the start of the run."""
        return self.frame.elapsed()

    def time_left(self) -> float | None:
        """Remaining time budget (``None``: unlimited)."""
        return self.frame.remaining()

    def out_of_time(self) -> bool:
        """Whether the time budget is used up."""
        return self.frame.expired()

    def out_of_sdps(self) -> bool:
        """Whether the SDP cap is reached."""
        return self.nsdp >= self.max_sdp

    def budget_stop(self) -> tuple[Status, str] | None:
        """``(status, message)`` when the SDP cap or the time budget is used up, else ``None``."""
        if self.out_of_sdps():
            return Status.MAX_ITERATIONS, f"SDP cap {self.max_sdp} reached"
        if self.out_of_time():
            return Status.TIME_LIMIT, f"time limit {self.time_limit:g} s reached"
        return None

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
        self.note_warnings(out)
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
        self.note_warnings(out2)
        if out2.rank >= out.rank:
            if out2.solved:
                self.info["sdp_retries_solved"] = self.info.get("sdp_retries_solved", 0) + 1
            return replace(out2, retry=f"retry ({out.status} -> {out2.status})")
        for v, val in (saved or {}).items():  # the first answer was better: restore it
            v.value = val
        return replace(out, retry=f"retry worse ({out2.status}); first answer kept")

    def note_warnings(self, out: SDPOutcome) -> None:
        """Keep the solver's warnings as information (count and distinct messages)."""
        if out.warnings:
            w = self.info.setdefault("solver_warnings", {"count": 0, "messages": []})
            w["count"] += len(out.warnings)
            for msg in out.warnings:
                if msg not in w["messages"] and len(w["messages"]) < 10:
                    w["messages"].append(msg)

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
        cert = certify(self.problem, sd.physical(Gs), sd.P_physical(Ps), rtol=self.cert_rtol,
                       state_scaling=sd.t, prove=self.prove_each)
        if np.isfinite(cert.violation):
            self.max_violation_any = max(self.max_violation_any, cert.violation)
        if not cert.ok and claimed:
            v = cert.violation if np.isfinite(cert.violation) else np.inf
            self.n_violations += 1
            self.max_violation = max(self.max_violation, v)
        return cert

    def repair(self, sd: ScaledData, Gs: np.ndarray, Ps: np.ndarray, *,
               claimed: bool = True) -> tuple[np.ndarray, Certificate]:
        """Check a solver answer; a Lyapunov inequality violated by ``<= REPAIR_MAX`` is repaired.

        An interior-point answer satisfies its LMI only to the solver's feasibility
        tolerance; ``P + c Y`` (``A_cl'Y + Y A_cl = -I`` in scaled coordinates, ``c`` twice
        the largest residual eigenvalue) is a certificate of the same gain, with a bound
        larger by ``c tr(Y W3)``. Returns ``(P_scaled, certificate)``.
        """
        cert = certify(self.problem, sd.physical(Gs), sd.P_physical(Ps), rtol=self.cert_rtol,
                       state_scaling=sd.t, prove=self.prove_each)
        if cert.proved or (cert.ok and not self.prove_each):
            return Ps, cert
        Acl, W1, _ = sd.closed_loop(Gs)
        R = Acl.T @ Ps + Ps @ Acl + W1
        lmax = float(np.linalg.eigvalsh(0.5 * (R + R.T))[-1])
        scale = np.linalg.norm(Ps) * np.linalg.norm(Acl) + np.linalg.norm(W1)
        if (np.isfinite(lmax) and lmax <= REPAIR_MAX * scale
                and np.max(np.linalg.eigvals(Acl).real) < 0):
            Y = solve_continuous_lyapunov(Acl.T, -np.eye(sd.n))
            c = 2.0 * max(lmax, 0.0) + 1e-13 * scale
            P2 = Ps + c * 0.5 * (Y + Y.T)
            cert2 = certify(self.problem, sd.physical(Gs), sd.P_physical(P2),
                            rtol=self.cert_rtol, state_scaling=sd.t, prove=self.prove_each)
            if cert2.ok and (cert2.proved or not cert.ok):
                self.info["repairs"] = self.info.get("repairs", 0) + 1
                self.info["max_repair"] = max(self.info.get("max_repair", 0.0), lmax / scale)
                return P2, cert2
        return Ps, self.check(sd, Gs, Ps, claimed=claimed)

    def lyapunov_certificate(self, sd: ScaledData, Gs: np.ndarray
                             ) -> tuple[np.ndarray | None, Certificate | None]:
        """The tightest certificate ``P_L(G) + c Y`` of a stabilising scaled gain that passes.

        ``A_cl'Y + Y A_cl = -I`` (scaled coordinates); ``c`` is ``0``, then runs up a decade
        at a time from ``1e-14`` of ``||P_L|| ||A_cl|| + ||W1||`` until the certificate is proved
        (with :attr:`prove_each`; otherwise until it passes the working-precision check).
        The bound is ``J + c tr(Y W3)``: on models with slow modes ``tr(Y W3)`` is large and
        a fixed inflation would make the bound loose. ``(None, None)`` if ``G`` does not
        stabilise.
        """
        Acl, W1, _ = sd.closed_loop(Gs)
        if not np.all(np.isfinite(Acl)) or np.max(np.linalg.eigvals(Acl).real) >= 0:
            return None, None
        PL = solve_continuous_lyapunov(Acl.T, -W1)
        Y = solve_continuous_lyapunov(Acl.T, -np.eye(sd.n))
        scale = float(np.linalg.norm(PL) * np.linalg.norm(Acl) + np.linalg.norm(W1))
        P = cert = None
        for j in range(8):
            c = 0.0 if j == 0 else 1e-15 * 10.0 ** j * scale
            P = PL + c * Y
            P = 0.5 * (P + P.T)
            cert = certify(self.problem, sd.physical(Gs), sd.P_physical(P), rtol=self.cert_rtol,
                           state_scaling=sd.t, prove=self.prove_each)
            if cert.proved or (cert.ok and not self.prove_each):
                return P, cert
        return P, self.check(sd, Gs, P)

    def acceptable(self, cert: Certificate) -> bool:
        """A certified answer (Clarabel), or at least a stabilising one (SCS, uncertified)."""
        if self.certified_solver:
            return cert.ok
        return bool(np.isfinite(cert.J) and cert.P_min_eig > 0)

    def offer(self, sd: ScaledData, Gs: np.ndarray, Ps: np.ndarray, cert: Certificate) -> bool:
        """Make ``(Gs, Ps)`` the best point if its bound is lower; return whether it was."""
        if self.best is None or cert.bound <= self.best.bound:
            self.accept(Iterate(Gs=Gs, Ps=Ps, G_hat=sd.physical(Gs), bound=cert.bound,
                                J=cert.J, cert=cert, P_phys=sd.P_physical(Ps)))
            return True
        return False

    def accept(self, it: Iterate) -> None:
        """Make ``it`` the best point and count its certificate's level."""
        self.best = it
        level = it.cert.level if it.cert is not None else "none"
        counts = self.info.setdefault("certificates", {"proved": 0, "working precision": 0,
                                                        "tested": 0, "accepted": 0})
        counts["accepted"] += 1
        counts["tested"] += bool(self.prove_each)
        if level in counts:
            counts[level] += 1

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
    step = ConvexConcaveSDP(sd, margin=ctx.margin, solver=ctx.solver, settings=ctx.settings,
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
        cert = None
        if alpha <= 0 and real is None:
            Ps, cert = ctx.repair(sd, Gs, Ps)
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
    P_cert, cert = ctx.lyapunov_certificate(sd, Gs)
    ok = cert is not None and ctx.acceptable(cert)
    if ok:
        ctx.offer(sd, Gs, P_cert, cert)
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


def _base_gain(ctx: Context, sd: ScaledData):
    """``G = 0`` for an open-loop stable plant (if admissible), else the shift continuation.

    Returns ``(Gs, phase1, what)``, or a failed :class:`Start`. The continuation is the
    descent methods' (:func:`lmi_sof.solvers.descent.common.start_parameters`: Lyapunov
    solves only).
    """
    pr = ctx.problem
    zero = np.zeros(pr.gain_shape)
    if (np.max(np.linalg.eigvals(sd.A).real) < 0
            and pr.parametrization.residual(zero) <= 1e-12):
        return sd.to_scaled_gain(zero), "zero", "G = 0 (the plant is open-loop stable)"

    theta, init = start_parameters(pr, None, time_limit=ctx.time_left())
    if theta is None:
        return Start(None, init.status, f"shift continuation: {init.message}", "continuation")
    Gs = sd.to_scaled_gain(pr.transformed_gain(pr.parametrization.gain(theta)))
    return sd.gain_of(sd.theta_of(Gs)), "continuation", "the shift-continuation gain"


def _base_start(ctx: Context, sd: ScaledData) -> Start:
    """The base gain (:func:`_base_gain`) certified by its own Lyapunov matrix."""
    base = _base_gain(ctx, sd)
    if isinstance(base, Start):
        return base
    return _start_from_gain(ctx, sd, *base)


#: Fractions ``β`` of the way from the stabilising base gain to the projected state
#: feedback tried by the state-feedback start (largest first; the first stabilising one).
SEGMENT = (1.0, 0.7, 0.5, 0.35, 0.25, 0.15, 0.1, 0.05)


def projected_state_feedback(sd: ScaledData, lqr) -> np.ndarray:
    """The static output feedback closest to ``K_lqr`` in the covariance of its own loop.

    ``min_G E|(K - G C) x|^2`` over the stationary state of ``A - B K`` driven by ``W3``:
    ``G = K L C' (C L C')^-1``, ``(A - BK) L + L (A - BK)' + W3 = 0`` (scaled coordinates,
    then onto the admissible gain set by least squares in its parameters).
    """
    K = lqr.K / sd.du[:, None] * sd.t[None, :]
    Af = sd.A - sd.B @ K
    L = solve_continuous_lyapunov(Af, -(sd.B1 @ sd.B1.T))
    L = 0.5 * (L + L.T)
    CLC = sd.C @ L @ sd.C.T
    G = np.linalg.lstsq(CLC, sd.C @ L @ K.T, rcond=None)[0].T
    return sd.gain_of(sd.theta_of(G))


def _state_feedback_start(ctx: Context, sd: ScaledData, lqr) -> Start:
    """Phase 1 from the state feedback without an SDP (``n > SDP_PHASE1_MAX_N``).

    The LQR gain projected onto output feedback (:func:`projected_state_feedback`); if it
    does not stabilise, the segment from the stabilising base gain (:func:`_base_start`)
    towards it, at the largest fraction of :data:`SEGMENT` that stabilises. The S-variable
    SDP of small plants (``n(n+1)/2`` variables) takes hours at n = 127; the convex step
    linearised at the LQR Riccati matrix is infeasible for every gain tried on HE1, the
    aircraft and the CRM (its domain is an H-infinity ball around ``K_lqr``), and the
    α-shifted Cao-Lam-Sun iteration from there needs hundreds of steps on the aircraft.
    """
    base = _base_gain(ctx, sd)
    if isinstance(base, Start):
        return base
    G_base, phase, what = base
    try:
        Gp = projected_state_feedback(sd, lqr)
    except (np.linalg.LinAlgError, ValueError) as exc:
        st = _start_from_gain(ctx, sd, G_base, phase, what)
        st.message = f"{st.message} (the projected state feedback failed: {exc})"
        return st
    for beta in SEGMENT:
        if ctx.out_of_time():
            break
        G = G_base + beta * (Gp - G_base)
        Acl, _, _ = sd.closed_loop(G)
        if np.max(np.linalg.eigvals(Acl).real) >= 0:
            continue
        ctx.info["state_feedback_fraction"] = beta
        return _start_from_gain(ctx, sd, G, "state-feedback",
                                "the LQR gain projected onto output feedback" + (
                                    "" if beta == 1.0 else f" ({beta:g} of the way from {what})"))
    ctx.info["state_feedback_fraction"] = 0.0
    st = _start_from_gain(ctx, sd, G_base, phase, what)
    st.message = (f"{st.message} (no stabilising gain on the segment to the projected state "
                  "feedback)")
    return st


def _large_start(ctx: Context, sd: ScaledData, lqr=None) -> Start:
    """Phase 1 without an SDP for ``n > SDP_PHASE1_MAX_N`` (see the module docstring)."""
    if ctx.start == "state-feedback" and lqr is not None:
        st = _state_feedback_start(ctx, sd, lqr)
    else:
        st = _base_start(ctx, sd)
    where = (f"n = {sd.n} > {SDP_PHASE1_MAX_N}" if sd.n > SDP_PHASE1_MAX_N
             else f"start={ctx.start!r}")
    st.message = f"phase 1 ({where}): {st.message}"
    return st


def _continuation_start(ctx: Context, sd: ScaledData) -> Start:
    """The shift continuation of the descent methods (Lyapunov solves only), certified."""
    pr = ctx.problem
    theta, init = start_parameters(pr, None, time_limit=ctx.time_left())
    if theta is None:
        return Start(None, init.status, f"shift continuation: {init.message}", "continuation")
    Gs = sd.to_scaled_gain(pr.transformed_gain(pr.parametrization.gain(theta)))
    return _start_from_gain(ctx, sd, sd.gain_of(sd.theta_of(Gs)), "continuation",
                            "the shift-continuation gain")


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
    if ctx.start == "zero" or (sd.n > SDP_PHASE1_MAX_N and (lqr is not None or
                                                             sd.n > UNSTABLE_LQR_MAX_N)):
        return _large_start(ctx, sd, lqr)
    if lqr is None:
        # no K_lqr for the phase-1 SDPs: the shift continuation needs none
        why = ctx.info.get("lqr_reason", "no LQR")
        cont = _continuation_start(ctx, sd)
        cont.message = f"{why}; phase 1: {cont.message}"
        if cont.status is None:
            return cont
        return Start(None, Status.NO_STABILIZING_GAIN, cont.message, "none")
    if ctx.out_of_time():
        return Start(None, Status.TIME_LIMIT, "time limit reached before phase 1", "sv")
    Xs = sd.P_scaled(lqr.X)
    Ks = lqr.K / sd.du[:, None] * sd.t[None, :]
    Gs, Ps, _, out, why = _sv(ctx, sd, Ks, label="sv")
    if Gs is not None:
        Ps, cert = ctx.repair(sd, Gs, Ps)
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
    if start.status is None or start.status == Status.TIME_LIMIT:
        return start
    # every LMI route failed: the shift continuation of the descent methods gives a
    # stabilising gain from Lyapunov solves alone (item 5 of the method's contract: the
    # phase-1 SDPs fail in the solver or are infeasible on badly conditioned plants,
    # which says nothing about whether a stabilising SOF exists)
    cont = _continuation_start(ctx, sd)
    if cont.status is None:
        cont.message = f"{start.message}; {cont.message} (LMI phase 1 failed)"
        return cont
    statuses = {h["solver_status"] for h in ctx.history}
    if start.status == Status.NO_STABILIZING_GAIN and not statuses & {
            "optimal", "optimal_inaccurate", "infeasible", "infeasible_inaccurate"}:
        # no SDP of phase 1 was solved at all: a solver failure, not a negative answer
        start.status = Status.SOLVER_ERROR
        start.message = (f"phase 1: every SDP failed in the solver (statuses "
                         f"{sorted(statuses)}); {start.message}")
    start.message = f"{start.message}; {cont.message}"
    return start


# --------------------------------------------------------------------------- result
def _predicted(model: CostModel, pt, jac: np.ndarray, J: float) -> float:
    """``g'H^-1 g / (2 J)`` at ``pt`` (``inf`` where the Hessian is not positive definite)."""
    H = model.hess(pt)
    finite = bool(np.all(np.isfinite(H)) and np.all(np.isfinite(jac)))
    try:
        lam = np.linalg.eigvalsh(0.5 * (H + H.T)) if H.size and finite else np.zeros(0)
    except np.linalg.LinAlgError:  # derivatives at a marginal loop
        lam, finite = np.zeros(0), False
    if lam.size and lam[0] > 0:
        return float(jac @ np.linalg.solve(H, jac)) / (2.0 * max(abs(J), 1e-300))
    # not locally convex: no model of the remaining decrease
    return np.inf if not finite or np.linalg.norm(jac) > 0 else 0.0


def prove_returned(ctx: Context) -> None:
    """The rigorous test of the returned certificate; a certificate it fails is repaired.

    Every run ends here (:func:`finish`): the best point's certificate is proved by
    :func:`lmi_sof.verify.lyapunov_certificate` if it was not already. A certificate that
    holds only to working precision (its margin below the rounding of its own residual)
    is replaced by ``P + c Y`` (``A_cl'Y + Y A_cl = -I``, scaled coordinates) with the
    smallest ``c`` of a short geometric sequence that makes the proof pass: the bound
    rises by ``c tr(Y W3)``, stated in ``info["certificate_proof"]``. When no repair
    passes, the certificate stays "certified to working precision" and says so.
    """
    best, sd = ctx.best, ctx.sd
    if best is None or best.cert is None or sd is None or best.P_phys is None:
        return
    pr = ctx.problem
    cert = best.cert
    if not cert.proved:
        cert = certify(pr, best.G_hat, best.P_phys, rtol=ctx.cert_rtol, state_scaling=sd.t,
                       J=cert.J if np.isfinite(cert.J) else None)
    note = {"proved": cert.proved, "level": cert.level, "slack": cert.slack,
            "proof_slack": cert.proof_slack, "proof_margin": cert.proof_margin,
            "repair": None, "message": cert.message,
            # the returned P is in the problem's state coordinates; the proof holds for it
            # as returned and was run in x = diag(2^e) x~ (an exact congruence): on
            # aeroelastic models ||P|| spans many decades and an eigenvalue solver in the
            # problem's coordinates is only accurate to ~eps ||P|| (negative "eigenvalues"
            # of P there are that rounding, not indefiniteness)
            "state_scaling_log2": np.round(np.log2(sd.t)).astype(int).tolist()}
    if not cert.proved and np.isfinite(cert.J):
        Acl, W1, W3 = sd.closed_loop(best.Gs)
        if np.max(np.linalg.eigvals(Acl).real) < 0:
            Y = solve_continuous_lyapunov(Acl.T, -np.eye(sd.n))
            Y = 0.5 * (Y + Y.T)
            R = Acl.T @ best.Ps + best.Ps @ Acl + W1
            lmax = max(float(np.linalg.eigvalsh(0.5 * (R + R.T))[-1]), 0.0)
            scale = float(np.linalg.norm(best.Ps) * np.linalg.norm(Acl) + np.linalg.norm(W1))
            for j in range(6):
                c = 2.0 * lmax + 1e-14 * 10.0 ** j * scale
                P2 = 0.5 * (best.Ps + c * Y + (best.Ps + c * Y).T)
                cert2 = certify(pr, best.G_hat, sd.P_physical(P2), rtol=ctx.cert_rtol,
                                state_scaling=sd.t, J=cert.J if np.isfinite(cert.J) else None)
                if cert2.proved:
                    note["repair"] = {"c": c, "bound_before": cert.bound,
                                      "relative_bound_increase":
                                          (cert2.bound - cert.bound) / abs(cert.bound)}
                    note.update(proved=True, level=cert2.level, slack=cert2.slack,
                                proof_slack=cert2.proof_slack,
                                proof_margin=cert2.proof_margin, message=cert2.message)
                    ctx.best = replace(best, Ps=P2, P_phys=sd.P_physical(P2),
                                       bound=cert2.bound, cert=cert2)
                    break
    if note["repair"] is None and cert is not best.cert:
        ctx.best = replace(best, cert=cert, bound=cert.bound)
    ctx.info["certificate_proof"] = note


def finish(ctx: Context, *, status: Status, message: str, G0, nit: int) -> SOFResult:
    """Build the :class:`SOFResult` from the best certified point."""
    pr = ctx.problem
    prove_returned(ctx)
    best = ctx.best
    proof = ctx.info.get("certificate_proof")
    if proof is not None:
        counts = ctx.info.setdefault("certificates", {})
        message += ("; returned certificate proved" if proof["proved"] else
                    f"; returned certificate {proof['level']} only (not proved: scaled "
                    f"slack {proof['proof_slack']:.3g} below the rounding shift "
                    f"{proof['proof_margin']:.3g})")
        if proof.get("repair"):
            message += (f" after a repair raising the bound by "
                        f"{proof['repair']['relative_bound_increase']:.2g} (relative)")
        if counts.get("accepted"):
            message += (f"; {counts.get('proved', 0)} of {counts['accepted']} accepted "
                        f"iterates proved ({counts.get('tested', 0)} tested)")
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
        ctx.info["certificate_check"] = best.cert.as_dict() if best.cert is not None else None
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
        # Only a 'converged' status depends on it: a run out of time does not pay for
        # the Hessian (k Lyapunov solves) after its budget
        if status == Status.CONVERGED or not ctx.out_of_time():
            ctx.info["predicted_decrease"] = pred = _predicted(model, pt, jac, best.J)
            if status == Status.CONVERGED and not pred <= STATIONARITY_TOL:
                status = Status.STALLED
                message += ("; but the limit is not a certified local minimum: "
                            + (f"a Newton step would lower J by {pred:.3g} (relative) > "
                               f"{STATIONARITY_TOL:g}" if np.isfinite(pred) else
                               "the Hessian of J there is not positive definite or not "
                               "finite (a marginal loop)"))
    frame = ctx.frame
    keys = []
    for row in ctx.history:
        keys.extend(k for k in row if k not in keys)
    frame.add_columns(*(k for k in keys if k not in COMMON_COLUMNS))
    frame.rows.extend(ctx.history)  # rows carry their own times (recorded as they happened)
    cert_P = None if best is None else best.P_phys
    res = frame.finish(G=None if best is None else best.G_hat, status=status, message=message,
                       nit=nit, x=x, jac=jac, nsdp=ctx.nsdp,
                       nlyap=int(ctx.info.get("nlyap", 0)),
                       bound=None if best is None else best.bound, info=ctx.info,
                       J=None if best is None else best.J)
    # the certificate of the returned gain: J(G) <= bound = tr(P W3), P in the problem's
    # own state coordinates (checked by Cholesky, see certify)
    res["certificate"] = cert_P
    res.info.pop("certificate", None)
    return res


def make_context(problem, method: str, *, frame, max_sdp: int, tol: float, patience: int,
                 solver: str, margin: float, cert_rtol: float, verbose: bool,
                 solver_options: dict | None) -> Context:
    """Validate the common options and create the run context (``frame``: the run frame)."""
    if frame is None:  # a direct call outside lmi_sof.solve

        frame = RunFrame(problem, method=method)
    solver = str(solver).upper()
    settings = solver_settings(solver, solver_options)
    if max_sdp < 1 or patience < 1 or not tol >= 0 or not margin > 0:
        raise OptionError("need max_sdp >= 1, patience >= 1, tol >= 0 and margin > 0")
    return Context(problem=problem, method=method, max_sdp=int(max_sdp), tol=float(tol),
                   patience=int(patience), time_limit=frame.time_limit, solver=solver,
                   settings=settings, margin=float(margin), cert_rtol=float(cert_rtol),
                   verbose=bool(verbose), user_options=dict(solver_options or {}),
                   frame=frame)


def prepare(ctx: Context, *, scaling: bool, G0):
    """Phase 0 and scaling: ``(sd, lqr)``; ``lqr`` is ``None`` when the Riccati equation fails."""
    pr = ctx.problem
    if G0 is not None:
        res = pr.parametrization.residual(G0)
        if res > 1e-8 * max(1.0, float(np.abs(G0).max())):
            raise ShapeError("G0", pr.gain_shape, np.shape(G0),
                             f"G0 is off the admissible gain set by {res:.3g} (structure mask "
                             "zeros or the finite-cost condition D11 - D12 G D21 = 0)")
    lqr = None
    # above the size the plant's stability decides here, once: Newton-Kleinman or nothing
    large = pr.n > UNSTABLE_LQR_MAX_N
    if large and not spectral_abscissa(pr.A) < 0:
        ctx.info["lqr_reason"] = (f"phase 0 skipped: n = {pr.n} > {UNSTABLE_LQR_MAX_N} with an "
                                  "unstable A "
                                  "(no Newton-Kleinman start K = 0, and the QZ of order 2n "
                                  "outlasts a run's budget)")
    else:
        try:
            lqr = lqr_solution(pr, method="newton-kleinman" if large else "auto")
            ctx.info["lqr_method"] = lqr.method
        except (np.linalg.LinAlgError, ValueError) as exc:
            # a failed CARE is not a proof that (A, B) is not stabilisable: a mode on the
            # imaginary axis that the weight does not see also puts Hamiltonian eigenvalues
            # on the axis (COMPleib NN16, which Newton stabilises)
            ctx.info["lqr_reason"] = (f"phase 0: the LQR Riccati equation has no stabilising "
                                      f"solution ({exc})")
    ctx.info["J_lqr"] = None if lqr is None else lqr.J
    sd = scale_problem(pr, scaling=scaling, J_lqr=None if lqr is None else lqr.J,
                       X_lqr=None if lqr is None else lqr.X)
    ctx.info["scaling"] = sd.info
    return sd, lqr


def sdp_size_stop(ctx: Context, G0, sdp_max_n: int) -> SOFResult | None:
    """``unsupported`` at once when the phase-2 SDPs are beyond ``sdp_max_n`` states.

    The steps of ``ilmi-ls`` and ``ilmi-vk`` are SDPs through cvxpy + Clarabel whose
    memory and time grow like ``n^4``-``n^6``: one step does not finish within the
    heavy preset's 600 s on the 115-state aircraft (8.3 GB), and on the 277-state CRM
    Clarabel's dense PSD block alone needs ``8 (s(s+1)/2)^2`` bytes, ``s = n + m``
    (12.4 GB). A time limit cannot interrupt one such solve, so the run says so up front.
    """
    n = ctx.problem.n
    if sdp_max_n < 1:
        raise OptionError(f"{ctx.method}: sdp_max_n must be >= 1, got {sdp_max_n!r}")
    if n <= sdp_max_n:
        return None
    s = n + ctx.problem.m
    gb = 8.0 * (s * (s + 1) / 2) ** 2 / 1e9
    return finish(ctx, status=Status.UNSUPPORTED, G0=G0, nit=0, message=(
        f"{ctx.method}: n = {n} > sdp_max_n = {sdp_max_n}: every phase-2 step is an SDP "
        f"with a PSD block of order n + m = {s} (Clarabel's dense block alone ~{gb:.2g} GB; "
        "one step exceeds any interactive time limit and cannot be interrupted); the genuine "
        "scheme 'ilmi' eliminates P by a Riccati equation and has no such limit. Pass "
        "sdp_max_n to run anyway"))


def start_run(ctx: Context, G0, *, scaling: bool, fallback: bool, cao_max_outer: int):
    """Scaling, phase 0 and phase 1 shared by ``ilmi`` and ``ilmi-vk``.

    Returns ``(scaled_data, start, done)``; ``done`` is the finished result when the run
    ends here (no free gain parameter, or no certified stabilising start).
    """
    if ctx.out_of_time():
        return None, None, finish(ctx, status=Status.TIME_LIMIT, G0=G0, nit=0,
                                  message="time limit reached before phase 0")
    sd, lqr = prepare(ctx, scaling=scaling, G0=G0)
    ctx.sd = sd
    ctx.prove_each = sd.n <= PROVE_EACH_MAX_N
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
