"""Random SOF test plants, reproducible by seed."""

from __future__ import annotations

import numbers

import numpy as np

from ..errors import OptionError
from ..problem import SOFProblem
from ..stability import spectral_abscissa

__all__ = ["random_problem"]


def random_problem(n: int, m: int, p: int, *, seed: int = 0, stable: bool = False,
                   name: str | None = None) -> SOFProblem:
    """A random LQ-form SOF problem (``Q = I, R = I, X0 = I``), SOF-stabilisable by construction.

    ``A = A0 + B G* C`` with ``A0`` Gaussian shifted to be Hurwitz (abscissa
    ``-0.2``) and ``B``, ``C``, ``G*`` Gaussian, so ``u = -G* y`` stabilises;
    ``G*`` is doubled once if ``A`` came out with abscissa below ``0.5`` (most
    draws are then open-loop unstable). With ``stable=True``, ``A = A0``.

    Returns
    -------
    SOFProblem
        ``meta["G_stab"]`` holds a known stabilising gain.
    """
    for key, val in (("n", n), ("m", m), ("p", p)):
        if isinstance(val, bool) or not isinstance(val, numbers.Integral) or val < 1:
            raise OptionError(key, "an integer >= 1", val)
    rng = np.random.default_rng(seed)
    A0 = rng.standard_normal((n, n)) / np.sqrt(n)
    A0 -= (spectral_abscissa(A0) + 0.2) * np.eye(n)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    if stable:
        A, Gs = A0, np.zeros((m, p))
    else:
        Gs = rng.standard_normal((m, p)) / np.sqrt(m * p)
        A = A0 + B @ Gs @ C
        shift = spectral_abscissa(A)
        if shift < 0.5:  # make it open-loop unstable while G = Gs still stabilises
            Gs = Gs * 2.0
            A = A0 + B @ Gs @ C
    prob = SOFProblem.lq(A, B, C, np.eye(n), np.eye(m), np.eye(n),
                         name=name or f"rand-n{n}m{m}p{p}s{seed}")
    prob.meta["G_stab"] = Gs
    return prob
