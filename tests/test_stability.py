"""The one stability test: abscissa, spectral radius, marginal relative to the spectrum."""

from __future__ import annotations

import numpy as np
import pytest

import lmi_sof
from lmi_sof.stability import MARGINAL_RTOL, is_stable, spectral_abscissa, stability_margin


def test_abscissa_radius_and_verdicts():
    sm = stability_margin(np.diag([-2.0, -0.5]))
    assert sm.abscissa == -0.5 and sm.radius == 2.0 and sm.stable and not sm.marginal
    assert not is_stable(np.diag([-1.0, 0.0])) and spectral_abscissa(np.eye(2)) == 1.0
    assert not stability_margin(np.full((2, 2), np.nan)).stable


@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e6])
def test_marginal_is_relative_to_the_spectrum(scale):
    # a slow pole at -1e-11 beside one at -10: stable, but no margin worth the name;
    # the verdict is the same in any time unit (scale) and in any state coordinates
    T = np.array([[1.0, 1e4], [0.0, 1.0]])
    A = scale * T @ np.diag([-10.0, -1e-11]) @ np.linalg.inv(T)
    sm = stability_margin(A)
    assert sm.stable and sm.marginal
    assert not stability_margin(scale * np.diag([-10.0, -1e-6])).marginal
    assert "no stability margin" in sm.describe()
    assert MARGINAL_RTOL < 1e-6


def test_problem_stability_uses_the_transformed_gain():
    prob = lmi_sof.SOFProblem.lq(np.diag([1.0, -1.0]), np.array([[1.0], [0.0]]), np.eye(2),
                                 np.eye(2), np.eye(1), np.eye(2))
    assert not prob.stability(np.zeros((1, 2))).stable
    assert prob.stability(np.array([[3.0, 0.0]])).stable
