"""Newton-CG (Hessian-vector products) reaches Newton's optimum with fewer Lyapunov solves."""

from __future__ import annotations

import pytest

import lmi_sof


def test_cg_and_full_hessian_reach_the_same_minimum():
    prob = lmi_sof.models.random_problem(40, 4, 5, seed=1)
    G0 = prob.meta["G_stab"]
    full = lmi_sof.solve(prob, "newton", G0=G0, hessian="full")
    cg = lmi_sof.solve(prob, "newton", G0=G0, hessian="cg")
    assert full.success and cg.success
    assert cg.J == pytest.approx(full.J, rel=1e-10)
    # 20 free parameters: the full Hessian needs 20 solves per iteration, a CG step far fewer
    assert cg.nlyap < full.nlyap


def test_bad_hessian_option_is_an_option_error():
    with pytest.raises(lmi_sof.errors.OptionError):
        lmi_sof.solve(lmi_sof.models.helicopter("lq"), "newton", hessian="exact")
