"""Command line: ``python -m comparisons {main,run,report,list}``.

Which table a command writes:

``main``
    Computes the default comparison on this machine into ``results/local/main`` and
    writes the report of that run, ``results/local/README.md``; ``main --publish``
    computes into the committed reference table ``results/main`` and rebuilds
    ``results/README.md`` instead (maintainers, before committing).
``run --preset NAME``
    The committed table ``results/NAME`` (``sweep``, ``heavy``).
``run`` without ``--preset``, ``--table`` or ``--out``
    A scratch table, ``results/local/scratch``: never a committed table.
``report``
    Writes nothing but the report: ``results/README.md`` from the committed tables
    (a table computed by other code than the current is marked stale there and on stderr).
``check-results``
    Writes nothing: exit status 1 when a committed output under ``results/`` does not
    come from the current code (:mod:`comparisons.staleness`; run by ``.ci/run``).

Every argument is checked before anything runs or is written; a bad one is a one-line
error and exit status 2.

Standard output closed while ``run`` or ``main`` works (``... | head``): no further run
starts, the runs under way finish and are stored, a line on stderr says how many were
not started, and the exit status is 141 (:data:`EXIT_PIPE_CLOSED`); running the same
command again resumes. ``list`` into a closed pipe stops quietly (status 0).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import threading
import warnings
from pathlib import Path

from .methods import ConfigError
from .progress import PipeGuard
from .sweep import LOCAL, PRESETS, RESULTS, SweepConfig, parse_starts

__all__ = ["main", "build_parser", "EXIT_PIPE_CLOSED"]

#: Exit status of ``run``/``main`` when standard output was closed (``... | head``): the
#: runs under way were finished and stored, none was started after; 128 + SIGPIPE, what a
#: shell reports for a command killed by a closed pipe.
EXIT_PIPE_CLOSED = 141

_EPILOG = """\
examples:
  python -m comparisons main       compute the default comparison here, report it, print
                                   the headline (results/local/README.md)
  python -m comparisons report     render the committed reference results (results/README.md)
  python -m comparisons check-results   are the committed results from the current code?
  python -m comparisons run --preset sweep     all 62 COMPleib problems (committed table)
  python -m comparisons run --cases HE1-lq,AC5 --methods newton,'ilmi[max_sdp=200]' --starts 0-2
  python -m comparisons run --cases compleib --methods newton --scheduler tcp://host:8786

budgets are CPU seconds of each run's process: a loaded machine gives the same rows, later.
run/main into a closed pipe (| head): the runs under way finish and are stored, no new one
starts, exit status 141; the same command resumes.
"""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (and exit status 2)."""

    def error(self, message: str):  # noqa: D102 - argparse API
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _number(low: float, strict: bool):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = float("nan")
        if not math.isfinite(v) or (v <= low if strict else v < low):
            raise argparse.ArgumentTypeError(
                f"must be a finite number {'>' if strict else '>='} {low:g}, got {text!r}")
        return v

    conv.__name__ = "number"
    return conv


def _integer(low: int):
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}") \
                from None
        if v < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
        return v

    conv.__name__ = "integer"
    return conv


