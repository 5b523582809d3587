"""Robustness margins of a static-output-feedback loop ``u = -G y``.

Every margin here is the size of the smallest perturbation of a stated family that destabilises
the *nominally stable* closed loop. Closed-loop poles move continuously with the perturbation,
so the loop first loses stability where a pole reaches the imaginary axis, i.e. where the
return difference is singular at some ``s = jω``. Each margin is therefore read off the loop
frequency response ``L(jω)`` at the frequencies where that happens -- no Nyquist encirclement
count is needed, and the broken loops may be unstable themselves.

Margins computed (``L = G P`` broken at the plant input, ``L = P G`` at the plant output; the
sign convention is negative feedback, the closed loop is ``(I + L)^-1``):

* **Loop at a time** (:class:`LoopMargins`): one channel broken, the others closed. Gain
  margins are the factors ``k`` on that channel at which ``1 + k L_j(jω) = 0`` for a real
  ``k``: phase crossings ``Im L_j = 0`` with ``Re L_j < 0`` (and ``ω = 0``, ``ω = ∞``), the
  nearest factor above 1 and the nearest below 1 (gain reduction margin). The phase margin is
  the smallest ``|arg L_j + 180°|`` over the gain crossovers ``|L_j| = 1``; the delay margin of
  the channel is the smallest ``(arg L_j + 180°) mod 360°`` over ``ω`` there.
* **Multiloop disk margins** (:class:`DiskMargin`; Seiler, Packard & Gahinet, "An introduction
  to disk margins", IEEE Control Systems Magazine 40(5), 2020): simultaneous, independent
  gain-and-phase variations ``f_i`` in every channel inside the balanced disk (skew 0)
  ``{(2 + δ)/(2 - δ): |δ| < α}``. ``α_max = 1 / sup_ω μ(S(jω) - I/2)`` with ``S = (I + L)^-1``
  and ``μ`` for the diagonal complex structure (one scalar per channel), computed as its
  D-scaled upper bound ``inf_D σ_max(D M D^-1)`` -- equal to ``μ`` for up to three channels
  (Doyle 1982), a lower bound of the margin otherwise. The ``σ_max`` version (coupled,
  full-block perturbations; scaling-dependent) is reported beside it.
* **Delay margin** (:class:`DelayMargin`): the smallest pure delay ``τ`` common to every
  channel (a computer's sampling and computation delay) with ``det(I + e^{-jωτ} L(jω)) = 0``:
  at the frequencies where an eigenvalue ``λ`` of ``L(jω)`` has modulus 1,
  ``τ = ((arg λ + π) mod 2π) / ω``. The same number at the input and the output
  (``GP`` and ``PG`` share their non-zero eigenvalues).

Frequencies are found by refinement, not read off a fixed grid: the scan holds a dense
logarithmic grid plus, for every pole and zero of the loops (open loop, closed loop, each
broken loop), points within a few damping widths of the resonance; every sign change of a
crossing function is solved by Brent's method to 1e-12 relative, every near miss (a local
extremum close to the threshold between grid points) is refined by a bounded scalar search,
and every peak of the balanced sensitivity is maximised by Brent's method on its bracket.
The loop response comes from a balanced realisation (a diagonal similarity): its modal sum when
the eigenvector matrix is well conditioned and the sum agrees with direct solves at test
frequencies (no cancellation), its complex Schur form otherwise.

python-control's ``stability_margins`` converts a state space to a transfer function
(polynomials of degree ``n``), which is unreliable at the ~100-300 states of the GLA loops;
its ``disk_margins`` needs slycot for more than one channel. The tests check this module
against both on loops where they are reliable, against loops with analytic margins, the
literature's disk-margin examples and closed-loop eigenvalues of the perturbed loops.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import scipy.linalg as sla
from scipy.optimize import brentq, linear_sum_assignment, minimize, minimize_scalar

from ..errors import NonFiniteError, OptionError, ShapeError
from ..threads import limit_blas_threads

__all__ = ["LoopTransfer", "LoopMargins", "DiskMargin", "DelayMargin", "MarginRequirement",
           "MarginReport", "ModeShift", "loop_transfer", "loop_at_a_time", "disk_margin",
           "delay_margin", "loop_margins", "margins", "mu_upper_bound", "moved_modes",
           "disk_alpha"]

_TWO_PI = 2.0 * np.pi
# eigenvector matrices better conditioned than this give the response by the modal sum
# (error ~ cond * eps, below 1e-8 relative); others go through the Schur form
_MODAL_COND = 1e7
_XTOL = 1e-12


# ----------------------------------------------------------------------------- the loop
class _Response:
    """``C (jωI - A)^-1 B + D`` at many frequencies (modal sum or complex Schur form)."""

    def __init__(self, A, B, C, D):
        self.D = np.asarray(D, complex)
        n = A.shape[0]
        self.n = n
        self.modal = False
        self.lam = np.zeros(0, complex)
        if n == 0:
            return
        # a diagonal similarity that balances A (as frequency-response codes do): graded
        # realisations (a companion form, states in mixed units) lose accuracy otherwise
        A, T = sla.matrix_balance(A, permute=False)
        t = np.diag(T)
        B, C = B / t[:, None], C * t[None, :]
        lam, V = np.linalg.eig(A)
        cond = np.linalg.cond(V)
        if np.isfinite(cond) and cond < _MODAL_COND:
            self.modal = True
            self.lam = lam
            self.CV = C @ V
            self.WB = np.linalg.solve(V, B)
            # the modal sum can cancel (a badly scaled realisation: huge terms, small sum):
            # check it against a direct solve at a few frequencies across the spectrum
            mag = np.abs(lam[np.abs(lam) > 0])
            if mag.size:
                w = np.geomspace(0.437 * mag.min(), 2.29 * mag.max(), 7)
                w = w[np.min(np.abs(1j * w[:, None] - lam[None, :]), axis=1) > 1e-6 * w]
            if mag.size and w.size:
                ref = np.array([C @ np.linalg.solve(1j * x * np.eye(n) - A, B) for x in w])
                got = self(w) - self.D
                err = np.abs(got - ref).max(axis=(1, 2), initial=0.0) / np.maximum(
                    np.abs(ref).max(axis=(1, 2), initial=0.0), np.finfo(float).tiny)
                self.modal = bool(np.all(err < 1e-8))
        if not self.modal:
            T, Z = sla.schur(A.astype(complex), output="complex")
            self.T, self.CZ, self.ZB = T, C @ Z, Z.conj().T @ B
            self.lam = np.diag(T)

    def __call__(self, omega) -> np.ndarray:
        w = np.atleast_1d(np.asarray(omega, float))
        out = np.empty((w.size, *self.D.shape), complex)
        out[:] = self.D
        if self.n == 0:
            return out
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.modal:
                r = 1.0 / (1j * w[:, None] - self.lam[None, :])
                if w.size == 1:
                    out[0] += (self.CV * r[0]) @ self.WB
                else:
                    out += np.einsum("pn,wn,nm->wpm", self.CV, r, self.WB, optimize=True)
                return out
            eye = np.eye(self.n)
            for i, wi in enumerate(w):
                if np.any(self.lam == 1j * wi):       # a pole on the axis at this frequency
                    out[i] = np.nan
                    continue
                out[i] += self.CZ @ sla.solve_triangular(1j * wi * eye - self.T, self.ZB)
        return out


@dataclass(frozen=True, eq=False)
class LoopTransfer:
    """A square loop transfer ``L(s) = C (sI - A)^-1 B + D``, negative feedback.

    The nominal closed loop is ``u = -L u``: its poles are the eigenvalues of
    ``A - B (I + D)^-1 C``.

    Attributes
    ----------
    A, B, C, D : ndarray
    names : tuple of str
        One per channel.
    location : str
        Where the loop is broken (``"input"``, ``"output"`` or a free label).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    names: tuple
    location: str = "loop"
    _resp: object = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        k = self.D.shape[0]
        n = self.A.shape[0]
        if (self.A.shape != (n, n) or self.B.shape != (n, k) or self.C.shape != (k, n)
                or self.D.shape != (k, k)):
            raise ShapeError("L", (k, k), self.D.shape, "A n x n, B n x k, C k x n, D k x k")
        if len(self.names) != k:
            raise ShapeError("names", (k,), (len(self.names),), "one name per channel")
        if self._resp is None:
            object.__setattr__(self, "_resp", _Response(self.A, self.B, self.C, self.D))

    @property
    def k(self) -> int:
        """Number of channels."""
        return self.D.shape[0]

    def response(self, omega) -> np.ndarray:
        """``L(jω)`` for every ``ω`` (rad/s): array ``(len(omega), k, k)``."""
        return self._resp(omega)

    def closed_loop_matrix(self) -> np.ndarray:
        """``A - B (I + D)^-1 C``."""
        return self.A - self.B @ np.linalg.solve(np.eye(self.k) + self.D, self.C)

    def broken(self, j: int) -> LoopTransfer:
        """The SISO loop of channel ``j`` with every other channel closed."""
        k = self.k
        S = np.eye(k)
        S[j, j] = 0.0
        M = np.eye(k) + S @ self.D
        Ms_C = np.linalg.solve(M, S @ self.C)
        Mj = np.linalg.solve(M, np.eye(k)[:, [j]])
        A = self.A - self.B @ Ms_C
        B = self.B @ Mj
        C = (self.C - self.D @ Ms_C)[[j]]
        D = (self.D @ Mj)[[j]]
        return LoopTransfer(A, B, C, D, (self.names[j],), self.location)

    def zeros(self) -> np.ndarray:
        """Transmission zeros of a SISO loop (finite generalised eigenvalues)."""
        if self.k != 1:
            raise ShapeError("L", (1, 1), self.D.shape, "zeros of a SISO loop")
        n = self.A.shape[0]
        if not (np.any(self.B) and np.any(self.C)) and not np.any(self.D):
            return np.zeros(0, complex)          # L = 0: no zeros to speak of
        P = np.block([[self.A, self.B], [self.C, self.D]])
        E = np.zeros_like(P)
        E[:n, :n] = np.eye(n)
        with np.errstate(all="ignore"):
            ab = sla.eigvals(P, E, homogeneous_eigvals=True)
        a, b = ab
        scale = np.linalg.norm(P, 1)
        # a singular pencil (a mode uncontrollable and unobservable at once) gives 0/0 pairs
        ok = (np.abs(b) > 1e-12) & ~((np.abs(a) <= 1e-10 * scale) & (np.abs(b) <= 1e-10))
        z = a[ok] / b[ok]
        return z[np.isfinite(z) & (np.abs(z) < 1e12 * max(1.0, scale))]


