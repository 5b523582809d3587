"""The child process of one run: build the case, derive the start, solve, recheck.

Invoked as ``python -m comparisons.worker TASK.json RESULT.pkl`` (one run, then exit) or
``python -m comparisons.worker --serve`` (a reusable worker: one JSON line
``{"task": ..., "result": path}`` per run on stdin, one ``done`` line on stdout after
each) by :mod:`comparisons.runner`. The result file holds
``{"row": dict, "trace": DataFrame | None}``.

Environment: ``COMPARISONS_PRELOAD`` (comma-separated modules imported first, e.g.
to register extra methods for tests); ``COMPARISONS_MEMORY_GB`` (address-space cap of
this process in GiB, set at start-up; ``0`` or unset: none).
"""

from __future__ import annotations

import json
import os
import pickle
import sys
import time
import traceback

import numpy as np

__all__ = ["run_task", "main"]


def _takes_time_limit(name: str) -> bool:
    """Whether the method honours ``time_limit`` (its ``capabilities`` in the method table)."""
    from .methods import method_table

    info = method_table().get(name)
    return info is not None and "time_limit" in getattr(info, "capabilities", ())


def _recheck(prob, G) -> dict:
    """Harness-side check of a returned gain: J by Lyapunov solve and spectral abscissa."""
    import lmi_sof

    out = {"J_check": float("inf"), "abscissa": float("nan"), "stable": False}
    if G is None:
        return out
    G = np.asarray(G, float)
    if G.shape != prob.gain_shape or not np.all(np.isfinite(G)):
        return out
    try:
        out["abscissa"] = prob.stability(G).abscissa  # the library's one stability test
    except Exception:  # noqa: BLE001 - ill-posed loop
        return out
    out["stable"] = bool(out["abscissa"] < 0)
    if out["stable"]:
        try:
            out["J_check"] = float(lmi_sof.cost(prob, G))
        except Exception:  # noqa: BLE001
            out["J_check"] = float("inf")
    return out


def _reason(res) -> str:
    """The method's message; a MemoryError says which cap it hit."""
    text = str(res.get("message", ""))
    cap = os.environ.get("COMPARISONS_MEMORY_GB", "0")
    if "MemoryError" in text and cap not in ("", "0", "0.0", "None"):
        text += f" (per-run memory cap {cap} GiB, see --memory)"
    return text


#: Largest plant whose LQR/LQG bounds the child computes: the LQG cost needs a Lyapunov solve
#: on the 2n-state closed loop, which at n = 1006 (COMPleib NN18) takes longer than the whole
#: run budget and would turn a method's finished run into a ``timeout`` row.
BOUNDS_MAX_N = 300


def _bounds(prob) -> dict:
    import lmi_sof

    if prob.n > BOUNDS_MAX_N:
        return {"lqr": float("nan"), "lqg": float("nan"),
                "lqg_reason": f"not computed: n = {prob.n} > {BOUNDS_MAX_N} (2n-state Lyapunov "
                              "solve of the LQG cost exceeds the run budget)"}
    try:
        b = lmi_sof.bounds(prob)
        return {"lqr": float(b.lqr), "lqg": float(b.lqg),
                "lqg_reason": b.lqg_reason or b.lqr_reason or ""}
    except Exception as exc:  # noqa: BLE001
        return {"lqr": float("nan"), "lqg": float("nan"), "lqg_reason": f"{exc}"}


def _trace(history) -> object:
    import pandas as pd

    if history is None:
        return None
    df = pd.DataFrame(history).reset_index(drop=True)
    if df.empty:
        return None
    df.insert(0, "k", range(len(df)))
    return df


