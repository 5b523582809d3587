"""Newton from G0=None: the start portfolio, its reproducibility and the certified flag."""

from __future__ import annotations

import numpy as np
import pytest

import lmi_sof
from lmi_sof.result import Status
from lmi_sof.solvers.descent.search import Polished, group_minima, portfolio_size

# HE4 (COMPleib H2 weights) has two local minima about 4.5 % apart
J_HE4_LOW, J_HE4_HIGH = 433.6079614, 453.4021784


@pytest.fixture(scope="module")
def he4():
    prob = lmi_sof.models.compleib("HE4")
    return prob, lmi_sof.solve(prob, "newton", seed=0)


def test_two_minima_the_lower_is_returned(he4):
    prob, res = he4
    assert res.success
    costs = sorted(m["J"] for m in res.info["search"]["minima"])
    assert res.info["search"]["n_minima"] >= 2
    assert res.J == pytest.approx(costs[0], rel=1e-12)
    assert res.J == pytest.approx(J_HE4_LOW, rel=1e-8)
    assert any(c == pytest.approx(J_HE4_HIGH, rel=1e-8) for c in costs)
    # the answer is what the cost says of the returned gain, and it stabilises
    assert lmi_sof.cost(prob, res.G) == pytest.approx(res.J, rel=1e-10)
    assert np.max(np.linalg.eigvals(prob.closed_loop_matrix(res.G)).real) < 0


def test_with_g0_newton_stays_local(he4):
    prob, res = he4
    minima = res.info["search"]["minima"]
    high = next(g for m, g in zip(minima, res.info["search"]["minima_gains"], strict=True)
                if m["J"] == pytest.approx(J_HE4_HIGH, rel=1e-8))
    local = lmi_sof.solve(prob, "newton", G0=high)
    assert local.J == pytest.approx(J_HE4_HIGH, rel=1e-9)
    assert "search" not in local.info


def test_search_is_reproducible_with_a_seed():
    prob = lmi_sof.models.compleib("AC6")
    a = lmi_sof.solve(prob, "newton", seed=7)
    b = lmi_sof.solve(prob, "newton", seed=7)
    np.testing.assert_array_equal(a.G, b.G)
    def log(r):
        return [{k: v for k, v in s.items() if k != "time"} for s in r.info["search"]["starts"]]

    assert log(a) == log(b) and len(log(a)) >= 5
    assert [m["J"] for m in a.info["search"]["minima"]] == [
        m["J"] for m in b.info["search"]["minima"]]


def test_certified_local_minimum_is_a_cholesky_fact():
    prob = lmi_sof.models.helicopter("lq")
    res = lmi_sof.solve(prob, "newton")
    assert res.info["certified_local_minimum"]
    H = lmi_sof.hessian(prob, res.G)
    np.linalg.cholesky(H)  # raises if not positive definite
    g = lmi_sof.gradient(prob, res.G).ravel()
    assert np.sqrt(g @ np.linalg.solve(H, g) / res.J) <= 1e-8


def test_start_budget_scales_with_size():
    assert portfolio_size(8) > portfolio_size(100) > portfolio_size(300) == 0
    assert portfolio_size(300, starts=3) == 3


def test_executor_gives_the_serial_answer():
    from concurrent.futures import ThreadPoolExecutor

    prob = lmi_sof.models.compleib("AC6")
    serial = lmi_sof.solve(prob, "newton", seed=1)
    with ThreadPoolExecutor(2) as ex:
        par = lmi_sof.solve(prob, "newton", seed=1, executor=ex)
    assert par.J == pytest.approx(serial.J, rel=1e-12)
    assert par.info["search"]["n_minima"] == serial.info["search"]["n_minima"]


def _polished(label, J, theta, status, certified):
    theta = np.asarray(theta, dtype=float)
    return Polished(label=label, theta0=theta, theta=theta, J=J, status=status, message="",
                    nit=1, time=0.0, nlyap=0, nfev=0, history=[], certified=certified)


def test_a_minimum_is_represented_by_its_certified_polish():
    # the stalled polish is lower by rounding only; the certified one must represent the minimum
    stalled = _polished("a", 1.0 - 1e-13, [1.0, 2.0], Status.STALLED, False)
    certified = _polished("b", 1.0, [1.0, 2.0 + 1e-9], Status.CONVERGED, True)
    other = _polished("c", 0.5, [3.0, -1.0], Status.CONVERGED, True)
    groups = group_minima([stalled, certified, other])
    assert [g[0].label for g in groups] == ["c", "b"]
    assert sorted(p.label for p in groups[1]) == ["a", "b"]
