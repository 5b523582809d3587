"""Many Lyapunov solves from one factorisation of the closed-loop matrix.

``scipy.linalg.solve_continuous_lyapunov`` refactorises its matrix on every call; a
Newton iteration needs ``2 + k`` solves with the same ``A_cl`` and a line search or trust
region a cost solve at each trial, so ``A_cl`` is factorised once per point, as
``A = V D W`` with ``W = V^{-1}``, in one of two ways:

* :class:`SchurLyapunov` (kind ``"schur"``): the real Schur form ``A = Z T Z'``
  (``V = Z``, ``D = T``). Each solve is one triangular Sylvester solve on ``T``
  (Bartels-Stewart; LAPACK ``trsyl``, blocked above ``BLOCKED_MIN_N``). Backward stable
  for any matrix, but O(n^3) per solve and level-2 BLAS: at ``n = 1000`` one solve costs
  almost as much as the Schur decomposition itself.
* :class:`ModalLyapunov` (kinds ``"eigen"``, ``"block"``): a block-diagonal modal form.
  ``D = diag(D_C, Λ)``: every eigenvalue whose eigenvector is well conditioned is a 1x1
  block (its eigenvector a column of ``V``), the ill-conditioned ones -- nearly
  defective clusters such as the repeated aerodynamic lag roots of an aeroelastic model
  -- are gathered into one upper-triangular block ``D_C`` spanned by orthonormal Schur
  vectors (reordered to the top of the real Schur form by LAPACK ``trsen``, then made
  complex-triangular). A Lyapunov solve in these coordinates is an elementwise division
  by ``conj(λ_i) + λ_j`` plus triangular work on the rows and columns of the cluster
  block: O(n^2) per right-hand side, O(n^2) per rank for a thin one. This is the
  block-diagonal Schur form of Bavely and Stewart (1979; MATLAB's ``bdschur``) with the
  cap on the transformation's condition number applied to ``V`` as a whole: the modal
  form is used only when ``cond(V) <= MODAL_MAX_COND``, otherwise the Schur form is.

The coordinate API (every kind): ``V``, ``W``, :meth:`solve_observability_coords`
(``D^H Y + Y D + Qc = 0`` with ``Qc = V^H Q V``; then ``P = W^H Y W``) and
:meth:`solve_controllability_coords` (``D Y + Y D^H + Wc = 0``, ``Wc = W Q W^H``,
``S = V Y V^H``); see ``/work/wt/INTERFACE-lyapunov.md`` for the Hessian-column pattern.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import matrix_balance, schur
from scipy.linalg.lapack import dgeev, dgeev_lwork, dtrsen, dtrsyl
from scipy.optimize import linear_sum_assignment

__all__ = ["SchurLyapunov", "ModalLyapunov", "closed_loop_factorization",
           "MODAL_MAX_COND", "MODAL_MIN_N", "CLUSTER_KAPPA", "MODAL_TIGHT", "symmetric_part"]

# Largest accepted condition number of the modal transformation (2-norm estimate, in the
# coordinates of the diagonally balanced matrix). A solve in modal coordinates carries a
# relative error of eps * cond times a factor from 1 to a few hundred beyond the Schur
# path's (measured against refined solutions: on the aircraft iterates J is off by 1e-13
# to 1e-12 at cond 1-2e4 and 2e-11 to 5e-11 at 5e4-1e5; on a plant with a nearly defective
# 4x4 block by 2e-12 at cond 5e3 but 2e-9 at 6e4). The cost model therefore checks each
# modal J against the controllability-Gramian formula and refactorises with the tighter
# MODAL_TIGHT settings where they disagree (lmi_sof.cost).
MODAL_MAX_COND = 1e5
# Eigenvalue condition numbers (|u| |v| / |u^H v|) above which an eigenvalue goes into the
# triangular cluster block instead of being a 1x1 modal block; a second try a decade lower
# when the whole transformation still exceeds the cap
CLUSTER_KAPPA = 1e4
#: (max_cond, cluster_kappa) of the tighter, dearer modal form (J off by <= 2e-12 above)
MODAL_TIGHT = (3e4, 1e3)
# the cluster block's solves are sweeps of its size; beyond this fraction of n the Schur
# form is as cheap and backward stable
_MAX_CLUSTER_FRACTION = 0.5
# below this size both paths cost microseconds; the backward-stable Schur path is kept
MODAL_MIN_N = 30


# above this size the triangular Sylvester solves use the recursive blocked algorithm
# (level-3 BLAS); LAPACK's dtrsyl is level 2 and at n = 1000 costs almost a Schur form
BLOCKED_MIN_N = 128
_LEAF = 64


def _trsyl_leaf(A, B, C, trana, tranb):
    """``op(A) X + X op(B) = C`` by LAPACK ``dtrsyl`` (quasi-triangular ``A``, ``B``)."""
    X, scale, info = dtrsyl(A, B, C, trana=trana, tranb=tranb, isgn=1)
    if info < 0:
        raise ValueError(f"dtrsyl argument {-info} is illegal")
    # info == 1: eigenvalues of A and -B nearly collide (a matrix close to the imaginary
    # axis); the perturbed solution is still returned, the caller checks stability
    return X / scale if scale != 1.0 else X


def _split(T: np.ndarray) -> int:
    """Middle index of a quasi-triangular ``T`` that does not cut a 2x2 block."""
    k = T.shape[0] // 2
    if T[k, k - 1] != 0.0:
        k += 1
    return k


def _trsyl_blocked(A, B, C, trana, tranb):
    """Recursive blocked Bartels-Stewart for ``op(A) X + X op(B) = C`` (Jonsson & Kagstrom).

    Splits the larger of ``A``, ``B`` in two (never inside a 2x2 block), solves the two
    half-size equations in the order the triangular coupling allows and updates the
    right-hand side by a matrix product; ``dtrsyl`` at the leaves. Supports
    ``(trana, tranb) = ("T", "N")`` (``A'X + XA``) and ``("N", "T")`` (``AX + XA'``).
    """
    m, n = C.shape
    if max(m, n) <= _LEAF or min(m, n) == 0:
        return _trsyl_leaf(A, B, C, trana, tranb)
    X = np.empty_like(C)
    if m >= n:
        k = _split(A)
        if k >= m:
            return _trsyl_leaf(A, B, C, trana, tranb)
        A11, A12, A22 = A[:k, :k], A[:k, k:], A[k:, k:]
        if trana == "T":  # rows 1 first: A11' X1 + X1 op(B) = C1
            X[:k] = _trsyl_blocked(A11, B, C[:k], trana, tranb)
            X[k:] = _trsyl_blocked(A22, B, C[k:] - A12.T @ X[:k], trana, tranb)
        else:  # rows 2 first: A22 X2 + X2 op(B) = C2
            X[k:] = _trsyl_blocked(A22, B, C[k:], trana, tranb)
            X[:k] = _trsyl_blocked(A11, B, C[:k] - A12 @ X[k:], trana, tranb)
    else:
        k = _split(B)
        if k >= n:
            return _trsyl_leaf(A, B, C, trana, tranb)
        B11, B12, B22 = B[:k, :k], B[:k, k:], B[k:, k:]
        if tranb == "N":  # columns 1 first: op(A) X1 + X1 B11 = C1
            X[:, :k] = _trsyl_blocked(A, B11, C[:, :k], trana, tranb)
            X[:, k:] = _trsyl_blocked(A, B22, C[:, k:] - X[:, :k] @ B12, trana, tranb)
        else:  # columns 2 first: op(A) X2 + X2 B22' = C2
            X[:, k:] = _trsyl_blocked(A, B22, C[:, k:], trana, tranb)
            X[:, :k] = _trsyl_blocked(A, B11, C[:, :k] - X[:, k:] @ B12.T, trana, tranb)
    return X


def _quasi_triangular_moduli(T: np.ndarray) -> np.ndarray:
    """``|λ|`` of the 1x1 and 2x2 diagonal blocks of a real Schur form (vectorised)."""
    d = np.diag(T)
    mod = np.abs(d)
    sub = np.flatnonzero(np.diag(T, -1))
    if sub.size:
        # a standardised 2x2 block [[a, b], [c, a]] has |λ|^2 = a^2 - bc = its determinant
        det = d[sub] * d[sub + 1] - T[sub, sub + 1] * T[sub + 1, sub]
        mod[sub] = mod[sub + 1] = np.sqrt(np.abs(det))
    return mod


class SchurLyapunov:
    """Real Schur form of ``A`` and the continuous Lyapunov solves it enables.

    Parameters
    ----------
    A : (n, n) ndarray
        The (closed-loop) matrix.
    schur_form : (T, Z), optional
        Its real Schur form, when already computed.

    Attributes
    ----------
    T, Z : ndarray
        ``A = Z T Z'`` with ``T`` quasi upper triangular (standardised 2x2 blocks).
    V, W : ndarray
        Coordinates ``A = V D W``: ``V = Z``, ``W = Z'``, ``D = T`` (real).
    abscissa, radius : float
        Spectral abscissa ``max Re λ(A)`` and radius, read off the diagonal blocks.
    cond : float
        ``1`` (``Z`` is orthogonal).
    nsolve : int
        Number of triangular solves done so far.
    """

    kind = "schur"
    cond = 1.0

    def __init__(self, A: np.ndarray | None = None, *, schur_form=None):
        if schur_form is None:
            schur_form = schur(np.asarray(A, dtype=float), output="real")
        self.T, self.Z = schur_form
        # LAPACK's standardised real Schur form puts Re(λ) of each 2x2 block on its diagonal
        d = np.diag(self.T)
        self.abscissa = float(np.max(d)) if d.size else -np.inf
        mod = _quasi_triangular_moduli(self.T)
        self.radius = float(np.max(mod)) if mod.size else 0.0
        self.nsolve = 0

    @property
    def is_stable(self) -> bool:
        """Whether ``A`` is Hurwitz."""
        return self.abscissa < 0.0

    @property
    def eigenvalues(self) -> np.ndarray:
        """The eigenvalues of ``A``, from the diagonal blocks of ``T``."""
        return _block_eigenvalues(self.T)

    @property
    def V(self) -> np.ndarray:
        return self.Z

    @property
    def W(self) -> np.ndarray:
        return self.Z.T

    def right(self, F: np.ndarray) -> np.ndarray:
        """``F V`` (``= F Z``)."""
        return F @ self.Z

    def left(self, F: np.ndarray) -> np.ndarray:
        """``W F`` (``= Z' F``)."""
        return self.Z.T @ F

    def gram_right(self, F: np.ndarray) -> np.ndarray:
        """``(F V)^H (F V)``."""
        FZ = F @ self.Z
        return FZ.conj().T @ FZ

    def gram_left(self, F: np.ndarray) -> np.ndarray:
        """``(W F)(W F)^H``."""
        ZF = self.Z.T @ F
        return ZF @ ZF.conj().T

    def to_schur(self, M: np.ndarray) -> np.ndarray:
        """``Z' M Z``."""
        return self.Z.T @ M @ self.Z

    def from_schur(self, Mt: np.ndarray) -> np.ndarray:
        """``Z Mt Z'``."""
        return self.Z @ Mt @ self.Z.T

    def observability_coords(self, Q: np.ndarray) -> np.ndarray:
        """``V^H Q V`` (``= Z' Q Z``)."""
        return self.to_schur(Q)

    def controllability_coords(self, Q: np.ndarray) -> np.ndarray:
        """``W Q W^H`` (``= Z' Q Z``)."""
        return self.to_schur(Q)

    def observability_dense(self, Y: np.ndarray) -> np.ndarray:
        """``W^H Y W`` (``= Z Y Z'``), symmetrised."""
        return symmetric_part(self.from_schur(Y))

    def controllability_dense(self, Y: np.ndarray) -> np.ndarray:
        """``V Y V^H`` (``= Z Y Z'``), symmetrised."""
        return symmetric_part(self.from_schur(Y))

    def _trsyl(self, rhs: np.ndarray, trana: str, tranb: str) -> np.ndarray:
        self.nsolve += 1
        if self.T.shape[0] > BLOCKED_MIN_N:
            return _trsyl_blocked(self.T, self.T, rhs, trana, tranb)
        return _trsyl_leaf(self.T, self.T, rhs, trana, tranb)

    def solve_observability_schur(self, Qt: np.ndarray) -> np.ndarray:
        """In Schur coordinates: ``T' X + X T + Qt = 0``."""
        return self._trsyl(-Qt, "T", "N")

    def solve_controllability_schur(self, Wt: np.ndarray) -> np.ndarray:
        """In Schur coordinates: ``T X + X T' + Wt = 0``."""
        return self._trsyl(-Wt, "N", "T")

    def solve_observability_coords(self, Qc: np.ndarray, *, hermitian: bool = False
                                   ) -> np.ndarray:
        """``D^H Y + Y D + Qc = 0`` (here ``D = T``); a stack ``(..., n, n)`` solved one by one.

        ``hermitian`` is accepted for the common interface (no effect here).
        """
        return _stacked(self.solve_observability_schur, Qc)

    def solve_controllability_coords(self, Wc: np.ndarray, *, hermitian: bool = False
                                     ) -> np.ndarray:
        """``D Y + Y D^H + Wc = 0`` (here ``D = T``); a stack ``(..., n, n)`` solved one by one."""
        return _stacked(self.solve_controllability_schur, Wc)

    def solve_observability(self, Q: np.ndarray) -> np.ndarray:
        """``A' P + P A + Q = 0`` (symmetric ``Q`` gives symmetric ``P``)."""
        X = self.from_schur(self.solve_observability_schur(self.to_schur(Q)))
        return 0.5 * (X + X.T)

    def solve_controllability(self, W: np.ndarray) -> np.ndarray:
        """``A S + S A' + W = 0``."""
        X = self.from_schur(self.solve_controllability_schur(self.to_schur(W)))
        return 0.5 * (X + X.T)


def _stacked(solve, Q: np.ndarray) -> np.ndarray:
    """Apply a one-matrix solve to every ``n x n`` slice of ``Q``."""
    Q = np.asarray(Q)
    if Q.ndim == 2:
        if np.iscomplexobj(Q):  # real T: real and imaginary parts separately
            return solve(Q.real) + 1j * solve(Q.imag)
        return solve(Q)
    flat = Q.reshape(-1, *Q.shape[-2:])
    return np.stack([_stacked(solve, q) for q in flat]).reshape(Q.shape)


def _spectral_norm(M: np.ndarray, iterations: int = 6) -> float:
    """``||M||_2`` by power iteration on ``M^H M`` (a lower bound, tight within a few %)."""
    x = np.cos(np.arange(M.shape[1]) + 1.0)  # deterministic, not orthogonal to anything special
    x = x / np.linalg.norm(x)
    s = 0.0
    for _ in range(iterations):
        y = M.conj().T @ (M @ x)
        nrm = float(np.linalg.norm(y))
        if nrm == 0.0:
            return 0.0
        s_new = float(np.sqrt(nrm))
        x = y / nrm
        # a 3 % estimate is plenty for a threshold test on cond(V)
        if abs(s_new - s) <= 3e-2 * s_new:
            return s_new
        s = s_new
    return s


_DGEEV_LWORK: dict[int, int] = {}


def _eig_right(M: np.ndarray):
    """``wr, wi, VR`` of LAPACK ``dgeev`` (right eigenvectors, real pair format), or ``None``.

    ``VR[:, j] ± i VR[:, j+1]`` are the eigenvectors of a complex pair ``wr[j] ± i wi[j]``;
    every eigenvector has unit Euclidean norm.
    """
    n = M.shape[0]
    lw = _DGEEV_LWORK.get(n)
    if lw is None:
        work, info = dgeev_lwork(n, compute_vl=0)
        lw = _DGEEV_LWORK[n] = max(int(work), 4 * n, 1)
    wr, wi, _, VR, info = dgeev(M, compute_vl=0, lwork=lw)
    return None if info != 0 else (wr, wi, VR)


def _pairs(wi: np.ndarray) -> np.ndarray:
    """First index of every complex pair in LAPACK's real pair format."""
    return np.flatnonzero(wi > 0)


def _complex_columns(X: np.ndarray, first: np.ndarray) -> np.ndarray:
    """Columns ``x_j ± i x_{j+1}`` for every pair starting at ``first`` (others cast)."""
    V = X.astype(complex)
    V[:, first] = X[:, first] + 1j * X[:, first + 1]
    V[:, first + 1] = X[:, first] - 1j * X[:, first + 1]
    return V


def _complex_rows(Wr: np.ndarray, first: np.ndarray) -> np.ndarray:
    """The inverse of :func:`_complex_columns`' transformation applied to rows of ``X^-1``."""
    W = Wr.astype(complex)
    W[first] = 0.5 * (Wr[first] - 1j * Wr[first + 1])
    W[first + 1] = 0.5 * (Wr[first] + 1j * Wr[first + 1])
    return W


def _positions_in_schur_form(T: np.ndarray, lam: np.ndarray) -> np.ndarray | None:
    """``trsen`` selection of the diagonal positions of ``T`` holding the eigenvalues ``lam``.

    ``dgeev`` may permute while balancing, so the eigenvalues are matched to the diagonal
    blocks of ``T`` (optimal assignment on distance); a 2x2 block is selected whole.
    """
    lamT = _block_eigenvalues(T)
    rows, cols = linear_sum_assignment(np.abs(lam[:, None] - lamT[None, :]))
    sel = np.zeros(T.shape[0], dtype=np.int32)
    sel[cols] = 1
    sub = np.flatnonzero(np.diag(T, -1))
    sel[sub] = sel[sub + 1] = np.maximum(sel[sub], sel[sub + 1])
    return sel if int(sel.sum()) == lam.size else None


# the cluster block is split into groups only above this size: below, the sweeps over its
# rows cost less than the reordering and the decoupling Sylvester solves
_MIN_SPLIT = 32
# eigenvalues of the cluster block closer than this (relative to the larger modulus) stay
# in one group; groups further apart are decoupled if the decoupling is well conditioned
_GROUP_RTOL = 0.25
# largest entry of a group decoupling (Sylvester solution) accepted: on the aircraft a cap
# of 10 splits the 38-39 cluster states into groups of at most 14-16 without raising the
# condition number (1e2 and up splits further and multiplies it by 7)
_GROUP_YCAP = 10.0


def _complex_schur(T: np.ndarray):
    """``(U^H T U, U)``: the complex triangular form of a real Schur form, ``U`` unitary.

    ``U`` is block diagonal, one 2x2 rotation per standardised 2x2 block (its first column
    the eigenvector of the block for ``λ = a + i sqrt(-bc)``); the rotations act on
    disjoint index pairs, so they are applied at once (what ``scipy.linalg.rsf2csf`` does
    one block at a time in Python).
    """
    c = T.shape[0]
    U = np.eye(c, dtype=complex)
    sub = np.flatnonzero(np.diag(T, -1))
    if sub.size:
        a, b = T[sub, sub], T[sub, sub + 1]
        cc, d = T[sub + 1, sub], T[sub + 1, sub + 1]
        disc = 0.25 * (a - d) ** 2 + b * cc  # negative: a complex pair
        lam = 0.5 * (a + d) + 1j * np.sqrt(np.maximum(-disc, 0.0))
        x1, x2 = b.astype(complex), lam - a  # (a - λ) x1 + b x2 = 0
        nrm = np.sqrt(np.abs(x1) ** 2 + np.abs(x2) ** 2)
        x1, x2 = x1 / nrm, x2 / nrm
        U[sub, sub], U[sub + 1, sub] = x1, x2
        U[sub, sub + 1], U[sub + 1, sub + 1] = -np.conj(x2), np.conj(x1)
    return np.triu(U.conj().T @ T @ U), U


def _split_cluster(TC: np.ndarray, lam: np.ndarray):
    """Block-diagonalise a real Schur block by groups of close eigenvalues.

    Groups: single linkage on ``|λ_i - λ_j| <= _GROUP_RTOL max(|λ_i|, |λ_j|)``, ordered by
    modulus, made contiguous by ``trsen`` on the block, then decoupled one after the
    other by a Sylvester solve (``dtrsyl``); a decoupling with an entry above
    ``_GROUP_YCAP`` merges the group with the next one instead. Returns
    ``(blockdiag(T_11, ..., T_gg), M, groups)`` with ``TC M = M blockdiag(...)`` (``M``
    unit upper triangular), or ``None`` when there is a single group.
    """
    c = TC.shape[0]
    lamT = _block_eigenvalues(TC)
    mod = np.abs(lamT)
    close = np.abs(lamT[:, None] - lamT[None, :]) <= _GROUP_RTOL * np.maximum(
        mod[:, None], mod[None, :])
    label = np.arange(c)
    for _ in range(c):  # single linkage by label propagation (c is small)
        new = np.min(np.where(close, label[None, :], c), axis=1)
        if np.array_equal(new, label):
            break
        label = new
    sub = np.flatnonzero(np.diag(TC, -1))
    label[sub + 1] = label[sub] = np.minimum(label[sub], label[sub + 1])
    ids = np.unique(label)
    if ids.size == 1:
        return None
    order = sorted(ids, key=lambda g: float(np.min(mod[label == g])))
    T, Q = np.asfortranarray(TC), np.eye(c, order="F")
    sizes = []
    top = 0
    for g in order[:-1]:  # the groups to the top, one by one (the last one is left there)
        chosen = np.zeros(c, dtype=np.int32)
        chosen[:top] = 1
        chosen[label == g] = 1
        T, Q, _, _, m, _, _, info = dtrsen(chosen, T, Q, job="N")
        if info != 0 or m != int(chosen.sum()):
            return None
        # trsen moves the selected blocks up in their order and keeps the others' order
        sel = chosen.astype(bool)
        label = np.concatenate([label[sel], label[~sel]])
        sizes.append(m - top)
        top = m
    sizes.append(c - top)
    bounds = [int(b) for b in np.cumsum([0] + sizes)]
    Wu = np.eye(c)  # rows of block i of M^-1: [0, I, -Y_i] (Bavely-Stewart)
    groups = []
    i = 0
    start = 0
    while i < len(sizes):
        stop = bounds[i + 1]
        if stop == c:
            groups.append((start, stop))
            break
        Y, scale, info = dtrsyl(T[start:stop, start:stop], T[stop:, stop:],
                                -T[start:stop, stop:], isgn=-1)
        if info == 0 and np.max(np.abs(Y / scale)) <= _GROUP_YCAP:
            Wu[start:stop, stop:] = -Y / scale
            groups.append((start, stop))
            start = stop
        i += 1  # else: the group absorbs the next one (adjacent, no reordering needed)
    if len(groups) == 1:
        return None
    M = np.linalg.inv(Wu)  # unit upper triangular, small
    D = np.zeros_like(T)
    for a, b in groups:
        D[a:b, a:b] = T[a:b, a:b]
    return D, Q @ M, groups


class ModalLyapunov:
    """Block-diagonal modal form ``A = V D W`` (``W = V^{-1}``) and the solves it enables.

    ``D = diag(D_C, Λ_S)``: the first ``c`` coordinates span the cluster block ``D_C``
    (complex upper triangular, orthonormal Schur vectors), the others are eigenvectors
    with eigenvalues ``Λ_S``. Build it with :func:`closed_loop_factorization` (or
    :meth:`build`), which returns the Schur form instead when the modal form would be
    inaccurate.

    With ``Lo[a, b] = conj(λ_a) + λ_b`` the solves are, outside the cluster rows and
    columns, ``Y = -Qc / Lo`` (observability) and ``Y = -Wc / conj(Lo)``
    (controllability); the cluster rows and columns take two sweeps of ``c`` steps.

    Attributes
    ----------
    kind : {"eigen", "block"}
        ``"block"`` when there is a cluster block (``c > 0``).
    lam : (n,) complex ndarray
        Diagonal of ``D``.
    V, W : (n, n) complex ndarray
    c : int
        Size of the cluster block (``0`` for a diagonal ``D``).
    DC : (c, c) complex ndarray
        The cluster block.
    cond : float
        Estimate of ``||V||_2 ||W||_2`` (power iteration on the real transformation, times
        ``sqrt 2`` for the complex pairs).
    kappa : (n,) ndarray
        Condition numbers of the eigenvalues as first computed (before clustering).
    abscissa, radius : float
    nsolve : int
    """

    def __init__(self, *, lam, V, W, DC, cond, kappa, schur_form=None, scale=None,
                 groups=None, real=None):
        if scale is not None:  # V, W of the balanced matrix diag(1/d) A diag(d)
            V = scale[:, None] * V
            W = W / scale[None, :]
        self.scale = scale
        # V = diag(d) Xr T, W = T^-1 Wr diag(1/d) with Xr, Wr real and T block diagonal
        # (U on the cluster block, [[1, 1], [i, -i]] on each complex pair): products with
        # real thin matrices in real arithmetic, then the cheap T (see right / left)
        self._real = real
        self.lam, self.V, self.W, self.DC = lam, V, W, DC
        self.c = DC.shape[0]
        self.kind = "block" if self.c else "eigen"
        self.cond, self.kappa = float(cond), kappa
        self.schur_form = schur_form
        self.abscissa = float(np.max(lam.real))
        self.radius = float(np.max(np.abs(lam)))
        # reciprocal once: a Newton iterate does many divisions by it
        self.iLo = 1.0 / (np.conj(lam)[:, None] + lam[None, :])
        c = self.c
        if c:
            lc = lam[:c]
            groups = groups or [(0, c)]
            self.groups = groups
            # (D_C^H + d_t I)^{-1} for every cluster row t (block diagonal by groups, like
            # D_C), and its conjugate transpose
            Rc = np.zeros((c, c, c), complex)
            for a, b in groups:  # one batched inverse per group, over the c rows
                Rc[:, a:b, a:b] = np.linalg.inv(DC[a:b, a:b].conj().T[None]
                                                + lc[:, None, None] * np.eye(b - a))
            self._Rc, self._RcH = Rc, Rc.conj().transpose(0, 2, 1)
            self._DcH = DC.conj().T.copy()
            # cluster rows against the 1x1 blocks: -1 / (conj(d_r) + λ_j), (c, n - c)
            self._neg_iLo_cs = -self.iLo[:c, c:]
            # the block D_C is block diagonal by groups: the sweeps run over all groups at
            # once, step t taking the t-th row (from the top or the bottom) of every group
            steps = max(b - a for a, b in groups)
            self._down = [np.array([a + t for a, b in groups if b - a > t]) for t in range(steps)]
            self._up = [np.array([b - 1 - t for a, b in groups if b - a > t])
                        for t in range(steps)]
        self.nsolve = 0

    @property
    def is_stable(self) -> bool:
        """Whether ``A`` is Hurwitz."""
        return self.abscissa < 0.0

    # ------------------------------------------------------------- building
    @classmethod
    def build(cls, A: np.ndarray, *, schur_form=None, max_cond: float = MODAL_MAX_COND,
              cluster_kappa: float = CLUSTER_KAPPA, scale=None):
        """The modal form of ``A``, or ``None`` when it needs ``cond(V) > max_cond``.

        Without ``schur_form`` LAPACK ``dgeev`` runs on ``A``; the Schur form is computed only
        if some eigenvalue needs the cluster block. With it, ``dgeev`` runs on the
        quasi-triangular ``T`` (about 0.1-0.4 of a Schur decomposition). With ``scale``
        (``d``), ``A`` is the balanced ``diag(1/d) A0 diag(d)`` and the result is the
        factorisation of ``A0`` (``V = diag(d) V_A``, ``W = W_A diag(1/d)``).
        """
        n = A.shape[0]
        if schur_form is None:
            eg = _eig_right(A)
            if eg is None:
                return None
            wr, wi, X = eg
        else:
            T, Z = schur_form
            eg = _eig_right(T)
            if eg is None:
                return None
            wr, wi, VR = eg
            X = Z @ VR
        lam = wr + 1j * wi
        if np.max(wr) >= 0.0:  # unstable: no solve is needed, only the spectrum
            return cls._spectrum_only(lam)
        first = _pairs(wi)
        try:
            Wr = np.linalg.inv(X)
        except np.linalg.LinAlgError:  # exactly defective
            Wr = None
        if Wr is not None and np.all(np.isfinite(Wr)):
            wn2 = np.einsum("ij,ij->i", Wr, Wr)
            # complex rows 0.5 (w_j -/+ i w_j+1): |w|^2 = (|w_j|^2 + |w_j+1|^2) / 4
            wn2[first] = wn2[first + 1] = 0.25 * (wn2[first] + wn2[first + 1])
            kappa = np.sqrt(wn2)  # the eigenvectors have unit norm
        else:
            kappa = np.full(n, np.inf)
        for thr in (cluster_kappa, 0.1 * cluster_kappa):
            ill = kappa > thr
            c = int(np.count_nonzero(ill))
            if c == 0:
                cond = np.sqrt(2.0) * _spectral_norm(X) * _spectral_norm(Wr)
                if cond > max_cond:
                    continue
                return cls(lam=lam, V=_complex_columns(X, first), W=_complex_rows(Wr, first),
                           DC=np.zeros((0, 0), complex), cond=cond, kappa=kappa,
                           schur_form=schur_form, scale=scale,
                           real=(X, Wr, np.zeros((0, 0), complex), first))
            if c > _MAX_CLUSTER_FRACTION * n:
                return None
            if schur_form is None:  # the cluster block needs the Schur form
                return cls.build(A, schur_form=schur(A, output="real"), max_cond=max_cond,
                                 cluster_kappa=cluster_kappa, scale=scale)
            out = cls._with_cluster(T, Z, wr, wi, X, ill, kappa, max_cond, scale)
            if out is not None:
                return out
        return None

    @classmethod
    def _with_cluster(cls, T, Z, wr, wi, X, ill, kappa, max_cond, scale, split=True):
        c = int(np.count_nonzero(ill))
        lam_ill = (wr + 1j * wi)[ill]
        select = _positions_in_schur_form(T, lam_ill)
        if select is None:
            return None
        Ts, Zs, _, _, m, _, _, info = dtrsen(select, T, Z, job="N")
        if info != 0 or m != c:
            return None
        TC, QC = Ts[:c, :c], Zs[:, :c]
        groups = [(0, c)]
        if split and c > _MIN_SPLIT:
            # decouple groups of well separated values inside the block (Bavely-Stewart): the
            # repeated lag roots of each aerodynamic lag become their own small block
            out = _split_cluster(TC, lam_ill)
            if out is not None:
                TC, M, groups = out
                QC = QC @ M
        DC, U = _complex_schur(TC)  # rotations inside 2x2 blocks: the groups stay
        keep = ~ill
        Xs = X[:, keep]
        Xr = np.concatenate([QC, Xs], axis=1)
        try:
            Wr = np.linalg.inv(Xr)
        except np.linalg.LinAlgError:
            return None
        cond = np.sqrt(2.0) * _spectral_norm(Xr) * _spectral_norm(Wr)
        if not cond <= max_cond:
            if split and len(groups) > 1:  # the decoupling cost the accuracy: one block
                return cls._with_cluster(T, Z, wr, wi, X, ill, kappa, max_cond, scale,
                                         split=False)
            return None
        first = _pairs(wi[keep])
        n = T.shape[0]
        V = np.empty((n, n), complex)
        W = np.empty((n, n), complex)
        V[:, :c] = QC @ U
        W[:c] = U.conj().T @ Wr[:c]
        V[:, c:] = _complex_columns(Xs, first)
        W[c:] = _complex_rows(Wr[c:], first)
        lam = np.concatenate([np.diag(DC), (wr + 1j * wi)[keep]])
        return cls(lam=lam, V=V, W=W, DC=DC, cond=cond, kappa=kappa, schur_form=(T, Z),
                   scale=scale, groups=groups, real=(Xr, Wr, U, c + first))

    @classmethod
    def _spectrum_only(cls, lam):
        obj = cls.__new__(cls)
        obj.lam, obj.V, obj.W, obj.DC, obj.c = lam, None, None, None, 0
        obj.kind, obj.cond, obj.kappa, obj.schur_form = "eigen", np.nan, None, None
        obj.scale, obj._real = None, None
        obj.abscissa = float(np.max(lam.real))
        obj.radius = float(np.max(np.abs(lam)))
        obj.nsolve = 0
        return obj

    # ------------------------------------------------------ thin products
    # T is block diagonal: U on the cluster block, [[1, 1], [i, -i]] on each complex pair
    # (identity elsewhere); each of T, T^-1, T^H, T^-H as (cluster block, pair block)
    _PAIR = {"T": np.array([[1.0, 1.0], [1j, -1j]]),
             "Tinv": 0.5 * np.array([[1.0, -1j], [1.0, 1j]]),
             "TH": np.array([[1.0, -1j], [1.0, 1j]]),
             "TinvH": 0.5 * np.array([[1.0, 1.0], [1j, -1j]])}

    def _blocks(self, which: str):
        U = self._real[2]
        return (U if which in ("T", "TinvH") else U.conj().T), self._PAIR[which]

    def _rows(self, which: str, M: np.ndarray) -> np.ndarray:
        """``B M`` for ``B`` one of ``T``, ``T^-1``, ``T^H``, ``T^-H`` (row operations)."""
        Bc, Bp = self._blocks(which)
        first, c = self._real[3], self.c
        out = M.astype(complex)
        if c:
            out[..., :c, :] = Bc @ M[..., :c, :]
        a, b = M[..., first, :], M[..., first + 1, :]
        out[..., first, :] = Bp[0, 0] * a + Bp[0, 1] * b
        out[..., first + 1, :] = Bp[1, 0] * a + Bp[1, 1] * b
        return out

    def _cols(self, which: str, M: np.ndarray) -> np.ndarray:
        """``M B`` for ``B`` one of ``T``, ``T^-1``, ``T^H``, ``T^-H`` (column operations)."""
        Bc, Bp = self._blocks(which)
        first, c = self._real[3], self.c
        out = M.astype(complex)
        if c:
            out[..., :c] = M[..., :c] @ Bc
        a, b = M[..., first], M[..., first + 1]
        out[..., first] = a * Bp[0, 0] + b * Bp[1, 0]
        out[..., first + 1] = a * Bp[0, 1] + b * Bp[1, 1]
        return out

    def _Xd(self) -> np.ndarray:
        Xr = self._real[0]
        return Xr if self.scale is None else self.scale[:, None] * Xr

    def _Wd(self) -> np.ndarray:
        Wr = self._real[1]
        return Wr if self.scale is None else Wr / self.scale[None, :]

    def observability_coords(self, Q: np.ndarray) -> np.ndarray:
        """``V^H Q V`` for a real ``Q`` (two real products and the cheap ``T``)."""
        if self._real is None:
            return self.V.conj().T @ Q @ self.V
        Xd = self._Xd()
        return self._cols("T", self._rows("TH", Xd.T @ Q @ Xd))

    def controllability_coords(self, Q: np.ndarray) -> np.ndarray:
        """``W Q W^H`` for a real ``Q``."""
        if self._real is None:
            return self.W @ Q @ self.W.conj().T
        Wd = self._Wd()
        return self._cols("TinvH", self._rows("Tinv", Wd @ Q @ Wd.T))

    def observability_dense(self, Y: np.ndarray) -> np.ndarray:
        """``Re(W^H Y W)``, symmetrised, of a Hermitian coordinate solution ``Y``: the real
        middle factor ``T^-H Y T^-1`` first, then two real products (not four complex)."""
        if self._real is None:
            return symmetric_part((self.W.conj().T @ Y @ self.W).real)
        Wd = self._Wd()
        Mr = self._cols("Tinv", self._rows("TinvH", Y)).real
        return symmetric_part(Wd.T @ Mr @ Wd)

    def controllability_dense(self, Y: np.ndarray) -> np.ndarray:
        """``Re(V Y V^H)``, symmetrised, of a Hermitian coordinate solution ``Y``."""
        if self._real is None:
            return symmetric_part((self.V @ Y @ self.V.conj().T).real)
        Xd = self._Xd()
        Mr = self._cols("TH", self._rows("T", Y)).real
        return symmetric_part(Xd @ Mr @ Xd.T)

    def right(self, F: np.ndarray) -> np.ndarray:
        """``F V`` for a real ``F`` (k x n), by a real product."""
        if self._real is None or np.iscomplexobj(F):
            return F @ self.V
        Xr = self._real[0]
        Fd = F if self.scale is None else F * self.scale[None, :]
        return self._cols("T", Fd @ Xr)

    def left(self, F: np.ndarray) -> np.ndarray:
        """``W F`` for a real ``F`` (n x k), by a real product."""
        if self._real is None or np.iscomplexobj(F):
            return self.W @ F
        Wr = self._real[1]
        Fd = F if self.scale is None else F / self.scale[:, None]
        return self._rows("Tinv", Wr @ Fd)

    def gram_right(self, F: np.ndarray) -> np.ndarray:
        """``(F V)^H (F V)`` for a real ``F`` (``V^H F'F V``, Hermitian)."""
        if self._real is None or 2 * F.shape[0] < F.shape[1]:
            FV = self.right(F)
            return FV.conj().T @ FV
        G = (F if self.scale is None else F * self.scale[None, :]) @ self._real[0]
        R = self._cols("T", G.T @ G)  # real Gram matrix, then T^H R T
        return self._cols("T", R.conj().T)

    def gram_left(self, F: np.ndarray) -> np.ndarray:
        """``(W F)(W F)^H`` for a real ``F`` (``W F F' W^H``, Hermitian)."""
        if self._real is None or 2 * F.shape[1] < F.shape[0]:
            WF = self.left(F)
            return WF @ WF.conj().T
        G = self._real[1] @ (F if self.scale is None else F / self.scale[:, None])
        S = self._rows("Tinv", G @ G.T)  # real Gram matrix, then T^-1 S T^-H
        return self._rows("Tinv", S.conj().T)

    # --------------------------------------------------------------- solves
    def _count(self, Q: np.ndarray) -> None:
        self.nsolve += int(np.prod(Q.shape[:-2], dtype=int)) if Q.ndim > 2 else 1

    def solve_observability_coords(self, Qc: np.ndarray, *, hermitian: bool = False
                                   ) -> np.ndarray:
        """``Y`` with ``D^H Y + Y D + Qc = 0``; ``Qc`` may be a stack ``(..., n, n)``.

        ``hermitian=True`` (``Qc`` Hermitian, hence ``Y``) halves the cluster work.
        """
        self._count(Qc)
        Y = -Qc * self.iLo
        if self.c:
            c = self.c
            Yr, Ys = self.observability_cluster_part(Qc[..., :c, :], Qc[..., c:, :c],
                                                     hermitian=hermitian)
            Y[..., :c, :], Y[..., c:, :c] = Yr, Ys
        return Y

    def solve_controllability_coords(self, Wc: np.ndarray, *, hermitian: bool = False
                                     ) -> np.ndarray:
        """``Y`` with ``D Y + Y D^H + Wc = 0``; ``Wc`` may be a stack ``(..., n, n)``."""
        self._count(Wc)
        Y = -Wc * np.conj(self.iLo)
        if self.c:
            c = self.c
            Yr, Ys = self.controllability_cluster_part(Wc[..., :c, :], Wc[..., c:, :c],
                                                       hermitian=hermitian)
            Y[..., :c, :], Y[..., c:, :c] = Yr, Ys
        return Y

    def observability_cluster_part(self, Qr: np.ndarray, Qs: np.ndarray | None, *,
                                   hermitian: bool = False):
        """Rows ``:c`` and the block ``[c:, :c]`` of the observability solution.

        They depend only on the same entries of ``Qc`` (``Qr = Qc[..., :c, :]``,
        ``Qs = Qc[..., c:, :c]``, unused when ``hermitian``); the rest is ``-Qc / Lo``.
        """
        c, lam = self.c, self.lam
        DcH, RcH, niLo = self._DcH, self._RcH, self._neg_iLo_cs
        # cluster rows, top down: y_r (D + conj(d_r)) = -q_r - sum_{l<r} conj(D[l, r]) y_l,
        # with D = diag(D_C, Λ): the 1x1 columns divide, the cluster columns take
        # (D_C + conj(d_r) I)^{-1} = Rc[r]^H. Rows not yet computed are zero, so the sum
        # may run over the whole (block-diagonal) row of D_C^H.
        Yr = np.zeros(Qr.shape, complex)
        for rows in self._down:
            rhs = Qr[..., rows, :] + DcH[rows] @ Yr
            Yr[..., rows, c:] = rhs[..., c:] * niLo[rows]
            Yr[..., rows, :c] = -(rhs[..., :, None, :c] @ RcH[rows])[..., 0, :]
        if hermitian:
            return Yr, np.conj(np.swapaxes(Yr[..., :, c:], -1, -2))
        # columns of the cluster, left to right: (conj(λ_i) + d_t) y_it = -q_it - y_i,:t D[:t, t]
        D = self.DC
        Ys = np.zeros(Qs.shape, complex)
        ls = np.conj(lam[c:])[:, None]
        for cols in self._down:
            rhs = Qs[..., :, cols] + Ys @ D[:, cols]
            Ys[..., :, cols] = -rhs / (ls + lam[cols][None, :])
        return Yr, Ys

    def controllability_cluster_part(self, Wr: np.ndarray, Ws: np.ndarray | None, *,
                                     hermitian: bool = False):
        """Rows ``:c`` and the block ``[c:, :c]`` of the controllability solution."""
        c, lam = self.c, self.lam
        D, Rc = self.DC, self._Rc
        niLo = np.conj(self._neg_iLo_cs)
        # cluster rows, bottom up: y_r (D^H + d_r) = -q_r - sum_{l>r} D[r, l] y_l; the
        # cluster columns take (D_C^H + d_r I)^{-1} = Rc[r]
        Yr = np.zeros(Wr.shape, complex)
        for rows in self._up:
            rhs = Wr[..., rows, :] + D[rows] @ Yr
            Yr[..., rows, c:] = rhs[..., c:] * niLo[rows]
            Yr[..., rows, :c] = -(rhs[..., :, None, :c] @ Rc[rows])[..., 0, :]
        if hermitian:
            return Yr, np.conj(np.swapaxes(Yr[..., :, c:], -1, -2))
        # columns of the cluster, right to left:
        # (λ_i + conj(d_t)) y_it = -q_it - sum_{l>t} y_il conj(D[t, l])
        Ys = np.zeros(Ws.shape, complex)
        ls = lam[c:][:, None]
        DcH = self._DcH
        for cols in self._up:
            rhs = Ws[..., :, cols] + Ys @ DcH[:, cols]
            Ys[..., :, cols] = -rhs / (ls + np.conj(lam[cols])[None, :])
        return Yr, Ys

    def solve_observability(self, Q: np.ndarray) -> np.ndarray:
        """``A' P + P A + Q = 0`` (dense, original coordinates)."""
        Q = 0.5 * (Q + Q.T)
        Y = self.solve_observability_coords(self.observability_coords(Q), hermitian=True)
        return self.observability_dense(Y)

    def solve_controllability(self, Q: np.ndarray) -> np.ndarray:
        """``A S + S A' + Q = 0`` (dense, original coordinates)."""
        Q = 0.5 * (Q + Q.T)
        Y = self.solve_controllability_coords(self.controllability_coords(Q), hermitian=True)
        return self.controllability_dense(Y)


def symmetric_part(X: np.ndarray) -> np.ndarray:
    """``(X + X') / 2``."""
    return 0.5 * (X + X.T)


def _balance(A: np.ndarray):
    """``(diag(1/d) A diag(d), d)`` with ``d`` powers of 2 (exact), or ``(A, None)``."""
    Ab, (d, _) = matrix_balance(A, permute=False, separate=True)
    if np.all(d == 1.0):
        return A, None
    return Ab, d


def _block_eigenvalues(T: np.ndarray) -> np.ndarray:
    """Eigenvalues of a real Schur form from its 1x1 and 2x2 diagonal blocks."""
    d = np.diag(T).astype(complex)
    sub = np.flatnonzero(np.diag(T, -1))
    if sub.size:
        im = np.sqrt(np.abs(T[sub, sub + 1] * T[sub + 1, sub]))
        d[sub] += 1j * im
        d[sub + 1] -= 1j * im
    return d


def closed_loop_factorization(A: np.ndarray, *, path: str = "auto",
                              max_cond: float = MODAL_MAX_COND, min_n: int = MODAL_MIN_N,
                              hint: str | None = None, cluster_kappa: float = CLUSTER_KAPPA,
                              solves: bool = False):
    """The factorisation used for every Lyapunov solve at one closed-loop matrix.

    Parameters
    ----------
    A : (n, n) ndarray
    path : {"auto", "eigen", "schur"}
        ``"auto"``: the modal form (:class:`ModalLyapunov`, kinds ``"eigen"`` and
        ``"block"``) when ``n >= min_n`` and its ``cond <= max_cond``, the Schur form
        otherwise. ``"eigen"`` also for ``n < min_n``; it still returns the Schur form
        when the modal one would exceed ``max_cond`` (never an inaccurate factorisation).
    max_cond : float
        Largest accepted condition number of the modal transformation (see
        ``MODAL_MAX_COND``).
    min_n : int
        Smallest ``n`` for which ``"auto"`` tries the modal form.
    hint : str, optional
        The kind of a nearby matrix's factorisation (the previous iterate's): with
        ``"eigen"`` LAPACK ``dgeev`` runs on ``A`` directly; otherwise the real Schur form
        is computed first (it serves the cluster block and the fallback).
    cluster_kappa : float
        Eigenvalue condition number above which an eigenvalue joins the cluster block
        (see ``CLUSTER_KAPPA``); smaller is more accurate and dearer.
    solves : bool
        ``True``: the factorisation must solve even where ``A`` is not stable to rounding
        (a matrix whose eigenvalues lie at the axis, as the iterative LMI's Riccati
        closed loops do): there the Schur form is returned, never a spectrum only.

    Returns
    -------
    SchurLyapunov or ModalLyapunov
        For an unstable ``A`` (and ``solves=False``) only the spectrum is computed
        (``is_stable`` is ``False`` and no solve may be asked for).

    Notes
    -----
    The modal form is computed for the diagonally balanced ``diag(1/d) A diag(d)``
    (LAPACK ``gebal``, powers of 2, so exact): its eigenvectors are far better conditioned
    than those of a badly scaled aeroelastic matrix (the regional aircraft: 23 instead of
    54 eigenvalues with condition number above 1e3), and its cap applies there.
    """
    if path not in ("auto", "eigen", "schur"):
        raise ValueError(f"path must be 'auto', 'eigen' or 'schur', got {path!r}")
    A = np.asarray(A, dtype=float)
    if path == "schur" or (path == "auto" and A.shape[0] < min_n):
        return SchurLyapunov(A)
    Ab, d = _balance(A)
    if hint == "eigen":
        out = ModalLyapunov.build(Ab, max_cond=max_cond, scale=d, cluster_kappa=cluster_kappa)
        if out is not None and (out.V is not None or not solves):
            return out
    sf = schur(Ab, output="real")
    if np.max(np.diag(sf[0])) >= 0.0:
        if solves:
            return SchurLyapunov(schur_form=sf) if d is None else SchurLyapunov(A)
        # unstable: the spectrum is all that is needed
        if d is None:
            return SchurLyapunov(schur_form=sf)
        return ModalLyapunov._spectrum_only(_block_eigenvalues(sf[0]))
    out = ModalLyapunov.build(Ab, schur_form=sf, max_cond=max_cond, scale=d,
                              cluster_kappa=cluster_kappa)
    if out is not None:
        return out
    return SchurLyapunov(schur_form=sf) if d is None else SchurLyapunov(A)
