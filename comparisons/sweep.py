"""A sweep: check and plan the runs of cases x methods x starts, run the missing ones, store rows.

Everything is checked before anything runs or is written (:func:`check_config`): case
labels, method labels and options (against :func:`lmi_sof.method_info`), starts, budget.
Rows that need no child process (unavailable case, size cap) are written at once with
status ``skipped``. Everything else runs through :func:`comparisons.runner.execute`,
longest expected runs first so the last minutes do not leave a core idle.
"""

from __future__ import annotations

import math
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from .cases import CaseSpec, CaseUnavailable, build, case_hash, case_info, expand_cases
from .methods import ConfigError, MethodSpec, parse_methods
from .progress import Progress, fmt_duration
from .provenance import code_version as harness_code
from .runner import ISOLATION, WALL_FACTOR, Outcome, RunTask, execute
from .store import Store, code_version, environment, machine_fingerprint, run_key

__all__ = ["SweepConfig", "SweepSummary", "plan", "run_sweep", "PRESETS", "parse_starts",
           "check_config", "RESULTS", "LOCAL", "COMMITTED_TABLES", "KNOWN_STATUSES"]

_ROOT = Path(__file__).resolve().parent.parent
#: The committed results directory (the reference tables ``report`` renders).
RESULTS = "results"
#: Where uncommitted runs go: ``main`` without ``--publish``, ``run`` without ``--table``.
LOCAL = "results/local"

#: Named configurations; each writes the committed table of the same name under ``results/``.
#: ``main``: the default comparison (HE1 both weightings, a COMPleib subset, the regional
#: aircraft, the CRM; every method, ``ilmi-ls``/``ilmi-vk`` up to 20 states); 75 CPU s a run
#: (``ilmi`` on the CRM from common start 1 takes ~50 s, every other run < 45 s, except
#: Anderson-Moore on the CRM, which needs more than 120 s: its two runs were a third of the job).
#: ``sweep``: all 62 COMPleib problems x Newton, ILMI and two baselines.
#: ``heavy``: the aircraft and the CRM (277 states) with Newton, ``ilmi``, the classical
#: splitting ``ilmi[tau=1.0]`` (21 % above the optimum on the CRM after 600 s) and
#: ``ilmi-ls`` (refuses n > 60 itself): one run per core, each with up to 12 GiB and 600 s.
#: ``weights``: the aircraft and the CRM under control weights x0.1, x1, x10 (descent methods).
PRESETS: dict[str, dict] = {
    "main": {"table": "main", "cases": ["default"], "methods": ["main"], "starts": [0, 1],
             "timeout": 75.0, "jobs": 2},
    "sweep": {"table": "sweep", "cases": ["compleib"], "methods": ["sweep"], "starts": [0],
              "timeout": 60.0, "jobs": 2},
    "heavy": {"table": "heavy", "cases": ["aircraft", "crm"], "methods": ["heavy"],
              "starts": [0], "timeout": 600.0, "jobs": 2, "memory": 12.0},
    "weights": {"table": "weights", "cases": ["weights"], "methods": ["descent"],
                "starts": [0], "timeout": 60.0, "jobs": 2},
}

#: Names of the committed tables (those the presets write).
COMMITTED_TABLES = tuple(PRESETS)

#: Statuses a stored row can have (``--retry`` accepts these).
KNOWN_STATUSES = ("converged", "max_iterations", "time_limit", "stalled", "not_stabilizing",
                  "no_stabilizing_gain", "infinite_cost", "destabilized", "infeasible",
                  "solver_error", "uncertified", "unsupported", "timeout", "skipped", "error")


def parse_starts(text: str) -> list[int]:
    """``"0,1"`` or ``"0-2"`` or ``"3"`` -> sorted unique start indices.

    Raises
    ------
    ConfigError
        Not a list of integers >= 0 / ranges ``a-b`` with ``a <= b``, or empty.
    """
    out: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        a, sep, b = part.partition("-")
        try:
            lo, hi = (int(a), int(b)) if sep else (int(part), int(part))
        except ValueError:
            raise ConfigError(f"start {part!r} is not an integer >= 0 or a range a-b "
                              "(e.g. '0', '0,1', '0-3')") from None
        if lo < 0:
            raise ConfigError(f"start {part!r}: start indices are >= 0")
        if hi < lo:
            raise ConfigError(f"start range {part!r} is empty (write {hi}-{lo})")
        out.extend(range(lo, hi + 1))
    if not out:
        raise ConfigError(f"no start index in {text!r}")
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
    wall_factor: float = WALL_FACTOR
    jobs: int = 1
    scheduler: object = None
    threads: int = 1
    isolation: str = "worker"
    out: str = LOCAL
    table: str = "scratch"
    force: bool = False
    retry: tuple[str, ...] = ()
    code: str | None = None
    memory: float | None = 8.0
    prune: bool = False


