"""Flutter: p-k on the exact interpolated GAFs and the state-space eigenvalues (seed §2.5).

The p-k iteration (Hassig) solves, for each structural root and each speed,
``[p^2 M + p (C - q (b/V) Im Q(k)/k) + (K - q Re Q(k))] h = 0`` with ``k = Im(p) b / V`` updated
until it is consistent. The Mach number is held fixed (non-matched, constant density), as in
the seed's Figs. 2.7–2.8 (M 0.71, rho 0.53 kg/m^3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .assemble import GeneralizedStructure
from .response import GafInterpolant

__all__ = ["FlutterResult", "pk_flutter", "flutter_crossings"]


@dataclass
class FlutterResult:
    """Roots over speed.

    Attributes
    ----------
    velocity : (nv,) m/s
    freq_hz : (nv, nr) frequency of each tracked root
    damping : (nv, nr) damping ratio ``-Re p / |p|``
    names : names of the tracked roots (the structural coordinate they start from)
    """

    velocity: np.ndarray
    freq_hz: np.ndarray
    damping: np.ndarray
    names: list

    def flutter_speed(self) -> float:
        """Lowest speed where a root's damping crosses zero (inf if none in the range)."""
        v = flutter_crossings(self.velocity, self.damping)
        return min(v) if v else float("inf")


def flutter_crossings(V: np.ndarray, damping: np.ndarray) -> list[float]:
    """Speeds where a damping column changes sign from positive (stable) to negative."""
    out = []
    for j in range(damping.shape[1]):
        g = damping[:, j]
        for i in range(len(V) - 1):
            if np.isfinite(g[i]) and np.isfinite(g[i + 1]) and g[i] > 0 >= g[i + 1]:
                out.append(float(V[i] + (V[i + 1] - V[i]) * g[i] / (g[i] - g[i + 1])))
    return out


def _pk_root(M, C, K, Qi, q, V, b, lam_guess, tol=1e-7, max_iter=60):
    # track by the full complex root of the previous speed, not its frequency alone
    lam = complex(lam_guess)
    k = max(lam.imag * b / V, 1e-3)
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    for _ in range(max_iter):
        Q = Qi(np.array([k]))[0]
        Keff = K - q * Q.real
        Ceff = C - q * (b / V) * Q.imag / k
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ Keff, -Minv @ Ceff]])
        ev = np.linalg.eigvals(A)
        ev = ev[ev.imag > 1e-6]
        if ev.size == 0:
            return complex(np.nan, np.nan)
        lam = ev[np.argmin(np.abs(ev - lam))]
        k_new = max(lam.imag * b / V, 1e-3)
        if abs(k_new - k) < tol:
            break
        k = k_new
    return lam


def pk_flutter(struct: GeneralizedStructure, *, k: np.ndarray, Qhh: np.ndarray,
               velocities: np.ndarray, rho: float, b_ref: float,
               skip: tuple[str, ...] = ("heave", "pitch")) -> FlutterResult:
    """Track the structural roots over ``velocities`` with the p-k method.

    Parameters
    ----------
    struct : GeneralizedStructure
    k, Qhh : tabulated GAFs at the Mach number of interest
    velocities : (nv,) increasing speeds (m/s)
    rho : float
        Air density (kg/m^3).
    b_ref : float
        Reference semichord (m).
    skip : coordinates not tracked (the rigid modes have k -> 0 and are compared through the
        state-space eigenvalues instead).
    """
    Qi = GafInterpolant(k, Qhh)
    names = [c for c in struct.coord_names if c not in skip]
    idx = [struct.coord_names.index(c) for c in names]
    w_prev = np.sqrt(np.diag(struct.K)[idx] / np.diag(struct.M)[idx])
    lam_prev = 1j * w_prev
    F = np.full((len(velocities), len(names)), np.nan)
    G = np.full_like(F, np.nan)
    for iv, V in enumerate(velocities):
        q = 0.5 * rho * V ** 2
        for j in range(len(names)):
            lam = _pk_root(struct.M, struct.C, struct.K, Qi, q, V, b_ref, lam_prev[j])
            if np.isfinite(lam.real):
                lam_prev[j] = lam
                F[iv, j] = lam.imag / (2 * np.pi)
                G[iv, j] = -lam.real / abs(lam)
    return FlutterResult(velocity=np.asarray(velocities, float), freq_hz=F, damping=G,
                         names=names)
