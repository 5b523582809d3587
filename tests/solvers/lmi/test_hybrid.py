"""Tests of method "ilmi-ls" (convex-concave SDP steps + Anderson/line search on J, a hybrid)."""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np
import pytest

import lmi_sof
from lmi_sof.bounds import lqr_solution
from lmi_sof.result import Status
from lmi_sof.solvers.lmi.lmi_blocks import CLARABEL_SETTINGS, scale_problem
from lmi_sof.solvers.lmi.sdp_step import ConvexConcaveSDP, SVStep

J_HE1_LQ = 13.31145053

pytestmark = pytest.mark.filterwarnings("ignore:Solution may be inaccurate")


def _unstable_uncontrolled():
    """(A, B) stabilisable, but y = x1 cannot see the unstable x2: no SOF exists."""
    A = np.diag([1.0, 1.0])
    return lmi_sof.SOFProblem.lq(A, np.eye(2), np.array([[1.0, 0.0]]), np.eye(2), np.eye(2),
                                 np.eye(2), name="no-SOF")


@pytest.fixture(scope="module")
def he1_lq():
    prob = lmi_sof.models.helicopter("lq")
    return prob, lmi_sof.solve(prob, "ilmi-ls")


def _check_history(res):
    h = res.history
    b = h["bound"].to_numpy(dtype=float)
    b = b[np.isfinite(b)]
    assert np.all(np.diff(b) <= 0.0), "bound history increased"
    # every certified bound is above the true cost of its gain
    for J, bound in (("step_J", "step_bound"), ("sdp_J", "sdp_bound")):
        fin = h[np.isfinite(h[bound].astype(float)) & np.isfinite(h[J].astype(float))]
        assert np.all(fin[J] <= fin[bound] * (1 + 1e-9))
    for col in ("bound", "J", "sdp_time", "solver_status", "solver_iterations", "time", "phase"):
        assert col in h.columns


def test_he1_lq_optimum_certified(he1_lq):
    prob, res = he1_lq
    assert res.status == Status.CONVERGED, res.message
    assert abs(res.J - J_HE1_LQ) / J_HE1_LQ < 1e-4
    assert res.bound >= res.J and (res.bound - res.J) / res.J < 1e-5
    assert res.info["certificate_violations"] == 0
    assert abs(lmi_sof.cost(prob, res.G) - res.J) <= 1e-12 * res.J
    assert res.nsdp == len(res.history[res.history.solver_status != "none"])
    assert res.info["solver"] == "CLARABEL"
    assert res.info["solver_settings"]["tol_gap_rel"] == CLARABEL_SETTINGS["tol_gap_rel"]


def test_he1_lq_bound_never_increases(he1_lq):
    _check_history(he1_lq[1])


def test_he1_h2_matches_newton():
    prob = lmi_sof.models.helicopter("h2")
    res = lmi_sof.solve(prob, "ilmi-ls")
    ref = lmi_sof.solve(prob, "newton", G0=res.info["G1"])
    assert res.status == Status.CONVERGED, res.message
    assert abs(res.J - ref.J) / ref.J < 1e-3
    assert res.bound >= res.J
    assert res.info["certificate_violations"] == 0
    _check_history(res)


@pytest.mark.parametrize("spec", [(4, 1, 2, 0), (7, 2, 2, 4), (10, 2, 3, 7)])
def test_random_plants_match_newton(spec):
    n, m, p, seed = spec
    prob = lmi_sof.models.random_problem(n, m, p, seed=seed)
    res = lmi_sof.solve(prob, "ilmi-ls")
    ref = lmi_sof.solve(prob, "newton", G0=res.info["G1"])
    assert res.status == Status.CONVERGED, res.message
    assert abs(res.J - ref.J) / ref.J < 1e-3
    assert res.info["certificate_violations"] == 0


@pytest.mark.slow
def test_ten_random_plants_match_newton():
    specs = [(4, 1, 2), (5, 2, 2), (6, 2, 2), (6, 2, 3), (7, 2, 2), (8, 2, 3), (9, 3, 3),
             (10, 2, 3), (11, 3, 4), (12, 3, 3)]
    for seed, (n, m, p) in enumerate(specs):
        prob = lmi_sof.models.random_problem(n, m, p, seed=seed)
        res = lmi_sof.solve(prob, "ilmi-ls")
        ref = lmi_sof.solve(prob, "newton", G0=res.info["G1"])
        assert res.info["certificate_violations"] == 0
        assert res.status == Status.CONVERGED and abs(res.J - ref.J) / ref.J < 1e-3, prob.name


