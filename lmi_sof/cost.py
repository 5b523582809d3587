"""The LQ/H2 cost ``J(Ĝ) = tr(P W3)``, its gradient, Hessian and Hessian-vector product.

With the transformed gain ``G`` and ``A_cl = A - B G C``:

* ``W1(G) = Qxx - Qxu G C - C'G'Qxu' + C'G'Quu G C``
* ``W3(G) = Sxx - Syx'G'B' - B G Syx + B G Syy G'B'``
* ``A_cl' P + P A_cl + W1 = 0``,  ``A_cl S + S A_cl' + W3 = 0``,  ``J = tr(P W3)``.

With ``E = Quu G C - Qxu' - B'P``, ``F = B G Syy - Syx'`` and ``K = S C' - F``:

* gradient ``∇_G J = 2 (E S C' + B'P F)``;
* Hessian ``H[Δ1, Δ2] = 2<Δ2, Quu Δ1 CSC'> + 2<Δ2, B'PB Δ1 Syy>
  - 2<Δ2, B'P_Δ1 K> - 2<Δ1, B'P_Δ2 K>`` where
  ``A_cl' P_Δ + P_Δ A_cl + C'Δ'E + E'ΔC = 0`` — one Lyapunov solve per free
  direction (the ``S_Δ`` solves are eliminated by the Lyapunov adjoint identity);
* Hessian-vector product: two solves (``P_Δ`` and ``S_Δ``).

Derivatives are taken with respect to the free parameters ``θ`` of the affine
gain set (``vec Ĝ = g0 + N θ``), through the ``Dyu`` transform (first- and
second-order chain rule) when ``Dyu != 0``.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import matrix_balance

from .accuracy import TRUST_RTOL, assess, evaluate
from .errors import InaccurateCostError, InputTypeError, NotStabilizingError
from .lyapunov import MODAL_TIGHT, closed_loop_factorization
from .problem import SOFProblem

__all__ = ["CostModel", "CostPoint", "cost", "gradient", "hessian"]

_SQRT_EPS = float(np.sqrt(np.finfo(float).eps))
# the two Gramian formulas of J must agree to this in modal coordinates: their gap is
# 1e-15..1e-13 on the aircraft and CRM iterates; on a plant with a nearly defective block
# it is 4e-11 where J is off by 5e-10 (it underestimates the error, hence the margin)
_GRAMIAN_RTOL = 1e-11


class CostPoint:
    """Everything known about the cost at one gain.

    Attributes
    ----------
    G_hat, G : ndarray
        Physical and transformed gain.
    stable : bool
        Closed loop well posed and Hurwitz; ``J = inf`` otherwise.
    J : float
        ``tr(P W3) >= 0``.
    abscissa : float
        Spectral abscissa of ``A_cl`` (``inf`` when the loop is ill posed).
    lyap : SchurLyapunov or ModalLyapunov or None
        The factorisation ``A_cl = V D W`` every solve at this point reuses.
    P, S : ndarray
        Cost and covariance Lyapunov solutions (work coordinates), formed on first use
        from their coordinate forms (``P = W^H Ye W``, ``S = V Ze V^H``): ``J`` and the
        gradient need only thin products of them.
    trusted : bool
        Whether ``J`` is a value: stable, and its estimated error at most
        :data:`lmi_sof.accuracy.TRUST_RTOL` relative (:func:`lmi_sof.accuracy.assess`).
        Computed on first use (it needs the covariance solve, which the gradient reuses):
        test it after the cheaper ``stable`` and ``J`` comparisons.
    J_rel_err : float
        Estimated relative error of ``J`` (``inf`` at a non-stabilising point).
    """

    def __init__(self, G_hat, G, stable, J, abscissa, lyap=None, *, F1=None, F3=None,
                 Ye=None, Mw=None):
        self.G_hat, self.G, self.stable, self.J, self.abscissa = G_hat, G, stable, J, abscissa
        self.lyap = lyap
        self._F1, self._F3 = F1, F3
        self._Ye, self._Ze = Ye, None  # coordinate P and S
        self.J_alt = np.nan  # tr(W1 S), the second Gramian formula (modal kinds)
        self._Mw = Mw  # W W3 W^H, the covariance solve's right-hand side
        self._P = self._S = None
        self._grad_G = self._grad = self._hess = None
        self._pieces = None
        self._model = None  # the CostModel that made the point (accuracy test, counters)
        self._accuracy = None

    @property
    def accuracy(self):
        """:class:`~lmi_sof.accuracy.PointAccuracy` of ``J`` (``None`` if not stable)."""
        if self._accuracy is None and self.stable and self._model is not None:
            if self._S is None and self._Ze is None:
                self._model.nlyap += 1  # the covariance solve, done here first
            self._accuracy = assess(self, self._model.work)
        return self._accuracy

    @property
    def trusted(self) -> bool:
        """Stable and ``J`` accurate to ``TRUST_RTOL`` (see the class docstring)."""
        acc = self.accuracy
        return bool(self.stable and acc is not None and acc.trusted)

    @property
    def J_rel_err(self) -> float:
        """Estimated relative error of ``J`` (``inf`` where not stable)."""
        acc = self.accuracy
        return float(acc.rel_err) if acc is not None else np.inf

    @property
    def eigen(self) -> bool:
        """Whether the solves at this point use modal coordinates (kinds eigen / block)."""
        return self.lyap is not None and self.lyap.kind != "schur"

    @property
    def P(self) -> np.ndarray | None:
        if self._P is None and self.stable:
            self._P = self.lyap.observability_dense(self._Ye)
        return self._P

    @property
    def S(self) -> np.ndarray | None:
        if self._S is None and self.stable:
            self._S = self.lyap.controllability_dense(self.Ze)
        return self._S

    @property
    def Ze(self) -> np.ndarray:
        """Coordinate ``S`` (``S = V Ze V^H``)."""
        if self._Ze is None:
            self._Ze = self.lyap.solve_controllability_coords(self._Mw, hermitian=True)
        return self._Ze

    # thin products, O(n^2) per column
    def BtP(self, B: np.ndarray) -> np.ndarray:
        """``B' P`` (m x n)."""
        if self._P is None:
            return (self.lyap.left(B).conj().T @ self._Ye @ self.lyap.W).real
        return B.T @ self._P

    def SCt(self, C: np.ndarray) -> np.ndarray:
        """``S C'`` (n x p)."""
        if self._S is None:
            return (self.lyap.V @ (self.Ze @ self.lyap.right(C).conj().T)).real
        return self._S @ C.T