def loop_transfer(plant, G, *, at: str = "input", names=None) -> LoopTransfer:
    """The loop ``u = -G y`` of a plant broken at its input (``G P``) or output (``P G``).

    Parameters
    ----------
    plant : object with ``A``, ``Bu``, ``Cy``, ``Dyu``
        A :class:`~lmi_sof.gla.system.Channel` (plant, actuators and sensor dynamics) or a
        :class:`~lmi_sof.plant.Plant`.
    G : (m, p) array
        Static output feedback ``u = -G y``.
    at : {"input", "output"}
    names : sequence of str, optional
        Channel names (controls at the input, measurements at the output).

    Returns
    -------
    LoopTransfer

    Raises
    ------
    ShapeError
        ``G`` is not ``m x p``.
    NonFiniteError
        ``G`` holds NaN or infinite entries.
    OptionError
        ``at`` is neither ``"input"`` nor ``"output"``.
    """
    A, Bu, Cy, Dyu = (np.asarray(getattr(plant, s), float) for s in ("A", "Bu", "Cy", "Dyu"))
    m, p = Bu.shape[1], Cy.shape[0]
    G = _check_gain(G, m, p)
    if at == "input":
        default = getattr(plant, "control_names", None) or [f"u{i}" for i in range(m)]
        return LoopTransfer(A, Bu, G @ Cy, G @ Dyu, tuple(names or default), "input")
    if at == "output":
        default = getattr(plant, "measurement_names", None) or [f"y{i}" for i in range(p)]
        return LoopTransfer(A, Bu @ G, Cy, Dyu @ G, tuple(names or default), "output")
    raise OptionError("at", "'input' or 'output'", at, context="loop_transfer")


def _check_gain(G, m, p) -> np.ndarray:
    try:
        G = np.asarray(G, float)
    except (TypeError, ValueError):
        raise ShapeError("G", (m, p), np.shape(G), "not a numeric matrix") from None
    if G.shape != (m, p):
        raise ShapeError("G", (m, p), G.shape, "u = -G y")
    if not np.all(np.isfinite(G)):
        raise NonFiniteError("matrix 'G' has NaN or infinite entries")
    return G


