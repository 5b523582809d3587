"""Tests of method "ilmi": every iterate the solution of a convex step, with its own certificate."""

from __future__ import annotations

import importlib
import warnings

import cvxpy as cp
import numpy as np
import pytest
from scipy.linalg import cholesky

import lmi_sof
from lmi_sof import verify
from lmi_sof.errors import OptionError
from lmi_sof.result import Status
from lmi_sof.solvers.frame import RunFrame
from lmi_sof.solvers.lmi import phases
from lmi_sof.solvers.lmi.ilmi import ilmi
from lmi_sof.solvers.lmi.riccati_step import RiccatiConvexStep

# the module (the package's name `bounds` is the function)
bounds_mod = importlib.import_module("lmi_sof.bounds")

J_HE1_LQ = 13.31145053


def independent_check(prob, res, tol=1e-10):
    """The returned certificate satisfies the inequality: numpy only, problem coordinates."""
    P = res.certificate
    G = prob.transformed_gain(res.G)
    Acl = prob.A - prob.B @ G @ prob.C
    W1 = (prob.Qxx - prob.Qxu @ G @ prob.C - (prob.Qxu @ G @ prob.C).T
          + prob.C.T @ G.T @ prob.Quu @ G @ prob.C)
    R = Acl.T @ P + P @ Acl + W1
    s = np.linalg.norm(P) * np.linalg.norm(Acl) + np.linalg.norm(W1)
    cholesky(P)  # raises if P is not positive definite
    cholesky(-(R + R.T) / 2 + tol * s * np.eye(prob.n))
    Bcl = prob.B1 - prob.B @ G @ prob.D21
    assert res.bound == pytest.approx(float(np.trace(P @ Bcl @ Bcl.T)), rel=1e-12)
    assert res.bound >= res.J * (1 - 1e-12)


def check_history(res, rtol=1e-12):
    """Bound monotonicity on the per-step bounds, not on the best-so-far column.

    Every plain step starts where the last accepted step ended (majorise-minimise), so
    its own certified bound is at most the last accepted bound; only the closing step
    that found no decrease may exceed it, by rounding. ``rtol``: the accuracy of the
    step's solver (rounding for Riccati steps, the interior-point tolerance for SDPs).
    """
    h = res.history
    steps = h[h["phase"].isin(["riccati", "ccp"])]
    last = float(res.info["bound1"])
    plain = steps[steps["kind"] == "plain"]
    assert len(plain), "no plain step"
    rows = list(steps.itertuples())
    for i, row in enumerate(rows):
        sb = float(row.step_bound)
        if row.kind == "plain" and np.isfinite(sb):
            closing = i == len(rows) - 1 and not row.accepted
            assert sb <= last * (1 + (1e-12 if closing else rtol)), (i, sb, last)
        if row.accepted:
            assert sb <= last * (1 + rtol)
            last = sb
    acc = h[h["accepted"].astype(bool) & np.isfinite(h["step_bound"].astype(float))]
    # every accepted step's certified bound is above the true cost of its gain
    assert len(acc) and np.all(acc["step_J"] <= acc["step_bound"] * (1 + 1e-12))
    for col in ("phase", "iteration", "J", "bound", "time", "nlyap", "nsdp"):
        assert col in h.columns


@pytest.fixture(scope="module")
def he1_lq():
    prob = lmi_sof.models.helicopter("lq")
    return prob, lmi_sof.solve(prob, "ilmi")


def test_he1_lq_reaches_the_optimum_with_certificates(he1_lq):
    prob, res = he1_lq
    assert res.status == Status.CONVERGED, res.message
    assert res.info["step"] == "riccati"
    assert abs(res.J - J_HE1_LQ) / J_HE1_LQ < 1e-8
    assert (res.bound - res.J) / res.J < 1e-6
    independent_check(prob, res)
    check_history(res)
    ric = res.history[res.history.phase == "riccati"]
    assert ric["accepted"].sum() == res.info["steps"]["plain"] + res.info["steps"]["anderson"]


def test_every_accepted_iterate_is_a_convex_step_solution(he1_lq):
    _, res = he1_lq
    h = res.history[res.history.phase == "riccati"]
    acc = h[h["accepted"].astype(bool)]
    assert set(acc["kind"]) <= {"plain", "anderson"}
    # each ended by the forcing rule: its Newton decrement (relative to the step
    # objective, both in the solver's units) fell to `forcing` of the step's start, or to
    # the inner tolerance
    forcing = lmi_sof.method_info("ilmi").defaults["forcing"]
    assert 0 < forcing < 1
    ok = ((acc["decrement_rel"] <= forcing * acc["start_decrement_rel"] * (1 + 1e-12))
          | (acc["decrement_rel"] <= 1e-13))
    assert ok.all() and acc["inner_converged"].all()


