"""CS-25.341 gust rules: values from the regulation text, at sea level and at altitude."""

import numpy as np
import pytest

from lmi_sof.gla import gusts
from lmi_sof.gla.errors import GustSpecError
from lmi_sof.gla.gusts import (
    CRM_MASS,
    MassCase,
    design_gust_velocity,
    discrete_gust_set,
    eas_to_tas,
    isa_altitude,
    isa_density,
    one_minus_cosine,
    u_ref_eas,
    u_sigma_ref,
)


def test_isa_density_known_values():
    assert isa_density(0.0) == pytest.approx(1.225, rel=1e-12)
    assert isa_density(11000.0) == pytest.approx(0.36392, rel=2e-4)   # ISA tables
    assert isa_density(5000.0) == pytest.approx(0.73612, rel=2e-4)   # geopotential
    assert isa_altitude(isa_density(9100.0)) == pytest.approx(9100.0, abs=1e-3)
    # the CRM benchmark's flight point: 9100 m, rho = 0.46076
    assert isa_density(9100.0) == pytest.approx(0.4607560, rel=1e-5)


def test_u_ref_breakpoints_and_vd():
    assert u_ref_eas(0.0) == pytest.approx(17.07)
    assert u_ref_eas(4572.0) == pytest.approx(13.41)
    assert u_ref_eas(18288.0) == pytest.approx(6.36)
    # linear between the breakpoints: half way from 4572 m to 18288 m
    assert u_ref_eas(0.5 * (4572.0 + 18288.0)) == pytest.approx(0.5 * (13.41 + 6.36))
    assert u_ref_eas(2286.0, at_vd=True) == pytest.approx(0.25 * (17.07 + 13.41))


def test_u_sigma_ref():
    assert u_sigma_ref(0.0) == pytest.approx(27.43)
    assert u_sigma_ref(7315.0) == pytest.approx(24.08)
    assert u_sigma_ref(12000.0) == pytest.approx(24.08)
    assert u_sigma_ref(3657.5) == pytest.approx(0.5 * (27.43 + 24.08))


def test_alleviation_factor_from_the_rule():
    # CRM weights of the benchmark: R1 = 200/260, R2 = 195/260, Z_mo = 13100 m
    f_gm = np.sqrt(195 / 260 * np.tan(np.pi * (200 / 260) / 4))   # 0.7195
    f_gz = 1 - 13100 / 76200                                       # 0.8281
    assert CRM_MASS.f_g_sea_level == pytest.approx(0.5 * (f_gm + f_gz), rel=1e-12)
    assert CRM_MASS.f_g_sea_level == pytest.approx(0.77379, rel=1e-4)
    assert CRM_MASS.f_g(13100.0) == pytest.approx(1.0)
    assert CRM_MASS.f_g(6550.0) == pytest.approx(0.5 * (CRM_MASS.f_g_sea_level + 1.0))
    with pytest.raises(GustSpecError):
        MassCase(mtow=1.0, mlw=2.0, mzfw=0.5, z_mo=1000.0)


def test_design_gust_velocity_sea_level_and_altitude():
    # sea level, F_g = 1, H = 107 m: U_ds = U_ref
    assert design_gust_velocity(107.0, altitude=0.0, f_g=1.0) == pytest.approx(17.07)
    # H = 9 m: the (H/107)^(1/6) factor, 11.299 m/s EAS
    assert design_gust_velocity(9.0, altitude=0.0, f_g=1.0) == pytest.approx(11.29909, rel=1e-5)
    # the CRM point (9100 m): U_ref = 13.41 - 7.05 (9100 - 4572) / 13716 = 11.0825 m/s EAS
    g = discrete_gust_set(altitude=9100.0, mass=CRM_MASS, H=[107.0])[0]
    assert g.u_ds_eas == pytest.approx(11.0825 * CRM_MASS.f_g(9100.0), rel=1e-4)
    # EAS -> TAS with sqrt(rho0 / rho) = 1.63054 at 9100 m
    assert g.u_ds_tas == pytest.approx(1.630544 * g.u_ds_eas, rel=1e-5)
    assert eas_to_tas(10.0, 0.0) == pytest.approx(10.0)


def test_gust_set_spans_the_rule():
    gs = discrete_gust_set(altitude=3000.0, mass=CRM_MASS, n=7)
    assert [g.H for g in gs][0] == pytest.approx(9.0) and gs[-1].H == pytest.approx(107.0)
    assert np.all(np.diff([g.u_ds_tas for g in gs]) > 0)   # longer gusts are stronger
    assert gs[0].length == pytest.approx(18.0)


@pytest.mark.parametrize("bad", [{"H": 5.0}, {"H": 120.0}, {"f_g": 1.2}, {"f_g": -0.1},
                                 {"altitude": -10.0}, {"altitude": np.nan}])
def test_bad_gust_inputs_raise(bad):
    kw = {"H": 50.0, "altitude": 1000.0, "f_g": 0.9, **bad}
    with pytest.raises(GustSpecError):
        design_gust_velocity(kw.pop("H"), **kw)


def test_one_minus_cosine_shape_and_derivative():
    V, Lg = 200.0, 50.0
    t = np.linspace(0, 1, 20001)
    w, dw, ddw = one_minus_cosine(t, gust_length=Lg, velocity=V, amplitude=3.0)
    assert w.max() == pytest.approx(3.0, rel=1e-6)
    assert t[np.argmax(w)] == pytest.approx(Lg / (2 * V), abs=1e-4)
    assert w[t > Lg / V + 1e-9].max() == 0
    inner = slice(5, int(0.2 * len(t)))
    np.testing.assert_allclose(np.gradient(w, t)[inner], dw[inner], atol=1e-3 * abs(dw).max())
    np.testing.assert_allclose(np.gradient(dw, t)[inner], ddw[inner], atol=1e-3 * abs(ddw).max())
    with pytest.raises(GustSpecError):
        one_minus_cosine(t, gust_length=-1.0, velocity=V)
    assert gusts.H_MIN == 9.0 and gusts.H_MAX == 107.0