def test_structure_mask_is_kept():
    prob = lmi_sof.models.random_problem(8, 2, 3, seed=5)
    mask = np.array([[1, 1, 0], [0, 1, 1]], bool)
    pm = prob.with_mask(mask)
    res = lmi_sof.solve(pm, "ilmi-ls")
    assert res.status == Status.CONVERGED, res.message
    assert np.all(res.G[~mask] == 0.0)
    ref = lmi_sof.solve(pm, "newton", G0=res.info["G1"])
    assert abs(res.J - ref.J) / ref.J < 1e-3


def test_dyu_change_of_variable():
    base = lmi_sof.models.helicopter("lq")
    Dyu = np.array([[0.05, -0.02]])
    prob = lmi_sof.SOFProblem(A=base.A, B=base.B, C=base.C, B1=base.B1, C1=base.C1,
                              D11=base.D11, D12=base.D12, D21=base.D21, Dyu=Dyu,
                              mask=None, setting="lq")
    res = lmi_sof.solve(prob, "ilmi-ls")
    ref = lmi_sof.solve(prob, "newton", G0=res.info["G1"])
    assert res.status == Status.CONVERGED, res.message
    assert abs(res.J - ref.J) / ref.J < 1e-3
    masked = prob.with_mask(np.array([[True], [False]]))
    out = lmi_sof.solve(masked, "ilmi-ls")
    assert out.status == Status.UNSUPPORTED and "Dyu" in out.message


def test_start_from_G0():
    prob = lmi_sof.models.helicopter("lq")
    G0 = np.array([[1.6], [-6.5]])
    res = lmi_sof.solve(prob, "ilmi-ls", G0=G0)
    assert res.status == Status.CONVERGED
    assert res.info["phase1"] == "G0"
    assert abs(res.J - J_HE1_LQ) / J_HE1_LQ < 1e-4
    bad = lmi_sof.solve(prob, "ilmi-ls", G0=np.zeros((2, 1)))
    assert bad.status == Status.NOT_STABILIZING


def test_sdps_are_dpp_and_symmetric():
    prob = lmi_sof.models.helicopter("h2")
    lqr = lqr_solution(prob)
    sd = scale_problem(prob, J_lqr=lqr.J, X_lqr=lqr.X)
    rng = np.random.default_rng(0)
    for mode in ("ccp", "cao"):
        step = ConvexConcaveSDP(sd, margin=1e-8, solver="CLARABEL", settings=CLARABEL_SETTINGS,
                           mode=mode)
        assert step.sdp.problem.is_dpp()
        # blocks symmetric by construction: any values give a symmetric LMI matrix
        # (Clarabel reads one triangle only, so an asymmetric block would be silently cut)
        step.set_point(lqr.X * 1.1, alpha=0.3)
        R = rng.standard_normal((sd.n, sd.n))
        step.P.value = R + R.T
        step.theta.value = rng.standard_normal(sd.k)
        for con in step.sdp.problem.constraints:
            if isinstance(con, cp.constraints.PSD):
                V = con.args[0].value
                assert np.abs(V - V.T).max() <= 1e-12 * max(1.0, np.abs(V).max())
    sv = SVStep(sd, margin=1e-8, solver="CLARABEL", settings=CLARABEL_SETTINGS)
    assert sv.sdp.problem.is_dpp()
    # HE1 (h2) is badly scaled (J* ~ 9e-3): the scaled LQR cost is 1
    assert sd.J_scale == pytest.approx(lqr.J)


def test_solver_error_is_a_status(monkeypatch):
    prob = lmi_sof.models.helicopter("lq")

    def boom(self, *args, **kwargs):
        raise cp.error.SolverError("injected failure")

    monkeypatch.setattr(cp.Problem, "solve", boom)
    res = lmi_sof.solve(prob, "ilmi-ls", cao_max_outer=1)
    assert res.status == Status.SOLVER_ERROR
    assert "solver" in res.message


def test_solver_iteration_cap_is_a_status():
    res = lmi_sof.solve(lmi_sof.models.helicopter("lq"), "ilmi-ls", cao_max_outer=1,
                        solver_options={"max_iter": 2})
    assert res.status == Status.SOLVER_ERROR


def test_time_limit():
    prob = lmi_sof.models.random_problem(10, 2, 3, seed=7)
    res = lmi_sof.solve(prob, "ilmi-ls", time_limit=0)
    assert res.status == Status.TIME_LIMIT


def test_sdp_cap():
    res = lmi_sof.solve(lmi_sof.models.helicopter("lq"), "ilmi-ls", max_sdp=3)
    assert res.status == Status.MAX_ITERATIONS and res.nsdp == 3


def test_scs_is_flagged_uncertified():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = lmi_sof.solve(lmi_sof.models.helicopter("lq"), "ilmi-ls", solver="SCS", max_sdp=3,
                            solver_options={"max_iters": 5000})
    assert res.status == Status.UNCERTIFIED
    assert "SCS" in res.message and "not certified" in res.message
    assert res.info["solver_settings"]["max_iters"] == 5000


