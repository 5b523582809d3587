"""Von Kármán filter: unit-variance convention, PSD against the analytic CS-25 spectrum."""

import numpy as np
import pytest
from scipy.integrate import quad

from lmi_sof.gla.errors import GustSpecError
from lmi_sof.gla.turbulence import (
    dryden_filter,
    frequency_response,
    output_variance,
    von_karman_filter,
    von_karman_psd,
)

V = 219.9


def test_analytic_spectrum_has_unit_variance():
    """(1/pi) int_0^inf Phi d omega = sigma^2: the convention the filters are checked against."""
    T = 762.0 / V
    # substitute omega = x / T to integrate over the decades of the spectrum
    val, _ = quad(lambda lx: np.exp(lx) / T * von_karman_psd(np.exp(lx) / T, sigma=1.0,
                                                             velocity=V), -20, 40, limit=800)
    assert val / np.pi == pytest.approx(1.0, rel=1e-4)


@pytest.mark.parametrize("sigma", [1.0, 2.5])
def test_filter_variance(sigma):
    f = von_karman_filter(sigma=sigma, velocity=V)
    assert output_variance(f) == pytest.approx(sigma ** 2, rel=2e-3)
    # the same number from the frequency response (independent of the Lyapunov solver)
    om = np.geomspace(1e-5, 1e5, 20001)
    h2 = np.abs(frequency_response(f, om)) ** 2
    assert np.trapezoid(h2, om) / np.pi == pytest.approx(sigma ** 2, rel=3e-3)


def test_filter_psd_follows_von_karman_to_structural_frequencies():
    f = von_karman_filter(sigma=1.0, velocity=V)
    om = 2 * np.pi * np.geomspace(1e-3, 50.0, 400)         # 0.001 .. 50 Hz
    ratio = np.abs(frequency_response(f, om)) ** 2 / von_karman_psd(om, sigma=1.0, velocity=V)
    assert ratio.min() > 0.95 and ratio.max() < 1.03
    # the Dryden form rolls off as omega^-2 and is far off at a wing-bending frequency
    d = dryden_filter(sigma=1.0, velocity=V)
    om5 = np.array([2 * np.pi * 5.0])
    r5 = np.abs(frequency_response(d, om5)) ** 2 / von_karman_psd(om5, sigma=1.0, velocity=V)
    assert r5[0] < 0.75


def test_derivative_output_is_s_times_the_gust():
    f = von_karman_filter(sigma=1.0, velocity=V)
    om = np.array([0.3, 3.0, 30.0])
    np.testing.assert_allclose(frequency_response(f, om, output=1),
                               1j * om * frequency_response(f, om, output=0), rtol=1e-10)


def test_dryden_unit_variance():
    assert output_variance(dryden_filter(sigma=1.0, velocity=150.0)) == pytest.approx(1.0,
                                                                                      rel=1e-9)


@pytest.mark.parametrize("kw", [{"sigma": -1.0}, {"sigma": 0.0}, {"velocity": np.inf},
                                {"scale": -762.0}])
def test_bad_filter_inputs(kw):
    with pytest.raises(GustSpecError):
        von_karman_filter(**{"sigma": 1.0, "velocity": V, **kw})
