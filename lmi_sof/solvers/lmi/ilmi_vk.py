"""The plain P–K (V–K) alternation, method ``"ilmi-vk"``.

Same phases 0 and 1 as ``"ilmi"`` (:mod:`lmi_sof.solvers.lmi.phases`); then alternate two SDPs:

* **P-step** (``G`` fixed): ``min tr(P W3(G))`` s.t. ``A_cl'P + P A_cl + W1(G) <= -εI``,
  ``P >= εI`` — the certified bound of ``G`` (essentially its Lyapunov cost);
* **K-step** (``P`` fixed): ``min t`` s.t. ``A_cl(G)'P + P A_cl(G) + W1(G) <= tI``, in the
  Schur form ``[[A'P + PA + Qxx - (PB + N)R^-1(PB + N)' - tI, Ψ'], [Ψ, -R]] <= 0``.

With ``P`` fixed the bound ``tr(P W3)`` does not depend on ``G`` (for ``D21 = 0``), so
the K-step can only maximise the slack of the Lyapunov inequality; the next P-step
turns that slack into a lower bound. The bound is monotone, but the iteration
stalls at non-stationary points (Hassibi–How–Boyd 1999): it is here to show
*why* the convex–concave step of ``"ilmi"`` is needed.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from ...result import SOFResult, Status
from .certify import DEFAULT_RTOL
from .lmi_blocks import SDP, ScaledData, sym
from .phases import Context, finish, make_context, sdp_size_stop, start_run

__all__ = ["ilmi_vk"]


class _PStep:
    """Lyapunov-inequality SDP in ``P`` for a fixed gain (parameters ``A_cl, W1, W3``)."""

    def __init__(self, sd: ScaledData, *, margin: float, solver: str, settings: dict):
        n = sd.n
        self.sd, self.margin = sd, margin
        self.P = P = cp.Variable((n, n), symmetric=True)
        self.Acl = cp.Parameter((n, n))
        self.W1 = cp.Parameter((n, n), symmetric=True)
        self.W3 = cp.Parameter((n, n), symmetric=True)
        self.eps = cp.Parameter(nonneg=True)
        PA = P @ self.Acl
        cons = [sym(PA + PA.T + self.W1) << -self.eps * np.eye(n), P >> margin * np.eye(n)]
        self.sdp = SDP(cp.Problem(cp.Minimize(cp.trace(self.W3 @ P)), cons), solver=solver,
                       settings=settings, name="VK-P")

    def set_gain(self, Gs: np.ndarray) -> None:
        Acl, W1, W3 = self.sd.closed_loop(Gs)
        self.Acl.value, self.W1.value, self.W3.value = Acl, W1, 0.5 * (W3 + W3.T)
        self.eps.value = self.margin * (1.0 + np.linalg.norm(W1, 2))


class _KStep:
    """Gain SDP for a fixed ``P`` (parameters ``P``, ``A'P + PA`` and ``(PB+N)R^-1(PB+N)'``)."""

    def __init__(self, sd: ScaledData, *, solver: str, settings: dict):
        n = sd.n
        self.sd = sd
        self.theta = cp.Variable(sd.k)
        self.t = cp.Variable()
        self.P = cp.Parameter((n, n), symmetric=True)
        self.APA = cp.Parameter((n, n), symmetric=True)
        self.HP = cp.Parameter((n, n), symmetric=True)
        Gs = sd.gain_expr(self.theta)
        Psi = sd.B.T @ self.P + sd.Qxu.T - sd.Quu @ Gs @ sd.C
        M = cp.bmat([[self.APA + sd.Qxx - self.HP - self.t * np.eye(n), Psi.T],
                     [Psi, -sd.Quu]])
        self.sdp = SDP(cp.Problem(cp.Minimize(self.t), [sym(M) << 0]), solver=solver,
                       settings=settings, name="VK-K")

    def set_P(self, Ps: np.ndarray) -> None:
        sd = self.sd
        PBN = Ps @ sd.B + sd.Qxu
        APA = sd.A.T @ Ps + Ps @ sd.A
        HP = PBN @ sd.Rinv @ PBN.T
        self.P.value = Ps
        self.APA.value = 0.5 * (APA + APA.T)
        self.HP.value = 0.5 * (HP + HP.T)

    def gain(self) -> np.ndarray:
        return self.sd.gain_of(np.asarray(self.theta.value, dtype=float).ravel())


def ilmi_vk(problem, G0=None, *, frame=None, max_sdp: int = 300, tol: float = 1e-7,
            patience: int = 3,
            solver: str = "CLARABEL", margin: float = 1e-8,
            verbose: bool = False, fallback: bool = True, cao_max_outer: int = 10,
            scaling: bool = True, cert_rtol: float = DEFAULT_RTOL,
            solver_options: dict | None = None, sdp_max_n: int = 60) -> SOFResult:
    """Plain P–K alternation after the ``ilmi`` initialisation (see the module docstring).

    Parameters are those of :func:`lmi_sof.solvers.lmi.hybrid.ilmi_ls`;
    ``max_sdp`` counts both SDPs of an alternation, ``tol``/``patience`` apply to the
    bound after each P-step.

    Returns
    -------
    SOFResult
        As for ``"ilmi"``; history phases ``vk-P`` (with the certified bound) and ``vk-K``.
    """
    ctx = make_context(problem, "ilmi-vk", max_sdp=max_sdp, tol=tol, patience=patience,
                       frame=frame, solver=solver, margin=margin,
                       cert_rtol=cert_rtol, verbose=verbose, solver_options=solver_options)
    if (done := sdp_size_stop(ctx, G0, sdp_max_n)) is not None:
        return done
    sd, start, done = start_run(ctx, G0, scaling=scaling, fallback=fallback,
                                cao_max_outer=cao_max_outer)
    if done is not None:
        return done
    status, message, nit = _alternate(ctx, sd)
    return finish(ctx, status=status, message=f"{start.message}; {message}", G0=G0, nit=nit)


def _alternate(ctx: Context, sd: ScaledData) -> tuple[Status, str, int]:
    pstep = _PStep(sd, margin=ctx.margin, solver=ctx.solver, settings=ctx.settings)
    kstep = _KStep(sd, solver=ctx.solver, settings=ctx.settings)
    Gs, Ps = ctx.best.Gs, ctx.best.Ps
    nit = 0
    while True:
        for phase in ("vk-P", "vk-K"):
            if (stop := ctx.budget_stop()) is not None:
                return *stop, nit
            if phase == "vk-P":
                pstep.set_gain(Gs)
                out = ctx.run_sdp(pstep.sdp, phase=phase)
            else:
                kstep.set_P(Ps)
                out = ctx.run_sdp(kstep.sdp, phase=phase)
            if not out.solved:
                ctx.record(phase=phase, out=out, cert=None, accepted=False)
                if ctx.out_of_time():
                    return Status.TIME_LIMIT, f"time limit {ctx.time_limit:g} s reached", nit
                return (Status.SOLVER_ERROR,
                        f"{phase} SDP failed (status {out.status}"
                        + (f": {out.error}" if out.error else "")
                        + "); returning the last certified iterate", nit)
            if phase == "vk-P":
                nit += 1
                Ps = np.asarray(pstep.P.value, dtype=float)
                Ps = 0.5 * (Ps + Ps.T)
                claimed = out.status == "optimal"
                cert = ctx.check(sd, Gs, Ps, claimed=claimed)
                if not ctx.acceptable(cert):
                    ctx.record(phase=phase, out=out, cert=cert, accepted=False)
                    status = Status.UNCERTIFIED if claimed else Status.SOLVER_ERROR
                    return (status, f"P-step {nit}: the answer failed the numpy re-check "
                                    f"({cert.message}); returning the last certified iterate",
                            nit)
                accepted = ctx.offer(sd, Gs, Ps, cert)
                ctx.record(phase=phase, out=out, cert=cert, accepted=accepted, step="sdp")
                if ctx.converged("vk-P"):
                    return (Status.CONVERGED,
                            f"bound decreased by less than {ctx.tol:g} (relative) over "
                            f"{ctx.patience} P-steps (the P-K alternation stalls at "
                            "non-stationary points: compare with method 'ilmi')", nit)
            else:
                Gs = kstep.gain()
                ctx.record(phase=phase, out=out, cert=None, accepted=True,
                           slack=float(kstep.t.value))
