"""Method ``"ilmi"``: the iterative LMI, every iterate a certified convex-step solution.

Phases 0 and 1 (:mod:`lmi_sof.solvers.lmi.phases`): LQR state feedback, then a
certified stabilising static gain from it (``start="state-feedback"``: the S-variable SDP
from ``K_lqr`` for small plants, the projected LQR gain for large ones; ``start="zero"``:
``G = 0`` or the shift continuation).

Phase 2 is a sequence of convex steps. At a linearisation point ``X`` the step is

    min_{P, G} tr(W3 P)  s.t.  A_cl(G)'P + P A_cl(G) + W1(G) + (P - X) S (P - X) + ε I <= 0,

the Schur-complement form of the convex–concave (linearised Riccati) LMI. Every
feasible ``(P, G)`` certifies ``J(G) <= tr(P W3)``. The step is solved

* ``step="riccati"`` (what ``"auto"`` chooses): exactly, by eliminating ``P`` (the
  stabilising solution of a Riccati equation) and minimising the resulting smooth
  convex function of the free gain parameters by Newton's method
  (:mod:`lmi_sof.solvers.lmi.riccati_step`), ``O(k n^3)`` per inner iteration; with
  ``D21 != 0`` (noise in the measurement, ``W3`` depends on ``G``) the objective is the
  SDP path's own tangent bound ``tr(V'(2X - P)^-1 V)``, ``V = X B_cl(G)``, eliminated the
  same way (:mod:`lmi_sof.solvers.lmi.fractional_step`); ``result.info["step_reason"]``
  says which;
* ``step="sdp"``: as an SDP (Clarabel), the plain convex–concave procedure ``X <- P``
  of the literature (the oracle of both eliminations).

Linearisation point (``linearise``) for the Riccati steps: ``"lyapunov"`` (default)
linearises at ``P_σ(G_k)``, the Lyapunov matrix of the current gain with the
strictness margin (``A_cl + σI``), the tightest point at which ``G_k`` is feasible:
the step is then a majorise–minimise step on ``J_σ``; ``"certificate"`` linearises at
the last step's certificate ``P_k`` (the classical ``X <- P``). With ``accelerate=True``
(default) the linearisation *point* is extrapolated: Anderson mixing (type II) of the sequence of
step inputs and outputs gives a gain ``x`` and the next step is linearised at
``P_σ(x)`` and started from ``x``. The accepted iterate is still the minimiser of that
convex step with that step's certificate; a step whose bound is not below the last
accepted bound is rejected (memory cleared) and the plain step is taken instead, so
the bound history is monotone.

Splitting (``tau``): the Riccati steps complete the square with ``T = τ R``
(:mod:`lmi_sof.solvers.lmi.riccati_step`, "Proximal family"): the linearisation gap
``(P - X) S (P - X)`` is divided by ``τ`` and a proximal term ``(τ - 1) C'(G - G_c)'R
(G - G_c)C`` centred at the step's start gain is added; every such step is still a
convex majorant, tight at the start. ``τ = 1`` is the classical step. On lightly damped
models with cheap control the classical gap is large: its step is short, and far from
the optimum its minimiser sits on the boundary of the step's domain, which the inner
Newton method approaches slowly. ``tau="auto"`` (default) picks, at the start of each
step, the ``τ`` with the smallest predicted contraction factor from the three parts of
that step's Hessian (:mod:`lmi_sof.solvers.lmi.splitting`; no extra solve), and at least
twice the last ``τ`` after a step whose line search met the domain boundary (halving
that floor after each step that did not). Measured (``results/ilmi_scaling.md``, classical
-> automatic): HE1-lq plain steps 1128 -> 147, HE1-h2 3356 -> 267; the aircraft 103 -> 34
steps (87 s -> 13 s); the CRM 29 steps, 48 s, where the classical step is still 21 %
above the optimum after 600 s.

Stopping rule: the accepted bound decreased by at most ``tol`` relative to the bound
over the last ``patience`` accepted steps (scale-invariant), or ``max_steps``,
``max_sdp`` or ``time_limit`` (checked between inner iterations too).

Every accepted iterate is certified by :func:`~lmi_sof.solvers.lmi.certify.certify`:
proved by :func:`lmi_sof.verify.lyapunov_certificate` (up to
:data:`~lmi_sof.solvers.lmi.phases.PROVE_EACH_MAX_N` states every iterate; the history column
``proved``, ``info["certificates"]`` the counts), otherwise checked to working precision
(Cholesky with the tolerance ``cert_rtol``); the returned certificate is always given the
rigorous test (:func:`~lmi_sof.solvers.lmi.phases.prove_returned`, ``info["certificate_proof"]``).
``result.certificate`` is that ``P`` in the problem's own coordinates and ``result.bound`` its
bound ``tr(P W3)`` rounded upwards.

Speed (all of it keeps every iterate a feasible point of its step with its own
certificate): the factorisation of ``A_cl + σI`` at a linearisation gain also gives ``J``,
the abscissa, the stability witness and the Newton–Kleinman start there
(:meth:`~lmi_sof.solvers.lmi.riccati_step.RiccatiConvexStep.linearisation`);
Newton–Kleinman runs chord corrections on a frozen factorisation; a step is solved inexactly
by the forcing rule (``forcing``); a step's first inner Hessian serves its other inner
iterations (and, near convergence, the next step); an Anderson extrapolation gets a convex step
only if its gain's cost is at most the certified bound (the merit test of a safeguarded
extrapolation: ``info["steps"]["screened"]`` counts the others, the history column ``start_J``
is the cost of each step's start gain; on the CRM one such step had cost a third of the run
before it was rejected); the run stops when an accepted step predicts a relative decrease at
most :data:`STEP_DECREMENT_TOL`.
"""

