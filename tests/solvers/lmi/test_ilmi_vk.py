"""Tests of method "ilmi-vk" (plain P-K alternation after the ILMI initialisation)."""

from __future__ import annotations

import numpy as np
import pytest

import lmi_sof
from lmi_sof.result import Status

pytestmark = pytest.mark.filterwarnings("ignore:Solution may be inaccurate")


def test_vk_monotone_certified_and_stalls_on_he1():
    prob = lmi_sof.models.helicopter("lq")
    res = lmi_sof.solve(prob, "ilmi-vk")
    h = res.history
    b = h["bound"].to_numpy(dtype=float)
    b = b[np.isfinite(b)]
    assert np.all(np.diff(b) <= 0.0)
    assert res.info["certificate_violations"] == 0
    assert res.bound >= res.J
    assert set(h["phase"]) >= {"vk-P", "vk-K"}
    # the point of the variant: it stops above the local optimum and says so
    assert res.status == Status.STALLED
    assert res.J > 13.31145053 * (1 + 1e-3)


def test_vk_never_beats_ilmi_on_random_plant():
    prob = lmi_sof.models.random_problem(6, 2, 2, seed=2)
    vk = lmi_sof.solve(prob, "ilmi-vk")
    il = lmi_sof.solve(prob, "ilmi")
    assert vk.J >= il.J * (1 - 1e-9)
    assert vk.status in (Status.STALLED, Status.CONVERGED)


def test_vk_statuses():
    prob = lmi_sof.models.helicopter("lq")
    assert lmi_sof.solve(prob, "ilmi-vk", max_sdp=2).status == Status.MAX_ITERATIONS
    A = np.diag([1.0, -1.0])
    ns = lmi_sof.SOFProblem.lq(A, np.array([[0.0], [1.0]]), np.eye(2), np.eye(2), np.eye(1),
                               np.eye(2))
    assert lmi_sof.solve(ns, "ilmi-vk").status == Status.NO_STABILIZING_GAIN
    big = lmi_sof.models.random_problem(10, 2, 3, seed=7)
    assert lmi_sof.solve(big, "ilmi-vk", time_limit=0).status == Status.TIME_LIMIT
