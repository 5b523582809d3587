"""Beam model: symmetry, definiteness, rigid modes, load recovery, and the mode pairing by shape.

The frequency checks are on the *raw* FE (before the modal-stiffness update sets each paired
mode to its Table 2.2 value), so they can fail.
"""

import numpy as np
import pytest

from lmi_sof.models.aircraft.coupling import structural_outputs
from lmi_sof.models.aircraft.model import load_data
from lmi_sof.models.aircraft.structure import (
    ENERGY_CLASSES,
    TARGETS,
    TARGETS_HZ,
    TUNED_MASSES,
    TUNED_STIFFNESS,
    assign_targets,
    build_beam_model,
    modal_analysis,
    rigid_modes,
    shape_overlap,
)

#: Relative tolerance of the raw FE frequencies against Table 2.2. The 17.96 Hz "wing, HT and
#: fuselage bending" mode is the stick's next wing/fuselage bending mode, which its stiffness
#: laws cannot bring below ~22 Hz without moving the 2nd wing bending (it is fitted with a low
#: weight); it gets its own, wider tolerance.
RAW_TOL = 0.10
RAW_TOL_WIDE = {"wing + HT + fuselage (2)": 0.35}


def _c(name):
    return ENERGY_CLASSES.index(name)


@pytest.fixture(scope="module")
def beam():
    x_cg = float(load_data().raw["x_cg"])
    return build_beam_model(TUNED_STIFFNESS, x_cg=x_cg, masses=TUNED_MASSES)


@pytest.fixture(scope="module")
def modal(beam):
    return modal_analysis(beam, f_max=40.0)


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


def test_raw_fe_frequencies_within_tolerance(modal):
    """Raw FE (no modal update) of the shape-paired modes against Table 2.2."""
    a = assign_targets(modal.freqs_hz, modal.energy)
    assert set(a) == set(TARGETS_HZ), "every Table 2.2 target finds a mode of its shape"
    for name, i in a.items():
        err = modal.freqs_hz[i] / TARGETS_HZ[name] - 1
        assert abs(err) < RAW_TOL_WIDE.get(name, RAW_TOL), (name, modal.freqs_hz[i])


def test_paired_modes_have_the_described_shape(modal):
    a = assign_targets(modal.freqs_hz, modal.energy)
    E = modal.energy
    bend = [_c("wing bending"), _c("fuselage bending"), _c("HT bending")]
    assert E[a["wing 1st bending"], _c("wing bending")] > 0.5
    assert E[a["wing 2nd bending"], _c("wing bending")] > 0.5
    i = a["wing + fuselage bending"]
    assert min(E[i, _c("wing bending")], E[i, _c("fuselage bending")]) > 0.25
    i = a["HT + fuselage bending"]
    assert E[i, _c("HT bending")] > 0.5 and E[i, _c("HT torsion")] < 0.1
    assert E[a["wing 1st in-plane"], _c("wing in-plane")] > 0.8
    for name in ("wing + HT + fuselage (1)", "wing + HT + fuselage (2)"):
        assert E[a[name], bend].sum() > 0.8, name
    i = a["wing 1st torsion"]
    assert E[i, _c("wing torsion")] > 0.25
    assert E[i, _c("wing torsion")] == E[:, _c("wing torsion")].max()


def test_no_ht_torsion_mode_among_the_table_modes(modal):
    """The former model had an 18 Hz HT-torsion mode (it fluttered with HT bending)."""
    ht_tors = modal.energy[:, _c("HT torsion")]
    assert np.all(ht_tors[modal.freqs_hz < 32.0] < 0.3), modal.freqs_hz[ht_tors >= 0.3]


def test_ht_torsion_tied_to_wing_ratio():
    st = TUNED_STIFFNESS
    assert np.isclose(st.gj_ht / st.ei_ht, st.gj_wing / st.ei_wing, rtol=1e-12)


def test_assignment_uses_shape_not_order():
    """An HT-torsion mode at the 17.96 Hz target is skipped for the bending mode above it."""
    def row(shares):
        e = np.zeros(len(ENERGY_CLASSES))
        for k, v in shares.items():
            e[_c(k)] = v
        return e

    wb, fb, hb = "wing bending", "fuselage bending", "HT bending"
    freqs = np.array([3.5, 4.9, 9.4, 9.6, 12.5, 14.7, 18.0, 23.4, 34.0])
    E = np.array([row(s) for s in (
        {wb: 0.64, fb: 0.36}, {wb: 0.38, fb: 0.62}, {hb: 0.92, fb: 0.08},
        {"wing in-plane": 1.0}, {wb: 0.76, fb: 0.24}, {wb: 0.2, fb: 0.78, hb: 0.02},
        {"HT torsion": 0.96, hb: 0.04}, {wb: 0.6, fb: 0.4},
        {wb: 0.45, "wing torsion": 0.35, fb: 0.2})])
    a = assign_targets(freqs, E)
    assert a["wing + HT + fuselage (2)"] == 7
    assert 6 not in a.values()
    assert a["wing 1st bending"] == 0 and a["wing 2nd bending"] == 4
    assert a["wing 1st torsion"] == 8
    # the overlap itself: 1 for the exact described shape, 0 for a foreign one
    t = next(t for t in TARGETS if t.name == "wing + fuselage bending")
    assert np.isclose(shape_overlap(row({wb: 0.5, fb: 0.5}), t)[0], 1.0)
    assert shape_overlap(row({"HT torsion": 1.0}), t)[0] == 0.0


def test_shipped_data_matches_the_structure(modal):
    """The npz was built from TUNED_STIFFNESS / TUNED_MASSES (raw FE frequencies agree)."""
    raw = load_data().raw
    assert np.allclose(np.sort(raw["freqs_fe_hz"]), np.sort(modal.freqs_hz), rtol=1e-6)


def test_force_summation_equals_mode_displacement_in_free_vibration(beam, modal):
    """For a free vibration mode the outboard inertia loads equal the cut-element loads."""
    so = structural_outputs(beam, modal)
    w2 = (2 * np.pi * modal.freqs_hz) ** 2
    fs = so.inertial[:, 2:] * w2          # -M a = w^2 M phi
    md = so.mode_displacement[:, 2:]
    assert np.allclose(fs, md, rtol=1e-6, atol=1e-6 * np.abs(md).max())
