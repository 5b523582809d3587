"""Cost, gradient and Hessian against finite differences and python-control."""

from __future__ import annotations

import control
import numpy as np
import pytest
from sof_fixtures import random_plant_problem

import lmi_sof
from lmi_sof.cost import CostModel

CASES = {
    "plain": dict(dyu=False),
    "dyu": dict(dyu=True),
    "deterministic-dyu": dict(dyu=True, setting="deterministic"),
    "mask-dyu": dict(dyu=True, mask=np.array([[1, 0, 1], [0, 1, 1]], bool)),
    "mask-deterministic": dict(dyu=False, setting="deterministic",
                               mask=np.array([[1, 1, 0], [0, 1, 1]], bool)),
}


def _fd(model, theta, h=1e-6):
    k = theta.size
    g = np.array([(model.point_theta(theta + h * e).J - model.point_theta(theta - h * e).J)
                  / (2 * h) for e in np.eye(k)])
    H = np.array([(model.grad(model.point_theta(theta + h * e))
                   - model.grad(model.point_theta(theta - h * e))) / (2 * h) for e in np.eye(k)])
    return g, H


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("seed", [0, 1])
def test_gradient_hessian_match_central_differences(case, seed):
    prob = random_plant_problem(seed, **CASES[case])
    model = CostModel(prob)
    theta = 0.05 * np.random.default_rng(seed).standard_normal(prob.n_free)
    pt = model.point_theta(theta)
    assert pt.stable
    g, H = model.grad(pt).copy(), model.hess(pt).copy()
    g_fd, H_fd = _fd(model, theta)
    assert np.linalg.norm(g - g_fd) <= 1e-6 * np.linalg.norm(g)
    assert np.linalg.norm(H - H_fd) <= 1e-6 * np.linalg.norm(H)
    assert np.allclose(H, H.T, rtol=0, atol=1e-12 * np.abs(H).max())
    v = np.random.default_rng(seed + 7).standard_normal(prob.n_free)
    hv = model.hessp(model.point_theta(theta), v)
    assert np.linalg.norm(hv - H @ v) <= 1e-9 * np.linalg.norm(H @ v)


def test_gradient_on_lq_form_with_cross_weight():
    rng = np.random.default_rng(3)
    n, m, p = 5, 2, 2
    A = rng.standard_normal((n, n)) - 3 * np.eye(n)
    N = 0.1 * rng.standard_normal((n, m))
    prob = lmi_sof.SOFProblem.lq(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
                                 np.eye(n), np.eye(m), np.eye(n), N=N)
    model = CostModel(prob)
    theta = 0.1 * rng.standard_normal(prob.n_free)
    g_fd, H_fd = _fd(model, theta)
    pt = model.point_theta(theta)
    assert np.linalg.norm(model.grad(pt) - g_fd) <= 1e-6 * np.linalg.norm(g_fd)
    assert np.linalg.norm(model.hess(pt) - H_fd) <= 1e-6 * np.linalg.norm(H_fd)


@pytest.mark.parametrize("weights", ["lq", "h2"])
def test_cost_equals_python_control_h2_norm(weights):
    prob = lmi_sof.models.helicopter(weights)
    G = np.array([[0.2], [-5.0]])
    J = lmi_sof.cost(prob, G)
    h2 = control.norm(prob.closed_loop_statespace(G), p=2)
    assert J == pytest.approx(h2**2, rel=1e-9)


def test_cost_matches_h2_norm_with_dyu_and_noise():
    prob = random_plant_problem(5, dyu=True, feedthrough="ignore")
    G = 0.05 * np.ones(prob.gain_shape)
    sys = prob.closed_loop_statespace(G)
    strictly_proper = control.ss(sys.A, sys.B, sys.C, 0 * sys.D)
    assert lmi_sof.cost(prob, G) == pytest.approx(control.norm(strictly_proper, p=2) ** 2,
                                                  rel=1e-8)


