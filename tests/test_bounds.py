"""LQR and LQG lower bounds."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

import lmi_sof
from lmi_sof import Plant, SOFProblem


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
