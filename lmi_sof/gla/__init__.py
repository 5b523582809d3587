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

__all__ = ["errors", "gusts", "turbulence"]
