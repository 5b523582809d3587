"""Newton-LQ speed, measured side by side in one run (not a timed test).

1. One Newton iteration's time divided by one real Schur decomposition of the
   same 100x100 closed-loop matrix (target <= 8: one Schur plus 2 + m*p
   triangular solves).
2. Newton against scipy BFGS with the exact gradient computed with scipy's own
   ``solve_continuous_lyapunov`` (a fresh factorisation per solve), both to the
   same accuracy ``||grad J|| <= 1e-8 max(1, J)`` from the same start.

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
from lmi_sof.lyapunov import SchurLyapunov  # noqa: E402


def _median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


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


def run(n: int, m: int, p: int, seed: int, repeat: int) -> dict:
    prob = lmi_sof.models.random_problem(n, m, p, seed=seed, name=f"rand-n{n}")
    G0 = prob.meta["G_stab"]
    res = lmi_sof.solve(prob, "newton", G0=G0)
    main = res.history[res.history.phase == "main"]
    per_iter = np.diff(main.time.to_numpy())
    # time one full iteration's work at the optimum region with the pieces Newton uses
    model = CostModel(prob)

    def one_iteration():
        # what an iteration with an accepted full step costs: the new point (one Schur,
        # the P and S solves), its gradient and full Hessian (k triangular solves) and
        # the Newton direction; the accepted trial is the next iteration's point
        model._cache = None
        pt = model.point(res.G)
        g = model.grad(pt)
        H = model.hess(pt)
        lam, V = np.linalg.eigh(H)
        return -V @ ((V.T @ g) / np.abs(lam))

    Acl = prob.closed_loop_matrix(res.G)
    lyap = SchurLyapunov(Acl)
    rhs = np.eye(n)
    # interleave the timings so that load from elsewhere hits both alike
    t_iter, t_schur, t_trsyl = [], [], []
    for _ in range(repeat):
        t_iter.append(_median_time(one_iteration, 1))
        t_schur.append(_median_time(lambda: schur(Acl, output="real"), 1))
        t_trsyl.append(_median_time(lambda: lyap.solve_observability_schur(rhs), 1))
    t_iter, t_schur, t_trsyl = (statistics.median(t) for t in (t_iter, t_schur, t_trsyl))

    fun = scipy_lyapunov_cost(prob)
    tol = 1e-8
    t0 = time.perf_counter()
    state = {"nit": 0, "J": np.nan, "ok": False}

    def cb(intermediate_result):
        J, g = fun(intermediate_result.x)
        state.update(nit=state["nit"] + 1, J=J)
        if np.linalg.norm(g) <= tol * max(1.0, J):
            state["ok"] = True
            raise StopIteration

    minimize(fun, G0.ravel(), jac=True, method="BFGS", callback=cb,
             options={"gtol": 1e-300, "maxiter": 5000})
    t_bfgs = time.perf_counter() - t0
    t0 = time.perf_counter()
    res2 = lmi_sof.solve(prob, "newton", G0=G0)
    t_newton = time.perf_counter() - t0
    return {"n": n, "m": m, "p": p, "mp": m * p, "seed": seed,
            "newton_iterations": res2.nit, "newton_J": res2.J, "newton_status": str(res2.status),
            "t_newton_s": t_newton, "t_iteration_s": t_iter,
            "t_iteration_in_run_median_s": float(np.median(per_iter)) if per_iter.size else np.nan,
            "t_schur_s": t_schur, "t_trsyl_s": t_trsyl, "iteration_over_schur": t_iter / t_schur,
            "bfgs_iterations": state["nit"], "bfgs_J": state["J"], "bfgs_converged": state["ok"],
            "t_bfgs_scipy_lyap_s": t_bfgs, "bfgs_over_newton": t_bfgs / t_newton,
            "rel_J_difference": abs(state["J"] - res2.J) / res2.J}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100, help="state dimension (default 100)")
    ap.add_argument("--m", type=int, default=3, help="controls (default 3)")
    ap.add_argument("--p", type=int, default=4, help="measurements (default 4; m*p = 12)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="plant seeds")
    ap.add_argument("--repeat", type=int, default=15, help="repetitions per timing")
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    args = ap.parse_args(argv)
    rows = [run(args.n, args.m, args.p, s, args.repeat) for s in args.seeds]
    df = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    df.to_csv(args.out / "newton_speed.csv", index=False)
    cols = ["n", "mp", "seed", "newton_iterations", "t_iteration_s", "t_schur_s", "t_trsyl_s",
            "iteration_over_schur", "t_newton_s", "bfgs_iterations", "t_bfgs_scipy_lyap_s",
            "bfgs_over_newton", "bfgs_converged", "rel_J_difference"]
    text = ["# Newton-LQ speed (benchmarks/newton_speed.py)", "",
            f"Random LQ plants, n = {args.n}, m·p = {args.m * args.p}, Q = R = X0 = I, "
            "same stabilising start for both methods, stop at ||∇J|| ≤ 1e-8·max(1, J).", "",
            df[cols].to_markdown(index=False, floatfmt=".4g"), "",
            f"- median (one Newton iteration) / (one {args.n}×{args.n} Schur): "
            f"**{df.iteration_over_schur.median():.2f}** (target ≤ 8)",
            f"- median (scipy BFGS, solve_continuous_lyapunov gradient) / (Newton) wall time: "
            f"**{df.bfgs_over_newton.median():.1f}×** (target ≥ 3)", ""]
    (args.out / "newton_speed.md").write_text("\n".join(text))
    print("\n".join(text))


if __name__ == "__main__":
    main()