class _CostSolve:
    """The cost solve at one factorisation ``A_cl = V D W`` (see :func:`_cost_solve`)."""

    def __init__(self, Ye, Mw, J, J_abs, Ze=None, J_alt=np.nan):
        self.Ye, self.Mw, self.J, self.J_abs, self.Ze, self.J_alt = Ye, Mw, J, J_abs, Ze, J_alt

    @property
    def gramians_agree(self) -> bool:
        """``tr(P W3)`` and ``tr(W1 S)`` agree to ``_GRAMIAN_RTOL`` (or no ``S`` was formed)."""
        if self.Ze is None or not (np.isfinite(self.J) and np.isfinite(self.J_alt)):
            return True
        return abs(self.J - self.J_alt) <= _GRAMIAN_RTOL * max(abs(self.J), abs(self.J_alt))


def _cost_solve(lyap, F1: np.ndarray, F3: np.ndarray) -> _CostSolve:
    """``J`` in the coordinates of ``A_cl = V D W``, and on the modal kinds its second value.

    ``P = W^H Ye W`` with ``D^H Ye + Ye D + (F1 V)^H (F1 V) = 0`` and ``J = tr(P W3) =
    tr(Ye Mw)``, ``Mw = W W3 W^H``. On the modal kinds the covariance solve ``S = V Ze V^H``
    (needed by the gradient anyway) gives ``J_alt = tr(W1 S)``; where the modal
    transformation is inaccurate the two disagree.
    """
    Qc = lyap.gram_right(F1)  # V^H W1 V
    Ye = lyap.solve_observability_coords(Qc, hermitian=True)
    Mw = lyap.gram_left(F3)   # W W3 W^H
    terms = Ye * Mw.T
    J = float(np.sum(terms).real)
    J_abs = float(np.sum(np.abs(terms)))
    if lyap.kind == "schur":
        return _CostSolve(Ye, Mw, J, J_abs)
    Ze = lyap.solve_controllability_coords(Mw, hermitian=True)
    J_alt = float(np.sum(Ze * Qc.T).real)
    return _CostSolve(Ye, Mw, J, J_abs, Ze, J_alt)