from __future__ import annotations

import numpy as np

from ...errors import OptionError
from ...result import SOFResult, Status
from ..anderson import AndersonMixer
from .certify import DEFAULT_RTOL, certify
from .fractional_step import FractionalRiccatiStep
from .lmi_blocks import ScaledData
from .phases import (
    MAX_PHASE2_FAILURES,
    RELINEARISE_FACTOR,
    Context,
    Iterate,
    finish,
    make_context,
    start_run,
)
from .riccati_step import RiccatiConvexStep, riccati_reason
from .sdp_step import ConvexConcaveSDP
from .splitting import TAU_MAX, choose_tau

__all__ = ["ilmi"]

STEPS = ("auto", "riccati", "sdp")
STARTS = ("state-feedback", "zero")

#: The identity part ``ε I`` of the Riccati-step margin, relative to ``||W1||_F`` at the
#: phase-2 start: rounding level. It pushes ``P`` towards definiteness in directions the
#: performance output does not observe (unweighted actuator or gust-filter states) but not
#: above the rounding of ``P`` (``~ n eps ||P||``) on fast hidden modes, which would need
#: 1e3-1e4 times more (1e2 times more already inflates the bound by ~1 % on the aircraft
#: model at G = 0); that is why the certificate
#: tests ``P >= 0`` relative to ``||P||`` (``cert_rtol``).
EPS_REL = 1e-14
#: Forcing rule of the inexact convex steps (option ``forcing``): a step ends once its
#: Newton decrement is at most this fraction of the decrement at its start.
FORCING = 0.3
LINEARISATIONS = ("lyapunov", "certificate")


