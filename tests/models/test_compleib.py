"""The shipped COMPleib data."""

from __future__ import annotations

import numpy as np
import pytest

import lmi_sof
from lmi_sof.models import compleib_info, compleib_names


def test_all_62_problems_ship_and_build():
    names = compleib_names()
    assert len(names) == 62
    for name in names:
        info = compleib_info(name)
        if info["discrete_time"] or info["n"] > 100:
            continue
        prob = lmi_sof.models.compleib(name)
        assert prob.n == info["n"] and prob.name == name
        assert "reference" in prob.meta


def test_he1_matrices_and_sign_convention():
    prob = lmi_sof.models.compleib("he1")
    assert prob.A.shape == (4, 4) and prob.gain_shape == (2, 1)
    assert prob.A[1, 3] == pytest.approx(-4.0208)
    # COMPleib writes u = F y; lmi_sof writes u = -G y
    F = np.array([[0.1], [0.5]])
    np.testing.assert_allclose(prob.closed_loop_matrix(-F), prob.A + prob.B @ F @ prob.C)


def test_unknown_name():
    with pytest.raises(KeyError, match="unknown COMPleib problem"):
        lmi_sof.models.compleib("XYZ9")


def test_helicopter_weights_argument():
    with pytest.raises(ValueError, match="weights"):
        lmi_sof.models.helicopter("foo")
