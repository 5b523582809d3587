"""ILMI cost versus plant size and on the headline models, beside Newton (one process, CPU s).

For HE1, random SOF-stabilisable plants (``lmi_sof.models.random_problem``, n = 5 ... 127),
the regional aircraft (``sof_problem``, 115 states; ``gla_problem``, 123) and the CRM (277)
this runs, side by side in one process, with CPU seconds (``time.process_time``, one BLAS
thread):

* ``"ilmi"``: the default -- the state-feedback start (the S-variable SDP from ``K_lqr`` up to
  40 states, the projected LQR gain above), inexact Riccati-eliminated convex steps with the
  automatic splitting and Anderson-extrapolated linearisation points;
* ``"ilmi[start=zero]"``: the same from ``G = 0`` (or the shift continuation when unstable);
* on HE1 also the plain scheme (``accelerate=False``) and the classical splitting
  (``tau=1``), and ``step="sdp"`` (SDP steps, capped) where affordable;
* Newton from ``G0=None`` (its search), the reference ``J`` and the time ratio's denominator;

and records for each: status, phase 1, convex steps, CPU seconds, the ratio to Newton's,
the gap of ``J`` and of the certified bound to Newton's ``J``, whether the returned
certificate passes the rigorous test (:mod:`lmi_sof.verify`) and how many accepted iterates
were proved. Writes ``results/ilmi_scaling.csv``, ``.png`` and ``.md`` and records their code
version (``results/provenance.json``); ``--nn18`` adds COMPleib NN18 (n = 1006, long). Run:
``python benchmarks/ilmi_scaling.py`` (about 5-10 min on 2 cores); ``--plot-only`` redraws
from the stored CSV (not recorded).
"""

from __future__ import annotations

import argparse
import os
import platform
import shlex
import sys
import time
import warnings
from pathlib import Path

# the repository's own lmi_sof and comparisons (what the recorded code version hashes), not an
# installed copy: ``python benchmarks/ilmi_scaling.py`` puts only benchmarks/ on sys.path
ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import lmi_sof  # noqa: E402
from comparisons.provenance import record_outputs  # noqa: E402

#: What the outputs depend on (their recorded code version, ``comparisons check-results``).
CODE = ("lmi_sof", "benchmarks/ilmi_scaling.py")

SIZES = [(5, 1, 2), (10, 1, 2), (20, 2, 4), (30, 3, 6), (60, 3, 6), (127, 2, 6)]
TARGET = 1e-4


def time_to_target(history: pd.DataFrame, J_ref: float, target: float = TARGET) -> float:
    """First history time at which the best certified J is within ``target`` of ``J_ref``."""
    J = pd.to_numeric(history["J"], errors="coerce").to_numpy()
    ok = J <= J_ref * (1.0 + target)
    return float(history["time"].to_numpy()[ok][0]) if ok.any() else np.nan


def _timed(prob, method, **opts):
    t0 = time.process_time()
    res = lmi_sof.solve(prob, method, **opts)
    return res, time.process_time() - t0


def _row(label, case, n, res, sec, newton, newton_sec):
    J_ref = newton.J
    proof = res.info.get("certificate_proof") or {}
    counts = res.info.get("certificates") or {}
    return {
        "case": case, "n": n, "variant": label, "status": str(res.status),
        "phase1": res.info.get("phase1"), "steps": res.nit, "nsdp": res.nsdp,
        # Anderson extrapolations worse than the certified bound: no convex step for them
        "screened": (res.info.get("steps") or {}).get("screened", 0),
        "cpu_s": sec, "sec_per_step": sec / max(int(res.nit), 1),
        "sec_to_1e-4": time_to_target(res.history, J_ref),
        "J": res.J, "bound": res.get("bound", np.nan), "J_newton": J_ref,
        "rel_gap": (res.J - J_ref) / J_ref,
        "bound_gap": (res.get("bound", np.nan) - J_ref) / J_ref,
        "proved": bool(proof.get("proved", False)),
        "proved_iterates": f"{counts.get('proved', 0)}/{counts.get('accepted', 0)}",
        "newton_cpu_s": newton_sec, "time_ratio": sec / max(newton_sec, 1e-9),
        "load": os.getloadavg()[0],
    }


