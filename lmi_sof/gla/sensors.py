"""Sensors of the GLA loop: named sets, anti-alias dynamics and noise.

Each sensor reads one output of the aircraft model through a second-order low-pass
``w_s^2 / (s^2 + 2 zeta w_s s + w_s^2)`` (accelerometer / gyro bandwidth plus anti-alias
filter) and adds white noise at its input, so the measured signal is band-limited noise plus
the filtered physical signal and the loop stays strictly proper (finite H2 cost with a control
weight). The noise is given as the RMS of the measured noise, ``noise_rms``; the white-noise
intensity entering the filter is ``noise_rms * sqrt(4 zeta / w_s)`` (the filter passes a unit
intensity white noise with variance ``w_s / (4 zeta)``).

A sensor set is a named, documented choice. A set that uses a preview sensor -- a signal that
sees the gust before the wing does, such as the nose angle-of-attack vane -- carries
``preview=True`` and says so in its name.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import SensorError
from .system import Channel

__all__ = ["Sensor", "SensorSet", "SensorFilter", "sensor_filter", "append_sensors"]


@dataclass(frozen=True)
class Sensor:
    """One measurement.

    Attributes
    ----------
    signal : str
        Output of the aircraft model it reads.
    f_hz, zeta : float
        Bandwidth and damping of the sensor + anti-alias low-pass.
    noise_rms : float
        RMS of the measurement noise after the low-pass (units of the signal).
    """

    signal: str
    f_hz: float = 25.0
    zeta: float = 0.7
    noise_rms: float = 0.0

    def __post_init__(self):
        if not (np.isfinite(self.f_hz) and self.f_hz > 0 and np.isfinite(self.zeta)
                and self.zeta > 0):
            raise SensorError(f"sensor {self.signal!r}: f_hz and zeta must be positive")
        if not (np.isfinite(self.noise_rms) and self.noise_rms >= 0):
            raise SensorError(f"sensor {self.signal!r}: noise_rms must be >= 0, got "
                              f"{self.noise_rms}")

    @property
    def noise_intensity(self) -> float:
        """Square root of the white-noise intensity at the filter input."""
        w = 2 * np.pi * self.f_hz
        return self.noise_rms * np.sqrt(4 * self.zeta / w)


@dataclass(frozen=True)
class SensorSet:
    """A named choice of sensors."""

    name: str
    sensors: tuple
    description: str
    preview: bool = False

    @property
    def signals(self) -> tuple:
        """The model outputs read, in order."""
        return tuple(s.signal for s in self.sensors)


@dataclass(frozen=True)
class SensorFilter:
    """The sensor dynamics alone: ``xs' = A xs + B y``, ``y_meas = C xs``.

    ``y`` are the signals the sensors read (:attr:`SensorSet.signals`, in order), ``y_meas`` the
    measured (filtered) signals; two states per sensor. The noise inputs are left out: they do
    not move the closed-loop eigenvalues.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    signals: tuple


def sensor_filter(sensors: SensorSet) -> SensorFilter:
    """The low-passes of ``sensors`` as one linear filter (block diagonal, 2 states each)."""
    p = len(sensors.sensors)
    A = np.zeros((2 * p, 2 * p))
    B = np.zeros((2 * p, p))
    C = np.zeros((p, 2 * p))
    for i, s in enumerate(sensors.sensors):
        w0 = 2 * np.pi * s.f_hz
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i] = -w0 ** 2
        A[2 * i + 1, 2 * i + 1] = -2 * s.zeta * w0
        B[2 * i + 1, i] = w0 ** 2
        C[i, 2 * i] = 1.0
    return SensorFilter(A=A, B=B, C=C, signals=sensors.signals)


def append_sensors(ch: Channel, sensors: SensorSet, *, with_noise: bool) -> Channel:
    """Append the sensor dynamics to ``ch``; the new measurements are the filter outputs.

    ``ch.C`` must hold the signals the sensors read among its outputs. With ``with_noise`` one
    unit white-noise input per sensor is appended to ``w``.

    Raises
    ------
    SensorError
        A sensor reads an output the channel does not have.
    """
    idx = {s: i for i, s in enumerate(ch.output_names)}
    missing = [s.signal for s in sensors.sensors if s.signal not in idx]
    if missing:
        raise SensorError(f"sensor set {sensors.name!r} reads {missing}, not among the outputs "
                          f"{list(ch.output_names)}")
    n, m, nw = ch.n, ch.Bu.shape[1], ch.Bw.shape[1]
    p = len(sensors.sensors)
    nn = p if with_noise else 0
    rows = [idx[s.signal] for s in sensors.sensors]
    Cs, Dsu, Dsw = ch.C[rows], ch.Du[rows], ch.Dw[rows]
    f = sensor_filter(sensors)
    A = np.block([[ch.A, np.zeros((n, 2 * p))], [f.B @ Cs, f.A]])
    Bu = np.vstack([ch.Bu, f.B @ Dsu])
    Bw = np.zeros((n + 2 * p, nw + nn))
    Bw[:n, :nw] = ch.Bw
    Bw[n:, :nw] = f.B @ Dsw
    if with_noise:
        Bw[n:, nw:] = f.B * np.array([s.noise_intensity for s in sensors.sensors])
    C = np.hstack([ch.C, np.zeros((ch.C.shape[0], 2 * p))])
    Dw = np.hstack([ch.Dw, np.zeros((ch.Dw.shape[0], nn))])
    Cy = np.hstack([np.zeros((p, n)), f.C])
    return Channel(A=A, Bu=Bu, Bw=Bw, C=C, Du=ch.Du, Dw=Dw, Cy=Cy, Dyu=np.zeros((p, m)),
                   Dyw=np.zeros((p, nw + nn)), output_names=ch.output_names,
                   measurement_names=tuple(f"{s.signal}_meas" for s in sensors.sensors),
                   input_names=tuple(ch.input_names) + tuple(
                       f"noise_{s.signal}" for s in sensors.sensors[:nn]))
