"""The accuracy of a computed J: estimates against 60-digit solves, and who uses them."""

from __future__ import annotations

import importlib

import control
import numpy as np
import pytest
from mp_oracle import mp_cost
from scipy.linalg import eig, schur

import lmi_sof
from lmi_sof import accuracy
from lmi_sof.cost import CostModel
from lmi_sof.errors import InaccurateCostError
from lmi_sof.models.crm_gla_system import CRMModel
from lmi_sof.result import Status

MARGINS = (1e-3, 1e-6, 1e-9, 1e-11)


def _towards_the_boundary(prob, margins=MARGINS, seed=0):
    """Gains on a ray from a stabilising gain at the given relative stability margins."""
    st = lmi_sof.stabilize(prob, seed=0)
    param = prob.parametrization
    d = np.random.default_rng(seed).standard_normal(param.size)

    def rel(t):
        sm = prob.stability(param.gain(st.theta + t * d))
        return -sm.abscissa / sm.radius

    hi = 1.0
    while rel(hi) > 0:
        hi *= 2.0
    out = []
    for target in margins:
        lo, up = 0.0, hi
        for _ in range(200):  # bisection on the relative margin along the ray
            mid = 0.5 * (lo + up)
            r = rel(mid)
            if r > target:
                lo = mid
            else:
                up = mid
            if 0 < r <= target and r > 0.3 * target:
                break
        out.append(param.gain(st.theta + lo * d))
    return out


@pytest.fixture(scope="module", params=["HE3", "NN16", "TF1"])
def boundary_points(request):
    prob = lmi_sof.models.compleib(request.param)
    gains = _towards_the_boundary(prob)
    return prob, gains, [mp_cost(prob, G) for G in gains]


@pytest.mark.parametrize("balance", [True, False])
def test_cheap_estimate_covers_the_true_error(boundary_points, balance):
    prob, gains, truth = boundary_points
    verdicts = []
    for G, J_true in zip(gains, truth, strict=True):
        pt = CostModel(prob, balance=balance).point(G)
        assert pt.stable
        err = abs(pt.J - J_true) / J_true
        # the estimate is never below the error (a few ulps of slack)
        assert err <= max(pt.J_rel_err, 4e-16), (G, err, pt.J_rel_err)
        verdicts.append(pt.trusted)
    # both kinds of points occur: the test is not vacuous
    assert verdicts[0] and not verdicts[-1]


def test_double_residual_estimate_covers_the_true_error_where_it_decides(boundary_points):
    # the BLAS-speed residual estimate decides only far below the tolerance; where it does,
    # the true (60-digit) error is below it, and near the boundary it defers to the
    # extended-precision test
    prob, gains, truth = boundary_points
    hows = []
    for G, J_true in zip(gains, truth, strict=True):
        pt = CostModel(prob, balance=False).point(G)
        acc = pt.accuracy
        hows.append(acc.how)
        if acc.how == "residual (double)":
            assert abs(pt.J - J_true) <= acc.abs_err
            assert acc.rel_err <= accuracy._FAST_FRACTION * accuracy.TRUST_RTOL
    assert hows[-1] != "residual (double)"
    if prob.name != "TF1":  # TF1: |P| reaches 6e12 where S is small, the double floor never decides
        assert hows[0] == "residual (double)"


def test_double_residual_estimate_decides_above_the_extended_precision_size():
    # the CRM's GLA loop: 281 states (no extended-precision residual), a modal factorisation
    # with kappa(V) = 4.7e3. The Gramians' estimate times kappa(V) put the error of J at
    # 1e-8 relative, the trust tolerance itself: half of Newton's trial points were
    # untrusted and it stalled 6 % above the optimum. The double-precision residual has no
    # kappa(V) factor; where it decides, it covers the refined evaluation's difference
    prob = CRMModel().gla_problem(sensors="nz_q", rho=0.015)
    assert prob.n > accuracy.LD_MAX_N
    rng = np.random.default_rng(0)
    for G in (np.zeros((prob.m, prob.p)), 0.05 * rng.standard_normal((prob.m, prob.p))):
        pt = CostModel(prob).point(G)
        assert pt.stable and pt.lyap.kind == "eigen" and pt.lyap.cond > 1e3
        acc = pt.accuracy
        ref = accuracy.evaluate(prob, G)
        assert ref.trusted
        assert acc.how == "residual (double)"
        assert acc.rel_err <= accuracy._FAST_FRACTION * accuracy.TRUST_RTOL
        assert abs(pt.J - ref.J) <= acc.abs_err + ref.abs_err


def test_refined_evaluation_is_accurate_to_its_stated_error(boundary_points):
    prob, gains, truth = boundary_points
    gained = False
    for G, J_true in zip(gains, truth, strict=True):
        ev = accuracy.evaluate(prob, G)
        assert ev.stable
        if np.isfinite(ev.J):
            assert abs(ev.J - J_true) <= max(ev.abs_err, 4e-16 * J_true)
        fast = CostModel(prob).point(G)
        gained |= ev.trusted and not fast.trusted
    # the refinement resolves points the double-precision value does not
    assert gained


