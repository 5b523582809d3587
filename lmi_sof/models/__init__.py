"""Example problems: the helicopter (COMPleib HE1), COMPleib, the aircraft GLA model."""

from __future__ import annotations

from .compleib import compleib, compleib_info, compleib_names
from .helicopter import helicopter
from .random import random_problem

__all__ = ["helicopter", "compleib", "compleib_names", "compleib_info", "random_problem",
           "aircraft", "crm"]


def crm(*args, **kwargs):
    """The DLR-FT CRM gust-load-alleviation benchmark (see :mod:`lmi_sof.models.crm_gla`)."""
    from .crm_gla import crm as _crm

    return _crm(*args, **kwargs)


def __getattr__(name: str):
    # the aircraft package is imported on first use (it loads the DLM data and panelaero
    # helpers); it is callable, so ``lmi_sof.models.aircraft(...)`` builds the model
    if name == "aircraft":
        import importlib

        return importlib.import_module(f"{__name__}.aircraft")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
