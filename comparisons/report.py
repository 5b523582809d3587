"""``results/README.md`` and its figures, rebuilt from the stored tables alone (nothing is run).

Every sub-directory of the results directory holding a ``runs`` table is one section.
The judge (:mod:`comparisons.judge`) is applied here, so changing its tolerance only
needs ``python -m comparisons report --tol ...``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from .judge import JudgeSettings, judge
from .profiles import performance_profile, quality_profile
from .store import Store

__all__ = ["write_report", "load_tables", "method_summary", "case_table", "markdown_table"]

#: Cases that get convergence plots when present (plus every aircraft case).
CONVERGENCE_CASES = ("HE1-lq", "HE1-h2")

_OUTCOMES = ("solved", "suboptimal", "failed", "timeout", "skipped", "error")


def load_tables(out) -> dict[str, tuple[pd.DataFrame, pd.DataFrame, dict]]:
    """``{table: (runs, traces, manifest)}`` for every table directory under ``out``."""
    tables = {}
    for d in sorted(Path(out).iterdir()) if Path(out).exists() else []:
        if d.is_dir() and ((d / "runs.parquet").exists() or (d / "runs.csv").exists()
                           or (d / "pending" / "rows").exists()):
            st = Store(d)
            runs = st.load_runs()
            if len(runs):
                tables[d.name] = (runs, st.load_traces(), st.manifest())
    return tables


# ----------------------------------------------------------------- formatting
def _num(x, digits: int = 6) -> str:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x) if x is not None else ""
    if math.isnan(x):
        return ""
    if math.isinf(x):
        return "inf"
    return f"{x:.{digits}g}"


def _ratio(r) -> str:
    r = float(r) if r is not None else float("nan")
    if not math.isfinite(r):
        return "" if math.isnan(r) else "inf"
    if abs(r - 1) < 5e-10:
        return "1"
    return f"{r:.6f}" if r < 10 else f"{r:.3g}"


def _gap(J, bound) -> str:
    try:
        J, bound = float(J), float(bound)
    except (TypeError, ValueError):
        return ""
    if not (math.isfinite(J) and math.isfinite(bound)) or bound <= 0:
        return ""
    return f"{100 * (J / bound - 1):.3g}%"


def _int(x) -> str:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return ""
    return "" if not math.isfinite(x) else str(int(x))


def markdown_table(df: pd.DataFrame) -> str:
    """A GitHub markdown table of ``df`` (strings as they are; ``|`` escaped)."""
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in df.itertuples(index=False):
        cells = [str(v).replace("|", "\\|").replace("\n", " ") for v in row]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _short(text, n: int = 90) -> str:
    text = "" if text is None or (isinstance(text, float) and math.isnan(text)) else str(text)
    return text if len(text) <= n else text[: n - 1] + "…"


# -------------------------------------------------------------------- tables
def _effort(r) -> str:
    nsdp = float(r.get("nsdp", 0) or 0)
    nlyap = float(r.get("nlyap", 0) or 0)
    parts = []
    if nlyap == nlyap and nlyap > 0:
        parts.append(f"{int(nlyap)} lyap")
    if nsdp == nsdp and nsdp > 0:
        parts.append(f"{int(nsdp)} sdp")
    return ", ".join(parts)


def _reason(r) -> str:
    text = _short(r.get("reason")) if r["outcome"] != "solved" else ""
    if bool(r.get("marginal", False)):
        text = f"marginal stability (abscissa {float(r['abscissa']):.2g}); " + text
    return text


def case_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Long-form per-case table: J, J/J_best, gaps to the bounds, time, effort, status."""
    rows = []
    for _, r in runs.iterrows():
        J = r.get("J_check", np.nan)
        stable = math.isfinite(float(r.get("ratio", np.inf)))
        rows.append({
            "case": r["case"], "n": _int(r.get("n")), "method": r["method"],
            "s": _int(r.get("start")), "outcome": r["outcome"], "status": r["status"],
            "J": _num(J, 10) if stable else "",
            "J/J_best": _ratio(r["ratio"]) if stable else "",
            "gap LQR": _gap(J, r.get("lqr")) if stable else "",
            "gap LQG": _gap(J, r.get("lqg")) if stable else "",
            "time [s]": _num(r.get("time"), 3), "iter": _int(r.get("nit")),
            "Lyapunov / SDP": _effort(r),
            "reason": _reason(r),
        })
    return pd.DataFrame(rows)


