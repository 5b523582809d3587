"""Command line: ``python -m comparisons {main,run,report,list}``."""

from __future__ import annotations

import argparse
import sys

from .sweep import PRESETS, SweepConfig, parse_starts, run_sweep

__all__ = ["main", "build_parser"]

_EPILOG = """\
examples:
  python -m comparisons main       default job (HE1, COMPleib subset, aircraft, CRM), then report
  python -m comparisons run --preset sweep && python -m comparisons report
  python -m comparisons run --cases HE1-lq,AC5 --methods newton,'ilmi[max_sdp=200]' --starts 0-2
  python -m comparisons run --cases compleib --methods newton --scheduler tcp://host:8786
  python -m comparisons report --out results
"""


def _add_run_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("what to run")
    g.add_argument("--preset", choices=sorted(PRESETS), default=None,
                   help="start from a named configuration: 'main' (HE1, a COMPleib subset, "
                        "aircraft, CRM, "
                        "all methods, starts 0,1, timeout 30 s, 2 jobs, table 'main') or 'sweep' "
                        "(all 62 COMPleib x newton, ilmi[max_n=20], bfgs, anderson-moore, "
                        "start 0, timeout 60 s, 2 jobs, table 'sweep'); other options "
                        "override it")
    g.add_argument("--cases", action="append", metavar="LIST",
                   help="comma-separated cases or groups: HE1-lq, HE1-h2, any COMPleib name "
                        "(AC5, NN1, ...), aircraft[key=value,...], crm, rand[n=6,m=2,p=2,seed=0]; "
                        "groups default, he1, compleib, small (n <= 10), all. Repeatable. "
                        "Default: the preset's, else 'default'")
    g.add_argument("--methods", action="append", metavar="LIST",
                   help="comma-separated method labels name[key=value,...] "
                        "(newton, ilmi, ilmi-vk, anderson-moore, levine-athans, bfgs, "
                        "trust-exact); options go to lmi_sof.solve except the harness caps "
                        "max_n / max_nvar (skip larger cases). Groups: all, sweep. Repeatable")
    g.add_argument("--starts", metavar="LIST", default=None,
                   help="start indices, e.g. '0', '0,1', '0-3'. 0 = each method's own "
                        "initialisation (G0=None); s >= 1 = a common stabilising start gain "
                        "derived from --seed (see comparisons/starts.py)")
    g.add_argument("--seed", type=int, default=0, help="experiment seed for start gains "
                   "(default 0)")
    g = p.add_argument_group("limits and execution")
    g.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="per-run budget in seconds, passed to the method as time_limit; the "
                        "child is killed at S + grace and the row says 'timeout' "
                        "(default: the preset's, else 30)")
    g.add_argument("--grace", type=float, default=15.0, metavar="S",
                   help="extra seconds before the hard kill, for interpreter start, case "
                        "build and start gain (default 15)")
    g.add_argument("--jobs", "-j", type=int, default=None, metavar="N",
                   help="runs at once on this machine, each in its own process with one BLAS "
                        "thread (default: 2 for the presets, else 1)")
    g.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="Dask distributed scheduler (tcp://host:port): send the runs there "
                        "instead of running locally; workers need this package installed")
    g.add_argument("--isolation", choices=["worker", "run"], default="worker",
                   help="'worker' (default): each of the --jobs slots reuses one child "
                        "process, replaced after a kill or crash; 'run': a fresh child "
                        "process per run (slower start, full isolation). Dask always uses "
                        "'run'")
    g.add_argument("--threads", type=int, default=1, metavar="N",
                   help="BLAS/OpenMP threads per run (default 1)")
    g = p.add_argument_group("storage")
    g.add_argument("--out", default="results", metavar="DIR",
                   help="results directory (default results/)")
    g.add_argument("--table", default=None, metavar="NAME",
                   help="table (sub-directory of --out) to write (default: the preset's, "
                        "else 'main')")
    g.add_argument("--force", action="store_true",
                   help="re-run everything, ignoring stored rows (they are replaced)")
    g.add_argument("--retry", default="", metavar="STATUSES",
                   help="comma-separated stored statuses to run again, e.g. timeout,error")
    g.add_argument("--code-version", default=None, metavar="TEXT",
                   help="override the code-version part of the resume key (default: a hash "
                        "of the lmi_sof solver sources), e.g. to resume across an unrelated "
                        "edit")
    g.add_argument("--dry-run", action="store_true",
                   help="print what would run and exit")


def _add_output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", "-q", action="store_true",
                   help="no per-run lines, no progress bar, no summary")
    p.add_argument("--verbose", "-v", action="store_true",
                   help="per-run lines even when output is not a terminal")


