"""Success judged by the harness, not by the method's own flag.

A run *solved* its case when

1. it returned a gain whose closed loop, recomputed by the harness, is stable:
   spectral abscissa ``< -margin`` (default ``margin = 0``; several COMPleib plants
   have fixed modes at about ``-1e-16`` that no gain moves, so a positive default
   margin would fail every method there -- the report flags such *marginal* runs);
2. its recomputed cost ``J_check`` (one Lyapunov solve, clamped at 0 against
   round-off) is finite and ``ratio = (J_check + atol) / (J_best + atol) <= 1 + tol``
   (default ``tol = 1e-3``, ``atol = 1e-10``: the absolute floor only matters for
   plants whose optimal cost is 0, such as AC1), where ``J_best`` is the smallest
   recomputed cost over every stable run of that case (all methods, all starts) and
   any published reference value (:data:`comparisons.cases.REFERENCE_J`).

Outcomes: ``solved``; ``suboptimal`` (stable but above the tolerance); ``failed``
(no stable gain); ``timeout`` (killed at the hard limit); ``skipped`` (not run:
unavailable case or method, size cap, no start gain); ``error`` (harness or worker crash).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["JudgeSettings", "judge", "best_known"]


@dataclass(frozen=True)
class JudgeSettings:
    """Tolerances of the judge.

    Attributes
    ----------
    tol : float
        Relative tolerance on ``J_check / J_best - 1``.
    margin : float
        Required stability margin: spectral abscissa ``< -margin``.
    atol : float
        Absolute cost floor in the ratio ``(J + atol) / (J_best + atol)``.
    marginal : float
        Runs with abscissa above ``-marginal`` are flagged (not failed).
    """

    tol: float = 1e-3
    margin: float = 0.0
    atol: float = 1e-10
    marginal: float = 1e-9


def _valid(runs: pd.DataFrame, margin: float) -> pd.Series:
    J = pd.to_numeric(runs.get("J_check", pd.Series(np.inf, index=runs.index)),
                      errors="coerce")
    a = pd.to_numeric(runs.get("abscissa", pd.Series(np.nan, index=runs.index)),
                      errors="coerce")
    return np.isfinite(J) & (a < -margin)


def best_known(runs: pd.DataFrame, settings: JudgeSettings | None = None,
               reference: dict | None = None) -> pd.Series:
    """``J_best`` per case: minimum valid recomputed cost and reference value (``nan`` if none)."""
    settings = JudgeSettings() if settings is None else settings
    if reference is None:
        from .cases import REFERENCE_J as reference
    ok = _valid(runs, settings.margin)
    J = pd.to_numeric(runs["J_check"], errors="coerce").where(ok)
    best = J.groupby(runs["case"]).min()
    for case in best.index:
        if case in reference:
            b = best.loc[case]
            best.loc[case] = reference[case] if not np.isfinite(b) else min(b, reference[case])
    return best


def judge(runs: pd.DataFrame, settings: JudgeSettings | None = None,
          reference: dict | None = None) -> pd.DataFrame:
    """Add ``J_best``, ``ratio`` (``J_check / J_best``), ``success`` and ``outcome`` columns.

    Parameters
    ----------
    runs : DataFrame
        Long-form runs table (columns ``case``, ``status``, ``J_check``, ``abscissa``).
    settings : JudgeSettings
    reference : dict, optional
        Known optimal costs per case (default :data:`comparisons.cases.REFERENCE_J`).

    Returns
    -------
    DataFrame
        A copy of ``runs`` with the judge's columns.
    """
    settings = JudgeSettings() if settings is None else settings
    df = runs.copy()
    if df.empty:
        for col in ("J_best", "ratio", "success", "outcome"):
            df[col] = pd.Series(dtype=float)
        return df
    for col, default in (("J_check", np.inf), ("abscissa", np.nan)):
        if col not in df:
            df[col] = default
    df["J_check"] = pd.to_numeric(df["J_check"], errors="coerce").fillna(np.inf).clip(lower=0)
    best = best_known(df, settings, reference)
    df["J_best"] = df["case"].map(best).astype(float)
    ok = _valid(df, settings.margin)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (df["J_check"] + settings.atol) / (df["J_best"] + settings.atol)
    df["ratio"] = np.where(ok, ratio, np.inf)
    a = pd.to_numeric(df["abscissa"], errors="coerce")
    df["marginal"] = ok & (a > -settings.marginal)
    df["success"] = ok & (df["ratio"] <= 1.0 + settings.tol)
    status = df["status"].astype(str)
    outcome = np.where(df["success"], "solved", np.where(ok, "suboptimal", "failed"))
    for s in ("timeout", "skipped", "error"):
        outcome = np.where(status == s, s, outcome)
    df["outcome"] = outcome
    return df