def ilmi(problem, G0=None, *, frame=None, step: str = "auto",
         linearise: str = "lyapunov",
         accelerate: bool = True, anderson_depth: int = 5, max_steps: int = 2000,
         max_sdp: int = 300, tol: float = 1e-9, patience: int = 5,
         solver: str = "CLARABEL", margin: float = 1e-8,
         riccati_margin: float = 1e-12, definite_margin: float = EPS_REL,
         inner_tol: float = 1e-13, verbose: bool = False,
         fallback: bool = True, cao_max_outer: int = 10, scaling: bool = True,
         cert_rtol: float = DEFAULT_RTOL, solver_options: dict | None = None,
         tau: float | str = "auto", forcing: float = FORCING,
         start: str = "state-feedback") -> SOFResult:
    """Iterative-LMI SOF design: every iterate the solution of a certified convex step.

    Parameters
    ----------
    problem : SOFProblem
    G0 : (m, p) array_like, optional
        Stabilising physical start gain (phase 1 is skipped).
    start : {"state-feedback", "zero"}
        Phase 1 without ``G0``. ``"state-feedback"`` (the design card): from the LQR
        state feedback -- the S-variable SDP from ``K_lqr`` up to 40 states, above it the
        LQR gain projected onto output feedback (or the largest fraction of the way to it
        from the base gain that stabilises; :func:`~lmi_sof.solvers.lmi.phases.
        projected_state_feedback`). ``"zero"``: ``G = 0`` for an open-loop stable plant,
        the shift continuation otherwise (no LQR information).
    step : {"auto", "riccati", "sdp"}
        How each convex step is solved (module docstring). ``"auto"`` = ``"riccati"``:
        Riccati elimination of ``P`` (of the tangent-bound step when ``D21 != 0``).
    linearise : {"lyapunov", "certificate"}
        Linearisation point of the Riccati steps (module docstring); the SDP steps
        always use ``"certificate"`` (the plain convex–concave procedure).
    accelerate : bool
        Anderson extrapolation of the linearisation point (Riccati steps with
        ``linearise="lyapunov"`` only).
    anderson_depth : int
        Memory of the Anderson mixing.
    tau : float or "auto"
        Splitting ``T = τ R`` of the Riccati steps (module docstring): a number in
        ``[1, 1e4]`` fixes it (``1`` is the classical linearised step); ``"auto"``
        chooses it at the start of every step from the step's own Hessian parts
        (:func:`~lmi_sof.solvers.lmi.splitting.choose_tau`), at least twice the last
        ``τ`` after a step whose minimiser sat on its domain's boundary.
    max_steps : int
        Cap on the number of phase-2 convex steps.
    max_sdp : int
        Cap on the number of SDPs (phase 1 and SDP steps).
    tol : float
        Stop when the accepted bound decreased by at most ``tol`` relative to the bound
        over the last ``patience`` accepted steps.
    patience : int
    time_limit : float, optional
        Wall-clock budget in seconds (checked between inner iterations and passed to
        the SDP solver).
    solver : {"CLARABEL", "SCS"}
        SDP solver for phase 1 and SDP steps (SCS answers are not certificates).
    margin : float
        Strictness margin of the SDPs (relative to the LMI data, scaled coordinates).
    riccati_margin : float
        Strictness margin of the Riccati steps: the decay-rate margin
        ``σ = riccati_margin ||A_cl||_F / 2`` (``||A_cl||`` of the phase-2 start, scaled
        coordinates), i.e. ``A_cl'P + P A_cl + W1 <= -2σ P``; fixed for the run so that
        each accepted iterate is feasible for the next step (monotone bound). It makes
        every certificate strict (Cholesky without tolerance), together with ``ε I``,
        ``ε = definite_margin ||W1||``; the limit is the optimum of the cost of the plant
        shifted by ``σ`` with the state weight ``W1 + ε I``.
    definite_margin : float
        ``ε / ||W1||_F`` of the identity margin ``ε I`` (default :data:`EPS_REL`): it keeps
        ``P`` positive definite on states ``W1`` does not observe, and it inflates the
        bound by ``ε tr(W3 Y)``, ``A_cl'Y + Y A_cl + I = 0``. Measured on the aircraft
        (``sof_problem``): bound 1.7e-4 above ``J`` with the default (27 of 34 certificates
        strict, ``P`` definite), 6e-10 with ``0`` (27 certificates with ``P`` only
        semidefinite within ``cert_rtol``, each with a Hurwitz check); ``J`` is the same.
    inner_tol : float
        Newton-decrement tolerance of one Riccati step (relative to the step objective).
    forcing : float
        Forcing rule of inexact steps: a step also ends, after at least one Newton
        iteration, once its decrement is at most ``forcing`` times the decrement at its
        start (``0``: solved to ``inner_tol``). Every inner iterate is a feasible point of
        the step with its own certificate, and the step objective has decreased, so an
        inexact step is still certified and the bound still never increases.
    verbose : bool
    fallback, cao_max_outer, scaling, cert_rtol, solver_options
        As for the phase-1 machinery (:mod:`lmi_sof.solvers.lmi.phases`);
        ``cert_rtol`` is the relative tolerance ``δ`` of both Cholesky checks
        (``P + δ ||P||_F I`` and the Lyapunov inequality, balanced coordinates).

    Returns
    -------
    SOFResult
        ``G``, ``J``, ``bound`` and ``certificate`` (``P``, problem coordinates) of the
        last accepted iterate; ``history`` has one row per convex step with ``bound``
        (monotone), ``J``, ``step_bound``, ``kind`` and inner-iteration counts.
    """
    if step not in STEPS:
        raise OptionError(f"ilmi: step must be one of {STEPS}, got {step!r}")
    if linearise not in LINEARISATIONS:
        raise OptionError(f"ilmi: linearise must be one of {LINEARISATIONS}, got {linearise!r}")
    if not (tau == "auto" or (isinstance(tau, (int, float)) and not isinstance(tau, bool)
                              and 1.0 <= tau <= TAU_MAX)):
        raise OptionError(f"ilmi: tau must be 'auto' or a number in [1, {TAU_MAX:g}], "
                          f"got {tau!r}")
    if max_steps < 1 or anderson_depth < 1 or not riccati_margin >= 0 or not inner_tol > 0 \
            or not definite_margin >= 0 or not 0 <= forcing < 1:
        raise OptionError("ilmi: need max_steps >= 1, anderson_depth >= 1, riccati_margin >= 0, "
                          "definite_margin >= 0, inner_tol > 0 and 0 <= forcing < 1")
    if start not in STARTS:
        raise OptionError(f"ilmi: start must be one of {STARTS}, got {start!r}")
    ctx = make_context(problem, "ilmi", max_sdp=max_sdp, tol=tol, patience=patience,
                       frame=frame, solver=solver, margin=margin,
                       cert_rtol=cert_rtol, verbose=verbose, solver_options=solver_options)
    ctx.start = start
    sd, start, done = start_run(ctx, G0, scaling=scaling, fallback=fallback,
                                cao_max_outer=cao_max_outer)
    if done is not None:
        return done
    ctx.info["bound1"] = ctx.best.bound
    if step == "auto":
        step = "riccati"
    ctx.info["step"] = step
    ctx.info["step_reason"] = (
        "requested" if step == "sdp"
        else "D21 = 0: exact Riccati elimination of P" if riccati_reason(sd) is None
        else "D21 != 0: Riccati elimination of P in the tangent-bound (matrix-fractional) "
             "step, the SDP path's own bound (lmi_sof.solvers.lmi.fractional_step)")
    if step == "riccati":
        ctx.info.update(linearise=linearise, accelerate=bool(accelerate and
                                                             linearise == "lyapunov"))
        status, message, nit = _riccati_phase2(
            ctx, sd, linearise=linearise, accelerate=accelerate and linearise == "lyapunov",
            depth=anderson_depth, max_steps=max_steps, riccati_margin=riccati_margin,
            definite_margin=definite_margin,
            inner_tol=inner_tol, tau=tau, forcing=forcing)
    else:
        status, message, nit = _sdp_phase2(ctx, sd, start.X, max_steps=max_steps)
    return finish(ctx, status=status, message=f"{start.message}; {message}", G0=G0, nit=nit)