def _case_rank(runs: pd.DataFrame) -> pd.Series:
    """Display order of cases: helicopter, aircraft, COMPleib (its own order), others."""
    try:
        from lmi_sof.models import compleib_names

        order = {n: i for i, n in enumerate(compleib_names())}
    except Exception:  # noqa: BLE001 - report must render without the library data
        order = {}
    order.update({"HE1-lq": 0, "HE1-h2": 1})
    fam_rank = {"helicopter": 0, "aircraft": 1, "crm": 1, "compleib": 2, "random": 3}
    fam = runs.get("family", pd.Series("", index=runs.index)).astype(str)
    return (fam.map(lambda f: fam_rank.get(f, 4)) * 10_000
            + runs["case"].map(lambda c: order.get(c, 9_999)))


def _order(runs: pd.DataFrame) -> pd.DataFrame:
    from .methods import KNOWN_METHODS

    base = runs["method"].str.split("[").str[0]
    rank = base.map(lambda b: KNOWN_METHODS.index(b) if b in KNOWN_METHODS else 99)
    return runs.assign(_c=_case_rank(runs), _m=rank).sort_values(
        ["_c", "case", "_m", "method", "start"]).drop(columns=["_c", "_m"])


def method_summary(runs: pd.DataFrame, reference: str = "newton") -> pd.DataFrame:
    """Per method: counts of each outcome, median time when solved, time ratios to ``reference``.

    The time ratio of method ``m`` on a (case, start) is ``t_m / t_reference`` over the
    pairs both solved (times floored at 1 ms); the median and the geometric mean are given.
    """
    out = []
    ref = runs[runs["method"] == reference].set_index(["case", "start"])
    for m, g in runs.groupby("method", sort=False):
        counts = g["outcome"].value_counts()
        solved = g[g["success"].astype(bool)]
        rec = {"method": m, "runs": len(g)}
        rec.update({o: int(counts.get(o, 0)) for o in _OUTCOMES})
        rec["median time solved [s]"] = _num(solved["time"].median(), 3) if len(solved) else ""
        ratios = []
        for _, r in solved.iterrows():
            k = (r["case"], r["start"])
            if k in ref.index:
                rr = ref.loc[k]
                if isinstance(rr, pd.DataFrame):
                    rr = rr.iloc[0]
                if bool(rr["success"]):
                    ratios.append(max(r["time"], 1e-3) / max(rr["time"], 1e-3))
        if m != reference and ratios:
            rec[f"median t/t_{reference}"] = _num(np.median(ratios), 3)
            rec[f"geo-mean t/t_{reference}"] = _num(np.exp(np.mean(np.log(ratios))), 3)
            rec["pairs"] = len(ratios)
        else:
            rec[f"median t/t_{reference}"] = rec[f"geo-mean t/t_{reference}"] = ""
            rec["pairs"] = ""
        out.append(rec)
    return pd.DataFrame(out)


