"""The helicopter example: COMPleib HE1 (longitudinal motion of a VTOL helicopter)."""

from __future__ import annotations

import numpy as np

from .._validate import check_choice
from ..problem import SOFProblem
from .compleib import compleib

__all__ = ["helicopter"]


def helicopter(weights: str = "lq") -> SOFProblem:
    """COMPleib HE1, open-loop unstable, 4 states, 2 controls, 1 measurement.

    Parameters
    ----------
    weights : {"lq", "h2"}
        ``"lq"``: ``Q = I, R = I, X0 = I`` (the classic LQ-SOF test setting,
        ``J* = 13.31145053``). ``"h2"``: the COMPleib weights,
        ``z = C1 x + D12 u`` with its cross term and ``w`` through ``B1``
        (``J* = 0.0090942906``, H2 norm 0.095364).

    Raises
    ------
    OptionError
        ``weights`` is not one of the two (a ``ValueError``).
    """
    check_choice("weights", weights, ("lq", "h2"))
    base = compleib("HE1")
    if weights == "h2":
        return base
    n, m = base.n, base.m
    prob = SOFProblem.lq(base.A, base.B, base.C, np.eye(n), np.eye(m), np.eye(n),
                         name="HE1-lq")
    prob.meta["reference"] = base.meta["reference"]
    return prob
