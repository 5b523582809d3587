"""lmi_sof: static output feedback (u = -G y) by Newton-LQ and iterative LMI.

Public API::

    import lmi_sof
    prob = lmi_sof.SOFProblem.lq(A, B, C, Q, R, X0)       # J = tr(P X0)
    prob = lmi_sof.models.helicopter(weights="lq")        # or "h2"
    prob = lmi_sof.models.compleib("AC4")
    res = lmi_sof.solve(prob, method="newton", G0=None)
    res.G, res.J, res.status, res.success, res.nit, res.history
    lmi_sof.cost(prob, G)                                 # +inf if not stabilising
    lmi_sof.bounds(prob)                                  # LQR and LQG lower bounds
"""

from __future__ import annotations

from . import errors, models
from .bounds import Bounds, bounds
from .cost import CostModel, cost, gradient, hessian
from .plant import Plant
from .problem import SOFProblem
from .result import SOFResult, Status
from .solvers import available_methods, solve

__version__ = "0.1.0"

__all__ = ["SOFProblem", "Plant", "solve", "cost", "gradient", "hessian", "bounds", "Bounds",
           "SOFResult", "Status", "CostModel", "available_methods", "models", "errors",
           "__version__"]