def _starts(text: str) -> list[int]:
    try:
        return parse_starts(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _add_preset(g) -> None:
    g.add_argument("--preset", choices=sorted(PRESETS), default=None,
                   help="start from a named configuration that writes the committed table "
                        "of the same name: 'main' (the default comparison: HE1, a COMPleib "
                        "subset, aircraft, CRM, every method, starts 0,1, timeout 75 s), "
                        "'sweep' (all 62 COMPleib x newton, ilmi, bfgs, anderson-moore, "
                        "timeout 60 s), 'heavy' (aircraft and CRM with newton, ilmi, "
                        "ilmi[tau=1.0], ilmi-ls, timeout 600 s), 'weights' (control-weight "
                        "sweep on aircraft and CRM, descent methods); other options override "
                        "it")


def _add_run_options(p: argparse.ArgumentParser, command: str) -> None:
    g = p.add_argument_group("what to run")
    if command == "run":  # main is the 'main' preset; offering the others there would lie
        _add_preset(g)
    # what a value not given defaults to: main's own preset, or run's preset / fallback
    def dflt(key: str, fallback) -> str:
        if command == "main":
            val = PRESETS["main"].get(key, fallback)
            return ",".join(map(str, val)) if isinstance(val, list) else f"{val:g}" \
                if isinstance(val, float) else str(val)
        return f"the preset's, else {fallback}"

    g.add_argument("--cases", action="append", metavar="LIST",
                   help="comma-separated cases or groups: HE1-lq, HE1-h2, any COMPleib name "
                        "(AC5, NN1, ...), aircraft[key=value,...], crm[key=value,...], "
                        "rand[n=6,m=2,p=2,seed=0]; groups default, he1, compleib, small "
                        f"(n <= 10), all. Repeatable. Default: {dflt('cases', 'default')}")
    g.add_argument("--methods", action="append", metavar="LIST",
                   help="comma-separated method labels name[key=value,...] with the names "
                        "and options of lmi_sof.method_info() (see 'list'); the harness "
                        "caps max_n / max_nvar skip larger cases. Groups: all, main, sweep, "
                        "heavy, descent. Repeatable")
    g.add_argument("--starts", metavar="LIST", default=None, type=_starts,
                   help="start indices, e.g. '0', '0,1', '0-3'. 0 = each method's own "
                        "initialisation (G0=None); s >= 1 = a common stabilising start gain "
                        "derived from --seed (see comparisons/starts.py)")
    g.add_argument("--seed", type=_integer(0), default=0,
                   help="experiment seed for start gains (default 0)")
    g = p.add_argument_group("limits and execution")
    g.add_argument("--timeout", type=_number(0.0, strict=True), default=None, metavar="S",
                   help="per-run budget in CPU seconds of the run's process (> 0), passed to "
                        "the method as time_limit, so a loaded machine gives the same rows, "
                        "only later; the kernel kills the run at S + grace CPU seconds and "
                        "the row says 'timeout'; part of the resume key (default: "
                        f"{dflt('timeout', 30)})")
    g.add_argument("--grace", type=_number(0.0, strict=False), default=15.0, metavar="S",
                   help="extra CPU seconds before that kill, for case build, start gain, "
                        "bounds and the harness' rechecks (default 15)")
    g.add_argument("--wall-factor", type=_number(1.0, strict=False), default=None,
                   metavar="F",
                   help="wall-clock kill of a run at F x (timeout + grace) seconds, for runs "
                        "that wait instead of computing (default 5: a machine loaded beyond "
                        "5 runnable processes per core kills budget-length runs early)")
    g.add_argument("--jobs", "-j", type=_integer(1), default=None, metavar="N",
                   help="runs at once on this machine, each in its own process with one BLAS "
                        f"thread (default: {dflt('jobs', 1)})")
    g.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="Dask distributed scheduler (tcp://host:port): send the runs there "
                        "instead of running locally (needs the dask extra, pip install "
                        "'.[dask]'; workers need this package installed)")
    g.add_argument("--isolation", choices=["worker", "run"], default="worker",
                   help="'worker' (default): each of the --jobs slots reuses one child "
                        "process, replaced after a kill or crash; 'run': a fresh child "
                        "process per run (slower start, full isolation). Dask always uses "
                        "'run'")
    g.add_argument("--threads", type=_integer(1), default=1, metavar="N",
                   help="BLAS/OpenMP threads per run (default 1)")
    g.add_argument("--memory", type=_number(0.0, strict=False), default=None, metavar="GB",
                   help="address-space cap of each run's process in GiB (default: "
                        f"{dflt('memory', 8)}; 0: no cap); a run over it fails with a MemoryError "
                        "row instead of pushing the machine into swap")
    g = p.add_argument_group("storage")
    where = ("default results/local, or results with --publish" if command == "main" else
             "default results for a preset, else results/local")
    g.add_argument("--out", default=None, metavar="DIR",
                   help=f"results directory ({where})")
    g.add_argument("--table", default=None, metavar="NAME",
                   help="table (sub-directory of --out) to write (default: "
                        + ("'main')" if command == "main" else
                           "the preset's name, else 'scratch')"))
    if command == "main":
        g.add_argument("--publish", action="store_true",
                       help="compute into the committed reference table results/main and "
                            "rebuild results/README.md from every committed table "
                            "(maintainers); without it main writes results/local/")
    g.add_argument("--from-head", action="store_true",
                   help="run on a copy of the last commit (git archive HEAD into a temporary "
                        "directory) so the rows come from exactly that commit, whatever "
                        "uncommitted edits the working tree holds; provenance says so")
    g.add_argument("--force", action="store_true",
                   help="re-run everything, ignoring stored rows (they are replaced)")
    g.add_argument("--prune", action="store_true",
                   help="afterwards drop the stored rows this configuration did not plan "
                        "(other methods, cases, budgets, machines or code versions), so the "
                        "table holds exactly this configuration")
    g.add_argument("--retry", default="", metavar="STATUSES",
                   help="comma-separated stored statuses to run again, e.g. timeout,error")
    g.add_argument("--code-version", default=None, metavar="TEXT",
                   help="override the code-version part of the resume key (default: a hash "
                        "of the lmi_sof solver sources), e.g. to resume across an unrelated "
                        "edit")
    g.add_argument("--dry-run", action="store_true",
                   help="print what would run and exit (writes nothing)")


