"""Doublet-lattice aerodynamics through panelaero (thesis §2.2), with the symmetry fix.

``panelaero.DLM.calc_Qjjs(..., xz_symmetry=True)`` gives wrong unsteady (k > 0) results (the
mirrored half is built right-to-left with flipped normals, which the DLM kernel does not
tolerate). We therefore mesh both halves explicitly, both left to right, solve the full-span
AIC and fold it: ``Q_sym = Q[:n, :n] + Q[:n, n:]`` (valid for symmetric normalwash). The tests
pin this fold against the explicit full-span solution.

Conventions (panelaero): ``cp_j = Q_jj(k) w_j`` with ``w_j`` the normalwash over V, positive like
+alpha, ``w/V = -dz/dx - i (omega/V) z`` for a surface displacement ``z`` (up); panel force
``q A_j N_j cp_j`` at the 1/4-chord point. panelaero's ``k`` is omega/V in 1/m; we use the
Nastran reduced frequency ``k = omega b / V`` with ``b = c_ref / 2`` and divide by ``b``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from panelaero import DLM, VLM

from .geometry import GRA, Layout, Trapezoid

__all__ = [
    "PanelMesh", "MESH_LEVELS", "build_mesh", "aerogrid_from_corners", "mirror_full_span",
    "symmetric_qjj", "steady_qjj", "rigid_derivatives",
]

#: (wing spanwise, wing chordwise ahead of hinge, on aileron; HT spanwise, ahead, on elevator)
MESH_LEVELS = {
    "coarse": (14, 5, 2, 5, 4, 2),
    "medium": (20, 7, 3, 8, 5, 3),
    "fine": (28, 10, 4, 10, 7, 3),
}


@dataclass
class PanelMesh:
    """Right-half panel mesh of wing and HT.

    Attributes
    ----------
    corners : (n, 4, 3) panel corners (1 LE-inboard, 2 TE-inboard, 3 TE-outboard, 4 LE-outboard)
    grid : dict, the panelaero aerogrid of the right half
    surface : (n,) ``"wing"`` or ``"htail"``
    control : (n,) ``""``, ``"aileron"`` or ``"elevator"``
    x_hinge : (n,) hinge-line x at the panel's spanwise centre (nan off control surfaces)
    """

    corners: np.ndarray
    grid: dict
    surface: np.ndarray
    control: np.ndarray
    x_hinge: np.ndarray
    level: str = "medium"

    @property
    def n(self) -> int:
        """Number of right-half panels."""
        return len(self.corners)


def _edges(breaks: list[float], n: int) -> np.ndarray:
    """Split [breaks[0], breaks[-1]] into n cells with every break on an edge."""
    breaks = np.asarray(breaks, float)
    seg = np.diff(breaks)
    counts = np.maximum(1, np.round(n * seg / seg.sum()).astype(int))
    while counts.sum() > n:
        counts[np.argmax(counts)] -= 1
    while counts.sum() < n:
        counts[np.argmax(seg / counts)] += 1
    out = [breaks[:1]]
    for a, b, c in zip(breaks[:-1], breaks[1:], counts, strict=True):
        out.append(np.linspace(a, b, c + 1)[1:])
    return np.concatenate(out)


def _surface_corners(s: Trapezoid, eta_breaks, nspan, n_front, n_cs):
    eta = _edges(eta_breaks, nspan)
    xi = np.r_[np.linspace(0, s.cs_xi, n_front + 1), np.linspace(s.cs_xi, 1, n_cs + 1)[1:]]
    y = eta * s.semispan
    xle, c = s.x_le(y), s.chord(y)
    P, ctrl, xh = [], [], []
    for i in range(len(y) - 1):
        on_span = (eta[i] >= s.cs_eta[0] - 1e-9) and (eta[i + 1] <= s.cs_eta[1] + 1e-9)
        ym = 0.5 * (y[i] + y[i + 1])
        for j in range(len(xi) - 1):
            P.append([(xle[i] + xi[j] * c[i], y[i], s.z),
                      (xle[i] + xi[j + 1] * c[i], y[i], s.z),
                      (xle[i + 1] + xi[j + 1] * c[i + 1], y[i + 1], s.z),
                      (xle[i + 1] + xi[j] * c[i + 1], y[i + 1], s.z)])
            is_cs = on_span and xi[j] >= s.cs_xi - 1e-9
            ctrl.append(("aileron" if s.name == "wing" else "elevator") if is_cs else "")
            xh.append(float(s.x_le(ym) + s.cs_xi * s.chord(ym)) if is_cs else np.nan)
    return np.array(P, float), ctrl, xh


def aerogrid_from_corners(P: np.ndarray) -> dict:
    """panelaero aerogrid (same definitions as Loads Kernel ``build_aerogrid``)."""
    P1, P2, P3, P4 = P[:, 0], P[:, 1], P[:, 2], P[:, 3]
    l1, l2, b1, b2 = P2 - P1, P3 - P4, P4 - P1, P3 - P2
    lm, bm = 0.5 * (l1 + l2), 0.5 * (b1 + b2)
    N = np.cross(l1, b1)
    N /= np.linalg.norm(N, axis=1)[:, None]
    return {"l": lm[:, 0].copy(), "A": np.linalg.norm(np.cross(lm, bm), axis=1), "N": N,
            "offset_l": P1 + 0.25 * lm + 0.5 * b1, "offset_k": P1 + 0.5 * lm + 0.5 * b1,
            "offset_j": P1 + 0.75 * lm + 0.5 * b1, "offset_P1": P1 + 0.25 * l1,
            "offset_P3": P4 + 0.25 * l2, "n": len(P)}


def mirror_full_span(P: np.ndarray) -> np.ndarray:
    """Right half plus its mirror image, the left half also defined left to right (N_z > 0)."""
    M = P.copy()
    M[:, :, 1] *= -1.0
    return np.concatenate([P, M[:, [3, 2, 1, 0], :]])


def build_mesh(level: str = "medium", layout: Layout = GRA) -> PanelMesh:
    """Wing + HT mesh with hinge lines and the WRBM root station on panel edges.

    Parameters
    ----------
    level : {"coarse", "medium", "fine"}
        Mesh density (:data:`MESH_LEVELS`).
    layout : Layout
    """
    if level not in MESH_LEVELS:
        raise KeyError(f"unknown mesh level {level!r}; choose from {sorted(MESH_LEVELS)}")
    nws, nwf, nwc, nhs, nhf, nhc = MESH_LEVELS[level]
    w, h = layout.wing, layout.htail
    Pw, cw, xw = _surface_corners(
        w, [0.0, layout.y_root_station / w.semispan, 0.45, w.cs_eta[0], w.cs_eta[1], 1.0],
        nws, nwf, nwc)
    Ph, ch, xh = _surface_corners(h, [0.0, 1.0], nhs, nhf, nhc)
    P = np.concatenate([Pw, Ph])
    return PanelMesh(corners=P, grid=aerogrid_from_corners(P),
                     surface=np.array(["wing"] * len(Pw) + ["htail"] * len(Ph)),
                     control=np.array(cw + ch), x_hinge=np.array(xw + xh), level=level)


def symmetric_qjj(mesh: PanelMesh, mach: float, k_red: np.ndarray, b_ref: float) -> np.ndarray:
    """Symmetric AIC ``cp_right = Q_sym(k) w_right`` for each Nastran reduced frequency.

    Parameters
    ----------
    mesh : PanelMesh
    mach : float
    k_red : (nk,) array
        Reduced frequencies ``omega b / V``.
    b_ref : float
        Reference semichord (m).

    Returns
    -------
    (nk, n, n) complex array
    """
    n = mesh.n
    full = aerogrid_from_corners(mirror_full_span(mesh.corners))
    Q = DLM.calc_Qjjs(copy.deepcopy(full), Ma=[mach], k=np.asarray(k_red, float) / b_ref,
                      xz_symmetry=False)[0]
    return Q[:, :n, :n] + Q[:, :n, n:]


def steady_qjj(mesh: PanelMesh, mach: float) -> np.ndarray:
    """Steady symmetric VLM AIC (panelaero's own xz-symmetry is correct for the VLM)."""
    Q, _ = VLM.calc_Qjj(copy.deepcopy(mesh.grid), mach, xz_symmetry=True)
    return Q


@dataclass(frozen=True)
class RigidDerivatives:
    """Steady rigid-aircraft derivatives (per rad) for the half model.

    ``CL_alpha`` and ``Cm_alpha`` are the half-model force and moment over ``q S_ref`` and
    ``q S_ref c_ref`` with ``S_ref`` the *full* wing area, which is the normalisation that
    reproduces the thesis' Table 2.4 (CL_alpha 3.559 at M 0.71); the full-aircraft value is
    twice that.
    """

    mach: float
    CL_alpha: float
    Cm_alpha: float
    x_np: float
    static_margin: float
    CL_alpha_wing: float


def rigid_derivatives(mesh: PanelMesh, mach: float, *, x_cg: float | None = None,
                      layout: Layout = GRA, Q: np.ndarray | None = None) -> RigidDerivatives:
    """CL_alpha, Cm_alpha (about ``x_cg``), neutral point and static margin from the VLM."""
    Qs = steady_qjj(mesh, mach) if Q is None else Q
    g = mesh.grid
    cp = Qs @ np.ones(mesh.n)                      # unit angle of attack: w/V = 1
    F = g["A"] * g["N"][:, 2] * cp
    x = g["offset_l"][:, 0]
    L = F.sum()
    x_np = float((x * F).sum() / L)
    xc = x_np if x_cg is None else x_cg
    M = -((x - xc) * F).sum()
    S, c = layout.s_ref, layout.c_ref
    wing = mesh.surface == "wing"
    return RigidDerivatives(mach=mach, CL_alpha=float(L / S), Cm_alpha=float(M / (S * c)),
                            x_np=x_np, static_margin=float(x_np - xc),
                            CL_alpha_wing=float(F[wing].sum() / S))
