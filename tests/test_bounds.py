"""LQR and LQG lower bounds."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

import lmi_sof
from lmi_sof import Plant, SOFProblem
from lmi_sof.bounds import lqr_solution

# the module (the package's name `bounds` is the function)
bounds_mod = importlib.import_module("lmi_sof.bounds")


def test_lqr_bound_below_sof_optimum_he1():
    for w in ("lq", "h2"):
        prob = lmi_sof.models.helicopter(w)
        b = lmi_sof.bounds(prob)
        res = lmi_sof.solve(prob, "newton")
        assert b.lqr < res.J
    assert lmi_sof.bounds(lmi_sof.models.helicopter("lq")).lqr == pytest.approx(4.563, abs=1e-3)


def test_lqg_bound_matches_closed_form_and_orders():
    rng = np.random.default_rng(2)
    n, m, p = 5, 2, 2
    A = rng.standard_normal((n, n)) - 2 * np.eye(n)
    plant = Plant(A=A, Bu=rng.standard_normal((n, m)), Bd=rng.standard_normal((n, 2)),
                  Cy=rng.standard_normal((p, n)), Dyn=np.eye(p), Cz=np.eye(n))
    prob = SOFProblem.from_plant(plant, Wuu=np.eye(m), feedthrough="ignore")
    b = lmi_sof.bounds(prob)
    X = solve_continuous_are(A, plant.Bu, np.eye(n), np.eye(m))
    Y = solve_continuous_are(A.T, plant.Cy.T, plant.Bd @ plant.Bd.T, np.eye(p))
    K = plant.Bu.T @ X
    closed_form = np.trace(X @ plant.Bd @ plant.Bd.T) + np.trace(K @ Y @ K.T)
    assert b.lqg == pytest.approx(closed_form, rel=1e-8)
    assert b.lqr <= b.lqg


def test_lqg_unavailable_without_measurement_noise():
    b = lmi_sof.bounds(lmi_sof.models.helicopter("h2"))
    assert np.isnan(b.lqg) and "singular" in b.lqg_reason


def _stable_lq_problem(n=30, m=3, seed=5):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.5 * np.eye(n)
    plant = Plant(A=A, Bu=rng.standard_normal((n, m)), Bd=np.eye(n),
                  Cy=rng.standard_normal((2, n)), Cz=np.eye(n))
    prob = SOFProblem.from_plant(plant, Wuu=np.eye(m), feedthrough="ignore")
    # a cross weight Qxu = C1'D12 != 0 (the output z = [x; M x + u])
    C1 = np.vstack([np.eye(n), 0.3 * rng.standard_normal((m, n))])
    D12 = np.vstack([np.zeros((n, m)), np.eye(m)])
    prob = prob._replace(C1=C1, D12=D12)
    assert np.abs(prob.Qxu).max() > 0.1
    return prob


def test_newton_kleinman_equals_the_qz_solution():
    prob = _stable_lq_problem()
    qz = lqr_solution(prob, method="qz")
    nk = lqr_solution(prob, method="newton-kleinman")
    assert qz.method == "qz" and nk.method == "newton-kleinman"
    # quadratic convergence: a handful of Lyapunov solves, not a linear crawl
    assert 3 <= nk.iterations <= 15
    np.testing.assert_allclose(nk.X, qz.X, rtol=0, atol=1e-10 * np.abs(qz.X).max())
    np.testing.assert_allclose(nk.K, qz.K, rtol=0, atol=1e-10 * np.abs(qz.K).max())
    assert nk.J == pytest.approx(qz.J, rel=1e-11)


def test_auto_takes_newton_kleinman_above_the_qz_size_for_a_stable_plant(monkeypatch):
    prob = _stable_lq_problem()
    assert lqr_solution(prob).method == "qz"
    monkeypatch.setattr(bounds_mod, "QZ_MAX_N", prob.n - 1)
    assert lqr_solution(prob).method == "newton-kleinman"
    # an unstable plant has no K = 0 start: the QZ at any size, never an unstable iterate
    he1 = lmi_sof.models.helicopter("lq")
    monkeypatch.setattr(bounds_mod, "QZ_MAX_N", 1)
    assert lqr_solution(he1).method == "qz"
    with pytest.raises(np.linalg.LinAlgError, match="stable A"):
        lqr_solution(he1, method="newton-kleinman")
