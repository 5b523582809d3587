"""Exceptions of the aircraft model (all subclass :class:`lmi_sof.errors.LmiSofError`)."""

from __future__ import annotations

from lmi_sof.errors import LmiSofError

__all__ = ["AircraftModelError", "MachOutOfRangeError", "GustParameterError",
           "MissingDataError"]


class AircraftModelError(LmiSofError, ValueError):
    """Base class of the aircraft-model input errors."""


class MachOutOfRangeError(AircraftModelError):
    """The Mach number is not in the set the DLM matrices were computed for."""


class GustParameterError(AircraftModelError):
    """A gust length, amplitude or time span is not positive / finite."""


class MissingDataError(LmiSofError, FileNotFoundError):
    """The shipped DLM data file is missing.

    Rebuild it from a source checkout with ``python -m comparisons.models.build_aircraft_data``.
    """
