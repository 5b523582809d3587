"""ILMI cost versus plant size, beside Newton on the same plants (one run, side by side).

For random SOF-stabilisable plants (``lmi_sof.models.random_problem``) of n = 5 ... 127
states and for the aircraft GLA model (115 states; ``--crm`` adds the 277-state CRM)
this runs

* ``"ilmi"`` (default: Riccati-eliminated convex steps with the adaptive splitting
  ``tau="auto"``, Anderson-extrapolated linearisation point; every accepted iterate a
  certified convex-step solution),
* ``"ilmi[tau=1]"``, the classical splitting ``T = R`` (the default before the proximal
  family), everything else equal,
* on HE1 also both without Anderson (``accelerate=False``): the plain scheme's slow tail,
* ``"ilmi[step=sdp]"``, the same scheme with each convex step an SDP (Clarabel), capped,
  only where affordable (``n <= --sdp-max-n``),
* Newton from the ILMI phase-1 gain ``G1`` (the same start as ILMI's phase 2, so both
  approach the same local minimum),

and records for each: total seconds, convex steps, seconds per step, the gap of the
final ``J`` and of the certified bound to Newton's optimum, the seconds until the best
certified ``J`` is within 1e-4 of it (read off the history), and the number of strict
certificates. Writes ``results/ilmi_scaling.csv``, ``.png`` and ``.md``. Run:
``python benchmarks/ilmi_scaling.py --crm`` (about 30 min on 2 cores, most of it the
classical splitting running into its time limit on the aircraft models);
``--plot-only`` redraws the figure from the stored CSV. Timings on a shared machine are
noisy: ratios in one run are the meaningful numbers.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

import lmi_sof

SIZES = [(5, 1, 2), (10, 1, 2), (20, 2, 4), (30, 3, 6), (60, 3, 6), (127, 2, 6)]
TARGET = 1e-4


def time_to_target(history: pd.DataFrame, J_ref: float, target: float = TARGET) -> float:
    """First history time at which the best certified J is within ``target`` of ``J_ref``."""
    J = pd.to_numeric(history["J"], errors="coerce").to_numpy()
    ok = J <= J_ref * (1.0 + target)
    return float(history["time"].to_numpy()[ok][0]) if ok.any() else np.nan


def _row(label, case, n, res, newton, J_ref):
    steps = max(int(res.nit), 1)
    return {
        "case": case, "n": n, "variant": label, "status": str(res.status),
        "phase1": res.info.get("phase1"), "steps": res.nit, "nsdp": res.nsdp,
        "sec": res.time, "sec_per_step": res.time / steps,
        "sec_to_1e-4": time_to_target(res.history, J_ref),
        "J": res.J, "bound": res.get("bound", np.nan), "J_newton": J_ref,
        "rel_gap": (res.J - J_ref) / J_ref,
        "bound_gap": (res.get("bound", np.nan) - J_ref) / J_ref,
        "strict_certificates": res.info.get("strict_certificates", np.nan),
        "newton_sec": newton.time, "newton_nit": newton.nit,
        "time_ratio": res.time / max(newton.time, 1e-9),
    }


def run_case(case: str, prob, *, time_limit: float, sdp_cap: int, sdp_max_n: int,
             plain: bool = False) -> list[dict]:
    res = lmi_sof.solve(prob, "ilmi", time_limit=time_limit)
    G1 = res.info.get("G1")
    newton = lmi_sof.solve(prob, "newton", G0=G1)
    J_ref = newton.J
    rows = [_row("ilmi", case, prob.n, res, newton, J_ref)]
    variants = {"ilmi[tau=1]": {"tau": 1.0}}
    if plain:
        variants.update({"ilmi[accelerate=False]": {"accelerate": False},
                         "ilmi[tau=1,accelerate=False]": {"tau": 1.0, "accelerate": False}})
    for label, opts in variants.items():
        other = lmi_sof.solve(prob, "ilmi", time_limit=time_limit, max_steps=20000, **opts)
        rows.append(_row(label, case, prob.n, other, newton, J_ref))
    if prob.n <= sdp_max_n:
        sdp = lmi_sof.solve(prob, "ilmi", step="sdp", max_sdp=sdp_cap, time_limit=time_limit)
        rows.append(_row("ilmi[step=sdp]", case, prob.n, sdp, newton, J_ref))
    for r in rows:
        print({k: r[k] for k in ("case", "variant", "status", "steps", "sec", "rel_gap",
                                 "bound_gap", "newton_sec")}, flush=True)
    return rows


def run(seeds: list[int], time_limit: float, sdp_cap: int, sdp_max_n: int, crm: bool
        ) -> pd.DataFrame:
    rows = []
    for setting in ("lq", "h2"):
        rows += run_case(f"HE1-{setting}", lmi_sof.models.helicopter(setting),
                         time_limit=time_limit, sdp_cap=sdp_cap, sdp_max_n=sdp_max_n,
                         plain=True)
    for n, m, p in SIZES:
        for seed in seeds[: 1 if n > 30 else None]:
            prob = lmi_sof.models.random_problem(n, m, p, seed=seed)
            rows += run_case(f"rand n={n} s{seed}", prob, time_limit=time_limit,
                             sdp_cap=sdp_cap, sdp_max_n=sdp_max_n)
    rows += run_case("aircraft", lmi_sof.models.aircraft().sof_problem(),
                     time_limit=time_limit, sdp_cap=sdp_cap, sdp_max_n=sdp_max_n)
    if crm:
        rows += run_case("crm", lmi_sof.models.crm(), time_limit=2 * time_limit,
                         sdp_cap=sdp_cap, sdp_max_n=sdp_max_n)
    return pd.DataFrame(rows)


def plot(df: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    rand = df[df.case.str.startswith("rand")]
    for label, mk in (("ilmi", "o-"), ("ilmi[tau=1]", "x:"), ("ilmi[step=sdp]", "s--")):
        d = rand[rand.variant == label].groupby("n").median(numeric_only=True)
        if len(d):
            ax[0].loglog(d.index, d["sec_per_step"], mk, label=f"{label}: s per convex step")
            ax[1].loglog(d.index, d["sec"], mk, label=f"{label}: total s")
    d = rand[rand.variant == "ilmi"].groupby("n").median(numeric_only=True)
    ax[1].loglog(d.index, d["newton_sec"], "^-", label="Newton from G1: total s")
    big = df[df.case.isin(["aircraft", "crm"])]
    for r in big[big.variant.isin(["ilmi", "ilmi[tau=1]"])].itertuples():
        tag = f"{r.variant}, {r.case} ({r.status})"
        mk = "D" if r.variant == "ilmi" else "X"
        ax[0].loglog([r.n], [r.sec_per_step], mk, label=tag)
        ax[1].loglog([r.n], [r.sec], mk, label=tag)
        if r.variant == "ilmi":
            ax[1].loglog([r.n], [r.newton_sec], "v", label=f"Newton, {r.case}")
    for a in ax:
        a.set_xlabel("n (states)")
        a.set_ylabel("seconds")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    ax[0].set_title("cost of one convex step")
    ax[1].set_title("run to the stopping rule")
    fig.suptitle("ILMI (Riccati steps / SDP steps) vs Newton: random plants (median over "
                 "seeds) and the aircraft models, 2 shared cores")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--time-limit", type=float, default=300.0)
    ap.add_argument("--sdp-cap", type=int, default=60)
    ap.add_argument("--sdp-max-n", type=int, default=20)
    ap.add_argument("--crm", action="store_true", help="add the 277-state CRM (~5-15 min)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "results")
    ap.add_argument("--plot-only", action="store_true",
                    help="redraw ilmi_scaling.png from the stored ilmi_scaling.csv, run nothing")
    args = ap.parse_args()
    if args.plot_only:
        df = pd.read_csv(args.out / "ilmi_scaling.csv")
        plot(df, args.out / "ilmi_scaling.png")
        write_md(df, args, None)
        return
    warnings.filterwarnings("ignore", message="Solution may be inaccurate")
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    df = run(list(range(args.seeds)), args.time_limit, args.sdp_cap, args.sdp_max_n, args.crm)
    args.load = (load0, os.getloadavg()[0])
    df.to_csv(args.out / "ilmi_scaling.csv", index=False)
    plot(df, args.out / "ilmi_scaling.png")
    write_md(df, args, time.perf_counter() - t0)


def write_md(df: pd.DataFrame, args, total: float | None) -> None:
    """``results/ilmi_scaling.md`` from the table."""
    import cvxpy

    cols = ["case", "variant", "status", "phase1", "steps", "sec", "sec_per_step",
            "sec_to_1e-4", "rel_gap", "bound_gap", "strict_certificates", "newton_sec",
            "time_ratio"]
    md = ["# ILMI scaling vs Newton", "",
          f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores"
          + (f", 1-min load average {args.load[0]:.1f} at the start and {args.load[1]:.1f} at "
             "the end (timings are indicative, compare within a row)"
             if getattr(args, "load", None) else "") + ", "
          f"python {platform.python_version()}, cvxpy {cvxpy.__version__}, Clarabel (pinned "
          f"settings, faer). Seeds per size: {args.seeds} (1 above n = 30). SDP steps capped "
          f"at {args.sdp_cap} SDPs, run for n <= {args.sdp_max_n}. 'rel_gap' / 'bound_gap' = "
          "(J or certified bound - J_newton) / J_newton, Newton started from the ILMI "
          "phase-1 gain G1; 'time_ratio' = ILMI seconds / Newton seconds. 'sec' and "
          "'sec_per_step' (= sec / steps) include phase 1, which is an S-variable SDP for "
          "n <= 40 (most of the time at n = 20, 30) and the shift continuation or G = 0 above."
          + ("" if total is None else f" Total benchmark time {total:.0f} s."),
          "", df[cols].to_markdown(index=False, floatfmt=".3g"), "",
          "A `time_limit` row ran out of its budget (`--time-limit`) and says so: its gap is "
          "that of the last certified iterate."]
    (args.out / "ilmi_scaling.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
