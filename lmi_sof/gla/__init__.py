"""Gust load alleviation (GLA) by static output feedback, for both aircraft models.

* :mod:`.gusts` -- CS-25.341(a) discrete gusts, ``U_ref``, ``F_g``, EAS -> TAS, the (b) intensity;
* :mod:`.turbulence` -- the von Kármán spectrum and its wide-band shaping filter;
* :mod:`.sensors` -- named sensor sets with anti-alias dynamics and noise;
* :mod:`.system` -- one open-loop description (raw gust and turbulence channels) per aircraft;
* :mod:`.posing` -- the H2 design problem in physical units with stated reference values;
* :mod:`.evaluate` -- closed-loop evaluation over the CS-25 gust set and in turbulence;
* :mod:`.multipoint` -- Newton on the sum of the costs of several flight points.
"""

from __future__ import annotations

from . import errors, gusts, turbulence
from .evaluate import GLAEvaluation, evaluate, output_psd
from .gusts import DiscreteGust, MassCase, design_turbulence_intensity, discrete_gust_set
from .multipoint import MultiPointCost, MultiPointResult, multipoint_newton
from .posing import Posing, design_problem
from .sensors import Sensor, SensorSet
from .system import Channel, FlightPoint, GLASystem, Limits

__all__ = ["errors", "gusts", "turbulence", "GLAEvaluation", "evaluate", "output_psd",
           "DiscreteGust", "MassCase", "discrete_gust_set", "design_turbulence_intensity",
           "MultiPointCost", "MultiPointResult", "multipoint_newton", "Posing", "design_problem",
           "Sensor", "SensorSet", "Channel", "FlightPoint", "GLASystem", "Limits"]