# ------------------------------------------------------------------ stopping rule
def _stalled(bounds: list[float], tol: float, patience: int) -> bool:
    """Relative bound decrease over the last ``patience`` accepted steps at most ``tol``."""
    if len(bounds) <= patience:
        return False
    old, new = bounds[-1 - patience], bounds[-1]
    return bool(old - new <= tol * abs(new))


# ------------------------------------------------------------------ Riccati path
#: Stop when an accepted convex step predicts (its Newton decrement at its tight start) a
#: relative decrease of the step objective of at most this: its start and its minimiser
#: are fixed points of the step map to rounding (``φ`` is resolved to ``~1e-15``).
STEP_DECREMENT_TOL = 1e-13
#: A step whose start predicts a relative decrease below this (and that needed at most two
#: inner iterations) hands its Hessian parts to the next step.
INHERIT_DECREMENT = 1e-6
#: Below this predicted relative decrease of the last step the next one keeps the Hessian
#: of its first inner iteration for the others (a modified Newton method).
FREEZE_DECREMENT = 1.0


def _certify_step(ctx: Context, sd: ScaledData, st: RiccatiConvexStep, pt, lin):
    """The certificate of a step's solution ``pt`` (``lin``: its gain's Lyapunov data)."""
    G_hat, P = sd.physical(pt.G), sd.P_physical(pt.P)
    if lin is None:  # A_cl + σI not Hurwitz: a marginal point, everything computed anew
        return certify(ctx.problem, G_hat, P, rtol=ctx.cert_rtol, state_scaling=sd.t,
                       prove=ctx.prove_each, diagnostics=False)
    witness = None
    if ctx.prove_each:
        Y = st.witness(lin)
        witness = Y / sd.t[:, None] / sd.t[None, :]
    return certify(ctx.problem, G_hat, P, rtol=ctx.cert_rtol, state_scaling=sd.t,
                   prove=ctx.prove_each, witness=witness, J=lin.J * sd.J_scale,
                   abscissa=lin.abscissa, diagnostics=False)


