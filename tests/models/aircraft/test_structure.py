"""Beam model: symmetry, definiteness, rigid modes, load recovery consistency."""

import numpy as np
import pytest

from lmi_sof.models.aircraft.build_data import TUNED_MASSES, TUNED_STIFFNESS
from lmi_sof.models.aircraft.coupling import structural_outputs
from lmi_sof.models.aircraft.model import load_data
from lmi_sof.models.aircraft.structure import (
    TARGETS_HZ,
    build_beam_model,
    modal_analysis,
    rigid_modes,
)


@pytest.fixture(scope="module")
def beam():
    x_cg = float(load_data().raw["x_cg"])
    return build_beam_model(TUNED_STIFFNESS, x_cg=x_cg, masses=TUNED_MASSES)


def test_mass_stiffness_symmetric_and_definite(beam):
    assert np.allclose(beam.M, beam.M.T, atol=1e-9 * np.abs(beam.M).max())
    assert np.allclose(beam.K, beam.K.T, atol=1e-9 * np.abs(beam.K).max())
    assert np.linalg.eigvalsh(beam.M).min() > 0
    ev = np.linalg.eigvalsh(beam.K)
    # free-free symmetric half model: surge, heave, pitch are the only zero-energy motions
    tol = 1e-8 * ev.max()
    assert (np.abs(ev) < tol).sum() == 3
    assert ev.min() > -tol


def test_rigid_modes_strain_free_and_cg(beam):
    R = rigid_modes(beam)
    assert np.abs(beam.K @ R).max() < 1e-6 * np.abs(beam.K).max()
    assert np.allclose(R.T @ beam.M @ R, np.eye(2), atol=1e-10)
    # the cg is where the mass distribution put it
    full = beam.M_full
    nn = len(beam.nodes)
    x = np.zeros(6 * nn)
    w = np.zeros(6 * nn)
    for i in range(nn):
        w[6 * i + 2] = 1.0
        x[6 * i + 2] = beam.nodes[i, 0]
        x[6 * i + 4] = -1.0       # theta_y = -1 moves a point at offset r_x by +r_x
    m = w @ full @ w
    assert abs((w @ full @ x) / m - beam.x_cg) < 1e-6


def test_tuned_frequencies_within_3_percent():
    raw = load_data().raw
    for name, i in zip(raw["target_names"], raw["target_modes"], strict=True):
        f = raw["freqs_hz"][i]
        assert abs(f / TARGETS_HZ[str(name)] - 1) < 0.03, (name, f)


def test_force_summation_equals_mode_displacement_in_free_vibration(beam):
    """For a free vibration mode the outboard inertia loads equal the cut-element loads."""
    modal = modal_analysis(beam, f_max=40.0)
    so = structural_outputs(beam, modal)
    w2 = (2 * np.pi * modal.freqs_hz) ** 2
    fs = so.inertial[:, 2:] * w2          # -M a = w^2 M phi
    md = so.mode_displacement[:, 2:]
    assert np.allclose(fs, md, rtol=1e-6, atol=1e-6 * np.abs(md).max())
