"""Dolan-Moré performance profiles and quality profiles, computed from the judged runs table.

Performance profile (Dolan & Moré 2002). For problems ``p`` and methods ``s`` with cost
``t[p, s]`` (wall time; ``inf`` when ``s`` did not solve ``p``), the ratio is
``r[p, s] = t[p, s] / min_s t[p, s]`` and the profile ``rho_s(tau)`` is the fraction of
problems with ``r[p, s] <= tau``. Times are floored at ``floor`` seconds so timer noise
on tiny problems does not make huge ratios. Problems that no method solved are left
out (their ratios are undefined); the caption says how many.

Quality profile. ``q[p, s] = J[p, s] / J_best[p]`` for every stable result (``inf``
otherwise) and ``rho_s(tau)`` = fraction of problems with ``q[p, s] <= tau``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["Profile", "performance_ratios", "profile_curve", "performance_profile",
           "quality_profile", "cost_matrix"]


@dataclass
class Profile:
    """A profile: ratios per (problem, method) and the curves.

    Attributes
    ----------
    ratios : DataFrame
        Index problems, columns methods; ``inf`` = not solved.
    taus : ndarray
        Abscissae (``>= 1``).
    curves : DataFrame
        Index ``taus``, columns methods, values in ``[0, 1]``.
    excluded : list of str
        Problems left out (no method solved them).
    """

    ratios: pd.DataFrame
    taus: np.ndarray
    curves: pd.DataFrame
    excluded: list


def cost_matrix(runs: pd.DataFrame, value: str, *, solved: str = "success",
                start: int | None = None) -> pd.DataFrame:
    """Problems x methods matrix of ``value`` where ``solved`` is true, ``inf`` elsewhere.

    With several starts per (case, method) the best (smallest) value is taken
    unless ``start`` selects one.
    """
    df = runs if start is None else runs[runs["start"] == start]
    v = pd.to_numeric(df[value], errors="coerce").where(df[solved].astype(bool), np.inf)
    mat = v.groupby([df["case"], df["method"]]).min().unstack("method")
    return mat.fillna(np.inf).astype(float)


def performance_ratios(costs: pd.DataFrame, floor: float = 0.0) -> tuple[pd.DataFrame, list]:
    """Ratios ``cost / best cost`` per problem; problems with no finite cost are dropped."""
    c = costs.astype(float).copy()
    if floor > 0:
        c = c.where(~np.isfinite(c), np.maximum(c, floor))
    best = c.min(axis=1)
    keep = np.isfinite(best) & (best > 0)
    excluded = list(c.index[~keep])
    c = c[keep]
    return c.div(best[keep], axis=0), excluded


def profile_curve(ratios: pd.DataFrame, taus: np.ndarray) -> pd.DataFrame:
    """``rho_s(tau)``: fraction of problems (rows) with ratio ``<= tau``, per method."""
    n = max(len(ratios), 1)
    data = {m: [(ratios[m] <= t).sum() / n for t in taus] for m in ratios.columns}
    return pd.DataFrame(data, index=pd.Index(taus, name="tau"))


def _taus(ratios: pd.DataFrame, tau_max: float | None) -> np.ndarray:
    finite = ratios.to_numpy()[np.isfinite(ratios.to_numpy())]
    top = tau_max or (max(2.0, float(finite.max()) * 1.05) if finite.size else 2.0)
    # every breakpoint, plus a log grid for smooth drawing
    grid = np.geomspace(1.0, top, 200)
    return np.unique(np.concatenate([[1.0], finite[finite <= top], grid]))


def performance_profile(runs: pd.DataFrame, value: str = "time", *, floor: float = 1e-3,
                        tau_max: float | None = None, start: int | None = None) -> Profile:
    """Dolan-Moré profile of ``value`` (default wall time) over the judged ``runs``."""
    costs = cost_matrix(runs, value, start=start)
    ratios, excluded = performance_ratios(costs, floor)
    taus = _taus(ratios, tau_max)
    return Profile(ratios, taus, profile_curve(ratios, taus), excluded)


def quality_profile(runs: pd.DataFrame, *, tau_max: float | None = None,
                    start: int | None = None) -> Profile:
    """Profile of ``J / J_best`` (stable results only) over the judged ``runs``."""
    df = runs.assign(_stable=np.isfinite(pd.to_numeric(runs["ratio"], errors="coerce")))
    ratios = cost_matrix(df, "ratio", solved="_stable", start=start)
    best = ratios.min(axis=1)
    excluded = list(ratios.index[~np.isfinite(best)])
    ratios = ratios[np.isfinite(best)]
    taus = _taus(ratios, tau_max)
    return Profile(ratios, taus, profile_curve(ratios, taus), excluded)
