"""Newton-LQ speed on the models that matter, beside every baseline from the same starts.

Measured side by side in one process, CPU time (``time.process_time``), one BLAS thread
(not a timed test):

1. **Schur forms per iteration**: the CPU time of a local Newton run divided by its
   iterations and by the CPU time of one ``scipy.linalg.schur`` of the final closed-loop
   matrix (median of 7, measured in the same run). ``kernel`` is what one accepted full
   step costs at the solution (new point, gradient, Hessian, step), the floor of an
   iteration.
2. **Local runs from the common starts**: Newton, ``trust-exact`` (scipy, Newton's own
   Hessian), ``bfgs`` (scipy, the same analytic gradient), ``anderson-moore`` and
   ``levine-athans`` from ``comparisons.starts.make_start(prob, case, s, 0).G0``,
   ``s = 1..3``, on the regional aircraft (115 states) and the CRM (277 states); random
   LQ plants (``n = 100``, ``m*p = 12``; one at ``n = 1000``) from their known
   stabilising gain; COMPleib NN18 (``n = 1006``) from ``G0 = None`` (Newton's search).
3. **Where the time goes**: one Newton run per case with CPU timers on the factorisation,
   the cost solve, gradient, Hessian, stopping test, step, certification and the frame's
   result check (exclusive times), in Schur forms per iteration. ``--profile-only`` runs
   just this (also on older code: targets that do not exist there are skipped).

Run: ``python benchmarks/newton_speed.py`` (writes ``results/newton_speed.md``/``.csv``,
``_profile.csv``, ``_meta.json`` and records their code version in ``results/provenance.json``);
``--quick`` skips the n = 1000 plant and NN18 and uses one start per model (not recorded, nor
``--profile-only`` and ``--no-profile``).
"""

from __future__ import annotations

import os

# one BLAS thread: on a shared 2-core machine multi-threaded BLAS timings of 100x100
# kernels swing by 10x with the load; the ratios are what this benchmark reports
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import shlex  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

# the repository's own lmi_sof and comparisons (what the recorded code version hashes), not an
# installed copy: ``python benchmarks/newton_speed.py`` puts only benchmarks/ on sys.path
ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.linalg import schur  # noqa: E402

import lmi_sof  # noqa: E402
from comparisons.provenance import record_outputs  # noqa: E402
from comparisons.starts import make_start  # noqa: E402
from lmi_sof.cost import CostModel  # noqa: E402

#: What the outputs depend on (their recorded code version, ``comparisons check-results``).
CODE = ("lmi_sof", "benchmarks/newton_speed.py", "comparisons/starts.py")
#: The profile of earlier code that ``newton_speed.md`` shows beside the current one when the
#: output folder holds it: an input of the report (no script writes it; it was made by
#: ``--profile-only`` on ``git archive`` of that code), so the report's code version includes it.
#: the profile measured on the code before issue 17 (commit 411da1a; an input, not an output)
PROFILE_BEFORE = Path(__file__).resolve().parent / "data" / "newton_speed_profile_before.csv"

BASELINES = ("trust-exact", "bfgs", "anderson-moore", "levine-athans")
#: CPU seconds per baseline run (a run that needs more ends with status time_limit)
BASELINE_CAP = 120.0

# profile categories: (label, module or class, attribute), timed exclusively (time in a
# nested category is that category's); every name is looked up where it is called from
PROFILE_TARGETS = (
    ("factorisation of A_cl", "lmi_sof.cost", "closed_loop_factorization"),
    ("cost solve (J)", "lmi_sof.cost", "_cost_solve"),
    ("accuracy test (J trusted)", "lmi_sof.cost", "assess"),
    ("gradient", "lmi_sof.cost:CostModel", "grad"),
    ("Hessian", "lmi_sof.cost:CostModel", "hess"),
    ("stopping test (metric)", "lmi_sof.solvers.descent.loop", "stationarity"),
    ("stopping test (metric)", "lmi_sof.solvers.descent.loop", "metric"),
    ("step (trust region / line search)", "lmi_sof.solvers.descent.trust_region:Subproblem",
     "__init__"),
    ("step (trust region / line search)", "lmi_sof.solvers.descent.trust_region:Subproblem",
     "step"),
    ("step (trust region / line search)", "lmi_sof.solvers.descent.trust_region:Subproblem",
     "radius_for_decrease"),
    ("certification (Hessian PD)", "lmi_sof.solvers.descent.search", "certify_local_minimum"),
    ("result check (frame: J again, margin)", "lmi_sof.solvers.frame:RunFrame", "finish"),
)


def _cpu(fn):
    c0 = time.process_time()
    out = fn()
    return out, time.process_time() - c0


