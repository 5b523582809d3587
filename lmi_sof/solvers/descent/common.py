"""Start-gain handling shared by the descent methods."""

from __future__ import annotations

import numpy as np

from ...errors import ShapeError
from ...result import Status
from .continuation import Initialization, find_stabilizing_gain

__all__ = ["start_parameters"]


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
        res = param.residual(G0)
        if res > 1e-8 * max(1.0, float(np.abs(G0).max())):
            raise ShapeError("G0", problem.gain_shape, np.shape(G0),
                             f"G0 is off the admissible gain set by {res:.3g} (structure mask "
                             "zeros or the finite-cost condition D11 - D12 G D21 = 0)")
        theta = param.params(G0)
        return theta, Initialization(theta, True, Status.CONVERGED, "G0 given")
    init = find_stabilizing_gain(problem, time_limit=time_limit)
    return (init.theta if init.success else None), init
