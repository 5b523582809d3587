"""The assembled model: API, stability, RFA constraints, gust responses against the exact GAFs."""

import numpy as np
import pytest

from lmi_sof.models.aircraft import (
    GustParameterError,
    MachOutOfRangeError,
    aircraft,
)
from lmi_sof.models.aircraft.gust import one_minus_cosine, von_karman_filter, von_karman_psd
from lmi_sof.models.aircraft.model import MEASUREMENTS, load_data
from lmi_sof.models.aircraft.rfa import (
    default_lags,
    fit_delayed_roger,
    fit_quasi_steady,
    fit_roger,
)
from lmi_sof.plant import Plant


@pytest.fixture(scope="module")
def model():
    return aircraft(mach=0.71, q=1.282e4)


def test_build_is_sized():
    m = aircraft(mach=0.71, q=1.282e4)
    assert isinstance(m.plant, Plant)
    assert 40 <= m.n_states <= 140
    assert m.plant.m == 2 and m.plant.md == 1
    assert m.plant.measurement_names == MEASUREMENTS
    # measurements strictly proper in u; no direct turbulence feedthrough either
    assert np.abs(m.plant.Dyu).max() == 0 and np.abs(m.plant.Dyd).max() == 0


@pytest.mark.parametrize("aero", ["roger", "minimum_state", "quasi_steady"])
def test_open_loop_stable(aero):
    m = aircraft(mach=0.71, q=1.282e4, aero=aero, n_lags=4 if aero == "roger" else 8)
    assert np.linalg.eigvals(m.plant.A).real.max() < 0


def test_roger_constraints_exact():
    g = load_data().gafs
    im = g.at_mach(0.71)
    Q = g.Qhh[im]
    fit = fit_roger(Q, g.k, default_lags(4))
    assert np.allclose(fit.poly[0], Q[0].real)
    slope = fit.poly[1] + sum(D / b for D, b in zip(fit.D, fit.betas, strict=True))
    assert np.allclose(slope, Q[1].imag / g.k[1], atol=1e-9 * np.abs(Q).max())
    assert fit.rel_error.max() < 0.06


SENSORS = ("az_nose", "az_cg", "az_tail", "az_wing_tip", "pitch_rate")


@pytest.fixture(scope="module")
def exact(model):
    return {Lg: model.gust_response_frequency_domain(Lg) for Lg in (18.0, 70.0, 220.0)}


@pytest.mark.parametrize("Lg", [18.0, 70.0, 220.0])
def test_state_space_matches_exact_gafs_at_loads_and_sensors(model, exact, Lg):
    """Peaks of the Roger state space within 8 % of the exact-GAF response (measured <= 5 %).

    The former receiving-zone gust fit was 30 % off on the HT zone, which put the nose, tail
    and pitch-rate sensors 15-24 % off for the short gust while the loads were right.
    """
    ss = model.gust_response(Lg)
    fd = exact[Lg]
    for key in ("WRBM", "WRTM") + SENSORS:
        p_ss, p_fd = ss[key].abs().max(), fd[key].abs().max()
        assert abs(p_ss / p_fd - 1) < 0.08, (key, p_ss, p_fd)
    assert 2e4 < ss["WRBM"].abs().max() < 4e5          # order of the thesis' gust figures


def test_zone_gust_fit_misses_the_tail_sensors(model, exact):
    """The guarantee above is not trivial: the receiving-zone fit fails it at L_g = 18 m."""
    old = aircraft(mach=0.71, q=1.282e4, gust_fit="zone")
    ss = old.gust_response(18.0)
    errs = [abs(ss[k].abs().max() / exact[18.0][k].abs().max() - 1) for k in SENSORS]
    assert max(errs) > 0.08


def test_quasi_steady_fair_for_the_long_gust_only(model, exact):
    """As in the thesis: fair for L_g = 220 m, not for the torsion of the 18 m gust."""
    qs = aircraft(mach=0.71, q=1.282e4, aero="quasi_steady")
    long_ = qs.gust_response(220.0)
    for key in ("WRBM", "WRTM", "az_cg"):
        assert abs(long_[key].abs().max() / exact[220.0][key].abs().max() - 1) < 0.15, key
    short = qs.gust_response(18.0)
    assert short["WRTM"].abs().max() > 1.5 * exact[18.0]["WRTM"].abs().max()


