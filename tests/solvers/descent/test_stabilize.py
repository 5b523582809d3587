"""stabilize(): shift homotopy, then BFGS on the spectral abscissa; fixed modes reported."""

from __future__ import annotations

import numpy as np
import pytest

import lmi_sof
from lmi_sof.solvers.descent.stabilize import abscissa_and_gradient, stabilize


def _abscissa(prob, G):
    return float(np.max(np.linalg.eigvals(prob.closed_loop_matrix(G)).real))


@pytest.mark.parametrize("name", ["TF1", "NN10"])
def test_compleib_problems_that_needed_more_than_newton_are_stabilised(name):
    prob = lmi_sof.models.compleib(name)
    res = lmi_sof.stabilize(prob, seed=0)  # the public entry point
    assert res.success and res.status == "converged"
    assert _abscissa(prob, res.G) < 0
    assert prob.is_admissible(res.G)  # TF1 has pinned feedthrough directions


def test_nn10_cost_is_zero_for_every_stabilising_gain():
    prob = lmi_sof.models.compleib("NN10")
    res = lmi_sof.solve(prob, "newton")
    assert res.success and res.J == 0.0
    assert _abscissa(prob, res.G) < 0
    assert "B1 = 0" in res.message


def test_abscissa_minimisation_alone_stabilises():
    # HE1 is open-loop unstable (abscissa 0.276); no continuation, only the abscissa BFGS
    prob = lmi_sof.models.compleib("HE1")
    res = stabilize(prob, use_continuation=False, seed=0)
    assert res.success and res.method == "abscissa-bfgs"
    assert _abscissa(prob, res.G) == pytest.approx(res.abscissa, abs=1e-12)


def test_abscissa_gradient_matches_finite_differences():
    prob = lmi_sof.models.compleib("HE2")
    theta = np.array([0.3, -0.2, 0.5, 0.1])
    a, g = abscissa_and_gradient(prob, theta)
    h = 1e-7
    fd = [(abscissa_and_gradient(prob, theta + h * e)[0]
           - abscissa_and_gradient(prob, theta - h * e)[0]) / (2 * h) for e in np.eye(4)]
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-8)


def test_unstable_fixed_mode_reports_the_best_abscissa():
    # x3 is an unstable mode (Re = 0.5) that u cannot reach: no gain stabilises
    A = np.diag([-1.0, -2.0, 0.5])
    B = np.array([[1.0], [1.0], [0.0]])
    C = np.array([[1.0, 1.0, 1.0]])
    prob = lmi_sof.SOFProblem.lq(A, B, C, np.eye(3), np.eye(1), np.eye(3))
    res = stabilize(prob, seed=0, max_runs=3)
    assert not res.success and res.status == "no_stabilizing_gain"
    assert res.abscissa == pytest.approx(0.5, rel=1e-9)
    assert res.fixed_modes and res.fixed_modes[0] == pytest.approx(0.5, rel=1e-9)
    assert "fixed modes" in res.message
    out = lmi_sof.solve(prob, "newton")
    assert out.status == "no_stabilizing_gain" and not out.success