def _add_report_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tol", type=float, default=1e-3,
                   help="judge tolerance: solved when J <= (1 + tol) J_best (default 1e-3)")
    p.add_argument("--margin", type=float, default=0.0,
                   help="judge stability margin: spectral abscissa < -margin (default 0)")
    p.add_argument("--atol", type=float, default=1e-10,
                   help="absolute cost floor of the judge's ratio (J + atol) / (J_best + atol) "
                        "(default 1e-10)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (all commands)."""
    top = argparse.ArgumentParser(
        prog="python -m comparisons",
        description="Run SOF design methods on cases, store every outcome, report.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = top.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser("run", help="run cases x methods x starts and store the rows",
                       description="Run the missing rows of a table (resumes by default).")
    _add_run_options(p)
    _add_output_options(p)
    p = sub.add_parser("report", help="regenerate DIR/README.md and figures from stored tables",
                       description="Rebuild the report from stored tables; runs nothing.")
    p.add_argument("--out", default="results", metavar="DIR",
                   help="results directory holding the tables (default results/)")
    _add_report_options(p)
    _add_output_options(p)
    p = sub.add_parser("main", help="the default job: 'run --preset main' then 'report'",
                       description="Run the default job (resuming), then write the report.")
    _add_run_options(p)
    _add_report_options(p)
    _add_output_options(p)
    p = sub.add_parser("list", help="list cases, method groups and available methods")
    p.add_argument("--cases", default="all", metavar="LIST", help="cases to list "
                   "(default all)")
    return top


def _config(args: argparse.Namespace, default_preset: str | None) -> SweepConfig:
    preset = dict(PRESETS.get(args.preset or default_preset or "", {}))
    cfg = SweepConfig(**{k: v for k, v in preset.items()})
    if args.cases:
        cfg.cases = list(args.cases)
    if args.methods:
        cfg.methods = list(args.methods)
    if args.starts is not None:
        cfg.starts = parse_starts(args.starts)
    if args.timeout is not None:
        cfg.timeout = args.timeout
    if args.table:
        cfg.table = args.table
    cfg.seed, cfg.grace = args.seed, args.grace
    if args.jobs is not None:
        cfg.jobs = max(1, args.jobs)
    cfg.scheduler, cfg.threads, cfg.out = args.scheduler, args.threads, args.out
    cfg.force, cfg.isolation, cfg.code = args.force, args.isolation, args.code_version
    cfg.retry = tuple(s.strip() for s in args.retry.split(",") if s.strip())
    return cfg


def _dry_run(cfg: SweepConfig) -> int:
    from .store import Store
    from .sweep import plan

    tasks, direct, already = plan(cfg, Store(f"{cfg.out}/{cfg.table}"))
    for t in tasks:
        print(f"run   {t.case:>10} | {t.method:<22} | s={t.start}")
    for r in direct:
        print(f"skip  {r['case']:>10} | {r['method']:<22} | s={r['start']} | {r['reason']}")
    print(f"{len(tasks)} to run, {len(direct)} skipped, {already} already stored")
    return 0


def _list(args: argparse.Namespace) -> int:
    from .cases import case_info, expand_cases
    from .methods import KNOWN_METHODS, METHOD_GROUPS, available

    avail = set(available())
    print("methods:")
    for name in KNOWN_METHODS:
        print(f"  {name:<16} {'available' if name in avail else 'not available yet'}")
    for name in sorted(avail - set(KNOWN_METHODS)):
        print(f"  {name:<16} available")
    print("method groups:")
    for g, ms in METHOD_GROUPS.items():
        print(f"  {g:<8} {', '.join(ms)}")
    print("cases:")
    for c in expand_cases(args.cases):
        info = case_info(c)
        size = f"n={info['n']} m={info['m']} p={info['p']}" if info else "size on build"
        print(f"  {c.name:<14} {c.family:<11} {size}")
    return 0


def _judge(args: argparse.Namespace):
    from .judge import JudgeSettings

    return JudgeSettings(tol=args.tol, margin=args.margin, atol=args.atol)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m comparisons``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    if args.command is None:
        build_parser().print_help()
        return 2
    if args.command == "list":
        return _list(args)
    if args.command == "report":
        from .report import write_report

        path = write_report(args.out, _judge(args))
        if not args.quiet:
            print(f"report written: {path}")
        return 0
    cfg = _config(args, "main" if args.command == "main" else None)
    if args.dry_run:
        return _dry_run(cfg)
    try:
        run_sweep(cfg, quiet=args.quiet, verbose=args.verbose or None,
                  argv=["python -m comparisons", *argv])
    except KeyboardInterrupt:
        print("interrupted: finished rows are stored; run the same command again to resume",
              file=sys.stderr)
        return 130
    if args.command == "main":
        from .report import write_report

        path = write_report(args.out, _judge(args))
        if not args.quiet:
            print(f"report written: {path}")
    return 0
