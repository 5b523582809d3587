"""DLM through panelaero: the symmetric fold, the steady path and the Theodorsen limit."""

import copy

import numpy as np
import pytest
from panelaero import DLM
from scipy.special import hankel2

from lmi_sof.models.aircraft.aero import (
    aerogrid_from_corners,
    build_mesh,
    mirror_full_span,
    rigid_derivatives,
    steady_qjj,
    symmetric_qjj,
)
from lmi_sof.models.aircraft.geometry import Trapezoid


def _rect_wing(semispan, chord, nspan, nchord, cosine=True):
    s = Trapezoid("wing", 0.0, 0.0, chord, chord, semispan, 0.0, 0.4, (2.0, 2.0), 1.0)
    eta = (np.sin(0.5 * np.pi * np.linspace(0, 1, nspan + 1)) if cosine
           else np.linspace(0, 1, nspan + 1))
    y = eta * semispan
    xi = np.linspace(0, 1, nchord + 1)
    P = [[(xi[j] * chord, y[i], 0.0), (xi[j + 1] * chord, y[i], 0.0),
          (xi[j + 1] * chord, y[i + 1], 0.0), (xi[j] * chord, y[i + 1], 0.0)]
         for i in range(nspan) for j in range(nchord)]
    return s, np.array(P)


class _Mesh:
    def __init__(self, P):
        self.corners = P
        self.grid = aerogrid_from_corners(P)
        self.n = len(P)


def test_fold_equals_explicit_full_span():
    _, P = _rect_wing(4.0, 1.0, 5, 3)
    mesh = _Mesh(P)
    k = np.array([0.0, 0.3, 1.0])
    Qs = symmetric_qjj(mesh, 0.5, k, 0.5)
    full = aerogrid_from_corners(mirror_full_span(P))
    Qf = DLM.calc_Qjjs(copy.deepcopy(full), Ma=[0.5], k=k / 0.5)[0]
    rng = np.random.default_rng(0)
    w = rng.standard_normal(mesh.n) + 1j * rng.standard_normal(mesh.n)
    for i in range(len(k)):
        cp_full = Qf[i] @ np.r_[w, w]          # symmetric normalwash on both halves
        assert np.allclose(Qs[i] @ w, cp_full[:mesh.n], rtol=1e-10, atol=1e-12)
        # and the left half sees the mirror image
        assert np.allclose(cp_full[:mesh.n], cp_full[mesh.n:], rtol=1e-8, atol=1e-10)


def test_steady_fold_matches_vlm_symmetry():
    _, P = _rect_wing(4.0, 1.0, 5, 3)
    mesh = _Mesh(P)
    Qs = symmetric_qjj(mesh, 0.5, np.array([0.0]), 0.5)[0]
    Qv = steady_qjj(mesh, 0.5)
    assert np.allclose(Qs.real, Qv, rtol=1e-8, atol=1e-10 * np.abs(Qv).max())


def _theodorsen(k):
    H1, H0 = hankel2(1, k), hankel2(0, k)
    return H1 / (H1 + 1j * H0)


@pytest.mark.parametrize("k", [0.1, 0.5])
def test_plunge_lift_theodorsen_limit(k):
    """Innermost strip of an AR-40 wing in plunge ~ Theodorsen 2-D (2 pi k^2 - 4 pi i k C)."""
    chord, semispan = 1.0, 20.0
    _, P = _rect_wing(semispan, chord, 24, 4)
    mesh = _Mesh(P)
    b = 0.5 * chord
    Q = symmetric_qjj(mesh, 0.0, np.array([k]), b)[0]
    w = -1j * (k / b) * np.ones(mesh.n)           # unit plunge: w/V = -i (omega/V) h
    F = mesh.grid["A"] * (Q @ w)
    strip = slice(0, 4)
    width = P[0, 3, 1] - P[0, 0, 1]
    L = F[strip].sum() / width
    ref = 2 * np.pi * k ** 2 - 4j * np.pi * k * _theodorsen(k)
    # 4 chordwise boxes and a finite span: within 8 % (the notes get 1-3 % with 40 x 10 panels)
    assert abs(L - ref) / abs(ref) < 0.08


def test_gra_lift_slope_normalisation():
    """Half-model CL_alpha on the full wing area is within 5 % of the thesis' Table 2.4 (3.559)."""
    r = rigid_derivatives(build_mesh("medium"), 0.71)
    assert abs(r.CL_alpha / 3.559 - 1) < 0.05
