"""ILMI cost versus plant size, beside Newton on the same plants (one run).

For n = 5, 10, 20, 30 (random SOF-stabilisable LQ plants, ``lmi_sof.models.random_problem``)
this runs ``"ilmi"`` (phase 1 + accelerated phase 2), the plain convex–concave
iteration (``accelerate=False``, capped) and Newton from the ILMI phase-1 gain
``G1`` (the same start as ILMI's phase 2), and records

* seconds per SDP (wall clock of ``Problem.solve``, median) and solver iterations,
* total seconds until the true ``J`` is within 1e-4 (relative) of Newton's local
  optimum from ``G1``, read off the ILMI history,
* Newton's total seconds.

Writes ``results/ilmi_scaling.csv``, ``results/ilmi_scaling.png`` and
``results/ilmi_scaling.md``. Run: ``python benchmarks/ilmi_scaling.py`` (about 15 min on
2 cores); ``--plot-only`` redraws the figure from the stored CSV.
"""

from __future__ import annotations

import argparse
import platform
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

import lmi_sof

SIZES = [(5, 1, 2), (10, 1, 2), (20, 2, 4), (30, 3, 6)]
TARGET = 1e-4


def time_to_target(history: pd.DataFrame, J_ref: float, target: float = TARGET) -> float:
    """First history time at which the best certified J is within ``target`` of ``J_ref``."""
    ok = history["J"].to_numpy() <= J_ref * (1.0 + target)
    return float(history["time"].to_numpy()[ok][0]) if ok.any() else np.nan


def run(seeds: list[int], time_limit: float, plain_cap: int) -> pd.DataFrame:
    rows = []
    for n, m, p in SIZES:
        for seed in seeds:
            prob = lmi_sof.models.random_problem(n, m, p, seed=seed)
            t0 = time.perf_counter()
            res = lmi_sof.solve(prob, "ilmi", time_limit=time_limit)
            wall = time.perf_counter() - t0
            G1 = res.info.get("G1")
            newton = lmi_sof.solve(prob, "newton", G0=G1) if G1 is not None else None
            J_ref = newton.J if newton is not None else np.nan
            h = res.history
            sdp = h[h["solver_status"] != "none"]
            plain = lmi_sof.solve(prob, "ilmi", accelerate=False, max_sdp=plain_cap,
                                  time_limit=time_limit)
            rows.append({
                "n": n, "m": m, "p": p, "seed": seed, "status": str(res.status),
                "phase1": res.info.get("phase1"), "nsdp": res.nsdp,
                "sec_per_sdp": float(sdp["sdp_time"].median()) if len(sdp) else np.nan,
                "solver_sec_per_sdp": float(pd.to_numeric(sdp["solver_time"]).median())
                if len(sdp) else np.nan,
                "ipm_iters_per_sdp": float(pd.to_numeric(sdp["solver_iterations"]).median())
                if len(sdp) else np.nan,
                "ilmi_total_sec": wall, "ilmi_sec_to_1e-4": time_to_target(h, J_ref),
                "J_ilmi": res.J, "bound_ilmi": res.get("bound", np.nan),
                "J_newton": J_ref, "rel_gap": (res.J - J_ref) / J_ref,
                "newton_status": str(newton.status) if newton is not None else "n/a",
                "newton_sec": newton.time if newton is not None else np.nan,
                "newton_nit": newton.nit if newton is not None else 0,
                "plain_status": str(plain.status), "plain_nsdp": plain.nsdp,
                "plain_rel_gap": (plain.J - J_ref) / J_ref,
                "plain_sec_to_1e-4": time_to_target(plain.history, J_ref),
                "violations": res.info.get("certificate_violations", 0),
            })
            print({k: rows[-1][k] for k in ("n", "seed", "status", "nsdp", "sec_per_sdp",
                                             "ilmi_sec_to_1e-4", "newton_sec", "rel_gap")},
                  flush=True)
    return pd.DataFrame(rows)


def plot(df: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = df.groupby("n").median(numeric_only=True)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].loglog(g.index, g["sec_per_sdp"], "o-", label="ILMI: seconds per SDP")
    ax[0].loglog(g.index, g["sec_per_sdp"].iloc[0] * (g.index / g.index[0]) ** 4.5, "k:",
                 label="~ n^4.5")
    ax[0].set_xlabel("n")
    ax[0].set_ylabel("seconds")
    ax[0].legend()
    ax[0].grid(True, which="both", alpha=0.3)
    ax[1].loglog(g.index, g["ilmi_sec_to_1e-4"], "o-", label="ILMI (accelerated)")
    ax[1].loglog(g.index, g["plain_sec_to_1e-4"], "s--", label="ILMI plain CCP (capped)")
    ax[1].loglog(g.index, g["newton_sec"], "^-", label="Newton (from G1, to convergence)")
    ax[1].set_xlabel("n")
    ax[1].set_ylabel("seconds to J within 1e-4 of Newton's optimum")
    ax[1].legend()
    ax[1].grid(True, which="both", alpha=0.3)
    fig.suptitle("ILMI vs Newton on random SOF plants (median over seeds)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--time-limit", type=float, default=300.0)
    ap.add_argument("--plain-cap", type=int, default=40)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "results")
    ap.add_argument("--plot-only", action="store_true",
                    help="redraw ilmi_scaling.png from the stored ilmi_scaling.csv, run nothing")
    args = ap.parse_args()
    if args.plot_only:
        plot(pd.read_csv(args.out / "ilmi_scaling.csv"), args.out / "ilmi_scaling.png")
        return
    warnings.filterwarnings("ignore", message="Solution may be inaccurate")
    args.out.mkdir(parents=True, exist_ok=True)
    df = run(list(range(args.seeds)), args.time_limit, args.plain_cap)
    df.to_csv(args.out / "ilmi_scaling.csv", index=False)
    plot(df, args.out / "ilmi_scaling.png")
    g = df.groupby("n").median(numeric_only=True)
    cols = ["sec_per_sdp", "ipm_iters_per_sdp", "nsdp", "ilmi_sec_to_1e-4", "ilmi_total_sec",
            "newton_sec", "rel_gap", "plain_rel_gap"]
    md = ["# ILMI scaling vs Newton", "",
          f"Machine: {platform.processor() or platform.machine()}, python "
          f"{platform.python_version()}, cvxpy {lmi_sof.solvers.lmi.ilmi.cp.__version__}, "
          f"Clarabel (pinned settings). Seeds per size: {args.seeds}. Plain CCP capped at "
          f"{args.plain_cap} SDPs. Medians over seeds; 'rel_gap' = (J_ilmi - J_newton) / "
          "J_newton with Newton started from the ILMI phase-1 gain G1.", "",
          g[cols].to_markdown(floatfmt=".3g"), "",
          "Statuses: " + ", ".join(f"n={r.n} s{r.seed}: {r.status} (plain: {r.plain_status})"
                                   for r in df.itertuples()), "",
          f"Certificate violations: {int(df['violations'].sum())}."]
    (args.out / "ilmi_scaling.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
