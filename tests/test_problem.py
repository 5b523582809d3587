"""Problem construction, validation and the named errors for bad input."""

from __future__ import annotations

import control
import numpy as np
import pytest

import lmi_sof
from lmi_sof import Plant, SOFProblem
from lmi_sof.errors import (
    DiscreteTimeError,
    NonFiniteError,
    ShapeError,
    UnsupportedProblemError,
    WeightError,
)

A = np.array([[0.0, 1.0], [-2.0, -3.0]])
B = np.array([[0.0], [1.0]])
C = np.array([[1.0, 0.0]])


def test_wrong_shape_names_matrix_and_shapes():
    with pytest.raises(ShapeError) as err:
        SOFProblem.lq(A, np.ones((3, 1)), C, np.eye(2), np.eye(1), np.eye(2))
    msg = str(err.value)
    assert "'B'" in msg and "2x?" in msg and "3x1" in msg
    assert isinstance(err.value, ValueError)


def test_non_square_a():
    with pytest.raises(ShapeError, match="'A'.*square"):
        SOFProblem.lq(np.ones((2, 3)), B, C, np.eye(2), np.eye(1), np.eye(2))
    with pytest.raises(ShapeError, match="'A'"):
        Plant(A=np.ones((2, 3)), Bu=B)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nan_and_inf_are_rejected(bad):
    A_bad = A.copy()
    A_bad[0, 0] = bad
    with pytest.raises(NonFiniteError, match="'A'"):
        SOFProblem.lq(A_bad, B, C, np.eye(2), np.eye(1), np.eye(2))


def test_indefinite_weights():
    with pytest.raises(WeightError, match="'Q'.*semidefinite"):
        SOFProblem.lq(A, B, C, np.diag([1.0, -1.0]), np.eye(1), np.eye(2))
    with pytest.raises(WeightError, match="'R'.*definite"):
        SOFProblem.lq(A, B, C, np.eye(2), np.zeros((1, 1)), np.eye(2))
    with pytest.raises(WeightError, match="not symmetric"):
        SOFProblem.lq(A, B, C, np.array([[1.0, 0.5], [0.0, 1.0]]), np.eye(1), np.eye(2))
    plant = Plant(A=A, Bu=B, Cy=C)
    with pytest.raises(WeightError, match="Wzz"):
        SOFProblem.from_plant(plant, Wzz=-np.eye(2))


def test_discrete_time_data_is_rejected():
    sysd = control.ss(A, np.hstack([B, B]), np.vstack([C, C]), 0, dt=0.1)
    with pytest.raises(DiscreteTimeError, match="dt=0.1"):
        SOFProblem.from_statespace(sysd, controls=[0], measurements=[0], disturbances=[1])
    with pytest.raises(DiscreteTimeError, match="REA4"):
        lmi_sof.models.compleib("REA4")
    assert lmi_sof.models.compleib("REA4", allow_discrete=True).n == 8


def test_from_statespace_partitions():
    sys = control.ss(A, np.hstack([B, [[1.0], [0.0]]]), np.vstack([C, [[0.0, 1.0]]]),
                     np.zeros((2, 2)))
    prob = SOFProblem.from_statespace(sys, controls=[0], disturbances=[1], measurements=[0],
                                      performance=[1], Wuu=np.eye(1))
    assert prob.gain_shape == (1, 1) and prob.plant.md == 1
    np.testing.assert_allclose(prob.Sxx, [[1.0, 0.0], [0.0, 0.0]])


def test_dyu_transform_round_trip():
    rng = np.random.default_rng(0)
    plant = Plant(A=A, Bu=B, Cy=np.eye(2), Dyu=rng.standard_normal((2, 1)))
    prob = SOFProblem.from_plant(plant)
    G_hat = rng.standard_normal((1, 2))
    G = prob.transformed_gain(G_hat)
    np.testing.assert_allclose(G, np.linalg.solve(np.eye(1) + G_hat @ plant.Dyu, G_hat))
    np.testing.assert_allclose(prob.physical_gain(G), G_hat)


def test_compleib_feedthrough_affine_sets():
    # the finite-cost condition pins some directions of G
    pinned = {"HE3": (20, 24), "AC7": (1, 2), "AC9": (15, 20), "AC12": (11, 12),
              "DLR1": (2, 4), "TF1": (6, 8), "NN9": (5, 6)}
    for name, (k, mp) in pinned.items():
        prob = lmi_sof.models.compleib(name)
        assert (prob.n_free, prob.m * prob.p) == (k, mp), name
        assert prob.infinite_cost_reason is None
    for name in ("AC4", "HE6", "NN13"):
        prob = lmi_sof.models.compleib(name)
        assert "infinite" in prob.infinite_cost_reason
        res = lmi_sof.solve(prob, "newton")
        assert res.status == "infinite_cost" and res.J == np.inf and not res.success


def test_gain_on_affine_set_satisfies_feedthrough_condition():
    prob = lmi_sof.models.compleib("AC9")
    G = prob.parametrization.gain(np.random.default_rng(0).standard_normal(prob.n_free))
    np.testing.assert_allclose(prob.D11 - prob.D12 @ G @ prob.D21, 0, atol=1e-12)


def test_dyu_with_gain_dependent_feedthrough_is_unsupported():
    plant = Plant(A=A, Bu=B, Bd=B, Cy=C, Dyu=[[0.1]], Dyd=[[1.0]], Cz=np.eye(2),
                  Dzu=[[1.0], [0.0]])
    with pytest.raises(UnsupportedProblemError, match="Dyu"):
        SOFProblem.from_plant(plant, Wuu=np.zeros((1, 1)))


def test_special_cases_state_feedback_and_estimation():
    sf = SOFProblem.state_feedback(A, B, Bd=np.eye(2), Cz=np.eye(2), Dzu=np.zeros((2, 1)))
    np.testing.assert_array_equal(sf.C, np.eye(2))
    est = SOFProblem.state_estimation(A, C, Bd=np.eye(2), Dyn=[[1.0]], feedthrough="ignore")
    assert est.gain_shape == (2, 1)
    np.testing.assert_array_equal(est.B, np.eye(2))
    res = lmi_sof.solve(est, "newton")
    assert res.success
    # the optimal estimator gain is the Kalman gain
    from scipy.linalg import solve_continuous_are

    Y = solve_continuous_are(A.T, C.T, np.eye(2), np.eye(1))
    np.testing.assert_allclose(res.G, Y @ C.T, rtol=1e-7)


def test_mask_shape_error():
    with pytest.raises(ShapeError, match="mask"):
        SOFProblem.lq(A, B, C, np.eye(2), np.eye(1), np.eye(2), mask=np.ones((2, 2), bool))
