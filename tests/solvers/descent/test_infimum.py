"""Infima that are not attained: a hidden mode at the stability boundary, cheap control."""

from __future__ import annotations

import numpy as np
import pytest

import lmi_sof


def test_hidden_integrator_mode_at_the_axis():
    # x1' = -x1 + w, x2' = x1 + u (an integrator), y = x2, z = [2 x1; u/2], u = -g y.
    # The loop mode is -g (stable iff g > 0) and z sees x2 only through u = -g x2, so the
    # mode becomes unobservable as g -> 0: J(g) decreases to J(0) = 4 * 1/2 = 2, the cost
    # of x1 alone, which no stabilising gain attains
    prob = lmi_sof.SOFProblem(A=np.array([[-1.0, 0.0], [1.0, 0.0]]), B=np.array([[0.0], [1.0]]),
                              C=np.array([[0.0, 1.0]]), B1=np.array([[1.0], [0.0]]),
                              C1=np.array([[2.0, 0.0], [0.0, 0.0]]), D11=None,
                              D12=np.array([[0.0], [0.5]]), D21=np.zeros((1, 1)), Dyu=None,
                              mask=None)
    assert lmi_sof.cost(prob, np.array([[1e-3]])) > lmi_sof.cost(prob, np.array([[1e-6]])) > 2
    res = lmi_sof.solve(prob, "newton")
    assert res.status == "infimum_not_attained" and not res.success
    assert res.J == pytest.approx(2.0, rel=1e-6) and res.J >= 2.0
    inf = res.info["infimum"]
    assert inf["kind"] == "stability boundary"
    assert inf["modes"][0]["observability_from_z"] < 1e-6


def test_cheap_control_gain_grows_without_bound():
    # x' = -x + u + w, y = x, z = x, no control weight: J(g) = 1 / (2 (1 + g)) -> 0
    prob = lmi_sof.SOFProblem(A=-np.eye(1), B=np.eye(1), C=np.eye(1), B1=np.eye(1),
                              C1=np.eye(1), D11=None, D12=np.zeros((1, 1)),
                              D21=np.zeros((1, 1)), Dyu=None, mask=None)
    res = lmi_sof.solve(prob, "newton")
    assert res.status == "infimum_not_attained"
    assert res.info["infimum"]["kind"] == "gain norm"
    assert res.J < 1e-6 and res.G[0, 0] > 1e5


def test_regular_optimum_is_not_flagged():
    res = lmi_sof.solve(lmi_sof.models.helicopter("lq"), "newton")
    assert res.status == "converged" and not res.info["infimum"]["not_attained"]