class CostModel:
    """Cost, gradient and Hessian of an :class:`~lmi_sof.problem.SOFProblem`.

    Counts the Lyapunov solves (``nlyap``) and cost evaluations (``nfev``).
    Outside the stabilising set ``J = inf`` and the derivatives are ``nan``
    arrays (never an exception).

    The solves run on a diagonally balanced copy ``work`` of the problem
    (``x = diag(state_scaling) x~``); ``CostPoint.P`` and ``.S`` are in those
    coordinates (``P = T^-1 P~ T^-1``, ``S = T S~ T`` with ``T = diag(state_scaling)``).

    Parameters
    ----------
    problem : SOFProblem
    balance : bool
        Diagonal balancing of badly scaled models (see above).
    path : {"auto", "eigen", "schur"}
        How ``A_cl`` is factorised at each point
        (:func:`~lmi_sof.lyapunov.closed_loop_factorization`): ``"auto"`` uses the
        block-diagonal modal form when ``n >= 30`` and its transformation is within the
        condition-number cap, the real Schur form otherwise. In modal coordinates ``J`` is
        checked against its second (controllability-Gramian) formula; where they disagree
        the point is refactorised with the tighter modal settings or the Schur form.
    """

    def __init__(self, problem, *, balance: bool = True, path: str = "auto"):
        self.problem = problem
        self.param = problem.parametrization
        self.path = path
        # J and its derivatives in G are invariant under a state similarity; a diagonal
        # (power-of-2, hence exact) balancing of A keeps P and S well conditioned on
        # aeroelastic models whose states differ by many orders of magnitude
        self.state_scaling = np.ones(problem.n)
        self.work = problem
        if balance:
            _, (scale, _) = matrix_balance(problem.A, permute=False, separate=True)
            # only badly scaled models: balancing A is not balancing A - BGC, and on
            # well-scaled problems it can cost accuracy near the optimum
            # ... and not where it inflates the feedback coupling: COMPleib TF1-3 (A's scale
            # range 3e10) get ||B_w|| ||C_w|| = 2e10 ||B|| ||C||, every closed loop badly
            # scaled, and J 26 % off (lmi_sof.accuracy flags such points as untrusted)
            Tb, Tc = 1.0 / scale, scale
            coupling = (np.linalg.norm(Tb[:, None] * problem.B) * np.linalg.norm(
                problem.C * Tc[None, :])) / max(np.linalg.norm(problem.B)
                                                * np.linalg.norm(problem.C), np.finfo(float).tiny)
            if scale.max() / scale.min() >= 1e3 and coupling <= 10.0:
                self.state_scaling = scale
                T, Ti = scale, 1.0 / scale
                self.work = problem._replace(
                    A=Ti[:, None] * problem.A * T[None, :], B=Ti[:, None] * problem.B,
                    B1=Ti[:, None] * problem.B1, C=problem.C * T[None, :],
                    C1=problem.C1 * T[None, :])
        self.nlyap = 0
        self.nfev = 0
        self._cache: tuple[bytes, CostPoint] | None = None
        # the kind of the last stable factorisation: nearby gains need the same one, so
        # a modal form without cluster block is tried directly (no Schur form first)
        self._kind_hint: str | None = None

    # ----------------------------------------------------------- points
    def point(self, G_hat: np.ndarray) -> CostPoint:
        """Evaluate the cost at a physical gain (cached for the last gain)."""
        G_hat = np.asarray(G_hat, dtype=float)
        key = G_hat.tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        pr = self.work
        self.nfev += 1
        if not np.all(np.isfinite(G_hat)):
            pt = CostPoint(G_hat, None, False, np.inf, np.inf)
        else:
            try:
                G = pr.transformed_gain(G_hat)
            except NotStabilizingError:
                pt = CostPoint(G_hat, None, False, np.inf, np.inf)
            else:
                pt = self._evaluate(G_hat, G)
        pt._model = self
        self._cache = (key, pt)
        return pt

    def point_theta(self, theta: np.ndarray) -> CostPoint:
        """Evaluate at free parameters ``θ``."""
        return self.point(self.param.gain(theta))

    def _evaluate(self, G_hat, G) -> CostPoint:
        pr = self.work
        A, B, C = pr.A, pr.B, pr.C
        Acl = A - B @ G @ C
        if not np.all(np.isfinite(Acl)):
            return CostPoint(G_hat, G, False, np.inf, np.inf)
        lyap = closed_loop_factorization(Acl, path=self.path, hint=self._kind_hint)
        # plain Hurwitz test: a relative margin below sqrt(eps) is unresolvable only for a
        # (nearly) defective eigenvalue; COMPleib EB3/EB4 have well-conditioned beam modes
        # at relative margin 4e-9 that are genuinely stable (the final result is flagged
        # "marginal" by the run frame instead)
        if not lyap.is_stable:
            return CostPoint(G_hat, G, False, np.inf, lyap.abscissa, lyap)
        self._kind_hint = lyap.kind
        # W1 = F1'F1 and W3 = F3 F3' exactly (completion of the squares of the weights)
        F1 = pr.C1 - pr.D12 @ G @ C           # closed-loop performance output map
        F3 = pr.B1 - B @ G @ pr.D21           # closed-loop disturbance input map
        sol = _cost_solve(lyap, F1, F3)
        if lyap.kind != "schur" and not sol.gramians_agree:
            # the modal transformation lost more accuracy than its condition number
            # suggests: the tighter (larger cluster block) modal form, or the Schur form
            lyap = closed_loop_factorization(Acl, path=self.path, max_cond=MODAL_TIGHT[0],
                                             cluster_kappa=MODAL_TIGHT[1])
            sol = _cost_solve(lyap, F1, F3)
        self.nlyap += 1 if sol.Ze is None else 2  # the covariance solve came with it
        # J = ||T_zw||_2^2 >= 0 exactly. A negative J_raw within sqrt(eps) of the scale
        # J_abs of the summed terms is rounding (seen where J* = 0, COMPleib AC1) and is
        # clamped to 0; a larger negative value means the solve itself is meaningless (a
        # loop numerically on the stability boundary): that point counts as not stabilising
        if not np.isfinite(sol.J) or sol.J < -_SQRT_EPS * sol.J_abs:
            return CostPoint(G_hat, G, False, np.inf, lyap.abscissa, lyap)
        pt = CostPoint(G_hat, G, True, max(sol.J, 0.0), lyap.abscissa, lyap, F1=F1, F3=F3,
                       Ye=sol.Ye, Mw=sol.Mw)
        pt._Ze = sol.Ze
        pt.J_alt = sol.J_alt
        return pt

    # -------------------------------------------------------- pieces
    def _EFK(self, pt: CostPoint):
        """``E = Quu G C - Qxu' - B'P``, ``F = B G Syy - Syx'``, ``K = S C' - F`` (cached)."""
        if pt._pieces is None:
            pr = self.work
            if pt._S is None and pt._Ze is None:
                self.nlyap += 1  # the covariance solve, first needed here
            BtP = pt.BtP(pr.B)
            SCt = pt.SCt(pr.C)
            E = pr.Quu @ pt.G @ pr.C - pr.Qxu.T - BtP
            F = pr.B @ pt.G @ pr.Syy - pr.Syx.T
            K = SCt - F
            pt._pieces = (E, F, K, BtP, SCt)
        return pt._pieces[:3]

    def _chain(self, pt: CostPoint):
        """``T`` and ``U`` of ``dG = T dĜ U`` (identity when ``Dyu = 0``)."""
        pr = self.work
        if not pr.has_dyu:
            return None, None
        T = np.linalg.inv(np.eye(pr.m) + pt.G_hat @ pr.Dyu)
        U = np.eye(pr.p) - pr.Dyu @ pt.G
        return T, U

    def _directions(self, pt: CostPoint) -> tuple[np.ndarray, np.ndarray]:
        """Free directions in Ĝ space (k, m, p) and their images in G space."""
        m, p = self.work.gain_shape
        D = self.param.N.T.reshape(-1, m, p)
        T, U = self._chain(pt)
        if T is None:
            return D, D
        return D, np.einsum("ab,kbc,cd->kad", T, D, U)

    def grad_G(self, pt: CostPoint) -> np.ndarray:
        """Gradient with respect to the transformed gain ``G`` (m x p)."""
        if not pt.stable:
            return np.full(self.work.gain_shape, np.nan)
        if pt._grad_G is None:
            E, F, _ = self._EFK(pt)
            _, _, _, BtP, SCt = pt._pieces
            pt._grad_G = 2.0 * (E @ SCt + BtP @ F)
        return pt._grad_G

    def grad_physical(self, pt: CostPoint) -> np.ndarray:
        """Gradient with respect to the physical gain ``Ĝ`` (m x p, all entries)."""
        g = self.grad_G(pt)
        T, U = self._chain(pt)
        return g if T is None else T.T @ g @ U.T

    def grad(self, pt: CostPoint) -> np.ndarray:
        """Gradient with respect to the free parameters ``θ``."""
        if not pt.stable:
            return np.full(self.param.size, np.nan)
        if pt._grad is None:
            pt._grad = self.param.N.T @ self.grad_physical(pt).ravel()
        return pt._grad

    def hess(self, pt: CostPoint) -> np.ndarray:
        """Full Hessian with respect to ``θ`` (k x k): one Lyapunov solve per direction."""
        k = self.param.size
        if not pt.stable:
            return np.full((k, k), np.nan)
        if pt._hess is not None:
            return pt._hess
        pr = self.work
        E, F, K = self._EFK(pt)
        D, Dg = self._directions(pt)
        Jg = Dg.reshape(k, pr.m * pr.p)  # rows: vec(Δ_i) in G space
        if pt.eigen:
            # all m*p unit directions at once, O(n^2 m p): see _modal_BPK
            M = Jg @ self._modal_BPK(pt, E, K)
        else:
            M = np.empty((k, pr.m * pr.p))
            lyap = pt.lyap
            CVh, EV = lyap.right(pr.C).conj().T, lyap.right(E)
            WBh, WK = lyap.left(pr.B).conj().T, lyap.left(K)
            for i in range(k):
                T = CVh @ (Dg[i].T @ EV)  # V^H (C'Δ'E) V, rank <= min(m, p)
                Y = lyap.solve_observability_coords(T + T.conj().T, hermitian=True)
                M[i] = (WBh @ (Y @ WK)).real.ravel()
        self.nlyap += k
        X = Jg @ M.T
        H = Jg @ self._psd_part_G(pt) @ Jg.T - 2.0 * (X + X.T)
        if pr.has_dyu:
            H += self._chain_second_order(pt, D)
        pt._hess = 0.5 * (H + H.T)
        return pt._hess

    def _modal_BPK(self, pt: CostPoint, E: np.ndarray, K: np.ndarray) -> np.ndarray:
        """``M[(a, b), (c, d)] = (B' P_ab K)[c, d]`` for every unit direction ``Δ = e_a e_b'``.

        ``P_ab`` solves ``A_cl'P + P A_cl + C'Δ'E + E'ΔC = 0``. In the modal coordinates
        the right-hand side is ``u_b v_a^T + conj(v_a) u_b^H`` with ``u_b = conj(CV)[b]``,
        ``v_a = (EV)[a]``, and outside the cluster block the solution is that divided by
        ``Lo``, so ``sum_xy conj(WB[x, c]) Y[x, y] WK[y, d]`` is two products
        ``F^T (1/Lo) G`` over all directions at once (no ``n x n`` matrix per direction).
        The cluster rows and columns are solved for every direction in one batched sweep.
        """
        pr = self.work
        lyap = pt.lyap
        m, p = pr.m, pr.p
        CV, EV = lyap.right(pr.C), lyap.right(E)
        WB, WK = lyap.left(pr.B), lyap.left(K)
        c = lyap.c
        iLo = lyap.iLo[c:, c:]
        CVs, EVs, WBs, WKs = CV[:, c:], EV[:, c:], WB[c:], WK[c:]
        s = CVs.shape[1]
        F1 = np.conj(CVs.T[:, :, None] * WBs[:, None, :]).reshape(s, p * m)  # [x, (b, c)]
        G1 = (EVs.T[:, :, None] * WKs[:, None, :]).reshape(s, m * p)           # [y, (a, d)]
        F2 = np.conj(EVs.T[:, :, None] * WBs[:, None, :]).reshape(s, m * m)  # [x, (a, c)]
        G2 = (CVs.T[:, :, None] * WKs[:, None, :]).reshape(s, p * p)           # [y, (b, d)]
        t1 = (F1.T @ (iLo @ G1)).reshape(p, m, m, p).transpose(2, 0, 1, 3)
        t2 = (F2.T @ (iLo @ G2)).reshape(m, m, p, p).transpose(0, 2, 1, 3)
        M = -(t1 + t2).real
        if c:
            # right-hand sides on the cluster rows (all columns), (m, p, c, n); the solution
            # is Hermitian, so its block [S, C] is the conjugate transpose of [C, S]
            cCV, cEV = np.conj(CV), np.conj(EV)
            Qr = (cCV[None, :, :c, None] * EV[:, None, None, :]
                  + cEV[:, None, :c, None] * CV[None, :, None, :])
            Yr, Ys = lyap.observability_cluster_part(Qr, None, hermitian=True)
            lyap.nsolve += m * p
            M += np.einsum("xc,abxd->abcd", np.conj(WB[:c]), Yr @ WK).real
            M += np.einsum("xc,abxd->abcd", np.conj(WBs), Ys @ WK[:c]).real
        return M.reshape(m * p, m * p)

    def _chain_second_order(self, pt: CostPoint, D: np.ndarray) -> np.ndarray:
        """``<∇_G J, d²G[D_i, D_j]>`` with ``d²G = -T (D_j Dyu T D_i + D_i Dyu T D_j) U``."""
        T, U = self._chain(pt)
        Gt = T.T @ self.grad_G(pt) @ U.T
        # tot[j, i] = <Gt, D_j Dyu T D_i>
        tot = np.einsum("jab,bc,icd,ad->ji", D, self.work.Dyu @ T, D, Gt)
        return -(tot + tot.T)

    def hessp(self, pt: CostPoint, v: np.ndarray) -> np.ndarray:
        """Hessian-vector product ``H v`` in ``θ`` (two Lyapunov solves)."""
        k = self.param.size
        if not pt.stable:
            return np.full(k, np.nan)
        pr = self.work
        m, p = pr.gain_shape
        E, F, K = self._EFK(pt)
        Dh = (self.param.N @ np.asarray(v, dtype=float)).reshape(m, p)
        T, U = self._chain(pt)
        Dl = Dh if T is None else T @ Dh @ U
        lyap = pt.lyap
        _, _, _, BtP, SCt = pt._pieces
        # B'P_Δ and S_Δ C' from coordinate solves, no dense n x n solution
        V, W = lyap.V, lyap.W
        CV, EV, WB, WK = lyap.right(pr.C), lyap.right(E), lyap.left(pr.B), lyap.left(K)
        T1 = CV.conj().T @ (Dl.T @ EV)
        Yd = lyap.solve_observability_coords(T1 + T1.conj().T, hermitian=True)
        BtPd = ((WB.conj().T @ Yd) @ W).real
        T2 = -(WB @ Dl) @ WK.conj().T  # W (B Δ (F' - C S)) W^H
        Zd = lyap.solve_controllability_coords(T2 + T2.conj().T, hermitian=True)
        SdCt = (V @ (Zd @ CV.conj().T)).real
        self.nlyap += 2
        Hd = 2.0 * ((pr.Quu @ Dl @ pr.C - BtPd) @ SCt
                    + E @ SdCt + BtPd @ F + BtP @ pr.B @ Dl @ pr.Syy)
        if T is not None:
            Gt = T.T @ self.grad_G(pt) @ U.T
            TD = T.T @ pr.Dyu.T
            Hd = T.T @ Hd @ U.T - (Gt @ Dh.T @ TD + TD @ Dh.T @ Gt)
        return self.param.N.T @ Hd.ravel()

    def gauss_newton_part(self, pt: CostPoint) -> np.ndarray:
        """The positive semidefinite part ``2 (Quu ⊗ CSC' + B'PB ⊗ Syy)`` of the Hessian in ``θ``.

        Its inverse applied to ``-∇J`` is the Anderson-Moore / Moerder-Calise direction.
        """
        pr = self.work
        _, Dg = self._directions(pt)
        Jg = Dg.reshape(self.param.size, pr.m * pr.p)
        return Jg @ self._psd_part_G(pt) @ Jg.T

    def _psd_part_G(self, pt: CostPoint) -> np.ndarray:
        """``2 (Quu ⊗ CSC' + B'PB ⊗ Syy)`` in the transformed gain (row-major vec)."""
        pr = self.work
        self._EFK(pt)
        _, _, _, BtP, SCt = pt._pieces
        CSC = pr.C @ SCt
        return 2.0 * (np.kron(pr.Quu, 0.5 * (CSC + CSC.T)) + np.kron(BtP @ pr.B, pr.Syy))