def _riccati_phase2(ctx: Context, sd: ScaledData, *, linearise: str, accelerate: bool,
                    depth: int, max_steps: int, riccati_margin: float, inner_tol: float,
                    definite_margin: float = EPS_REL, forcing: float = 0.0,
                    tau: float | str = "auto") -> tuple[Status, str, int]:
    G = ctx.best.Gs
    st = FractionalRiccatiStep(sd) if sd.has_d21 else RiccatiConvexStep(sd)
    Acl, _ = st.closed_loop(G)
    # decay-rate margin σ relative to ||A_cl|| (the size of the rounding in A_cl'P + P A_cl);
    # fixed for the run so that each accepted iterate is feasible for the next step
    st.shift = 0.5 * riccati_margin * float(np.linalg.norm(Acl))
    # and ε I at rounding level of W1: makes P definite where W1 does not observe
    st.eps = definite_margin * float(np.linalg.norm(st.closed_loop(G)[1]))
    ctx.info["riccati_shift"] = st.shift
    ctx.info["riccati_eps"] = st.eps
    mixer = AndersonMixer(depth) if accelerate else None
    adaptive = tau == "auto"
    tau_now = 1.0 if adaptive else float(tau)
    floor = 1.0  # lower limit of the automatic τ (raised after boundary-bound steps)

    def rule(parts):
        t, ctx.info["predicted_rate"] = choose_tau(parts)
        return min(max(t, floor), TAU_MAX)

    def point_of(lin, G) -> np.ndarray:
        # P_σ(G), or the certificate of a marginal gain (no P_σ): its P is feasible for the
        # step linearised at P itself (the classical X <- P), so the bound cannot increase
        if lin is not None:
            return lin.X
        ctx.info["certificate_linearisations"] = (
            ctx.info.get("certificate_linearisations", 0) + 1)
        return ctx.best.Ps

    bounds = [ctx.best.bound]
    best_theta = sd.theta_of(G)
    lin_best = st.linearisation(G)
    inherit, converging = None, False
    x, X, mixed = best_theta, point_of(lin_best, G), False
    start_J = ctx.best.J  # the true cost of the step's start gain x
    nit = 0
    kinds = {"plain": 0, "anderson": 0, "rejected": 0, "screened": 0}
    ctx.info["steps"] = kinds
    while True:
        if nit >= max_steps:
            return Status.MAX_ITERATIONS, f"convex-step cap {max_steps} reached", nit
        if ctx.out_of_time():
            return Status.TIME_LIMIT, f"time limit {ctx.time_limit:g} s reached", nit
        # the proximal centre is the gain whose Lyapunov matrix X is (or the last iterate,
        # whose certificate X is): the step is tight there, so the bound cannot increase
        center = sd.gain_of(x if linearise == "lyapunov" else best_theta)
        st.set_point(X, center=center, tau=tau_now)
        sol = st.minimise(x, rtol=inner_tol, expired=ctx.out_of_time,
                          choose_tau=rule if adaptive else None, forcing=forcing,
                          freeze_hessian=converging, parts=inherit)
        nit += 1
        ctx.info["nlyap"] = st.nsolve + st.nschur
        if sol.expired:
            return (Status.TIME_LIMIT, f"time limit {ctx.time_limit:g} s reached inside a "
                    "convex step", nit)
        pt = sol.point
        # near convergence the step's Hessian parts change little from step to step: the
        # next step starts with these (renewed inside the step if they give no descent)
        inherit = (sol.parts if sol.parts is not None and sol.inner_iterations <= 2
                   and sol.start_decrement <= INHERIT_DECREMENT * abs(pt.phi) else None)
        # far from the fixed point the step objective is far from quadratic: exact Newton;
        # close to it the first Hessian of a step serves its few inner iterations
        converging = bool(sol.start_decrement <= FREEZE_DECREMENT * abs(pt.phi))
        kind = "anderson" if mixed else "plain"
        cert = lin_new = None
        if pt.feasible and (not mixed or pt.phi * sd.J_scale <= bounds[-1]):
            lin_new = st.linearisation(pt.G)
            cert = _certify_step(ctx, sd, st, pt, lin_new)
            if not cert.ok:
                ctx.n_violations += 1
                ctx.max_violation = max(ctx.max_violation, max(cert.riccati_residual, 0.0))
                _row(ctx, nit, sol, cert, kind, False, start_J)
                return (Status.UNCERTIFIED, f"convex step {nit}: its certificate failed the "
                        f"Cholesky check ({cert.message}); returning the last certified "
                        "iterate", nit)
        if cert is None or cert.bound > bounds[-1]:
            _row(ctx, nit, sol, cert, "rejected" if mixed else kind, False, start_J)
            if not mixed:
                # a plain step from the last accepted point cannot increase the bound
                # except by rounding: the bound has reached its floating-point floor
                why = (sol.message if cert is None else
                       f"the plain step did not lower the bound (by {cert.bound - bounds[-1]:.3g},"
                       " rounding level)")
                return Status.CONVERGED, f"no further decrease after {nit} steps: {why}", nit
            kinds["rejected"] += 1
            mixer.reset()
            x, mixed, start_J = best_theta, False, ctx.best.J
            X = point_of(lin_best, sd.gain_of(x))
            st.use(lin_best)
            continue
        kinds[kind] += 1
        if not sol.converged:
            ctx.info["inexact_steps"] = ctx.info.get("inexact_steps", 0) + 1
        ctx.accept(Iterate(Gs=pt.G, Ps=pt.P, G_hat=sd.physical(pt.G), bound=cert.bound,
                           J=cert.J, cert=cert, P_phys=sd.P_physical(pt.P)))
        bounds.append(cert.bound)
        lin_best = lin_new
        _row(ctx, nit, sol, cert, kind, True, start_J)
        if adaptive:
            # a step whose line search left the domain had its minimiser at the domain's
            # boundary: the linearisation gap, not the curvature, limited it
            floor = 2.0 * sol.tau if sol.infeasible_trials else max(1.0, floor / 2.0)
        tx = pt.theta
        # an accepted step tight at its start x (X = P_σ(x)) whose Newton decrement there
        # is at rounding level: x, and the step's minimiser, are fixed points of the map
        if sol.start_decrement <= STEP_DECREMENT_TOL * abs(pt.phi):
            return (Status.CONVERGED, f"the convex step from its start predicts a "
                    f"relative decrease {sol.start_decrement / abs(pt.phi):.2g} <= "
                    f"{STEP_DECREMENT_TOL:g} ({nit} steps: {kinds})", nit)
        if _stalled(bounds, ctx.tol, ctx.patience):
            return (Status.CONVERGED, f"bound decreased by at most {ctx.tol:g} (relative) over "
                    f"{ctx.patience} convex steps ({nit} steps: {kinds})", nit)
        if linearise == "certificate":
            best_theta, x, X, mixed, start_J = tx, tx, pt.P, False, ctx.best.J
            continue
        nxt = mixer.push(x, tx) if mixer is not None else None
        best_theta = tx
        if nxt is not None:
            lin_mix = st.linearisation(sd.gain_of(nxt))
            # the safeguard of the extrapolation (its merit test): a mixed gain whose own
            # cost is above the bound already certified is not worth a convex step (on the
            # CRM one such step cost a third of the run, 12 inner iterations, and was
            # rejected); the plain step from the last iterate runs instead
            if lin_mix is not None and lin_mix.J * sd.J_scale <= bounds[-1]:
                x, X, mixed, start_J = nxt, lin_mix.X, True, lin_mix.J * sd.J_scale
                continue
            kinds["screened"] += 1
            mixer.reset()
        x, mixed, start_J = best_theta, False, ctx.best.J
        X = point_of(lin_best, sd.gain_of(x))
        st.use(lin_best)


