"""GRA-like regional-transport aeroservoelastic model built from geometry.

It follows chapter 2 of a thesis on static output feedback for gust load alleviation of the
Green Regional Aircraft (beam-stick FE, doublet lattice, rational aerodynamics, gust loads).

>>> import lmi_sof
>>> m = lmi_sof.models.aircraft(mach=0.71, q=1.282e4)        # doctest: +SKIP
>>> m.plant.n, m.modal_frequencies_hz[:3]      # doctest: +SKIP

Pipeline: :mod:`.structure` (beam-stick FE tuned to Table 2.2 of the thesis) -> :mod:`.aero`
(panelaero DLM, both halves meshed and folded) -> :mod:`.coupling` (splines, GAFs, gust zones,
load rows) -> :mod:`.rfa` (Roger / minimum state / quasi-steady) -> :mod:`.assemble` (state
space) -> :mod:`.model` (the :class:`AircraftModel` and its ``Plant``). The DLM matrices are
shipped in ``data/gra_dlm.npz``; ``python -m comparisons.models.build_aircraft_data`` rebuilds
them (from a source checkout).
"""

import sys
import types

from .errors import AircraftModelError, GustParameterError, MachOutOfRangeError, MissingDataError
from .model import AircraftModel, aircraft

__all__ = ["aircraft", "AircraftModel", "AircraftModelError", "GustParameterError",
           "MachOutOfRangeError", "MissingDataError"]


class _CallablePackage(types.ModuleType):
    """The package doubles as its factory: ``lmi_sof.models.aircraft(...)`` is :func:`aircraft`.

    A plain function of the same name in :mod:`lmi_sof.models` would be overwritten by the
    sub-package attribute as soon as any of its modules is imported.
    """

    def __call__(self, *args, **kwargs) -> AircraftModel:
        return aircraft(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