# ----------------------------------------------------------------------------- the scan
def _solve(M: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``M^-1 B`` for stacks ``(..., k, k)``, ``(..., k, r)``; NaN where ``M`` is singular to
    working precision or not finite (a pole of the loop on the imaginary axis)."""
    M = np.asarray(M, complex)
    B = np.broadcast_to(np.asarray(B, complex), M.shape[:-1] + np.shape(B)[-1:])
    out = np.full(B.shape, np.nan, complex)
    ok = np.all(np.isfinite(M), axis=(-2, -1)) & np.all(np.isfinite(B), axis=(-2, -1))
    if ok.all():
        try:
            return np.linalg.solve(M, B)
        except np.linalg.LinAlgError:
            pass
    for idx in zip(*np.nonzero(ok), strict=True):
        try:
            out[idx] = np.linalg.solve(M[idx], B[idx])
        except np.linalg.LinAlgError:
            pass
    return out


def _modal_points(lam: np.ndarray) -> np.ndarray:
    """Frequencies within a few damping widths of each lightly damped resonance.

    A mode of damping ``ζ`` shapes the response over ``±ζ ω_n`` around ``ω_d``; the base grid
    (about 2 % spacing) resolves modes with ``ζ >= 0.2`` by itself.
    """
    lam = lam[np.isfinite(lam) & (lam.imag > 0)]
    wn = np.abs(lam)
    zeta = np.clip(-lam.real / wn, -1.0, 1.0)
    lam, wn, zeta = lam[np.abs(zeta) < 0.2], wn[np.abs(zeta) < 0.2], zeta[np.abs(zeta) < 0.2]
    width = np.maximum(np.abs(zeta), 1e-6) * wn
    ks = np.array([-4.0, -2.0, -1.0, -0.5, -0.2, 0.2, 0.5, 1.0, 2.0, 4.0])
    pts = lam.imag[:, None] + ks[None, :] * width[:, None]
    return pts[pts > 0].ravel()


class _Scan:
    """``L(jω)`` of one loop on a grid refined around the poles and zeros of every loop."""

    def __init__(self, loop: LoopTransfer, per_decade: int = 120, band_hz=None):
        self.loop = loop
        k = loop.k
        lam_ol = loop._resp.lam if loop.A.size else np.zeros(0, complex)
        lam_cl = (np.linalg.eigvals(loop.closed_loop_matrix()) if loop.A.size
                  else np.zeros(0, complex))
        parts = [lam_ol, lam_cl]
        if loop.A.size:
            for j in range(k):            # poles and zeros of every broken loop
                b = loop.broken(j) if k > 1 else loop
                if k > 1:
                    parts.append(np.linalg.eigvals(b.A))
                parts.append(b.zeros())
        lam = np.concatenate(parts)
        lam = lam[np.isfinite(lam)]
        mag = np.abs(lam)
        mag = mag[mag > 0]
        lo, hi = (mag.min(), mag.max()) if mag.size else (1.0, 1.0)
        self.w_lo, self.w_hi = 1e-3 * lo, 1e2 * hi
        ndec = np.log10(self.w_hi / self.w_lo)
        base = np.geomspace(self.w_lo, self.w_hi, int(np.ceil(per_decade * ndec)) + 1)
        pts = _modal_points(np.unique(np.round(lam, 12)))
        pts = pts[(pts > self.w_lo) & (pts < self.w_hi)]
        w = np.unique(np.concatenate([base, pts]))
        w = w[np.r_[True, np.diff(w) > 1e-9 * w[1:]]]
        singular = lam_ol.size and np.min(np.abs(lam_ol)) <= 1e-12 * max(1.0, hi)
        self.w = w if singular else np.r_[0.0, w]
        self.L = loop.response(self.w)
        self.L_inf = loop.D.astype(complex)
        lo_b, hi_b = (0.0, np.inf) if band_hz is None else band_hz
        self.band = (_TWO_PI * lo_b, np.inf if hi_b is None else _TWO_PI * hi_b)

    def at(self, w: float) -> np.ndarray:
        """``L(jω)`` at one frequency."""
        return self.loop.response(w)[0]

    def in_band(self, w) -> np.ndarray:
        """Which frequencies lie in the analysed band."""
        w = np.asarray(w, float)
        return (w >= self.band[0]) & (w <= self.band[1])


def _root(f, a: float, b: float) -> list[float]:
    """The root of ``f`` on ``[a, b]`` (Brent) if ``f`` changes sign there, else none."""
    fa, fb = f(a), f(b)
    if not (np.isfinite(fa) and np.isfinite(fb)):
        return []
    if fa == 0 or fb == 0:
        return [float(a if fa == 0 else b)]
    if np.sign(fa) == np.sign(fb):
        return []
    try:
        return [float(brentq(f, a, b, xtol=1e-14, rtol=_XTOL))]
    except ValueError:      # f undefined inside (L exactly 0 or a pole on the axis)
        return []


def _crossings(f, w: np.ndarray, fw: np.ndarray, *, near: np.ndarray) -> list[float]:
    """Roots of ``f`` between grid points: every sign change, and the near misses.

    A near miss is an interior local minimum of ``|f|`` on the grid with no sign change around
    it where ``near`` is true (the caller marks where a root would matter): ``f`` (times its
    sign) is minimised on the bracket of the two neighbours and, if it changes sign there, both
    roots are solved.
    """
    roots = []
    ok = np.isfinite(fw)
    s = np.sign(fw)
    for i in np.flatnonzero(ok[:-1] & ok[1:] & (s[:-1] != s[1:])):
        roots.extend(_root(f, w[i], w[i + 1]))
    a = np.abs(fw)
    cand = np.flatnonzero(ok[1:-1] & ok[:-2] & ok[2:] & (a[1:-1] <= a[:-2]) & (a[1:-1] <= a[2:])
                          & (s[1:-1] == s[:-2]) & (s[1:-1] == s[2:]) & (s[1:-1] != 0)
                          & near[1:-1]) + 1
    for i in cand:
        sg = s[i]
        res = minimize_scalar(lambda x, sg=sg: sg * f(x), bounds=(w[i - 1], w[i + 1]),
                              method="bounded", options={"xatol": 1e-12 * w[i]})
        if sg * f(res.x) < 0:
            roots.extend(_root(f, w[i - 1], res.x) + _root(f, res.x, w[i + 1]))
    roots = sorted(roots)
    return [x for i, x in enumerate(roots) if i == 0 or x - roots[i - 1] > 1e-9 * x]


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True)
class LoopMargins:
    """Loop-at-a-time margins of one channel, the other channels closed.

    Attributes
    ----------
    channel, location : str
    gain_increase : float
        Smallest factor ``k > 1`` on the channel that destabilises the loop (``inf``: none).
    gain_decrease : float
        Largest factor ``0 <= k < 1`` that destabilises it (``0``: none down to open loop).
    gain_increase_hz, gain_decrease_hz : float
        Phase-crossover frequencies of those factors (Hz; ``nan`` if none).
    phase_margin_deg : float
        Smallest phase change (either sign) that destabilises (deg; ``inf``: no crossover).
    phase_hz : float
        Its gain crossover (Hz).
    delay_margin_s : float
        Smallest pure delay in this channel alone that destabilises (s; ``inf``: none).
    delay_hz : float
    crossovers_hz : tuple of float
        Every gain crossover ``|L_j| = 1`` (Hz).
    """

    channel: str
    location: str
    gain_increase: float
    gain_decrease: float
    gain_increase_hz: float
    gain_decrease_hz: float
    phase_margin_deg: float
    phase_hz: float
    delay_margin_s: float
    delay_hz: float
    crossovers_hz: tuple = ()

    @property
    def gain_increase_db(self) -> float:
        """Upward gain margin (dB, ``inf`` if none)."""
        return float(20 * np.log10(self.gain_increase))

    @property
    def gain_decrease_db(self) -> float:
        """Downward gain margin as a positive number of dB (``inf`` if none)."""
        with np.errstate(divide="ignore"):
            return float(-20 * np.log10(self.gain_decrease))

    @property
    def gain_margin_db(self) -> float:
        """The smaller of the upward and downward gain margins (dB)."""
        return min(self.gain_increase_db, self.gain_decrease_db)


@dataclass(frozen=True)
class DiskMargin:
    """Balanced (skew 0) disk margin of a loop.

    Attributes
    ----------
    location : str
    alpha : float
        ``α_max``: every simultaneous variation ``f_i = (2 + δ_i)/(2 - δ_i)``, ``|δ_i| < α``
        keeps the loop stable (``inf``: no destabilising variation).
    frequency_hz : float
        Where the peak of ``μ`` (or ``σ_max``) of ``S - I/2`` lies.
    structure : str
        ``"independent"`` (one complex scalar per channel, ``μ``) or ``"coupled"`` (full
        block, ``σ_max``).
    exact : bool
        The value is the margin (``σ_max``; ``μ`` with at most three channels), not a lower
        bound of it.
    """

    location: str
    alpha: float
    frequency_hz: float
    structure: str
    exact: bool

    @property
    def gain_range(self) -> tuple[float, float]:
        """Gain factors ``(low, high)`` tolerated simultaneously in every channel."""
        a = self.alpha
        if a >= 2:
            return 0.0, float("inf")
        return (2 - a) / (2 + a), (2 + a) / (2 - a)

    @property
    def gain_db(self) -> float:
        """``±`` disk-based gain margin (dB)."""
        return float(20 * np.log10(self.gain_range[1]))

    @property
    def phase_deg(self) -> float:
        """``±`` disk-based phase margin (deg)."""
        return float(np.degrees(2 * np.arctan(self.alpha / 2)))


@dataclass(frozen=True)
class DelayMargin:
    """Smallest pure delay common to every channel that destabilises the loop.

    Attributes
    ----------
    delay_s : float
        ``inf`` if no delay destabilises (no eigenvalue of ``L(jω)`` of modulus 1).
    frequency_hz : float
        Where the destabilised pole crosses the axis.
    """

    delay_s: float
    frequency_hz: float


def disk_alpha(gain_db: float) -> float:
    """The balanced-disk ``α`` whose gain range is ``±gain_db``: ``2 (g - 1)/(g + 1)``."""
    g = 10 ** (gain_db / 20)
    return 2 * (g - 1) / (g + 1)


@dataclass(frozen=True)
class MarginRequirement:
    """A stated stability-margin requirement.

    Defaults: the classical flight-control margins (MIL-F-9490D §3.1.3.6, SAE AS94900 as
    commonly quoted for the nominal flight condition): ``±6 dB`` gain and ``±45°`` phase, loop
    at a time, at every actuator input and every sensor output; their simultaneous
    counterpart, a multiloop balanced disk margin at input and output whose gain range is
    ``±6 dB`` (``α >= 2/3``, ``±36.9°``); and a delay margin of at least the digital
    controller's delay, one sample of computation plus half a sample of zero-order hold
    (``1.5 T = 15 ms`` at 100 Hz).

    Attributes
    ----------
    gain_db, phase_deg : float
    disk_gain_db : float or None
        ``None``: no disk-margin floor.
    delay_s : float or None
    source : str
    """

    gain_db: float = 6.0
    phase_deg: float = 45.0
    disk_gain_db: float | None = 6.0
    delay_s: float | None = 0.015
    source: str = ("MIL-F-9490D / SAE AS94900 (6 dB, 45 deg loop at a time); multiloop disk "
                   "with the same 6 dB; delay >= 1.5 samples at 100 Hz")

    def __post_init__(self):
        for key in ("gain_db", "phase_deg", "disk_gain_db", "delay_s"):
            v = getattr(self, key)
            if v is not None and not (isinstance(v, (int, float, np.floating))
                                      and np.isfinite(v) and v >= 0):
                raise ValueError(f"MarginRequirement.{key} must be a finite number >= 0 or "
                                 f"None, found {v!r}")

    @property
    def disk_alpha(self) -> float | None:
        """The ``α`` floor of the disk requirement."""
        return None if self.disk_gain_db is None else disk_alpha(self.disk_gain_db)


@dataclass(frozen=True)
class ModeShift:
    """Closed-loop modes that the gain moves (the others are fixed modes of the loop).

    Modes that no output-feedback gain can move -- uncontrollable from the surfaces or
    unobservable in the sensors, such as the aerodynamically uncoupled in-plane wing modes --
    keep their open-loop eigenvalue exactly and say nothing about the gain.

    Attributes
    ----------
    n_moved, n_fixed : int
        Modes moved by more than ``rtol |λ|`` from their open-loop eigenvalue, and the rest.
    abscissa : float
        Largest real part among the moved modes (1/s; ``-inf`` if none).
    min_damping : float
        Smallest damping ratio among the moved oscillatory modes (``nan`` if none).
    frequency_hz : float
        Frequency of that least-damped moved mode.
    open_loop_damping : float
        Damping ratio of the open-loop mode it came from.
    """

    n_moved: int
    n_fixed: int
    abscissa: float
    min_damping: float
    frequency_hz: float
    open_loop_damping: float


@limit_blas_threads
def moved_modes(A_open: np.ndarray, A_closed: np.ndarray, *, rtol: float = 1e-5) -> ModeShift:
    """The modes the gain moves: closed-loop eigenvalues matched to open-loop ones.

    The eigenvalues are paired by a minimum-total-distance assignment (a moved mode's
    open-loop origin); a closed-loop eigenvalue within ``rtol |λ_open|`` of its partner, or of
    any open-loop eigenvalue (relative: no absolute threshold on a frequency), is a fixed
    mode: a dynamic compensator's estimator keeps a copy of every plant mode it can neither
    see nor drive, which the one-to-one pairing would match to a compensator state.
    """
    lo = np.linalg.eigvals(A_open)
    lc = np.linalg.eigvals(A_closed)
    if lo.size != lc.size:
        raise ShapeError("A_closed", A_open.shape, A_closed.shape, "same size as A_open")
    cost = np.abs(lc[:, None] - lo[None, :])
    r, c = linear_sum_assignment(cost)
    d = cost[r, c]
    tiny = np.finfo(float).tiny
    nearest = np.argmin(cost[r], axis=1)
    moved = ((d > rtol * np.maximum(np.abs(lo[c]), tiny))
             & (cost[r, nearest] > rtol * np.maximum(np.abs(lo[nearest]), tiny)))
    lm, lom = lc[r][moved], lo[c][moved]
    osc = np.abs(lm.imag) > 0
    if osc.any():
        zeta = -lm.real / np.abs(lm)
        zeta_o = -lom.real / np.maximum(np.abs(lom), np.finfo(float).tiny)
        i = np.flatnonzero(osc)[np.argmin(zeta[osc])]
        zmin, f, z0 = float(zeta[i]), float(abs(lm[i].imag) / _TWO_PI), float(zeta_o[i])
    else:
        zmin = f = z0 = float("nan")
    return ModeShift(n_moved=int(moved.sum()), n_fixed=int((~moved).sum()),
                     abscissa=float(lm.real.max()) if lm.size else float("-inf"),
                     min_damping=zmin, frequency_hz=f, open_loop_damping=z0)


# ----------------------------------------------------------------------------- SISO margins
def _siso_from_scan(scan: _Scan, j: int) -> LoopMargins:
    """Margins of channel ``j`` from the scan's MIMO response (others closed, pointwise)."""
    loop = scan.loop
    k = loop.k
    S = np.eye(k)
    S[j, j] = 0.0

    def lj(L):                       # (..., k, k) -> (...) complex
        return _solve(np.eye(k) + L @ S, L[..., :, [j]])[..., j, 0]

    w, Lw = scan.w, lj(scan.L)

    def one(x):
        return complex(lj(scan.at(x)[None])[0])

    absL = np.abs(Lw)
    with np.errstate(divide="ignore", invalid="ignore"):
        mag = np.log(absL)
        sn = Lw.imag / absL          # sin(arg L): zero where L_j is real; normalised, smooth

    def logmag(x):
        v = abs(one(x))
        return float(np.log(v)) if v > 0 else -np.inf

    def sin_arg(x):
        v = one(x)
        return float(v.imag / abs(v)) if v != 0 else np.nan

    # gain crossovers |L_j| = 1; near misses: local extrema within a factor 2 of 1
    wc = [x for x in _crossings(logmag, w, mag, near=np.abs(mag) < np.log(2.0))
          if scan.in_band(x)]
    pm, pm_w, tau, tau_w = np.inf, np.nan, np.inf, np.nan
    for x in wc:
        ph = float(np.angle(one(x)))
        m = abs(float(np.angle(np.exp(1j * (ph + np.pi)))))     # |arg L + 180 deg|
        if m < pm:
            pm, pm_w = m, x
        if x > 0:
            t = float(np.mod(ph + np.pi, _TWO_PI)) / x
            if t < tau:
                tau, tau_w = t, x
    L_inf = complex(lj(scan.L_inf[None])[0])
    if abs(L_inf) >= 1 and np.isinf(scan.band[1]):
        tau, tau_w = 0.0, np.inf      # |L(j inf)| >= 1: any delay gives a neutral instability
    # phase crossovers L_j real (k = -1/Re L_j); near misses only where |L_j| > 1/20 (20 dB)
    wp = [x for x in _crossings(sin_arg, w, sn, near=(absL > 0.05) & (np.abs(sn) < 0.5))
          if scan.in_band(x)]
    crit = []
    for x in wp:
        v = one(x)
        if v.real < 0:
            crit.append((-1.0 / v.real, x))
    ends = [(np.inf, L_inf)] if np.isinf(scan.band[1]) else []
    if w[0] == 0 and scan.band[0] == 0:
        ends.append((0.0, Lw[0]))
    for x, v in ends:
        if np.isfinite(v) and v.real < 0 and abs(v.imag) <= 1e-12 * abs(v):
            crit.append((-1.0 / v.real, x))
    up = [(c, x) for c, x in crit if c > 1]
    dn = [(c, x) for c, x in crit if 0 <= c < 1]
    ku, kuw = min(up) if up else (np.inf, np.nan)
    kd, kdw = max(dn) if dn else (0.0, np.nan)
    return LoopMargins(channel=loop.names[j], location=loop.location, gain_increase=float(ku),
                       gain_decrease=float(kd), gain_increase_hz=float(kuw) / _TWO_PI,
                       gain_decrease_hz=float(kdw) / _TWO_PI,
                       phase_margin_deg=float(np.degrees(pm)), phase_hz=float(pm_w) / _TWO_PI,
                       delay_margin_s=float(tau), delay_hz=float(tau_w) / _TWO_PI,
                       crossovers_hz=tuple(float(x) / _TWO_PI for x in wc))


@limit_blas_threads
def loop_at_a_time(loop: LoopTransfer, *, band_hz=None) -> list[LoopMargins]:
    """Loop-at-a-time gain, phase and delay margins of every channel of ``loop``.

    Parameters
    ----------
    loop : LoopTransfer
    band_hz : (float, float or None), optional
        Count only crossings in this frequency band (Hz); default all frequencies.

    Returns
    -------
    list of LoopMargins
    """
    scan = _Scan(loop, band_hz=band_hz)
    return [_siso_from_scan(scan, j) for j in range(loop.k)]


# ----------------------------------------------------------------------------- disk margins
def _scaled_sigma(M: np.ndarray, x: np.ndarray) -> tuple[float, np.ndarray]:
    """``log σ_max(D M D^-1)``, ``D = diag(e^x)``, and its gradient ``|u|² - |v|²``."""
    d = np.exp(x)
    U, s, Vh = np.linalg.svd((d[:, None] * M) / d[None, :])
    return float(np.log(s[0])), np.abs(U[:, 0]) ** 2 - np.abs(Vh[0]) ** 2


@limit_blas_threads
def mu_upper_bound(M: np.ndarray) -> float:
    """``inf_D σ_max(D M D^-1)`` over positive diagonal ``D``: the upper bound of the
    structured singular value for one complex scalar per channel.

    ``log σ_max(e^X M e^-X)`` is convex in the diagonal ``X`` (Sezginer & Overton 1990), so a
    descent from the Perron scaling of ``|M|`` (BFGS on the exact gradient
    ``σ (|u_i|² - |v_i|²)`` of the top singular pair) finds the infimum; it equals ``μ`` for up
    to three channels.
    """
    M = np.asarray(M, complex)
    k = M.shape[0]
    if k == 1:
        return float(abs(M[0, 0]))
    scale = float(np.abs(M).max())
    if scale == 0 or not np.isfinite(scale):
        return float(scale)
    M = M / scale
    x0 = _perron_log_scaling(np.abs(M))

    def f(y):
        v, g = _scaled_sigma(M, np.r_[0.0, y])
        return v, g[1:]

    best = min(f(x0[1:] - x0[0])[0], f(np.zeros(k - 1))[0])
    if k == 2:              # one scaling: Brent's method on the convex scalar function
        y0 = float(x0[1] - x0[0])
        res = minimize_scalar(lambda y: f(np.array([y]))[0], bracket=(y0 - 1.0, y0 + 1.0),
                              tol=1e-10)
        return float(np.exp(min(best, float(res.fun)))) * scale
    res = minimize(f, x0[1:] - x0[0], jac=True, method="BFGS",
                   options={"gtol": 1e-10, "maxiter": 200})
    best = min(best, float(res.fun))
    if not res.success:     # a kink (repeated top singular value): finish without gradients
        res = minimize(lambda y: f(y)[0], res.x, method="Nelder-Mead",
                       options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 2000})
        best = min(best, float(res.fun))
    return float(np.exp(best)) * scale


