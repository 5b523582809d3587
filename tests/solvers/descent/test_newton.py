"""Newton-LQ: oracles (LQR, HE1 optima), quadratic convergence, safeguards, statuses."""

from __future__ import annotations

import numpy as np
import pytest
from sof_fixtures import random_plant_problem

import lmi_sof
from lmi_sof.bounds import lqr_solution
from lmi_sof.errors import ShapeError, UnknownMethodError
from lmi_sof.models.crm_gla_system import CRMModel
from lmi_sof.threads import blas_threads

J_HE1_LQ = 13.31145053
J_HE1_H2 = 0.0090942906


def test_he1_lq_from_no_start():
    res = lmi_sof.solve(lmi_sof.models.helicopter("lq"), method="newton", G0=None)
    assert res.success and res.status == "converged"
    assert res.J == pytest.approx(J_HE1_LQ, rel=1e-9)
    np.testing.assert_allclose(res.G.ravel(), [1.62775, -6.50998], atol=2e-5)
    assert res.nit <= 15  # Newton iterations after the first stabilising gain
    assert res.info["continuation_iterations"] > 0  # HE1 is open-loop unstable
    main = res.history[res.history.phase == "main"]
    g = main.grad_norm.to_numpy()
    # quadratic tail: g_{k+1} <= c g_k^2 over the last steps
    assert g[-1] <= 1e-8 * res.J
    ratios = g[-3:] / g[-4:-1] ** 2
    assert np.all(ratios < 50.0)  # bounded: q-quadratic, not linear
    assert g[-1] / g[-2] < 1e-2


def test_he1_h2_with_cross_term():
    res = lmi_sof.solve(lmi_sof.models.helicopter("h2"), method="newton")
    assert res.success
    assert res.J == pytest.approx(J_HE1_H2, rel=1e-8)
    assert np.sqrt(res.J) == pytest.approx(0.095364, rel=1e-5)
    np.testing.assert_allclose(res.G.ravel(), [-0.129847, -5.948669], atol=1e-5)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_state_feedback_optimum_is_lqr(seed):
    rng = np.random.default_rng(seed)
    n, m = 5, 2
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    prob = lmi_sof.SOFProblem.lq(A, B, np.eye(n), np.eye(n), np.eye(m), np.eye(n))
    res = lmi_sof.solve(prob, "newton")
    lqr = lqr_solution(prob)
    assert res.success
    np.testing.assert_allclose(res.G, lqr.K, atol=1e-8 * max(1, np.abs(lqr.K).max()))
    assert res.J == pytest.approx(lqr.J, rel=1e-10)


def test_structure_mask_is_honoured():
    prob = lmi_sof.models.compleib("HE2")
    mask = np.array([[True, False], [False, True]])
    res = lmi_sof.solve(prob.with_mask(mask), "newton")
    full = lmi_sof.solve(prob, "newton")
    assert res.success
    assert np.all(res.G[~mask] == 0)
    assert res.J >= full.J - 1e-9


def test_dyu_and_mask_result_is_physical_gain():
    mask = np.array([[1, 0, 1], [0, 1, 1]], bool)
    prob = random_plant_problem(4, dyu=True, mask=mask)
    res = lmi_sof.solve(prob, "newton", G0=np.zeros(prob.gain_shape))
    assert res.success
    assert np.all(res.G[~mask] == 0)
    assert lmi_sof.cost(prob, res.G) == pytest.approx(res.J, rel=1e-12)
    np.testing.assert_allclose(lmi_sof.gradient(prob, res.G)[mask], 0,
                               atol=1e-7 * max(1, res.J))


def test_g0_not_stabilising_gives_status():
    prob = lmi_sof.models.helicopter("lq")
    res = lmi_sof.solve(prob, "newton", G0=np.zeros((2, 1)))
    assert res.status == "not_stabilizing" and not res.success
    assert "G0 does not stabilise" in res.message and np.isinf(res.J)


def test_sof_unstabilisable_plant_gives_status():
    res = lmi_sof.solve(lmi_sof.models.compleib("NN3"), "newton", time_limit=20)
    assert res.status == "no_stabilizing_gain" and not res.success
    assert "stabilis" in res.message


def test_bad_g0_shape_and_unknown_method_raise_named_errors():
    prob = lmi_sof.models.helicopter("lq")
    with pytest.raises(ShapeError, match="'G0'.*2x1"):
        lmi_sof.solve(prob, "newton", G0=np.zeros((1, 2)))
    with pytest.raises(UnknownMethodError, match="unknown method"):
        lmi_sof.solve(prob, "gradient-descent")
    with pytest.raises(TypeError, match="newton"):
        lmi_sof.solve(prob, "newton", bogus=1)


def test_g0_off_structure_raises():
    prob = lmi_sof.models.compleib("HE2").with_mask([[True, False], [True, True]])
    with pytest.raises(ShapeError, match="admissible"):
        lmi_sof.solve(prob, "newton", G0=np.ones((2, 2)))


