"""Choice of the splitting ``T = τ R`` of the convex step from the step's own curvature.

For ``T ⪰ R`` the convex step of :mod:`~lmi_sof.solvers.lmi.riccati_step` majorises the
cost with two gaps: ``(P - X) B T^-1 B' (P - X)`` (the linearised concave term) and
``(K - K_c)'(T - R)(K - K_c)`` (a proximal term on ``K = G C``). At a fixed point of the
scheme the Hessian of the step objective splits as

    H_step(τ) = H + (τ - 1) A + B / τ,

with ``H`` the curvature the scheme converges on, ``A = 2 <Δ, R Δ C L C'>`` (the
proximal part at ``τ = 1``) and ``B = 2 tr(L P_Δ S P_Δ)`` (the linearisation gap at
``τ = 1``); all three come out of the step's Hessian (``RiccatiConvexStep.hess``) at no
extra cost. The step map's Jacobian is ``I - H_step^-1 H``, so its local contraction
factor is ``ρ(τ) = 1 - λ_min(H_step(τ)^-1 H)``. ``τ = 1`` (the classical step) is best
when the linearisation gap is small; a lightly damped plant with cheap control has a
large ``B`` and wants ``τ > 1``; ``τ → ∞`` is a proximal-gradient step (``ρ → 1``).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import LinAlgError, eigh

__all__ = ["predicted_rate", "choose_tau", "TAU_MAX", "TAU_GRID"]

#: Largest splitting factor considered (the proximal limit is slow, ``ρ → 1``).
TAU_MAX = 1e4
#: Candidate factors: a log grid, 8 points a decade.
TAU_GRID = np.geomspace(1.0, TAU_MAX, 33)


def _psd(H: np.ndarray, floor: float) -> np.ndarray:
    lam, U = np.linalg.eigh(0.5 * (H + H.T))
    return (U * np.maximum(lam, floor)) @ U.T


def predicted_rate(H: np.ndarray, A: np.ndarray, B: np.ndarray, tau: float) -> float:
    """``ρ(τ) = 1 - λ_min(H_step(τ)^-1 H)`` (``H`` positive semidefinite)."""
    M = H + (tau - 1.0) * A + B / tau
    try:
        lam = eigh(H, 0.5 * (M + M.T), eigvals_only=True)
    except (LinAlgError, ValueError):
        return 1.0
    return float(min(max(1.0 - lam.min(), 0.0), 1.0))


def choose_tau(parts: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple[float, float]:
    """The factor of :data:`TAU_GRID` with the smallest predicted contraction factor.

    Parameters
    ----------
    parts : tuple of ndarray
        ``(A, cross, B)`` at ``τ = 1`` from ``RiccatiConvexStep.hess``; the curvature is
        ``H = A + cross`` (clipped to positive semidefinite: away from a minimum the
        negative directions are descent directions of every splitting alike).

    Returns
    -------
    tau, rate : float
        The chosen factor and its predicted contraction factor.
    """
    A, cross, B = (0.5 * (M + M.T) for M in parts)
    H = A + cross
    scale = max(float(np.linalg.norm(H, 2)), float(np.linalg.norm(A, 2)), 1e-300)
    Hp = _psd(H, 1e-8 * scale)
    rates = np.array([predicted_rate(Hp, A, B, t) for t in TAU_GRID])
    i = int(np.argmin(rates))
    return float(TAU_GRID[i]), float(rates[i])