def _perron_log_scaling(A: np.ndarray) -> np.ndarray:
    """``log d`` with ``d = sqrt(y / x)``, ``x, y`` the right and left Perron vectors of each
    ``A`` of a stack ``(..., k, k)`` (then ``σ_max(D A D^-1)`` is the Perron root of an
    irreducible ``A >= 0``); zero where the vectors are not positive."""
    A = A + 1e-9 * np.abs(A).max(axis=(-2, -1), keepdims=True)
    lam, vr = np.linalg.eig(A)
    lt, vl = np.linalg.eig(np.swapaxes(A, -1, -2))
    ir = np.argmax(lam.real, axis=-1)[..., None, None]
    il = np.argmax(lt.real, axis=-1)[..., None, None]
    x = np.abs(np.take_along_axis(vr, ir, axis=-1))[..., 0]
    y = np.abs(np.take_along_axis(vl, il, axis=-1))[..., 0]
    good = np.all(x > 0, axis=-1) & np.all(y > 0, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = 0.5 * np.log(y / x)
    return np.where(good[..., None], out, 0.0)


def _perron_bound(Mw: np.ndarray) -> np.ndarray:
    """``σ_max(D M D^-1)`` with the Perron scaling, for a stack: an upper bound of ``μ``."""
    out = np.full(Mw.shape[0], np.nan)
    ok = np.all(np.isfinite(Mw), axis=(-2, -1))
    if ok.any():
        M = Mw[ok]
        d = np.exp(_perron_log_scaling(np.abs(M)))
        out[ok] = np.linalg.svd(d[..., :, None] * M / d[..., None, :], compute_uv=False)[..., 0]
    return out


def _sigma_max(X: np.ndarray) -> np.ndarray:
    """Largest singular value of each matrix of a stack (NaN where not finite)."""
    out = np.full(X.shape[:-2], np.nan)
    ok = np.all(np.isfinite(X), axis=(-2, -1))
    if ok.any():
        out[ok] = np.linalg.svd(X[ok], compute_uv=False)[..., 0]
    return out


def _balanced(L: np.ndarray) -> np.ndarray:
    """``S - I/2`` with ``S = (I + L)^-1`` (stack; NaN where ``I + L`` is singular)."""
    k = L.shape[-1]
    eye = np.eye(k)
    return _solve(eye + L, np.broadcast_to(eye, L.shape)) - 0.5 * eye


def _disk(scan: _Scan, structure: str) -> DiskMargin:
    loop = scan.loop
    w = scan.w
    inb = scan.in_band(w)
    Mw = _balanced(scan.L)
    independent = structure == "independent" and loop.k > 1
    sig = np.where(inb, _sigma_max(Mw), np.nan)

    def val(x):
        M = _balanced(scan.at(x)[None])[0]
        if not np.all(np.isfinite(M)):
            return np.nan
        return mu_upper_bound(M) if independent else float(_sigma_max(M[None])[0])

    if independent:
        vals = np.full_like(sig, np.nan)
        ub = np.where(inb, np.minimum(sig, _perron_bound(Mw)), np.nan)
        best = -np.inf
        for i in np.argsort(np.where(np.isfinite(ub), -ub, np.inf)):
            if not ub[i] > best:         # mu <= this bound: no later grid point can win
                break
            vals[i] = mu_upper_bound(Mw[i])
            best = max(best, vals[i])
    else:
        vals = sig
    peak_v, peak_w = -np.inf, np.nan
    if np.any(np.isfinite(vals)):
        top = np.nanmax(vals)
        peak_v, peak_w = top, w[int(np.nanargmax(vals))]
        # refine every grid peak that could reach the maximum on its bracket
        for i in np.flatnonzero(np.isfinite(vals) & (vals >= 0.5 * top)):
            lo_i, hi_i = max(i - 1, 0), min(i + 1, len(w) - 1)
            nb = vals[[lo_i, hi_i]]
            if np.any(np.isfinite(nb) & (nb > vals[i])):
                continue
            a, b = max(w[lo_i], scan.band[0]), min(w[hi_i], scan.band[1])
            if not b > a:
                continue
            res = minimize_scalar(lambda x: -val(x), bounds=(a, b), method="bounded",
                                  options={"xatol": 1e-10 * max(w[i], w[hi_i])})
            if np.isfinite(res.fun) and -res.fun > peak_v:
                peak_v, peak_w = -float(res.fun), float(res.x)
    if np.isinf(scan.band[1]):
        M_inf = _balanced(scan.L_inf[None])[0]        # omega -> infinity: S = (I + D)^-1
        v_inf = mu_upper_bound(M_inf) if independent else float(_sigma_max(M_inf[None])[0])
        if v_inf > peak_v:
            peak_v, peak_w = v_inf, np.inf
    alpha = 1.0 / peak_v if peak_v > 0 else np.inf
    return DiskMargin(location=loop.location, alpha=float(alpha),
                      frequency_hz=float(peak_w) / _TWO_PI,
                      structure="independent" if independent else "coupled",
                      exact=bool(not independent or loop.k <= 3))


@limit_blas_threads
def disk_margin(loop: LoopTransfer, *, structure: str = "independent",
                band_hz=None) -> DiskMargin:
    """Balanced multiloop disk margin of ``loop`` (see the module docstring).

    Parameters
    ----------
    loop : LoopTransfer
    structure : {"independent", "coupled"}
        Independent complex variations per channel (``μ``) or a full complex block
        (``σ_max``; depends on the channels' scaling). The same for one channel.
    band_hz : (float, float or None), optional
        Frequency band searched (Hz); default all frequencies.

    Returns
    -------
    DiskMargin

    Raises
    ------
    OptionError
        Unknown ``structure``.
    """
    if structure not in ("independent", "coupled"):
        raise OptionError("structure", "'independent' or 'coupled'", structure,
                          context="disk_margin")
    return _disk(_Scan(loop, band_hz=band_hz), structure)


# ----------------------------------------------------------------------------- delay margin
def _delay(scan: _Scan) -> DelayMargin:
    w = scan.w
    k = scan.loop.k

    def moduli(L):
        out = np.full(L.shape[:-1], np.nan)
        ok = np.all(np.isfinite(L), axis=(-2, -1))
        if ok.any():
            out[ok] = np.sort(np.abs(np.linalg.eigvals(L[ok])), axis=-1)
        return out

    with np.errstate(divide="ignore"):
        r = np.log(moduli(scan.L))
    tau, tau_w = np.inf, np.nan
    for i in range(k):
        def f(x, i=i):
            v = moduli(scan.at(x)[None])[0, i]
            return float(np.log(v)) if v > 0 else -np.inf

        for x in _crossings(f, w, r[:, i], near=np.abs(r[:, i]) < np.log(2.0)):
            if x <= 0 or not scan.in_band(x):
                continue
            lam = np.linalg.eigvals(scan.at(x))
            if not np.all(np.isfinite(lam)):
                continue
            lam = lam[np.argmin(np.abs(np.abs(lam) - 1))]
            t = float(np.mod(np.angle(lam) + np.pi, _TWO_PI)) / x
            if t < tau:
                tau, tau_w = t, x
    if np.isinf(scan.band[1]) and np.max(np.abs(np.linalg.eigvals(scan.L_inf)),
                                         initial=0.0) >= 1:
        tau, tau_w = 0.0, np.inf
    return DelayMargin(delay_s=float(tau), frequency_hz=float(tau_w) / _TWO_PI)


@limit_blas_threads
def delay_margin(loop: LoopTransfer, *, band_hz=None) -> DelayMargin:
    """Smallest delay common to every channel that destabilises ``loop``.

    Parameters
    ----------
    loop : LoopTransfer
    band_hz : (float, float or None), optional
        Frequency band of the crossings counted (Hz); default all frequencies.
    """
    return _delay(_Scan(loop, band_hz=band_hz))


# ----------------------------------------------------------------------------- the report
@dataclass
class MarginReport:
    """Stability margins of one loop ``u = -G y`` and the requirement checked.

    Attributes
    ----------
    stable : bool
        The nominal closed loop is Hurwitz (margins are computed only then).
    loops : list of LoopMargins
        Loop at a time: every actuator input, then every sensor output.
    disk_input, disk_output : DiskMargin
        Multiloop disk margins, independent variations per channel.
    disk_input_coupled, disk_output_coupled : DiskMargin
        The same for a full complex block (``σ_max``).
    delay : DelayMargin
        Common delay margin (every channel delayed alike).
    requirement : MarginRequirement
    """

    stable: bool
    loops: list
    disk_input: DiskMargin | None
    disk_output: DiskMargin | None
    disk_input_coupled: DiskMargin | None
    disk_output_coupled: DiskMargin | None
    delay: DelayMargin | None
    requirement: MarginRequirement
    abscissa: float = float("nan")
    band_hz: tuple | None = None

    def loop_table(self) -> pd.DataFrame:
        """One row per broken loop: gain margins (factor, dB, Hz), phase and delay margins."""
        rows = []
        for lm in self.loops:
            rows.append({"location": lm.location, "channel": lm.channel,
                         "GM_up_dB": lm.gain_increase_db, "GM_up_Hz": lm.gain_increase_hz,
                         "GM_down_dB": lm.gain_decrease_db,
                         "GM_down_Hz": lm.gain_decrease_hz,
                         "PM_deg": lm.phase_margin_deg, "PM_Hz": lm.phase_hz,
                         "delay_margin_ms": 1e3 * lm.delay_margin_s})
        return pd.DataFrame(rows)

    def checks(self) -> pd.DataFrame:
        """The requirement item by item: ``item, value, required, ok``."""
        req = self.requirement
        rows = []
        if not self.stable:
            return pd.DataFrame([{"item": "nominal closed loop stable", "value": False,
                                  "required": True, "ok": False}])
        if req.gain_db is not None:
            v = min(lm.gain_margin_db for lm in self.loops) if self.loops else np.inf
            rows.append({"item": "loop-at-a-time gain margin (dB, min over loops and "
                                 "directions)", "value": v, "required": req.gain_db,
                         "ok": bool(v >= req.gain_db)})
        if req.phase_deg is not None:
            v = min(lm.phase_margin_deg for lm in self.loops) if self.loops else np.inf
            rows.append({"item": "loop-at-a-time phase margin (deg, min over loops)",
                         "value": v, "required": req.phase_deg, "ok": bool(v >= req.phase_deg)})
        if req.disk_alpha is not None:
            for dm in (self.disk_input, self.disk_output):
                rows.append({"item": f"multiloop disk margin alpha at the {dm.location}",
                             "value": dm.alpha, "required": req.disk_alpha,
                             "ok": bool(dm.alpha >= req.disk_alpha)})
        if req.delay_s is not None:
            v = self.delay.delay_s
            rows.append({"item": "delay margin, all channels (s)", "value": v,
                         "required": req.delay_s, "ok": bool(v >= req.delay_s)})
        return pd.DataFrame(rows)

    @property
    def meets_requirement(self) -> bool:
        """Every item of :meth:`checks` holds."""
        return bool(self.checks()["ok"].all())

    def summary(self) -> dict:
        """One flat row: the worst loop-at-a-time margins, the disk and delay margins."""
        if not self.stable:
            return {"margins_stable": False, "meets_margin_requirement": False}
        gm = min(self.loops, key=lambda lm: lm.gain_margin_db)
        pm = min(self.loops, key=lambda lm: lm.phase_margin_deg)
        return {"margins_stable": True,
                "GM_min_dB": gm.gain_margin_db, "GM_min_loop": f"{gm.location}:{gm.channel}",
                "PM_min_deg": pm.phase_margin_deg,
                "PM_min_loop": f"{pm.location}:{pm.channel}",
                "disk_alpha_in": self.disk_input.alpha,
                "disk_gain_dB_in": self.disk_input.gain_db,
                "disk_phase_deg_in": self.disk_input.phase_deg,
                "disk_alpha_out": self.disk_output.alpha,
                "disk_gain_dB_out": self.disk_output.gain_db,
                "disk_phase_deg_out": self.disk_output.phase_deg,
                "delay_margin_ms": 1e3 * self.delay.delay_s,
                "delay_margin_Hz": self.delay.frequency_hz,
                "meets_margin_requirement": self.meets_requirement}


@limit_blas_threads
def loop_margins(plant, G, *, requirement: MarginRequirement | None = None,
                 input_names=None, output_names=None, band_hz=None) -> MarginReport:
    """Every margin of the loop ``u = -G y`` around ``plant`` (see the module docstring).

    Parameters
    ----------
    plant : object with ``A``, ``Bu``, ``Cy``, ``Dyu``
        The loop's plant with its actuators and sensor dynamics (a
        :class:`~lmi_sof.gla.system.Channel` or a :class:`~lmi_sof.plant.Plant`).
    G : (m, p) array
    requirement : MarginRequirement, optional
        Default :class:`MarginRequirement()`.
    input_names, output_names : sequence of str, optional
    band_hz : (float, float or None), optional
        Count only crossings and peaks in this band (Hz); default all frequencies. A band
        is a diagnosis (which frequencies set the margins), not a weaker requirement.

    Returns
    -------
    MarginReport
        ``stable=False`` (and no margins) if the nominal loop is not stable.

    Raises
    ------
    ShapeError, NonFiniteError
        ``G`` is not a finite ``m x p`` matrix.
    """
    req = MarginRequirement() if requirement is None else requirement
    if band_hz is not None:
        lo, hi = band_hz
        if not (np.isfinite(lo) and lo >= 0 and (hi is None or hi > lo)):
            raise OptionError("band_hz", "(f_lo >= 0, f_hi > f_lo or None)", band_hz,
                              context="loop_margins")
    Li = loop_transfer(plant, G, at="input", names=input_names)
    Lo = loop_transfer(plant, G, at="output", names=output_names)
    absc = float(np.linalg.eigvals(Li.closed_loop_matrix()).real.max(initial=-np.inf))
    if not absc < 0:
        return MarginReport(stable=False, loops=[], disk_input=None, disk_output=None,
                            disk_input_coupled=None, disk_output_coupled=None, delay=None,
                            requirement=req, abscissa=absc, band_hz=band_hz)
    if not np.any(Li.C) and not np.any(Li.D):     # G = 0: no loop, nothing to destabilise
        inf = float("inf")
        loops = [LoopMargins(channel=nm, location=L.location, gain_increase=inf,
                             gain_decrease=0.0, gain_increase_hz=np.nan,
                             gain_decrease_hz=np.nan, phase_margin_deg=inf, phase_hz=np.nan,
                             delay_margin_s=inf, delay_hz=np.nan)
                 for L in (Li, Lo) for nm in L.names]
        disks = [DiskMargin(location=loc, alpha=inf, frequency_hz=np.nan, structure=st,
                            exact=True) for st in ("independent", "coupled")
                 for loc in ("input", "output")]
        return MarginReport(stable=True, loops=loops, disk_input=disks[0],
                            disk_output=disks[1], disk_input_coupled=disks[2],
                            disk_output_coupled=disks[3],
                            delay=DelayMargin(delay_s=inf, frequency_hz=np.nan),
                            requirement=req, abscissa=absc, band_hz=band_hz)
    si, so = _Scan(Li, band_hz=band_hz), _Scan(Lo, band_hz=band_hz)
    loops = ([_siso_from_scan(si, j) for j in range(Li.k)]
             + [_siso_from_scan(so, j) for j in range(Lo.k)])
    return MarginReport(stable=True, loops=loops,
                        disk_input=_disk(si, "independent"),
                        disk_output=_disk(so, "independent"),
                        disk_input_coupled=_disk(si, "coupled"),
                        disk_output_coupled=_disk(so, "coupled"),
                        delay=_delay(si if Li.k <= Lo.k else so), requirement=req,
                        abscissa=absc, band_hz=band_hz)


def margins(system, G, *, requirement: MarginRequirement | None = None,
            band_hz=None) -> MarginReport:
    """:func:`loop_margins` of a :class:`~lmi_sof.gla.system.GLASystem`.

    The loop is the system's gust channel without its gust input: aircraft, actuators and the
    sensor set's dynamics; the input channels are named after the surfaces' deflection
    outputs, the output channels after the measurements.
    """
    ch = system.gust
    inputs = list(system.limits.deflection)
    if len(inputs) != ch.Bu.shape[1]:
        inputs = None
    return loop_margins(ch, G, requirement=requirement, input_names=inputs,
                        output_names=list(ch.measurement_names), band_hz=band_hz)
