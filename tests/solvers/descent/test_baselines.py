"""Classical and scipy baselines reach the same optima as Newton on HE1."""

from __future__ import annotations

import numpy as np
import pytest

import lmi_sof

METHODS = ["anderson-moore", "bfgs", "trust-exact"]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("weights,J", [("lq", 13.31145053), ("h2", 0.0090942906)])
def test_baselines_reach_he1_optimum(method, weights, J):
    res = lmi_sof.solve(lmi_sof.models.helicopter(weights), method)
    assert res.success, res.message
    assert res.J == pytest.approx(J, rel=1e-7)


def test_levine_athans_reports_destabilisation_or_converges():
    res = lmi_sof.solve(lmi_sof.models.helicopter("lq"), "levine-athans")
    assert res.status in ("converged", "destabilized", "max_iterations")
    if res.status == "destabilized":
        assert np.isfinite(res.J)  # the last stabilising gain is kept


def test_levine_athans_converges_on_stable_lq_problem():
    rng = np.random.default_rng(0)
    n = 4
    A = rng.standard_normal((n, n)) - 3 * np.eye(n)
    prob = lmi_sof.SOFProblem.lq(A, rng.standard_normal((n, 1)), rng.standard_normal((2, n)),
                                 np.eye(n), np.eye(1), np.eye(n))
    la = lmi_sof.solve(prob, "levine-athans", G0=np.zeros((1, 2)))
    nt = lmi_sof.solve(prob, "newton", G0=np.zeros((1, 2)))
    assert la.success
    assert la.J == pytest.approx(nt.J, rel=1e-7)


@pytest.mark.parametrize("method", METHODS + ["newton"])
def test_same_start_same_local_optimum_on_random_plants(method):
    prob = lmi_sof.models.random_problem(6, 2, 2, seed=3)
    G0 = prob.meta["G_stab"]
    ref = lmi_sof.solve(prob, "newton", G0=G0)
    res = lmi_sof.solve(prob, method, G0=G0)
    assert res.success
    assert res.J == pytest.approx(ref.J, rel=1e-6)