def test_delayed_gust_fit_recovers_a_delayed_rational_column():
    """Oracle: data built as the fit's own model is recovered to round-off."""
    k = np.r_[0.0, 0.001, np.linspace(0.02, 3.0, 30)]
    p = 1j * k
    betas = default_lags(4)
    d = np.array([0.0, 13.5])
    rng = np.random.default_rng(3)
    G0 = rng.standard_normal((2, 3))
    E = rng.standard_normal((2, 4, 3))
    Q = sum(np.exp(-1j * k * d[z])[:, None] * (G0[z][None] + sum(
        E[z, l_][None] * (p / (p + b))[:, None] for l_, b in enumerate(betas)))
        for z in range(2))[:, :, None]
    for match_slope, tol in ((False, 1e-9), (True, 1e-4)):
        # with the slope row the fit also honours the finite-difference slope at k = 0.001,
        # which differs from the exact one by O((k d)^2)
        fits = fit_delayed_roger(Q, k, betas, d, regularisation=1e-14, match_slope=match_slope)
        total = sum(np.exp(-1j * k * d[z])[:, None] * f(p)[:, :, 0] for z, f in enumerate(fits))
        assert np.allclose(total, Q[:, :, 0], atol=tol * np.abs(Q).max())
        assert np.allclose(sum(f.poly[0][:, 0] for f in fits), Q[0, :, 0].real)


def test_quasi_steady_slope_exact():
    g = load_data().gafs
    im = g.at_mach(0.71)
    Q = g.Qhh[im]
    fit = fit_quasi_steady(Q, g.k, k_max=0.6)
    assert np.allclose(fit.poly[0], Q[0].real)
    assert np.allclose(fit.poly[1], Q[1].imag / g.k[1], atol=1e-9 * np.abs(Q).max())


def test_gust_response_columns_and_feedback(model):
    df = model.gust_response(70.0, t_end=1.0)
    for c in ("t", "WRBM", "WRTM", "az_wing_tip", "az_cg", "pitch_rate"):
        assert c in df.columns
    G0 = np.zeros((2, len(MEASUREMENTS)))
    dg = model.gust_response(70.0, t_end=1.0, G=G0)
    assert np.allclose(df["WRBM"], dg["WRBM"])
    # linear in the amplitude
    d2 = model.gust_response(70.0, amplitude=2.0, t_end=1.0)
    assert np.allclose(d2["WRBM"], 2 * df["WRBM"], rtol=1e-8, atol=1e-6)


def test_bad_inputs_raise(model):
    with pytest.raises(MachOutOfRangeError):
        aircraft(mach=0.9)
    with pytest.raises(GustParameterError):
        model.gust_response(-5.0)
    with pytest.raises(GustParameterError):
        aircraft(q=-1.0)
    with pytest.raises(ValueError):          # ShapeError for a wrong gain
        model.gust_response(18.0, G=np.zeros((3, 3)))


def test_one_minus_cosine_shape():
    V, Lg = 200.0, 50.0
    t = np.linspace(0, 1, 2001)
    w, dw, _ = one_minus_cosine(t, gust_length=Lg, velocity=V)
    assert np.isclose(w.max(), 1.0, atol=1e-4)
    assert np.isclose(t[np.argmax(w)], Lg / (2 * V), atol=1e-3)
    assert w[t > Lg / V + 1e-9].max() == 0
    assert np.allclose(np.gradient(w, t)[5:-5], dw[5:-5], atol=2e-2 * np.abs(dw).max())


def test_von_karman_filter_variance_and_psd():
    V, sigma = 219.9, 2.0
    f = von_karman_filter(sigma=sigma, velocity=V)
    om = np.logspace(-5, 4, 40000)
    H = np.array([(f.C[0] @ np.linalg.solve(1j * w * np.eye(f.n) - f.A, f.B))[0] for w in om[::40]])
    om_s = om[::40]
    var = np.trapezoid(np.abs(H) ** 2, om_s) / np.pi
    assert abs(var / sigma ** 2 - 1) < 0.03
    ratio = np.abs(H) ** 2 / von_karman_psd(om_s, sigma=sigma, velocity=V)
    band = (om_s > 2 * np.pi * 0.01) & (om_s < 2 * np.pi * 50)
    assert np.all(np.abs(ratio[band] - 1) < 0.06)


def test_gla_design_problem_normalised_and_solved_by_newton(model):
    import lmi_sof

    prob = model.sof_problem()
    assert prob.gain_shape == (2, 6) and prob.infinite_cost_reason is None
    # loads are normalised by their open-loop RMS: J(0) is the sum of the load weights, plus
    # the small open-loop surface motion under hinge moments (weighted as control effort)
    J0 = lmi_sof.cost(prob, np.zeros(prob.gain_shape))
    assert 2.1 < J0 < 2.1 * (1 + 1e-4)
    res = lmi_sof.solve(prob, "newton")
    assert res.success, res.message
    assert lmi_sof.bounds(prob).lqr < res.J < 2.1
    closed = model.gust_response(70.0, G=res.G)
    opened = model.gust_response(70.0)
    assert closed.WRBM.abs().max() < 0.9 * opened.WRBM.abs().max()
