"""The convex step of the iterative LMI solved exactly by Riccati elimination of ``P``.

Derivation (general H2 form, transformed gain ``G``, ``A_cl = A - B G C``, weights
``Qxx = C1'C1``, ``N = Qxu = C1'D12``, ``R = Quu = D12'D12 > 0``, ``S = B R^-1 B'``)
-------------------------------------------------------------------------------------
Completing the square in ``G`` gives, for every symmetric ``P``,

    A_cl'P + P A_cl + W1(G) = A'P + PA + Qxx - (PB + N) R^-1 (PB + N)' + Ψ' R^-1 Ψ,
    Ψ = B'P + N' - R G C,   W1(G) = Qxx - N G C - C'G'N' + C'G' R G C.

The only non-convex term is ``-(PB + N) R^-1 (PB + N)'`` (concave in ``P``). Its tangent
at a linearisation point ``X`` majorises it with the gap ``(P - X) S (P - X)``; after a
Schur complement of the ``-R`` block the phase-2 LMI of the iterative LMI at ``X`` is

    [[Φ_X(P), Ψ'], [Ψ, -R]] <= -ε diag(I, 0)
      <=>   A_cl'P + P A_cl + W1(G) + (P - X) S (P - X) + ε I <= 0.          (1)

The cross weight ``N`` has disappeared: it only enters through ``W1(G)``. The Dyu
feedthrough is outside this derivation: ``G`` is the transformed gain, affine in the
free parameters whenever the structure allows it (otherwise the method reports the
problem unsupported). With ``D = P - X`` and ``Q_X(G) = A_cl'X + X A_cl + W1(G) + ε I``,
(1) is the Riccati inequality ``A_cl'D + D A_cl + D S D + Q_X <= 0``. For ``A_cl``
Hurwitz it is feasible iff the Riccati *equation*

    A_cl'D + D A_cl + D S D + Q_X(G) = 0                                     (2)

has a stabilising solution ``D-`` (``A_cl + S D-`` Hurwitz), and every feasible ``D``
satisfies ``D >= D-`` (comparison theorem for the maximal solution of the
sign-flipped equation ``A'Y + YA - YSY - Q_X = 0``, ``Y = -D``; Lancaster & Rodman,
*Algebraic Riccati Equations*, 1995). ``P- = X + D-`` is positive definite because
``A_cl'P- + P- A_cl = -(W1 + D-SD- + εI) < 0`` with ``A_cl`` Hurwitz. Hence, when the
noise does not enter the measurement (``D21 = 0``, so ``W3 = B1 B1'`` does not
depend on ``G``), the SDP ``min_{P,G} tr(W3 P)`` s.t. (1) equals

    min_θ  φ_X(θ) = tr(W3 P-(G(θ))),

a smooth **convex** function of the free gain parameters ``θ`` (the partial minimum
over ``P`` of a jointly convex problem; ``G`` is affine in ``θ``). Its derivatives,
with ``Ã = A_cl + S D-``, ``E = R G C - N' - B'P-`` and ``Ã L + L Ã' + W3 = 0``:

* gradient ``∇_G φ = 2 E L C'`` (Newton's gradient formula with ``P`` replaced by
  ``P-`` and the Lyapunov operator by that of the Riccati closed loop ``Ã``);
* Hessian ``H[Δi, Δj] = 2<Δi, R Δj C L C'> - 2<Δj, B'Pi L C'> - 2<Δi, B'Pj L C'>
  + 2 tr(L Pi S Pj)`` with ``Ã'Pi + Pi Ã + C'Δi'E + E'Δi C = 0``.

``D-`` is computed by Newton–Kleinman on (2): ``Ã_j'D_{j+1} + D_{j+1}Ã_j = D_j S D_j -
Q_X`` with ``Ã_j = A_cl + S D_j`` (one real Schur form and one ``trsyl`` per
iteration, :func:`~lmi_sof.lyapunov.closed_loop_factorization`: Schur, or
eigen-coordinates for well-conditioned large ``Ã``), warm-started from the last
solution; the residual of iterate ``j+1`` is exactly ``(D_{j+1} - D_j) S (D_{j+1} -
D_j)``. The iteration stays stabilising and converges iff ``D-`` exists, so a
failure (``Ã_j`` not Hurwitz, no convergence, ``P-`` not positive definite) is the
infeasibility test of ``G``: ``φ = +inf`` there.

Each convex step is minimised by a damped Newton method on ``φ_X`` (backtracking
on ``φ``, eigenvalue floor on the Hessian), ``O(k n^3)`` per inner iteration with
``k`` free parameters instead of an SDP in ``n(n+1)/2 + k`` variables.

Proximal family (splitting ``T = τ R``, ``τ >= 1``)
---------------------------------------------------
The completion of the square above splits the bilinear term with ``R``; any ``T ⪰ R``
does as well: with ``M = PB + N`` and ``K = G C``,

    A_cl'P + P A_cl + W1(G) = A'P + PA + Qxx + (M' - TK)'T^-1(M' - TK)
                              - M T^-1 M' + K'(R - T)K,

and both ``-M T^-1 M'`` (concave in ``P``) and ``K'(R - T)K`` (concave in ``K``) are
replaced by their tangents, at ``X`` and at a centre gain ``G_c``. The step becomes

    A_cl'P + P A_cl + W1(G) + (P - X) B T^-1 B'(P - X)
                            + C'(G - G_c)'(T - R)(G - G_c)C + ε I <= 0,          (3)

again jointly convex, again a majorant of the true inequality, tight at
``(G_c, P(G_c))`` when ``X = P(G_c)``. For fixed ``G`` it is the Riccati inequality of
(2) with ``S -> S / τ`` and ``Q_X -> Q_X + (τ - 1) C'(G - G_c)'R(G - G_c)C``, so the same
elimination applies; in the derivatives ``E -> E + (τ - 1) R (G - G_c) C``, the
``R``-term of the Hessian is multiplied by ``τ`` and the ``S``-term divided by it.
``τ = 1`` is the classical step; a larger ``τ`` trades the linearisation gap (which
also bounds the step's domain: the minimiser of the classical step sits on that
boundary on the CRM model far from the optimum) for a proximal term on the gain;
``τ -> ∞`` is a proximal-gradient step. Unlike the proximal term ``ρ/2 ||G - G_k||²``
added to the objective by Tran Dinh, Gumussoy, Michiels and Diehl (IEEE TAC 2012), this
one sits inside the inequality and comes out of the splitting itself: its weight is
``(τ - 1) R`` on ``K = G C`` and its effect on the bound is through the closed-loop
covariance (``tr(W3 P)``), so it is invariant to the units of the gain. The choice of ``τ`` is in
:mod:`~lmi_sof.solvers.lmi.splitting`. The SDP form of (3) is the oracle of the tests.

``D21 != 0`` makes ``W3`` depend on ``G`` and ``tr(W3(G) P-(G))`` is not convex as it
stands; :mod:`~lmi_sof.solvers.lmi.fractional_step` eliminates ``P`` from the SDP
path's convex tangent bound instead (this class refuses such data).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgError, cho_factor

from ...lyapunov import ModalLyapunov, SchurLyapunov, closed_loop_factorization
from .lmi_blocks import ScaledData

__all__ = ["RiccatiConvexStep", "StepPoint", "StepSolution", "Linearisation", "riccati_reason"]

#: Newton–Kleinman stops when the residual ``||(D_{j+1} - D_j) S (D_{j+1} - D_j)||`` is
#: below this, relative to ``||Q_X|| + ||A_cl|| ||X||`` (rounding level of (2)).
NK_RTOL = 1e-14
NK_MAXIT = 60
#: A chord correction must shrink the Riccati residual by this factor, otherwise the
#: factorisation is renewed at the current iterate.
CHORD_CONTRACTION = 8.0
#: Chord corrections after convergence, while they halve the residual (its rounding floor).
NK_POLISH = 3
#: The factorisation of ``A_cl + S D_j`` made by Newton–Kleinman stands for that of
#: ``Ã = A_cl + S D-`` in the derivatives when ``||S (D- - D_j)||_1`` is at most this,
#: relative to ``||A_cl||_1``: the gradient and Hessian are then off by that much, which
#: the inner Newton method absorbs (its iterates are exact feasible points; the error
#: vanishes with the step length, so its fixed point is exact).
FACTOR_REUSE_RTOL = 1e-6
#: After an automatic factorisation fell back to the Schur form, the next ones skip the
#: eigen attempt this many times (its eigendecomposition was wasted work).
AUTO_SKIP = 8
#: Newton–Kleinman makes one dense solve per factorisation: the real Schur form is the
#: cheaper one there (~30 % at n = 277); the factorisation kept for the gradient and the
#: ``k`` Hessian solves may use eigen-coordinates (``closed_loop_factorization``).
NK_PATH = "schur"


def riccati_reason(sd: ScaledData) -> str | None:
    """Why the Riccati elimination does not apply to ``sd`` (``None`` if it does)."""
    if sd.has_d21:
        return ("D21 != 0: the noise enters the measurement, W3(G) = B_cl B_cl' depends on "
                "the gain and tr(W3(G) P(G)) is not a convex function of the gain; the "
                "convex step is solved as an SDP (tangent bound on P^-1)")
    return None


@dataclass
class StepPoint:
    """``φ_X`` and what it needs at one parameter vector ``θ`` (scaled coordinates)."""

    theta: np.ndarray
    G: np.ndarray
    feasible: bool
    phi: float
    D: np.ndarray | None = None
    P: np.ndarray | None = None
    lyap: SchurLyapunov | ModalLyapunov | None = None  # factorisation of Ã = A_cl + S D-
    nk_iterations: int = 0
    _grad: np.ndarray | None = None
    _parts: tuple | None = None
    _L: np.ndarray | None = None
    _E: np.ndarray | None = None


@dataclass
class Linearisation:
    """The Lyapunov data of one gain (:meth:`RiccatiConvexStep.linearisation`), scaled units."""

    G: np.ndarray
    X: np.ndarray
    P_L: np.ndarray
    J: float
    abscissa: float
    factor: object


@dataclass
class StepSolution:
    """Outcome of one convex step: the minimiser, its certificate and how it was reached."""

    point: StepPoint
    inner_iterations: int
    evaluations: int
    converged: bool
    decrement: float
    message: str
    expired: bool = False
    tau: float = 1.0
    #: line-search trials outside the step's domain (the minimiser is near its boundary)
    infeasible_trials: int = 0
    #: Newton decrement at the step's start (the predicted decrease of the convex step)
    start_decrement: float = np.nan
    #: the Hessian parts ``(A, cross, B)`` at ``τ = 1`` used at the step's start
    parts: tuple | None = None


class RiccatiConvexStep:
    """``φ_X(θ) = tr(W3 P-(θ))`` at a linearisation point ``X`` (see the module docstring).

    Parameters
    ----------
    sd : ScaledData
        The scaled problem (``D21 = 0``).
    eps : float
        Strictness margin ``ε`` of (1), absolute in the scaled coordinates (the SDP's
        form of the margin, ``ε I``).
    shift : float
        Decay-rate margin ``σ``: ``A`` is replaced by ``A + σ I`` in (1), i.e. the margin
        ``2σ P`` instead of ``ε I``. A margin proportional to ``P`` itself keeps the
        certificate strict (``-(A_cl'P + P A_cl + W1) >= 2σ P``) in every direction in
        which ``P`` lives, where ``ε I`` would inflate the bound by ``ε tr(W3 Y)``, large
        for lightly damped models.
    """

    #: whether the class handles noise in the measurement (the fractional subclass does)
    _handles_d21 = False

    def __init__(self, sd: ScaledData, *, eps: float = 0.0, shift: float = 0.0):
        if sd.has_d21 and not self._handles_d21:
            raise ValueError(riccati_reason(sd))
        self.sd = sd
        self.eps = float(eps)
        self.shift = float(shift)
        self.path = "auto"
        S = sd.B @ sd.Rinv @ sd.B.T
        self.S_R = 0.5 * (S + S.T)
        self.S = self.S_R
        self.tau = 1.0
        self.center: np.ndarray | None = None
        self.W3 = sd.B1 @ sd.B1.T
        self.dirs = sd.Mmap.T.reshape(sd.k, sd.m, sd.p)
        self.X: np.ndarray | None = None
        #: ``(G, factorisation of A_cl + σI)`` of the last :meth:`linearisation`
        self._lin_factor: tuple | None = None
        #: kind of the last automatic factorisation, and how many to skip the eigen try
        self._auto_kind: str | None = None
        self._auto_skip = 0
        self.nschur = 0
        self.nsolve = 0
        self.nevals = 0

    # ------------------------------------------------------------------ basics
    def set_point(self, X: np.ndarray, *, center: np.ndarray | None = None,
                  tau: float = 1.0) -> None:
        """Linearise at ``X`` (scaled, symmetric), with the splitting ``T = τ R``.

        ``τ > 1`` needs ``center``, the scaled gain ``G_c`` of the proximal term
        ``(τ - 1) C'(G - G_c)'R(G - G_c)C`` (module docstring, "Proximal family");
        ``τ = 1`` is the plain linearised Riccati step.
        """
        if not tau >= 1.0:
            raise ValueError(f"the splitting factor tau must be >= 1, got {tau!r}")
        if tau > 1.0 and center is None:
            raise ValueError("tau > 1 needs the centre gain of the proximal term")
        self.X = 0.5 * (X + X.T)
        self.center = None if center is None else np.asarray(center, dtype=float)
        self._set_tau(tau)

    def _set_tau(self, tau: float) -> None:
        """Change ``τ`` keeping ``X`` and the centre (before the first step of a solve)."""
        self.tau = float(tau)
        self.S = self.S_R / self.tau

    def _prox_gap(self, G: np.ndarray) -> np.ndarray | None:
        """``(τ - 1) R (G - G_c) C`` (the proximal term's share of ``E``), None if τ = 1."""
        if self.center is None:
            return None
        sd = self.sd
        return (self.tau - 1.0) * (sd.Quu @ (G - self.center) @ sd.C)

    def closed_loop(self, G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A_cl + σ I, W1)`` of a scaled gain."""
        sd = self.sd
        Acl = sd.A - sd.B @ G @ sd.C
        if self.shift:
            Acl = Acl + self.shift * np.eye(sd.n)
        NGC = sd.Qxu @ G @ sd.C
        W1 = sd.Qxx - NGC - NGC.T + sd.C.T @ G.T @ sd.Quu @ G @ sd.C
        return Acl, 0.5 * (W1 + W1.T)

    def linearisation(self, G: np.ndarray) -> Linearisation | None:
        """``P_σ(G)`` and what one factorisation of ``A_cl + σI`` gives besides (None: unstable).

        ``X = P_σ(G)`` solves ``A_σ'X + X A_σ + W1 + εI = 0`` (the tightest point at which
        ``G`` is feasible for the step); the same factorisation gives the Lyapunov matrix
        ``P_L`` of the unshifted loop (``P_L = P_0 - 2σ L_σ^-1(P_0) + O((2σ ||L_σ^-1||)^2)``,
        ``P_0 = L_σ^-1(W1)``), hence ``J``, the spectral abscissa and a stability witness,
        and it starts Newton–Kleinman at this gain (kept in :attr:`_lin_factor`).
        """
        Acl, W1 = self.closed_loop(G)
        lyap = self._schur(Acl)
        if not lyap.is_stable:
            return None
        n = self.sd.n
        X = lyap.solve_observability(W1 + self.eps * np.eye(n)) if self.eps else \
            lyap.solve_observability(W1)
        P0 = X if not self.eps else lyap.solve_observability(W1)
        self.nsolve += 1 + bool(self.eps)
        PL = P0
        if self.shift:
            PL = P0 - 2.0 * self.shift * lyap.solve_observability(P0)
            self.nsolve += 1
        PL = 0.5 * (PL + PL.T)
        self._lin_factor = (np.array(G, dtype=float, copy=True), lyap)
        return Linearisation(G=G, X=0.5 * (X + X.T), P_L=PL, J=float(np.sum(PL * self._W3_of(G))),
                             abscissa=float(lyap.abscissa - self.shift), factor=lyap)

    def use(self, lin: Linearisation | None) -> None:
        """Start Newton–Kleinman from ``lin``'s factorisation again (a linearisation revisited)."""
        self._lin_factor = None if lin is None else (np.array(lin.G, dtype=float), lin.factor)

    def witness(self, lin: Linearisation) -> np.ndarray:
        """``Y`` with ``A_σ'Y + Y A_σ + I = 0``: ``Y > 0``, ``-(A_cl'Y + Y A_cl) = I + 2σY > 0``."""
        self.nsolve += 1
        Y = lin.factor.solve_observability(np.eye(self.sd.n))
        return 0.5 * (Y + Y.T)

    def _W3_of(self, G: np.ndarray) -> np.ndarray:
        """``B_cl B_cl'`` (``B_cl = B1 - B G D21``; ``W3`` itself when ``D21 = 0``)."""
        if not self.sd.has_d21:
            return self.W3
        Bcl = self.sd.B1 - self.sd.B @ G @ self.sd.D21
        return Bcl @ Bcl.T

    def _schur(self, M: np.ndarray, path: str | None = None
               ) -> SchurLyapunov | ModalLyapunov:
        self.nschur += 1
        path = path or self.path
        if path == "auto" and self._auto_kind == "schur" and self._auto_skip > 0:
            # the last automatic choice fell back to the Schur form (eigenvectors too
            # ill-conditioned): nearby matrices do too, skip the eigen attempt a while
            self._auto_skip -= 1
            return closed_loop_factorization(M, path="schur")
        # the step solves even at rounding-level axis modes (the CRM's Ã), where a modal
        # form would keep only the spectrum
        fac = closed_loop_factorization(M, path=path, solves=True)
        if path == "auto":
            self._auto_kind = fac.kind
            self._auto_skip = AUTO_SKIP if fac.kind == "schur" else 0
        return fac

    def riccati(self, G: np.ndarray, D0: np.ndarray | None = None
                ) -> tuple[np.ndarray | None, SchurLyapunov | None, int]:
        """Stabilising solution ``D-`` of (2) by Newton–Kleinman (``None`` if there is none).

        ``D0``: warm start, or a list of them tried in turn (one is used only if
        ``A_cl + S D0`` is Hurwitz; ``D = 0`` last).
        Returns ``(D, schur_of_Ã, iterations)``; the Schur form is that of ``A_cl + S D-``.
        """
        Acl, W1 = self.closed_loop(G)
        X = self.X
        QX = Acl.T @ X + X @ Acl + W1 + self.eps * np.eye(self.sd.n)
        if self.center is not None:
            dK = (G - self.center) @ self.sd.C
            QX = QX + (self.tau - 1.0) * (dK.T @ self.sd.Quu @ dK)
        QX = 0.5 * (QX + QX.T)
        scale = np.linalg.norm(QX, 1) + np.linalg.norm(Acl, 1) * np.linalg.norm(X, 1) + 1e-300
        D = None
        lyap = None
        starts = [] if D0 is None else D0 if isinstance(D0, (list, tuple)) else [D0]
        for cand in starts:
            if cand is None or not np.all(np.isfinite(cand)):
                continue  # a first-order prediction from a near-singular solve
            lyap = self._schur(Acl + self.S @ cand, NK_PATH)
            if lyap.is_stable:
                D = cand
                break
        if D is None:
            D = np.zeros_like(X)
            cached = self._lin_factor
            if cached is not None and np.array_equal(cached[0], G):
                # the factorisation of A_cl + σI made for the linearisation point at this
                # gain (linearisation): Newton–Kleinman from D = 0 needs exactly that one
                lyap = cached[1]
            else:
                lyap = self._schur(Acl, NK_PATH)
            if not lyap.is_stable:
                return None, None, 0
        # Newton–Kleinman with a frozen factorisation (chord iterations): the correction
        # Δ of D solves Ã0'Δ + ΔÃ0 + R(D) = 0 with the factorisation Ã0 = A_cl + S D0 of
        # the warm start, R(D) = A_cl'D + D A_cl + D S D + Q_X the Riccati residual. From
        # a first-order prediction D0 the error is second order and the chord contracts
        # it by ~||S (D0 - D-)||; when a correction does not shrink the residual by
        # CHORD_CONTRACTION the factorisation is renewed at the current D (a Newton step).
        # Convergence is tested on the residual itself, so the answer solves (2) to
        # rounding whichever way it was reached.
        Bm, Rt = self.sd.B, self.sd.Rinv / self.tau  # S = B (τR)^-1 B'

        def residual(D):
            AD = Acl.T @ D
            DB = D @ Bm
            R = AD + AD.T + DB @ Rt @ DB.T + QX
            return 0.5 * (R + R.T)

        R = residual(D)
        r = np.linalg.norm(R, 1)
        factor_D = D
        polish = 0
        for it in range(1, NK_MAXIT + 1):
            if not np.isfinite(r):
                return None, None, it
            if r <= NK_RTOL * scale:
                # converged; a chord correction costs one solve: go on to the rounding
                # floor of the residual (a certificate's margin can be that small in
                # directions the weights do not see)
                if polish >= NK_POLISH:
                    break
                Dn = D + lyap.solve_observability(R)
                self.nsolve += 1
                Rn = residual(Dn)
                rn = np.linalg.norm(Rn, 1)
                polish += 1
                if not (np.isfinite(rn) and rn < 0.5 * r):
                    break
                D, R, r = Dn, Rn, rn
                continue
            Dn = D + lyap.solve_observability(R)
            self.nsolve += 1
            Rn = residual(Dn)
            rn = np.linalg.norm(Rn, 1)
            if not (np.all(np.isfinite(Dn)) and np.isfinite(rn)):
                return None, None, it
            if rn > r / CHORD_CONTRACTION and factor_D is not D:
                # the frozen factorisation no longer contracts: renew it (Newton step)
                lyap = self._schur(Acl + self.S @ D, NK_PATH)
                factor_D = D
                if not lyap.is_stable:
                    return None, None, it
                continue
            if rn > r / CHORD_CONTRACTION:
                # a Newton step from a fresh factorisation that does not contract either
                lyap = self._schur(Acl + self.S @ Dn, NK_PATH)
                factor_D = Dn
                if not lyap.is_stable:
                    return None, None, it
            D, R, r = Dn, Rn, rn
        else:
            return None, None, NK_MAXIT
        # the factorisation made on the way (of A_cl + S D_j, D_j within the chord's
        # distance of D-) serves the derivatives when S (D- - D_j) is small against Ã
        # (_factor renews it otherwise); a rejected trial pays for nothing more
        gap = np.linalg.norm(self.S @ (D - factor_D), 1)
        # ... and when the derivatives would use the Schur form anyway (where the eigen
        # coordinates are well conditioned their k Hessian solves are much cheaper)
        keep = (gap <= FACTOR_REUSE_RTOL * np.linalg.norm(Acl, 1)
                and (self._auto_kind == "schur" or lyap.kind != "schur"))
        return D, (lyap if keep else None), it

    def evaluate(self, theta: np.ndarray, D0: np.ndarray | None = None) -> StepPoint:
        """``φ_X`` at ``θ`` (``inf`` outside the feasible set)."""
        # a trial outside the domain may overflow in Newton–Kleinman before it is detected:
        # that is the infeasibility answer, not a warning for the user (nor an error
        # under ``python -W error``)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return self._evaluate(theta, D0)

    def _evaluate(self, theta: np.ndarray, D0) -> StepPoint:
        self.nevals += 1
        theta = np.asarray(theta, dtype=float)
        G = self.sd.gain_of(theta)
        if not np.all(np.isfinite(G)):
            return StepPoint(theta, G, False, np.inf)
        D, lyap, it = self.riccati(G, D0)
        if D is None:
            return StepPoint(theta, G, False, np.inf, nk_iterations=it)
        P = self.X + D
        P = 0.5 * (P + P.T)
        try:
            # domain test (P- > 0 <=> A_cl Hurwitz); the floor keeps a P that is only
            # semidefinite by rounding (unobservable modes) inside, the certificate check
            # of an accepted step is strict
            cho_factor(P + 1e-13 * abs(np.trace(P)) / self.sd.n * np.eye(self.sd.n))
        except LinAlgError:  # P- not positive definite: A_cl not Hurwitz
            return StepPoint(theta, G, False, np.inf, nk_iterations=it)
        phi = float(np.sum(self.W3 * P))
        return StepPoint(theta, G, True, phi, D=D, P=P, lyap=lyap, nk_iterations=it)

    # ------------------------------------------------------------ derivatives
    def _factor(self, pt: StepPoint):
        """The factorisation of ``Ã = A_cl + S D-`` at ``pt`` (made on first use)."""
        if pt.lyap is None:
            Acl, _ = self.closed_loop(pt.G)
            pt.lyap = self._schur(Acl + self.S @ pt.D)
        return pt.lyap

    def _weight(self, pt: StepPoint) -> np.ndarray:
        """The weight ``W`` of ``tr(W P)`` whose sensitivity the adjoint solve gives."""
        return self.W3

    def _adjoint(self, pt: StepPoint) -> tuple[np.ndarray, np.ndarray]:
        self._factor(pt)
        if pt._L is None:
            sd = self.sd
            pt._L = pt.lyap.solve_controllability(self._weight(pt))
            self.nsolve += 1
            pt._E = sd.Quu @ pt.G @ sd.C - sd.Qxu.T - sd.B.T @ pt.P
            prox = self._prox_gap(pt.G)
            if prox is not None:
                pt._E = pt._E + prox
        return pt._L, pt._E

    def grad(self, pt: StepPoint) -> np.ndarray:
        """``∇_θ φ_X`` (one Lyapunov solve on the Schur form of ``Ã``)."""
        if pt._grad is None:
            L, E = self._adjoint(pt)
            gG = 2.0 * E @ L @ self.sd.C.T
            pt._grad = self.sd.Mmap.T @ gG.ravel()
        return pt._grad

    def _B_dP(self, pt: StepPoint, E: np.ndarray) -> np.ndarray:
        """``B'P_i`` (k, m, n) for every free direction: ``Ã'P_i + P_i Ã + C'Δi'E + E'Δi C = 0``.

        The right-hand sides have rank ``<= 2 min(m, p)``: in eigen-coordinates each
        direction costs ``O(m n^2)`` instead of a dense ``O(n^3)`` solve.
        """
        sd, lyap, k = self.sd, self._factor(pt), self.sd.k
        V = np.empty((k, sd.m, sd.n))
        # coordinates A~ = V D W of any factorisation kind (lyapunov.py)
        Vv, Wv = lyap.V, lyap.W
        CV, EV, BW = sd.C @ Vv, E @ Vv, (Wv @ sd.B).conj().T
        for i in range(k):
            R1 = CV.conj().T @ self.dirs[i].T @ EV
            Y = lyap.solve_observability_coords(R1 + R1.conj().T, hermitian=True)
            V[i] = (BW @ Y @ Wv).real
        self.nsolve += k
        return V

    def _dD(self, pt: StepPoint, step: np.ndarray) -> np.ndarray:
        """Derivative of ``D-`` along ``step`` (one Lyapunov solve on ``Ã``)."""
        sd = self.sd
        _, E = self._adjoint(pt)
        Dl = (sd.Mmap @ step).reshape(sd.m, sd.p)
        R1 = sd.C.T @ Dl.T @ E
        self.nsolve += 1
        return pt.lyap.solve_observability(R1 + R1.T)

    def hess(self, pt: StepPoint) -> np.ndarray:
        """Hessian of ``φ_X`` in ``θ`` (``k`` low-rank Lyapunov solves on ``Ã``)."""
        sd = self.sd
        L, E = self._adjoint(pt)
        k = sd.k
        V = self._B_dP(pt, E)
        CLC = sd.C @ L @ sd.C.T
        Jg = sd.Mmap.T  # rows: vec(Δ_i)
        VL = V @ L  # (k, m, n)
        M = VL @ sd.C.T  # B'Pi L C', (k, m, p)
        Xc = Jg @ M.reshape(k, -1).T  # Xc[j, i] = <Δj, B'Pi L C'>
        # the parts at τ = 1 (R-term, cross term, S-term), kept for choose_tau in minimise
        pt._parts = (2.0 * Jg @ np.kron(sd.Quu, CLC) @ Jg.T, -2.0 * (Xc + Xc.T),
                     2.0 * np.einsum("ab,jbl,ial->ij", sd.Rinv, VL, V))
        return self._assemble(pt._parts)

    def _tau_moves_solution(self, pt: StepPoint, old: float) -> bool:
        """Whether ``pt.D`` no longer solves (2) to Newton–Kleinman's tolerance after ``τ``
        changed from ``old``.

        At ``θ0 = G_c`` the proximal term vanishes and the residual of (2) changes by
        ``D S_R D (1/τ - 1/old)`` alone: at a tight start ``D`` is at rounding level (its
        size is that of the Lyapunov solve's rounding amplified by the conditioning) and
        this change is far below the tolerance, so ``pt`` stands.
        """
        sd = self.sd
        if self.center is None or not np.array_equal(pt.G, self.center):
            return True
        DB = pt.D @ sd.B
        change = np.linalg.norm(DB @ sd.Rinv @ DB.T, 1) * abs(1.0 / self.tau - 1.0 / old)
        Acl, _ = self.closed_loop(pt.G)
        return bool(change > NK_RTOL * np.linalg.norm(Acl, 1) * np.linalg.norm(self.X, 1))

    def _assemble(self, parts) -> np.ndarray:
        """The Hessian ``τ A + cross + B / τ`` from its parts at ``τ = 1``."""
        A, cross, B = parts
        H = self.tau * A + cross + B / self.tau
        return 0.5 * (H + H.T)

    # ------------------------------------------------------------ minimiser
    def minimise(self, theta0: np.ndarray, *, D0: np.ndarray | None = None,
                 rtol: float = 1e-13, maxit: int = 100, expired=None,
                 choose_tau=None, forcing: float = 0.0, freeze_hessian: bool = False,
                 parts: tuple | None = None) -> StepSolution:
        """Damped Newton on ``φ_X`` from a feasible ``θ0``.

        Stops when the Newton decrement ``g'H^-1 g / 2`` is below ``rtol |φ|`` (relative,
        scale-invariant) or no step lowers ``φ``; ``expired()`` is checked before every
        evaluation (the time limit is honoured inside a step).

        ``forcing = η > 0`` makes the solve inexact: it also stops, after at least one
        Newton step, once the decrement is at most ``η`` times the decrement at the start
        (the convex step's predicted decrease). Every iterate of the inner method is a
        feasible point of the step with its own ``P-`` (a certificate), and ``φ`` has
        decreased by an Armijo fraction of a Newton step, so the bound of an inexact step
        is still at most the bound at its start.

        ``freeze_hessian``: the Hessian of the first inner iteration is kept for the
        others (a chord / modified Newton method: ``k`` Lyapunov solves once per step
        instead of once per iteration; renewed once if its direction fails). ``parts``:
        the Hessian parts ``(A, cross, B)`` to use at the first iteration instead of
        computing them (those of the last step, near convergence where they change
        slowly); the step is still a descent method on the exact ``φ``.

        ``choose_tau(parts) -> τ``: choose the splitting from the Hessian parts at ``θ0``
        before the first Newton step. At ``θ0 = G_c`` with ``X = P(G_c)`` (``D- = 0``)
        ``φ_X`` and its gradient do not depend on ``τ``, only the Hessian does
        (``τ A + cross + B / τ``), so the choice costs nothing.
        """
        pt = self.evaluate(theta0, D0)
        nev = 1
        blocked = 0

        dec0 = [np.nan, None]

        def out(pt, it, conv, dec, msg, **kw):
            return StepSolution(pt, it, nev, conv, dec, msg, tau=self.tau,
                                infeasible_trials=blocked, start_decrement=dec0[0],
                                parts=dec0[1], **kw)

        if not pt.feasible:
            return out(pt, 0, False, np.inf, "start point infeasible for the step")
        dec = np.inf
        t_last = 1.0
        frozen = None  # (H, its eigendecomposition) kept across inner iterations
        renewed = False
        for it in range(maxit):
            if self.sd.k == 0:
                return out(pt, it, True, 0.0, "no free parameter")
            g = self.grad(pt)
            if frozen is not None:
                H = frozen
            elif it == 0 and parts is not None:
                pt._parts = parts
                H = self._assemble(parts)
            else:
                H = self.hess(pt)
            if it == 0 and choose_tau is not None and self.center is not None:
                old = self.tau
                self._set_tau(choose_tau(pt._parts))
                if self.tau != old and self._tau_moves_solution(pt, old):
                    # D- != 0 at the start (X is not P(θ0)): φ_X depends on τ there
                    pt = self.evaluate(theta0, D0)
                    nev += 1
                    if not pt.feasible:
                        return out(pt, 0, False, np.inf, "start point infeasible for the step")
                    g, H = self.grad(pt), self.hess(pt)
                else:
                    H = self._assemble(pt._parts)
            if not (np.all(np.isfinite(H)) and np.all(np.isfinite(g))):
                return out(pt, it, False, dec, "step derivatives not finite (the point is "
                           "at the domain boundary within rounding)")
            if freeze_hessian:
                frozen = H
            lam, U = np.linalg.eigh(H)
            floor = max(lam[-1], 1e-300) * 1e-12
            lam = np.maximum(lam, floor)
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                step = -U @ ((U.T @ g) / lam)
                dec = float(-g @ step) / 2.0
            if it == 0:
                dec0[0], dec0[1] = dec, pt._parts
            if np.all(np.isfinite(step)) and dec <= rtol * abs(pt.phi):
                return out(pt, it, True, dec, "Newton decrement below tolerance")
            if it > 0 and forcing > 0 and dec <= forcing * dec0[0]:
                return out(pt, it, True, dec, f"inexact step: decrement below {forcing:g} of "
                           "its start (forcing rule)")
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                dD = self._dD(pt, step) if np.all(np.isfinite(step)) else None
            if dD is None or not np.isfinite(dec) or not np.all(np.isfinite(dD)):
                return out(pt, it, False, dec, "Newton step not finite (ill-conditioned "
                           "step Hessian at the domain boundary)")
            # start where the last search ended (x2): near the domain boundary full steps
            # are infeasible for several iterations, and each infeasible trial costs a
            # failed Newton–Kleinman run
            t = min(1.0, 2.0 * t_last)
            new = None
            for _ in range(60):
                if expired is not None and expired():
                    return out(pt, it, False, dec, "time limit inside the step", expired=True)
                if t * dec <= rtol * abs(pt.phi):
                    # the predicted decrease is below the tolerance: the minimiser is on the
                    # boundary of the step's domain within rounding of the current point
                    break
                # Newton–Kleinman warm start: the first-order prediction D + t dD[step]
                cand = self.evaluate(pt.theta + t * step, [pt.D + t * dD, pt.D])
                nev += 1
                # Armijo with a rounding allowance: near the minimum φ changes by O(1e-16 φ)
                if cand.feasible and cand.phi <= pt.phi - 0.25 * t * 2.0 * dec + \
                        1e-15 * abs(pt.phi):
                    new = cand
                    t_last = t
                    break
                # outside the domain the Newton step is often far too long (flat
                # directions of φ): shrink faster than for an Armijo failure
                blocked += not cand.feasible
                t *= 0.5 if cand.feasible else 0.25
            if (new is None or not new.phi < pt.phi) and (frozen is not None or
                                                          parts is not None) and not renewed:
                # a frozen (or inherited) Hessian gave no descent: renew it once
                frozen, parts, renewed = None, None, True
                if new is not None and new.phi <= pt.phi:
                    pt = new
                continue
            if new is None or not new.phi < pt.phi:
                if new is not None and new.phi <= pt.phi:
                    pt = new
                return out(pt, it + 1, dec <= 1e-8 * abs(pt.phi), dec,
                           "no further decrease of the step objective (rounding level)")
            pt = new
        return out(pt, maxit, False, dec, f"inner Newton cap {maxit} reached")