def test_refined_evaluation_in_double_covers_the_true_error_where_it_decides(boundary_points):
    # the independent evaluation's first step with double-precision residuals decides only
    # far below the tolerance and away from the boundary; there the 60-digit error is below
    # its stated error, and near the boundary the extended-precision refinement runs
    prob, gains, truth = boundary_points
    hows = []
    for G, J_true in zip(gains, truth, strict=True):
        ev = accuracy.evaluate(prob, G)
        hows.append(ev.how)
        if ev.how == "refined (double)":
            assert abs(ev.J - J_true) <= ev.abs_err
            assert ev.rel_err <= accuracy._FAST_FRACTION * accuracy.TRUST_RTOL
    assert hows[-1] == "refined"
    if prob.name != "TF1":
        assert hows[0] == "refined (double)"


def test_eigenvalue_conditions_match_left_right_eigenvectors():
    rng = np.random.default_rng(1)
    A = rng.standard_normal((7, 7))
    A[0, 1] = 1e3  # non-normal
    T, _ = schur(A, output="complex")
    lam, ul, vr = eig(A, left=True, right=True)
    kap = (np.linalg.norm(ul, axis=0) * np.linalg.norm(vr, axis=0)
           / np.abs(np.sum(ul.conj() * vr, axis=0)))
    np.testing.assert_allclose(np.sort(accuracy.eigenvalue_conditions(T, range(7))),
                               np.sort(kap), rtol=1e-8)


def test_unresolved_stability_is_not_a_value():
    # a loop at a relative margin of ~1e-15: below the backward error of any eigenvalue
    # computation, so not even its stability is known
    prob = lmi_sof.models.compleib("NN16")
    (G,) = _towards_the_boundary(prob, margins=(1e-15,))
    sm = prob.stability(G)
    assert sm.stable and sm.relative_margin < 1e-13
    ev = accuracy.evaluate(prob, G)
    assert not ev.trusted and ev.rel_err == np.inf
    assert not CostModel(prob).point(G).trusted
    with pytest.raises(InaccurateCostError, match="not resolved"):
        lmi_sof.cost(prob, G)


def test_cost_returns_only_values(boundary_points):
    prob, gains, truth = boundary_points
    J = lmi_sof.cost(prob, gains[0])
    assert J == pytest.approx(truth[0], rel=1e-12)
    sys = prob.closed_loop_statespace(gains[0])
    h2 = control.norm(control.ss(sys.A, sys.B, sys.C, 0 * sys.D), 2) ** 2  # strictly proper
    assert J == pytest.approx(h2, rel=1e-8)
    ev = accuracy.evaluate(prob, gains[-1])
    if not ev.trusted:
        with pytest.raises(InaccurateCostError) as info:
            lmi_sof.cost(prob, gains[-1])
        assert info.value.rel_err > accuracy.TRUST_RTOL


def _limited_trust(monkeypatch, J_floor):
    """Declare every point with J below J_floor untrusted (a stand-in for rounding)."""
    cost_module = importlib.import_module("lmi_sof.cost")  # lmi_sof.cost is the function

    real = cost_module.assess

    def fake(pt, work, **kw):
        acc = real(pt, work, **kw)
        if pt.J < J_floor:
            return accuracy.PointAccuracy(np.inf, 0.0, np.inf, False, "test")
        return acc

    monkeypatch.setattr(cost_module, "assess", fake)


@pytest.mark.parametrize("method", ["newton", "bfgs", "anderson-moore", "trust-exact"])
def test_an_untrusted_decrease_is_never_accepted(monkeypatch, method):
    prob = lmi_sof.models.helicopter("lq")
    G0 = np.array([[0.5], [-2.0]])
    J0 = lmi_sof.cost(prob, G0)
    J_star = 13.31145053
    floor = J_star + 0.5 * (J0 - J_star)
    _limited_trust(monkeypatch, floor)
    res = lmi_sof.solve(prob, method, G0=G0)
    # the method stops where the values end; it never reports a point beyond
    assert res.J >= floor
    assert not res.success
    assert np.nanmin(res.history["J"].to_numpy(float)) >= floor


