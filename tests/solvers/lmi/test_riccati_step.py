"""The Riccati elimination of the convex step: same step as the SDP, exact derivatives."""

from __future__ import annotations

import numpy as np
import pytest
from sof_fixtures import check_step_derivatives

import lmi_sof
from lmi_sof.bounds import lqr_solution
from lmi_sof.lyapunov import closed_loop_factorization
from lmi_sof.solvers.lmi.lmi_blocks import CLARABEL_SETTINGS, scale_problem
from lmi_sof.solvers.lmi.riccati_step import RiccatiConvexStep, riccati_reason
from lmi_sof.solvers.lmi.sdp_step import ConvexConcaveSDP

# tight settings: the oracle must be more accurate than the comparison tolerance
TIGHT = dict(CLARABEL_SETTINGS, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)


def _setup(n, m, p, seed, shrink):
    prob = lmi_sof.models.random_problem(n, m, p, seed=seed)
    lqr = lqr_solution(prob)
    sd = scale_problem(prob, J_lqr=lqr.J, X_lqr=lqr.X)
    ref = lmi_sof.solve(prob, "newton")
    # a stabilising gain away from the optimum, and its (inflated) Lyapunov matrix as X
    G = sd.to_scaled_gain(prob.transformed_gain(ref.G)) * shrink
    X = sd.inflated_lyapunov(G, 1e-8)
    assert X is not None
    return sd, G, X


@pytest.mark.parametrize("spec", [(3, 1, 2, 0, 0.7), (4, 1, 2, 1, 0.8), (5, 2, 2, 2, 0.7),
                                  (6, 2, 3, 3, 0.9)])
def test_riccati_step_equals_sdp_step(spec):
    n, m, p, seed, shrink = spec
    sd, G, X = _setup(n, m, p, seed, shrink)
    sdp = ConvexConcaveSDP(sd, margin=1e-8, solver="CLARABEL", settings=TIGHT, mode="ccp")
    sdp.set_point(X)
    out = sdp.sdp.solve()
    assert out.solved
    Gs, Ps = sdp.solution()
    step = RiccatiConvexStep(sd, eps=float(sdp.eps.value))  # the SDP's own margin
    step.set_point(X)
    sol = step.minimise(sd.theta_of(G))
    assert sol.converged, sol.message
    P = sol.point.P
    assert np.linalg.norm(P - Ps) <= 1e-6 * np.linalg.norm(Ps)
    assert np.linalg.norm(sol.point.G - Gs) <= 1e-5 * np.linalg.norm(Gs)
    # same optimal value; the exact step is never worse than the interior-point answer
    assert sol.point.phi == pytest.approx(out.value, rel=1e-8)
    # the eliminated P satisfies the step's inequality with equality up to D S D >= 0
    Acl, W1 = step.closed_loop(sol.point.G)
    D = P - X
    R = Acl.T @ P + P @ Acl + W1 + step.eps * np.eye(n) + D @ step.S @ D
    assert np.abs(R).max() <= 1e-9 * (np.abs(Acl).max() * np.abs(P).max() + np.abs(W1).max())


def test_gradient_and_hessian_match_finite_differences():
    sd, G, X = _setup(5, 2, 2, 2, 0.7)
    step = RiccatiConvexStep(sd, eps=1e-10)
    step.set_point(X)
    check_step_derivatives(step, sd.theta_of(G))


def test_infeasible_gain_has_infinite_step_objective():
    sd, G, X = _setup(4, 1, 2, 1, 0.8)
    step = RiccatiConvexStep(sd, eps=0.0)
    step.set_point(X)
    Acl, _ = step.closed_loop(G)
    # a gain that destabilises the loop is outside the step's domain
    big = sd.theta_of(G) + 1e3 * np.ones(sd.k)
    assert not step.evaluate(big).feasible
    assert step.evaluate(big).phi == np.inf


def test_reason_when_noise_enters_the_measurement():
    base = lmi_sof.models.helicopter("lq")
    prob = lmi_sof.SOFProblem(A=base.A, B=base.B, C=base.C, B1=base.B1, C1=base.C1,
                              D11=base.D11, D12=base.D12, D21=np.array([[0.3, 0, 0, 0.2]]),
                              Dyu=None, mask=None, setting="stochastic", feedthrough="ignore")
    sd = scale_problem(prob)
    assert "D21" in riccati_reason(sd)
    assert riccati_reason(scale_problem(base)) is None
    with pytest.raises(ValueError):
        RiccatiConvexStep(sd, eps=0.0)


