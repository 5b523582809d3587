"""Continuous turbulence of CS-25.341(b): the von Kármán spectrum and rational shaping filters.

Convention: a filter ``H(s)`` driven by delta-correlated unit white noise
(``E[n(t) n(t + tau)] = delta(tau)``, what an H2 norm assumes) has output variance
``(1 / pi) int_0^inf |H(i omega)|^2 d omega``; the target spectrum per unit circular frequency is

``Phi(omega) = sigma^2 (L / V) [1 + 8/3 a^2] / [1 + a^2]^(11/6)``, ``a = 1.339 L omega / V``,

with ``L = 762 m``, so that ``(1 / pi) int_0^inf Phi d omega = sigma^2``.

The von Kármán filter is a 5-pole / 4-zero least-squares fit of ``Phi`` on the log scale over
``L omega / V`` in ``[0.01, 2000]`` (for an airliner at 220 m/s: 5e-4 to 90 Hz): the low-order
Campbell and Dryden forms roll off as ``omega^-2`` instead of ``omega^-5/3`` and under-state the
spectrum at the structural frequencies by 40-60 % (5-20 Hz), which is where the loads that GLA
fights are. The realisation is a chain of first-order lead/lag sections (well conditioned, unlike a
companion form with poles spread over four decades).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import GustSpecError

__all__ = ["StateSpaceBlock", "von_karman_psd", "von_karman_filter", "dryden_filter",
           "pade_delay", "output_variance", "frequency_response", "SCALE_CS25"]

#: CS-25.341(b) scale of turbulence (m)
SCALE_CS25 = 762.0
#: zeros and poles of the wide-band fit, in units of V / L
_VK_ZEROS = (0.36601, 7.5603, 64.054, 559.03)
_VK_POLES = (0.44732, 1.2659, 10.788, 91.524, 820.78)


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


def _positive(name: str, value) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise GustSpecError(f"{name} must be positive and finite, got {value!r}")
    return v


def von_karman_psd(omega, *, sigma: float, velocity: float,
                   scale: float = SCALE_CS25) -> np.ndarray:
    """The CS-25 von Kármán PSD per unit circular frequency (convention of the module)."""
    sigma, V, L = _positive("sigma", sigma), _positive("velocity", velocity), _positive(
        "scale", scale)
    a = 1.339 * L * np.asarray(omega, float) / V
    return sigma ** 2 * L / V * (1 + 8 / 3 * a ** 2) / (1 + a ** 2) ** (11 / 6)


def _cascade(gain: float, zeros: Sequence[float], poles: Sequence[float]) -> StateSpaceBlock:
    """``gain prod(s + z_i) / prod(s + p_i)`` as a chain of lead/lag sections, outputs (w, w').

    ``len(poles) = len(zeros) + 1`` (strictly proper); the second output is the time derivative
    ``C A x + C B n`` (relative degree one, so it has a direct white-noise term).
    """
    n = len(poles)
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    feed = np.zeros(n)      # output of the current section as a row over the states
    direct = 1.0            # coefficient of the filter input in that output
    for k in range(n):
        A[k, k] = -poles[k]
        A[k, :k] += feed[:k]
        B[k, 0] = direct
        if k < len(zeros):
            feed = feed.copy()
            feed[k] += zeros[k] - poles[k]
        else:
            feed = np.zeros(n)
            feed[k] = 1.0
            direct = 0.0
    C = gain * feed.reshape(1, n)
    return StateSpaceBlock(A, B, np.vstack([C, C @ A]), np.vstack([np.zeros((1, 1)), C @ B]))


def von_karman_filter(*, sigma: float, velocity: float,
                      scale: float = SCALE_CS25) -> StateSpaceBlock:
    """Von Kármán shaping filter ``n -> (w_g, dw_g/dt)`` for unit white noise ``n``.

    ``H(s) = sigma sqrt(L / V) prod(1 + s T / z_i) / prod(1 + s T / p_i)``, ``T = L / V``.

    Parameters
    ----------
    sigma : float
        RMS gust velocity (m/s).
    velocity : float
        True air speed (m/s).
    scale : float
        Scale of turbulence L (m).

    Returns
    -------
    StateSpaceBlock
        5 states, outputs ``[w_g; dw_g/dt]``.

    Raises
    ------
    GustSpecError
        A non-positive or non-finite argument.
    """
    sigma = _positive("sigma", sigma)
    T = _positive("scale", scale) / _positive("velocity", velocity)
    zeros = [z / T for z in _VK_ZEROS]
    poles = [p / T for p in _VK_POLES]
    dc = np.prod(poles) / np.prod(zeros)        # makes N(0)/D(0) = 1
    return _cascade(sigma * np.sqrt(T) * dc, zeros, poles)


def dryden_filter(*, sigma: float, velocity: float, scale: float = SCALE_CS25) -> StateSpaceBlock:
    """Dryden filter ``sigma sqrt(L / V) (1 + sqrt(3) T s) / (1 + T s)^2``, outputs (w, w').

    Same noise convention as :func:`von_karman_filter` (output variance ``sigma^2``). Its
    spectrum falls as ``omega^-2``: kept as the classic low-order reference, not for design.
    """
    sigma = _positive("sigma", sigma)
    T = _positive("scale", scale) / _positive("velocity", velocity)
    gain = sigma * np.sqrt(T) * np.sqrt(3.0) / T
    return _cascade(gain, [1.0 / (np.sqrt(3.0) * T)], [1.0 / T, 1.0 / T])


def pade_delay(tau: float, order: int) -> StateSpaceBlock:
    """Padé approximation of ``exp(-s tau)`` with outputs (delayed signal, its derivative).

    The derivative output needs the derivative of the input, so the block's input is
    ``(w, dw/dt)``: ``y = C x + D w``, ``y' = C A x + C B w + D dw/dt``.
    """
    import control
    from scipy import signal

    _positive("tau", tau)
    num, den = control.pade(tau, int(order))
    A, B, C, D = signal.tf2ss(num, den)
    Bd = np.hstack([B, np.zeros_like(B)])
    Cd = np.vstack([C, C @ A])
    Dd = np.array([[D[0, 0], 0.0], [(C @ B)[0, 0], D[0, 0]]])
    return StateSpaceBlock(A, Bd, Cd, Dd)


def frequency_response(block: StateSpaceBlock, omega, output: int = 0) -> np.ndarray:
    """``H(i omega)`` of one output of a single-input block."""
    om = np.asarray(omega, float)
    eye = np.eye(block.n)
    return np.array([(block.C[output] @ np.linalg.solve(1j * w * eye - block.A, block.B[:, 0]))
                     + block.D[output, 0] for w in om])


def output_variance(block: StateSpaceBlock, output: int = 0) -> float:
    """Stationary variance of a strictly proper output under unit white noise (Lyapunov)."""
    from scipy.linalg import solve_continuous_lyapunov

    if block.D[output].any():
        return float("inf")
    X = solve_continuous_lyapunov(block.A, -block.B @ block.B.T)
    c = block.C[output]
    return float(c @ X @ c)
