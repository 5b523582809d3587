"""The multi-model ILMI study (comparisons/gla/multimodel.py) flies the GLA study's points."""

from __future__ import annotations

import inspect

import pytest

import lmi_sof
from comparisons.gla import multimodel
from comparisons.gla.study import MP_POINTS
from lmi_sof.models.aircraft import aircraft as real_aircraft


class _Collected(Exception):
    """Raised once the flight points are built: the designs themselves take a minute."""


def test_flight_points_are_mach_and_altitude(monkeypatch):
    """``MP_POINTS`` are (Mach, ISA altitude) pairs; under the second positional argument or
    ``q`` the altitude in metres becomes a dynamic pressure in Pa: a valid model at another
    flight point, so nothing but the study's numbers would show it."""
    sig = inspect.signature(real_aircraft)
    calls = []

    class Model:
        def gla_problem(self, **kw):
            return None

    def fake(*args, **kwargs):
        # read the call as the real factory would (positional or keyword alike)
        calls.append(dict(sig.bind(*args, **kwargs).arguments))
        return Model()

    def stop(*args, **kwargs):
        raise _Collected

    monkeypatch.setattr(lmi_sof.models, "aircraft", fake)
    monkeypatch.setattr(lmi_sof, "solve", stop)
    with pytest.raises(_Collected):
        multimodel.run(0.34, quick=False)
    points = [c for c in calls if c]           # the nominal design is the default model
    assert points == [{"mach": M, "altitude": h} for M, h in MP_POINTS]