def schur_time(A: np.ndarray, repeat: int = 7) -> float:
    """Median CPU time of one real Schur decomposition of ``A``."""
    ts = []
    for _ in range(repeat):
        ts.append(_cpu(lambda: schur(A, output="real"))[1])
    return statistics.median(ts)


def kernel_ratio(prob, G, t_schur: float, repeat: int = 7) -> tuple[float, str]:
    """(one accepted full step at ``G``) / (one Schur): point, gradient, Hessian, step."""
    model = CostModel(prob)
    model.point(G)  # the kind hint a run would have

    def step():
        model._cache = None
        pt = model.point(G)
        g = model.grad(pt)
        lam, V = np.linalg.eigh(model.hess(pt))
        return pt, -V @ ((V.T @ g) / np.abs(lam))

    ts = []
    kind = ""
    for _ in range(repeat):
        (pt, _), t = _cpu(step)
        ts.append(t)
        kind = pt.lyap.kind
    return statistics.median(ts) / t_schur, kind


def run_method(prob, method: str, G0, cap: float | None):
    opts = {} if cap is None else {"time_limit": cap}
    res, t = _cpu(lambda: lmi_sof.solve(prob, method, G0=G0, **opts))
    return res, t


def case_rows(label: str, prob, starts: list[tuple[str, np.ndarray]], methods) -> list[dict]:
    rows = []
    for start, G0 in starts:
        res, t_newton = run_method(prob, "newton", G0, None)
        G = res.G if res.G is not None else G0
        A = prob.closed_loop_matrix(G)
        t_schur = schur_time(A)
        kern, kind = kernel_ratio(prob, G, t_schur)
        base = {"case": label, "n": prob.n, "mp": prob.n_free, "start": start,
                "t_schur_s": t_schur}
        rows.append({**base, "method": "newton", "status": str(res.status), "nit": res.nit,
                     "nfev": res.nfev, "J": res.J, "cpu_s": t_newton, "kind": kind,
                     "schur_per_iteration": t_newton / max(res.nit, 1) / t_schur,
                     "kernel_schur": kern})
        for m in methods:
            r, t = run_method(prob, m, G0, BASELINE_CAP)
            rows.append({**base, "method": m, "status": str(r.status), "nit": r.nit,
                         "nfev": r.nfev, "J": r.J, "cpu_s": t})
        print(f"  {label} {start}: newton {res.nit} it {t_newton:.2f} s "
              f"({rows[-1 - len(methods)]['schur_per_iteration']:.2f} Schur/it)", flush=True)
    return rows


