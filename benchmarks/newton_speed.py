"""Newton-LQ speed, measured side by side in one run (not a timed test).

1. One Newton iteration's time divided by one real Schur decomposition of the
   same closed-loop matrix, for the eigen-coordinate path (the default where the
   eigenvectors are well conditioned) and the Schur path (target <= 2.5 at n = 100,
   m*p = 12). An iteration here is what an accepted full step costs: the new point
   (factorisation and cost solve), its gradient (covariance solve), its full Hessian
   and the Newton direction.
2. Newton against scipy BFGS with the *same* fast analytic gradient (``lmi_sof.solve``
   with ``method="bfgs"``: the cost model Newton uses, same stopping rule, same start),
   and against BFGS with a plain-scipy gradient (two ``solve_continuous_lyapunov``).
3. The same at n = 1000 (BFGS capped at a multiple of Newton's time) and COMPleib
   NN18 (n = 1006) from ``G0 = None``.

Run: ``python benchmarks/newton_speed.py`` (writes ``results/newton_speed.md``/``.csv``).
"""

from __future__ import annotations

import os

# one BLAS thread: on a shared 2-core machine multi-threaded BLAS timings of 100x100
# kernels swing by 10x with the load; the ratios are what this benchmark reports
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.linalg import schur, solve_continuous_lyapunov  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

import lmi_sof  # noqa: E402
from lmi_sof.cost import CostModel  # noqa: E402
from lmi_sof.lyapunov import EigenLyapunov  # noqa: E402


def scipy_lyapunov_cost(prob):
    """``J`` and ``∇J`` with two ``solve_continuous_lyapunov`` calls (the plain-scipy way)."""
    A, B, C = prob.A, prob.B, prob.C
    Q, N, R, X0 = (prob.meta[k] for k in ("Q", "N", "R", "X0"))
    m, p = prob.gain_shape

    def fun(g):
        G = g.reshape(m, p)
        Acl = A - B @ G @ C
        if np.max(np.linalg.eigvals(Acl).real) >= 0:
            return 1e10, np.zeros_like(g)
        W1 = Q - N @ G @ C - C.T @ G.T @ N.T + C.T @ G.T @ R @ G @ C
        P = solve_continuous_lyapunov(Acl.T, -W1)
        S = solve_continuous_lyapunov(Acl, -X0)
        E = R @ G @ C - N.T - B.T @ P
        return float(np.trace(P @ X0)), (2 * E @ S @ C.T).ravel()

    return fun


def iteration_ratio(prob, G, path: str, repeat: int) -> tuple[float, float, str]:
    """Median (one iteration) / (one Schur), interleaved so that load hits both alike."""
    model = CostModel(prob, path=path)
    Acl = prob.closed_loop_matrix(G)

    def one_iteration():
        model._cache = None
        pt = model.point(G)
        g = model.grad(pt)
        H = model.hess(pt)
        lam, V = np.linalg.eigh(H)
        return pt, -V @ ((V.T @ g) / np.abs(lam))

    t_it, t_schur = [], []
    kind = ""
    for _ in range(repeat):
        t = time.perf_counter()
        pt, _ = one_iteration()
        t_it.append(time.perf_counter() - t)
        kind = pt.lyap.kind
        t = time.perf_counter()
        schur(Acl, output="real")
        t_schur.append(time.perf_counter() - t)
    return statistics.median(t_it) / statistics.median(t_schur), statistics.median(t_schur), kind


def plain_bfgs(prob, G0, tol=1e-8, time_cap=None):
    fun = scipy_lyapunov_cost(prob)
    model = CostModel(prob)
    t0 = time.perf_counter()
    state = {"nit": 0, "ok": False}

    def cb(intermediate_result):
        state["nit"] += 1
        pt = model.point(intermediate_result.x.reshape(prob.gain_shape))
        from lmi_sof.solvers.descent.loop import stationarity

        if stationarity(model, pt) <= tol:
            state["ok"] = True
            raise StopIteration
        if time_cap is not None and time.perf_counter() - t0 > time_cap:
            raise StopIteration

    minimize(fun, G0.ravel(), jac=True, method="BFGS", callback=cb,
             options={"gtol": 1e-300, "maxiter": 5000})
    return time.perf_counter() - t0, state["nit"], state["ok"]


