"""GRA-like regional-transport aeroservoelastic model built from geometry (seed chapter 2).

>>> from lmi_sof.models.gra import aircraft
>>> m = aircraft(mach=0.71, q=1.282e4)        # doctest: +SKIP
>>> m.plant.n, m.modal_frequencies_hz[:3]      # doctest: +SKIP

Pipeline: :mod:`.structure` (beam-stick FE tuned to seed Table 2.2) -> :mod:`.aero`
(panelaero DLM, both halves meshed and folded) -> :mod:`.coupling` (splines, GAFs, gust zones,
load rows) -> :mod:`.rfa` (Roger / minimum state / quasi-steady) -> :mod:`.assemble` (state
space) -> :mod:`.model` (the :class:`AircraftModel` and its ``Plant``). The DLM matrices are
shipped in ``data/gra_dlm.npz``; ``python -m lmi_sof.models.gra.build_data`` rebuilds them.
"""

from .errors import AircraftModelError, GustParameterError, MachOutOfRangeError, MissingDataError
from .model import AircraftModel, aircraft

__all__ = ["aircraft", "AircraftModel", "AircraftModelError", "GustParameterError",
           "MachOutOfRangeError", "MissingDataError"]
