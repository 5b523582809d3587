"""The convex step with noise in the measurement (D21 != 0), by Riccati elimination."""

from __future__ import annotations

import numpy as np
import pytest
from sof_fixtures import check_step_derivatives

import lmi_sof
from lmi_sof.solvers.lmi.fractional_step import FractionalRiccatiStep
from lmi_sof.solvers.lmi.lmi_blocks import CLARABEL_SETTINGS, scale_problem
from lmi_sof.solvers.lmi.sdp_step import ConvexConcaveSDP

TIGHT = dict(CLARABEL_SETTINGS, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)


def _noisy_problem(d21):
    base = lmi_sof.models.helicopter("lq")
    return lmi_sof.SOFProblem(A=base.A, B=base.B, C=base.C, B1=base.B1, C1=base.C1,
                              D11=base.D11, D12=base.D12, D21=np.array([d21]), Dyu=None,
                              mask=None, setting="stochastic", feedthrough="ignore")


def _setup(d21, shrink):
    prob = _noisy_problem(d21)
    ref = lmi_sof.solve(prob, "newton")
    sd = scale_problem(prob)
    G = sd.to_scaled_gain(prob.transformed_gain(ref.G)) * shrink
    X = sd.inflated_lyapunov(G, 1e-8)
    assert X is not None and sd.has_d21
    return prob, sd, G, X


@pytest.mark.parametrize("d21,shrink", [([0.3, 0, 0, 0.2], 0.8), ([0.1, 0.5, 0.2, 0], 0.7)])
def test_fractional_step_equals_the_sdp_step(d21, shrink):
    """The SDP path's tangent-bound step and its Riccati elimination: the same step."""
    _, sd, G, X = _setup(d21, shrink)
    sdp = ConvexConcaveSDP(sd, margin=1e-8, solver="CLARABEL", settings=TIGHT, mode="ccp")
    sdp.set_point(X)
    out = sdp.sdp.solve()
    assert out.solved
    Gs, Ps = sdp.solution()
    step = FractionalRiccatiStep(sd, eps=float(sdp.eps.value))
    step.set_point(X)
    sol = step.minimise(sd.theta_of(G))
    assert sol.converged, sol.message
    assert sol.point.phi == pytest.approx(out.value, rel=1e-7)
    assert np.linalg.norm(sol.point.G - Gs) <= 1e-4 * np.linalg.norm(Gs)
    assert np.linalg.norm(sol.point.P - Ps) <= 1e-5 * np.linalg.norm(Ps)


@pytest.mark.parametrize("tau", [1.0, 3.0])
def test_fractional_step_derivatives(tau):
    _, sd, G, X = _setup([0.3, 0, 0, 0.2], 0.8)
    step = FractionalRiccatiStep(sd, eps=1e-10)
    step.set_point(X, center=0.95 * G, tau=tau)
    pt = check_step_derivatives(step, sd.theta_of(G))
    # the step objective bounds the certificate's own cost tr(B_cl' P- B_cl) from above
    Bcl = sd.B1 - sd.B @ pt.G @ sd.D21
    assert pt.phi >= float(np.sum(Bcl * (pt.P @ Bcl)))


def test_tight_at_the_start():
    """At ``X = P(G)`` and ``θ = θ(G)`` the step objective is the cost ``J(G)``."""
    prob, sd, G, _ = _setup([0.3, 0, 0, 0.2], 0.8)
    step = FractionalRiccatiStep(sd)
    Acl, W1 = step.closed_loop(G)
    X = step._schur(Acl).solve_observability(W1)
    step.set_point(X, center=G, tau=2.0)
    pt = step.evaluate(sd.theta_of(G))
    J = lmi_sof.cost(prob, sd.physical(G))
    assert pt.phi * sd.J_scale == pytest.approx(J, rel=1e-10)
