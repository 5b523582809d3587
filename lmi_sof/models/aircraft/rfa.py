"""Rational function approximations of the generalized aerodynamic forces (thesis §2.6).

All fits are in the Laplace variable ``p = s b / V`` sampled at ``p = i k``:

* :func:`fit_roger` — Roger, ``Q(p) = A0 + A1 p + A2 p^2 + sum_l D_l p / (p + beta_l)``;
* :func:`fit_minimum_state` — Karpel minimum state, ``... + D (pI - R)^-1 E p``;
* :func:`fit_quasi_steady` — the quasi-steady polynomial ``A0 + A1 p + A2 p^2`` (thesis §2.6.1).

Low-frequency constraints: ``Q(0) = A0`` exactly and the slope ``dQ/dp(0)``
(from the DLM run at k = 0.001) exactly, enforced by elimination of ``A1``. Without the slope
constraint a plain least-squares Roger fit can put a spurious unstable real root into the
aeroelastic state matrix.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RationalFit", "fit_roger", "fit_minimum_state", "fit_quasi_steady",
           "fit_delayed_roger", "default_lags"]


@dataclass(frozen=True)
class RationalFit:
    """A fitted rational approximation of ``Q(ik)`` (rows x cols).

    Attributes
    ----------
    kind : {"roger", "minimum_state", "quasi_steady"}
    poly : (n_poly, rows, cols) real, the coefficients of ``p^0, p^1, p^2, ...``
    betas : (n_lag,) lag roots (reduced); empty for quasi-steady
    D : Roger: (n_lag, rows, cols); minimum state: (rows, n_lag)
    E : minimum state only, (n_lag, cols)
    k : (nk,) the reduced frequencies of the data
    rel_error : (nk,) ``||fit - Q||_F / max_k ||Q||_F`` per k
    """

    kind: str
    poly: np.ndarray
    betas: np.ndarray
    D: np.ndarray
    E: np.ndarray | None
    k: np.ndarray
    rel_error: np.ndarray

    @property
    def n_lag_states_per_column(self) -> int:
        """Roger lag states per input column (0 for the other kinds)."""
        return len(self.betas) if self.kind == "roger" else 0

    def __call__(self, p: np.ndarray | complex) -> np.ndarray:
        """Evaluate the approximation at complex reduced Laplace values ``p``."""
        p = np.atleast_1d(np.asarray(p, complex))
        out = sum(c[None] * p[:, None, None] ** i for i, c in enumerate(self.poly))
        if self.kind == "roger":
            for b, Dl in zip(self.betas, self.D, strict=True):
                out = out + Dl[None] * (p / (p + b))[:, None, None]
        elif self.kind == "minimum_state":
            for j, b in enumerate(self.betas):
                out = out + np.outer(self.D[:, j], self.E[j])[None] * (p / (p + b))[:, None,
                                                                                    None]
        return out


def default_lags(n_lag: int, k_max: float = 3.0, k_min: float = 0.1) -> np.ndarray:
    """Geometrically spaced lag roots between ``k_min`` and ``k_max``."""
    if n_lag == 1:
        return np.array([np.sqrt(k_min * k_max)])
    return np.geomspace(k_min, k_max, n_lag)


def _prepare(Q: np.ndarray, k: np.ndarray, i_slope: int | None):
    k = np.asarray(k, float)
    Q = np.asarray(Q, complex)
    i0 = int(np.argmin(np.abs(k)))
    if abs(k[i0]) > 1e-12:
        raise ValueError("the data must contain k = 0 (A0 = Q(0) is imposed exactly)")
    A0 = Q[i0].real
    if i_slope is None:
        pos = np.flatnonzero(k > 0)
        i_slope = int(pos[np.argmin(k[pos])])
    # dQ/dp at p = 0 from the smallest positive k: Q(ik) ~ A0 + (dQ/dp) i k
    S = (Q[i_slope] - A0).imag / k[i_slope]
    return k, Q, A0, S


def _errors(fit_vals: np.ndarray, Q: np.ndarray) -> np.ndarray:
    nrm = np.linalg.norm(Q.reshape(len(Q), -1), axis=1)
    return np.linalg.norm((fit_vals - Q).reshape(len(Q), -1), axis=1) / nrm.max()


def fit_roger(Q: np.ndarray, k: np.ndarray, betas: np.ndarray, *, n_poly: int = 3,
              match_slope: bool = True) -> RationalFit:
    """Constrained Roger fit of ``Q(ik)`` (nk, rows, cols).

    Parameters
    ----------
    Q : (nk, rows, cols) complex
        Data at reduced frequencies ``k`` (must include k = 0).
    k : (nk,) array
    betas : (n_lag,) array
        Lag roots (reduced, > 0).
    n_poly : {1, 2, 3}
        Polynomial terms kept: ``A0`` (1), ``+ A1 p`` (2), ``+ A2 p^2`` (3).
    match_slope : bool
        Impose ``dQ/dp(0)`` exactly (needs ``n_poly >= 2``).

    Returns
    -------
    RationalFit
    """
    k, Q, A0, S = _prepare(Q, k, None)
    betas = np.asarray(betas, float)
    if np.any(betas <= 0):
        raise ValueError("lag roots must be positive")
    p = 1j * k
    rows, cols = Q.shape[1:]
    slope = match_slope and n_poly >= 2
    Y = Q - A0[None]
    basis = []
    if slope:
        Y = Y - p[:, None, None] * S[None]
        if n_poly >= 3:
            basis.append(p ** 2)
        basis += [p / (p + b) - p / b for b in betas]
    else:
        basis += [p ** i for i in range(1, n_poly)]
        basis += [p / (p + b) for b in betas]
    B = np.stack(basis, axis=1)                          # (nk, nb)
    X = np.zeros((B.shape[1], rows, cols))
    Ab = np.vstack([B.real, B.imag])
    for r in range(rows):
        Yr = np.vstack([Y[:, r].real, Y[:, r].imag])     # (2nk, cols)
        X[:, r] = np.linalg.lstsq(Ab, Yr, rcond=None)[0]
    nl = len(betas)
    D = X[-nl:] if nl else np.zeros((0, rows, cols))
    if slope:
        A2 = X[0] if n_poly >= 3 else None
        A1 = S - sum(Dl / b for Dl, b in zip(D, betas, strict=True)) if nl else S.copy()
        poly = [A0, A1] + ([A2] if A2 is not None else [])
    else:
        poly = [A0] + [X[i] for i in range(n_poly - 1)]
    fit = RationalFit("roger", np.array(poly), betas, D, None, k, np.zeros(len(k)))
    return RationalFit("roger", fit.poly, betas, D, None, k, _errors(fit(p), Q))


def fit_quasi_steady(Q: np.ndarray, k: np.ndarray, *, k_max: float | np.ndarray = 0.5,
                     n_poly: int = 3, match_slope: bool = True) -> RationalFit:
    """Quasi-steady polynomial ``A0 + A1 p + A2 p^2`` (the thesis' second-order approximation).

    ``A0 = Q(0)`` exactly. With ``match_slope`` the damping term is the exact low-frequency
    slope ``A1 = dQ/dp(0)`` (from the smallest positive k) and only ``A2`` is fitted (to the
    real part, the apparent mass); without it ``A1, A2`` are least squares over
    ``k <= k_max``. A least-squares ``A1`` misplaces the pitch damping of the rigid aircraft
    (the short-period pair splits into two real roots, one unstable at +0.5 1/s): the exact
    slope keeps the flight-mechanics roots right.

    Parameters
    ----------
    Q : (nk, rows, cols) complex
    k : (nk,) array (must include 0)
    k_max : float or (cols,) array
        Highest reduced frequency fitted, one value or one per column (the thesis fits each
        column up to the reduced frequency of its own mode).
    n_poly : {1, 2, 3}
        Terms kept (2: no apparent-mass term; 1: the steady value only).
    match_slope : bool
        Impose ``A1 = dQ/dp(0)`` exactly.
    """
    k, Q, A0, S = _prepare(Q, k, None)
    rows, cols = Q.shape[1:]
    kmax = np.broadcast_to(np.asarray(k_max, float), (cols,))
    X = np.zeros((n_poly - 1, rows, cols))
    Y = Q - A0[None]
    for c in range(cols):
        sel = (k > 0) & (k <= kmax[c])
        if not np.any(sel):
            sel = k == k[k > 0].min()
        p = 1j * k[sel]
        if n_poly == 1:
            continue
        if match_slope:
            X[0, :, c] = S[:, c]
            if n_poly >= 3:
                # Re Q - A0 = -A2 k^2 (the slope term is imaginary on the axis)
                k2 = k[sel] ** 2
                X[1, :, c] = -(Y[sel, :, c].real * k2[:, None]).sum(axis=0) / (k2 @ k2)
        else:
            B = np.stack([p ** i for i in range(1, n_poly)], axis=1)
            Ab = np.vstack([B.real, B.imag])
            Yc = Y[sel, :, c]
            X[:, :, c] = np.linalg.lstsq(Ab, np.vstack([Yc.real, Yc.imag]), rcond=None)[0]
    poly = np.concatenate([A0[None], X])
    fit = RationalFit("quasi_steady", poly, np.zeros(0), np.zeros((0, rows, cols)), None, k,
                      np.zeros(len(k)))
    return RationalFit("quasi_steady", poly, fit.betas, fit.D, None, k, _errors(fit(1j * k), Q))


def fit_minimum_state(Q: np.ndarray, k: np.ndarray, betas: np.ndarray, *, n_iter: int = 60,
                      seed: int = 0) -> RationalFit:
    """Karpel minimum-state fit ``A0 + A1 p + A2 p^2 + D (pI - R)^-1 E p``, ``R = -diag(beta)``.

    Alternating least squares on ``D`` (rows x n_lag) and ``E`` (n_lag x cols), with ``A0`` and
    ``dQ/dp(0)`` imposed exactly (``A1 = dQ/dp(0) - D diag(1/beta) E``).

    Parameters
    ----------
    Q : (nk, rows, cols) complex
    k : (nk,) array
    betas : (n_lag,) array
        Lag roots; one aerodynamic state per root (shared by all columns).
    n_iter : int
        Alternations.
    seed : int
        Seed of the random initial ``E``.
    """
    k, Q, A0, S = _prepare(Q, k, None)
    betas = np.asarray(betas, float)
    p = 1j * k
    nk, rows, cols = Q.shape
    nl = len(betas)
    Y = Q - A0[None] - p[:, None, None] * S[None]        # = A2 p^2 + D L(p) E
    L = np.stack([p / (p + b) - p / b for b in betas], axis=1)   # (nk, nl)
    rng = np.random.default_rng(seed)
    E = rng.standard_normal((nl, cols))
    p2 = p ** 2
    for _ in range(n_iter):
        # D-step: for each row r, Y[:, r, :] = A2[r] p^2 + sum_j D[r, j] L_j E[j]
        G = np.concatenate([p2[:, None, None] * np.eye(cols)[None],
                            L[:, :, None] * E[None]], axis=1)     # (nk, cols + nl, cols)
        Gm = np.concatenate([G.real, G.imag], axis=0)              # (2nk, cols+nl, cols)
        Gm = Gm.transpose(0, 2, 1).reshape(-1, cols + nl)          # (2nk*cols, cols+nl)
        Ym = np.concatenate([Y.real, Y.imag], axis=0)              # (2nk, rows, cols)
        sol = np.linalg.lstsq(Gm, Ym.transpose(0, 2, 1).reshape(-1, rows), rcond=None)[0]
        A2, D = sol[:cols].T, sol[cols:].T                          # (rows, cols), (rows, nl)
        # E-step: Y[:, :, c] = A2[:, c] p^2 + D diag(L) E[:, c]
        H = np.concatenate([p2[:, None, None] * np.eye(rows)[None],
                            D[None] * L[:, None, :]], axis=2)       # (nk, rows, rows + nl)
        Hm = np.concatenate([H.real, H.imag], axis=0).reshape(-1, rows + nl)
        sol = np.linalg.lstsq(Hm, Ym.reshape(-1, cols), rcond=None)[0]
        A2, E = sol[:rows], sol[rows:]
        # rebalance D and E (the product is what matters)
        s = np.sqrt(np.linalg.norm(D, axis=0) / np.maximum(np.linalg.norm(E, axis=1), 1e-300))
        D, E = D / np.maximum(s, 1e-300), E * s[:, None]
    A1 = S - D @ np.diag(1.0 / betas) @ E
    poly = np.array([A0, A1, A2])
    fit = RationalFit("minimum_state", poly, betas, D, E, k, np.zeros(nk))
    return RationalFit("minimum_state", poly, betas, D, E, k, _errors(fit(p), Q))


def fit_delayed_roger(Q: np.ndarray, k: np.ndarray, betas: np.ndarray, delays: np.ndarray, *,
                      regularisation: float = 1e-6, match_slope: bool = True
                      ) -> list[RationalFit]:
    """Joint Roger fit of a gust column as a sum of delayed rational terms.

    ``Q(ik) ~ sum_z exp(-i k d_z) [G0_z + sum_l E_zl p / (p + beta_l)]``, ``p = i k``: one
    rational term per gust input ``z`` (the gust seen at reference ``z``, i.e. delayed by
    ``d_z`` reduced lengths). A force on the HT has an undelayed part (the wing's bound
    circulation reacts as soon as the gust reaches the wing) and a part delayed by the
    wing-to-tail transport (the gust on the HT itself and the wing wake), which no single
    reference fits; with the delays as exact input delays both parts are rational.
    ``sum_z G0_z = Q(0)`` exactly (elimination) and, with ``match_slope``, the slope
    ``dQ/dp(0) = sum_z (-d_z G0_z + sum_l E_zl / beta_l)`` (from the smallest positive k) by a
    heavily weighted row -- it sets the long-gust response; a small Tikhonov term
    (``regularisation``, relative to each row's largest value) splits the nearly collinear
    low-k basis.

    Parameters
    ----------
    Q : (nk, rows, 1) complex, referenced to the gust reference (delay 0)
    k : (nk,) reduced frequencies (must include 0)
    betas : (n_lag,) lag roots, shared by all inputs
    delays : (nz,) reduced delays ``d_z = (x_z - x_0) / b`` (``d_0`` usually 0)

    Returns
    -------
    list of nz RationalFit (kind "roger", one column each; ``rel_error`` is the error of the
    sum, the same for all)
    """
    k = np.asarray(k, float)
    Q = np.asarray(Q, complex)
    if Q.ndim != 3 or Q.shape[2] != 1:
        raise ValueError(f"Q must be (nk, rows, 1), got {Q.shape}")
    i0 = int(np.argmin(np.abs(k)))
    if abs(k[i0]) > 1e-12:
        raise ValueError("the data must contain k = 0 (sum of G0 = Q(0) is imposed exactly)")
    betas = np.asarray(betas, float)
    d = np.asarray(delays, float)
    p = 1j * k
    nz, nl = len(d), len(betas)
    Y = Q[:, :, 0]
    rows = Y.shape[1]
    A0 = Y[i0].real
    e = np.exp(-1j * k[:, None] * d[None])                     # (nk, nz)
    lag = p[:, None] / (p[:, None] + betas[None])              # (nk, nl)
    # unknowns: G0_z for z < nz-1 (G0_last eliminated), then E_zl for all z, l
    cols = [e[:, z] - e[:, -1] for z in range(nz - 1)]
    cols += [e[:, z] * lag[:, l_] for z in range(nz) for l_ in range(nl)]
    B = np.stack(cols, axis=1)
    nb = B.shape[1]
    Yr = Y - e[:, -1:] * A0[None]
    scale = np.maximum(np.abs(Y).max(axis=0), 1e-300)
    Ab = np.vstack([B.real, B.imag, np.sqrt(regularisation) * np.eye(nb)])
    Yb = np.vstack([(Yr / scale).real, (Yr / scale).imag, np.zeros((nb, rows))])
    if match_slope:
        pos = np.flatnonzero(k > 0)
        i1 = int(pos[np.argmin(k[pos])])
        S = (Y[i1] - A0).imag / k[i1]
        # slope of the eliminated form: -d_z G0_z + d_last G0_z (z < last), E_zl / beta_l;
        # the constant part -d_last A0 goes to the right-hand side
        der = np.r_[[-d[z] + d[-1] for z in range(nz - 1)],
                    [1.0 / betas[l_] for _ in range(nz) for l_ in range(nl)]]
        w = 1e3
        Ab = np.vstack([Ab, w * der[None]])
        Yb = np.vstack([Yb, w * ((S + d[-1] * A0) / scale)[None]])
    X = np.linalg.lstsq(Ab, Yb, rcond=None)[0] * scale[None]
    G0 = np.zeros((nz, rows))
    G0[:nz - 1] = X[:nz - 1]
    G0[-1] = A0 - G0[:nz - 1].sum(axis=0)
    E = X[nz - 1:].reshape(nz, nl, rows)
    fits = [RationalFit("roger", G0[z][None, :, None], betas, E[z][:, :, None], None, k,
                        np.zeros(len(k))) for z in range(nz)]
    total = sum(f(p)[:, :, 0] * e[:, z:z + 1] for z, f in enumerate(fits))
    err = _errors(total[:, :, None], Q)
    return [RationalFit("roger", f.poly, betas, f.D, None, k, err) for f in fits]
