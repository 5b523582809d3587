"""Multi-model ILMI: one Riccati-eliminated block per point, the multi-point Newton's optimum."""

from __future__ import annotations

import numpy as np
import pytest

import lmi_sof
from lmi_sof.errors import NotStabilizingError, OptionError
from lmi_sof.gla.multipoint import multipoint_newton
from lmi_sof.result import Status
from lmi_sof.solvers.lmi.multimodel import multimodel_ilmi

G0 = np.array([[1.6], [-6.5]])


@pytest.fixture(scope="module")
def points():
    base = lmi_sof.models.helicopter("lq")
    return [base, base.shifted(0.3), base.shifted(0.6)]


def test_reaches_the_multipoint_newton_optimum(points):
    res = multimodel_ilmi(points, G0, weights=[1.0, 2.0, 0.5])
    ref = multipoint_newton(points, G0, weights=[1.0, 2.0, 0.5])
    assert res.status == Status.CONVERGED, res.message
    assert abs(res.J - ref.J) / ref.J < 1e-8
    assert np.allclose(res.G, ref.G, rtol=1e-4)
    assert res.success and all(res.proved)
    # one certificate per point, each a bound on its own cost
    assert np.all(res.bound_points >= res.J_points * (1 - 1e-12))
    assert res.bound == pytest.approx(float(np.dot([1.0, 2.0, 0.5], res.bound_points)))
    # the per-step bound of every accepted step never increases
    acc = res.history[res.history["accepted"]]
    assert np.all(np.diff(acc["step_bound"].to_numpy()) <= 0)


def test_extrapolated_gain_above_the_bound_gets_no_step(points):
    """The extrapolation's merit test (as in ilmi): an Anderson gain gets a convex step
    only if its weighted cost is at most the bound certified before the step (from this
    start one extrapolation is worse)."""
    res = multimodel_ilmi(points, G0)
    assert res.status == Status.CONVERGED, res.message
    h = res.history
    before = h["bound"].shift(1, fill_value=np.inf)
    mixed = h["kind"] == "anderson"
    assert mixed.sum() >= 3
    assert np.all(h.loc[mixed, "start_J"] <= before[mixed])
    assert "got no step" in res.message


def test_one_point_is_the_ilmi_optimum(points):
    one = multimodel_ilmi(points[:1], G0)
    ref = lmi_sof.solve(points[0], "ilmi", G0=G0)
    assert abs(one.J - ref.J) / ref.J < 1e-9


def test_bad_input(points):
    with pytest.raises(NotStabilizingError):
        multimodel_ilmi(points, np.zeros((2, 1)))
    with pytest.raises(OptionError):
        multimodel_ilmi(points, G0, weights=[1.0, -1.0, 1.0])
    with pytest.raises(OptionError):
        multimodel_ilmi([], G0)