def test_history_columns_and_scipy_conventions():
    res = lmi_sof.solve(lmi_sof.models.helicopter("lq"), "newton")
    for col in ("J", "grad_norm", "step", "lam_min", "abscissa", "time", "nlyap"):
        assert col in res.history.columns
    assert res.fun == res.J and res.x.shape == (2,) and res.nlyap > 0
    assert (res.history.abscissa < 0).all()  # never left the stabilising set


def test_weight_continuation_reaches_same_optimum():
    prob = lmi_sof.models.compleib("AC6")
    a = lmi_sof.solve(prob, "newton", continuation="weight")
    b = lmi_sof.solve(prob, "newton")
    assert a.success and a.info["weight_stages"]
    assert a.J == pytest.approx(b.J, rel=1e-8)


def test_maxiter_zero_returns_first_stabilising_gain():
    res = lmi_sof.solve(lmi_sof.models.helicopter("lq"), "newton", maxiter=0)
    assert res.status == "max_iterations" and np.isfinite(res.J)
    assert np.max(np.linalg.eigvals(
        lmi_sof.models.helicopter("lq").closed_loop_matrix(res.G)).real) < 0


@pytest.mark.parametrize("globalization", ["trust-region", "line-search"])
@pytest.mark.parametrize("weights,J_star", [("lq", J_HE1_LQ), ("h2", J_HE1_H2)])
def test_local_runs_reach_the_he1_optima(globalization, weights, J_star):
    # local runs (G0 given) use the trust region by default; the search polishes its starts
    prob = lmi_sof.models.helicopter(weights)
    G0 = np.array([[1.0], [-5.0]]) if weights == "lq" else np.array([[0.0], [-5.0]])
    res = lmi_sof.solve(prob, "newton", G0=G0, globalization=globalization)
    assert res.success and res.status == "converged", res.message
    assert res.J == pytest.approx(J_star, rel=1e-8)  # the published values' 8 digits
    assert res.info["certified_local_minimum"]


@pytest.mark.parametrize("seed", [0, 1])
def test_local_trust_region_reaches_lqr_for_state_feedback(seed):
    rng = np.random.default_rng(seed)
    n, m = 6, 2
    A = rng.standard_normal((n, n)) - 3.0 * np.eye(n)  # stable: G0 = 0 stabilises
    B = rng.standard_normal((n, m))
    prob = lmi_sof.SOFProblem.lq(A, B, np.eye(n), np.eye(n), np.eye(m), np.eye(n))
    res = lmi_sof.solve(prob, "newton", G0=np.zeros((m, n)))
    lqr = lqr_solution(prob)
    assert res.success
    np.testing.assert_allclose(res.G, lqr.K, atol=1e-8 * max(1, np.abs(lqr.K).max()))
    assert res.J == pytest.approx(lqr.J, rel=1e-10)


def test_newton_converges_on_the_crm_gla_problem_from_zero():
    # 281 states: above LD_MAX_N the accuracy of every trial point was the Gramians'
    # estimate times kappa(V) = 4.7e3, 1e-8 relative, the trust tolerance; about half the
    # trials were untrusted and Newton stalled after 20 iterations at J = 0.6927 (scipy's
    # trust-exact, 49 iterations, at 0.6541). The double residual test serves every n
    prob = CRMModel().gla_problem(sensors="nz_q", rho=0.015)
    G0 = np.zeros((prob.m, prob.p))
    with blas_threads(1):
        res = lmi_sof.solve(prob, "newton", G0=G0)
        ref = lmi_sof.solve(prob, "trust-exact", G0=G0)
    assert res.status == "converged", res.message
    assert ref.status == "converged", ref.message
    assert res.J == pytest.approx(ref.J, rel=1e-9)
    assert res.nit < 12


def test_newton_converges_on_the_gla_problem_from_zero():
    # the regional aircraft's GLA model has ||A_cl|| = 2e11 in its own coordinates and a
    # double real root at -44; with the backward error taken there instead of in the
    # balanced coordinates of its factorisation, that root was "unresolved" at every other
    # trial and Newton stalled at r = 0.8, J = 1.838 (the optimum: 1.797)
    # (one BLAS thread, as the harness runs: the flags depended on the rounding, and with
    # other BLAS kernels this case may pass without the fix; the lines are guarded by
    # tests/test_accuracy.py, test_stability_is_judged_in_the_coordinates_of_the_
    # factorisation and test_jordan_cluster_is_robustly_stable_...)
    prob = lmi_sof.models.aircraft().gla_problem(rho=0.3)
    with blas_threads(1):
        res = lmi_sof.solve(prob, "newton", G0=np.zeros((prob.m, prob.p)))
    assert res.status == "converged", res.message
    assert res.J < 1.8
