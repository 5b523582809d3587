"""Gust responses: state-space time simulation and the frequency-domain reference (thesis §2.7.3).

The reference uses the *exact* generalized aerodynamic forces, cubic-spline interpolated in the
reduced frequency (thesis §2.5.1), with the per-zone gust delays applied as exact phase factors;
the 1-cos gust is transformed by FFT and the response transformed back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import lsim

from .assemble import GeneralizedStructure, mode_acceleration_rows

__all__ = ["GafInterpolant", "frequency_domain_gust_response", "simulate"]


class GafInterpolant:
    """Cubic-spline interpolation of ``Q(ik)`` on the reduced-frequency axis.

    Beyond the last tabulated k the value is held (the responses there are negligible).
    """

    def __init__(self, k: np.ndarray, Q: np.ndarray):
        self.k = np.asarray(k, float)
        self._re = CubicSpline(self.k, np.asarray(Q).real, axis=0)
        self._im = CubicSpline(self.k, np.asarray(Q).imag, axis=0)

    def __call__(self, k: np.ndarray) -> np.ndarray:
        kk = np.clip(np.asarray(k, float), 0.0, self.k[-1])
        return self._re(kk) + 1j * self._im(kk)

    def derivative(self, k: np.ndarray, nu: int = 1) -> np.ndarray:
        """d^nu Q / dk^nu (complex)."""
        kk = np.clip(np.asarray(k, float), 0.0, self.k[-1])
        return self._re(kk, nu) + 1j * self._im(kk, nu)


@dataclass
class FrequencyDomainResult:
    """Time histories from the frequency-domain solution."""

    t: np.ndarray
    signals: dict


def frequency_domain_gust_response(struct: GeneralizedStructure, *, k: np.ndarray,
                                   Qhh: np.ndarray, Qhg: np.ndarray, QLh: np.ndarray,
                                   QLg: np.ndarray, zone_delays: np.ndarray,
                                   gust: np.ndarray, dt: float, velocity: float,
                                   q_dyn: float, b_ref: float) -> FrequencyDomainResult:
    """Open-loop response to a wing-root gust history with exact interpolated GAFs.

    Parameters
    ----------
    struct : GeneralizedStructure
    k, Qhh, Qhg, QLh, QLg : the tabulated GAFs at one Mach number (see ``GAFSet``)
    zone_delays : (nz,) transport delay of each gust zone after the wing-root reference (s)
    gust : (N,) gust velocity at the reference, sampled every ``dt``, zero-padded long enough
        for the response to decay (the FFT is periodic)
    velocity, q_dyn, b_ref : flight condition and reference semichord

    Returns
    -------
    FrequencyDomainResult with signals WRBM, WRTM (force summation), WRBM_md, WRTM_md (mode
    displacement), WRBM_ma, WRTM_ma (mode acceleration) and the accelerometers.
    """
    N = len(gust)
    om = 2 * np.pi * np.fft.rfftfreq(N, dt)
    om[0] = 1e-4      # the free heave mode is singular at omega = 0; loads are regular there
    Wf = np.fft.rfft(gust)
    kk = om * b_ref / velocity
    Hh = GafInterpolant(k, Qhh)(kk)
    Hg = GafInterpolant(k, Qhg)(kk)
    HLh = GafInterpolant(k, QLh)(kk)
    HLg = GafInterpolant(k, QLg)(kk)
    ph = np.exp(-1j * om[:, None] * np.asarray(zone_delays)[None, :])      # (nw, nz)
    Z = (-om[:, None, None] ** 2 * struct.M[None] + 1j * om[:, None, None] * struct.C[None]
         + struct.K[None] - q_dyn * Hh)
    F = q_dyn / velocity * np.einsum("wiz,wz->wi", Hg, ph) * Wf[:, None]
    h = np.linalg.solve(Z, F[..., None])[..., 0]                             # (nw, nh)
    nm = struct.nh - 2
    acc = -om[:, None] ** 2 * h[:, :nm]
    L = q_dyn * np.einsum("wri,wi->wr", HLh, h) + q_dyn / velocity * np.einsum(
        "wrz,wz->wr", HLg, ph) * Wf[:, None]
    sig = {}
    for r, name in enumerate(("WRBM", "WRTM")):
        sig[name] = L[:, r] - acc @ struct.inertial[r]
    for r, name in enumerate(("WRBM_md", "WRTM_md")):
        sig[name] = h[:, :nm] @ struct.mode_displacement[r]
    for r, name in enumerate(("WRBM_ma", "WRTM_ma")):
        w_acc, w_vel = mode_acceleration_rows(struct, r)
        sig[name] = L[:, r] - acc @ w_acc - (1j * om[:, None] * h[:, :nm]) @ w_vel
    for i, s in enumerate(struct.sensor_names):
        sig[s] = acc @ struct.acc[i]
    sig["pitch_rate"] = (1j * om[:, None] * h[:, :nm]) @ struct.pitch[0]
    for key in sig:
        v = sig[key].copy()
        v[0] = 0.0    # after the gust a free aircraft (no gravity) carries no load or rate
        sig[key] = np.fft.irfft(v, N)
    return FrequencyDomainResult(t=np.arange(N) * dt, signals=sig)


def simulate(A, B, C, D, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Linear simulation from rest (first-order hold), returns outputs (nt, ny)."""
    _, y, _ = lsim((A, B, C, D), U=u, T=t, interp=True)
    return np.atleast_2d(y.T).T if y.ndim == 1 else y