def profile_newton(prob, G0) -> tuple[dict, int, float]:
    """CPU time of one Newton run split by what it was spent on (fractions), iterations, total.

    Wraps the functions of ``PROFILE_TARGETS`` that exist in the code being measured with
    CPU timers (exclusive: a nested target's time is its own); the rest is "other".
    """
    import importlib

    acc: dict = {}
    stack: list = []
    patched = []

    def wrap(label, fn):
        def timed(*a, **k):
            c0 = time.process_time()
            stack.append(0.0)
            try:
                return fn(*a, **k)
            finally:
                el = time.process_time() - c0
                child = stack.pop()
                acc[label] = acc.get(label, 0.0) + el - child
                if stack:
                    stack[-1] += el
        return timed

    for label, where, name in PROFILE_TARGETS:
        mod_name, _, cls_name = where.partition(":")
        try:
            owner = importlib.import_module(mod_name)
        except ImportError:
            continue
        if cls_name:
            owner = getattr(owner, cls_name, None)
        if owner is None or not hasattr(owner, name):
            continue
        orig = getattr(owner, name)
        patched.append((owner, name, orig))
        setattr(owner, name, wrap(label, orig))
    try:
        res, total = _cpu(lambda: lmi_sof.solve(prob, "newton", G0=G0))
    finally:
        for owner, name, orig in reversed(patched):
            setattr(owner, name, orig)
    groups = {label: 0.0 for label, _, _ in PROFILE_TARGETS}
    groups.update(acc)
    groups["other (Python, setup)"] = max(total - sum(acc.values()), 0.0)
    return {g: v / total for g, v in groups.items()}, res.nit, total


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=5).stdout
        for line in out.splitlines():
            if line.startswith("Model name"):
                cpu = line.split(":", 1)[1].strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=5).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    """Per case: Newton's median Schur forms per iteration, iterations and time ratios."""
    out = []
    for case, d in df.groupby("case", sort=False):
        nw = d[d.method == "newton"].set_index("start")
        row = {"case": case, "n": int(d.n.iloc[0]), "k": int(d.mp.iloc[0]),
               "starts": len(nw), "newton_schur_per_it": nw.schur_per_iteration.median(),
               "newton_kernel_schur": nw.kernel_schur.median(),
               "newton_nit": nw.nit.median(), "newton_cpu_s": nw.cpu_s.median()}
        for m in BASELINES:
            dm = d[d.method == m].set_index("start")
            if dm.empty:
                continue
            row[f"{m}_cpu_ratio"] = dm.cpu_s.median() / nw.cpu_s.median()
            row[f"{m}_nit"] = dm.nit.median()
            if m == "trust-exact":
                common = dm.index.intersection(nw.index)
                row["fewer_it_than_trust-exact_every_start"] = bool(
                    np.all(nw.nit[common] < dm.nit[common]))
        out.append(row)
    return pd.DataFrame(out)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one start per model, no n = 1000, "
                    "no NN18")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2],
                    help="random n = 100 plant seeds")
    ap.add_argument("--large", type=int, default=1000, help="size of the large random plant "
                    "(0: skip)")
    ap.add_argument("--no-nn18", action="store_true", help="skip COMPleib NN18")
    ap.add_argument("--no-profile", action="store_true", help="skip the profile table")
    ap.add_argument("--profile-only", action="store_true", help="only the profile table")
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    ap.add_argument("--render", action="store_true", help="only re-render the report from "
                    "the CSV files in --out")
    args = ap.parse_args(argv)
    command = shlex.join(["python", "benchmarks/newton_speed.py",
                          *(sys.argv[1:] if argv is None else argv)])
    if args.render:     # not recorded: the report of CSV files computed earlier
        print(render(args.out))
        return
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    starts = [1] if args.quick else [1, 2, 3]
    rows: list[dict] = []
    profiles: list[dict] = []
    cases = []
    for s in args.seeds[:1] if args.quick else args.seeds:
        p = lmi_sof.models.random_problem(100, 3, 4, seed=s, name=f"rand-n100-s{s}")
        cases.append(("random n=100", p, [(f"seed {s}", p.meta["G_stab"])]))
    if args.large and not args.quick:
        p = lmi_sof.models.random_problem(args.large, 3, 4, seed=0, name="rand-large")
        cases.append((f"random n={args.large}", p, [("seed 0", p.meta["G_stab"])]))
    for name, make in (("aircraft", lambda: lmi_sof.models.aircraft().sof_problem()),
                       ("crm", lmi_sof.models.crm)):
        p = make()
        cases.append((name, p, [(f"s={s}", make_start(p, name, s, 0).G0) for s in starts]))
    seen_profile = set()
    for label, prob, sts in cases:
        print(f"{label} (n = {prob.n})", flush=True)
        methods = BASELINES
        if args.profile_only:
            res, t_n = run_method(prob, "newton", sts[0][1], None)
            t_s = schur_time(prob.closed_loop_matrix(res.G))
            rows.append({"case": label, "n": prob.n, "mp": prob.n_free, "start": sts[0][0],
                         "t_schur_s": t_s, "method": "newton", "status": str(res.status),
                         "nit": res.nit, "nfev": res.nfev, "J": res.J, "cpu_s": t_n,
                         "schur_per_iteration": t_n / max(res.nit, 1) / t_s,
                         "kernel_schur": np.nan})
        else:
            rows += case_rows(label, prob, sts, methods)
        if not args.no_profile and label not in seen_profile:
            seen_profile.add(label)
            frac, nit, total = profile_newton(prob, sts[0][1])
            nw = [r for r in rows if r["case"] == label and r["method"] == "newton"]
            spi = nw[0]["schur_per_iteration"]
            profiles.append({"case": label, "start": sts[0][0], "nit": nit,
                             "schur_per_iteration": spi,
                             **{g: f * spi for g, f in frac.items()}})
    if not args.no_nn18 and not args.quick and not args.profile_only:
        prob = lmi_sof.models.compleib("NN18")
        res, t = run_method(prob, "newton", None, None)
        A = prob.closed_loop_matrix(res.G)
        t_schur = schur_time(A, repeat=3)
        rows.append({"case": "COMPleib NN18 (G0=None, search)", "n": prob.n, "mp": prob.n_free,
                     "start": "G0=None", "t_schur_s": t_schur, "method": "newton",
                     "status": str(res.status), "nit": res.nit, "nfev": res.nfev, "J": res.J,
                     "cpu_s": t, "kind": CostModel(prob).point(res.G).lyap.kind,
                     "schur_per_iteration": t / max(res.nit, 1) / t_schur})
        print(f"NN18: {res.status} {res.nit} it {t:.2f} s CPU", flush=True)
    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    args.out.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(args.out / "newton_speed.csv", index=False)
    if profiles:
        pd.DataFrame(profiles).to_csv(args.out / "newton_speed_profile.csv", index=False)
    meta = {"commit": _commit(), "machine": _machine(), "load_start": load0, "load_end": load1}
    (args.out / "newton_speed_meta.json").write_text(json.dumps(meta, indent=1))
    print(render(args.out))
    # recorded only for a complete run: --quick and --profile-only write partial tables into
    # the same folder, and a --no-profile report shows an older profile file (or none)
    if not (args.quick or args.profile_only or args.no_profile):
        record_outputs([args.out / f for f in ("newton_speed.csv", "newton_speed_profile.csv",
                                               "newton_speed_meta.json")],
                       code=CODE, command=command)
        before = PROFILE_BEFORE
        record_outputs([args.out / "newton_speed.md"],
                       code=CODE + ((before.relative_to(ROOT).as_posix(),)
                                    if before.is_relative_to(ROOT) else ()),
                       command=command)


