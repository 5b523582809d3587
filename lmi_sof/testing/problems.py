"""Reference problems for testing SOF methods: HE1 with its published optima, a COMPleib
subset, random plants with known stabilising gains.

Plain functions (no pytest needed); :mod:`lmi_sof.testing.fixtures` wraps them as pytest
fixtures.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from .. import models
from ..cost import cost
from ..errors import OptionError
from ..plant import Plant
from ..problem import SOFProblem
from ..solvers.descent.stabilize import stabilize
from ..stability import spectral_abscissa

__all__ = ["ReferenceProblem", "he1", "compleib_subset", "random_plant", "random_dyu_plant",
           "HE1_J_STAR", "COMPLEIB_SUBSET"]

#: Published optima of COMPleib HE1: ``"lq"`` (``Q = R = X0 = I``) and ``"h2"`` (the
#: COMPleib weights); ``J`` is the squared H2 norm, without a factor 1/2.
HE1_J_STAR = {"lq": 13.31145053, "h2": 0.0090942906}

#: Small COMPleib problems (n <= 5) with a finite H2 cost, open-loop stable and unstable.
COMPLEIB_SUBSET = ("HE2", "AC5", "AC15", "REA1", "DIS2")


@dataclass(frozen=True)
class ReferenceProblem:
    """A test problem with what is known about it.

    Attributes
    ----------
    name : str
        Short name (``"HE1-lq"``, ``"AC5"``, ``"rand-n4m2p2s2"``).
    problem : SOFProblem
        The problem.
    G_stab : (m, p) ndarray or None
        A gain known to stabilise the closed loop (on the admissible set).
    J_star : float or None
        The published optimum, when there is one.
    rtol : float
        Relative accuracy of ``J_star`` (the digits published).
    source : str
        Where ``J_star`` and ``G_stab`` come from.
    """

    name: str
    problem: SOFProblem = field(repr=False)
    G_stab: np.ndarray | None = field(default=None, repr=False)
    J_star: float | None = None
    rtol: float = 0.0
    source: str = ""

    @property
    def J_stab(self) -> float:
        """``J(G_stab)`` (``inf`` without a known stabilising gain)."""
        return np.inf if self.G_stab is None else float(cost(self.problem, self.G_stab))


def he1(weights: str = "lq") -> ReferenceProblem:
    """COMPleib HE1 with its published optimum ``J*``.

    Parameters
    ----------
    weights : {"lq", "h2"}
        ``"lq"``: ``Q = R = X0 = I``, ``J* = 13.31145053``; ``"h2"``: the COMPleib
        weights, ``J* = 0.0090942906``.

    Returns
    -------
    ReferenceProblem
        ``G_stab`` is the gain ``G = [1, -1]'`` (a stabilising gain of HE1, checked).
    """
    prob = models.helicopter(weights)
    G = np.array([[1.0], [-1.0]])
    if not prob.stability(G).stable:  # pragma: no cover - guards the data
        raise AssertionError("the HE1 reference gain no longer stabilises HE1")
    return ReferenceProblem(f"HE1-{weights}", prob, G, HE1_J_STAR[weights], rtol=5e-9,
                            source="published optimum of HE1 (8-9 significant digits)")


@functools.cache
def _compleib(name: str) -> ReferenceProblem:
    prob = models.compleib(name)
    G0 = np.zeros(prob.gain_shape)
    if prob.stability(G0).stable:
        G, how = G0, "G = 0 (open-loop stable)"
    else:
        st = stabilize(prob, seed=0)
        if not st.success:  # pragma: no cover - guards the data
            raise AssertionError(f"COMPleib {name}: no stabilising gain found")
        G, how = st.G, f"lmi_sof.stabilize ({st.method})"
    return ReferenceProblem(name, prob, G, None, source=f"COMPleib 1.1; G_stab by {how}")


def compleib_subset(names=COMPLEIB_SUBSET) -> list[ReferenceProblem]:
    """Small COMPleib problems, each with a stabilising gain.

    Parameters
    ----------
    names : sequence of str
        COMPleib names (default :data:`COMPLEIB_SUBSET`).

    Returns
    -------
    list of ReferenceProblem
        ``G_stab`` is ``0`` for the open-loop stable ones, otherwise the gain found by
        :func:`lmi_sof.stabilize` (checked stabilising).
    """
    return [_compleib(name) for name in names]


def random_plant(n: int = 4, m: int = 2, p: int = 2, *, seed: int = 0,
                 mask=None) -> ReferenceProblem:
    """A random LQ problem (``Q = R = X0 = I``) with a known stabilising gain.

    ``A = A0 + B G* C`` with ``A0`` Gaussian shifted to be Hurwitz (abscissa ``-0.2``),
    ``B``, ``C`` and ``G*`` Gaussian (``G*`` zero where ``mask`` is ``False``), so that
    ``u = -G* y`` stabilises; ``G*`` is doubled (up to 6 times) until ``A`` is unstable, so
    that ``G = 0`` is a destabilising start.

    Parameters
    ----------
    n, m, p : int
        States, inputs, outputs.
    seed : int
        Seed of the draw.
    mask : (m, p) bool array_like, optional
        Structure mask (``True`` = free entry) of the problem and of ``G*``.

    Returns
    -------
    ReferenceProblem
        ``G_stab = G*``.
    """
    for key, val in (("n", n), ("m", m), ("p", p)):
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < 1:
            raise OptionError(key, "an integer >= 1", val)
    rng = np.random.default_rng(seed)
    A0 = rng.standard_normal((n, n)) / np.sqrt(n)
    A0 -= (spectral_abscissa(A0) + 0.2) * np.eye(n)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    free = np.ones((m, p), bool) if mask is None else np.asarray(mask, bool)
    Gs = np.where(free, rng.standard_normal((m, p)), 0.0) / np.sqrt(m * p)
    for _ in range(6):
        if spectral_abscissa(A0 + B @ Gs @ C) > 0:
            break
        Gs = 2.0 * Gs
    name = f"rand-n{n}m{m}p{p}s{seed}" + ("-masked" if mask is not None else "")
    prob = SOFProblem.lq(A0 + B @ Gs @ C, B, C, np.eye(n), np.eye(m), np.eye(n), mask=mask,
                         name=name)
    return ReferenceProblem(name, prob, Gs, None, source="A = A0 + B G* C, A0 Hurwitz")


def random_dyu_plant(n: int = 4, m: int = 2, p: int = 2, *, seed: int = 0) -> ReferenceProblem:
    """A random stable plant with ``Dyu != 0``, white noise on the state, ``z = [x; u]``.

    Parameters
    ----------
    n, m, p : int
        States, inputs, outputs.
    seed : int
        Seed of the draw.

    Returns
    -------
    ReferenceProblem
        A stochastic H2 problem; ``G_stab = 0`` (the plant is stable).
    """
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A -= (spectral_abscissa(A) + 0.5) * np.eye(n)
    plant = Plant(A=A, Bu=rng.standard_normal((n, m)), Bd=rng.standard_normal((n, 2)),
                  Cy=rng.standard_normal((p, n)), Dyu=0.3 * rng.standard_normal((p, m)),
                  Cz=np.vstack([np.eye(n), np.zeros((m, n))]),
                  Dzu=np.vstack([np.zeros((n, m)), np.eye(m)]))
    prob = SOFProblem.from_plant(plant, setting="stochastic", name=f"rand-dyu-n{n}m{m}p{p}s{seed}")
    return ReferenceProblem(prob.name, prob, np.zeros((m, p)), None,
                            source="stable random plant with Dyu != 0")
