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


# ------------------------------------------------- the stopping rule is invariant to scaling
SCALE_METHODS = ["newton", "bfgs", "anderson-moore", "trust-exact"]


@pytest.fixture(scope="module")
def he1_scaled_gains():
    he = lmi_sof.models.helicopter("lq")
    Q, R, X0 = he.meta["Q"], he.meta["R"], he.meta["X0"]
    out = {}
    for method in SCALE_METHODS:
        for s in (1.0, 1e-6, 1e6):
            prob = lmi_sof.SOFProblem.lq(he.A, he.B, he.C, s * Q, s * R, X0)
            out[method, s] = lmi_sof.solve(prob, method)
    return out


@pytest.mark.parametrize("method", SCALE_METHODS)
@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_scaling_the_weights_does_not_change_the_gain(he1_scaled_gains, method, scale):
    ref, res = he1_scaled_gains[method, 1.0], he1_scaled_gains[method, scale]
    assert ref.success and res.success, res.message
    err = np.max(np.abs(res.G - ref.G)) / np.max(np.abs(ref.G))
    assert err <= 1e-6
    assert res.J / scale == pytest.approx(13.31145053, rel=1e-8)


@pytest.mark.parametrize("method", SCALE_METHODS + ["levine-athans"])
def test_small_weights_do_not_stop_at_the_start_gain(method):
    # Q, R, X0 scaled by 1e-4: the former test ||grad|| <= tol max(1, J) held at G = 0
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    B, C = np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]])
    G = {}
    for s in (1.0, 1e-4):
        prob = lmi_sof.SOFProblem.lq(A, B, C, s * np.eye(2), s * np.eye(1), s * np.eye(2))
        res = lmi_sof.solve(prob, method, G0=np.zeros((1, 1)))
        assert res.success, res.message
        G[s] = float(res.G[0, 0])
    assert G[1e-4] == pytest.approx(G[1.0], rel=1e-6)
    assert G[1.0] == pytest.approx(0.1108, abs=1e-3)  # not the start G = 0


@pytest.mark.parametrize("method", ["newton", "bfgs"])
@pytest.mark.parametrize("weights", ["lq", "h2"])
def test_no_warning_escapes(method, weights):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = lmi_sof.solve(lmi_sof.models.helicopter(weights), method)
    assert res.success, res.message
