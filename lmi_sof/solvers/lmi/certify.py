"""Numpy re-check of an SDP answer: is ``(G, P)`` really a certificate of ``J(G) <= bound``?

The SDP solver's word is not taken. For a physical gain ``G^`` and the solver's
Lyapunov matrix ``P`` (mapped back to physical coordinates) we check

* ``P`` symmetric positive definite,
* the closed loop ``A - B G C`` Hurwitz (and well posed when ``Dyu != 0``),
* the true cost ``J(G)`` from a Lyapunov solve (:func:`lmi_sof.cost.cost`) is not
  above ``bound = tr(P W3(G))`` by more than ``rtol * bound``.

``bound`` is recomputed here from ``P`` and ``G`` (not read from the solver): it
is a valid upper bound whenever ``A_cl'P + P A_cl + W1(G) <= 0``, and the
Riccati residual ``λ_max`` of that matrix is reported as a diagnostic.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ...cost import cost
from ...errors import NotStabilizingError

__all__ = ["Certificate", "certify", "DEFAULT_RTOL"]

#: Relative tolerance on ``J(G) <= bound``: Lyapunov-solve rounding is ~1e-13
#: relative, while the strict-LMI margin makes the true gap of a valid answer
#: larger than ~1e-8 relative; 1e-9 separates the two.
DEFAULT_RTOL = 1e-9


@dataclass(frozen=True)
class Certificate:
    """Outcome of :func:`certify`.

    Attributes
    ----------
    ok : bool
        All checks passed.
    J : float
        True cost of the gain (``inf`` if not stabilising).
    bound : float
        ``tr(P W3(G))``.
    violation : float
        ``max(0, J - bound) / |bound|`` (``inf`` if the gain does not stabilise).
    P_min_eig, P_asym : float
        Smallest eigenvalue of ``P`` and ``||P - P'||_F / ||P||_F``.
    abscissa : float
        Spectral abscissa of the closed loop.
    riccati_residual : float
        ``λ_max(A_cl'P + P A_cl + W1) / ||W1||`` (should be ``<= 0``).
    message : str
    """

    ok: bool
    J: float
    bound: float
    violation: float
    P_min_eig: float
    P_asym: float
    abscissa: float
    riccati_residual: float
    message: str

    def as_dict(self) -> dict:
        """Plain dict (for histories and ``result.info``)."""
        return asdict(self)


def certify(problem, G_hat: np.ndarray, P: np.ndarray, *, rtol: float = DEFAULT_RTOL
            ) -> Certificate:
    """Re-check ``J(G_hat) <= tr(P W3)`` in numpy (see the module docstring)."""
    P = np.asarray(P, dtype=float)
    nrm = max(np.linalg.norm(P), 1e-300)
    asym = float(np.linalg.norm(P - P.T) / nrm)
    Ps = 0.5 * (P + P.T)
    pmin = float(np.linalg.eigvalsh(Ps)[0]) if np.all(np.isfinite(Ps)) else -np.inf
    try:
        G = problem.transformed_gain(G_hat)
    except NotStabilizingError as exc:
        return Certificate(False, np.inf, np.nan, np.inf, pmin, asym, np.inf, np.nan,
                           f"ill-posed loop: {exc}")
    A, B, C = problem.A, problem.B, problem.C
    Acl = A - B @ G @ C
    abscissa = float(np.max(np.linalg.eigvals(Acl).real))
    QGC = problem.Qxu @ G @ C
    W1 = problem.Qxx - QGC - QGC.T + C.T @ G.T @ problem.Quu @ G @ C
    BGS = B @ G @ problem.Syx
    W3 = problem.Sxx - BGS - BGS.T + B @ G @ problem.Syy @ G.T @ B.T
    bound = float(np.sum(Ps * W3))
    R = Acl.T @ Ps + Ps @ Acl + W1
    res = float(np.linalg.eigvalsh(0.5 * (R + R.T))[-1] / max(np.linalg.norm(W1, 2), 1e-300))
    J = float(cost(problem, G_hat))
    problems = []
    if not np.isfinite(J):
        problems.append(f"the gain does not stabilise (abscissa {abscissa:.3g})")
        violation = np.inf
    else:
        violation = max(0.0, J - bound) / max(abs(bound), 1e-300)
        if violation > rtol:
            problems.append(f"true J = {J:.10g} exceeds the bound {bound:.10g} "
                            f"(relative violation {violation:.3g} > {rtol:g})")
    if not pmin > 0:
        problems.append(f"P is not positive definite (min eigenvalue {pmin:.3g})")
    if asym > 1e-10:
        problems.append(f"P is not symmetric (relative asymmetry {asym:.3g})")
    ok = not problems
    msg = "certified" if ok else "; ".join(problems)
    return Certificate(ok, J, bound, float(violation), pmin, asym, abscissa, res, msg)