def test_exact_steps_are_step_minimisers():
    """``forcing=0``: every accepted iterate minimises its convex step to the inner tolerance."""
    res = lmi_sof.solve(lmi_sof.models.helicopter("lq"), "ilmi", forcing=0.0)
    assert res.status == Status.CONVERGED and abs(res.J - J_HE1_LQ) / J_HE1_LQ < 1e-8
    h = res.history[res.history.phase == "riccati"]
    acc = h[h["accepted"].astype(bool)]
    assert np.all(acc["decrement_rel"] <= 1e-8)
    assert acc["inner_converged"].all() and "inexact_steps" not in res.info


def test_every_accepted_iterate_is_proved(he1_lq):
    """HE1: every accepted certificate passes the rigorous test (a wrong margin fails it)."""
    prob, res = he1_lq
    counts = res.info["certificates"]
    assert counts["accepted"] == counts["tested"] == counts["proved"] > 10
    h = res.history[res.history.phase == "riccati"]
    assert h.loc[h["accepted"].astype(bool), "proved"].all()
    assert res.info["certificate_proof"]["proved"]
    assert res.info["certificate_proof"]["repair"] is None
    assert verify.lyapunov_certificate(prob, res.G, res.certificate).proved


def test_automatic_splitting_is_applied():
    """The plain scheme with tau='auto' converges where the classical step (tau=1) does not.

    HE1-lq: 147 plain steps with the automatic splitting, 1128 with tau = 1.
    """
    prob = lmi_sof.models.helicopter("lq")
    auto = lmi_sof.solve(prob, "ilmi", accelerate=False, max_steps=300)
    assert auto.status == Status.CONVERGED, auto.message
    taus = auto.history.loc[auto.history.phase == "riccati", "tau"].to_numpy(dtype=float)
    assert np.median(taus) > 1.5
    classical = lmi_sof.solve(prob, "ilmi", accelerate=False, max_steps=300, tau=1.0)
    assert classical.status == Status.MAX_ITERATIONS
    assert abs(auto.J - J_HE1_LQ) / J_HE1_LQ < 1e-8 < (classical.J - J_HE1_LQ) / J_HE1_LQ


def test_he1_h2_matches_newton():
    prob = lmi_sof.models.helicopter("h2")
    res = lmi_sof.solve(prob, "ilmi")
    ref = lmi_sof.solve(prob, "newton", G0=res.info["G1"])
    assert res.status == Status.CONVERGED, res.message
    assert abs(res.J - ref.J) / ref.J < 1e-6
    independent_check(prob, res)
    check_history(res)


def test_plain_schemes_are_monotone_and_slower():
    prob = lmi_sof.models.helicopter("lq")
    fast = lmi_sof.solve(prob, "ilmi", max_steps=40)
    for opts in ({"accelerate": False}, {"linearise": "certificate"}):
        plain = lmi_sof.solve(prob, "ilmi", max_steps=40, **opts)
        assert plain.status == Status.MAX_ITERATIONS
        check_history(plain)
        assert plain.J > fast.J


def test_sdp_path_is_the_plain_ccp():
    prob = lmi_sof.models.helicopter("lq")
    res = lmi_sof.solve(prob, "ilmi", step="sdp", max_sdp=10)
    assert res.status == Status.MAX_ITERATIONS
    assert res.info["step"] == "sdp" and res.info["step_reason"] == "requested"
    check_history(res)
    sb = res.history.loc[res.history.phase == "ccp", "step_bound"].to_numpy(dtype=float)
    # (P_k, G_k) is feasible for step k+1: the SDP bound itself is monotone
    assert np.all(np.diff(sb) <= 1e-9 * sb[0])
    independent_check(prob, res)


@pytest.mark.parametrize("spec", [(4, 1, 2, 0), (7, 2, 2, 4), (10, 2, 3, 7)])
def test_random_plants_match_newton(spec):
    n, m, p, seed = spec
    prob = lmi_sof.models.random_problem(n, m, p, seed=seed)
    res = lmi_sof.solve(prob, "ilmi")
    ref = lmi_sof.solve(prob, "newton", G0=res.info["G1"])
    assert res.status == Status.CONVERGED, res.message
    assert abs(res.J - ref.J) / ref.J < 1e-6
    independent_check(prob, res)


