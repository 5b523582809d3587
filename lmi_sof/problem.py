"""The static-output-feedback problem: plant, weights, setting and gain structure.

Every problem is stored in one canonical H2 form (COMPleib-like, but with the
control law ``u = -G y``)::

    dx/dt = A x + B1 w + B u
    z     = C1 x + D11 w + D12 u          (weighted performance, z'z is the cost)
    y     = C x  + D21 w + Dyu u

with ``w`` unit-intensity white noise (stochastic setting) or a unit impulse
vector (deterministic setting: initial state and impulsive disturbances of
second moment ``M``). The formulation follows F. Fonte, *Active Gust Alleviation
for a Regional Aircraft through Static Output Feedback* (MSc thesis, Politecnico di
Milano), chapter 3. The cost is

.. math:: J(\\hat G) = \\operatorname{tr}(P W_3) = \\|T_{zw}\\|_2^2,

**without** the factor 1/2 used in that thesis: ``J`` is the squared H2 norm,
and for the LQ form ``J = tr(P X0)`` with ``A_cl' P + P A_cl + Q + C'G'RGC = 0``.

The physical gain ``Ĝ`` (``u = -Ĝ y``) and the transformed gain
``G = (I + Ĝ Dyu)^{-1} Ĝ`` (the loop closed through ``y = C x + Dyu u``) give
``A_cl = A - B G C``. Gain
structure (zeros forced in ``Ĝ``) and the finite-cost condition
``D11 - D12 G D21 = 0`` are expressed as an affine parametrisation
``vec(Ĝ) = g0 + N θ`` of the admissible gains.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ._validate import as_mask, as_matrix, check_choice, check_psd, psd_sqrt
from .errors import (
    DiscreteTimeError,
    InputTypeError,
    NotStabilizingError,
    ShapeError,
    UnsupportedProblemError,
)
from .plant import Plant
from .stability import StabilityMargin, stability_margin

__all__ = ["SOFProblem", "GainParametrization", "ClosedLoop", "closed_loop_weights",
           "ADMISSIBLE_RTOL"]

_FEED_TOL = 1e-9

#: Tolerance of "G is on the admissible gain set": the distance of ``G`` from the set
#: (Frobenius), relative to ``max(||G||, ||g0||)``. Projecting onto the set costs a few
#: ulps (``N`` is orthonormal), so 1e-8 is far above rounding and far below a real
#: violation (a masked entry set to a value, a gain that breaks D11 - D12 G D21 = 0).
ADMISSIBLE_RTOL = 1e-8


@dataclass(frozen=True)
class ClosedLoop:
    """The closed loop of a transformed gain ``G`` (``A_cl = A - B G C``).

    Attributes
    ----------
    A_cl : (n, n) ndarray
    F1 : (r, n) ndarray
        Performance output map ``C1 - D12 G C``; ``W1 = F1'F1`` weights the state.
    F3 : (n, q) ndarray
        Disturbance input map ``B1 - B G D21``; ``W3 = F3 F3'``.
    """

    A_cl: np.ndarray
    F1: np.ndarray
    F3: np.ndarray

    @property
    def W1(self) -> np.ndarray:
        """``F1'F1 = Qxx - Qxu G C - C'G'Qxu' + C'G'Quu G C`` (exactly symmetric PSD)."""
        return self.F1.T @ self.F1

    @property
    def W3(self) -> np.ndarray:
        """``F3 F3' = Sxx - B G Syx - Syx'G'B' + B G Syy G'B'`` (exactly symmetric PSD)."""
        return self.F3 @ self.F3.T


def closed_loop_weights(data, G: np.ndarray) -> ClosedLoop:
    """``A_cl``, ``F1``, ``F3`` (and ``W1``, ``W3``) of the **transformed** gain ``G``.

    ``data`` is anything with the canonical fields ``A, B, C, B1, C1, D12, D21`` (an
    :class:`SOFProblem` or a scaled copy of its data). The weights are formed as
    ``F1'F1`` and ``F3 F3'`` (completion of the squares), so they are symmetric
    positive semidefinite by construction, unlike the expanded four-term sums.
    """
    G = np.asarray(G, dtype=float)
    BG = data.B @ G
    return ClosedLoop(A_cl=data.A - BG @ data.C, F1=data.C1 - data.D12 @ G @ data.C,
                      F3=data.B1 - BG @ data.D21)


@dataclass(frozen=True)
class GainParametrization:
    """Affine set of admissible physical gains, ``vec(Ĝ) = g0 + N θ`` (row-major vec).

    Attributes
    ----------
    g0 : (m*p,) ndarray
        A particular admissible gain (zero where no feedthrough pins the gain).
    N : (m*p, k) ndarray
        Orthonormal basis of the free directions (columns of the identity for a
        plain structure mask).
    shape : (m, p)
    infinite_reason : str or None
        Why no admissible gain has a finite cost (``None`` if one has).
    """

    g0: np.ndarray
    N: np.ndarray
    shape: tuple[int, int]
    infinite_reason: str | None = None

    @property
    def size(self) -> int:
        """Number of free parameters ``k``."""
        return self.N.shape[1]

    def gain(self, theta: np.ndarray) -> np.ndarray:
        """Physical gain ``Ĝ`` (m x p) for parameters ``theta``."""
        return (self.g0 + self.N @ np.asarray(theta, dtype=float)).reshape(self.shape)

    def params(self, G: np.ndarray) -> np.ndarray:
        """Parameters of the admissible gain closest to ``G`` (orthogonal projection)."""
        return self.N.T @ (np.asarray(G, dtype=float).ravel() - self.g0)

    def residual(self, G: np.ndarray) -> float:
        """Distance of ``G`` from the admissible affine set (Frobenius)."""
        return float(np.linalg.norm(self.gain(self.params(G)) - np.asarray(G)))

    def relative_residual(self, G: np.ndarray) -> float:
        """:meth:`residual` relative to ``max(||G||, ||g0||)`` (0 for ``G = 0`` admissible)."""
        res = self.residual(G)
        scale = max(float(np.linalg.norm(G)), float(np.linalg.norm(self.g0)))
        if res == 0.0:
            return 0.0
        return res / scale if scale > 0 else np.inf

    def contains(self, G: np.ndarray) -> bool:
        """Whether ``G`` is admissible to :data:`ADMISSIBLE_RTOL` (relative)."""
        return self.relative_residual(G) <= ADMISSIBLE_RTOL


@dataclass(frozen=True, eq=False)
class SOFProblem:
    """A static-output-feedback LQ/H2 problem in canonical form (see module docstring).

    Use the constructors :meth:`from_plant`, :meth:`lq`, :meth:`from_compleib`,
    :meth:`from_statespace`, :meth:`state_feedback` and :meth:`state_estimation`
    rather than the raw fields.

    Attributes
    ----------
    A, B, C, B1, C1, D11, D12, D21, Dyu : ndarray
        Canonical H2 data.
    mask : (m, p) bool ndarray
        ``True`` where the physical gain entry is free, ``False`` where it is zero.
    setting : {"stochastic", "deterministic", "lq"}
    name : str
    feedthrough : {"exact", "ignore"}
        ``"exact"``: ``J`` is the true squared H2 norm, finite only where the
        closed-loop feedthrough ``D11 - D12 G D21`` vanishes (that condition
        restricts the admissible gains). ``"ignore"``: the thesis'
        convention, the H2 norm of the strictly proper part
        ``(C1 - D12 G C)(sI - A_cl)^{-1}(B1 - B G D21)``: direct terms such as white
        measurement noise passed to ``u`` are left out of the cost.
    plant : Plant or None
        The physical plant, when the problem was built from one.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    B1: np.ndarray
    C1: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    Dyu: np.ndarray
    mask: np.ndarray
    setting: str = "stochastic"
    feedthrough: str = "exact"
    name: str = ""
    plant: Plant | None = None
    meta: dict = field(default_factory=dict)
    # set by derived problems (shift, weights, regularisation): same admissible gain set
    _parametrization: GainParametrization | None = field(default=None, repr=False,
                                                          compare=False)

    def __post_init__(self):
        A = as_matrix("A", self.A, (None, None))
        n = A.shape[0]
        if A.shape[1] != n:
            raise ShapeError("A", (n, n), A.shape, "A must be square")
        if n == 0:
            raise ShapeError("A", (None, None), A.shape, "the problem has no state (n = 0)")
        B = as_matrix("B", self.B, (n, None))
        C = as_matrix("C", self.C, (None, n))
        m, p = B.shape[1], C.shape[0]
        B1 = as_matrix("B1", self.B1, (n, None))
        q = B1.shape[1]
        C1 = as_matrix("C1", self.C1, (None, n))
        r = C1.shape[0]
        fields = {
            "A": A, "B": B, "C": C, "B1": B1, "C1": C1,
            "D11": as_matrix("D11", self.D11, (r, q), default_zero=True),
            "D12": as_matrix("D12", self.D12, (r, m), default_zero=True),
            "D21": as_matrix("D21", self.D21, (p, q), default_zero=True),
            "Dyu": as_matrix("Dyu", self.Dyu, (p, m), default_zero=True),
        }
        fields["mask"] = as_mask("mask", self.mask, (m, p))
        check_choice("setting", self.setting, ("stochastic", "deterministic", "lq"))
        check_choice("feedthrough", self.feedthrough, ("exact", "ignore"))
        for key, val in fields.items():
            val.setflags(write=False)
            object.__setattr__(self, key, val)
        if m == 0 or p == 0:
            raise ShapeError("G", (m, p), (m, p), "the gain has no entries (m = 0 or p = 0)")
        if self._parametrization is not None:
            self.__dict__["parametrization"] = self._parametrization
        _ = self.parametrization  # fail early on unsupported combinations

    # ------------------------------------------------------------- sizes
    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def m(self) -> int:
        """Number of controls (rows of G)."""
        return self.B.shape[1]

    @property
    def p(self) -> int:
        """Number of measurements (columns of G)."""
        return self.C.shape[0]

    @property
    def gain_shape(self) -> tuple[int, int]:
        """Shape ``(m, p)`` of the gain."""
        return (self.m, self.p)

    # ------------------------------------------------ quadratic-form data
    @cached_property
    def Qxx(self) -> np.ndarray:
        """State weight ``C1'C1`` (Q_xx)."""
        return self.C1.T @ self.C1

    @cached_property
    def Qxu(self) -> np.ndarray:
        """Cross weight ``C1'D12`` (Q_xu)."""
        return self.C1.T @ self.D12

    @cached_property
    def Quu(self) -> np.ndarray:
        """Control weight ``D12'D12`` (Q_uu)."""
        return self.D12.T @ self.D12

    @cached_property
    def Sxx(self) -> np.ndarray:
        """Input covariance / initial-state moment ``B1 B1'`` (S_xx)."""
        return self.B1 @ self.B1.T

    @cached_property
    def Syx(self) -> np.ndarray:
        """Measurement-state correlation ``D21 B1'`` (S_yx)."""
        return self.D21 @ self.B1.T

    @cached_property
    def Syy(self) -> np.ndarray:
        """Measurement-noise covariance ``D21 D21'`` (S_yy)."""
        return self.D21 @ self.D21.T

    @property
    def has_dyu(self) -> bool:
        """Whether the measurement has a control feedthrough ``Dyu != 0``."""
        return bool(np.any(self.Dyu))

    # ------------------------------------------------------ structure
    @cached_property
    def parametrization(self) -> GainParametrization:
        """The affine set of admissible physical gains (structure + finite cost)."""
        m, p = self.gain_shape
        free = np.flatnonzero(self.mask.ravel())
        # D11 - D12 G D21 = 0, row-major vec: vec(D12 G D21) = kron(D12, D21') vec(G)
        K = np.kron(self.D12, self.D21.T)[:, free]
        rhs = self.D11.ravel()
        scale = max(1.0, np.abs(self.D12).max(initial=0) * np.abs(self.D21).max(initial=0))
        trivial = self.feedthrough == "ignore" or not np.any(np.abs(K) > _FEED_TOL * scale)
        if trivial:
            g0_free, basis = np.zeros(free.size), np.eye(free.size)
            reason = None
            if self.feedthrough == "exact" and np.abs(rhs).max(initial=0.0) > _FEED_TOL:
                reason = ("the closed loop has a direct feedthrough D11 - D12 G D21 = D11 != 0 "
                          "that no gain can cancel: the H2 cost is infinite")
        else:
            if self.has_dyu:
                raise UnsupportedProblemError(
                    "Dyu != 0 together with a gain-dependent feedthrough D12 G D21 is not "
                    "supported: the finite-cost condition is linear in the transformed gain, "
                    "not in the physical gain"
                )
            # the null space needs all of Vt; U is only needed in full when it is small
            U, s, Vt = np.linalg.svd(K, full_matrices=K.shape[0] < K.shape[1])
            rank = int(np.sum(s > _FEED_TOL * max(1.0, s[0])))
            g0_free = Vt[:rank].T @ ((U[:, :rank].T @ rhs) / s[:rank])
            basis = Vt[rank:].T
            res = np.linalg.norm(K @ g0_free - rhs)
            reason = None
            if res > 1e-8 * max(1.0, np.linalg.norm(rhs)):
                reason = (f"no admissible gain makes D11 - D12 G D21 = 0 (least-squares residual "
                          f"{res:.3g}): the H2 cost is infinite")
        g0 = np.zeros(m * p)
        g0[free] = g0_free
        N = np.zeros((m * p, basis.shape[1]))
        N[free] = basis
        return GainParametrization(g0=g0, N=N, shape=(m, p), infinite_reason=reason)

    @property
    def infinite_cost_reason(self) -> str | None:
        """Why the cost is infinite for every gain, or ``None`` if a finite cost is possible."""
        return self.parametrization.infinite_reason

    @property
    def n_free(self) -> int:
        """Number of free gain parameters."""
        return self.parametrization.size

    # ---------------------------------------------------- Dyu transform
    def transformed_gain(self, G_hat: np.ndarray) -> np.ndarray:
        """``G = (I + Ĝ Dyu)^{-1} Ĝ``; raises if ``I + Ĝ Dyu`` is singular."""
        G_hat = self.check_gain(G_hat)
        if not self.has_dyu:
            return G_hat
        M = np.eye(self.m) + G_hat @ self.Dyu
        if np.linalg.cond(M) > 1e12:
            raise NotStabilizingError("I + Ĝ Dyu is singular: the loop is not well posed")
        return np.linalg.solve(M, G_hat)

    def physical_gain(self, G: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`transformed_gain`: ``Ĝ = G (I - Dyu G)^{-1}``."""
        G = np.asarray(G, dtype=float)
        if not self.has_dyu:
            return G
        M = np.eye(self.p) - self.Dyu @ G
        return np.linalg.solve(M.T, G.T).T

    def check_gain(self, G, name: str = "G") -> np.ndarray:
        """Validate a physical gain's shape and finiteness."""
        return as_matrix(name, G, self.gain_shape)

    def is_admissible(self, G_hat) -> bool:
        """Whether the physical gain respects the mask and the finite-cost condition.

        The one test of the package: distance from the admissible affine set relative
        to the size of the gain, at most :data:`ADMISSIBLE_RTOL`.
        """
        return self.parametrization.contains(self.check_gain(G_hat))

    def check_admissible(self, G_hat, name: str = "G") -> np.ndarray:
        """:meth:`is_admissible` or a :class:`~lmi_sof.errors.ShapeError` naming the gain."""
        G_hat = self.check_gain(G_hat, name)
        rel = self.parametrization.relative_residual(G_hat)
        if rel > ADMISSIBLE_RTOL:
            raise ShapeError(name, self.gain_shape, np.shape(G_hat),
                             f"{name} is off the admissible gain set by {rel:.3g} relative "
                             f"(> {ADMISSIBLE_RTOL:g}; structure mask zeros or the finite-cost "
                             "condition D11 - D12 G D21 = 0)")
        return G_hat

    def closed_loop(self, G_hat: np.ndarray) -> ClosedLoop:
        """``A_cl``, ``F1``, ``F3``, ``W1``, ``W3`` of a physical gain (see closed_loop_weights)."""
        return closed_loop_weights(self, self.transformed_gain(G_hat))

    def closed_loop_matrix(self, G_hat: np.ndarray) -> np.ndarray:
        """``A - B G C`` with the transformed gain."""
        return self.A - self.B @ self.transformed_gain(G_hat) @ self.C

    def stability(self, G_hat: np.ndarray):
        """:class:`~lmi_sof.stability.StabilityMargin` of the closed loop of ``G_hat``.

        An ill-posed loop (``I + Ĝ Dyu`` singular) is reported unstable.
        """
        try:
            A_cl = self.closed_loop_matrix(G_hat)
        except NotStabilizingError:
            return StabilityMargin(np.inf, np.inf, False, False)
        return stability_margin(A_cl)

    def closed_loop_statespace(self, G_hat: np.ndarray):
        """The closed loop from ``w`` to ``z`` as a python-control ``StateSpace``."""
        import control

        G = self.transformed_gain(G_hat)
        return control.ss(self.A - self.B @ G @ self.C, self.B1 - self.B @ G @ self.D21,
                          self.C1 - self.D12 @ G @ self.C, self.D11 - self.D12 @ G @ self.D21)

    def with_mask(self, mask) -> SOFProblem:
        """A copy of this problem with another structure mask (``True`` = free entry)."""
        return self._replace(mask=mask)  # checked by the constructor (0/1 or booleans)

    def _replace(self, **changes) -> SOFProblem:
        keys = ("A", "B", "C", "B1", "C1", "D11", "D12", "D21", "Dyu", "mask", "setting",
                "feedthrough", "name", "plant", "meta")
        kw = {k: getattr(self, k) for k in keys}
        if "mask" not in changes:
            # derived problems (shift, weights, regularisation) keep the same admissible gain
            # set; sharing the basis keeps θ meaning the same gain in both (and skips the SVD)
            kw["_parametrization"] = self.parametrization
        kw.update(changes)
        return SOFProblem(**kw)

    def shifted(self, sigma: float) -> SOFProblem:
        """The problem with ``A - sigma I`` (shift homotopy)."""
        return self._replace(A=self.A - sigma * np.eye(self.n))

    def regularized(self, eps: float = 1e-2) -> SOFProblem:
        """The problem with ``Qxx + e_q I`` and ``Sxx + e_s I`` (``e`` relative to mean diagonals).

        With singular ``Sxx`` (or ``Qxx``) the cost can stay finite up to the
        boundary of the stabilising set, so an optimum may have no stability
        margin; the regularised cost tends to infinity at the boundary. Used by
        the continuation stages, never for the reported optimum.
        """
        n = self.n
        e_q = eps * max(float(np.trace(self.Qxx)) / n, 1e-12)
        e_s = eps * max(float(np.trace(self.Sxx)) / n, 1e-12)
        q = self.B1.shape[1]
        return self._replace(
            B1=np.hstack([self.B1, np.sqrt(e_s) * np.eye(n)]),
            D21=np.hstack([self.D21, np.zeros((self.p, n))]),
            C1=np.vstack([self.C1, np.sqrt(e_q) * np.eye(n)]),
            D12=np.vstack([self.D12, np.zeros((n, self.m))]),
            D11=np.block([[self.D11, np.zeros((self.D11.shape[0], n))],
                          [np.zeros((n, q)), np.zeros((n, n))]]))

    def with_control_weight(self, rho: float) -> SOFProblem:
        """The problem with the control part of the cost scaled: ``Quu -> Quu + (rho-1) Quu``.

        Scales ``D12`` by ``sqrt(rho)`` only in the rows that weight ``u`` alone
        (rows where ``C1`` and ``D11`` are zero) — used by weight continuation.
        """
        rows = ~(np.any(self.C1, axis=1) | np.any(self.D11, axis=1))
        D12 = self.D12.copy()
        if not rows.any():  # no pure control rows: add one
            extra = psd_sqrt(self.Quu) * np.sqrt(max(rho - 1.0, 0.0))
            return self._replace(
                C1=np.vstack([self.C1, np.zeros((self.m, self.n))]),
                D11=np.vstack([self.D11, np.zeros((self.m, self.D11.shape[1]))]),
                D12=np.vstack([D12, extra]))
        D12[rows] *= np.sqrt(rho)
        return self._replace(D12=D12)

    # ------------------------------------------------------ constructors
    @classmethod
    def from_plant(
        cls,
        plant: Plant,
        *,
        setting: str = "stochastic",
        Wzz=None,
        Wuu=None,
        Wdd=None,
        Wdn=None,
        Wnn=None,
        Mxx=None,
        Mxd=None,
        Mxn=None,
        mask=None,
        feedthrough: str = "exact",
        name: str = "",
    ) -> SOFProblem:
        """SOF problem from a partitioned plant, its weights and its disturbance model.

        Parameters
        ----------
        plant : Plant
        setting : {"stochastic", "deterministic"}
            Stochastic: ``[d; n]`` white noise with covariance
            ``[[Wdd, Wdn], [Wdn', Wnn]]``. Deterministic: initial
            state and impulses ``[x0; d; n]`` with second moment
            ``[[Mxx, Mxd, Mxn], [., Wdd, Wdn], [., ., Wnn]]`` (``Wdd`` etc. play the
            role of ``Mdd``...); ``Mxx`` defaults to the identity.
        Wzz, Wuu : array_like, optional
            Output and control weights of ``J = E[z'Wzz z + u'Wuu u]``; default
            identity (``Wuu`` identity too).
        Wdd, Wdn, Wnn : array_like, optional
            Disturbance / noise covariances; default ``Wdd = I``, ``Wnn = I``, ``Wdn = 0``.
        mask : (m, p) bool array_like, optional
            ``True`` where the physical gain entry is free.
        feedthrough : {"exact", "ignore"}
            See :class:`SOFProblem`. With measurement noise and a control weight,
            ``"exact"`` pins the gain to zero (white noise fed straight to ``u`` has
            infinite power); ``"ignore"`` leaves such direct terms out of the cost.
        """
        if not isinstance(plant, Plant):
            raise InputTypeError(f"plant must be an lmi_sof.Plant, got {type(plant).__name__}")
        check_choice("setting", setting, ("stochastic", "deterministic"))
        check_choice("feedthrough", feedthrough, ("exact", "ignore"))
        n, m, md, mn, r = plant.n, plant.m, plant.md, plant.mn, plant.r
        Wzz = check_psd("Wzz", as_matrix("Wzz", np.eye(r) if Wzz is None else Wzz, (r, r)))
        Wuu = check_psd("Wuu", as_matrix("Wuu", np.eye(m) if Wuu is None else Wuu, (m, m)))
        Wdd = as_matrix("Wdd", np.eye(md) if Wdd is None else Wdd, (md, md))
        Wnn = as_matrix("Wnn", np.eye(mn) if Wnn is None else Wnn, (mn, mn))
        Wdn = as_matrix("Wdn", Wdn, (md, mn), default_zero=True)
        if setting == "stochastic":
            W = check_psd("[[Wdd, Wdn], [Wdn', Wnn]]", np.block([[Wdd, Wdn], [Wdn.T, Wnn]]))
            Bw = np.hstack([plant.Bd, np.zeros((n, mn))])
            Dyw = np.hstack([plant.Dyd, plant.Dyn])
            Dzw = np.hstack([plant.Dzd, np.zeros((r, mn))])
        elif setting == "deterministic":
            Mxx = as_matrix("Mxx", np.eye(n) if Mxx is None else Mxx, (n, n))
            Mxd = as_matrix("Mxd", Mxd, (n, md), default_zero=True)
            Mxn = as_matrix("Mxn", Mxn, (n, mn), default_zero=True)
            W = check_psd("M (moments of [x0; d; n])",
                          np.block([[Mxx, Mxd, Mxn], [Mxd.T, Wdd, Wdn], [Mxn.T, Wdn.T, Wnn]]))
            Bw = np.hstack([np.eye(n), plant.Bd, np.zeros((n, mn))])
            Dyw = np.hstack([np.zeros((plant.p, n)), plant.Dyd, plant.Dyn])
            Dzw = np.hstack([np.zeros((r, n)), plant.Dzd, np.zeros((r, mn))])
        else:
            check_choice("setting", setting, ("stochastic", "deterministic"))
        Wh, Zh, Uh = psd_sqrt(W), psd_sqrt(Wzz), psd_sqrt(Wuu)
        C1 = np.vstack([Zh @ plant.Cz, np.zeros((m, n))])
        D12 = np.vstack([Zh @ plant.Dzu, Uh])
        D11 = np.vstack([Zh @ Dzw @ Wh, np.zeros((m, Wh.shape[1]))])
        return cls(A=plant.A, B=plant.Bu, C=plant.Cy, B1=Bw @ Wh, C1=C1, D11=D11, D12=D12,
                   D21=Dyw @ Wh, Dyu=plant.Dyu, mask=mask, setting=setting,
                   feedthrough=feedthrough, name=name, plant=plant)

    @classmethod
    def lq(cls, A, B, C, Q, R, X0, *, N=None, mask=None, name: str = "") -> SOFProblem:
        """Classic LQ form: ``u = -G y``, ``y = C x``, ``J = tr(P X0)`` (no factor 1/2).

        ``A_cl' P + P A_cl + Q - N G C - C'G'N' + C'G'RGC = 0`` with ``A_cl = A - B G C``,
        i.e. ``J = E ∫ x'Qx + 2x'Nu + u'Ru dt`` over ``x(0)`` with ``E[x0 x0'] = X0``.

        Raises
        ------
        WeightError
            ``Q``, ``X0`` not positive semidefinite, ``R`` not positive definite, or
            the joint weight ``[[Q, N], [N', R]]`` indefinite.
        """
        A = as_matrix("A", A, (None, None))
        if A.shape[0] != A.shape[1]:
            raise ShapeError("A", (A.shape[0], A.shape[0]), A.shape, "A must be square")
        n = A.shape[0]
        B = as_matrix("B", B, (n, None))
        m = B.shape[1]
        C = as_matrix("C", C, (None, n))
        Q = check_psd("Q", as_matrix("Q", Q, (n, n)))
        R = check_psd("R", as_matrix("R", R, (m, m)), strict=True)
        X0 = check_psd("X0", as_matrix("X0", X0, (n, n)))
        N = as_matrix("N", N, (n, m), default_zero=True)
        joint = check_psd("[[Q, N], [N', R]]", np.block([[Q, N], [N.T, R]]))
        F = psd_sqrt(joint)
        return cls(A=A, B=B, C=C, B1=psd_sqrt(X0), C1=F[:, :n], D11=None, D12=F[:, n:],
                   D21=np.zeros((C.shape[0], n)), Dyu=None, mask=mask, setting="lq",
                   name=name, meta={"Q": Q, "R": R, "N": N, "X0": X0})

    @classmethod
    def from_compleib(cls, A, B1, B, C1, C, D11, D12, D21, *, mask=None,
                      name: str = "") -> SOFProblem:
        """COMPleib form ``dx = Ax + B1 w + B u, z = C1 x + D11 w + D12 u, y = C x + D21 w``.

        COMPleib writes ``u = F y``; here ``u = -G y``, so ``G = -F``.
        """
        return cls(A=A, B=B, C=C, B1=B1, C1=C1, D11=D11, D12=D12, D21=D21, Dyu=None,
                   mask=mask, setting="stochastic", name=name)

    @classmethod
    def from_statespace(cls, sys, *, controls, measurements, performance=None,
                        disturbances=(), noises=(), **weights) -> SOFProblem:
        """From a python-control ``StateSpace`` with input/output index partitions.

        See :meth:`Plant.from_statespace` for the partitions and :meth:`from_plant`
        for ``weights`` (``setting``, ``Wzz``, ``Wuu``, ``Wdd``, ... ``mask``, ``name``).
        """
        if getattr(sys, "dt", 0) not in (0, None):
            raise DiscreteTimeError(
                f"the StateSpace has sampling time dt={sys.dt}; a continuous-time plant is needed"
            )
        plant = Plant.from_statespace(sys, controls=controls, measurements=measurements,
                                      performance=performance, disturbances=disturbances,
                                      noises=noises)
        return cls.from_plant(plant, **weights)

    @classmethod
    def state_feedback(cls, A, Bu, Bd, Cz, Dzu=None, Dzd=None, **weights) -> SOFProblem:
        """State feedback: ``Cy = I``, ``u = -G x``."""
        A = as_matrix("A", A, (None, None))
        plant = Plant(A=A, Bu=Bu, Bd=Bd, Cy=np.eye(A.shape[0]), Cz=Cz, Dzu=Dzu, Dzd=Dzd)
        return cls.from_plant(plant, **weights)

    @classmethod
    def state_estimation(cls, A, Cy, Bd, Dyd=None, Dyn=None, **weights) -> SOFProblem:
        """State estimation: the observer error ``e' = (A - L Cy) e + ...``.

        The observer gain ``L`` is the SOF gain of the plant with ``Bu = I`` and
        ``Cz = I`` (``z = e``), with no control weight (``Wuu = 0``) by default.
        The cost is the trace of the (weighted) error covariance.
        """
        A = as_matrix("A", A, (None, None))
        n = A.shape[0]
        plant = Plant(A=A, Bu=np.eye(n), Bd=Bd, Cy=Cy, Dyd=Dyd, Dyn=Dyn, Cz=np.eye(n),
                      Dzu=np.zeros((n, n)))
        weights.setdefault("Wuu", np.zeros((n, n)))
        return cls.from_plant(plant, **weights)

    # --------------------------------------------------------- helpers
    def describe(self) -> str:
        """One-line summary."""
        free = self.n_free
        return (f"SOFProblem {self.name or '(unnamed)'}: n={self.n}, m={self.m}, p={self.p}, "
                f"setting={self.setting}, free gain parameters={free}"
                + (", Dyu != 0" if self.has_dyu else ""))

    def __repr__(self) -> str:
        return f"<{self.describe()}>"