def _pivot(runs: pd.DataFrame, start: int) -> pd.DataFrame:
    """One row per case: sizes, J_best, and per method ``J/J_best`` (or outcome) and time."""
    df = runs[runs["start"] == start]
    methods = list(dict.fromkeys(df["method"]))
    rows = []
    for case, g in df.groupby("case", sort=False):
        r0 = g.iloc[0]
        rec = {"case": case, "n": _int(r0.get("n")), "m": _int(r0.get("m")),
               "p": _int(r0.get("p")), "J_best": _num(r0["J_best"], 8),
               "LQR": _num(r0.get("lqr"), 6), "LQG": _num(r0.get("lqg"), 6)}
        for m in methods:
            h = g[g["method"] == m]
            if h.empty:
                rec[m] = ""
                continue
            r = h.iloc[0]
            if r["outcome"] in ("solved", "suboptimal"):
                cell = f"{_ratio(r['ratio'])} ({_num(r['time'], 2)} s)"
                if r["outcome"] == "suboptimal":
                    cell = "sub " + cell
            else:
                cell = r["outcome"] if r["outcome"] != "failed" else f"failed: {r['status']}"
            rec[m] = cell
        rows.append(rec)
    return pd.DataFrame(rows)


# --------------------------------------------------------------------- report
def _env_block(man: dict, runs: pd.DataFrame) -> str:
    if not man:
        return "_no manifest stored_\n"
    v = man.get("versions", {})
    mach = man.get("machine", {})
    git = man.get("git", {})
    load = pd.to_numeric(runs.get("load1", pd.Series(dtype=float)), errors="coerce")
    settings = man.get("settings", {})
    threads = man.get("blas", {}).get("child_env", {}).get("OMP_NUM_THREADS", "?")
    lines = [
        f"- stored {man.get('date', '?')}; git `{git.get('sha', '')[:10]}`"
        f"{' (dirty tree)' if git.get('dirty') else ''}; lmi_sof code version "
        f"`{man.get('code_version', '?')}`",
        f"- machine: {mach.get('platform', '?')}, {mach.get('cpu_count', '?')} CPUs; "
        f"BLAS threads per run: {threads}"
        f"; jobs: {settings.get('jobs', '?')}; isolation: {settings.get('isolation', '?')}",
        "- versions: " + ", ".join(f"{k} {val}" for k, val in v.items() if val),
        f"- per-run budget {settings.get('timeout', '?')} s (hard kill at + "
        f"{settings.get('grace', '?')} s); seed {settings.get('seed', '?')}",
    ]
    if load.notna().any():
        lines.append(f"- 1-min load average during the runs: median {load.median():.2f}, "
                     f"max {load.max():.2f} (timings on a shared machine are indicative)")
    return "\n".join(lines) + "\n"