def run_case(case: str, prob, *, time_limit: float, sdp_cap: int, sdp_max_n: int,
             extra: bool = False) -> list[dict]:
    newton, t_newton = _timed(prob, "newton", time_limit=time_limit)
    variants = {"ilmi": {}, "ilmi[start=zero]": {"start": "zero"}}
    if extra:
        variants.update({"ilmi[accelerate=False]": {"accelerate": False, "max_steps": 20000},
                         "ilmi[tau=1]": {"tau": 1.0, "max_steps": 20000},
                         "ilmi[tau=1,accelerate=False]": {"tau": 1.0, "accelerate": False,
                                                          "max_steps": 20000}})
    rows = []
    for label, opts in variants.items():
        res, sec = _timed(prob, "ilmi", time_limit=time_limit, **opts)
        rows.append(_row(label, case, prob.n, res, sec, newton, t_newton))
    if prob.n <= sdp_max_n:
        res, sec = _timed(prob, "ilmi", step="sdp", max_sdp=sdp_cap, time_limit=time_limit)
        rows.append(_row("ilmi[step=sdp]", case, prob.n, res, sec, newton, t_newton))
    for r in rows:
        print({k: r[k] for k in ("case", "variant", "status", "steps", "cpu_s", "rel_gap",
                                 "proved", "newton_cpu_s", "time_ratio")}, flush=True)
    return rows


def run(seeds: list[int], time_limit: float, sdp_cap: int, sdp_max_n: int, nn18: bool
        ) -> pd.DataFrame:
    rows = []
    for setting in ("lq", "h2"):
        rows += run_case(f"HE1-{setting}", lmi_sof.models.helicopter(setting),
                         time_limit=time_limit, sdp_cap=sdp_cap, sdp_max_n=sdp_max_n,
                         extra=True)
    for name in ("AC7", "DLR1"):
        rows += run_case(name, lmi_sof.models.compleib(name), time_limit=time_limit,
                         sdp_cap=sdp_cap, sdp_max_n=0)
    for n, m, p in SIZES:
        for seed in seeds[: 1 if n > 30 else None]:
            prob = lmi_sof.models.random_problem(n, m, p, seed=seed)
            rows += run_case(f"rand n={n} s{seed}", prob, time_limit=time_limit,
                             sdp_cap=sdp_cap, sdp_max_n=sdp_max_n)
    ac = lmi_sof.models.aircraft()
    rows += run_case("aircraft", ac.sof_problem(), time_limit=time_limit, sdp_cap=sdp_cap,
                     sdp_max_n=sdp_max_n)
    rows += run_case("aircraft-gla", ac.gla_problem(), time_limit=time_limit,
                     sdp_cap=sdp_cap, sdp_max_n=sdp_max_n)
    rows += run_case("crm", lmi_sof.models.crm(), time_limit=2 * time_limit,
                     sdp_cap=sdp_cap, sdp_max_n=sdp_max_n)
    if nn18:
        rows += run_case("NN18", lmi_sof.models.compleib("NN18"), time_limit=6 * time_limit,
                         sdp_cap=sdp_cap, sdp_max_n=0)
    return pd.DataFrame(rows)


