"""Flutter: p-k on the exact interpolated GAFs and the state-space eigenvalues.

Follows section 2.5 of the thesis the package reproduces (flutter of the symmetric model at
M 0.71, rho 0.53 kg/m^3, speed varied at fixed Mach and density).

The p-k iteration (Hassig) solves, for each structural root and each speed,
``[p^2 M + p (C - q (b/V) Im Q(k)/k) + (K - q Re Q(k))] h = 0`` with ``k = Im(p) b / V`` updated
until it is consistent. The Mach number is held fixed (non-matched, constant density), as in
the thesis' flutter diagrams (M 0.71, rho 0.53 kg/m^3).

Root tracking. Each branch is followed by continuation in speed from a low start speed
(``v_start``, default 5 m/s, where the roots are still at the in-vacuo values) using the full
complex root and the mode shape (MAC) of the previous step. Starting directly at the first
reported speed from the in-vacuo frequencies is *not* safe: at 100 m/s the HT mode (9.34 Hz in
vacuo) has already moved onto the aerodynamically uncoupled wing in-plane mode (9.66 Hz), so a
nearest-root pick swapped it onto that branch and the HT flutter root near 11.4 Hz was never
tracked. :func:`pk_matched_roots` is the tracking-free check: it scans the reduced frequency
and returns every p-k-consistent root at one speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .actuators import actuator_matrices
from .assemble import GeneralizedStructure, assemble
from .response import GafInterpolant
from .rfa import RationalFit

__all__ = ["FlutterResult", "pk_flutter", "flutter_crossings", "pk_matched_roots",
           "state_space_roots", "state_space_flutter_speed", "closed_loop_matrix"]


@dataclass
class FlutterResult:
    """Roots over speed.

    Attributes
    ----------
    velocity : (nv,) m/s
    freq_hz : (nv, nr) frequency of each tracked root
    damping : (nv, nr) damping ratio ``-Re p / |p|``
    names : names of the tracked roots (the structural coordinate they start from)
    """

    velocity: np.ndarray
    freq_hz: np.ndarray
    damping: np.ndarray
    names: list

    def flutter_speed(self) -> float:
        """Lowest speed where a root is unstable: the first speed if a root already is there,
        else the lowest zero-damping crossing (inf if none in the range)."""
        first = self.damping[0]
        if np.any(np.isfinite(first) & (first < 0)):
            return float(self.velocity[0])
        v = flutter_crossings(self.velocity, self.damping)
        return min(v) if v else float("inf")

    def flutter_branch(self) -> tuple[str, float] | None:
        """Name and frequency (Hz) of the branch that crosses first (None if none)."""
        best = None
        for j, name in enumerate(self.names):
            v = flutter_crossings(self.velocity, self.damping[:, j:j + 1])
            if v and (best is None or min(v) < best[0]):
                f = float(np.interp(min(v), self.velocity, self.freq_hz[:, j]))
                best = (min(v), name, f)
        return None if best is None else (best[1], best[2])


def flutter_crossings(V: np.ndarray, damping: np.ndarray) -> list[float]:
    """Speeds where a damping column changes sign from positive (stable) to negative."""
    out = []
    for j in range(damping.shape[1]):
        g = damping[:, j]
        for i in range(len(V) - 1):
            if np.isfinite(g[i]) and np.isfinite(g[i + 1]) and g[i] > 0 >= g[i + 1]:
                out.append(float(V[i] + (V[i + 1] - V[i]) * g[i] / (g[i] - g[i + 1])))
    return out


def _pk_matrix(M, C, K, Qi, q, V, b, k, fb=None):
    """First-order p-k matrix at fixed ``k``; ``fb`` closes the loop (see :class:`_Feedback`)."""
    n = M.shape[0]
    Q = Qi(np.array([k]))[0]
    Keff = K - q * Q.real
    Ceff = C - q * (b / V) * Q.imag / k
    Minv = np.linalg.inv(M)
    if fb is None:
        return np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ Keff, -Minv @ Ceff]])
    # h'' = Hh h + Hv h' + Ha xa (servo positions push the surfaces through K_delta);
    # y = [acc rows . h'', pitch rows . h'];  xa' = Aa xa + Ba u,  u = -G y
    Hh, Hv, Ha = -Minv @ Keff, -Minv @ Ceff, Minv @ fb.Fa
    na = fb.Aa.shape[0]
    Cy = np.vstack([fb.Sacc @ np.hstack([Hh, Hv, Ha]),
                    np.hstack([np.zeros((fb.Sp.shape[0], n)), fb.Sp, np.zeros((fb.Sp.shape[0],
                                                                               na))])])
    BG = fb.Ba @ fb.G @ Cy
    top = np.hstack([np.zeros((n, n)), np.eye(n), np.zeros((n, na))])
    return np.vstack([top, np.hstack([Hh, Hv, Ha]),
                      np.hstack([np.zeros((na, 2 * n)), fb.Aa]) - BG])


@dataclass(frozen=True)
class _Feedback:
    """Output feedback ``u = -G y`` through the servos for the p-k matrix.

    ``y`` = the structure's accelerometers (``acc`` rows on h'') then the pitch rate
    (``pitch`` row on h'), i.e. the order of the model's ``MEASUREMENTS``.
    """

    G: np.ndarray
    Sacc: np.ndarray
    Sp: np.ndarray
    Fa: np.ndarray
    Aa: np.ndarray
    Ba: np.ndarray

    @classmethod
    def of(cls, struct: GeneralizedStructure, G: np.ndarray) -> _Feedback:
        n, nm = struct.nh, struct.nh - 2
        Sacc = np.zeros((struct.acc.shape[0], n))
        Sacc[:, :nm] = struct.acc
        Sp = np.zeros((1, n))
        Sp[:, :nm] = struct.pitch
        Aa, Ba = actuator_matrices(struct.actuators)
        Fa = np.zeros((n, Aa.shape[0]))
        for i, a in enumerate(struct.actuators):
            Fa[nm + i, 2 * i] = a.k_hinge
        G = np.asarray(G, float)
        if G.shape != (Ba.shape[1], Sacc.shape[0] + 1):
            from lmi_sof.errors import ShapeError

            raise ShapeError("G", (Ba.shape[1], Sacc.shape[0] + 1), G.shape,
                             "u = -G y on the accelerometers and the pitch rate")
        return cls(G=G, Sacc=Sacc, Sp=Sp, Fa=Fa, Aa=Aa, Ba=Ba)


def _mac(a, b):
    return abs(np.vdot(a, b)) ** 2 / (np.vdot(a, a).real * np.vdot(b, b).real)


def _pk_root(M, C, K, Qi, q, V, b, lam_guess, vec_guess=None, tol=1e-7, max_iter=60,
             fb=None):
    """p-k iteration for one branch; the root is picked by proximity and mode-shape MAC."""
    lam = complex(lam_guess)
    k = max(lam.imag * b / V, 1e-3)
    n = M.shape[0]
    vec = vec_guess
    for _ in range(max_iter):
        ev, R = np.linalg.eig(_pk_matrix(M, C, K, Qi, q, V, b, k, fb))
        up = ev.imag > 1e-6
        ev, R = ev[up], R[:n, up]
        if ev.size == 0:
            return complex(np.nan, np.nan), vec
        cost = np.abs(ev - lam) / max(abs(lam), 1e-9)
        if vec is not None:
            cost = cost + np.array([1.0 - _mac(vec, R[:, i]) for i in range(len(ev))])
        i = int(np.argmin(cost))
        lam_new, vec_new = ev[i], R[:, i]
        k_new = max(lam_new.imag * b / V, 1e-3)
        lam, vec_it = lam_new, vec_new
        if abs(k_new - k) < tol:
            break
        k = k_new
    return lam, vec_it


def pk_flutter(struct: GeneralizedStructure, *, k: np.ndarray, Qhh: np.ndarray,
               velocities: np.ndarray, rho: float, b_ref: float,
               skip: tuple[str, ...] = ("heave", "pitch"), v_start: float = 5.0,
               n_ramp: int = 40, G: np.ndarray | None = None) -> FlutterResult:
    """Track the structural roots over ``velocities`` with the p-k method.

    Parameters
    ----------
    struct : GeneralizedStructure
    k, Qhh : tabulated GAFs at the Mach number of interest
    velocities : (nv,) increasing speeds (m/s)
    rho : float
        Air density (kg/m^3).
    b_ref : float
        Reference semichord (m).
    skip : coordinates not tracked (the rigid modes have k -> 0 and are compared through the
        state-space eigenvalues instead).
    v_start, n_ramp : float, int
        The branches start from the in-vacuo roots at ``v_start`` and are continued over
        ``n_ramp`` geometric steps up to ``velocities[0]`` (not reported).
    G : (2, ns + 1) array, optional
        Close ``u = -G y`` through the servos, ``y`` = the structure's accelerometers and the
        pitch rate; the servo states join the p-k matrix (the structural roots are tracked).
    """
    Qi = GafInterpolant(k, Qhh)
    fb = None if G is None else _Feedback.of(struct, G)
    names = [c for c in struct.coord_names if c not in skip]
    idx = [struct.coord_names.index(c) for c in names]
    w_prev = np.sqrt(np.diag(struct.K)[idx] / np.diag(struct.M)[idx])
    lam_prev = (1j * w_prev).astype(complex)
    nh = struct.nh
    vec_prev = [np.eye(nh)[:, i].astype(complex) for i in idx]
    velocities = np.asarray(velocities, float)
    ramp = (np.geomspace(v_start, velocities[0], n_ramp, endpoint=False)
            if velocities[0] > v_start else np.zeros(0))
    F = np.full((len(velocities), len(names)), np.nan)
    G = np.full_like(F, np.nan)
    for iv, V in enumerate(np.r_[ramp, velocities]):
        q = 0.5 * rho * V ** 2
        for j in range(len(names)):
            lam, vec = _pk_root(struct.M, struct.C, struct.K, Qi, q, V, b_ref, lam_prev[j],
                                vec_prev[j], fb=fb)
            if np.isfinite(lam.real):
                lam_prev[j], vec_prev[j] = lam, vec
                if iv >= len(ramp):
                    F[iv - len(ramp), j] = lam.imag / (2 * np.pi)
                    G[iv - len(ramp), j] = -lam.real / abs(lam)
    return FlutterResult(velocity=velocities, freq_hz=F, damping=G, names=names)


def pk_matched_roots(struct: GeneralizedStructure, *, k: np.ndarray, Qhh: np.ndarray,
                     velocity: float, rho: float, b_ref: float, k_max: float | None = None,
                     n_k: int = 1500) -> np.ndarray:
    """Every p-k-consistent root at one speed, found without branch tracking.

    For each reduced frequency ``k_i`` of a fine grid the fixed-``k`` p-k matrix is solved; a
    root is consistent where ``Im(p) b / V - k`` changes sign between neighbouring grid points
    (roots paired by proximity), and it is then refined by the p-k iteration from there.

    Returns
    -------
    (nr,) complex roots ``p`` (rad/s, upper half plane), sorted by frequency.
    """
    Qi = GafInterpolant(k, Qhh)
    V, b = float(velocity), float(b_ref)
    q = 0.5 * rho * V ** 2
    M, C, K = struct.M, struct.C, struct.K
    ks = np.linspace(1e-3, k[-1] if k_max is None else k_max, n_k)
    prev = None
    found: list[complex] = []
    for kk in ks:
        ev = np.linalg.eigvals(_pk_matrix(M, C, K, Qi, q, V, b, kk))
        ev = ev[ev.imag > 1e-6]
        res = ev.imag * b / V - kk
        if prev is not None:
            pev, pres = prev
            for e, r in zip(ev, res, strict=True):
                j = int(np.argmin(np.abs(pev - e)))
                if np.sign(pres[j]) != np.sign(r):
                    lam, _ = _pk_root(M, C, K, Qi, q, V, b, e)
                    if np.isfinite(lam.real) and not any(abs(lam - f) < 1e-6 * abs(lam)
                                                         for f in found):
                        found.append(lam)
        prev = (ev, res)
    out = np.array(found, complex)
    return out[np.argsort(out.imag)]


def closed_loop_matrix(struct: GeneralizedStructure, fit_h: RationalFit,
                       fit_g: list[RationalFit], *, velocity: float, rho: float, b_ref: float,
                       G: np.ndarray | None = None,
                       measurements: tuple[str, ...] | None = None,
                       sensor_filter=None) -> np.ndarray:
    """State matrix of the RFA state space at ``velocity`` (fixed Mach and density).

    With a gain ``G`` the loop is closed through the servos, ``u = -G y`` on the outputs
    ``measurements`` (accelerations, pitch rate; they have no control feedthrough, the servos
    make them strictly proper), so the eigenvalues are those of ``A - B_u G C_y``.

    With ``sensor_filter`` (an object with matrices ``A, B, C``, such as
    :func:`lmi_sof.gla.sensors.sensor_filter`'s: ``xs' = A xs + B y``, ``y_meas = C xs``) the
    gain acts on the filtered signals, ``u = -G y_meas``, ``y`` being the ``measurements``; the
    sensor states join the state vector after the aeroelastic ones::

        [[A_ae, -B_u G C], [B C_y, A]]
    """
    s = assemble(struct, fit_h, fit_g, velocity=velocity, q_dyn=0.5 * rho * velocity ** 2,
                 b_ref=b_ref)
    if G is None:
        return s.A
    if measurements is None:
        raise ValueError("closing the loop needs the measurement names the gain acts on")
    yi = [s.output_names.index(n) for n in measurements]
    G = np.asarray(G, float)
    n_y = len(yi) if sensor_filter is None else np.shape(sensor_filter.C)[0]
    if G.shape != (s.Bu.shape[1], n_y):
        from lmi_sof.errors import ShapeError

        raise ShapeError("G", (s.Bu.shape[1], n_y), G.shape,
                         "u = -G y on " + ", ".join(measurements)
                         + (" (filtered)" if sensor_filter is not None else ""))
    if sensor_filter is None:
        return s.A - s.Bu @ G @ s.C[yi]
    Af, Bf, Cf = (np.asarray(sensor_filter.A, float), np.asarray(sensor_filter.B, float),
                  np.asarray(sensor_filter.C, float))
    if Bf.shape != (Af.shape[0], len(yi)) or Cf.shape[1] != Af.shape[0]:
        from lmi_sof.errors import ShapeError

        raise ShapeError("sensor_filter.B", (Af.shape[0], len(yi)), Bf.shape,
                         "one filter input per measurement " + ", ".join(measurements))
    return np.block([[s.A, -s.Bu @ G @ Cf], [Bf @ s.C[yi], Af]])


def state_space_roots(struct: GeneralizedStructure, fit_h: RationalFit,
                      fit_g: list[RationalFit], *, velocity: float, rho: float,
                      b_ref: float, G: np.ndarray | None = None,
                      measurements: tuple[str, ...] | None = None,
                      sensor_filter=None) -> np.ndarray:
    """Eigenvalues (rad/s) of the RFA state space at ``velocity`` (fixed Mach), open loop or
    closed by ``u = -G y`` (see :func:`closed_loop_matrix`)."""
    return np.linalg.eigvals(closed_loop_matrix(struct, fit_h, fit_g, velocity=velocity,
                                                rho=rho, b_ref=b_ref, G=G,
                                                measurements=measurements,
                                                sensor_filter=sensor_filter))


def state_space_flutter_speed(struct: GeneralizedStructure, fit_h: RationalFit,
                              fit_g: list[RationalFit], *, rho: float, b_ref: float,
                              v_grid: np.ndarray, tol: float = 0.05,
                              G: np.ndarray | None = None,
                              measurements: tuple[str, ...] | None = None,
                              sensor_filter=None) -> tuple[float, float]:
    """First speed on ``v_grid`` (refined by bisection) where the RFA state space goes unstable.

    ``G``/``measurements`` (and ``sensor_filter``) close the loop (:func:`closed_loop_matrix`).
    Returns ``(V_f, f_Hz)`` of the unstable root, ``(inf, nan)`` if it is stable on the grid.
    """
    def worst(v):
        ev = state_space_roots(struct, fit_h, fit_g, velocity=v, rho=rho, b_ref=b_ref, G=G,
                               measurements=measurements, sensor_filter=sensor_filter)
        return ev[int(np.argmax(ev.real))]

    v_grid = np.asarray(v_grid, float)
    lo = None
    for v in v_grid:
        if worst(v).real > 0:
            if lo is None:
                return float(v), float(abs(worst(v).imag) / (2 * np.pi))
            a, b = lo, float(v)
            while b - a > tol:
                c = 0.5 * (a + b)
                a, b = (a, c) if worst(c).real > 0 else (c, b)
            return 0.5 * (a + b), float(abs(worst(b).imag) / (2 * np.pi))
        lo = float(v)
    return float("inf"), float("nan")