def test_result_states_the_accuracy_of_its_J(boundary_points, monkeypatch):
    prob, gains, _ = boundary_points
    # a private method table: the fake below must not outlive the test (the frame tests
    # run every registered method)
    registry = importlib.import_module("lmi_sof.solvers.registry")
    registry.discover_plugins()
    monkeypatch.setattr(registry, "METHODS", dict(registry.METHODS))
    res = lmi_sof.solve(lmi_sof.models.helicopter("lq"), "newton")
    assert res.success and 0 <= res.J_rel_err <= 1e-12
    assert res.info["J_accuracy"]["trusted"]

    G_bad = gains[-1]

    def fake(problem, G0=None, *, frame):
        return frame.finish(G=G_bad, status=Status.CONVERGED, message="claims", nit=0)

    lmi_sof.register_method("test-claims-converged", fake, family="baseline",
                            summary="Claims convergence at a given gain (test).", replace=True)
    out = lmi_sof.solve(prob, "test-claims-converged")
    ev = accuracy.evaluate(prob, G_bad)
    if ev.trusted:
        assert out.status == "converged" and out.J_rel_err <= accuracy.TRUST_RTOL
    else:
        assert out.status == "uncertified" and not out.success
        assert "J not reproducible" in out.message
        assert not out.J_rel_err <= accuracy.TRUST_RTOL


@pytest.mark.parametrize("method", ["bfgs", "trust-exact"])
def test_an_untrusted_end_is_not_stationary_to_the_precision_of_J(monkeypatch, method):
    # where no J is a value (here: every J at or above the start's), scipy stops at once; an
    # end whose J has no precision (J_rel_err = inf) must not be called converged "to the
    # precision of J" (the GLA study's BFGS and trust-exact did so at G = 0, r = 4)
    prob = lmi_sof.models.helicopter("lq")
    G0 = np.array([[0.5], [-2.0]])
    _limited_trust(monkeypatch, np.inf)
    res = lmi_sof.solve(prob, method, G0=G0)
    assert res.status != "converged", res.message


def test_jordan_cluster_is_robustly_stable_where_its_first_order_test_fails():
    # a cascade of identical first-order filters is a Jordan block: its eigenvalue's
    # condition number is huge (the first-order test Re λ + κ E < 0 fails), yet every matrix
    # within E of it is stable (the perturbed roots move by ~E^(1/k)): the Lyapunov test
    # proves it; a loop really within E of the axis is refused
    k, a = 2, 0.05
    J = -a * np.eye(k) + np.diag(np.ones(k - 1), 1)
    lyap = lmi_sof.lyapunov.SchurLyapunov(J)
    E = 1e-9
    first_order, _ = accuracy._unresolved(lyap, E)
    assert first_order
    assert accuracy.robustly_stable(lyap, E)
    assert not accuracy._unresolved_point(lyap, J, np.zeros_like(J))
    # a cost point's test takes the proof too: with the rounding of forming the loop at
    # ||dA|| = 1e-9 its first-order test fails, the Lyapunov proof resolves it
    assert not accuracy._unresolved_point(lyap, J, np.full_like(J, 5e-10))
    near = np.array([[-1e-10, 1.0], [0.0, -1.0]])
    assert not accuracy.robustly_stable(lmi_sof.lyapunov.SchurLyapunov(near), 1e-9)


def test_the_independent_evaluation_takes_the_lyapunov_proof(monkeypatch):
    # where the first-order test calls a loop unresolved, evaluate still reports its value
    # when the Lyapunov proof resolves stability (HE1 at its optimum: margin ~0.1), and
    # refuses it when the proof fails too
    prob = lmi_sof.models.helicopter("lq")
    G = lmi_sof.solve(prob, "newton").G
    monkeypatch.setattr(accuracy, "_unresolved", lambda lyap, E: (True, True))
    ev = accuracy.evaluate(prob, G)
    assert ev.stable and ev.trusted and np.isfinite(ev.J)
    monkeypatch.setattr(accuracy, "robustly_stable", lambda lyap, E: False)
    ev = accuracy.evaluate(prob, G)
    assert not ev.trusted and not np.isfinite(ev.J)


def test_stability_is_judged_in_the_coordinates_of_the_factorisation(monkeypatch):
    # a badly scaled loop (||A|| = 4e10 from a diagonal similarity spanning 2^+-30) with a
    # nearly double root at -1e-3: in balanced coordinates, where its modal form was
    # computed, the backward error is ~u and the root resolved; u ||A|| of its own
    # coordinates with the condition numbers of the balanced form called it unresolved
    monkeypatch.setattr(accuracy, "robustly_stable", lambda *a, **k: False)  # first order only
    n = 40
    Jm = np.diag(-np.arange(1.0, n + 1))
    Jm[:2, :2] = [[-1e-3, 1.0], [0.0, -1.0001e-3]]
    rng = np.random.default_rng(0)
    Jm[2:, 2:] += np.triu(0.1 * rng.standard_normal((n - 2, n - 2)), 1)
    d = 2.0 ** np.round(rng.uniform(-20, 20, n))
    d[0], d[1] = 2.0**30, 1.0
    A = d[:, None] * Jm / d[None, :]
    lyap = lmi_sof.lyapunov.closed_loop_factorization(A)
    assert lyap.scale is not None
    assert not accuracy._unresolved_point(lyap, A, np.zeros_like(A))