def _proximal_sdp(sd, X, Gc, tau, eps):
    """The convex step with the splitting ``T = τ R`` written out as an SDP (the oracle).

    ``[[Ω, Ψ_T'], [Ψ_T, -T]] <= 0`` with ``Ψ_T = B'P + N' - T G C`` and
    ``Ω = A'P + PA + Qxx - F(PB + N)' - (PB + N)F' + F T F' + lin_Kc(K'(R - T)K) + εI``,
    ``F = (XB + N) T^-1``: its Schur complement is
    ``A_cl'P + P A_cl + W1 + (P - X)B T^-1 B'(P - X) + (K - Kc)'(T - R)(K - Kc) + εI``.
    """
    import cvxpy as cp

    n, m, p = sd.n, sd.m, sd.p
    T = tau * sd.Quu
    P = cp.Variable((n, n), symmetric=True)
    G = cp.Variable((m, p))
    F = (X @ sd.B + sd.Qxu) @ np.linalg.inv(T)
    M = P @ sd.B + sd.Qxu
    K, Kc = G @ sd.C, Gc @ sd.C
    RT = sd.Quu - T
    lin = Kc.T @ RT @ K
    Om = (sd.A.T @ P + P @ sd.A + sd.Qxx - F @ M.T - M @ F.T + F @ T @ F.T
          + lin + lin.T - Kc.T @ RT @ Kc + eps * np.eye(n))
    Psi = sd.B.T @ P + sd.Qxu.T - T @ K
    L = cp.bmat([[Om, Psi.T], [Psi, -T]])
    cons = [0.5 * (L + L.T) << 0]
    prob = cp.Problem(cp.Minimize(cp.trace(sd.B1 @ sd.B1.T @ P)), cons)
    prob.solve(solver="CLARABEL", **TIGHT)
    return prob.value, G.value, P.value


@pytest.mark.parametrize("spec", [(4, 1, 2, 1, 0.8), (5, 2, 2, 2, 0.7)])
def test_proximal_step_equals_its_sdp(spec):
    """``τ > 1``: the Riccati elimination still solves the convex step exactly."""
    n, m, p, seed, shrink = spec
    sd, G, X = _setup(n, m, p, seed, shrink)
    tau, eps = 4.0, 1e-9
    step = RiccatiConvexStep(sd, eps=eps)
    step.set_point(X, center=G, tau=tau)
    sol = step.minimise(sd.theta_of(G))
    assert sol.converged, sol.message
    value, Gsdp, Psdp = _proximal_sdp(sd, X, G, tau, eps)
    assert sol.point.phi == pytest.approx(value, rel=1e-7)
    assert np.linalg.norm(sol.point.G - Gsdp) <= 1e-4 * np.linalg.norm(Gsdp)
    assert np.linalg.norm(sol.point.P - Psdp) <= 1e-5 * np.linalg.norm(Psdp)
    # a different step from the plain one (the proximal term is active)
    plain = RiccatiConvexStep(sd, eps=eps)
    plain.set_point(X)
    assert np.linalg.norm(plain.minimise(sd.theta_of(G)).point.G - sol.point.G) > \
        1e-3 * np.linalg.norm(Gsdp)


def test_proximal_step_derivatives_and_majorisation():
    """Gradient/Hessian of the ``τ`` step by finite differences; the step majorises ``J``."""
    sd, G, X = _setup(5, 2, 2, 2, 0.7)
    step = RiccatiConvexStep(sd, eps=1e-10)
    Gc = 0.9 * G
    step.set_point(X, center=Gc, tau=3.0)
    pt = check_step_derivatives(step, sd.theta_of(G))
    # the eliminated P satisfies the true Lyapunov inequality: tr(W3 P) >= J(G)
    Acl, W1 = step.closed_loop(pt.G)
    Lam = np.linalg.eigvalsh(Acl.T @ pt.P + pt.P @ Acl + W1)
    assert Lam.max() <= 1e-10 * np.abs(W1).max()
    with pytest.raises(ValueError, match="tau"):
        step.set_point(X, tau=0.5)
    with pytest.raises(ValueError, match="centre"):
        step.set_point(X, tau=2.0)


