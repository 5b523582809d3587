"""How accurate a computed cost ``J = tr(P W3)`` is, and a high-accuracy evaluation.

Near the stability boundary a cost computed in double precision can be wrong in every
digit: a closed-loop mode with ``Re λ -> 0`` makes the Lyapunov operator
``L(X) = A_cl'X + X A_cl`` nearly singular, and the Bartels-Stewart solve, whose
*residual* is always small, then has a large *forward* error. Measured against
60-digit solves: COMPleib TF1 in balanced coordinates 26 % off, HE3 2 %, NN16 0.2 %.

**The error of a computed Gramian, exactly.** If ``P~`` is the computed solution and
``R = A_cl'P~ + P~ A_cl + W1`` its true residual, then, with ``S`` the controllability
Gramian (``A_cl S + S A_cl' + W3 = 0``),

    ``J - tr(P~ W3) = tr(R S)``            (exact: ``L`` is linear, ``tr(L^-1(R) W3) = -tr(R S)``)

so ``tr(R S~)``, with the residual formed in extended precision, *is* the error of
``tr(P~ W3)`` to first order (measured: within 40 % of the true error at every
near-boundary point of HE3 and NN16, typically within 5 %). It also captures the
backward error of the Schur form and of the balanced coordinates, since ``R`` is
formed with the true ``A_cl``. The sum ``tr(P~ W3) + tr(R S~)`` is the Lagrangian
``tr(P W3) + tr(S W1) + 2 tr(P A_cl S)``, whose error is second order.

:func:`assess` (every point the descent methods accept) therefore estimates the
absolute error of the ``J`` of a :class:`~lmi_sof.cost.CostPoint` as

* first, at every ``n`` and on either factorisation path, that same ``2 |tr(R S~)|`` with
  ``R`` formed at BLAS speed in double from the extended-precision loop, plus the
  residual's own rounding in double and ``|J - tr(P~ W3)|``; it decides where it is 100
  times below the tolerance (far from the boundary: almost every point);
* otherwise, ``n <= LD_MAX_N``: ``2 |tr(R S~)|`` with ``R`` formed in
  ``numpy.longdouble`` from the loop, ``F1`` and ``F3`` formed in extended precision
  (one extended-precision product ``A_cl S~``: 0.1 Schur forms at ``n = 115``; the
  factor 2 for the second-order remainder), plus ``|tr(P~ W3)_double - tr(P~ W3)_ld|``,
  the rounding of the summands of ``tr(P W3)``, which cancel near the boundary;
* otherwise, larger ``n``, Schur path: ``max(4 |tr(P~W3) - tr(S~W1)|, u tr(2|A_cl'||P~||S~|))``,
  the disagreement of the two Gramian formulas (the same ``tr(R S~)`` computed in
  double: it tracked the true error within a factor 3 on HE3 and NN16) or the rounding
  floor of that double-precision residual, whichever is larger;
* otherwise, larger ``n``, eigen path: a first-order bound on the rounding of the eigen-coordinate
  terms of ``J`` (the ``F1 V``, ``W F3`` products and the eigenvalues ``λ_a + conj(λ_b)``
  each perturbed at their own condition number) -- there the two Gramian formulas are
  the same sum and cannot be compared;

and for the last two also the first-order effect ``2 ||dA|| ||P S||_2`` of the rounding
``dA`` of the closed-loop matrix. A point whose spectral abscissa is within ten times
the backward error of ``A_cl`` is not known to be stable and never trusted. A value is
**trusted** when its error is at most ``TRUST_RTOL J`` plus the resolution ``u J_data``
of a zero cost (``J_data`` the cost scale of the data, :func:`_zero_floor`; COMPleib AC1
has ``J* = 0``). The estimates are estimates, not proofs (the constants of the backward
errors are taken as 1, ``||P S||_2`` is estimated by power iteration, the rounding errors
of extended-precision sums are treated as independent, ten standard deviations);
``tests/test_accuracy.py`` checks them against 60-digit solves.

:func:`evaluate` is the expensive, accurate evaluation used for every gain a method
returns (:meth:`lmi_sof.solvers.frame.RunFrame.finish`) and by :func:`lmi_sof.cost`: in the
problem's own coordinates, both Gramians iteratively refined (``P <- P + L^-1(-R_P)``,
residuals in extended precision, the double-precision Schur solve as ``L^-1``), ``J``
from the Lagrangian, and its error estimated by the change of the last refinement
step. Where ``numpy.longdouble`` is plain double (some platforms) the residuals are
double-precision and the estimates are the rounding floors instead, so more points
are declared untrusted, never fewer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import eig, matrix_balance, rsf2csf, solve_triangular

from .lyapunov import SchurLyapunov, symmetric_part

__all__ = ["TRUST_RTOL", "LD_MAX_N", "UNIT_ROUNDOFF", "PointAccuracy", "CostEvaluation",
           "assess", "evaluate", "EXTENDED_PRECISION"]

#: Unit roundoff of double precision.
UNIT_ROUNDOFF = float(np.finfo(float).eps) / 2.0

#: Largest estimated relative error of a cost value that is still a value: a point whose
#: ``J`` is less accurate is never accepted as a decrease, reported as a minimum or used
#: as a best value. Far above the error of a loop with a stability margin (1e-15 to
#: 1e-11 on COMPleib) and as strict as the reproducibility asked of every reported ``J``.
TRUST_RTOL = 1e-8

#: Largest ``n`` for which :func:`assess` forms the residual in extended precision on the
#: Schur path (one ``n^3`` product in ``numpy.longdouble``, not BLAS: 8 ms at ``n = 115``,
#: 0.13 s at ``n = 277`` against a 0.5 s Schur form).
LD_MAX_N = 128

_LD = np.longdouble
_U_LD = float(np.finfo(_LD).eps) / 2.0
#: Whether ``numpy.longdouble`` is wider than double on this platform.
EXTENDED_PRECISION = _U_LD < 0.5 * UNIT_ROUNDOFF

_POWER_STEPS = 8
# a loop whose abscissa is within this multiple of the backward error of A_cl is not known
# to be stable
_UNRESOLVED = 10.0


def _power_norm(apply, applyT, n: int, steps: int = _POWER_STEPS) -> float:
    """``||M||_2`` of an operator given by ``x -> M x`` and ``x -> M' x`` (power iteration).

    A lower estimate, within a few per cent after a few steps for the dominant singular
    value; the start vector is deterministic (reproducible estimates).
    """
    x = np.cos(np.arange(n) + 1.0)
    x /= np.linalg.norm(x)
    s = 0.0
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(steps):
            y = applyT(apply(x))
            nrm = float(np.linalg.norm(y))
            if not np.isfinite(nrm):
                return np.inf
            if nrm == 0.0:
                return 0.0
            s_new = float(np.sqrt(nrm))
            x = y / nrm
            if abs(s_new - s) <= 1e-2 * s_new:
                return s_new
            s = s_new
    return s


@dataclass(frozen=True)
class PointAccuracy:
    """The accuracy of the ``J`` of one cost point (see :func:`assess`).

    Attributes
    ----------
    abs_err : float
        Estimated absolute error of ``J``.
    floor : float
        Absolute accuracy at which ``J = 0`` can be resolved (``u J_data``, see
        :func:`_zero_floor`).
    rel_err : float
        ``abs_err / J``; for ``J = 0``: ``0`` when ``abs_err <= floor`` (zero to the
        rounding of its own terms), ``inf`` otherwise.
    trusted : bool
        ``abs_err <= rtol J + floor``.
    how : str
        Which estimate was used (``"residual"``, ``"gramians"``, ``"eigen terms"``).
    """

    abs_err: float
    floor: float
    rel_err: float
    trusted: bool
    how: str


def _verdict(J: float, err: float, floor: float, rtol: float, how: str) -> PointAccuracy:
    if not np.isfinite(err):
        return PointAccuracy(np.inf, floor, np.inf, False, how)
    if J > 0:
        rel = err / J
    else:
        rel = 0.0 if err <= floor else np.inf
    return PointAccuracy(float(err), float(floor), float(rel), bool(err <= rtol * J + floor),
                         how)


#: the double-precision residual estimate decides when it is below this fraction of the
#: tolerance; otherwise the extended-precision test runs
_FAST_FRACTION = 0.01

#: Rounding errors of extended-precision sums are estimated as independent: their sum
#: has a standard deviation sqrt(sum of squares) x u_ld; this many of those is the bound.
#: (The worst case, u_ld x the sum of absolute values, is 300x the true error on COMPleib
#: TF1, where |P| reaches 6e12 in directions S does not excite, and rejected every step.)
_SIGMAS = 10.0


def _sum_rounding(terms) -> float:
    """Rounding of ``sum_ij eps_ij t_ij`` in extended precision, ``|eps| <= u_ld`` independent."""
    t = np.asarray(terms, dtype=float)
    return _SIGMAS * _U_LD * float(np.sqrt(np.sum(t * t)))


def _product_rounding(A, P, S, u: float = _U_LD) -> float:
    """Rounding of ``tr((A P) S)`` with ``A P`` formed in a precision of unit roundoff ``u``
    (extended by default; independent errors).

    ``(A P)_ij`` carries ``sum_k eps_ijk A_ik P_kj``, of variance ``u^2 ((A∘A)(P∘P))_ij``;
    weighted by ``S_ji`` and summed.
    """
    A, P, S = (np.asarray(X, dtype=float) for X in (A, P, S))
    var = ((A * A) @ (P * P)) * (S.T * S.T)
    return _SIGMAS * u * float(np.sqrt(np.sum(var)))


def _double_rounding(X, Y, Z, *terms) -> float:
    """Rounding of a double-precision residual estimate ``2 tr((X Y) Z) + sum(terms)``.

    The product ``X Y`` (as :func:`_product_rounding` with the unit roundoff of double) and
    the sum of the elementwise ``terms`` (each summand of a trace, its own rounding
    ``u |t|``, independent); shared by :func:`assess` and :func:`evaluate`'s double step.
    """
    u = UNIT_ROUNDOFF
    sq = sum(float(np.sum(np.asarray(t, dtype=float) ** 2)) for t in terms)
    return 2.0 * _product_rounding(X, Y, Z, u) + _SIGMAS * u * float(np.sqrt(sq))


def _double_residual_error(J: float, P, S, Acl, dA, F1, F3) -> float:
    """The residual estimate of the extended-precision test, computed in double precision.

    ``J - tr(P W3) = tr(R S)`` to first order with ``R = A_cl'P + P A_cl + W1``; in double
    the residual's own rounding, ``~u |A_cl||P||S|`` (statistically, as in
    :func:`_product_rounding`), and that of forming ``W1``, ``W3`` and ``tr(P W3)`` are
    added, and so is ``|J - tr(P W3)|``: on the eigen path ``J`` is summed in modal
    coordinates, ``P`` formed from them. Where this is far below the tolerance it decides,
    at BLAS speed, at every ``n`` and on either path (the extended products cost about 3
    Schur forms at n = 100; above ``LD_MAX_N`` the double-precision alternatives carry
    ``κ(V)``, 4.7e3 on the CRM's GLA loop, and leave half its trial points untrusted).
    ``dA``: the rounding of forming ``A_cl`` (extended minus double), in double.
    """
    W1, W3 = F1.T @ F1, F3 @ F3.T
    # tr(P A S) = tr(A (S P)): one product serves the loop and its rounding dA
    SPt = (S @ P).T
    tA = Acl * SPt
    corr = 2.0 * (float(np.sum(tA)) + float(np.sum(dA * SPt))) + float(np.sum(W1 * S))
    J_P = float(np.sum(P * W3))
    # the summands of W1 = F1'F1 are bounded by the column norms, (|F1|'|F1|)_ij <= c_i c_j
    # (Cauchy-Schwarz; no second n^2 q product), and those of W3 by the row norms of F3
    c1, c3 = np.sqrt(np.sum(F1 * F1, axis=0)), np.sqrt(np.sum(F3 * F3, axis=1))
    rnd = _double_rounding(S, P, Acl, 2.0 * tA, np.outer(c1, c1) * S, np.outer(c3, c3) * P,
                           P * W3)
    return abs(J - J_P) + 2.0 * abs(corr) + rnd


def _zero_floor(work, G, radius: float) -> float:
    """``u J_data``: the resolution of a zero cost, from the scales of the data.

    ``J_data = (||C1||^2 + ||D12 G C||^2) (||B1||^2 + ||B G D21||^2) / ρ(A_cl)`` has the
    units of ``J`` (an output-squared times input-squared over a rate) and is what ``J``
    would be for a loop with no cancellation in its output and input maps at the speed
    of its spectrum. A value whose error is below ``u J_data`` is zero to the resolution
    of the data (COMPleib AC1, ``J* = 0``). Unlike a bound through the Gramians it stays
    finite at the stability boundary, where ``tr S`` or ``tr P`` diverges.
    """
    out = float(np.sum(work.C1 ** 2) + np.sum((work.D12 @ G @ work.C) ** 2))
    inp = float(np.sum(work.B1 ** 2) + np.sum((work.B @ G @ work.D21) ** 2))
    if not radius > 0:
        return 0.0
    return UNIT_ROUNDOFF * out * inp / radius


def assess(pt, work, *, rtol: float = TRUST_RTOL) -> PointAccuracy:
    """Estimate the error of the ``J`` of a stable :class:`~lmi_sof.cost.CostPoint`.

    Parameters
    ----------
    pt : CostPoint
        A stable point whose ``J`` and observability solve are done (``P`` on the Schur
        path, ``Ye`` on the eigen path). The controllability solve is done here if it
        was not (and kept on ``pt``: the gradient needs it anyway).
    work : SOFProblem
        The (possibly balanced) problem data the point was computed with.
    rtol : float
        Relative tolerance of the ``trusted`` verdict.

    Returns
    -------
    PointAccuracy
    """
    lyap = pt.lyap
    n = work.n
    J = float(pt.J)
    F1, F3, G = pt._F1, pt._F3, pt.G
    Acl = work.A - work.B @ G @ work.C          # what was factorised (as in CostModel)
    # the closed loop of the double data, formed in extended precision: the difference is
    # the rounding of A - B G C (large where |B G C| >> |A_cl|: COMPleib AC18, AC10)
    Gl = G.astype(_LD)
    Al = work.A.astype(_LD) - (work.B.astype(_LD) @ Gl) @ work.C.astype(_LD)
    dA = (Acl - Al).astype(float)
    d_form = float(np.linalg.norm(dA))
    E_fact = UNIT_ROUNDOFF * float(np.linalg.norm(Acl))   # backward error of Schur / eig
    if _unresolved_point(lyap, Acl, dA):
        # an eigenvalue within its own perturbation bound of the axis: whether the loop is
        # stable is not known, let alone its cost (COMPleib AC2 at abscissa -2e-17: the
        # computed J is 1.3e-6 off while every other estimate says 1e-11; NN11 at gains of
        # 1e9: a mode at -8.7 with a condition number of 1e6 against a backward error 1e-5)
        return PointAccuracy(np.inf, 0.0, np.inf, False, "unresolved abscissa")
    fast = None
    if EXTENDED_PRECISION:
        fast = _double_residual_error(J, pt.P, pt.S, Acl, -dA, F1, F3)
        if not fast <= _FAST_FRACTION * rtol * abs(J):
            fast = None
    if fast is not None:
        err, how = fast, "residual (double)"
    elif n <= LD_MAX_N and EXTENDED_PRECISION:
        # the true residual of the computed Gramians, R = A_cl'P + P A_cl + W1 with the
        # loop and the weights formed in extended precision, covers to first order every
        # error of double precision: forming A_cl, factorising it, the triangular solves.
        # J - tr(P W3) = tr(R S): the first-order error, computed. Plus the rounding of
        # W3 = F3 F3' and of the sum tr(P W3), whose summands cancel near the boundary
        # (HE3 at abscissa -4e-7: all of the 1.5e-10 error)
        P, S = pt.P, pt.S
        F1l = work.C1.astype(_LD) - (work.D12.astype(_LD) @ Gl) @ work.C.astype(_LD)
        F3l = work.B1.astype(_LD) - (work.B.astype(_LD) @ Gl) @ work.D21.astype(_LD)
        Pl, Sl = P.astype(_LD), S.astype(_LD)
        J_ld = np.sum(Pl * (F3l @ F3l.T))
        corr = 2.0 * np.sum(Pl * (Al @ Sl).T) + np.sum((F1l.T @ F1l) * Sl)
        ld_floor = 2.0 * _product_rounding(Acl.T, P, S)
        err = abs(J - float(J_ld)) + 2.0 * abs(float(corr)) + ld_floor
        how = "residual"
    else:
        # no extended-precision residual (n > LD_MAX_N): double-precision estimates, plus
        # the first-order effect 2 ||dA|| ||P S||_2 of the rounding of A_cl
        if lyap.kind == "eigen":
            V, W, Ye, Ze = lyap.V, lyap.W, pt._Ye, pt.Ze
            Vh, Wh = V.conj().T, W.conj().T

            def Pm(x):
                return (Wh @ (Ye @ (W @ x))).real

            def Sm(x):
                return (V @ (Ze @ (Vh @ x))).real

            ps = _power_norm(lambda x: Pm(Sm(x)), lambda x: Sm(Pm(x)), n)
            err = _eigen_terms_error(lyap, F1, F3, E_fact)
            how = "eigen terms"
            if err > rtol * abs(J):
                # the worst-case sum over all n^2 modal pairs is inconclusive (the CRM,
                # n = 277: 2e-6 relative, where J agrees with the Schur path's to 2e-14):
                # the Gramians' estimate of the Schur path, on P and S formed densely
                err_g, _ = _gramians_error(pt, Acl, F1, F3, J, n, ps=ps,
                                           amplification=max(float(lyap.cond), 1.0))
                if err_g < err:
                    err, how = err_g, "gramians"
        else:
            err, ps = _gramians_error(pt, Acl, F1, F3, J, n)
            how = "gramians"
        err = err + 2.0 * d_form * ps
    floor = _zero_floor(work, G, float(lyap.radius))
    return _verdict(J, err, floor, rtol, how)


def _gramians_error(pt, Acl, F1, F3, J: float, n: int, *, amplification: float = 1.0,
                    ps: float | None = None) -> tuple[float, float]:
    """Double-precision error estimate of ``J`` from both Gramians, and ``||P S||_2``.

    The two formulas ``tr(P W3)`` and ``tr(S W1)`` (their difference, four times) and the
    first-order rounding of the Lyapunov residual and of ``tr(P W3)``, times
    ``amplification``: ``κ(V)`` for solves in modal coordinates ``V`` (both formulas share
    the transformation's rounding, so their difference does not show it; random plants
    with ``Dyu``: 3e-15 relative against the Schur path where the difference says 2.5e-15).
    ``ps``: ``||P S||_2`` where the caller has it.
    """
    P, S = pt.P, pt.S
    if ps is None:
        ps = _power_norm(lambda x: P @ (S @ x), lambda x: S @ (P @ x), n)
    W1, W3 = F1.T @ F1, F3 @ F3.T
    J_S = float(np.sum(S * W1))
    rnd = 2.0 * UNIT_ROUNDOFF * amplification * (
        float(np.sum((np.abs(Acl.T) @ np.abs(P)) * np.abs(S)))
        + 4.0 * float(np.sum(np.abs(P * W3))))
    return max(4.0 * abs(J - J_S), rnd), ps


def _unresolved_point(lyap, A: np.ndarray, dA: np.ndarray) -> bool:
    """:func:`_unresolved` for either factorisation of a cost point.

    ``A``: the factorised closed loop, ``dA``: the rounding of forming it. The backward
    error ``E = u ||A|| + ||dA||`` is taken in the coordinates the factorisation was
    computed in: a modal form of the diagonally balanced ``diag(1/d) A diag(d)`` has its
    eigenvalues' condition numbers there, and its error there (the regional aircraft's GLA
    model: ``||A|| = 2e11`` in its own coordinates, where ``u ||A||`` put a double real root at
    ``-44`` within its ``κ E`` of the axis at every other trial step). The eigen path has the
    eigenvectors: ``κ_a = ||v_a|| ||w_a||`` (``W = V^-1``) for free; the Schur path takes the
    complex Schur form only when some eigenvalue is in the zone. Where the first-order test
    says unresolved, :func:`robustly_stable` may still prove stability.
    """
    d = getattr(lyap, "scale", None)
    if d is not None:
        R = d[None, :] / d[:, None]      # (diag(1/d) M diag(d))_ij = M_ij d_j / d_i
        A, dA = A * R, dA * R
    E = UNIT_ROUNDOFF * float(np.linalg.norm(A)) + float(np.linalg.norm(dA))
    if lyap.abscissa >= -_UNRESOLVED * E:
        return True
    if lyap.kind == "eigen":
        lam = lyap.lam
        zone = max(_KAPPA_MARGIN * lyap.radius, 1e8 * E)
        near = lam.real >= -zone
        if not np.any(near):
            return False
        V, W = lyap.V[:, near], lyap.W[near]
        if d is not None:
            V, W = V / d[:, None], W * d[None, :]
        kap = np.linalg.norm(V, axis=0) * np.linalg.norm(W, axis=1)
        unresolved = bool(np.any(lam[near].real + kap * E >= 0.0))
    elif lyap.kind == "block":
        # the cluster block's coordinates are Schur vectors, not eigenvectors: the condition
        # numbers come from the real Schur form the block was built from
        unresolved, _ = _unresolved(_SchurView(lyap.schur_form[0], lyap), E)
    else:
        unresolved, _ = _unresolved(lyap, E)
    return unresolved and not robustly_stable(lyap, E)


#: :func:`robustly_stable` asks ``2 E ||X||_F`` below this (not 1: the residual of the
#: computed ``X``, ``~u ||A|| ||X||``, and the rounding of ``E`` itself)
_ROBUST_FRACTION = 0.25


def robustly_stable(lyap, E: float) -> bool:
    """Whether every matrix within ``E`` (2-norm) of the factorised ``A`` is Hurwitz (in the
    balanced coordinates of a modal form with a ``scale``).

    ``X`` solves ``A'X + XA + I = 0``; for ``||Δ|| <= E``,
    ``(A + Δ)'X + X(A + Δ) ⪯ (2 E ||X|| - 1) I``, so a positive definite ``X`` (a Cholesky
    factorisation) with ``2 E ||X||_F <= 1/4`` proves it (Lyapunov). This is what the
    first-order test ``Re λ + κ(λ) E < 0`` cannot say about a nearly defective cluster,
    whose eigenvalue condition numbers are huge while the cluster moves by ``~E^(1/k)``:
    the repeated aerodynamic lag roots of the regional aircraft's GLA model at ``-0.13``
    with ``κ E`` above it, which made every other trial step "unresolved" and stalled
    Newton at ``r = 0.8``.
    """
    if not (np.isfinite(E) and getattr(lyap, "is_stable", False)):
        return False
    n = lyap.lam.size if hasattr(lyap, "lam") else lyap.T.shape[0]
    d = getattr(lyap, "scale", None)
    try:
        if d is None:
            X = lyap.solve_observability(np.eye(n))
        else:  # in the balanced coordinates of E: X_b = D X D, A'X + XA + D^-2 = 0
            X = lyap.solve_observability(np.diag(1.0 / d**2))
            X = d[:, None] * X * d[None, :]
        if not np.all(np.isfinite(X)):
            return False
        np.linalg.cholesky(X)
    except (np.linalg.LinAlgError, ValueError):
        return False
    return bool(2.0 * E * float(np.linalg.norm(X)) <= _ROBUST_FRACTION)


class _SchurView:
    """The quasi-triangular ``T`` of a modal factorisation, with its abscissa and radius."""

    def __init__(self, T: np.ndarray, lyap):
        self.T, self.abscissa, self.radius = T, lyap.abscissa, lyap.radius


def _eigen_terms_error(lyap, F1, F3, E: float) -> float:
    """First-order rounding bound of the eigen-coordinate sum of ``J``.

    ``J = sum_ab N_ab M_ba / -(conj λa + λb)`` with ``N = (F1V)^H(F1V)``, ``M = (WF3)(WF3)^H``.

    Each column ``F1 v_a`` is perturbed by ``u ||F1|| ||v_a||``, each row ``w_a F3`` by
    ``u κ(V) ||w_a|| ||F3||`` (``W`` is an inverse) and each eigenvalue by ``E κ_a``
    (``κ_a = ||w_a|| ||v_a||``, ``E`` the backward error of ``A_cl``).
    """
    u = UNIT_ROUNDOFF
    V, W = lyap.V, lyap.W
    FV, WF = F1 @ V, W @ F3
    f = np.linalg.norm(FV, axis=0)                  # |F1 v_a|
    g = np.linalg.norm(WF, axis=1)                  # |w_a F3|
    vn = np.linalg.norm(V, axis=0)
    wn = np.linalg.norm(W, axis=1)
    kap = vn * wn
    df = u * float(np.linalg.norm(F1)) * vn
    dg = u * max(float(lyap.cond), 1.0) * float(np.linalg.norm(F3)) * wn
    c = np.abs(lyap.iLo)                            # 1 / |conj λa + λb|
    ff, gg = np.outer(f, f), np.outer(g, g)
    dff = np.outer(df, f) + np.outer(f, df)
    dgg = np.outer(dg, g) + np.outer(g, dg)
    dlam = E * (kap[:, None] + kap[None, :]) * c    # relative change of 1/(conj λa + λb)
    with np.errstate(over="ignore", invalid="ignore"):
        tot = np.sum(c * (dff * gg + ff * dgg + ff * gg * dlam))
    return float(tot) if np.isfinite(tot) else np.inf


# ---------------------------------------------------------------- high-accuracy evaluation
@dataclass(frozen=True)
class CostEvaluation:
    """A high-accuracy evaluation of ``J`` at one gain (see :func:`evaluate`).

    Attributes
    ----------
    J : float
        The value (``inf`` when the closed loop is not stable).
    abs_err : float
        Estimated absolute error: the change of the last refinement step (or, when the
        refinement did not converge, the largest change seen), plus the rounding floor
        of the extended-precision residuals.
    rel_err : float
        ``abs_err / J``; for ``J = 0``: ``0`` when the error is below the rounding level
        of the terms of ``J`` (a resolved zero), ``inf`` otherwise.
    trusted : bool
        ``abs_err <= rtol J + floor``.
    stable : bool
        Whether the closed loop is stable (by its real Schur form).
    steps : int
        Refinement steps done (0: the first corrected value was already accurate).
    converged : bool
        Whether the refinement corrections contracted below the tolerance.
    history : list of float
        The Lagrangian value after each step.
    balanced : bool
        Whether it was computed in the loop's balanced coordinates.
    how : str
        ``"refined"`` (extended-precision residuals) or ``"refined (double)"`` (the first
        step's residuals in double decided, far below the tolerance).
    eigenvalues : ndarray or None
        The closed-loop eigenvalues from the real Schur form this evaluation computed
        (``None`` where it computed none).
    """

    J: float
    abs_err: float
    rel_err: float
    trusted: bool
    stable: bool
    steps: int
    converged: bool
    history: list = field(default_factory=list)
    balanced: bool = False
    how: str = "refined"
    eigenvalues: np.ndarray | None = None

    def describe(self) -> str:
        """One line for messages."""
        if not self.stable:
            return "the closed loop is not stable"
        state = "trusted" if self.trusted else "NOT trusted"
        return (f"J = {self.J:.12g} with estimated relative error {self.rel_err:.2g} "
                f"({state}; {self.steps} refinement steps of the Gramians, residuals in "
                f"{'extended' if EXTENDED_PRECISION else 'double'} precision)")


#: Scale range of the closed-loop balancing above which :func:`evaluate` uses it.
_BALANCE_RANGE = 1e3

#: Relative stability margin ``-α/ρ`` below which :func:`evaluate` computes the
#: eigenvalue condition numbers to decide whether stability is resolved at all.
_KAPPA_MARGIN = 1e-4


def eigenvalue_conditions(T: np.ndarray, index) -> np.ndarray:
    """Condition numbers ``κ = ||x|| ||y|| / |y x|`` of diagonal entries of a triangular ``T``.

    ``T`` is a complex Schur form (upper triangular); for the entry ``k`` the right and
    left eigenvectors are back-substitutions of order ``k`` and ``n - k`` with
    ``x_k = y_k = 1`` (so ``y x = 1``): ``O(n^2)`` per eigenvalue. Unitary similarity
    leaves ``κ`` unchanged, so these are the condition numbers of the eigenvalues of the
    original matrix. ``inf`` for an exactly repeated defective eigenvalue.
    """
    n = T.shape[0]
    lam = np.diag(T)
    out = []
    for k in np.atleast_1d(index):
        x = np.zeros(n, complex)
        y = np.zeros(n, complex)
        x[k] = y[k] = 1.0
        try:
            with np.errstate(all="ignore"):
                if k > 0:
                    x[:k] = solve_triangular(T[:k, :k] - lam[k] * np.eye(k), -T[:k, k],
                                             check_finite=False)
                if k < n - 1:
                    y[k + 1:] = solve_triangular(T[k + 1:, k + 1:] - lam[k] * np.eye(n - k - 1),
                                                 -T[k, k + 1:], trans="T", check_finite=False)
                kap = float(np.linalg.norm(x) * np.linalg.norm(y))
        except np.linalg.LinAlgError:
            # an exactly repeated eigenvalue (COMPleib NN11 at G = 0): the back-substitution
            # divides by zero; the eigenvectors LAPACK chooses within the eigenspace give a
            # condition number that is finite for a semisimple one, huge for a Jordan block
            kap = _repeated_condition(T, k)
        out.append(kap if np.isfinite(kap) else np.inf)
    return np.asarray(out, dtype=float)


def _repeated_condition(T: np.ndarray, k: int) -> float:
    lam, ul, vr = eig(T, left=True, right=True)
    i = int(np.argmin(np.abs(lam - T[k, k])))
    u, v = ul[:, i], vr[:, i]
    d = abs(np.vdot(u, v))
    return float(np.linalg.norm(u) * np.linalg.norm(v) / d) if d > 0 else np.inf


def _unresolved(lyap, E: float) -> tuple[bool, bool]:
    """``(unresolved, near)``: some eigenvalue has ``Re λ + κ(λ) E >= 0``; some is near the axis.

    ``E`` is the size of the backward error of ``A_cl`` (its rounding and that of the
    eigenvalue computation), ``κ(λ)`` the condition number of the eigenvalue
    (:func:`eigenvalue_conditions`), computed for the eigenvalues within
    ``max(_KAPPA_MARGIN ρ, 1e8 E)`` of the axis (further out a condition number above
    ``1e8`` would be needed to cross it); ``near``: there is such an eigenvalue at all.
    """
    if lyap.abscissa >= -_UNRESOLVED * E:
        return True, True
    zone = max(_KAPPA_MARGIN * lyap.radius, 1e8 * E)
    if not np.any(np.diag(lyap.T) >= -zone):
        return False, False
    T, _ = rsf2csf(lyap.T, np.eye(lyap.T.shape[0]))
    lam = np.diag(T)
    idx = np.flatnonzero(lam.real >= -zone)
    kap = eigenvalue_conditions(T, idx)
    return bool(np.any(lam[idx].real + kap * E >= 0.0)), True


def _data_rounding(mA, dW1, dW3, P, S) -> float:
    """What the extended-precision rounding of forming ``A_cl``, ``W1`` and ``W3`` moves ``J``
    by: ``2 tr(P dA S) + tr(dW1 S) + tr(P dW3)`` (``mA``, ``dW1``, ``dW3``: their magnitudes)."""
    return (_sum_rounding(2.0 * mA * (P @ S).T) + _sum_rounding(dW1 * np.abs(S))
            + _sum_rounding(dW3 * np.abs(P)))


def _double_step(lyap, A64, dA, W1, W3, P, S, *, aW1, aW3, data: float
                 ) -> tuple[float, float] | None:
    """The first step of :func:`_evaluate`'s refinement with the residuals in double.

    ``R_P = (A + dA)'P + P(A + dA) + W1`` and ``R_S`` at BLAS speed (``dA``: the rounding of
    forming ``A_cl`` in double, from the extended-precision loop); the Lagrangian
    ``tr(P W3) + tr(R_P S)``, its first-order error ``e = tr(R_P dS)`` and the residuals'
    own rounding in double (statistical, as :func:`_product_rounding`), which the
    extended-precision residuals would not have. Returns ``(J_L, 2 |e| + rounding)``, or
    ``None`` when not finite. Where that error is far below the tolerance it decides (the
    extended products are most of a Newton run's final check at n = 277: 23 Schur forms).
    ``aW1``, ``aW3``: elementwise bounds of the summands of ``W1``, ``W3`` (their rounding).
    """
    XP = A64.T @ P + dA.T @ P
    XS = A64 @ S + dA @ S
    RP = symmetric_part(XP + XP.T + W1)
    RS = symmetric_part(XS + XS.T + W3)
    J_l = float(np.sum(P * W3) + np.sum(RP * S))
    if not np.isfinite(J_l):
        return None
    dS = lyap.solve_controllability(RS)
    e = abs(float(np.sum(RP * dS)))
    rnd = _double_rounding(A64.T, P, S, aW1 * S, aW3 * P, RP * S)
    err = 2.0 * e + rnd + data
    return (J_l, err) if np.isfinite(err) else None


def evaluate(problem, G_hat, *, rtol: float = TRUST_RTOL, max_steps: int = 6
             ) -> CostEvaluation:
    """``J`` of a physical gain by iteratively refined Lyapunov solves, with its accuracy.

    In the problem's own coordinates (no balancing): ``A_cl``, ``F1``, ``F3`` formed in
    extended precision from the double data; ``P`` and ``S`` from the real Schur form of
    ``A_cl`` in double. Then, with the residuals ``R_P = A_cl'P + P A_cl + W1`` and
    ``R_S = A_cl S + S A_cl' + W3`` in extended precision:

    * ``J = tr(P W3) + tr(R_P S_true)`` exactly, whatever the error of ``P``, so the
      Lagrangian ``J_L = tr(P W3) + tr(R_P S)`` is off by ``tr(R_P (S_true - S))``;
    * one refinement step of ``S``, ``dS = L*^-1(-R_S)`` (the double-precision Schur
      solve), gives that error to first order, ``e = tr(R_P dS)``, and the better value
      ``J_L + e``;
    * when ``|e|`` is above ``rtol J / 100`` both Gramians are refined
      (``P <- P + L^-1(-R_P)``, ``S <- S + dS``) and the step repeated, until ``|e|``
      is small enough or stops contracting (the loop is then too close to the
      boundary for this refinement; the value is reported untrusted).

    The value reported is the Lagrangian with the smallest error estimate ``2 |e|`` (plus
    the rounding floor of the residuals); ``|e|`` is its first-order error whichever way
    the refinement goes (near the boundary the double-precision solve can put ``dS``
    along ``-(S_true - S)``, and the refinement then diverges: COMPleib NN16 at
    abscissa ``-1e-12``).

    Parameters
    ----------
    problem : SOFProblem
    G_hat : (m, p) array_like
        Physical gain (on the admissible set: not checked here).
    rtol : float
        Relative tolerance of the ``trusted`` verdict.
    max_steps : int
        Refinement steps of both Gramians at most.

    Returns
    -------
    CostEvaluation

    Notes
    -----
    The loop is evaluated in its diagonally balanced coordinates when its scales differ by
    ``1e3`` or more (the regional aircraft at ``G = 0``: 1.1e-8 in its own coordinates,
    1e-15 balanced), and in the problem's coordinates when that is not trusted: balancing
    can also hurt (COMPleib NN11 at Newton's end: ``||A_cl||`` 9e10 balanced to 4e7, but the
    condition numbers of its slow eigenvalues from 2e2 to 2e8, their stability no longer
    resolved). The more accurate of the two is returned.
    """
    G = problem.transformed_gain(np.asarray(G_hat, dtype=float))
    first = _evaluate(problem, G, rtol=rtol, max_steps=max_steps, balance=True)
    if first.trusted or not first.balanced:
        return first
    second = _evaluate(problem, G, rtol=rtol, max_steps=max_steps, balance=False)
    if not second.stable and first.stable and not np.isfinite(first.J):
        return second  # resolved as unstable in the problem's coordinates
    if second.trusted or second.rel_err < first.rel_err:
        return second
    return first


def _evaluate(problem, G, *, rtol, max_steps, balance: bool) -> CostEvaluation:
    """:func:`evaluate` in one system of coordinates (``balance``: the loop's own balancing)."""
    L = {k: np.asarray(getattr(problem, k), dtype=_LD) for k in
         ("A", "B", "C", "B1", "C1", "D12", "D21")}
    Gl = G.astype(_LD)
    BGl = L["B"] @ Gl
    Acl = L["A"] - BGl @ L["C"]
    F1 = L["C1"] - (L["D12"] @ Gl) @ L["C"]
    F3 = L["B1"] - BGl @ L["D21"]
    A64 = problem.A - problem.B @ G @ problem.C   # as every double-precision path forms it
    F1d, F3d = F1.astype(float), F3.astype(float)  # (a long double beyond the double range)
    if not (np.all(np.isfinite(A64)) and np.all(np.isfinite(F1d)) and np.all(np.isfinite(F3d))):
        return CostEvaluation(np.inf, 0.0, 0.0, False, False, 0, True)
    # a diagonal power-of-2 balancing of this closed loop (exact, J is invariant): badly
    # scaled aeroelastic models lose digits in their own coordinates (the regional
    # aircraft at G = 0: 1.1e-8 unbalanced, 1e-15 balanced), while balancing the open-loop
    # A can ruin a closed loop whose B G C is large (COMPleib TF1)
    _, (sc, _) = matrix_balance(A64, permute=False, separate=True)
    # magnitudes summed in forming A_cl, F1 and F3 (their extended-precision rounding is
    # at most u_ld times these, elementwise)
    aG = np.abs(G)
    mA = np.abs(problem.A) + np.abs(problem.B) @ aG @ np.abs(problem.C)
    m1 = np.abs(problem.C1) + np.abs(problem.D12) @ aG @ np.abs(problem.C)
    m3 = np.abs(problem.B1) + np.abs(problem.B) @ aG @ np.abs(problem.D21)
    balanced = bool(balance and sc.max() / sc.min() >= _BALANCE_RANGE)
    if balanced:
        T, Ti = sc.astype(_LD), (1.0 / sc).astype(_LD)
        Acl = Ti[:, None] * Acl * T[None, :]
        F1, F3 = F1 * T[None, :], Ti[:, None] * F3
        F1d, F3d = F1d * sc[None, :], (1.0 / sc)[:, None] * F3d  # powers of 2: exact
        A64 = (1.0 / sc)[:, None] * A64 * sc[None, :]
        mA = (1.0 / sc)[:, None] * mA * sc[None, :]
        m1, m3 = m1 * sc[None, :], (1.0 / sc)[:, None] * m3
    lyap = SchurLyapunov(A64)
    if not lyap.is_stable:
        return CostEvaluation(np.inf, 0.0, 0.0, False, False, 0, True, [], balanced,
                              eigenvalues=lyap.eigenvalues)
    dA = (Acl - A64).astype(float)       # the rounding of forming A_cl in double
    E = UNIT_ROUNDOFF * float(np.linalg.norm(A64)) + float(np.linalg.norm(dA))
    unresolved, near = _unresolved(lyap, E)
    if unresolved and not robustly_stable(lyap, E):
        # an eigenvalue is within its own perturbation bound of the axis: stability itself
        # is not resolved, let alone the cost
        return CostEvaluation(np.nan, np.inf, np.inf, False, True, 0, False, [], balanced,
                              eigenvalues=lyap.eigenvalues)
    # the weights in double at BLAS speed (their extended-precision products cost n^2 q
    # non-BLAS operations: 20 Schur forms at n = 1000 with a full-rank state weight)
    W1d, W3d = F1d.T @ F1d, F3d @ F3d.T
    P = lyap.solve_observability(W1d)
    S = lyap.solve_controllability(W3d)
    absA = np.abs(A64)
    # the rounding dF1 <= u_ld m1 of F1 moves W1 = F1'F1 by 2|F1|'|dF1| + |dF1|'|dF1|:
    # second order where F1 vanishes (a zero cost, COMPleib AC1); the same for W3
    # (|F1|'m1 >= |F1|'|F1| also bounds the summands of W1d, for its rounding in double)
    aW1, aW3 = np.abs(F1d).T @ m1, np.abs(F3d) @ m3.T
    dW1 = 2.0 * aW1 + _U_LD * (m1.T @ m1)
    dW3 = 2.0 * aW3 + _U_LD * (m3 @ m3.T)
    floor0 = _zero_floor(problem, G, float(lyap.radius))
    # the double step decides only 100x below the tolerance: near the boundary, where the
    # extended refinement must be seen to contract because |e| can understate the error
    # (37x at COMPleib NN16, abscissa -5e-9), that factor still keeps the value inside it
    if EXTENDED_PRECISION:
        fast = _double_step(lyap, A64, dA, W1d, W3d, P, S, aW1=aW1, aW3=aW3,
                            data=_data_rounding(mA, dW1, dW3, P, S))
        if fast is not None and fast[1] <= _FAST_FRACTION * rtol * abs(fast[0]):
            J = max(fast[0], 0.0)
            acc = _verdict(J, fast[1], floor0, rtol, "refined (double)")
            return CostEvaluation(J, acc.abs_err, acc.rel_err, acc.trusted, True, 0, True,
                                  [fast[0]], balanced, acc.how, lyap.eigenvalues)
    W1, W3 = F1.T @ F1, F3 @ F3.T
    P, S = P.astype(_LD), S.astype(_LD)
    hist: list[float] = []
    errs: list[float] = []
    res: list[float] = []
    converged = contracted = False
    first_corr = np.inf
    for k in range(max_steps + 1):
        XP = Acl.T @ P
        XS = Acl @ S
        RP = symmetric_part(XP + XP.T + W1)          # A'P + PA + W1 (P symmetric: PA = (A'P)')
        RS = symmetric_part(XS + XS.T + W3)
        J_P = np.sum(P * W3)
        corr = np.sum(RP * S)
        J_l = float(J_P + corr)
        if not np.isfinite(J_l):
            break
        if k == 0:
            first_corr = abs(float(corr))
        dS = lyap.solve_controllability(RS.astype(float)).astype(_LD)
        e = abs(float(np.sum(RP * dS)))
        Pa, Sa = np.abs(P.astype(float)), np.abs(S.astype(float))
        # rounding of the extended-precision products and of the data themselves: J moves
        # by 2 tr(P dA S) + tr(dW1 S) + tr(P dW3) under the rounding dA, dW1, dW3 of
        # A_cl, W1, W3 (near the boundary this is the floor: COMPleib NN16 at margin 1e-11)
        rnd = (2.0 * _product_rounding(A64.T, P.astype(float), S.astype(float))
               + _data_rounding(mA, dW1, dW3, P.astype(float), S.astype(float)))
        if not EXTENDED_PRECISION:
            rnd = max(rnd, 2.0 * UNIT_ROUNDOFF * float(np.sum(np.abs(W1.astype(float)) * Sa)))
        # residuals relative to their own rounding floor: the contraction test
        r = float(np.linalg.norm(RP.astype(float)) / max(np.linalg.norm(absA.T @ Pa), 1e-300)
                  + np.linalg.norm(RS.astype(float)) / max(np.linalg.norm(absA @ Sa), 1e-300))
        hist.append(J_l)
        # |e| is the error of J_l to first order while the double-precision solve is a good
        # inverse (the refinement contracts); twice it for the second-order remainder
        errs.append(2.0 * e + rnd)
        res.append(r)
        if k > 0:
            contracted |= r <= 0.5 * res[-2] or r <= 64.0 * _U_LD
            if r > 0.5 * res[-2] and res[-2] > 64.0 * _U_LD:
                break  # the residuals grow: the solve is no inverse on this loop
        small = e <= 0.01 * rtol * abs(J_l) + floor0 + rnd
        # far from the boundary one step suffices; near it (an eigenvalue within
        # max(1e-4 rho, 1e8 E) of the axis) the refinement must be seen to contract
        if small and (not near or contracted):
            converged = True
            break
        if k == max_steps:
            break
        dP = lyap.solve_observability(RP.astype(float)).astype(_LD)
        P = symmetric_part(P + dP)
        S = symmetric_part(S + dS)
    if not hist:
        return CostEvaluation(np.inf, np.inf, np.inf, False, True, 0, False, hist, balanced,
                              eigenvalues=lyap.eigenvalues)
    if converged:
        i = len(hist) - 1
        J, err = max(hist[i], 0.0), errs[i]
    else:
        # a refinement that does not contract (COMPleib NN16 at abscissa -5e-9: the
        # residuals double at every step, and |e| understates the error of J_l 37-fold)
        # certifies nothing beyond the first-order correction of the plain Gramian
        i = 0
        J, err = max(hist[0], 0.0), max(2.0 * first_corr, *errs)
    acc = _verdict(J, err, floor0, rtol, "refined")
    return CostEvaluation(J, acc.abs_err, acc.rel_err, acc.trusted, True, len(hist) - 1,
                          converged, hist, balanced, eigenvalues=lyap.eigenvalues)
