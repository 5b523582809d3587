"""Is ``(G, P)`` a certificate of ``J(G) <= tr(P W3(G))``? Checked by factorisation.

A solver's word is not taken, and neither is a comparison of two numbers. For a
physical gain ``G^`` (transformed gain ``G``, ``A_cl = A - B G C``) and a symmetric
``P`` in the problem's own state coordinates the certificate is the pair of
inequalities

* ``P >= -τ ||P||_F I``                         (Cholesky of ``P + τ ||P||_F I``),
* ``-(A_cl'P + P A_cl + W1(G)) >= -τ s I``     (Cholesky of ``-(A_cl'P + P A_cl + W1) + τ s I``),

with one stated relative tolerance ``τ = rtol`` and ``s = ||P||_F ||A_cl||_F +
||W1||_F``, the size of the terms whose rounding the tolerance absorbs. Both
factorisations are done after a diagonal scaling ``x = T x~`` (power-of-two balancing
of ``A_cl``, or the coordinates the solver worked in): a congruence, so definiteness
is unchanged, while the cancellation in ``A_cl'P + P A_cl + W1`` and the norms are
those of well-scaled data.

Why the test on ``P`` is relative: when ``(W1, A_cl)`` is not observable (states the
performance output does not see, e.g. gust or sensor-filter states), the tightest
``P`` -- the Lyapunov matrix ``P_L(G)`` and the minimiser of a convex step -- is
*singular*; a computed ``P`` then has eigenvalues ``~ ±eps ||P||`` on that subspace and
an absolute Cholesky of ``P`` fails at random. Because ``P`` passing only within the
tolerance no longer proves that ``A_cl`` is Hurwitz (an unstable mode could hide in
the kernel of ``P`` and ``W1``), such a certificate additionally requires the closed
loop's spectral abscissa to be negative (``abscissa``); a ``P`` that factorises
without the tolerance (``P_definite``) needs no such check.

If both inequalities hold and ``A_cl`` is Hurwitz, ``P >= P_L(G) - τ s Y``
(``A_cl'Y + Y A_cl = -I``), so ``J(G) <= tr(P W3) + τ s tr(Y W3)``; when both
factorisations also succeed *without* the tolerance (``strict``) the bound
``J(G) <= tr(P W3)`` is exact.

The true ``J(G)`` (a Lyapunov solve) is reported beside the bound as a diagnostic
(``violation``), never as the test.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.linalg import LinAlgError, cholesky, matrix_balance

from ...cost import cost
from ...errors import NotStabilizingError

__all__ = ["Certificate", "certify", "DEFAULT_RTOL", "lyapunov_residual"]

#: Relative tolerance ``τ`` of both factorisations (balanced coordinates): of the
#: Lyapunov inequality relative to ``||P|| ||A_cl|| + ||W1||`` (rounding in forming
#: ``A_cl'P + P A_cl + W1`` is ``~ n eps`` of that, ``1e-10`` leaves a factor ~1e3), and of
#: ``P >= 0`` relative to ``||P||_F`` (rounding of a singular ``P`` is ``~ n eps ||P||``).
DEFAULT_RTOL = 1e-10


@dataclass(frozen=True)
class Certificate:
    """Outcome of :func:`certify`.

    Attributes
    ----------
    ok : bool
        ``P >= -τ ||P||_F I`` and the Lyapunov inequality hold (with the tolerance), and, if
        ``P`` is not ``P_definite``, the closed loop is Hurwitz (``abscissa < 0``).
    strict : bool
        Both factorisations succeed without the tolerance as well (``P > 0`` and
        ``A_cl'P + P A_cl + W1 < 0``).
    J : float
        True cost of the gain (``inf`` if not stabilising), a diagnostic.
    bound : float
        ``tr(P W3(G))``.
    violation : float
        ``max(0, J - bound) / |bound|`` (diagnostic; ``inf`` if the gain does not stabilise).
    P_min_eig : float
        Smallest eigenvalue of ``P`` (balanced coordinates), diagnostic.
    abscissa : float
        Spectral abscissa of the closed loop.
    riccati_residual : float
        ``λ_max(A_cl'P + P A_cl + W1) / s`` (balanced coordinates; ``<= 0`` for a strict
        certificate).
    rtol : float
        The tolerance ``τ`` used.
    message : str
    P_definite : bool
        ``P`` factorises without the tolerance (``P > 0``).
    """

    ok: bool
    strict: bool
    J: float
    bound: float
    violation: float
    P_min_eig: float
    abscissa: float
    riccati_residual: float
    rtol: float
    message: str
    P_definite: bool = False

    def as_dict(self) -> dict:
        """Plain dict (for histories and ``result.info``)."""
        return asdict(self)


def _chol_ok(M: np.ndarray) -> bool:
    if not np.all(np.isfinite(M)):
        return False
    try:
        cholesky(M, lower=True, check_finite=False)
    except LinAlgError:
        return False
    return True


def lyapunov_residual(problem, G: np.ndarray, P: np.ndarray, state_scaling=None):
    """``(R~, P~, s, W3, A_cl)``: the Lyapunov residual in balanced coordinates.

    ``G`` is the *transformed* gain; ``R~ = T(A_cl'P + P A_cl + W1)T``, ``P~ = T P T``
    with ``T = diag(state_scaling)``, by default the power-of-two balancing of ``A_cl``.
    """
    A, B, C = problem.A, problem.B, problem.C
    Acl = A - B @ G @ C
    QGC = problem.Qxu @ G @ C
    W1 = problem.Qxx - QGC - QGC.T + C.T @ G.T @ problem.Quu @ G @ C
    BG = B @ G
    BGS = BG @ problem.Syx
    W3 = problem.Sxx - BGS - BGS.T + BG @ problem.Syy @ BG.T
    if state_scaling is not None:
        t = np.asarray(state_scaling, dtype=float)
    elif np.all(np.isfinite(Acl)):
        _, (t, _) = matrix_balance(Acl, permute=False, separate=True)
    else:
        t = np.ones(problem.n)
    At = Acl * t[None, :] / t[:, None]
    Pt = P * t[:, None] * t[None, :]
    W1t = W1 * t[:, None] * t[None, :]
    Rt = At.T @ Pt + Pt @ At + W1t
    Rt = 0.5 * (Rt + Rt.T)
    s = float(np.linalg.norm(Pt) * np.linalg.norm(At) + np.linalg.norm(W1t)) or 1.0
    return Rt, 0.5 * (Pt + Pt.T), s, W3, Acl


def certify(problem, G_hat: np.ndarray, P: np.ndarray, *, rtol: float = DEFAULT_RTOL,
            state_scaling=None) -> Certificate:
    """Check the certificate ``(G_hat, P)`` by Cholesky factorisations (module docstring).

    ``state_scaling``: the diagonal ``T`` of the congruence (default: power-of-two
    balancing of ``A_cl``); a solver passes the coordinates it computed ``P`` in, where
    the cancellation in ``A_cl'P + P A_cl + W1`` is smallest.
    """
    P = np.asarray(P, dtype=float)
    nrm = max(np.linalg.norm(P), 1e-300)
    asym = float(np.linalg.norm(P - P.T) / nrm)
    Ps = 0.5 * (P + P.T)
    try:
        G = problem.transformed_gain(G_hat)
    except NotStabilizingError as exc:
        return Certificate(False, False, np.inf, np.nan, np.inf, np.nan, np.inf, np.nan,
                           rtol, f"ill-posed loop: {exc}")
    Rt, Pt, s, W3, Acl = lyapunov_residual(problem, G, Ps, state_scaling)
    finite = bool(np.all(np.isfinite(Rt)) and np.all(np.isfinite(Pt)))
    abscissa = float(np.max(np.linalg.eigvals(Acl).real)) if np.all(np.isfinite(Acl)) \
        else np.inf
    pmin = float(np.linalg.eigvalsh(Pt)[0]) if finite else -np.inf
    n = problem.n
    p_definite = finite and _chol_ok(Pt)
    p_scale = float(np.linalg.norm(Pt)) if finite else np.inf
    p_ok = p_definite or (finite and _chol_ok(Pt + rtol * p_scale * np.eye(n)))
    # a P that is only semidefinite within the tolerance does not prove A_cl Hurwitz
    hurwitz = p_definite or abscissa < 0
    lyap_ok = finite and _chol_ok(-Rt + rtol * s * np.eye(n))
    strict = p_definite and lyap_ok and _chol_ok(-Rt)
    res = float(np.linalg.eigvalsh(Rt)[-1] / s) if finite else np.nan
    bound = float(np.sum(Ps * W3))
    J = float(cost(problem, G_hat))
    violation = np.inf if not np.isfinite(J) else max(0.0, J - bound) / max(abs(bound), 1e-300)
    problems = []
    if not p_ok:
        problems.append(f"P is not positive semidefinite within {rtol:g} (relative to "
                        f"||P||_F = {p_scale:.3g}): Cholesky failed, min eigenvalue {pmin:.3g}")
    elif not hurwitz:
        problems.append(f"P is singular (within {rtol:g} of ||P||_F only) and the closed loop "
                        f"is not Hurwitz (spectral abscissa {abscissa:.3g})")
    if not lyap_ok:
        problems.append(f"-(A_cl'P + P A_cl + W1) is not positive semidefinite within "
                        f"{rtol:g} (relative): Cholesky failed, largest residual eigenvalue "
                        f"{res:.3g} (relative)")
    if asym > 1e-10:
        problems.append(f"P is not symmetric (relative asymmetry {asym:.3g})")
    ok = not problems
    msg = ("certified" + ("" if strict else f" (within the tolerance {rtol:g})")) if ok \
        else "; ".join(problems)
    return Certificate(ok, bool(strict), J, bound, float(violation), pmin, abscissa, res,
                       float(rtol), msg, P_definite=bool(p_definite))
