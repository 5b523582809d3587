"""Gust inputs of the regional aircraft: re-exported from :mod:`lmi_sof.gla`.

One module serves both aircraft: the 1-cos gust and the CS-25 rules live in
:mod:`lmi_sof.gla.gusts`, the von Kármán spectrum, shaping filter and Padé delay in
:mod:`lmi_sof.gla.turbulence`.
"""

from __future__ import annotations

from lmi_sof.gla.gusts import one_minus_cosine
from lmi_sof.gla.turbulence import StateSpaceBlock, pade_delay, von_karman_filter, von_karman_psd

__all__ = ["one_minus_cosine", "von_karman_psd", "von_karman_filter", "pade_delay",
           "StateSpaceBlock"]
