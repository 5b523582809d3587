"""The method registry behind :func:`lmi_sof.solve`."""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable

import numpy as np

from ..errors import (
    DiscreteTimeError,
    NonFiniteError,
    OptionError,
    ShapeError,
    UnknownMethodError,
    UnsupportedProblemError,
    WeightError,
)
from ..result import SOFResult, Status, make_result

# bad input is the caller's to fix: these propagate; everything else becomes a status
_INPUT_ERRORS = (ShapeError, NonFiniteError, WeightError, DiscreteTimeError, OptionError)

__all__ = ["solve", "register", "available_methods"]

_REGISTRY: dict[str, Callable] = {}
_LOADED = False


def register(name: str) -> Callable:
    """Decorator: register ``func(problem, G0=None, **options) -> SOFResult`` as ``name``."""

    def deco(func: Callable) -> Callable:
        _REGISTRY[name] = func
        return func

    return deco


def _load() -> None:
    global _LOADED
    if _LOADED:
        return
    import importlib

    for mod in ("descent.newton", "descent.classic", "descent.scipy_methods", "lmi.ilmi",
                "lmi.ilmi_vk"):
        try:
            importlib.import_module(f"{__name__}.{mod}")
        except ModuleNotFoundError as exc:  # a method module not present in this build
            if exc.name != f"{__name__}.{mod}":
                raise
    _LOADED = True


def available_methods() -> list[str]:
    """Names accepted by :func:`solve`."""
    _load()
    return sorted(_REGISTRY)


def solve(problem, method: str = "newton", G0=None, **options) -> SOFResult:
    """Design a static output feedback gain ``u = -G y`` for ``problem``.

    Parameters
    ----------
    problem : SOFProblem
    method : str
        One of :func:`available_methods` (``"newton"``, ``"anderson-moore"``,
        ``"levine-athans"``, ``"bfgs"``, ``"trust-exact"``, ``"ilmi"``, ``"ilmi-vk"``).
    G0 : (m, p) array_like, optional
        Stabilising physical start gain. Without it the method finds one
        (continuation for the descent methods, phase 0/1 for the LMI methods).
    **options
        Method options (``tol``, ``maxiter``, ``time_limit``, ...), see each method.

    Returns
    -------
    SOFResult
        A solver failure is a status in the result, never an exception. Bad
        input (shapes, NaN, unknown method or option) raises a named error.
    """
    _load()
    if method not in _REGISTRY:
        raise UnknownMethodError(
            f"unknown method {method!r}; available: {', '.join(sorted(_REGISTRY))}"
        )
    from ..problem import SOFProblem

    if not isinstance(problem, SOFProblem):
        raise TypeError(f"problem must be an SOFProblem, got {type(problem).__name__}")
    if G0 is not None:
        G0 = problem.check_gain(G0, "G0")
    t0 = time.perf_counter()
    if problem.infinite_cost_reason is not None:
        return make_result(problem=problem, method=method, G=None, J=np.inf,
                           status=Status.INFINITE_COST, message=problem.infinite_cost_reason,
                           nit=0, history=[], time=time.perf_counter() - t0, G0=G0)
    try:
        return _REGISTRY[method](problem, G0=G0, **options)
    except TypeError as exc:
        if "unexpected keyword" in str(exc):
            raise TypeError(f"method {method!r}: {exc}") from None
        raise
    except _INPUT_ERRORS:
        raise
    except UnsupportedProblemError as exc:
        return make_result(problem=problem, method=method, G=None, J=np.inf,
                           status=Status.UNSUPPORTED, message=str(exc), nit=0, history=[],
                           time=time.perf_counter() - t0, G0=G0)
    except Exception as exc:  # noqa: BLE001 - a failure inside a method is a status
        return make_result(problem=problem, method=method, G=None, J=np.inf,
                           status=Status.SOLVER_ERROR,
                           message=f"{type(exc).__name__}: {exc}", nit=0, history=[],
                           time=time.perf_counter() - t0, G0=G0,
                           info={"traceback": traceback.format_exc()})
