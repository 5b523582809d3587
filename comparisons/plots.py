"""Matplotlib figures of the report (Agg backend, fixed size and dpi, one style per method)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .methods import DISPLAY_ORDER, display_rank  # noqa: E402

__all__ = ["method_style", "convergence_figure", "profile_figure", "time_vs_n_figure",
           "main_iterations"]

_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf"]
_MARKERS = ["o", "s", "^", "v", "D", "P", "X", "*", "<", ">"]
DPI = 110
_NEUTRAL_OPTIONS = {"max_n", "max_nvar", "time_limit", "max_sdp"}


def method_style(method: str) -> dict:
    """Colour and marker of a method label (same across every figure)."""
    base = method.split("[")[0]
    i = DISPLAY_ORDER.index(base) if base in DISPLAY_ORDER else \
        len(DISPLAY_ORDER) + sum(map(ord, base)) % 3
    # a variant (options beyond size caps and budgets) gets its own colour
    opts = method[len(base):].strip("[]").split(",") if "[" in method else []
    variant = sorted(o for o in opts if o.split("=")[0].strip() not in _NEUTRAL_OPTIONS)
    if variant:
        i = len(DISPLAY_ORDER) + sum(map(ord, ",".join(variant))) % 3
    return {"color": _COLORS[i % len(_COLORS)], "marker": _MARKERS[i % len(_MARKERS)]}


def main_iterations(trace: pd.DataFrame) -> pd.DataFrame:
    """Rows of a trace that iterate on the true problem (continuation stages dropped)."""
    tr = trace.sort_values("k")
    if "phase" in tr:
        keep = ~tr["phase"].astype(str).str.contains("continuation")
        tr = tr[keep]
    tr = tr[np.isfinite(pd.to_numeric(tr.get("J"), errors="coerce"))]
    return tr


def convergence_figure(runs: pd.DataFrame, traces: pd.DataFrame, case: str, start: int,
                       path: Path) -> bool:
    """``J - J_best`` and ``bound - J_best`` against time and against iteration (log scale).

    One (case, start); solid lines are the cost of the iterate, dashed lines the
    certified upper bound of the methods that report one. Returns ``False`` (and
    writes nothing) when no trace is available.
    """
    sel = runs[(runs["case"] == case) & (runs["start"] == start)]
    if sel.empty or traces.empty:
        return False
    J_best = float(sel["J_best"].iloc[0])
    if not np.isfinite(J_best):
        return False
    fig, (ax_t, ax_k) = plt.subplots(1, 2, figsize=(10, 4), dpi=DPI)
    floor = max(abs(J_best), 1e-300) * 1e-15
    drawn = bounds = 0
    order = sorted(sel.index, key=lambda i: display_rank(str(sel.loc[i, "method"])))
    for _, r in sel.loc[order].iterrows():
        tr = traces[traces["key"] == r["key"]]
        if tr.empty:
            continue
        tr = main_iterations(tr)
        if tr.empty:
            continue
        gap = np.maximum(tr["J"].to_numpy(float) - J_best, floor)
        st = method_style(r["method"])
        label = f"{r['method']} ({r['outcome']})"
        t = tr["time"].to_numpy(float) if "time" in tr else np.arange(len(tr), dtype=float)
        k = np.arange(len(tr))
        ax_t.plot(np.maximum(t, 1e-4), gap, marker=st["marker"], ms=3, color=st["color"],
                  label=label, lw=1.2)
        ax_k.plot(k, gap, marker=st["marker"], ms=3, color=st["color"], label=label, lw=1.2)
        if "bound" in tr:
            b = pd.to_numeric(tr["bound"], errors="coerce").to_numpy(float)
            ok = np.isfinite(b)
            if ok.any():
                bgap = np.maximum(b - J_best, floor)
                ax_t.plot(np.maximum(t, 1e-4)[ok], bgap[ok], ls="--", color=st["color"], lw=1)
                ax_k.plot(k[ok], bgap[ok], ls="--", color=st["color"], lw=1)
                bounds += 1
        drawn += 1
    if not drawn:
        plt.close(fig)
        return False
    for ax in (ax_t, ax_k):
        ax.set_yscale("log")
        ax.set_ylabel(r"$J - J_{best}$" + (r" (dashed: bound $- J_{best}$)" if bounds else ""))
        ax.grid(True, which="both", alpha=0.3)
    ax_t.set_xscale("log")
    ax_t.set_xlabel("time since the method started [s] (log)")
    ax_k.set_xlabel("iteration (after the first stabilising gain)")
    start_txt = "own initialisation (G0=None)" if start == 0 else f"common start s={start}"
    fig.suptitle(f"{case}: convergence, {start_txt}, $J_{{best}}$ = {J_best:.10g}")
    ax_k.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return True


def profile_figure(profiles: dict, path: Path, title: str, xlabel: str) -> bool:
    """Step curves ``rho_s(tau)`` of one or more profiles (dict name -> Profile), side by side."""
    profiles = {k: v for k, v in profiles.items() if v is not None and len(v.ratios)}
    if not profiles:
        return False
    fig, axes = plt.subplots(1, len(profiles), figsize=(5.5 * len(profiles), 4), dpi=DPI,
                             squeeze=False)
    for ax, (name, prof) in zip(axes[0], profiles.items(), strict=True):
        for m in prof.curves.columns:
            st = method_style(m)
            ax.step(prof.taus, prof.curves[m], where="post", color=st["color"], label=m)
        ax.set_xscale("log", base=2)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(r"fraction of problems with ratio $\leq \tau$")
        note = f" ({len(prof.ratios)} problems" + (
            f", {len(prof.excluded)} unsolved by all left out)" if prof.excluded else ")")
        ax.set_title(name + note, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return True


def time_vs_n_figure(runs: pd.DataFrame, path: Path, methods: tuple[str, ...]) -> bool:
    """Wall time against state dimension (log-log), solved runs filled, others hollow."""
    df = runs[runs["method"].str.split("[").str[0].isin(methods)].copy()
    t = pd.to_numeric(df["time"], errors="coerce")
    if "timeout" in df:  # killed runs are drawn at their budget
        t = t.where(df["status"] != "timeout", pd.to_numeric(df["timeout"], errors="coerce"))
    df["time"] = t
    df = df[np.isfinite(df["time"]) & (df["status"] != "skipped")]
    if df.empty:
        return False
    fig, ax = plt.subplots(figsize=(6.5, 4.5), dpi=DPI)
    for m, g in df.groupby("method"):
        st = method_style(m)
        ok = g["success"].astype(bool)
        ax.scatter(g.loc[ok, "n"], g.loc[ok, "time"], color=st["color"], marker=st["marker"],
                   label=f"{m} (solved)", s=22)
        ax.scatter(g.loc[~ok, "n"], g.loc[~ok, "time"], facecolors="none",
                   edgecolors=st["color"], marker=st["marker"], label=f"{m} (not solved)",
                   s=22)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("state dimension n")
    ax.set_ylabel("wall time [s]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("time against state dimension")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return True
