"""The splitting factor τ: its predicted contraction factor is the observed one."""

from __future__ import annotations

import numpy as np
import pytest

import lmi_sof
from lmi_sof.errors import OptionError
from lmi_sof.solvers.lmi.lmi_blocks import scale_problem
from lmi_sof.solvers.lmi.riccati_step import RiccatiConvexStep
from lmi_sof.solvers.lmi.splitting import TAU_GRID, choose_tau, predicted_rate


def _fixed_point(setting: str):
    prob = lmi_sof.models.helicopter(setting)
    ref = lmi_sof.solve(prob, method="newton")
    sd = scale_problem(prob)
    st = RiccatiConvexStep(sd)
    th_star = sd.theta_of(sd.to_scaled_gain(ref.G))

    def lyapunov(th):
        Acl, W1 = st.closed_loop(sd.gain_of(th))
        return st._schur(Acl).solve_observability(W1)

    st.set_point(lyapunov(th_star), center=sd.gain_of(th_star), tau=1.0)
    pt = st.evaluate(th_star)
    st.hess(pt)
    return sd, st, th_star, lyapunov, pt._parts


def _observed_rate(sd, st, th_star, lyapunov, tau, steps=60):
    """Contraction of the plain step map ``G_k -> G_k+1`` near the optimum, measured."""
    rng = np.random.default_rng(0)
    th = th_star + 1e-3 * np.linalg.norm(th_star) * rng.standard_normal(sd.k)
    errs = []
    for _ in range(steps):
        st.set_point(lyapunov(th), center=sd.gain_of(th), tau=tau)
        th = st.minimise(th).point.theta
        errs.append(np.linalg.norm(th - th_star))
    return (errs[-1] / errs[-11]) ** 0.1


def test_predicted_rate_is_the_observed_contraction():
    sd, st, th_star, lyap, parts = _fixed_point("lq")
    A, cross, B = parts
    H = A + cross
    assert np.linalg.eigvalsh(H)[0] > 0  # a strict local minimum
    observed = {}
    for tau in (1.0, 3.0, 100.0):
        observed[tau] = _observed_rate(sd, st, th_star, lyap, tau)
        assert predicted_rate(H, A, B, tau) == pytest.approx(observed[tau], abs=2e-3)
    # the chosen factor contracts faster than the classical step and the proximal limit
    tau, rate = choose_tau(parts)
    assert 1.0 < tau < 100.0
    obs = _observed_rate(sd, st, th_star, lyap, tau)
    assert obs == pytest.approx(rate, abs=5e-3)
    assert obs < min(observed[1.0], observed[100.0]) - 1e-2


def test_choice_limits():
    rng = np.random.default_rng(1)
    M = rng.standard_normal((4, 4))
    H = M @ M.T + np.eye(4)
    A = np.diag([1.0, 2.0, 3.0, 4.0])
    # no linearisation gap: the classical step is exact Newton (rate 0)
    tau, rate = choose_tau((A, H - A, np.zeros((4, 4))))
    assert tau == 1.0 and rate == pytest.approx(0.0, abs=1e-12)
    # no proximal cost: the largest factor
    tau, rate = choose_tau((np.zeros((4, 4)), H, 10 * H))
    assert tau == TAU_GRID[-1]
    # scale invariance: the cost times 1e-6 gives the same choice
    parts = (A, H - A, 3 * np.eye(4))
    assert choose_tau(tuple(1e-6 * P for P in parts)) == pytest.approx(choose_tau(parts))


def test_tau_option_is_validated():
    prob = lmi_sof.models.helicopter("lq")
    for bad in (0.5, "fast", True, float("nan")):
        with pytest.raises(OptionError, match="tau"):
            lmi_sof.solve(prob, method="ilmi", tau=bad)
