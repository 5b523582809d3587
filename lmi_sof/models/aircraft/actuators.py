"""Control-surface actuators (eq. 2.4 of the thesis).

``delta = w0^2 / (s^2 + 2 xi w0 s + w0^2) delta_c + M_delta / K_delta``: a second-order servo
(f0 = 10 Hz, xi = 0.99) drives the surface through the actuator (hinge) stiffness
``K_delta = 4e6 N m/rad``; with the surface rotary inertia chosen so the hinge mode sits at
30 Hz, as the thesis states, the surface rotation is a generalized coordinate of its own and the
aerodynamic hinge moment deflects it (the ``M_delta / K_delta`` term).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Actuator", "actuator_matrices"]


@dataclass(frozen=True)
class Actuator:
    """Second-order servo and hinge of one control surface.

    Parameters
    ----------
    f0_hz, zeta : float
        Servo natural frequency and damping (thesis: 10 Hz, 0.99).
    k_hinge : float
        Actuation stiffness K_delta (N m / rad; thesis: 4e6).
    f_hinge_hz : float
        Natural frequency of the surface on its hinge stiffness (thesis: "about 30 Hz").
    zeta_hinge : float
        Damping of the hinge mode (assumption).
    """

    f0_hz: float = 10.0
    zeta: float = 0.99
    k_hinge: float = 4.0e6
    f_hinge_hz: float = 30.0
    zeta_hinge: float = 0.05

    @property
    def inertia(self) -> float:
        """Surface rotary inertia about the hinge giving the stated hinge frequency (kg m^2)."""
        return self.k_hinge / (2 * np.pi * self.f_hinge_hz) ** 2


def actuator_matrices(actuators: tuple[Actuator, ...]) -> tuple[np.ndarray, np.ndarray]:
    """State space of the servos, states ``[delta_act, delta_act_dot]`` per channel.

    Returns
    -------
    A : (2 m, 2 m), B : (2 m, m)
        ``x' = A x + B delta_c``; the servo position is state ``2 i``.
    """
    m = len(actuators)
    A = np.zeros((2 * m, 2 * m))
    B = np.zeros((2 * m, m))
    for i, a in enumerate(actuators):
        w0 = 2 * np.pi * a.f0_hz
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i] = -w0 ** 2
        A[2 * i + 1, 2 * i + 1] = -2 * a.zeta * w0
        B[2 * i + 1, i] = w0 ** 2
    return A, B