@dataclass
class SweepSummary:
    """What a sweep did."""

    planned: int
    already: int
    ran: int
    counts: Counter
    wall: float
    table: str
    path: Path | None = None
    computed: int = 0
    not_started: int = 0


def _finite(name: str, value, low: float, strict: bool) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and \
        math.isfinite(value) and (value > low if strict else value >= low)
    if not ok:
        raise ConfigError(f"{name} must be a finite number {'>' if strict else '>='} {low:g}, "
                          f"got {value!r}")


def check_config(cfg: SweepConfig) -> tuple[list[CaseSpec], list[MethodSpec]]:
    """Check every part of ``cfg``; the expanded cases and methods.

    Raises
    ------
    ConfigError
        The first problem found, in one line.
    """
    _finite("--timeout", cfg.timeout, 0.0, strict=True)
    _finite("--grace", cfg.grace, 0.0, strict=False)
    _finite("--wall-factor", cfg.wall_factor, 1.0, strict=False)
    for name, v in (("--jobs", cfg.jobs), ("--threads", cfg.threads)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ConfigError(f"{name} must be an integer >= 1, got {v!r}")
    if cfg.memory is not None:
        _finite("--memory", cfg.memory, 0.0, strict=False)
    if cfg.isolation not in ISOLATION:
        raise ConfigError(f"--isolation must be one of {', '.join(ISOLATION)}")
    starts = list(cfg.starts)
    if not starts or any(isinstance(s, bool) or not isinstance(s, int) or s < 0
                         for s in starts):
        raise ConfigError(f"starts must be integers >= 0, got {starts!r}")
    bad = [s for s in cfg.retry if s not in KNOWN_STATUSES]
    if bad:
        raise ConfigError(f"--retry: unknown status {bad[0]!r}; statuses: "
                          f"{', '.join(KNOWN_STATUSES)}")
    name = str(cfg.table)
    if not name or name.startswith(".") or any(c in name for c in "/\\") or name == "pending":
        raise ConfigError(f"--table must be a plain directory name, got {name!r}")
    cases = expand_cases(cfg.cases)
    methods = parse_methods(cfg.methods)
    if not cases:
        raise ConfigError("no case given")
    if not methods:
        raise ConfigError("no method given")
    return cases, methods


def plan(cfg: SweepConfig, store: Store, *, machine: str | None = None,
         git: dict | None = None, keys: set | None = None, harness: dict | None = None
         ) -> tuple[list[RunTask], list[dict], int]:
    """Tasks to run, rows to record without running, and the number already stored.

    ``keys``, when given, receives the key of every planned row (stored ones included).
    ``harness``: the harness code version (:func:`comparisons.provenance.code_version`, as a
    dict) each row records in its ``code`` and ``code_dirty`` columns (default: now).

    Raises
    ------
    ConfigError
        See :func:`check_config` (also a case whose parameters fail to build).
    """
    cases, methods = check_config(cfg)
    code = cfg.code or code_version()
    machine = machine_fingerprint() if machine is None else machine
    git = git or {}
    harness = harness_code().to_dict() if harness is None else harness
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
                key = run_key(case.name, chash, mspec.label, s, cfg.seed, code,
                              timeout=cfg.timeout, machine=machine)
                if keys is not None:
                    keys.add(key)
                if key in done:
                    already += 1
                    continue
                ident = {"family": case.family, "case_hash": chash, "code_version": code,
                         "method_name": mspec.name, "machine": machine,
                         "git_sha": git.get("sha", ""), "git_dirty": git.get("dirty"),
                         "code": harness["digest"], "code_dirty": harness.get("dirty"),
                         **info}
                base = {**ident, "key": key, "case": case.name, "method": mspec.label,
                        "start": s, "seed": cfg.seed, "timeout": cfg.timeout}
                skip = why or (mspec.skip_reason(info["n"], info["m"], info["p"], start=s)
                               if info else None)
                if skip:
                    direct.append({**base, "status": "skipped", "reason": skip})
                else:
                    tasks.append(RunTask(key=key, case=case.name, method=mspec.label, start=s,
                                         seed=cfg.seed, timeout=cfg.timeout, grace=cfg.grace,
                                         wall_factor=cfg.wall_factor, identity=ident))
    return tasks, direct, already


def _history(store: Store, out: str) -> dict:
    """``{(case, method): median CPU seconds of one run}`` from this table and the committed ones.

    The CPU time of the whole run in its process (``proc_cpu``), which does not depend on
    the load; rows stored before it was recorded give their wall time (``proc_wall``).
    """
    import pandas as pd

    frames = []
    paths = {store.path.resolve()}
    for name in COMMITTED_TABLES:
        for base in (Path(out), _ROOT / RESULTS):
            paths.add((base / name).resolve())
    for p in paths:
        if (p / "runs.parquet").exists() or (p / "runs.csv").exists():
            try:
                frames.append(Store(p).load_runs(include_pending=False))
            except Exception:  # noqa: BLE001 - an estimate only
                pass
    frames = [f for f in frames if len(f) and ("proc_cpu" in f or "proc_wall" in f)]
    if not frames:
        return {}
    df = pd.concat(frames, ignore_index=True)
    nan = pd.Series(float("nan"), index=df.index)
    t = pd.to_numeric(df.get("proc_cpu", nan), errors="coerce")
    t = t.fillna(pd.to_numeric(df.get("proc_wall", nan), errors="coerce"))
    case0 = df["case"].astype(str).str.split("[").str[0]
    method0 = df["method"].astype(str).str.split("[").str[0]
    loose = t.groupby([case0, method0]).median()
    hist = t.groupby([df["case"], method0]).median()
    exact = t.groupby([df["case"], df["method"]]).median()
    return {**loose.dropna().to_dict(), **hist.dropna().to_dict(), **exact.dropna().to_dict()}


def run_sweep(cfg: SweepConfig, *, quiet: bool = False, verbose: bool | None = None,
              argv: list[str] | None = None, stream=None,
              stop: threading.Event | None = None) -> SweepSummary:
    """Check, plan, run and store a sweep; consolidate the table at the end (also on interrupt).

    Parameters
    ----------
    cfg : SweepConfig
    quiet : bool
        No output at all.
    verbose : bool, optional
        Per-run lines (default: only on a terminal; elsewhere one progress line per
        finished case or every 10 s).
    argv : list of str, optional
        Command line recorded in the manifest.
    stream : text stream, optional
        Where progress goes (default stdout).
    stop : threading.Event, optional
        Once set, no further run starts; the runs under way finish and are stored
        (``SweepSummary.not_started`` counts the others; the same command resumes them).

    Raises
    ------
    ConfigError
        Before anything is written.
    """
    t0 = time.perf_counter()
    store = Store(Path(cfg.out) / cfg.table)
    env = environment()
    planned: set[str] = set()
    tasks, direct, already = plan(cfg, store, machine=env["machine_fingerprint"],
                                  git=env["git"], keys=planned, harness=env["code"])
    history = _history(store, cfg.out)
    prog = Progress(cfg.table, tasks, 1 if cfg.scheduler is None and cfg.jobs <= 1
                    else cfg.jobs, history=history, quiet=quiet, lines=verbose, stream=stream)
    # longest expected runs first: the short ones fill the gaps at the end
    tasks.sort(key=lambda t: -prog.est.expected[t.key])
    settings = {k: v for k, v in cfg.__dict__.items() if k != "scheduler"}
    settings["scheduler"] = None if cfg.scheduler is None else str(cfg.scheduler)
    if tasks or direct:  # a no-op resume must not re-attribute stored rows to this checkout
        store.path.mkdir(parents=True, exist_ok=True)
        _ignore_local(Path(cfg.out))
        store.write_manifest(argv or [], settings, env=env)
    counts: Counter = Counter()
    computed = 0
    prog.header(f"{len(tasks)} to run, {len(direct)} skipped without running, "
                f"{already} already stored -> {store.path}")
    try:
        for row in direct:
            store.add(row)
            counts[row["status"]] += 1
            prog.run_line(row)
        for out in execute(tasks, jobs=cfg.jobs, scheduler=cfg.scheduler,
                           threads=cfg.threads, isolation=cfg.isolation,
                           memory=cfg.memory or None, stop=stop):
            _record(store, out)
            computed += 1
            counts[out.row.get("status", "?")] += 1
            prog.finished(out.row)
    finally:
        prog.close()
        store.consolidate()
    if cfg.prune:
        dropped = store.prune(planned)
        if dropped and not quiet:
            prog.emit(f"[{cfg.table}] pruned {dropped} stored rows outside this configuration")
    summary = SweepSummary(len(tasks) + len(direct) + already, already,
                           computed + len(direct), counts, time.perf_counter() - t0,
                           cfg.table, store.path, computed=computed,
                           not_started=len(tasks) - computed)
    if not quiet:
        stat = ", ".join(f"{k}: {v}" for k, v in sorted(counts.items())) or "nothing new"
        prog.emit(f"[{cfg.table}] computed {computed} runs in {fmt_duration(summary.wall)} "
                  f"({stat}); {already} were already stored"
                  + (f"; {summary.not_started} not started" if summary.not_started else ""))
    return summary


def _ignore_local(out: Path) -> None:
    """Keep git from offering the uncommitted run tables (``results/local/``)."""
    try:
        if out.resolve() == (_ROOT / LOCAL).resolve() and not (out / ".gitignore").exists():
            (out / ".gitignore").write_text("# runs on this machine, not the reference\n*\n"
                                            "!.gitignore\n")
    except OSError:
        pass


def _record(store: Store, out: Outcome) -> None:
    store.add(out.row, out.trace)
