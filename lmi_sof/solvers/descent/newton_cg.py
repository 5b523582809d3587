"""Truncated Newton-CG direction: Hessian-vector products instead of the full Hessian.

For ``k`` free gain parameters the full Hessian costs ``k`` Lyapunov solves; a
Hessian-vector product costs two (:meth:`~lmi_sof.cost.CostModel.hessp`). Conjugate
gradients on ``H d = -g``, preconditioned by the positive semidefinite Gauss-Newton part
``M`` of the Hessian (the Anderson-Moore metric, available without any extra solve), with
the inexact-Newton forcing term ``||r|| <= min(0.5, sqrt(s)) ||g||`` in the ``M^-1`` norm
(``s = sqrt(g'M^-1 g / J)``, the scale-invariant stationarity; Nocedal & Wright §7.1) and
an exit on negative curvature, need far fewer than ``k / 2`` products when ``k`` is large:
this is the direction Newton uses when ``k > CG_MIN_PARAMS``.
"""

from __future__ import annotations

import numpy as np

from ...cost import CostModel, CostPoint
from .loop import Direction

__all__ = ["newton_cg_direction", "CG_MIN_PARAMS"]

#: free parameters above which ``hessian="auto"`` uses Newton-CG instead of the full Hessian
CG_MIN_PARAMS = 100


def newton_cg_direction(model: CostModel, *, max_iter: int | None = None):
    """Preconditioned truncated CG on the Newton system (negative-curvature exit)."""
    def direction(pt: CostPoint, g: np.ndarray) -> Direction:
        k = g.size
        M = model.gauss_newton_part(pt)
        M = 0.5 * (M + M.T)
        reg = 1e-12 * max(float(np.trace(M)) / max(k, 1), np.finfo(float).tiny)
        L = np.linalg.cholesky(M + reg * np.eye(k))

        def precond(r):
            return np.linalg.solve(L.T, np.linalg.solve(L, r))

        d = np.zeros(k)
        r = -g.copy()
        z = precond(r)
        p = z.copy()
        rz = float(r @ z)
        # forcing term from the scale-invariant stationarity sqrt(g'M^-1 g / J); residuals
        # measured in the same M^-1 norm
        stat = np.sqrt(rz / max(abs(pt.J), np.finfo(float).tiny))
        eta2 = min(0.5, np.sqrt(stat)) ** 2
        rz0 = rz
        lam_min = np.nan
        for it in range(max_iter or k):
            Hp = model.hessp(pt, p)
            curv = float(p @ Hp)
            if curv <= 0:
                lam_min = curv / float(p @ p)
                if it == 0:  # no curvature information yet: the Anderson-Moore step
                    return Direction(d=z, lam_min=lam_min, modified=True)
                return Direction(d=d, lam_min=lam_min, modified=True)
            alpha = rz / curv
            d = d + alpha * p
            r = r - alpha * Hp
            z = precond(r)
            rz_new = float(r @ z)
            if rz_new <= eta2 * rz0:
                break
            p = z + (rz_new / rz) * p
            rz = rz_new
        return Direction(d=d, lam_min=lam_min, modified=False)

    return direction