def _check_problem(problem, func: str) -> None:
    """An :class:`InputTypeError` naming what ``problem`` is, unless it is an SOFProblem."""
    if not isinstance(problem, SOFProblem):
        hint = (" (a python-control system: build the problem with SOFProblem.from_statespace("
                "sys, controls=..., measurements=...))" if hasattr(problem, "A")
                and hasattr(problem, "B") and not hasattr(problem, "gain_shape") else "")
        raise InputTypeError(f"{func}(problem, G): problem must be an SOFProblem, got "
                             f"{type(problem).__name__}{hint}")


def cost(problem, G) -> float:
    """``J(G)`` for a physical gain ``G`` (``u = -G y``); ``inf`` if the loop is not stable.

    ``J`` is the squared H2 norm of the closed loop (no factor 1/2). Gains that
    violate the structure mask or the finite-cost condition have ``J = inf``.

    Only values accurate to :data:`lmi_sof.accuracy.TRUST_RTOL` (``1e-8`` relative) are
    returned: the value comes from :func:`lmi_sof.accuracy.evaluate` (the problem's own
    coordinates, iteratively refined Gramians, extended-precision residuals), and a
    stabilising gain whose cost that evaluation cannot resolve -- a closed loop within
    rounding of the stability boundary -- raises
    :class:`~lmi_sof.errors.InaccurateCostError` (an ``ArithmeticError``; its ``J`` and
    ``rel_err`` attributes hold the best value and its estimated error).

    Raises
    ------
    InputTypeError
        ``problem`` is not an :class:`~lmi_sof.problem.SOFProblem`.
    ShapeError, NonFiniteError
        ``G`` has the wrong shape or non-finite entries.
    InaccurateCostError
        The loop is stable but its ``J`` is not resolved to ``TRUST_RTOL``.
    """
    _check_problem(problem, "cost")
    G = problem.check_gain(G)
    if problem.infinite_cost_reason is not None:
        return np.inf
    if not problem.parametrization.contains(G):  # the one admissible-gain test (relative)
        return np.inf
    try:
        ev = evaluate(problem, G)
    except NotStabilizingError:  # I + G Dyu singular: no loop
        return np.inf
    if not ev.stable:
        return np.inf
    if not ev.trusted:
        what = ("whether the loop is stable is not resolved (an eigenvalue within its "
                "rounding of the imaginary axis)" if not np.isfinite(ev.J) else
                f"J = {ev.J:.10g} is accurate only to {ev.rel_err:.2g} relative")
        raise InaccurateCostError(
            f"the cost of this gain is not computable to {TRUST_RTOL:g} relative in "
            f"floating point: {what}", J=float(ev.J), rel_err=float(ev.rel_err))
    return float(ev.J)


def gradient(problem, G) -> np.ndarray:
    """Gradient of ``J`` with respect to the physical gain entries (m x p); ``nan`` if unstable.

    Raises as :func:`cost`.
    """
    _check_problem(problem, "gradient")
    model = CostModel(problem)
    return model.grad_physical(model.point(problem.check_gain(G)))


def hessian(problem, G) -> np.ndarray:
    """Hessian of ``J`` with respect to the free gain parameters ``θ`` (k x k).

    Raises as :func:`cost`.
    """
    _check_problem(problem, "hessian")
    model = CostModel(problem)
    return model.hess(model.point(problem.check_gain(G)))
