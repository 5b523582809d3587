"""Trust-region Newton: the exact subproblem against brute force, and the safeguards."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

import lmi_sof
from comparisons.starts import make_start
from lmi_sof.cost import CostModel
from lmi_sof.solvers.descent.directions import newton_direction
from lmi_sof.solvers.descent.loop import Direction, Metric, descent
from lmi_sof.solvers.descent.trust_region import solve_subproblem, trust_region_descent


def _model(H, g, p):
    return float(g @ p + 0.5 * p @ H @ p)


def _brute_force(H, g, radius, metric=None, n_angle=400_000):
    """Minimum of the quadratic model over the (metric) disc, k = 2.

    The minimiser is the interior stationary point (``H`` positive definite, inside) or on
    the boundary circle, which is sampled densely.
    """
    t = np.linspace(0.0, 2 * np.pi, n_angle, endpoint=False)
    q = radius * np.stack([np.cos(t), np.sin(t)])
    p = q if metric is None else metric.V @ (q / metric.s[:, None])
    best = float(np.min(g @ p + 0.5 * np.einsum("ij,ij->j", p, H @ p)))
    if np.all(np.linalg.eigvalsh(H) > 0):
        pN = -np.linalg.solve(H, g)
        nN = np.linalg.norm(pN if metric is None else metric.s * (metric.V.T @ pN))
        if nN <= radius:
            best = min(best, _model(H, g, pN))
    return best


CASES = {
    # name: (H, g, radius)
    "interior": (np.array([[4.0, 1.0], [1.0, 3.0]]), np.array([1.0, -2.0]), 10.0),
    "boundary-convex": (np.array([[4.0, 1.0], [1.0, 3.0]]), np.array([1.0, -2.0]), 0.2),
    "boundary-indefinite": (np.array([[2.0, 0.5], [0.5, -3.0]]), np.array([1.0, 0.7]), 0.8),
    "hard": (np.diag([-2.0, 1.0]), np.array([0.0, 0.5]), 2.0),
    "near-hard": (np.diag([-2.0, 1.0]), np.array([1e-7, 0.5]), 2.0),
}


@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("scaled", [False, True])
def test_subproblem_step_is_the_global_minimiser(name, scaled):
    H, g, radius = CASES[name]
    met = None
    if scaled:  # a non-Euclidean metric M = V diag(s^2) V'
        a = 0.6
        V = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        met = Metric(V, np.array([0.5, 3.0]))
    st = solve_subproblem(H, g, radius, metric=met)
    norm = np.linalg.norm(st.p if met is None else met.s * (met.V.T @ st.p))
    assert norm <= radius * (1 + 1e-10)
    assert st.norm == pytest.approx(norm, rel=1e-12, abs=1e-15)
    m = _model(H, g, st.p)
    assert st.pred == pytest.approx(-m, rel=1e-10, abs=1e-14)
    # no point of the region does better (dense sampling of the boundary)
    assert m <= _brute_force(H, g, radius, met) + 1e-9 * (1 + abs(m))
    if name == "interior" and not scaled:
        np.testing.assert_allclose(st.p, -np.linalg.solve(H, g), rtol=1e-12)
        assert not st.boundary and st.sigma == 0.0
    else:
        assert st.boundary or name == "interior"
    if name == "hard" and not scaled:
        # the gradient has no component along the negative-curvature eigenvector: the
        # step runs along it to the boundary (the hard case of More and Sorensen)
        assert st.hard and st.sigma == pytest.approx(2.0)
        assert abs(st.p[0]) > 0.5


def test_negative_curvature_gives_a_boundary_step_even_without_gradient_along_it():
    H = np.diag([-1.0, 2.0, 3.0])
    g = np.array([0.0, 1e-3, 0.0])  # tiny gradient: the Newton step would be a saddle step
    st = solve_subproblem(H, g, 1.0)
    assert st.boundary and st.norm == pytest.approx(1.0)
    assert _model(H, g, st.p) < -0.4  # -|λ_min| r^2 / 2 = -0.5 from the curvature alone


def _spy_points(model):
    seen = []
    orig = model.point_theta

    def point_theta(theta):
        pt = orig(theta)
        seen.append(pt)
        return pt

    model.point_theta = point_theta
    return seen


def test_destabilising_trials_shrink_the_region_and_are_never_accepted():
    # HE1 from a gain next to the stability boundary: the first Newton steps leave the
    # stabilising set; the trust region must shrink, never accept them, and converge
    prob = lmi_sof.models.helicopter("lq")
    model = CostModel(prob)
    seen = _spy_points(model)
    G0 = np.array([[-0.27067914], [-4.40528264]])
    assert model.point(G0).stable
    theta0 = prob.parametrization.params(G0)
    hist: list = []
    out = descent(model, theta0, newton_direction(model, globalization="trust-region"),
                  tol=1e-8, history=hist)
    assert out.status == "converged"
    assert out.point.J == pytest.approx(13.31145053, rel=1e-9)
    assert any(not p.stable for p in seen)  # some trial left the stabilising set ...
    assert all(h["abscissa"] < 0 for h in hist)  # ... no iterate did


def test_trust_region_uses_negative_curvature_on_the_aircraft():
    # the regional aircraft from common start 1: the Hessian has eigenvalues down to -2e5
    prob = lmi_sof.models.aircraft().sof_problem()
    G0 = make_start(prob, "aircraft", 1, 0).G0
    tr = lmi_sof.solve(prob, "newton", G0=G0)
    ls = lmi_sof.solve(prob, "newton", G0=G0, globalization="line-search")
    assert tr.success and ls.success
    assert tr.J == pytest.approx(ls.J, rel=1e-9)
    main = tr.history[tr.history.phase == "main"]
    first = main.iloc[1]
    assert first.lam_min < 0 and first.modified  # a boundary step in an indefinite region
    # the line search crosses the indefinite region with short steps; the exact
    # subproblem takes far fewer iterations there
    assert tr.nit < ls.nit


def test_globalization_option_is_checked():
    prob = lmi_sof.models.helicopter("lq")
    with pytest.raises(ValueError, match="globalization"):
        lmi_sof.solve(prob, "newton", G0=np.array([[1.6], [-6.5]]), globalization="wolfe")


def test_an_untrusted_trial_is_never_accepted_as_a_decrease():
    # a trial whose J is not trusted (issue 19's accuracy test) must count as a failed
    # step even when its J looks like a large decrease
    prob = lmi_sof.models.helicopter("lq")
    model = CostModel(prob)
    orig = model.point_theta
    calls = {"n": 0}
    fakes = []

    def point_theta(theta):
        pt = orig(theta)
        calls["n"] += 1
        if calls["n"] == 2:  # the first trial: pretend J dropped to 0, but untrusted
            pt = copy.copy(pt)
            pt.J = 0.0
            # the accuracy test's verdict: J not resolved
            pt._accuracy = dataclasses.replace(orig(theta).accuracy, trusted=False)
            fakes.append(pt)
        return pt

    model.point_theta = point_theta
    theta0 = prob.parametrization.params(np.array([[1.0], [-5.0]]))
    hist: list = []
    out = descent(model, theta0, newton_direction(model, globalization="trust-region"),
                  tol=1e-8, history=hist)
    assert fakes and out.status == "converged"
    assert all(h["J"] > 13.3 for h in hist)  # the fake J = 0 never became an iterate


@pytest.mark.parametrize("start", [1, 2, 3])
def test_newton_converges_where_J_changes_only_by_rounding(start):
    # the regional aircraft near its optimum: J is known to ~2e-11 relative at every point,
    # so the Newton step at r = 7e-7 predicts a decrease J cannot resolve. Compared with
    # one point's rounding only, the step was refused and the region collapsed to 1e-9
    # (common start 3: stalled after 20 iterations); with both points' rounding it converges
    prob = lmi_sof.models.aircraft().sof_problem()
    G0 = make_start(prob, "aircraft", start, 0).G0
    res = lmi_sof.solve(prob, "newton", G0=G0)
    assert res.status == "converged", res.message
    main = res.history[res.history.phase == "main"]
    assert main.stationarity.iloc[-1] <= 1e-8


class _RoundedQuadratic:
    """``J = 1 + |θ|^2 / 2`` known to ``1e-11`` relative at the start and ``trial_err`` at
    every other point, whose values are ``bias`` high; the first ``spikes`` trial values
    come out ``1e-9`` too high (a rise J resolves: the region shrinks each time)."""

    def __init__(self, spikes=0, bias=0.0, trial_err=1e-11):
        self.spikes, self.bias, self.trial_err = spikes, bias, trial_err
        self.nlyap = self.nfev = 0

    def point_theta(self, theta):
        self.nfev += 1
        J, err = 1.0 + 0.5 * float(theta @ theta), 1e-11
        if self.nfev > 1:
            J, err = J + self.bias, self.trial_err
            if self.spikes > 0:
                self.spikes -= 1
                J += 1e-9
        return dataclasses.make_dataclass("Pt", ["J", "theta", "stable", "trusted", "J_rel_err",
                                                 "abscissa"])(J, theta, True, True, err, -1.0)

    def grad(self, pt):
        return np.asarray(pt.theta, dtype=float)

    def hess(self, pt):
        return np.eye(pt.theta.size)

    gauss_newton_part = hess


def test_a_change_within_either_points_rounding_is_not_a_rise():
    # the trial's J is known to 1e-10 and comes out 5e-11 high: compared with the start's
    # rounding only (1e-11) that is a rise, every trial is refused and the loop stalls at
    # the first iteration; within the sum of both points' rounding it is no change
    model = _RoundedQuadratic(bias=5e-11, trial_err=1e-10)
    out = trust_region_descent(model, np.array([2e-6, 0.0]), tol=1e-8, maxiter=40)
    assert out.status == "converged", out.message
    assert out.nit >= 1


def test_the_line_searchs_full_step_is_judged_within_both_points_rounding():
    # the same for the line search's full Newton step (H = I: the step is -g)
    model = _RoundedQuadratic(bias=5e-11, trial_err=1e-10)
    out = descent(model, np.array([2e-6, 0.0]), lambda pt, g: Direction(-g), tol=1e-8,
                  maxiter=40)
    assert out.status == "converged", out.message
    assert out.nit >= 1


def test_unresolved_steps_regrow_the_region():
    # from 2e-6 the Newton step predicts a decrease of 2e-12 J, below J's rounding: the
    # steps are taken on the model's word. Three refused trials shrink the region 64-fold;
    # a region that did not grow again after such accepted steps would need 64 iterations
    # to cover the distance (the aircraft: a radius stuck at 1e-9, stalled)
    model = _RoundedQuadratic(spikes=3)
    out = trust_region_descent(model, np.array([2e-6, 0.0]), tol=1e-8, maxiter=40)
    assert out.status == "converged", out.message