def test_domain_refuses_an_indefinite_certificate(monkeypatch):
    """The domain test is ``P- > 0`` up to rounding only: a Riccati solution whose ``P-`` has
    an eigenvalue ``-1e-8`` relative (a closed loop unstable on a mode the weights barely
    see) is outside the step's domain, however Newton-Kleinman got there."""
    sd, G, X = _setup(4, 1, 2, 1, 0.8)
    step = RiccatiConvexStep(sd, eps=0.0)
    step.set_point(X)
    lam, V = np.linalg.eigh(X)
    scale = np.trace(X) / sd.n
    for rel, feasible in ((-1e-8, False), (-1e-4, False), (1e-8, True)):
        P = (V * np.concatenate([[rel * scale], lam[1:]])) @ V.T
        monkeypatch.setattr(step, "riccati", lambda G, D0=None, P=P: (P - X, None, 1))
        assert step.evaluate(sd.theta_of(G)).feasible is feasible


def test_derivatives_at_an_axis_mode_use_the_schur_form(monkeypatch):
    """The modal form of a matrix with an eigenvalue at or right of the axis keeps only the
    spectrum, but the step's gradient and Hessian still solve with ``Ã`` there (the CRM's
    ILMI ended ``solver_error``): they must come from the Schur form instead."""
    n, m, p = 30, 2, 3                 # n >= MODAL_MIN_N: the automatic path tries the modal form
    rng = np.random.default_rng(0)
    # +1e-9 instead of the CRM's rounding-level axis modes: the same branch, on any LAPACK
    lam = np.concatenate([-np.linspace(0.5, 3.0, n - 1), [1e-9]])
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    T = np.diag(2.0 ** np.round(np.linspace(-10, 10, n)))   # graded: balancing changes it
    A = T @ Q @ np.diag(lam) @ Q.T @ np.linalg.inv(T)
    prob = lmi_sof.SOFProblem.lq(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
                                 np.eye(n), np.eye(m), np.eye(n))
    # unscaled: the scaling balances A itself, and the modal form of a balanced matrix is
    # never tried (Ã = A_cl + S D- is not balanced on the CRM)
    sd = scale_problem(prob, scaling=False)
    theta = np.zeros(sd.k)
    assert not np.any(sd.gain_of(theta))                    # Ã = A at this point
    assert closed_loop_factorization(sd.A).V is None         # the premise: spectrum only

    def grad_hess(path):
        step = RiccatiConvexStep(sd)
        step.path = path
        step.set_point(np.eye(n))
        # D- = 0, so P- = X > 0: a feasible point whose Ã is A
        monkeypatch.setattr(step, "riccati", lambda G, D0=None: (np.zeros((n, n)), None, 1))
        pt = step.evaluate(theta)
        assert pt.feasible
        return step.grad(pt), step.hess(pt), pt.lyap.kind

    g, H, kind = grad_hess("auto")
    g_ref, H_ref, _ = grad_hess("schur")
    assert kind == "schur"
    np.testing.assert_array_equal(g, g_ref)
    np.testing.assert_array_equal(H, H_ref)
    assert np.all(np.isfinite(g)) and np.all(np.isfinite(H))


def test_a_tau_chosen_at_the_start_re_solves_an_untight_start():
    """``choose_tau`` at a start where ``X`` is not ``P(θ0)`` (``D- != 0``): ``φ_X`` depends
    on ``τ`` there, so the first inner step is that of the step built with the chosen ``τ``."""
    sd, G, _ = _setup(5, 2, 2, 2, 0.7)
    X = 1.5 * sd.inflated_lyapunov(G, 1e-8)  # far from tight: D- is of the size of X
    theta = sd.theta_of(G)
    chosen = RiccatiConvexStep(sd, eps=1e-10)
    chosen.set_point(X, center=G, tau=1.0)
    a = chosen.minimise(theta, maxit=1, choose_tau=lambda parts: 4.0)
    fixed = RiccatiConvexStep(sd, eps=1e-10)
    fixed.set_point(X, center=G, tau=4.0)
    b = fixed.minimise(theta, maxit=1)
    assert a.tau == b.tau == 4.0
    assert np.linalg.norm(a.point.D) > 0.1 * np.linalg.norm(X)
    assert a.point.phi == pytest.approx(b.point.phi, rel=1e-12)
    np.testing.assert_allclose(a.point.theta, b.point.theta, rtol=1e-9, atol=1e-12)