def _row(ctx: Context, nit: int, sol, cert, kind: str, accepted: bool,
         start_J: float) -> None:
    best = ctx.best
    pt = sol.point
    row = {
        "phase": "riccati", "iteration": nit, "nsdp": ctx.nsdp,
        "bound": best.bound, "J": best.J,
        "step_bound": cert.bound if cert is not None else np.nan,
        "step_J": cert.J if cert is not None else np.nan,
        "sdp_bound": np.nan, "sdp_J": np.nan,
        "violation": cert.violation if cert is not None else np.nan,
        "accepted": accepted, "kind": kind, "step": "riccati",
        # the true cost of the gain the step started from (an extrapolated gain's for an
        # Anderson step, which is tried only if it is at most the certified bound)
        "start_J": start_J,
        "inner_iterations": sol.inner_iterations, "evaluations": sol.evaluations,
        "decrement": sol.decrement, "feasible": pt.feasible,
        # the Newton decrement relative to the step objective (both in scaled units)
        "decrement_rel": sol.decrement / max(abs(pt.phi), 1e-300),
        "start_decrement_rel": sol.start_decrement / max(abs(pt.phi), 1e-300),
        # the step was solved to the inner tolerance (False: inner cap or rounding floor)
        "inner_converged": bool(sol.converged),
        "sdp_time": 0.0, "solver_time": None, "solver_status": "none",
        "solver_iterations": 0, "time": ctx.elapsed(), "retry": None, "margin_level": 0,
        "nlyap": ctx.info.get("nlyap", 0),
        "proved": bool(cert.proved) if cert is not None else False,
        "certificate": cert.level if cert is not None else "none",
        "tau": sol.tau,
    }
    ctx.history.append(row)
    if ctx.verbose:
        print(f"[ilmi] riccati {nit:5d} {kind:>8s} bound {best.bound:.12g} J {best.J:.12g} "
              f"inner {sol.inner_iterations} ev {sol.evaluations} out {sol.infeasible_trials} "
              f"tau {sol.tau:.3g} "
              f"t {row['time']:.2f}s")


