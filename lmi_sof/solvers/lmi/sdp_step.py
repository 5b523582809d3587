"""The SDPs of the iterative LMI: the phase-1 S-variable SDP and the linearised Riccati-form step.

Both are built once in DPP form (:class:`~lmi_sof.solvers.lmi.lmi_blocks.SDP`) and
re-solved with new parameter values. :class:`ConvexConcaveSDP` is the convex step of
phase 2 (and, with ``mode="cao"``, the Cao–Lam–Sun α-step); for ``D21 = 0`` its
exact Riccati reduction is :mod:`lmi_sof.solvers.lmi.riccati_step`, and this SDP is
the oracle the reduction is tested against.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from .lmi_blocks import SDP, ScaledData, linearisation, riccati_lmi, riccati_margin, sym

__all__ = ["SVStep", "ConvexConcaveSDP", "theta_value"]


def theta_value(theta, k: int) -> np.ndarray:
    """Value of the cvxpy parameter vector ``theta`` (empty when there is no free parameter)."""
    return np.zeros(0) if k == 0 else np.asarray(theta.value, dtype=float).ravel()


# --------------------------------------------------------------------------- phase 1: SV
class SVStep:
    """Phase-1 S-variable SDP in ``(P, S, L)`` with the reference state feedback as a parameter.

    ``[[A_f'P + P A_f, C_f', PB + Σ'], [C_f, -I, F_u], [B'P + Σ, F_u', -(S + S')]] <= -εI``,
    ``Σ = S K_ref - L C``, ``A_f = A - B K_ref``, ``C_f = F_x - F_u K_ref``, ``G = S^-1 L``.
    The congruence with ``[I 0; 0 I; Δ 0]``, ``Δ = K_ref - G C``, gives
    ``[[A_cl'P + P A_cl, C_cl'], [C_cl, -I]] < 0``, i.e. ``J(G) <= tr(P W3(G))``.
    ``S`` is diagonal for a zero pattern (so ``S^-1 L`` keeps it) and ``s I`` for a
    general affine gain set (then ``L = s G`` stays affine in ``(s, θ)``).
    """

    def __init__(self, sd: ScaledData, *, margin: float, solver: str, settings: dict):
        n, m, k = sd.n, sd.m, sd.k
        r = sd.Fx.shape[0]
        self.sd = sd
        self.P = P = cp.Variable((n, n), symmetric=True)
        self.Kref = cp.Parameter((m, sd.n))
        if sd.structure == "full":
            self.S = S = cp.Variable((m, m))
            self.s = None
        elif sd.structure == "mask":
            self.s = cp.Variable(m)
            S = cp.diag(self.s)
        else:
            self.s = cp.Variable()
            S = self.s * np.eye(m)
        self.S_expr = S
        self.theta = cp.Variable(k)
        Lvec = sd.Mmap @ self.theta
        if sd.structure == "affine":
            Lvec = Lvec + self.s * sd.cmap
        L = cp.reshape(Lvec, (m, sd.p), order="C")
        Af = sd.A - sd.B @ self.Kref
        Cf = sd.Fx - sd.Fu @ self.Kref
        Sig = S @ self.Kref - L @ sd.C
        PAf = P @ Af
        M = cp.bmat([
            [PAf + PAf.T, Cf.T, P @ sd.B + Sig.T],
            [Cf, -np.eye(r), sd.Fu],
            [sd.B.T @ P + Sig, sd.Fu.T, -(S + S.T)],
        ])
        cons = [sym(M) << -margin * np.eye(n + r + m), P >> margin * np.eye(n)]
        obj = cp.Minimize(cp.trace(sd.B1.T @ P @ sd.B1))
        self.sdp = SDP(cp.Problem(obj, cons), solver=solver, settings=settings, name="SV")

    def gain(self) -> np.ndarray:
        """``G~ = S^-1 L`` from the current solution."""
        sd = self.sd
        Sv = np.asarray(self.S_expr.value, dtype=float).reshape(sd.m, sd.m)
        Lvec = sd.Mmap @ theta_value(self.theta, sd.k)
        if sd.structure == "affine":
            Lvec = Lvec + float(self.s.value) * sd.cmap
        L = Lvec.reshape(sd.m, sd.p)
        Gs = np.linalg.solve(Sv, L)
        # back onto the admissible set exactly (S^-1 L is in it up to rounding)
        return sd.gain_of(sd.theta_of(Gs))


# --------------------------------------------------------------------------- phase 2 / Cao
class ConvexConcaveSDP:
    """The linearised Riccati-form SDP, parameters ``F, H`` (and ``X``) at the point ``X``.

    ``mode="ccp"``: phase 2, objective the H2 bound. ``mode="cao"``: Cao–Lam–Sun α-step,
    ``-αP`` in the (1,1) block (α a parameter) and objective ``tr P`` (the trace step).
    """

    def __init__(self, sd: ScaledData, *, margin: float, solver: str, settings: dict,
                 mode: str = "ccp"):
        n, m, k = sd.n, sd.m, sd.k
        self.sd, self.mode = sd, mode
        self.P = P = cp.Variable((n, n), symmetric=True)
        self.theta = cp.Variable(k)
        Gs = sd.gain_expr(self.theta)
        self.F = cp.Parameter((n, m))
        self.H = cp.Parameter((n, n), symmetric=True)
        self.alpha = cp.Parameter() if mode == "cao" else None
        self.margin = margin
        # margin relative to the LMI data at X (a parameter: re-set with X, still DPP)
        self.eps = cp.Parameter(nonneg=True)
        M = riccati_lmi(sd, P, Gs, self.F, self.H, shift=self.alpha)
        cons = [M << -self.eps * riccati_margin(sd, 1.0), P >> margin * np.eye(n)]
        self.X = None
        if mode == "cao":
            obj = cp.trace(P)
        elif sd.has_d21:
            q = sd.B1.shape[1]
            self.X = cp.Parameter((n, n), symmetric=True)
            Z = cp.Variable((q, q), symmetric=True)
            XBcl = self.X @ (sd.B1 - sd.B @ Gs @ sd.D21)
            cons.append(sym(cp.bmat([[Z, XBcl.T], [XBcl, 2 * self.X - P]])) >> 0)
            obj = cp.trace(Z)
        else:
            obj = cp.trace(sd.B1.T @ P @ sd.B1)
        self.sdp = SDP(cp.Problem(cp.Minimize(obj), cons), solver=solver, settings=settings,
                       name=mode.upper())

    def set_point(self, X: np.ndarray, alpha: float | None = None) -> None:
        """Linearise at ``X`` (scaled)."""
        F, H = linearisation(self.sd, X)
        self.eps.value = self.margin * self.sd.lmi_scale(X)
        self.F.value = F
        self.H.value = H
        if self.X is not None:
            self.X.value = 0.5 * (X + X.T)
        if self.alpha is not None:
            self.alpha.value = 0.0 if alpha is None else float(alpha)

    def solution(self) -> tuple[np.ndarray, np.ndarray]:
        """``(G~, P~)`` of the current solution."""
        Ps = np.asarray(self.P.value, dtype=float)
        return self.sd.gain_of(theta_value(self.theta, self.sd.k)), 0.5 * (Ps + Ps.T)