def test_structure_mask_is_kept():
    prob = lmi_sof.models.random_problem(8, 2, 3, seed=5)
    mask = np.array([[1, 1, 0], [0, 1, 1]], bool)
    pm = prob.with_mask(mask)
    res = lmi_sof.solve(pm, "ilmi")
    assert res.status == Status.CONVERGED, res.message
    assert np.all(res.G[~mask] == 0.0)
    ref = lmi_sof.solve(pm, "newton", G0=res.info["G1"])
    assert abs(res.J - ref.J) / ref.J < 1e-6
    independent_check(pm, res)


def test_dyu_change_of_variable():
    base = lmi_sof.models.helicopter("lq")
    prob = lmi_sof.SOFProblem(A=base.A, B=base.B, C=base.C, B1=base.B1, C1=base.C1,
                              D11=base.D11, D12=base.D12, D21=base.D21,
                              Dyu=np.array([[0.05, -0.02]]), mask=None, setting="lq")
    res = lmi_sof.solve(prob, "ilmi")
    ref = lmi_sof.solve(prob, "newton", G0=res.info["G1"])
    assert res.status == Status.CONVERGED, res.message
    assert abs(res.J - ref.J) / ref.J < 1e-6
    independent_check(prob, res)


def test_noise_in_measurement_uses_the_fractional_riccati_step():
    base = lmi_sof.models.helicopter("lq")
    prob = lmi_sof.SOFProblem(A=base.A, B=base.B, C=base.C, B1=base.B1, C1=base.C1,
                              D11=base.D11, D12=base.D12, D21=np.array([[0.3, 0, 0, 0.2]]),
                              Dyu=None, mask=None, setting="stochastic", feedthrough="ignore")
    res = lmi_sof.solve(prob, "ilmi")
    assert res.info["step"] == "riccati" and "D21 != 0" in res.info["step_reason"]
    assert res.status == Status.CONVERGED, res.message
    check_history(res)
    # the bound is the certificate's own, with the noise through the measurement
    assert res.bound >= res.J * (1 - 1e-12)
    assert res.J == pytest.approx(lmi_sof.solve(prob, "newton").J, rel=1e-9)
    # the SDP path stays available on request (the literature's plain procedure)
    sdp = lmi_sof.solve(prob, "ilmi", step="sdp", max_sdp=6)
    assert sdp.info["step"] == "sdp" and sdp.info["step_reason"] == "requested"


def test_start_from_G0_and_bad_G0():
    prob = lmi_sof.models.helicopter("lq")
    res = lmi_sof.solve(prob, "ilmi", G0=np.array([[1.6], [-6.5]]))
    assert res.status == Status.CONVERGED and res.info["phase1"] == "G0"
    assert res.nsdp == 0
    assert abs(res.J - J_HE1_LQ) / J_HE1_LQ < 1e-8
    bad = lmi_sof.solve(prob, "ilmi", G0=np.zeros((2, 1)))
    assert bad.status == Status.NOT_STABILIZING


def test_large_plant_start_without_sdp(monkeypatch):
    """Above SDP_PHASE1_MAX_N: the state-feedback start (projected LQR gain) or G = 0."""
    monkeypatch.setattr(phases, "SDP_PHASE1_MAX_N", 3)
    stable = lmi_sof.models.helicopter("lq").shifted(1.0)
    zero = lmi_sof.solve(stable, "ilmi", start="zero")
    assert zero.info["phase1"] == "zero" and zero.nsdp == 0
    assert zero.status == Status.CONVERGED
    sf = lmi_sof.solve(stable, "ilmi")
    assert sf.info["phase1"] == "state-feedback" and sf.nsdp == 0
    assert sf.status == Status.CONVERGED and sf.J == pytest.approx(zero.J, rel=1e-8)
    # the start is the projected LQR gain (or part of the way to it): not G = 0
    assert sf.info["state_feedback_fraction"] > 0
    assert np.linalg.norm(sf.info["G1"]) > 0 and sf.info["J1"] != zero.info["J1"]
    unstable = lmi_sof.models.helicopter("lq")
    res = lmi_sof.solve(unstable, "ilmi", start="zero")
    assert res.info["phase1"] == "continuation" and res.nsdp == 0
    assert abs(res.J - J_HE1_LQ) / J_HE1_LQ < 1e-8
    res = lmi_sof.solve(unstable, "ilmi")
    assert res.info["phase1"] in ("state-feedback", "continuation") and res.nsdp == 0
    assert abs(res.J - J_HE1_LQ) / J_HE1_LQ < 1e-8