def render(out: Path) -> str:
    """``newton_speed.md`` from the CSV and meta files of a run (``--render`` re-renders)."""
    df = pd.read_csv(out / "newton_speed.csv")
    meta = json.loads((out / "newton_speed_meta.json").read_text())
    summ = summarise(df[~df.case.str.startswith("COMPleib")])
    pfile = out / "newton_speed_profile.csv"
    prof = pd.read_csv(pfile) if pfile.exists() else pd.DataFrame()
    bfile = PROFILE_BEFORE
    before = pd.read_csv(bfile) if bfile.exists() else pd.DataFrame()
    cols = ["case", "start", "method", "status", "nit", "nfev", "J", "cpu_s",
            "schur_per_iteration", "kernel_schur", "kind"]
    text = [
        "# Newton-LQ speed (benchmarks/newton_speed.py)", "",
        f"Code {meta['commit']}; machine: {meta['machine']}; one BLAS thread; CPU time "
        f"(`time.process_time`). Load average {meta['load_start']:.1f} at the start, "
        f"{meta['load_end']:.1f} at the end (the machine is shared: absolute times move with "
        "the load, the side-by-side ratios much less).", "",
        "Same start for every method of a row group (`comparisons.starts.make_start(prob, "
        "case, s, 0).G0` on the aircraft and the CRM, the plant's known stabilising gain on "
        "the random plants); local runs, not searches. Stopping rule sqrt(g'M^-1 g / J) <= "
        "tol (Newton 1e-8, baselines 1e-7); baseline runs get a time limit of "
        f"{BASELINE_CAP:g} s (the run frame's clock).", "",
        "## Summary (median over the starts)", "",
        summ.to_markdown(index=False, floatfmt=".3g"), "",
        "`newton_schur_per_it`: CPU time of the Newton run (everything `lmi_sof.solve` does, "
        "setup and the frame's final check included) / iterations / one Schur form of the "
        "final closed loop; `newton_kernel_schur`: one accepted full step at the solution "
        "(new point, gradient, Hessian, step); `<method>_cpu_ratio`: that method's median "
        "CPU time / Newton's.", "",
    ]
    if not prof.empty:
        text += ["## Where a Newton iteration's time goes", "",
                 "Schur forms per iteration: one run's CPU time split by exclusive CPU timers "
                 "on the named functions, scaled to the measured total of the timed run.", "",
                 prof.to_markdown(index=False, floatfmt=".2f"), ""]
    if not before.empty:
        code = before["code"].iloc[0] if "code" in before else "earlier code"
        text += [f"Before (code {code}, `--profile-only` of this benchmark run on `git archive "
                 f"{code}`, load 8-13; there the cost solve runs inside the point evaluation "
                 "and is counted under other):", "",
                 before.drop(columns=["code"], errors="ignore").to_markdown(
                     index=False, floatfmt=".2f"), ""]
    nn = df[df.case.str.startswith("COMPleib")]
    if not nn.empty:
        r = nn.iloc[0]
        text += [f"COMPleib NN18 (n = {r.n}) from G0 = None (the search): {r.status}, "
                 f"{r.nit} Newton iterations, **{r.cpu_s:.2f} s CPU**, J = {r.J:.10g}, "
                 f"{r.schur_per_iteration:.2f} Schur forms per Newton iteration "
                 "(the search's stabilisation included).", ""]
    text += ["## Every run", "", df[[c for c in cols if c in df.columns]].to_markdown(
        index=False, floatfmt=".4g"), ""]
    md = "\n".join(text)
    (out / "newton_speed.md").write_text(md)
    return md


if __name__ == "__main__":
    main()
