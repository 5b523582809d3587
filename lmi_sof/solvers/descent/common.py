"""What the descent methods share: the start-gain handling, and (re-exported from
:mod:`~lmi_sof.solvers.descent.loop`) the one stopping rule :func:`stationarity`,
``sqrt(g' M^-1 g / J) <= tol``, used by every descent and baseline method.
"""

from __future__ import annotations

import numpy as np

from ...result import Status
from .continuation import Initialization, find_stabilizing_gain
from .loop import STOPPING_RULE, stationarity

__all__ = ["start_parameters", "stationarity", "STOPPING_RULE"]


def start_parameters(problem, G0, *, time_limit=None) -> tuple[np.ndarray | None, Initialization]:
    """Parameters ``θ0`` of ``G0`` (checked against the structure), or from shift continuation.

    Returns ``(theta0, init)``; ``theta0`` is ``None`` when no stabilising start was found
    (``init.status`` says why).

    Raises
    ------
    ShapeError
        ``G0`` violates the structure mask or the finite-cost affine constraint.
    """
    param = problem.parametrization
    if G0 is not None:
        problem.check_admissible(G0, "G0")
        theta = param.params(G0)
        return theta, Initialization(theta, True, Status.CONVERGED, "G0 given")
    init = find_stabilizing_gain(problem, time_limit=time_limit)
    return (init.theta if init.success else None), init