def _add_output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", "-q", action="store_true",
                   help="no progress, no per-run lines, no summary")
    p.add_argument("--verbose", "-v", action="store_true",
                   help="one line per run, also when output is not a terminal (default "
                        "there: one progress line per finished case or every 10 s)")


def _add_report_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tol", type=_number(0.0, strict=False), default=1e-3,
                   help="judge tolerance: solved when J <= (1 + tol) J_best (default 1e-3)")
    p.add_argument("--margin", type=_number(0.0, strict=False), default=0.0,
                   help="judge stability margin: spectral abscissa < -margin (default 0)")
    p.add_argument("--atol", type=_number(0.0, strict=False), default=1e-10,
                   help="absolute cost floor of the judge's ratio (J + atol) / (J_best + atol) "
                        "(default 1e-10)")
    p.add_argument("--repro-tol", type=_number(0.0, strict=True), default=1e-6,
                   help="relative tolerance of the independent evaluation of each gain's J: "
                        "a run whose J it does not reproduce is 'unreproduced', never solved "
                        "and never J_best (default 1e-6)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (all commands)."""
    top = _Parser(
        prog="python -m comparisons",
        description="Run SOF design methods on cases, store every outcome, report.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = top.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser("main", help="compute the default comparison on this machine, report "
                                    "it and print the headline table",
                       description="Compute the default comparison (resuming rows of this "
                                   "machine and code), write its report, print the headline.")
    _add_run_options(p, "main")
    _add_report_options(p)
    _add_output_options(p)
    p = sub.add_parser("run", help="run cases x methods x starts and store the rows",
                       description="Run the missing rows of a table (resumes by default).")
    _add_run_options(p, "run")
    _add_output_options(p)
    p = sub.add_parser("report", help="regenerate DIR/README.md and figures from stored tables",
                       description="Rebuild the report from stored tables; runs nothing.")
    p.add_argument("--out", default=RESULTS, metavar="DIR",
                   help="results directory holding the tables (default results/, the "
                        "committed reference)")
    _add_report_options(p)
    _add_output_options(p)
    p = sub.add_parser("check-results",
                       help="check that every committed output under results/ comes from the "
                            "current code (exit status 1 if one does not)",
                       description="List every committed output under DIR (harness tables, "
                                   "benchmark and GLA outputs) as fresh or STALE: stale when "
                                   "the code version it recorded differs from the code at "
                                   "HEAD, or it recorded none. Runs nothing, writes nothing.")
    p.add_argument("--out", default=RESULTS, metavar="DIR",
                   help="results directory (default results/, the committed reference)")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="print only the stale outputs")
    p = sub.add_parser("list", help="list methods (with options), method groups and cases")
    p.add_argument("--cases", default="all", metavar="LIST", help="cases to list "
                   "(default all)")
    return top


def _config(args: argparse.Namespace, command: str) -> SweepConfig:
    preset_name = "main" if command == "main" else args.preset
    preset = dict(PRESETS.get(preset_name or "", {}))
    cfg = SweepConfig(**preset)
    if command == "main":
        cfg.out = RESULTS if args.publish else LOCAL
    elif preset_name:
        cfg.out, cfg.table = RESULTS, preset["table"]
    else:
        cfg.out, cfg.table = LOCAL, "scratch"
    if args.out is not None:
        cfg.out = args.out
    if args.table:
        cfg.table = args.table
    if args.cases:
        cfg.cases = list(args.cases)
    if args.methods:
        cfg.methods = list(args.methods)
    if args.starts is not None:
        cfg.starts = args.starts
    if args.timeout is not None:
        cfg.timeout = args.timeout
    cfg.seed, cfg.grace = args.seed, args.grace
    if args.wall_factor is not None:
        cfg.wall_factor = args.wall_factor
    if args.jobs is not None:
        cfg.jobs = args.jobs
    cfg.threads, cfg.isolation = args.threads, args.isolation
    if args.memory is not None:
        cfg.memory = args.memory
    cfg.force, cfg.code, cfg.prune = args.force, args.code_version, args.prune
    cfg.retry = tuple(s.strip() for s in args.retry.split(",") if s.strip())
    return cfg


_ADDRESS = re.compile(r"^(?:[a-z][a-z0-9+]*://)?[^\s/:]+(?::\d{1,5})?/?$")


