"""Method ``"ilmi-ls"``: convex–concave SDP steps accelerated by a line search on the true cost.

This is a hybrid, named as such: *SDP-preconditioned descent*. Phases 0 and 1 are those
of ``"ilmi"`` (:mod:`lmi_sof.solvers.lmi.phases`). In phase 2 each convex–concave SDP
answer ``G_{k+1} = T(G_k)`` is treated as one step of a fixed-point map; the next gain
is the best, by the **true** cost ``J`` (a Lyapunov solve each), of

* the SDP's own answer (certified by the SDP's ``P``),
* an Anderson-extrapolated gain (memory 4) of the map,
* a doubling line search ``G_k + ω (G_{k+1} - G_k)``, ω = 2, 4, ...

A point that comes from the extrapolation or the line search is **not** the solution
of a convex step: its certificate is its own Lyapunov matrix (inflated by ``10 margin
Y``, ``A_cl'Y + Y A_cl = -I``), and the next SDP is linearised there. The history column
``step`` says where each accepted point came from (``sdp``, ``anderson``, ``+ls``); in
audited runs most accepted points came from the line search. When the bound stalls at a
point where a Newton step on the true cost would still lower ``J`` (the Hessian test of
:func:`~lmi_sof.solvers.lmi.phases.predicted_decrease`), the Riccati margin is reduced
and the iteration goes on. The genuine scheme, every iterate a convex-step solution,
is method ``"ilmi"``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ...cost import cost
from ...result import SOFResult, Status
from ..anderson import AndersonMixer
from .certify import DEFAULT_RTOL
from .lmi_blocks import ScaledData
from .phases import (
    MARGIN_REDUCTION,
    MAX_MARGIN_REDUCTIONS,
    MAX_PHASE2_FAILURES,
    RELINEARISE_FACTOR,
    STATIONARITY_TOL,
    Context,
    finish,
    make_context,
    predicted_decrease,
    sdp_size_stop,
    start_run,
)
from .sdp_step import ConvexConcaveSDP

__all__ = ["ilmi_ls"]

#: Memory of the Anderson mixing of the SDP step map (its candidate is judged by the
#: true cost and kept only if it lowers it; the memory is cleared otherwise).
ANDERSON_DEPTH = 4


def ilmi_ls(problem, G0=None, *, frame=None, max_sdp: int = 300, tol: float = 1e-7,
            patience: int = 3,
            solver: str = "CLARABEL", margin: float = 1e-8,
            verbose: bool = False, fallback: bool = True, cao_max_outer: int = 10,
            scaling: bool = True, cert_rtol: float = DEFAULT_RTOL,
            solver_options: dict | None = None, sdp_max_n: int = 60) -> SOFResult:
    """SDP-preconditioned descent: convex–concave SDP steps, Anderson + line search on ``J``.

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
        Relative tolerance of the Cholesky check of the Lyapunov inequality
        (:func:`~lmi_sof.solvers.lmi.certify.certify`).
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
    ctx = make_context(problem, "ilmi-ls", max_sdp=max_sdp, tol=tol, patience=patience,
                       frame=frame, solver=solver, margin=margin,
                       cert_rtol=cert_rtol, verbose=verbose, solver_options=solver_options)
    if (done := sdp_size_stop(ctx, G0, sdp_max_n)) is not None:
        return done
    sd, start, done = start_run(ctx, G0, scaling=scaling, fallback=fallback,
                                cao_max_outer=cao_max_outer)
    if done is not None:
        return done
    ctx.info["bound1"] = ctx.best.bound
    status, message, nit = _phase2(ctx, sd, start.X, accelerate=True)
    # where the accepted points came from: an SDP certificate, or the extrapolation /
    # line search on J (certified by their own Lyapunov matrix)
    src: dict = {}
    for row in ctx.history:
        if row.get("phase") == "ccp" and row.get("accepted"):
            key = "sdp" if row.get("step") == "sdp" else "line search / extrapolation"
            src[key] = src.get(key, 0) + 1
    ctx.info["accepted_points"] = src
    return finish(ctx, status=status, message=f"{start.message}; {message}", G0=G0, nit=nit)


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
    step = ConvexConcaveSDP(sd, margin=ctx.margin, solver=ctx.solver, settings=ctx.settings,
                       mode="ccp")
    aa = AndersonMixer(ANDERSON_DEPTH)
    G_cur = ctx.best.Gs
    nit = fails = 0
    while True:
        if (stop := ctx.budget_stop()) is not None:
            return *stop, nit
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
            Ps, cert = ctx.repair(sd, Gs, Ps, claimed=claimed)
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
            th_aa = aa.push(th_cur, th_new)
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
            X_cert, cert_l = ctx.lyapunov_certificate(sd, G_next)
            if X_lin is None or X_cert is None:  # cannot happen for a finite J; be safe
                X_lin, G_next, kind = Ps, Gs, "sdp"
            else:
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