def _section(name: str, runs: pd.DataFrame, traces: pd.DataFrame, man: dict, out: Path,
             settings: JudgeSettings) -> list[str]:
    from .plots import convergence_figure, profile_figure, time_vs_n_figure

    md = [f"## Table `{name}`", "",
          f"{len(runs)} rows ({runs['case'].nunique()} cases x {runs['method'].nunique()} "
          f"methods x starts {sorted(set(runs['start'].astype(int)))}); stored in "
          f"`{name}/runs.parquet` (and `runs.csv`), traces in `{name}/traces.parquet`.", "",
          _env_block(man, runs), "### Summary by method", "",
          "Outcomes as judged by the harness (see *How success is judged*). Time ratios are "
          "taken per (case, start) over the pairs solved by both methods.", "",
          markdown_table(method_summary(runs)), ""]
    figs = []
    conv_cases = [c for c in runs["case"].unique()
                  if c in CONVERGENCE_CASES or str(c).startswith(("aircraft", "crm"))]
    for case in conv_cases:
        for s in sorted(set(runs.loc[runs["case"] == case, "start"].astype(int))):
            fname = f"{name}_convergence_{case.replace('[', '_').replace(']', '')}_s{s}.png"
            fname = fname.replace(",", "_").replace("=", "-")
            if convergence_figure(runs, traces, case, s, out / fname):
                figs.append((f"Convergence on {case}, start {s}", fname))
    comp = runs[runs.get("family", pd.Series("", index=runs.index)) == "compleib"]
    if comp["case"].nunique() >= 3:
        s0 = int(comp["start"].min())
        prof = {"performance (wall time)": performance_profile(comp, "time", start=s0),
                f"quality (J / J_best, tol {settings.tol:g})": quality_profile(comp, start=s0)}
        fname = f"{name}_profiles.png"
        if profile_figure(prof, out / fname, f"COMPleib profiles, table {name}, start {s0}",
                          r"$\tau$ (ratio to the best, log$_2$)"):
            figs.append(("Dolan–Moré performance profile (time) and quality profile "
                         "(J/J_best) over COMPleib", fname))
        fname = f"{name}_time_vs_n.png"
        if time_vs_n_figure(comp, out / fname, ("newton", "ilmi")):
            figs.append(("Time against state dimension, Newton and ILMI (COMPleib)", fname))
    if figs:
        md += ["### Figures", ""]
        for title, f in figs:
            md += [f"**{title}**", "", f"![{title}]({f})", ""]
    starts = sorted(set(runs["start"].astype(int)))
    md += ["### Per case (one row per case, start "
           f"{starts[0]}): J/J_best (time) per method", "",
           markdown_table(_pivot(runs, starts[0])), ""]
    long = case_table(_order(runs))
    detail = out / name / "cases.md"
    detail.write_text(f"# Table `{name}`: every run\n\n" + markdown_table(long) + "\n")
    if len(long) <= 200:
        md += ["### Every run", "", "`gap LQR` / `gap LQG`: J above the lower bound, in %.",
               "", markdown_table(long), ""]
    else:
        md += [f"Every run (J, J/J_best, gaps to the LQR and LQG bounds, time, iterations, "
               f"Lyapunov solves / SDPs, status, reason): [`{name}/cases.md`]({name}/cases.md).",
               ""]
    return md


def write_report(out="results", settings: JudgeSettings | None = None) -> Path:
    """Regenerate ``<out>/README.md`` and its PNG figures from the stored tables.

    Returns
    -------
    Path
        The README written.
    """
    settings = JudgeSettings() if settings is None else settings
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tables = load_tables(out)
    md = ["# Method comparison results", "",
          "Generated by `python -m comparisons report` from the stored tables in this "
          "directory (nothing is re-run). Do not edit by hand.", "",
          "Reproduce: `python -m comparisons main` (default job: run the `main` table, then "
          "this report); full COMPleib sweep: `python -m comparisons run --preset sweep && "
          "python -m comparisons report`.", "",
          "## How success is judged", "",
          "A run *solved* its case when the harness, not the method, finds its gain "
          "stabilising (closed-loop spectral abscissa recomputed, < "
          f"-{settings.margin:g}) and its cost, recomputed by a Lyapunov solve, within "
          f"a factor 1 + {settings.tol:g} of `J_best`, the best stable cost over every "
          "method and start of that case (and the published optimum for HE1); the ratio is "
          f"`(J + atol) / (J_best + atol)` with `atol = {settings.atol:g}`, which only "
          "matters where the optimum is 0 (AC1). Runs whose recomputed abscissa is above "
          f"-{settings.marginal:g} are flagged *marginal* (fixed modes on the axis). "
          "`suboptimal`: stable but above that; `failed`: no stabilising gain returned; "
          "`timeout`: killed at the hard limit; `skipped`: not run (discrete-time model, "
          "method not available, size cap, no start gain), with the reason. "
          "Start `s = 0` lets each method initialise itself (`G0 = None`); `s >= 1` is a "
          "common stabilising start gain derived from the seed (`comparisons/starts.py`). "
          "Times are the method's own wall time (`SOFResult.time`), excluding process start, "
          "case build and start-gain derivation.", ""]
    if not tables:
        md += ["_No stored tables yet: run `python -m comparisons run` first._", ""]
    for name, (runs, traces, man) in tables.items():
        judged = _order(judge(runs, settings))
        md += _section(name, judged, traces, man, out, settings)
    path = out / "README.md"
    path.write_text("\n".join(md))
    return path