def run_task(task: dict) -> dict:
    """Execute one run described by ``task`` (see :class:`comparisons.runner.RunTask`).

    Returns
    -------
    dict
        ``{"row": {...}, "trace": DataFrame or None}``; never raises.
    """
    row: dict = {}
    try:
        import lmi_sof
        from lmi_sof.errors import UnknownMethodError

        from .cases import CaseUnavailable, build, parse_case
        from .methods import parse_method, preload_methods
        from .starts import gain_hash, make_start

        preload_methods()
        spec = parse_case(task["case"])
        try:
            prob = build(spec)
        except CaseUnavailable as exc:
            return {"row": {"status": "skipped", "reason": str(exc)}, "trace": None}
        from .store import code_version

        row.update(_bounds(prob), code_version_run=code_version())
        t0 = time.perf_counter()
        start = make_start(prob, spec.name, int(task["start"]), int(task["seed"]),
                           time_limit=task.get("timeout"))
        row.update(G0_hash=start.hash, start_delta=start.delta, start_message=start.message,
                   start_time=time.perf_counter() - t0)
        if not start.ok:
            row.update(status="skipped", reason=f"no start gain: {start.message}")
            return {"row": row, "trace": None}
        mspec = parse_method(task["method"])
        options = dict(mspec.solve_options)
        if (task.get("timeout") and "time_limit" not in options
                and _takes_time_limit(mspec.name)):
            options["time_limit"] = float(task["timeout"])
        t1 = time.perf_counter()
        try:
            res = lmi_sof.solve(prob, method=mspec.name, G0=start.G0, **options)
        except UnknownMethodError as exc:
            row.update(status="skipped", reason=f"method not available: {exc}")
            return {"row": row, "trace": None}
        wall = time.perf_counter() - t1
        G = res.get("G")
        check = _recheck(prob, G)
        row.update(
            status=str(res.status), reason=_reason(res),
            J=float(res.get("J", np.inf)), bound=float(res.get("bound", np.nan)),
            nit=int(res.get("nit", 0)), nlyap=int(res.get("nlyap", 0)),
            nsdp=int(res.get("nsdp", 0)), nfev=int(res.get("nfev", 0)),
            time=float(res.get("time", wall)), wall=wall,
            G=json.dumps(np.asarray(G, float).tolist()) if check["stable"] else "",
            G_hash=gain_hash(G) if check["stable"] else "", **check,
        )
        return {"row": row, "trace": _trace(res.get("history"))}
    except Exception as exc:  # noqa: BLE001 - every failure becomes an error row
        tb = traceback.format_exc(limit=-3).strip().splitlines()
        row.update(status="error", reason=f"{type(exc).__name__}: {exc} | {' / '.join(tb[-3:])}")
        return {"row": row, "trace": None}


def _write(out: dict, result_path: str) -> None:
    out["row"]["load1"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    out["row"]["worker_pid"] = os.getpid()
    tmp = result_path + ".part"
    with open(tmp, "wb") as fh:
        pickle.dump(out, fh)
    os.replace(tmp, result_path)


def serve() -> int:
    """Reusable worker loop: tasks on stdin, ``done`` lines on the original stdout."""
    proto = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # anything the library prints goes to stderr, not into the protocol
    for line in sys.stdin:
        if not line.strip():
            continue
        msg = json.loads(line)
        _write(run_task(msg["task"]), msg["result"])
        proto.write("done\n")
        proto.flush()
    return 0


def _cap_memory() -> None:
    """Apply ``COMPARISONS_MEMORY_GB`` as ``RLIMIT_AS`` (a run over it gets a MemoryError)."""
    try:
        gb = float(os.environ.get("COMPARISONS_MEMORY_GB", "0") or 0)
    except ValueError:
        gb = 0.0
    if gb > 0:
        try:
            import resource

            limit = int(gb * 2**30)
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        except (ImportError, ValueError, OSError):  # not POSIX, or above the hard limit
            pass


def main(argv: list[str] | None = None) -> int:
    """Entry point: one task (``TASK.json RESULT.pkl``) or ``--serve``."""
    argv = sys.argv[1:] if argv is None else argv
    _cap_memory()
    if argv == ["--serve"]:
        return serve()
    task_path, result_path = argv
    with open(task_path) as fh:
        task = json.load(fh)
    _write(run_task(task), result_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