def _scheduler(address: str):
    """A connected Dask client, or :class:`ConfigError` (missing extra, bad or dead address)."""
    # a malformed address is the user's first mistake to hear about, with or without Dask
    if not _ADDRESS.match(address):
        raise ConfigError(f"--scheduler {address!r} is not an address like tcp://host:8786")
    try:
        from dask.distributed import Client
    except ImportError:
        raise ConfigError("--scheduler needs the Dask extra: pip install '.[dask]' "
                          "(dask[distributed])") from None
    try:
        return Client(address, timeout=10)
    except Exception as exc:  # noqa: BLE001 - any connection failure is the same message
        raise ConfigError(f"--scheduler: cannot reach {address} within 10 s "
                          f"({type(exc).__name__}: {str(exc).splitlines()[0][:120]})") from None


def _reexec_from_head(argv: list[str]) -> int:
    """Run the same command (minus ``--from-head``) on ``git archive HEAD`` of this checkout."""
    import io
    import json
    import shutil
    import subprocess
    import tarfile
    import tempfile

    root = Path(__file__).resolve().parent.parent

    def git(*a):
        return subprocess.run(["git", *a], cwd=root, capture_output=True, timeout=60)

    sha = git("rev-parse", "HEAD").stdout.decode().strip()
    if not sha:
        raise ConfigError("--from-head needs a git checkout of the project")
    tar = git("archive", "--format=tar", "HEAD", "lmi_sof", "comparisons", "pyproject.toml")
    if tar.returncode != 0:
        raise ConfigError(f"--from-head: git archive failed: {tar.stderr.decode()[:200]}")
    tmp = tempfile.mkdtemp(prefix="cmp-head-")
    try:
        with tarfile.open(fileobj=io.BytesIO(tar.stdout)) as tf:
            tf.extractall(tmp, filter="data")
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [tmp, env.get("PYTHONPATH", "")]))
        env["COMPARISONS_PROVENANCE"] = json.dumps(
            {"sha": sha, "dirty": False, "dirty_paths": [], "source": "git archive HEAD"})
        rest = [a for a in argv if a != "--from-head"]
        # not ``-m comparisons``: that puts the working directory (this checkout, with its
        # uncommitted edits) first on sys.path; the archive must come first
        boot = (f"import sys; sys.path.insert(0, {tmp!r}); from comparisons.cli import main; "
                f"sys.exit(main({rest!r}))")
        proc = subprocess.Popen([sys.executable, "-c", boot], env=env)
        try:
            return proc.wait()
        except KeyboardInterrupt:
            return proc.wait()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _dry_run(cfg: SweepConfig) -> int:
    from .store import Store
    from .sweep import plan

    tasks, direct, already = plan(cfg, Store(Path(cfg.out) / cfg.table))
    for t in tasks:
        print(f"run   {t.case:>12} | {t.method:<24} | s={t.start}")
    for r in direct:
        print(f"skip  {r['case']:>12} | {r['method']:<24} | s={r['start']} | {r['reason']}")
    print(f"{len(tasks)} to run, {len(direct)} skipped, {already} already stored "
          f"-> {Path(cfg.out) / cfg.table}")
    return 0


def _list(args: argparse.Namespace) -> int:
    from .cases import case_info, expand_cases
    from .methods import display_rank, method_groups, method_table, unavailable_methods

    table = method_table()
    print("methods (lmi_sof.method_info()):")
    for name in sorted(table, key=display_rank):
        info = table[name]
        caps = ", ".join(sorted(getattr(info, "capabilities", ())))
        print(f"  {name:<16} {getattr(info, 'family', ''):<9} {caps}")
        opts = getattr(info, "options", {})
        if opts:
            print(f"  {'':<16} options: {', '.join(opts)}")
        if info.origin != "lmi_sof":
            print(f"  {'':<16} from {info.origin}")
    for name, reason in unavailable_methods().items():
        print(f"  {name:<16} unavailable: {reason}")
    print("method groups:")
    for g, ms in method_groups().items():
        print(f"  {g:<8} {', '.join(ms)}")
    print("presets (run --preset NAME; write results/NAME):")
    for name, p in PRESETS.items():
        print(f"  {name:<8} cases {','.join(p['cases'])}; methods {','.join(p['methods'])}; "
              f"starts {','.join(map(str, p['starts']))}; timeout {p['timeout']:g} s")
    print("cases:")
    for c in expand_cases(args.cases):
        info = case_info(c)
        size = f"n={info['n']} m={info['m']} p={info['p']}" if info else "size on build"
        print(f"  {c.name:<14} {c.family:<11} {size}")
    return 0