def test_noise_in_measurement_uses_tangent_bound():
    """D21 != 0 (B_cl depends on G): objective tr Z with the tangent block [[Z, .], [., 2X - P]]."""
    base = lmi_sof.models.helicopter("lq")
    prob = lmi_sof.SOFProblem(A=base.A, B=base.B, C=base.C, B1=base.B1, C1=base.C1,
                              D11=base.D11, D12=base.D12, D21=np.array([[0.3, 0, 0, 0.2]]),
                              Dyu=None, mask=None, setting="stochastic", feedthrough="ignore")
    res = lmi_sof.solve(prob, "ilmi-ls")
    ref = lmi_sof.solve(prob, "newton", G0=res.info["G1"])
    assert res.status == Status.CONVERGED, res.message
    assert abs(res.J - ref.J) / ref.J < 1e-3
    assert res.info["certificate_violations"] == 0
    plain = lmi_sof.solve(prob, "ilmi", step="sdp", max_sdp=8)
    _check_history(plain)
    sb = plain.history.loc[plain.history.phase == "ccp", "step_bound"].to_numpy(dtype=float)
    assert np.all(np.diff(sb) <= 1e-9 * sb[0])


@pytest.mark.parametrize("name, J_newton", [("REA3", 146.10277608578113),
                                            ("AC7", 0.0027997606639385843)])
def test_compleib_clarabel_failures_recovered(name, J_newton):
    """REA3 / AC7: Clarabel breaks down (NumericalError) on the S-variable SDP; one retry
    with more static regularisation solves it, and phase 2 reaches Newton's optimum."""
    res = lmi_sof.solve(lmi_sof.models.compleib(name), "ilmi-ls", time_limit=30)
    assert res.status == Status.CONVERGED, res.message
    assert (res.J - J_newton) / J_newton < 1e-3
    assert res.info["certificate_violations"] == 0
    assert res.bound >= res.J * (1 - 1e-9)
    _check_history(res)
    assert res.nsdp == len(res.history[res.history.solver_status != "none"])


def test_dlr1_zero_lqr_cost_noise_floor():
    """DLR1: J_lqr ~ 1e-16 (the control cancels z); the noise scaling is floored instead of
    blowing B1 up to ~1e7, so phase 1 succeeds. Near the optimum Clarabel keeps failing
    (retries and re-linearisations included): the honest status is solver_error (or
    stalled), never converged ~0.25 % above Newton's J = 0.22148."""
    res = lmi_sof.solve(lmi_sof.models.compleib("DLR1"), "ilmi-ls", time_limit=30)
    assert res.info["scaling"]["noise_scaling_floor"]
    assert res.info["phase1"] == "sv"
    J_newton = 0.2214810042543215
    if res.status == Status.CONVERGED:
        assert (res.J - J_newton) / J_newton < 1e-4
    else:
        assert res.status in (Status.SOLVER_ERROR, Status.STALLED), res.message
    assert res.J < J_newton * 1.01
    assert res.info.get("sdp_retries", 0) > 0
    assert res.info["certificate_violations"] == 0
    _check_history(res)


def test_he2_margin_reduction_reaches_newton():
    """HE2: the relative Riccati margin shifted the fixed point of phase 2 (0.55 % above the
    optimum); reducing it at a non-stationary stall reaches Newton's J (certified)."""
    res = lmi_sof.solve(lmi_sof.models.compleib("HE2"), "ilmi-ls", time_limit=30)
    J_newton = 11.794624444891948
    assert res.status in (Status.CONVERGED, Status.STALLED), res.message
    assert (res.J - J_newton) / J_newton < 1e-3
    assert res.info["margin_reductions"]
    assert res.info["certificate_violations"] == 0
    assert res.bound >= res.J * (1 - 1e-9)
    _check_history(res)


def test_hybrid_says_where_its_points_come_from(he1_lq):
    _, res = he1_lq
    src = res.info["accepted_points"]
    acc = res.history[(res.history.phase == "ccp") & res.history.accepted.astype(bool)]
    assert sum(src.values()) == len(acc)
    assert set(src) <= {"sdp", "line search / extrapolation"}


@pytest.mark.parametrize("method", ["ilmi-ls", "ilmi-vk"])
def test_sdp_methods_refuse_beyond_their_size_at_once(method):
    """A step that no time limit can interrupt is refused up front, with the reason."""
    prob = lmi_sof.models.random_problem(8, 2, 2, seed=0)
    res = lmi_sof.solve(prob, method=method, sdp_max_n=5)
    assert res.status == lmi_sof.Status.UNSUPPORTED
    assert "n = 8 > sdp_max_n = 5" in res.message and "'ilmi'" in res.message
    assert res.nsdp == 0
    assert lmi_sof.solve(prob, method=method, sdp_max_n=8, max_sdp=3).status != \
        lmi_sof.Status.UNSUPPORTED
