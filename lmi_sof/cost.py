"""The LQ/H2 cost ``J(Ĝ) = tr(P W3)``, its gradient, Hessian and Hessian-vector product.

With the transformed gain ``G`` (seed eq. 3.3) and ``A_cl = A - B G C``:

* ``W1(G) = Qxx - Qxu G C - C'G'Qxu' + C'G'Quu G C``   (seed eq. 3.20a/3.33a)
* ``W3(G) = Sxx - Syx'G'B' - B G Syx + B G Syy G'B'``  (seed eq. 3.20b/3.33b)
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

from dataclasses import dataclass

import numpy as np
from scipy.linalg import matrix_balance

from .errors import NotStabilizingError
from .lyapunov import SchurLyapunov

__all__ = ["CostModel", "CostPoint", "cost", "gradient", "hessian"]


@dataclass
class CostPoint:
    """Everything known about the cost at one gain.

    Attributes
    ----------
    G_hat, G : ndarray
        Physical and transformed gain.
    stable : bool
        Closed loop Hurwitz (and well posed); ``J = inf`` otherwise.
    J : float
    abscissa : float
        Spectral abscissa of ``A_cl`` (``inf`` when the loop is ill posed).
    """

    G_hat: np.ndarray
    G: np.ndarray | None
    stable: bool
    J: float
    abscissa: float
    lyap: SchurLyapunov | None = None
    P: np.ndarray | None = None
    S: np.ndarray | None = None
    _grad_G: np.ndarray | None = None
    _grad: np.ndarray | None = None
    _hess: np.ndarray | None = None


class CostModel:
    """Cost, gradient and Hessian of an :class:`~lmi_sof.problem.SOFProblem`.

    Counts the Lyapunov solves (``nlyap``) and cost evaluations (``nfev``).
    Outside the stabilising set ``J = inf`` and the derivatives are ``nan``
    arrays (never an exception).

    The solves run on a diagonally balanced copy ``work`` of the problem
    (``x = diag(state_scaling) x~``); ``CostPoint.P`` and ``.S`` are in those
    coordinates (``P = T^-1 P~ T^-1``, ``S = T S~ T`` with ``T = diag(state_scaling)``).
    """

    def __init__(self, problem, *, balance: bool = True):
        self.problem = problem
        self.param = problem.parametrization
        # J and its derivatives in G are invariant under a state similarity; a diagonal
        # (power-of-2, hence exact) balancing of A keeps P and S well conditioned on
        # aeroelastic models whose states differ by many orders of magnitude
        self.state_scaling = np.ones(problem.n)
        self.work = problem
        if balance:
            _, (scale, _) = matrix_balance(problem.A, permute=False, separate=True)
            # only badly scaled models: balancing A is not balancing A - BGC, and on
            # well-scaled problems it can cost accuracy near the optimum
            if scale.max() / scale.min() >= 1e3:
                self.state_scaling = scale
                T, Ti = scale, 1.0 / scale
                self.work = problem._replace(
                    A=Ti[:, None] * problem.A * T[None, :], B=Ti[:, None] * problem.B,
                    B1=Ti[:, None] * problem.B1, C=problem.C * T[None, :],
                    C1=problem.C1 * T[None, :])
        self.nlyap = 0
        self.nfev = 0
        self._cache: tuple[bytes, CostPoint] | None = None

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
        lyap = SchurLyapunov(Acl)
        if not lyap.is_stable:
            return CostPoint(G_hat, G, False, np.inf, lyap.abscissa, lyap)
        BG = B @ G
        QxuGC = pr.Qxu @ G @ C
        W1 = pr.Qxx - QxuGC - QxuGC.T + C.T @ G.T @ pr.Quu @ G @ C
        BGSyx = BG @ pr.Syx
        W3 = pr.Sxx - BGSyx - BGSyx.T + BG @ pr.Syy @ BG.T
        P = lyap.solve_observability(W1)
        S = lyap.solve_controllability(W3)
        self.nlyap += 2
        J = float(np.sum(P * W3))
        if not np.isfinite(J):
            return CostPoint(G_hat, G, False, np.inf, lyap.abscissa, lyap)
        return CostPoint(G_hat, G, True, J, lyap.abscissa, lyap, P, S)

    # -------------------------------------------------------- pieces
    def _EFK(self, pt: CostPoint):
        pr = self.work
        E = pr.Quu @ pt.G @ pr.C - pr.Qxu.T - pr.B.T @ pt.P
        F = pr.B @ pt.G @ pr.Syy - pr.Syx.T
        K = pt.S @ pr.C.T - F
        return E, F, K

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
            pr = self.work
            E, F, _ = self._EFK(pt)
            pt._grad_G = 2.0 * (E @ pt.S @ pr.C.T + pr.B.T @ pt.P @ F)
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
        lyap = pt.lyap
        E, F, K = self._EFK(pt)
        D, Dg = self._directions(pt)
        CZ, EZ = pr.C @ lyap.Z, E @ lyap.Z
        BZ, KZ = lyap.Z.T @ pr.B, lyap.Z.T @ K
        M = np.empty((k, pr.m * pr.p))
        for i in range(k):
            R1 = CZ.T @ Dg[i].T @ EZ  # Z'(C'Δ'E)Z, rank <= min(m, p)
            Pt = lyap.solve_observability_schur(R1 + R1.T)
            M[i] = (BZ.T @ Pt @ KZ).ravel()
        self.nlyap += k
        Jg = Dg.reshape(k, pr.m * pr.p)  # rows: vec(Δ_i) in G space
        X = Jg @ M.T
        H = Jg @ self._psd_part_G(pt) @ Jg.T - 2.0 * (X + X.T)
        if pr.has_dyu:
            H += self._chain_second_order(pt, D)
        pt._hess = 0.5 * (H + H.T)
        return pt._hess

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
        R1 = pr.C.T @ Dl.T @ E
        Pd = lyap.solve_observability(R1 + R1.T)
        R2 = pr.B @ Dl @ (F.T - pr.C @ pt.S)
        Sd = lyap.solve_controllability(R2 + R2.T)
        self.nlyap += 2
        Hd = 2.0 * ((pr.Quu @ Dl @ pr.C - pr.B.T @ Pd) @ pt.S @ pr.C.T
                    + E @ Sd @ pr.C.T + pr.B.T @ Pd @ F + pr.B.T @ pt.P @ pr.B @ Dl @ pr.Syy)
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
        CSC = pr.C @ pt.S @ pr.C.T
        return 2.0 * (np.kron(pr.Quu, CSC) + np.kron(pr.B.T @ pt.P @ pr.B, pr.Syy))


def cost(problem, G) -> float:
    """``J(G)`` for a physical gain ``G`` (``u = -G y``); ``inf`` if the loop is not stable.

    ``J`` is the squared H2 norm of the closed loop (no factor 1/2). Gains that
    violate the structure mask or the finite-cost condition have ``J = inf``.
    """
    G = problem.check_gain(G)
    if problem.infinite_cost_reason is not None:
        return np.inf
    if problem.parametrization.residual(G) > 1e-9 * max(1.0, float(np.abs(G).max())):
        return np.inf
    return CostModel(problem).point(G).J


def gradient(problem, G) -> np.ndarray:
    """Gradient of ``J`` with respect to the physical gain entries (m x p); ``nan`` if unstable."""
    model = CostModel(problem)
    return model.grad_physical(model.point(problem.check_gain(G)))


def hessian(problem, G) -> np.ndarray:
    """Hessian of ``J`` with respect to the free gain parameters ``θ`` (k x k)."""
    model = CostModel(problem)
    return model.hess(model.point(problem.check_gain(G)))
