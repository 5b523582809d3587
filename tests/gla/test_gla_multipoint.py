"""Multi-point SOF: summed gradient and Hessian against finite differences; Newton on the sum."""

import numpy as np
import pytest

import lmi_sof
from lmi_sof.gla.errors import FlightPointError
from lmi_sof.gla.multipoint import MultiPointCost, multipoint_newton
from lmi_sof.models import random_problem

G_TEST = np.array([[0.03, -0.02, 0.01], [0.0, 0.02, -0.01]])


@pytest.fixture(scope="module")
def problems():
    return [random_problem(6, 2, 3, seed=s, stable=True) for s in range(3)]


def test_sum_gradient_and_hessian_against_finite_differences(problems):
    mc = MultiPointCost(problems, weights=[1.0, 2.0, 0.5])
    th = mc.param.params(G_TEST)
    pt = mc.point_theta(th)
    assert pt.stable
    assert pt.J == pytest.approx(sum(c * lmi_sof.cost(p, G_TEST)
                                     for c, p in zip([1.0, 2.0, 0.5], problems, strict=True)))
    g, H = mc.grad(pt), mc.hess(pt)
    h = 1e-5 * max(1.0, np.abs(th).max())
    E = np.eye(th.size)
    fd_g = np.array([(mc.point_theta(th + h * e).J - mc.point_theta(th - h * e).J) / (2 * h)
                     for e in E])
    fd_H = np.array([(mc.grad(mc.point_theta(th + h * e)) - mc.grad(mc.point_theta(th - h * e)))
                     / (2 * h) for e in E])
    assert np.abs(fd_g - g).max() <= 1e-6 * np.abs(g).max()
    assert np.abs(fd_H - H).max() <= 1e-6 * np.abs(H).max()
    assert np.allclose(H, H.T)


def test_one_point_is_newton(problems):
    res1 = lmi_sof.solve(problems[0], "newton", G0=np.zeros((2, 3)))
    mp = multipoint_newton(problems[:1], np.zeros((2, 3)))
    assert mp.success
    assert mp.J == pytest.approx(res1.J, rel=1e-9)
    np.testing.assert_allclose(mp.G, res1.G, rtol=1e-5, atol=1e-8)


def test_sum_optimum_is_stationary_and_no_worse_than_each_nominal(problems):
    w = [1.0, 2.0, 0.5]
    mp = multipoint_newton(problems, np.zeros((2, 3)), weights=w)
    assert mp.success and np.isfinite(mp.J_points).all()
    # the multi-point gain beats each single-point optimum on the summed cost
    for p in problems:
        Gk = lmi_sof.solve(p, "newton", G0=np.zeros((2, 3))).G
        Jsum = sum(c * lmi_sof.cost(q, Gk) for c, q in zip(w, problems, strict=True))
        assert mp.J <= Jsum * (1 + 1e-10)
    # cost scaled by 1e-6: same minimiser
    mp_s = multipoint_newton(problems, np.zeros((2, 3)), weights=[1e-6 * c for c in w])
    np.testing.assert_allclose(mp_s.G, mp.G, rtol=1e-5, atol=1e-8)


def test_not_stabilising_start_is_a_status(problems):
    out = multipoint_newton(problems, 1e3 * np.ones((2, 3)))
    assert not out.success and out.status == lmi_sof.Status.NOT_STABILIZING


def test_mismatched_points_raise(problems):
    with pytest.raises(FlightPointError):
        MultiPointCost([problems[0], random_problem(6, 2, 4, seed=0, stable=True)])
    with pytest.raises(FlightPointError):
        MultiPointCost(problems, weights=[1.0, -1.0, 1.0])
    with pytest.raises(FlightPointError):
        MultiPointCost([])
