"""BLAS threads for the library's small dense linear algebra.

The matrices here are small (``n`` up to a few hundred): a multithreaded BLAS gains
little on them and loses a lot when the cores are shared -- on a loaded 2-core
machine Newton on the aircraft model took 6.7-15.6 s with the BLAS default against
0.23-0.36 s with one thread. So :func:`lmi_sof.solve` and the public
:func:`lmi_sof.cost`, :func:`lmi_sof.gradient` and :func:`lmi_sof.hessian` run with
BLAS limited to :func:`get_threads` threads (default **1**), through
`threadpoolctl <https://github.com/joblib/threadpoolctl>`_; the caller's setting is
restored on return.

Override, in order of precedence:

* ``lmi_sof.set_threads(n)`` -- ``n >= 1`` threads, or ``None`` to leave BLAS alone;
* the environment variable ``LMI_SOF_THREADS`` (read at the first call): an integer
  ``>= 1``, or ``none`` / ``0`` to leave BLAS alone.

Only the outermost call applies the limit (``solve`` calling ``cost`` does not
re-enter threadpoolctl).
"""

from __future__ import annotations

import functools
import os
import threading
from collections.abc import Callable
from contextlib import contextmanager

from .errors import OptionError

__all__ = ["set_threads", "get_threads", "blas_threads", "limit_blas_threads", "ENV_VAR"]

#: Environment variable read at the first call when :func:`set_threads` was not used.
ENV_VAR = "LMI_SOF_THREADS"
_DEFAULT = 1
_UNSET = object()

_state = {"threads": _UNSET, "controller": None}
_local = threading.local()


def _parse(value, source: str) -> int | None:
    if value is None:
        return None
    if isinstance(value, str):
        text = value.strip().lower()
        if text in ("none", "0", ""):
            return None
        try:
            value = int(text)
        except ValueError:
            raise OptionError("threads", "an integer >= 1 or 'none'", value,
                              context=source) from None
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise OptionError("threads", "an integer >= 1 or None", value, context=source)
    return value


def set_threads(n: int | None) -> None:
    """Set the BLAS thread count used inside the library (``None``: leave BLAS alone).

    Raises
    ------
    OptionError
        ``n`` is not an integer ``>= 1`` or ``None``.
    """
    _state["threads"] = _parse(n, "set_threads")


def get_threads() -> int | None:
    """The BLAS thread count the library uses (``None``: BLAS left at its own setting)."""
    if _state["threads"] is _UNSET:
        env = os.environ.get(ENV_VAR)
        _state["threads"] = _DEFAULT if env is None else _parse(env, ENV_VAR)
    return _state["threads"]


def _controller():
    # built once (it scans the loaded libraries, ~50 ms); the package has imported numpy
    # and scipy by now, whose BLAS libraries are the ones that matter
    if _state["controller"] is None:
        from threadpoolctl import ThreadpoolController

        _state["controller"] = ThreadpoolController()
    return _state["controller"]


@contextmanager
def blas_threads(n: int | None = _UNSET):  # type: ignore[assignment]
    """Context manager: BLAS limited to ``n`` threads (default :func:`get_threads`) inside.

    Nested uses inside an active limit do nothing (the outer limit holds).
    """
    threads = get_threads() if n is _UNSET else _parse(n, "blas_threads")
    if threads is None or getattr(_local, "depth", 0) > 0:
        yield
        return
    _local.depth = 1
    try:
        with _controller().limit(limits=threads, user_api="blas"):
            yield
    finally:
        _local.depth = 0


def limit_blas_threads(func: Callable) -> Callable:
    """Decorator: run ``func`` inside :func:`blas_threads`."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with blas_threads():
            return func(*args, **kwargs)

    return wrapper
