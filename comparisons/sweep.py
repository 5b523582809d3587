"""A sweep: plan the runs of cases x methods x starts, run the missing ones, store each row.

Rows that need no child process (unavailable case, size cap) are written at once
with status ``skipped``. Everything else runs through :func:`comparisons.runner.execute`.
"""

from __future__ import annotations

import sys
import time
from collections import Counter
from dataclasses import dataclass, field

from .cases import CaseSpec, CaseUnavailable, build, case_hash, case_info, expand_cases
from .methods import MethodSpec, parse_methods
from .runner import Outcome, RunTask, execute
from .store import Store, code_version, run_key

__all__ = ["SweepConfig", "SweepSummary", "plan", "run_sweep", "PRESETS", "parse_starts"]

#: Named configurations: ``main`` (the default job) and ``sweep`` (the full COMPleib sweep).
PRESETS: dict[str, dict] = {
    "main": {"table": "main", "cases": ["default"], "methods": ["all"], "starts": [0, 1],
             "timeout": 30.0, "jobs": 2},
    "sweep": {"table": "sweep", "cases": ["compleib"], "methods": ["sweep"], "starts": [0],
              "timeout": 60.0, "jobs": 2},
}


def parse_starts(text: str) -> list[int]:
    """``"0,1"`` or ``"0-2"`` or ``"3"`` -> list of start indices."""
    out: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        if "-" in part:
            a, b = part.split("-", 1)
            out.extend(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    if any(s < 0 for s in out):
        raise ValueError("start indices must be >= 0")
    return sorted(set(out))


@dataclass
class SweepConfig:
    """Everything a sweep needs (mirrors the ``run`` command line)."""

    cases: list[str] = field(default_factory=lambda: ["default"])
    methods: list[str] = field(default_factory=lambda: ["all"])
    starts: list[int] = field(default_factory=lambda: [0])
    seed: int = 0
    timeout: float = 30.0
    grace: float = 15.0
    jobs: int = 1
    scheduler: object = None
    threads: int = 1
    isolation: str = "worker"
    out: str = "results"
    table: str = "main"
    force: bool = False
    retry: tuple[str, ...] = ()
    code: str | None = None


@dataclass
class SweepSummary:
    """What a sweep did."""

    planned: int
    already: int
    ran: int
    counts: Counter
    wall: float
    table: str


def plan(cfg: SweepConfig, store: Store) -> tuple[list[RunTask], list[dict], int]:
    """Tasks to run, rows to record without running, and the number already stored."""
    code = cfg.code or code_version()
    cases: list[CaseSpec] = expand_cases(cfg.cases)
    methods: list[MethodSpec] = parse_methods(cfg.methods)
    stored = store.load_runs()
    done: set[str] = set()
    if len(stored) and not cfg.force:
        keep = ~stored["status"].astype(str).isin(cfg.retry)
        done = set(stored.loc[keep, "key"])
    tasks, direct, already = [], [], 0
    for case in cases:
        try:
            prob = build(case)
            chash, info, why = case_hash(prob), {"n": prob.n, "m": prob.m, "p": prob.p}, None
        except CaseUnavailable as exc:
            chash, info, why = "unavailable", case_info(case), str(exc)
        for mspec in methods:
            for s in cfg.starts:
                key = run_key(case.name, chash, mspec.label, s, cfg.seed, code)
                if key in done:
                    already += 1
                    continue
                ident = {"family": case.family, "case_hash": chash, "code_version": code,
                         "method_name": mspec.name, **info}
                base = {**ident, "key": key, "case": case.name, "method": mspec.label,
                        "start": s, "seed": cfg.seed, "timeout": cfg.timeout}
                skip = why or (mspec.skip_reason(info["n"], info["m"], info["p"])
                               if info else None)
                if skip:
                    direct.append({**base, "status": "skipped", "reason": skip})
                else:
                    tasks.append(RunTask(key=key, case=case.name, method=mspec.label, start=s,
                                         seed=cfg.seed, timeout=cfg.timeout, grace=cfg.grace,
                                         identity=ident))
    return tasks, direct, already


def _line(row: dict) -> str:
    J = row.get("J_check", row.get("J"))
    J = f"J={J:.6g}" if isinstance(J, float) else "J=-"
    t = row.get("time")
    t = f"{t:.3g} s" if isinstance(t, float) else "-"
    return (f"{row['case']:>10} | {row['method']:<22} | s={row['start']} | "
            f"{row.get('status', '?'):<16} | {J:<14} | {t:>9} | nit={row.get('nit', '-')}")


def run_sweep(cfg: SweepConfig, *, quiet: bool = False, verbose: bool | None = None,
              argv: list[str] | None = None) -> SweepSummary:
    """Plan, run and store a sweep; consolidate the table at the end (also on interrupt).

    Parameters
    ----------
    cfg : SweepConfig
    quiet : bool
        No per-run lines and no progress bar.
    verbose : bool, optional
        Per-run lines even when stdout is not a terminal (default: only on a terminal).
    argv : list of str, optional
        Command line recorded in the manifest.
    """
    t0 = time.perf_counter()
    store = Store(f"{cfg.out}/{cfg.table}")
    tty = sys.stdout.isatty()
    lines = not quiet and (tty if verbose is None else verbose)
    tasks, direct, already = plan(cfg, store)
    settings = {k: v for k, v in cfg.__dict__.items() if k != "scheduler"}
    settings["scheduler"] = None if cfg.scheduler is None else str(cfg.scheduler)
    if tasks or direct:  # a no-op resume must not re-attribute stored rows to this checkout
        store.write_manifest(argv or [], settings)
    counts: Counter = Counter()
    emit = print
    bar = None
    if not quiet and tty and tasks:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), unit="run", dynamic_ncols=True, leave=False)
        emit = bar.write
    if lines or not quiet:
        print(f"[{cfg.table}] {len(tasks)} to run, {len(direct)} skipped without running, "
              f"{already} already stored -> {store.path}", file=sys.stdout, flush=True)
    try:
        for row in direct:
            store.add(row)
            counts[row["status"]] += 1
            if lines:
                emit(_line(row))
        for out in execute(tasks, jobs=cfg.jobs, scheduler=cfg.scheduler,
                           threads=cfg.threads, isolation=cfg.isolation):
            _record(store, out)
            counts[out.row.get("status", "?")] += 1
            if lines:
                emit(_line(out.row))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        store.consolidate()
    summary = SweepSummary(len(tasks) + len(direct) + already, already,
                           len(tasks) + len(direct), counts, time.perf_counter() - t0,
                           cfg.table)
    if not quiet:
        stat = ", ".join(f"{k}: {v}" for k, v in sorted(counts.items())) or "nothing new"
        print(f"[{cfg.table}] done in {summary.wall:.1f} s ({stat})", flush=True)
    return summary


def _record(store: Store, out: Outcome) -> None:
    store.add(out.row, out.trace)