def test_cost_is_inf_outside_the_stabilising_set_and_derivatives_do_not_raise():
    prob = lmi_sof.models.helicopter("lq")
    G = np.zeros((2, 1))  # HE1 is open-loop unstable
    assert lmi_sof.cost(prob, G) == np.inf
    model = CostModel(prob)
    pt = model.point(G)
    assert not pt.stable and pt.abscissa > 0
    assert np.all(np.isnan(model.grad(pt)))
    assert np.all(np.isnan(model.hess(pt)))
    assert np.all(np.isnan(model.hessp(pt, np.ones(2))))


def test_one_schur_per_point_and_k_solves_for_the_hessian():
    prob = lmi_sof.models.compleib("AC9")
    model = CostModel(prob)
    G = lmi_sof.solve(prob, "newton", maxiter=0).G
    pt = model.point(G)
    assert pt.lyap.nsolve == 1  # J needs only the cost solve
    model.grad(pt)
    assert pt.lyap.nsolve == 2  # the gradient adds the covariance solve
    before = pt.lyap.nsolve
    model.hess(pt)
    assert pt.lyap.nsolve - before == prob.n_free


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("case", ["plain", "dyu", "mask-deterministic"])
def test_eigen_and_schur_paths_agree(case, seed):
    prob = random_plant_problem(seed, n=9, **CASES[case])
    theta = 0.05 * np.random.default_rng(seed).standard_normal(prob.n_free)
    eig_model, schur_model = CostModel(prob, path="eigen"), CostModel(prob, path="schur")
    pe, ps = eig_model.point_theta(theta), schur_model.point_theta(theta)
    assert pe.eigen and not ps.eigen
    assert pe.J == pytest.approx(ps.J, rel=1e-8)
    for a, b in [(eig_model.grad(pe), schur_model.grad(ps)),
                 (eig_model.hess(pe), schur_model.hess(ps)),
                 (eig_model.gauss_newton_part(pe), schur_model.gauss_newton_part(ps))]:
        assert np.linalg.norm(a - b) <= 1e-8 * np.linalg.norm(b)
    v = np.random.default_rng(seed + 3).standard_normal(prob.n_free)
    hv_e, hv_s = eig_model.hessp(pe, v), schur_model.hessp(ps, v)
    assert np.linalg.norm(hv_e - hv_s) <= 1e-8 * np.linalg.norm(hv_s)
    np.testing.assert_allclose(pe.P, ps.P, rtol=0, atol=1e-9 * np.abs(ps.P).max())
    np.testing.assert_allclose(pe.S, ps.S, rtol=0, atol=1e-9 * np.abs(ps.S).max())


def test_auto_path_uses_eigen_coordinates_on_a_large_normal_loop():
    prob = lmi_sof.models.random_problem(40, 2, 3, seed=0)
    model = CostModel(prob)
    pt = model.point(prob.meta["G_stab"])
    assert pt.eigen and pt.lyap.cond <= 1e3
    ref = CostModel(prob, path="schur").point(prob.meta["G_stab"])
    assert pt.J == pytest.approx(ref.J, rel=1e-9)


def test_non_normal_loop_falls_back_to_schur():
    # a Jordan-like block: eigenvalues -1 (times 8) split only by a 1e-12 perturbation,
    # eigenvectors nearly parallel, kappa(V) astronomically large
    n = 8
    A = -np.eye(n) + np.diag(np.ones(n - 1), 1)
    A[-1, 0] = 1e-12
    prob = lmi_sof.SOFProblem.lq(A, np.eye(n)[:, :1], np.eye(n)[:1], np.eye(n), np.eye(1),
                                 np.eye(n))
    model = CostModel(prob, path="eigen")
    pt = model.point(np.zeros((1, 1)))
    assert pt.stable and pt.lyap.kind == "schur"
    from lmi_sof.lyapunov import EigenLyapunov
    assert EigenLyapunov(A).cond > 1e3
    from scipy.linalg import solve_continuous_lyapunov
    P = solve_continuous_lyapunov(A.T, -np.eye(n))
    assert pt.J == pytest.approx(np.trace(P), rel=1e-10)


def test_cost_is_never_negative_where_the_optimum_is_zero():
    prob = lmi_sof.models.compleib("AC1")
    res = lmi_sof.solve(prob, "newton")
    assert res.J >= 0.0 and lmi_sof.cost(prob, res.G) >= 0.0
