"""Example problems: the helicopter (COMPleib HE1), COMPleib, the aircraft GLA model."""

from __future__ import annotations

from .compleib import compleib, compleib_info, compleib_names
from .helicopter import helicopter
from .random import random_problem

__all__ = ["helicopter", "compleib", "compleib_names", "compleib_info", "random_problem",
           "aircraft", "crm"]


def aircraft(*args, **kwargs):
    """The regional-aircraft aeroservoelastic model (see :mod:`lmi_sof.models.gra`)."""
    from .gra import aircraft as _aircraft

    return _aircraft(*args, **kwargs)


def crm(*args, **kwargs):
    """The DLR-FT CRM gust-load-alleviation benchmark (see :mod:`lmi_sof.models.crm_gla`)."""
    from .crm_gla import crm as _crm

    return _crm(*args, **kwargs)