def test_state_feedback_start_above_the_qz_size(monkeypatch):
    """Phase 0 at every size: above QZ_MAX_N a stable plant's LQR comes from
    Newton-Kleinman and phase 1 starts from it; an unstable one skips phase 0 (its reason)."""
    monkeypatch.setattr(phases, "SDP_PHASE1_MAX_N", 3)
    monkeypatch.setattr(phases, "UNSTABLE_LQR_MAX_N", 3)
    monkeypatch.setattr(bounds_mod, "QZ_MAX_N", 3)
    stable = lmi_sof.models.helicopter("lq").shifted(1.0)
    sf = lmi_sof.solve(stable, "ilmi")
    assert sf.info["lqr_method"] == "newton-kleinman"
    assert sf.info["phase1"] == "state-feedback" and sf.info["state_feedback_fraction"] > 0
    ref = lmi_sof.solve(stable, "newton")
    assert sf.status == Status.CONVERGED and sf.J == pytest.approx(ref.J, rel=1e-8)
    unstable = lmi_sof.solve(lmi_sof.models.helicopter("lq"), "ilmi")
    assert "unstable A" in unstable.info["lqr_reason"] and "lqr_method" not in unstable.info
    assert abs(unstable.J - J_HE1_LQ) / J_HE1_LQ < 1e-8


def test_zero_start_on_a_small_plant():
    """start='zero' skips the phase-1 SDP at every size (the continuation for HE1)."""
    res = lmi_sof.solve(lmi_sof.models.helicopter("lq"), "ilmi", start="zero")
    assert res.nsdp == 0 and res.info["phase1"] == "continuation"
    assert abs(res.J - J_HE1_LQ) / J_HE1_LQ < 1e-8


def test_no_stabilising_state_feedback():
    A = np.diag([1.0, -1.0])
    prob = lmi_sof.SOFProblem.lq(A, np.array([[0.0], [1.0]]), np.eye(2), np.eye(2), np.eye(1),
                                 np.eye(2))
    res = lmi_sof.solve(prob, "ilmi")
    assert res.status == Status.NO_STABILIZING_GAIN and "phase 0" in res.message
    assert res.certificate is None


def test_failed_lqr_is_not_a_proof_of_no_sof():
    """COMPleib NN16: the LQR Riccati equation fails (a mode on the axis), Newton stabilises it."""
    prob = lmi_sof.models.compleib("NN16")
    res = lmi_sof.solve(prob, "ilmi", time_limit=60)
    assert "LQR Riccati equation has no stabilising solution" in res.message
    assert "shift-continuation gain" in res.message
    assert np.isfinite(res.J) and res.certificate is not None
    assert res.J <= 1.01 * lmi_sof.solve(prob, "newton").J


def test_marginal_start_is_a_status_not_a_crash():
    """COMPleib TF3: the phase-1 gain is within the decay margin of the axis (no P_sigma)."""
    res = lmi_sof.solve(lmi_sof.models.compleib("TF3"), "ilmi", time_limit=60)
    assert res.status != Status.SOLVER_ERROR, res.info.get("traceback")
    assert "traceback" not in res.info


def test_bad_options_raise():
    prob = lmi_sof.models.helicopter("lq")
    for bad in ({"step": "newton"}, {"linearise": "x"}, {"max_steps": 0}, {"nope": 1}):
        with pytest.raises(OptionError):
            lmi_sof.solve(prob, "ilmi", **bad)


class _CountingFrame(RunFrame):
    """A frame whose clock is the number of step evaluations (machine-independent)."""

    ticks = 0

    def elapsed(self) -> float:
        return float(type(self).ticks)


def test_time_limit_is_checked_inside_steps(monkeypatch):
    orig = RiccatiConvexStep.evaluate

    def counted(self, *a, **k):
        _CountingFrame.ticks += 1
        return orig(self, *a, **k)

    monkeypatch.setattr(RiccatiConvexStep, "evaluate", counted)
    prob = lmi_sof.models.helicopter("lq")
    _CountingFrame.ticks = 0
    limit = 8.0
    frame = _CountingFrame(prob, method="ilmi", time_limit=limit)
    opts = {k: v for k, v in lmi_sof.method_info("ilmi").defaults.items() if k != "time_limit"}
    res = ilmi(prob, frame=frame, **opts)
    assert res.status == Status.TIME_LIMIT
    assert _CountingFrame.ticks <= 1.1 * limit + 1
    assert res.bound >= res.J and res.certificate is not None
    # no work after the budget that only a 'converged' status needs (the Hessian check)
    assert "predicted_decrease" not in res.info