def _judge(args: argparse.Namespace):
    from .judge import JudgeSettings

    return JudgeSettings(tol=args.tol, margin=args.margin, atol=args.atol,
                         repro_rtol=args.repro_tol)


def _report_dir(out: str) -> Path:
    from .report import load_tables

    path = Path(out)
    if not path.is_dir():
        raise ConfigError(f"--out {out!r}: no such directory")
    if not load_tables(path, quiet_probe=True):
        raise ConfigError(f"--out {out!r}: no stored table in it (a table is a "
                          "sub-directory with runs.parquet or runs.csv)")
    return path


def _check_results(args: argparse.Namespace) -> int:
    from .staleness import check_results

    if not Path(args.out).is_dir():
        raise ConfigError(f"--out {args.out!r}: no such directory")
    items = check_results(args.out)
    stale = [f for f in items if not f.fresh]
    for f in items:
        if not (args.quiet and f.fresh):
            print(f.line())
    if stale:
        print(f"{len(stale)} of {len(items)} committed outputs under {args.out}/ are stale: "
              "regenerate them from the current code (commands above)", file=sys.stderr)
        return 1
    print(f"all {len(items)} committed outputs under {args.out}/ come from the current code")
    return 0


def _format_warning(message, category, filename, lineno, line=None):
    return f"warning: {message}\n"


def _run(args: argparse.Namespace, parser: argparse.ArgumentParser,
         argv: list[str] | None = None) -> int:
    from .provenance import StaleResultWarning
    from .store import DamagedFileWarning

    warnings.simplefilter("always", DamagedFileWarning)
    warnings.simplefilter("always", StaleResultWarning)
    warnings.formatwarning = _format_warning
    if args.command == "list":
        return _list(args)
    if args.command == "check-results":
        return _check_results(args)
    if args.command == "report":
        from .report import write_report

        path = write_report(_report_dir(args.out), _judge(args))
        if not args.quiet:
            print(f"report written: {path}")
        return 0
    from .sweep import check_config, run_sweep

    if args.from_head and "COMPARISONS_PROVENANCE" not in os.environ:
        check_config(_config(args, args.command))
        return _reexec_from_head(sys.argv[1:] if argv is None else argv)
    cfg = _config(args, args.command)
    check_config(cfg)  # cheap checks before connecting anywhere
    if args.dry_run:
        return _dry_run(cfg)
    client = None
    if args.scheduler:
        client = cfg.scheduler = _scheduler(args.scheduler)
    stop = threading.Event()
    out = PipeGuard(sys.stdout, on_close=stop.set)
    try:
        summary = run_sweep(cfg, quiet=args.quiet, verbose=args.verbose or None,
                            argv=["python -m comparisons",
                                  *(sys.argv[1:] if argv is None else argv)],
                            stream=out, stop=stop)
    except KeyboardInterrupt:
        print("interrupted: finished rows are stored; run the same command again to resume",
              file=sys.stderr)
        return 130
    finally:
        if client is not None:
            client.close()
    if args.command == "main":
        from .report import headline_text, write_report

        tables = None if args.publish or args.out else [cfg.table]
        path = write_report(Path(cfg.out), _judge(args), tables=tables, local=not args.publish)
        if not args.quiet:
            print(file=out)
            print(headline_text(Path(cfg.out) / cfg.table, _judge(args),
                                computed=summary.computed), file=out)
            print(f"\nreport written: {path}", file=out)
            if not args.publish:
                print("reference results (committed, computed by the maintainers): "
                      f"{Path(RESULTS) / 'README.md'}", file=out, flush=True)
    out.flush()
    if out.pipe_closed:
        left = (f"; {summary.not_started} runs were not started: run the same command again "
                "to run them" if summary.not_started else "")
        print(f"python -m comparisons {args.command}: standard output was closed (its reader, "
              f"e.g. head, exited): no run started after that; {summary.computed} finished "
              f"runs are stored in {summary.path}{left}", file=sys.stderr)
        return EXIT_PIPE_CLOSED
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m comparisons``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["main"] and any(a == "--preset" or a.startswith("--preset=") for a in argv):
        print("python -m comparisons main: error: main runs the 'main' preset and takes no "
              f"--preset; the others ({', '.join(p for p in PRESETS if p != 'main')}) are "
              "'python -m comparisons run --preset NAME'", file=sys.stderr)
        return 2
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    prog = f"{parser.prog} {args.command}"
    try:
        with warnings.catch_warnings():
            return _run(args, parser, argv)
    except ConfigError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader went away (``list | head``): stop quietly, like other command-line tools
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
