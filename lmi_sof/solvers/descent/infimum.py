"""Detect a cost infimum that is not attained by any stabilising gain.

``J`` is finite and can keep decreasing towards the boundary of the stabilising set,
or as ``||G|| -> inf``, when the standard assumptions (``W3 ≻ 0``, ``Q ≻ 0``,
``Quu ≻ 0``) fail:

* **stability boundary**: a closed-loop mode whose eigenvalue tends to the imaginary
  axis contributes ``|F1 v|^2 |u^H F3|^2 / (2 |Re λ| |u^H v|^2)`` to ``J`` (``v, u``
  right and left eigenvectors, ``F1 = C1 - D12 G C``, ``F3 = B1 - B G D21``). That stays
  bounded only if the mode becomes unobservable from ``z`` (``F1 v -> 0``) or
  uncontrollable from ``w`` (``u^H F3 -> 0``); the descent then drives ``Re λ`` to 0;
* **gain norm**: with a singular control weight (cheap control), ``J`` can decrease along
  a ray ``G = t D``, ``t -> inf``.

:func:`diagnose` looks at where a descent ended: a **relative stability margin**
``-α/ρ(A_cl)`` below ``1e-6`` (six orders under the margins of the regular COMPleib
optima, and far above the ``sqrt(eps)`` at which stability itself becomes unresolvable)
means the first case, and the modes within that margin of the axis are reported with
their relative observability ``|F1 v| / (|F1| |v|)`` and controllability
``|u^H F3| / (|F3| |u|)``; a gain that grew by ``100x`` or more from the start while
the negative gradient still points outward (``-g·θ > 0``) *and* along which ``J`` keeps
decreasing (a probe along the flattest outward Hessian direction, out to ``4 ||θ||``)
means the second. In both
cases the value reached is an upper bound of the infimum, and the value approached.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import eig

__all__ = ["InfimumDiagnosis", "diagnose", "BOUNDARY_RTOL", "GAIN_GROWTH"]

#: relative margin -α/ρ below which a descent is taken to head for the stability boundary
BOUNDARY_RTOL = 1e-6
#: growth of ||θ|| over a descent (with the gradient still pointing outward) taken as ||G|| -> inf
GAIN_GROWTH = 100.0


@dataclass
class InfimumDiagnosis:
    """What :func:`diagnose` found.

    Attributes
    ----------
    not_attained : bool
    kind : str or None
        ``"stability boundary"`` or ``"gain norm"``.
    value : float
        The cost reached (an upper bound on the infimum, the value approached).
    message : str
    details : dict
        Relative margin, the critical modes with their observability / controllability,
        or the gain growth.
    """

    not_attained: bool
    kind: str | None
    value: float
    message: str
    details: dict = field(default_factory=dict)


def diagnose(problem, theta: np.ndarray, *, J: float, grad: np.ndarray | None = None,
             theta_start: np.ndarray | None = None,
             first_step: float | None = None) -> InfimumDiagnosis:
    """Whether the descent that ended at ``theta`` is chasing an infimum that is not attained.

    Parameters
    ----------
    problem : SOFProblem
    theta : ndarray
        Free gain parameters where the descent ended (stabilising).
    J : float
        The cost there.
    grad : ndarray, optional
        ``dJ/dθ`` there (needed for the gain-norm test).
    theta_start : ndarray, optional
        Where the descent started (needed for the gain-norm test).
    first_step : float, optional
        Length of the descent's first step: the reference size when it started at 0.
    """
    param = problem.parametrization
    G_hat = param.gain(theta)
    G = problem.transformed_gain(G_hat)
    Acl = problem.A - problem.B @ G @ problem.C
    lam, ul, vr = eig(Acl, left=True, right=True)
    alpha = float(np.max(lam.real))
    rho = float(np.max(np.abs(lam)))
    rel = -alpha / rho if rho > 0 else np.inf
    if np.isfinite(rel) and 0 <= rel < BOUNDARY_RTOL:
        F1 = problem.C1 - problem.D12 @ G @ problem.C
        F3 = problem.B1 - problem.B @ G @ problem.D21
        n1 = max(np.linalg.norm(F1, 2), np.finfo(float).tiny)
        n3 = max(np.linalg.norm(F3, 2), np.finfo(float).tiny)
        modes = []
        for i in np.flatnonzero(lam.real >= -BOUNDARY_RTOL * rho):
            v, u = vr[:, i], ul[:, i]
            modes.append({"eigenvalue": complex(lam[i]),
                          "observability_from_z": float(np.linalg.norm(F1 @ v) / n1
                                                        / np.linalg.norm(v)),
                          "controllability_from_w": float(np.linalg.norm(u.conj() @ F3) / n3
                                                          / np.linalg.norm(u))})
        hidden = ", ".join(
            f"λ = {m['eigenvalue']:.3g} (observability from z {m['observability_from_z']:.2g}, "
            f"controllability from w {m['controllability_from_w']:.2g})" for m in modes)
        return InfimumDiagnosis(
            True, "stability boundary", float(J),
            f"infimum not attained: the cost decreases towards J = {J:.10g} as closed-loop "
            f"modes approach the imaginary axis (relative margin {rel:.2g} < "
            f"{BOUNDARY_RTOL:g}); they are hidden from the cost: {hidden}",
            {"relative_margin": rel, "abscissa": alpha, "modes": modes})
    if grad is not None and theta_start is not None:
        n0 = float(np.linalg.norm(theta_start))
        if n0 == 0.0 and first_step is not None and np.isfinite(first_step):
            n0 = float(first_step)
        n1 = float(np.linalg.norm(theta))
        outward = float(-np.asarray(grad) @ np.asarray(theta)) > 0
        if n0 > 0 and n1 >= GAIN_GROWTH * n0 and outward:
            ray = _ray_probe(problem, theta, grad, J)
            if ray is not None:
                return InfimumDiagnosis(
                    True, "gain norm", float(ray[-1][1]),
                    f"infimum not attained: the cost decreases towards J = {ray[-1][1]:.10g} "
                    f"(reached {J:.10g}) as the gain grows without bound (||θ|| grew "
                    f"{n1 / n0:.3g}x during the descent, and J keeps decreasing along the "
                    "flattest outward direction out to 4 ||θ||: a singular control weight "
                    "allows cheap control)",
                    {"gain_growth": n1 / n0, "theta_norm": n1, "ray": ray})
    return InfimumDiagnosis(False, None, float(J), "", {"relative_margin": rel})


def _ray_probe(problem, theta, grad, J):
    """``[(t, J(θ + t ||θ|| d))]`` when ``J`` decreases strictly along the whole ray, else None.

    ``d``: the eigenvector of the smallest Hessian eigenvalue, oriented downhill. A flat but
    genuine minimum (COMPleib AC18: λ_min = 4e-6 against 3e7) has ``J`` rising along it.
    """
    from ...cost import CostModel

    model = CostModel(problem)
    pt = model.point_theta(theta)
    if not pt.stable:
        return None
    H = model.hess(pt)
    lam, V = np.linalg.eigh(0.5 * (H + H.T))
    d = V[:, 0] if -grad @ V[:, 0] >= 0 else -V[:, 0]
    nt = float(np.linalg.norm(theta))
    out, last = [], J
    for t in (0.5, 1.0, 2.0, 4.0):
        Jt = model.point_theta(theta + t * nt * d).J
        if not np.isfinite(Jt) or not Jt < last:
            return None
        out.append((t, float(Jt)))
        last = Jt
    return out