def test_solver_warnings_are_information_not_errors(monkeypatch):
    orig = cp.Problem.solve

    def noisy(self, *a, **k):
        warnings.warn("Solution may be inaccurate. Try another solver.", UserWarning,
                      stacklevel=1)
        return orig(self, *a, **k)

    monkeypatch.setattr(cp.Problem, "solve", noisy)
    prob = lmi_sof.models.helicopter("lq")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = lmi_sof.solve(prob, "ilmi")
        sdp = lmi_sof.solve(prob, "ilmi", step="sdp", max_sdp=4)
    assert res.status == Status.CONVERGED, res.message
    assert res.info["solver_warnings"]["count"] >= 1
    assert "inaccurate" in res.info["solver_warnings"]["messages"][0]
    assert sdp.status == Status.MAX_ITERATIONS and sdp.info["solver_warnings"]["count"] == 4


def test_cost_scaling_invariance():
    prob = lmi_sof.models.helicopter("lq")
    small = lmi_sof.SOFProblem.lq(prob.A, prob.B, prob.C, 1e-6 * prob.meta["Q"],
                                  1e-6 * prob.meta["R"], prob.meta["X0"])
    a = lmi_sof.solve(prob, "ilmi")
    b = lmi_sof.solve(small, "ilmi")
    assert b.status == Status.CONVERGED
    assert np.allclose(a.G, b.G, rtol=1e-5, atol=1e-8)
    assert b.J == pytest.approx(1e-6 * a.J, rel=1e-8)


@pytest.mark.parametrize("name", ["AC7", "DLR1"])
def test_noise_in_the_measurement_compleib_proved(name):
    """COMPleib AC7, DLR1 (D21 != 0): Newton's J, every iterate and the returned one proved."""
    prob = lmi_sof.models.compleib(name)
    res = lmi_sof.solve(prob, "ilmi")
    ref = lmi_sof.solve(prob, "newton")
    assert res.status == Status.CONVERGED, res.message
    assert abs(res.J - ref.J) / ref.J < 1e-8
    assert res.info["certificate_proof"]["proved"]
    counts = res.info["certificates"]
    assert counts["proved"] == counts["accepted"]
    pf = verify.lyapunov_certificate(prob, prob.transformed_gain(res.G), res.certificate)
    assert pf.proved and pf.bound <= res.bound * (1 + 1e-12) and res.bound >= res.J


def test_extrapolated_gain_above_the_bound_gets_no_convex_step():
    """The Anderson safeguard: a step starts from an extrapolated gain only when that
    gain's true cost is at most the bound already certified (on the aircraft model two
    extrapolations are worse; each cost a convex step before it was rejected)."""
    res = lmi_sof.solve(lmi_sof.models.aircraft().sof_problem(), "ilmi")
    assert res.status == Status.CONVERGED, res.message
    h = res.history.reset_index(drop=True)
    before = h["bound"].shift(1)  # the certified bound when the step started
    mixed = h["kind"].isin(["anderson", "rejected"])
    assert mixed.sum() >= 5
    assert np.all(h.loc[mixed, "start_J"] <= before[mixed]), \
        h.loc[mixed, ["iteration", "kind", "start_J"]].assign(before=before[mixed])
    # a plain step starts from the last certified gain
    plain = h["kind"] == "plain"
    assert np.allclose(h.loc[plain, "start_J"], h["J"].shift(1)[plain], rtol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("model", ["aircraft", "crm"])
def test_large_models_reach_newton_with_a_proved_certificate(model):
    """Aircraft (115 states) and CRM (277): Newton's J to 1e-6, the certificate proved."""
    prob = (lmi_sof.models.aircraft().sof_problem() if model == "aircraft"
            else lmi_sof.models.crm())
    res = lmi_sof.solve(prob, "ilmi")
    ref = lmi_sof.solve(prob, "newton")
    assert res.status == Status.CONVERGED and res.info["phase1"] == "state-feedback"
    assert abs(res.J - ref.J) / ref.J < 1e-6
    pf = verify.lyapunov_certificate(prob, prob.transformed_gain(res.G), res.certificate)
    assert pf.proved and res.bound >= res.J
