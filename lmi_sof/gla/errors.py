"""Exceptions of the gust-load-alleviation package (each a :class:`lmi_sof.errors.LmiSofError`)."""

from __future__ import annotations

from lmi_sof.errors import LmiSofError

__all__ = ["GLAError", "GustSpecError", "SensorError", "LoadWeightError", "LimitError",
           "FlightPointError"]


class GLAError(LmiSofError, ValueError):
    """Base class of the bad-input errors of :mod:`lmi_sof.gla`."""


class GustSpecError(GLAError):
    """A gust or turbulence parameter (gradient, intensity, altitude, speed) is out of range."""


class SensorError(GLAError):
    """An unknown sensor set or signal, or a non-positive sensor bandwidth / noise level."""


class LoadWeightError(GLAError, KeyError):
    """A load weight or reference value names an unknown output or is not positive."""

    def __str__(self) -> str:  # KeyError quotes its argument; keep the message readable
        return str(self.args[0]) if self.args else ""


class LimitError(GLAError):
    """A deflection / rate limit is missing, unknown or not positive."""


class FlightPointError(GLAError):
    """The flight points of a multi-point design do not share one gain structure."""