def plot(df: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    rand = df[df.case.str.startswith("rand")]
    for label, mk in (("ilmi", "o-"), ("ilmi[start=zero]", "x:"), ("ilmi[step=sdp]", "s--")):
        d = rand[rand.variant == label].groupby("n").median(numeric_only=True)
        if len(d):
            ax[0].loglog(d.index, d["sec_per_step"], mk, label=f"{label}: s per convex step")
            ax[1].loglog(d.index, d["cpu_s"], mk, label=f"{label}: total CPU s")
    d = rand[rand.variant == "ilmi"].groupby("n").median(numeric_only=True)
    ax[1].loglog(d.index, d["newton_cpu_s"], "^-", label="Newton (G0=None): total CPU s")
    big = df[df.case.isin(["aircraft", "aircraft-gla", "crm", "NN18"])]
    for r in big[big.variant.isin(["ilmi", "ilmi[start=zero]"])].itertuples():
        tag = f"{r.variant}, {r.case} ({r.status})"
        mk = "D" if r.variant == "ilmi" else "X"
        ax[0].loglog([r.n], [r.sec_per_step], mk, label=tag)
        ax[1].loglog([r.n], [r.cpu_s], mk, label=tag)
        if r.variant == "ilmi":
            ax[1].loglog([r.n], [r.newton_cpu_s], "v", label=f"Newton, {r.case}")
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
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--time-limit", type=float, default=300.0, help="CPU s per run (CRM x2)")
    ap.add_argument("--sdp-cap", type=int, default=60)
    ap.add_argument("--sdp-max-n", type=int, default=10)
    ap.add_argument("--nn18", action="store_true", help="add COMPleib NN18 (n = 1006, long)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "results")
    ap.add_argument("--plot-only", action="store_true",
                    help="redraw ilmi_scaling.png from the stored ilmi_scaling.csv, run nothing")
    args = ap.parse_args()
    if args.plot_only:      # not recorded: redrawn from a table computed earlier
        df = pd.read_csv(args.out / "ilmi_scaling.csv")
        plot(df, args.out / "ilmi_scaling.png")
        write_md(df, args, None)
        return
    warnings.filterwarnings("ignore", message="Solution may be inaccurate")
    lmi_sof.set_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.process_time()
    load0 = os.getloadavg()[0]
    df = run(list(range(args.seeds)), args.time_limit, args.sdp_cap, args.sdp_max_n, args.nn18)
    args.load = (load0, os.getloadavg()[0])
    df.to_csv(args.out / "ilmi_scaling.csv", index=False)
    plot(df, args.out / "ilmi_scaling.png")
    write_md(df, args, time.process_time() - t0)
    record_outputs([args.out / f"ilmi_scaling.{ext}" for ext in ("csv", "png", "md")], code=CODE,
                   command=shlex.join(["python", "benchmarks/ilmi_scaling.py", *sys.argv[1:]]))


def write_md(df: pd.DataFrame, args, total: float | None) -> None:
    """``results/ilmi_scaling.md`` from the table."""
    import cvxpy

    cols = ["case", "variant", "status", "phase1", "steps", "screened", "cpu_s", "newton_cpu_s",
            "time_ratio", "rel_gap", "bound_gap", "proved", "proved_iterates", "load"]
    head = df[df.case.isin(["aircraft", "aircraft-gla", "crm", "NN18"])
              & df.variant.isin(["ilmi", "ilmi[start=zero]"])]
    md = ["# ILMI vs Newton: the headline models and the scaling", "",
          f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores"
          + (f", 1-min load average {args.load[0]:.1f} at the start and {args.load[1]:.1f} at "
             "the end (column 'load': at the end of each row; CPU seconds, one BLAS thread, "
             "every row's ILMI and Newton runs side by side in one process)"
             if getattr(args, "load", None) else "") + ", "
          f"python {platform.python_version()}, cvxpy {cvxpy.__version__}. 'rel_gap' / "
          "'bound_gap' = (J or certified bound - J_newton) / J_newton, Newton from G0=None "
          "(its search); 'time_ratio' = ILMI CPU s / Newton CPU s; 'proved': the returned "
          "certificate passes the rigorous test (lmi_sof.verify); 'proved_iterates': accepted "
          "iterates with a proof / accepted (every iterate is tested up to 60 states); "
          "'screened': Anderson extrapolations whose cost was above the certified bound, "
          "given no convex step."
          + ("" if total is None else f" Total benchmark CPU time {total:.0f} s."), "",
          "## State-feedback start vs G = 0 on the headline models", "",
          head[cols].to_markdown(index=False, floatfmt=".3g"), "",
          "## Every case", "",
          df[cols].to_markdown(index=False, floatfmt=".3g"), "",
          "A `time_limit` row ran out of its budget (`--time-limit`, CPU s) and says so: its "
          "gap is that of the last certified iterate."]
    (args.out / "ilmi_scaling.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
