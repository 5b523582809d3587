"""Load recovery: force summation, mode displacement and mode acceleration (thesis §2.7)."""

import numpy as np
import pytest

from lmi_sof.models.aircraft import aircraft
from lmi_sof.models.aircraft.assemble import mode_acceleration_rows
from lmi_sof.models.aircraft.model import PERFORMANCE

LOADS = ("WRBM", "WRTM")


@pytest.fixture(scope="module")
def full():
    return aircraft(mach=0.71, q=1.282e4)


@pytest.fixture(scope="module")
def reduced():
    return aircraft(mach=0.71, q=1.282e4, n_modes=2)


def test_mode_acceleration_rows_are_force_summation_less_damping(full):
    """With md_e = w_e^2 inertial_e the MA inertia correction is the FS inertia term."""
    st = full.structure
    for r in range(2):
        w_acc, w_vel = mode_acceleration_rows(st, r)
        assert np.allclose(w_acc, st.inertial[r], rtol=1e-6,
                           atol=1e-6 * np.abs(st.inertial[r]).max())
        c_e = np.diag(st.C)[2:st.nh - 2]
        assert np.allclose(w_vel[2:], w_acc[2:] * c_e)
        assert np.all(w_vel[:2] == 0)


def test_mode_acceleration_is_extra_output_only(full):
    assert "WRBM_ma" in full.system.output_names
    assert full.plant.performance_names == PERFORMANCE


def test_mode_acceleration_peak_matches_force_summation(full, reduced):
    """1-cos gust, L_g = 70 m: MA agrees with FS; with 2 elastic modes it beats MD."""
    ref = full.gust_response(70.0)
    red = reduced.gust_response(70.0)
    fd = full.gust_response_frequency_domain(70.0)
    for key in LOADS:
        p_fs = ref[key].abs().max()
        assert abs(ref[key + "_ma"].abs().max() / p_fs - 1) < 0.01
        assert abs(fd[key + "_ma"].abs().max() / fd[key].abs().max() - 1) < 0.01
        # truncated to two elastic modes, against the full-model force summation
        e_ma = abs(red[key + "_ma"].abs().max() / p_fs - 1)
        e_md = abs(red[key + "_md"].abs().max() / p_fs - 1)
        assert e_ma < 0.03, (key, e_ma)
        assert e_ma < e_md, (key, e_ma, e_md)