def run(n: int, m: int, p: int, seed: int, repeat: int, *, bfgs_cap: float | None = None,
        plain: bool = True) -> dict:
    prob = lmi_sof.models.random_problem(n, m, p, seed=seed, name=f"rand-n{n}")
    G0 = prob.meta["G_stab"]
    t0, c0 = time.perf_counter(), time.process_time()
    res = lmi_sof.solve(prob, "newton", G0=G0)
    t_newton, cpu_newton = time.perf_counter() - t0, time.process_time() - c0
    r_eig, t_schur, kind = iteration_ratio(prob, res.G, "auto", repeat)
    kappa = EigenLyapunov(prob.closed_loop_matrix(res.G)).cond
    r_schur, _, _ = iteration_ratio(prob, res.G, "schur", max(3, repeat // 3))
    limit = None if bfgs_cap is None else bfgs_cap * t_newton
    t0, c0 = time.perf_counter(), time.process_time()
    bf = lmi_sof.solve(prob, "bfgs", G0=G0, time_limit=limit)
    t_bfgs, cpu_bfgs = time.perf_counter() - t0, time.process_time() - c0
    row = {"case": f"random n={n}", "n": n, "mp": m * p, "seed": seed,
           "path": kind, "kappa_V": kappa, "newton_iterations": res.nit,
           "newton_status": str(res.status), "t_newton_s": t_newton,
           "t_newton_cpu_s": cpu_newton, "t_schur_s": t_schur,
           "iteration_over_schur": r_eig, "iteration_over_schur_schur_path": r_schur,
           "bfgs_iterations": bf.nit, "bfgs_status": str(bf.status), "t_bfgs_s": t_bfgs,
           "bfgs_over_newton": t_bfgs / t_newton, "t_bfgs_cpu_s": cpu_bfgs,
           "bfgs_over_newton_cpu": cpu_bfgs / cpu_newton,
           "rel_J_difference": abs(bf.J - res.J) / res.J}
    if plain:
        t_plain, nit_plain, ok = plain_bfgs(prob, G0, time_cap=limit)
        row.update(plain_bfgs_s=t_plain, plain_bfgs_over_newton=t_plain / t_newton,
                   plain_bfgs_converged=ok)
    return row


def nn18_row() -> dict:
    prob = lmi_sof.models.compleib("NN18")
    t0, c0 = time.perf_counter(), time.process_time()
    res = lmi_sof.solve(prob, "newton")
    t, cpu = time.perf_counter() - t0, time.process_time() - c0
    model = CostModel(prob)
    kind = model.point(res.G).lyap.kind
    return {"case": "COMPleib NN18 (G0=None)", "n": prob.n, "mp": prob.m * prob.p, "seed": 0,
            "path": kind, "newton_iterations": res.nit, "newton_status": str(res.status),
            "t_newton_s": t, "t_newton_cpu_s": cpu, "newton_J": res.J}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100, help="state dimension (default 100)")
    ap.add_argument("--m", type=int, default=3, help="controls (default 3)")
    ap.add_argument("--p", type=int, default=4, help="measurements (default 4; m*p = 12)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="plant seeds")
    ap.add_argument("--repeat", type=int, default=15, help="repetitions per timing")
    ap.add_argument("--large", type=int, default=1000, help="size of the large row (0: skip)")
    ap.add_argument("--no-nn18", action="store_true", help="skip the NN18 row")
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    args = ap.parse_args(argv)
    rows = [run(args.n, args.m, args.p, s, args.repeat) for s in args.seeds]
    if args.large:
        rows.append(run(args.large, args.m, args.p, 0, 3, bfgs_cap=3.0, plain=False))
    if not args.no_nn18:
        rows.append(nn18_row())
    df = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    df.to_csv(args.out / "newton_speed.csv", index=False)
    cols = ["case", "n", "mp", "seed", "path", "kappa_V", "newton_iterations", "t_newton_s",
            "t_newton_cpu_s", "t_schur_s",
            "iteration_over_schur", "iteration_over_schur_schur_path", "bfgs_iterations",
            "bfgs_status", "t_bfgs_s", "bfgs_over_newton", "bfgs_over_newton_cpu",
            "plain_bfgs_over_newton",
            "rel_J_difference"]
    small = df[df.n == args.n]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    text = ["# Newton-LQ speed (benchmarks/newton_speed.py)", "",
            f"Random LQ plants (Q = R = X0 = I), m·p = {args.m * args.p}, same stabilising "
            "start for every method, common stopping rule sqrt(g'M^-1 g / J) ≤ 1e-8; one BLAS "
            "thread. **The machine is shared (2 cores, several other jobs; load average "
            f"{load:.1f} at the end of this run)**: absolute times move by 2x between runs, the "
            "side-by-side ratios much less.", "",
            df[[c for c in cols if c in df.columns]].to_markdown(index=False, floatfmt=".4g"),
            "",
            f"- median (one Newton iteration) / (one {args.n}×{args.n} Schur), eigen path: "
            f"**{small.iteration_over_schur.median():.2f}** (target ≤ 2.5); Schur path: "
            f"{small.iteration_over_schur_schur_path.median():.2f}",
            f"- median (scipy BFGS with the same analytic gradient) / (Newton), CPU time "
            f"(one BLAS thread, so CPU time is the work done; wall time is what the other jobs "
            f"left us): **{small.bfgs_over_newton_cpu.median():.1f}×** (target ≥ 3); wall "
            f"time {small.bfgs_over_newton.median():.1f}×; BFGS with a plain "
            f"`solve_continuous_lyapunov` gradient: {small.plain_bfgs_over_newton.median():.1f}×",
            ""]
    if args.large:
        big = df[df.n == args.large].iloc[0]
        text.append(f"- n = {args.large}: Newton {big.t_newton_s:.1f} s wall, "
                    f"{big.t_newton_cpu_s:.1f} s CPU in "
                    f"{big.newton_iterations} iterations ({big.iteration_over_schur:.2f} Schur "
                    f"per iteration on the {big.path} path: κ(V) = {big.kappa_V:.3g} against "
                    "the eigen path's limit 1e3); BFGS (same gradient, capped at 3x Newton's time) "
                    f"{big.bfgs_status} after {big.bfgs_iterations} iterations")
    if not args.no_nn18:
        nn = df[df.case.str.startswith("COMPleib")].iloc[0]
        text.append(f"- COMPleib NN18 (n = 1006) from G0 = None: {nn.t_newton_s:.1f} s wall, "
                    f"{nn.t_newton_cpu_s:.1f} s CPU, "
                    f"{nn.newton_status}, J = {nn.newton_J:.10g} (target < 60 s)")
    text.append("")
    (args.out / "newton_speed.md").write_text("\n".join(text))
    print("\n".join(text))


if __name__ == "__main__":
    main()
