"""Random test plants."""

from __future__ import annotations

import numpy as np

import lmi_sof


def test_random_problem_is_stabilisable_by_its_stored_gain_and_reproducible():
    a = lmi_sof.models.random_problem(8, 2, 3, seed=5)
    b = lmi_sof.models.random_problem(8, 2, 3, seed=5)
    np.testing.assert_array_equal(a.A, b.A)
    assert np.isfinite(lmi_sof.cost(a, a.meta["G_stab"]))
