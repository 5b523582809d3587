"""The 62 COMPleib problems (F. Leibfritz, COMPleib 1.1, 2005), shipped in the package.

``data/compleib.json.gz`` holds the matrices of ``COMPleib.m`` version 1.1
(09.03.2005) and the .mat files it loads, checked bit-identical against the
original MATLAB file run under Octave. Each entry keeps its source line
(``reference``).
"""

from __future__ import annotations

import gzip
import json
from functools import lru_cache
from importlib import resources

import numpy as np

from ..errors import DiscreteTimeError, UnknownModelError
from ..problem import SOFProblem

__all__ = ["compleib", "compleib_names", "compleib_info", "DISCRETE_TIME"]

#: COMPleib marks these models "discrete model" in their source comments. AC5 comes from a
#: discrete-time design paper too and its A has every eigenvalue near 1, but COMPleib does not
#: mark it and the SOF literature uses it as a continuous-time test problem; so do we.
DISCRETE_TIME = frozenset({"REA4", "DIS5"})

_KEYS = ("A", "B1", "B", "C1", "C", "D11", "D12", "D21")


@lru_cache(maxsize=1)
def _data() -> dict:
    with resources.files(__package__).joinpath("data/compleib.json.gz").open("rb") as fh:
        return json.loads(gzip.decompress(fh.read()))


def compleib_names() -> list[str]:
    """All problem names, in COMPleib order."""
    return list(_data()["problems"])


def compleib_info(name: str) -> dict:
    """Sizes, source reference and flags of one problem (without building it)."""
    p = _entry(name)
    A = np.asarray(p["A"], dtype=float)
    return {"name": name, "n": A.shape[0], "m": len(p["B"][0]) if p["B"] else 0,
            "p": len(p["C"]), "reference": p["reference"],
            "discrete_time": name in DISCRETE_TIME}


def _entry(name: str) -> dict:
    probs = _data()["problems"]
    key = name.upper()
    if key not in probs:
        raise UnknownModelError(f"unknown COMPleib problem {name!r}; known: {', '.join(probs)}")
    return probs[key]


def _matrix(value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    return arr.reshape(1, -1) if arr.ndim == 1 else arr


def compleib(name: str, *, allow_discrete: bool = False) -> SOFProblem:
    """COMPleib problem ``name`` as an H2 SOF problem (``u = -G y``, COMPleib ``F = -G``).

    Parameters
    ----------
    name : str
        Problem name such as ``"HE1"``, ``"AC4"`` (case-insensitive).
    allow_discrete : bool
        Build the discrete-time models (REA4, DIS5) anyway, as if continuous.

    Raises
    ------
    KeyError
        Unknown name.
    DiscreteTimeError
        ``name`` is a discrete-time model and ``allow_discrete`` is false.

    Notes
    -----
    Problems whose closed-loop feedthrough ``D11 - D12 G D21`` cannot vanish
    (AC4, HE6, NN13, ...) build fine; their ``infinite_cost_reason`` says why
    the H2 cost is infinite and :func:`lmi_sof.solve` returns status
    ``infinite_cost``.
    """
    p = _entry(name)
    key = name.upper()
    if key in DISCRETE_TIME and not allow_discrete:
        raise DiscreteTimeError(
            f"COMPleib {key} is a discrete-time model ({p['reference'][:80]}...); "
            "the continuous-time H2 cost does not apply (pass allow_discrete=True to build it)"
        )
    mats = {k: _matrix(p[k]) for k in _KEYS}
    n = mats["A"].shape[0]
    nw = mats["B1"].shape[1] if mats["B1"].size else 0
    for k, shape in (("D11", (mats["C1"].shape[0], nw)), ("D21", (mats["C"].shape[0], nw)),
                     ("D12", (mats["C1"].shape[0], mats["B"].shape[1]))):
        if mats[k].size == 0:
            mats[k] = np.zeros(shape)
    if mats["B1"].size == 0:
        mats["B1"] = np.zeros((n, 0))
    prob = SOFProblem.from_compleib(**mats, name=key)
    prob.meta.update({"reference": p["reference"], "source": "COMPleib 1.1"})
    return prob