# ------------------------------------------------------------------ SDP path
def _sdp_phase2(ctx: Context, sd: ScaledData, X: np.ndarray, *, max_steps: int
                ) -> tuple[Status, str, int]:
    """The plain convex–concave procedure with SDP steps, ``X <- P`` (every iterate certified)."""
    step = ConvexConcaveSDP(sd, margin=ctx.margin, solver=ctx.solver, settings=ctx.settings,
                            mode="ccp")
    nit = fails = 0
    bounds = [ctx.best.bound]
    while True:
        if nit >= max_steps:
            return Status.MAX_ITERATIONS, f"convex-step cap {max_steps} reached", nit
        if (stop := ctx.budget_stop()) is not None:
            return *stop, nit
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
            claimed = out.status == "optimal"
            Ps, cert = ctx.repair(sd, Gs, Ps, claimed=claimed)
            if not ctx.acceptable(cert):
                ctx.record(phase="ccp", out=out, cert=cert, accepted=False)
                if claimed:
                    return (Status.UNCERTIFIED,
                            f"phase-2 SDP {nit}: the answer failed the numpy re-check "
                            f"({cert.message}); returning the last certified iterate", nit)
                why = f"phase-2 SDP {nit}: inaccurate answer failed the re-check"
        if why is not None:
            fails += 1
            best = ctx.best
            X_new = sd.inflated_lyapunov(best.Gs, ctx.margin * RELINEARISE_FACTOR ** fails)
            if fails >= MAX_PHASE2_FAILURES or X_new is None:
                return (Status.SOLVER_ERROR, f"{why}; {fails} phase-2 failures in a row; "
                        "returning the best certified iterate", nit)
            ctx.info.setdefault("phase2_restarts", []).append({"nsdp": ctx.nsdp, "reason": why})
            X = X_new
            continue
        fails = 0
        accepted = ctx.offer(sd, Gs, Ps, cert)
        ctx.record(phase="ccp", out=out, cert=cert, accepted=accepted, step="sdp",
                   iteration=nit, kind="plain")
        if accepted:
            bounds.append(ctx.best.bound)
        X = Ps
        if _stalled(bounds, ctx.tol, ctx.patience):
            return (Status.CONVERGED, f"bound decreased by at most {ctx.tol:g} (relative) over "
                    f"{ctx.patience} SDP steps", nit)
