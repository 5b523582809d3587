"""Search directions on ``J(θ)``: modified Newton and Anderson-Moore."""

from __future__ import annotations

import numpy as np

from ...cost import CostModel, CostPoint
from .loop import Direction
from .trust_region import trust_region_descent

__all__ = ["newton_direction", "anderson_moore_direction"]


GLOBALIZATIONS = ("trust-region", "line-search")


def newton_direction(model: CostModel, *, delta: float = 1e-12,
                     globalization: str = "line-search"):
    """Newton's method on ``J``: the modified direction for a line search, or a trust region.

    ``globalization="line-search"`` (the default, used by the continuation stages): the
    eigenvalue-modified direction below, for the Armijo search of
    :func:`~lmi_sof.solvers.descent.loop.descent`. ``"trust-region"`` (what method
    ``newton`` uses): the returned direction carries
    :func:`~lmi_sof.solvers.descent.trust_region.trust_region_descent`, which ``descent``
    runs instead of its line search (exact subproblem, negative curvature used; ``delta``
    unused).

    Line-search direction: eigenvalue modification ``λ -> max(|λ|, δ λ_max)``.

    Where the Hessian is indefinite or nearly singular, the eigenvalue
    modification gives a descent direction that still uses the curvature
    information (Nocedal & Wright §3.4). The floor is applied to positive
    eigenvalues too: on the hard COMPleib cases (AC18, TF1, NN9, DIS1) a floor
    of ``1e-12 max|λ|`` reached lower costs than the unmodified Newton step on
    a definite but nearly singular Hessian, which takes huge steps along
    nearly flat directions (measured side by side, see the issue notes).
    """
    if globalization not in GLOBALIZATIONS:
        raise ValueError(f"globalization must be one of {GLOBALIZATIONS}, got {globalization!r}")

    def direction(pt: CostPoint, g: np.ndarray) -> Direction:
        H = model.hess(pt)
        lam, V = np.linalg.eigh(H)
        floor = delta * max(float(np.max(np.abs(lam))), np.finfo(float).tiny)
        lam_mod = np.maximum(np.abs(lam), floor)
        modified = bool(np.any(lam < floor))
        d = -V @ ((V.T @ g) / lam_mod)
        return Direction(d=d, lam_min=float(lam[0]), modified=modified)

    if globalization == "trust-region":
        direction.descent = trust_region_descent
    return direction


def anderson_moore_direction(model: CostModel):
    """Anderson-Moore / Moerder-Calise direction ``-H0^{-1} ∇J``.

    ``H0 = 2 (Quu ⊗ CSC' + B'PB ⊗ Syy)`` (positive semidefinite part of the
    Hessian). Unstructured and with ``Syy = 0`` this is exactly
    ``ΔG = Quu^{-1}(B'P + Qxu') S C'(CSC')^{-1} - G``; with a mask it is the same
    quadratic model restricted to the free entries, so it stays a descent direction.
    """
    def direction(pt: CostPoint, g: np.ndarray) -> Direction:
        H0 = model.gauss_newton_part(pt)
        reg = 1e-12 * max(float(np.trace(H0)), np.finfo(float).tiny)
        d = -np.linalg.solve(H0 + reg * np.eye(H0.shape[0]), g)
        return Direction(d=d)

    return direction
