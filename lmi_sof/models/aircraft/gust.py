"""Gust inputs: the 1-cos discrete gust (seed eq. 2.37), the von Kármán shaping filter and
the transport delay between gust zones.

The 1-cos gust of the seed is ``v_g = (A/2) (1 - cos(2 pi x / L_g))`` for ``0 <= x <= L_g``,
``x`` the distance penetrated past the gust reference (wing-root leading edge). CS-25.341(a)
writes the same shape with the gust gradient ``H = L_g / 2``.

The von Kármán filter is a 5-pole / 4-zero rational fit of the CS-25.341(b) spectrum
(L = 762 m), driven by delta-correlated unit white noise (research notes §3.4; its variance and
PSD are checked in the tests).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from .errors import GustParameterError

__all__ = ["one_minus_cosine", "von_karman_psd", "von_karman_filter", "pade_delay",
           "StateSpaceBlock"]

_VK_Z = np.array([0.36601, 7.5603, 64.054, 559.03])
_VK_P = np.array([0.44732, 1.2659, 10.788, 91.524, 820.78])


@dataclass(frozen=True)
class StateSpaceBlock:
    """A small LTI block ``x' = A x + B u, y = C x + D u``."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]


def _check_positive(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise GustParameterError(f"{name} must be positive and finite, got {value}")
    return value


def one_minus_cosine(t: np.ndarray, *, gust_length: float, velocity: float,
                     amplitude: float = 1.0, delay: float = 0.0) -> np.ndarray:
    """1-cos gust velocity and its first two time derivatives at times ``t``.

    Parameters
    ----------
    t : (nt,) array
        Times (s); the gust front reaches the reference at ``t = delay``.
    gust_length : float
        Gust length L_g (m), the full 1-cos wavelength (seed eq. 2.37).
    velocity : float
        True air speed (m/s).
    amplitude : float
        Peak gust velocity (m/s).
    delay : float
        Extra delay (s), e.g. the transport time to a downstream gust zone.

    Returns
    -------
    (3, nt) array: ``w, dw/dt, d2w/dt2``.

    Raises
    ------
    GustParameterError
        Non-positive gust length or velocity, or a non-finite amplitude.
    """
    Lg = _check_positive("gust_length", gust_length)
    V = _check_positive("velocity", velocity)
    if not np.isfinite(amplitude):
        raise GustParameterError(f"amplitude must be finite, got {amplitude}")
    x = V * (np.asarray(t, float) - delay)
    on = (x >= 0) & (x <= Lg)
    om = 2 * np.pi * V / Lg
    ph = 2 * np.pi * x / Lg
    w = np.where(on, 0.5 * amplitude * (1 - np.cos(ph)), 0.0)
    dw = np.where(on, 0.5 * amplitude * om * np.sin(ph), 0.0)
    ddw = np.where(on, 0.5 * amplitude * om ** 2 * np.cos(ph), 0.0)
    return np.vstack([w, dw, ddw])


def von_karman_psd(omega: np.ndarray, *, sigma: float, velocity: float,
                   scale: float = 762.0) -> np.ndarray:
    """Two-sided-in-omega von Kármán PSD such that ``(1/pi) int_0^inf Phi d omega = sigma^2``.

    ``Phi(omega) = sigma^2 (L / V) [1 + 8/3 (1.339 L Omega)^2] / [1 + (1.339 L Omega)^2]^(11/6)``
    with ``Omega = omega / V`` (the CS-25 form, per unit circular frequency).
    """
    a = 1.339 * scale * np.asarray(omega, float) / velocity
    return sigma ** 2 * scale / velocity * (1 + 8 / 3 * a ** 2) / (1 + a ** 2) ** (11 / 6)


def von_karman_filter(*, sigma: float, velocity: float, scale: float = 762.0) -> StateSpaceBlock:
    """Shaping filter ``n -> (w_g, dw_g/dt)`` with ``n`` delta-correlated unit white noise.

    Returns a block with two outputs: the gust velocity and its time derivative (the filter has
    relative degree one, so the derivative has a direct white-noise term).
    """
    _check_positive("sigma", sigma)
    T = _check_positive("scale", scale) / _check_positive("velocity", velocity)
    num = np.poly(-_VK_Z / T) / np.prod(_VK_Z / T)
    den = np.poly(-_VK_P / T) / np.prod(_VK_P / T)
    num = sigma * np.sqrt(scale / velocity) * num
    A, B, C, D = signal.tf2ss(num, den)
    # derivative output: d/dt (C x + D n) = C A x + C B n  (D = 0: relative degree one)
    Cd = np.vstack([C, C @ A])
    Dd = np.vstack([D, C @ B])
    return StateSpaceBlock(A, B, Cd, Dd)


def pade_delay(tau: float, order: int) -> StateSpaceBlock:
    """Padé approximation of ``exp(-s tau)`` with outputs (delayed signal, its derivative).

    The derivative output needs the derivative of the input, so the block's input is
    ``(w, dw/dt)``: ``y = C x + D w``, ``y' = C A x + C B w + D dw/dt``.
    """
    import control

    _check_positive("tau", tau)
    num, den = control.pade(tau, order)
    A, B, C, D = signal.tf2ss(num, den)
    Bd = np.hstack([B, np.zeros_like(B)])
    Cd = np.vstack([C, C @ A])
    Dd = np.array([[D[0, 0], 0.0], [(C @ B)[0, 0], D[0, 0]]])
    return StateSpaceBlock(A, Bd, Cd, Dd)
