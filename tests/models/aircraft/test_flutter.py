"""Flutter: p-k (exact GAFs) vs the RFA state space, and the p-k tracking itself.

Regression for the branch swap of the HT mode e3 onto the in-plane mode e4 (p-k used to start at
100 m/s from the in-vacuo roots and missed the ~11.4 Hz flutter root the state space showed).
"""

import numpy as np
import pytest

from lmi_sof.models.aircraft import aircraft
from lmi_sof.models.aircraft.flutter import (
    pk_flutter,
    pk_matched_roots,
    state_space_flutter_speed,
    state_space_roots,
)

RHO = 0.53


@pytest.fixture(scope="module")
def setup():
    m = aircraft(mach=0.71, q=1.282e4)
    g = m.gafs
    im = g.at_mach(0.71)
    Qhh = g.Qhh[im][:, m.keep][:, :, m.keep]
    V = np.arange(200.0, 300.1, 5.0)
    pk = pk_flutter(m.structure, k=g.k, Qhh=Qhh, velocities=V, rho=RHO, b_ref=g.b_ref)
    return m, Qhh, pk


def test_pk_branches_distinct_and_match_scan(setup):
    m, Qhh, pk = setup
    g = m.gafs
    i = int(np.argmin(np.abs(pk.velocity - 270.0)))
    lam = 2 * np.pi * pk.freq_hz[i] * (1j + pk.damping[i] / np.sqrt(1 - pk.damping[i] ** 2))
    # no two tracked branches on the same root
    d = np.abs(lam[:, None] - lam[None, :]) + np.eye(len(lam)) * 1e9
    assert d.min() > 1e-3 * np.abs(lam).min()
    # every tracked branch is a p-k-consistent root found without tracking
    scan = pk_matched_roots(m.structure, k=g.k, Qhh=Qhh, velocity=270.0, rho=RHO,
                            b_ref=g.b_ref, n_k=600)
    for f, z in zip(pk.freq_hz[i], pk.damping[i], strict=True):
        zs = -scan.real / np.abs(scan)
        j = int(np.argmin(np.abs(scan.imag / (2 * np.pi) - f) + np.abs(zs - z)))
        assert abs(scan[j].imag / (2 * np.pi) - f) < 0.02 and abs(zs[j] - z) < 2e-3, (f, z)


def test_state_space_and_pk_flutter_agree(setup):
    m, _, pk = setup
    v_pk = pk.flutter_speed()
    name, f_pk = pk.flutter_branch()
    assert name == "e3" and 240.0 < v_pk < 275.0 and abs(f_pk - 11.4) < 0.5
    v_ss, f_ss = state_space_flutter_speed(m.structure, m.fits["h"], m.fits["g"], rho=RHO,
                                           b_ref=m.gafs.b_ref, v_grid=[220.0, 250.0, 280.0],
                                           tol=0.5)
    assert abs(v_ss / v_pk - 1) < 0.04, (v_ss, v_pk)
    assert abs(f_ss / f_pk - 1) < 0.03, (f_ss, f_pk)


def test_state_space_stable_at_design_speed_and_matches_pk_below_flutter(setup):
    m, _, pk = setup
    ev = state_space_roots(m.structure, m.fits["h"], m.fits["g"], velocity=m.velocity,
                           rho=RHO, b_ref=m.gafs.b_ref)
    assert ev.real.max() < 0
    i = int(np.argmin(np.abs(pk.velocity - m.velocity)))
    evu = ev[ev.imag > 2 * np.pi * 2.0]
    for j, name in enumerate(pk.names):
        f, z = pk.freq_hz[i, j], pk.damping[i, j]
        if not (3.0 < f < 20.0) or z > 0.2:      # low modes, well-defined p-k damping
            continue
        zs = -evu.real / np.abs(evu)
        c = int(np.argmin(np.abs(evu.imag / (2 * np.pi) - f) / f + np.abs(zs - z)))
        assert abs(evu[c].imag / (2 * np.pi) / f - 1) < 0.02, name
        # p-k damping is itself approximate off the imaginary axis (damped roots)
        assert abs(zs[c] - z) < 0.02 + 0.1 * z, (name, zs[c], z)
