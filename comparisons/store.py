"""The long-form results store: one row per case x method x start, traces, manifest.

Layout of one table directory (``<out>/<table>/``)::

    runs.parquet, runs.csv   the long-form table (CSV always; parquet if pyarrow works)
    traces.parquet           per-iteration traces, column ``key`` joins to runs (CSV fallback)
    manifest.json            versions, git SHA, machine, BLAS threads, command line
    pending/rows/KEY.json    rows finished since the last consolidation (atomic writes)
    pending/traces/KEY.*     their traces

Every finished run is written at once as its own file (write to a temporary name,
then :func:`os.replace`), so an interrupted sweep loses nothing;
:meth:`Store.consolidate` folds pending files into the tables. Resume skips every
key already present. The key hashes case name, case-data hash, method label,
start, seed and :func:`code_version`.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import platform
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["Store", "code_version", "run_key", "HARNESS_VERSION", "IDENTITY",
           "write_atomic", "thin_trace", "MAX_TRACE_ROWS"]

#: Bump when the meaning of a row changes (forces re-runs).
HARNESS_VERSION = "1"

#: Traces longer than this are thinned (first rows, log-spaced rows, last row kept).
MAX_TRACE_ROWS = 1000

#: Identity columns: (case, method, start, seed) is unique in ``runs``.
IDENTITY = ("case", "method", "start", "seed")

_ROOT = Path(__file__).resolve().parent.parent


def code_version() -> str:
    """Hash of the solver code: ``lmi_sof`` sources outside ``models/`` plus the harness version.

    Model data enter the key through the case-data hash instead, so editing one
    model does not invalidate the runs of the others.
    """
    import lmi_sof

    pkg = Path(lmi_sof.__file__).resolve().parent
    h = hashlib.sha256(f"{lmi_sof.__version__}|{HARNESS_VERSION}".encode())
    for path in sorted(pkg.rglob("*.py")):
        rel = path.relative_to(pkg).as_posix()
        if rel.startswith("models/"):
            continue
        h.update(rel.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:12]


def run_key(case: str, case_hash: str, method: str, start: int, seed: int, code: str) -> str:
    """Resume key of one run (16 hex digits)."""
    text = json.dumps([case, case_hash, method, int(start), int(seed), code])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and :func:`os.replace`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _parquet_ok() -> bool:
    try:
        import pyarrow  # noqa: F401

        return True
    except ImportError:
        return False


def _clean_trace(df: pd.DataFrame) -> pd.DataFrame:
    """Numeric columns as float64, everything else as string (parquet-safe across methods)."""
    out = {}
    for col in df.columns:
        s = df[col]
        if pd.api.types.is_bool_dtype(s) or pd.api.types.is_numeric_dtype(s):
            out[str(col)] = pd.to_numeric(s, errors="coerce").astype("float64")
            continue
        notna = s[s.notna()]
        if all(isinstance(v, (bool, int, float, np.number)) for v in notna):
            out[str(col)] = pd.to_numeric(s, errors="coerce").astype("float64")
        else:
            out[str(col)] = pd.Series(["" if (v is None or (isinstance(v, float) and v != v))
                                       else str(v) for v in s], index=s.index, dtype=object)
    return pd.DataFrame(out)


def thin_trace(df: pd.DataFrame, max_rows: int = MAX_TRACE_ROWS) -> pd.DataFrame:
    """At most ``max_rows`` rows per run: the first ``max_rows // 4``, then log-spaced, last.

    Convergence plots use log axes, so log spacing keeps their shape; the ``k``
    column keeps the true iteration index.
    """
    if "key" not in df or len(df) <= max_rows:
        return df
    parts = []
    for _, g in df.groupby("key", sort=False):
        n = len(g)
        if n <= max_rows:
            parts.append(g)
            continue
        head = max_rows // 4
        tail = np.unique(np.geomspace(head, n - 1, max_rows - head).astype(int))
        idx = np.unique(np.concatenate([np.arange(head), tail, [n - 1]]))
        parts.append(g.iloc[idx])
    return pd.concat(parts, ignore_index=True)


class Store:
    """Results of one table directory.

    Parameters
    ----------
    path : str or Path
        The table directory (created on first write).
    """

    def __init__(self, path):
        self.path = Path(path)

    # --------------------------------------------------------------- paths
    @property
    def pending_rows(self) -> Path:
        return self.path / "pending" / "rows"

    @property
    def pending_traces(self) -> Path:
        return self.path / "pending" / "traces"

    # --------------------------------------------------------------- write
    def add(self, row: dict, trace: pd.DataFrame | None = None) -> None:
        """Record one finished run at once (atomic; trace first, then row)."""
        key = row["key"]
        row = {**row, "finished_at": _dt.datetime.now(_dt.timezone.utc).isoformat()}
        if trace is not None and len(trace):
            df = _clean_trace(pd.DataFrame(trace))
            df.insert(0, "key", key)
            df = thin_trace(df)
            if _parquet_ok():
                import io

                buf = io.BytesIO()
                df.to_parquet(buf, index=False)
                write_atomic(self.pending_traces / f"{key}.parquet", buf.getvalue())
            else:
                write_atomic(self.pending_traces / f"{key}.csv",
                             df.to_csv(index=False).encode())
        write_atomic(self.pending_rows / f"{key}.json",
                     json.dumps(row, default=_json_default).encode())

    def consolidate(self) -> None:
        """Fold pending rows and traces into ``runs`` and ``traces``, then delete them.

        Rows are de-duplicated on :data:`IDENTITY` keeping the newest, so a re-run
        with new code replaces the old row.
        """
        rows = [json.loads(p.read_text()) for p in sorted(self.pending_rows.glob("*.json"))]
        tr_files = sorted(self.pending_traces.glob("*.*")) if self.pending_traces.exists() else []
        if not rows and not tr_files:
            return
        runs = self.load_runs(include_pending=False)
        if rows:
            runs = pd.concat([runs, pd.DataFrame(rows)], ignore_index=True) if len(runs) \
                else pd.DataFrame(rows)
            runs = runs.sort_values("finished_at").drop_duplicates(list(IDENTITY), keep="last")
            runs = _order(runs)
        traces = self.load_traces(include_pending=True)
        if len(traces) and len(runs):
            traces = traces[traces["key"].isin(set(runs["key"]))]
        self._write_table("runs", runs)
        if len(traces):
            self._write_table("traces", thin_trace(traces), csv_too=False)
        for p in [*self.pending_rows.glob("*.json"), *tr_files]:
            p.unlink(missing_ok=True)

    def _write_table(self, name: str, df: pd.DataFrame, csv_too: bool = True) -> None:
        df = df.reset_index(drop=True)
        wrote_parquet = False
        if _parquet_ok():
            import io

            buf = io.BytesIO()
            try:
                df.to_parquet(buf, index=False)
                write_atomic(self.path / f"{name}.parquet", buf.getvalue())
                wrote_parquet = True
            except Exception as exc:  # noqa: BLE001 - fall back to CSV
                print(f"warning: {name}.parquet not written ({exc}); CSV instead",
                      file=sys.stderr)
                wrote_parquet = False
        if csv_too or not wrote_parquet:
            write_atomic(self.path / f"{name}.csv", df.to_csv(index=False).encode())
        elif (self.path / f"{name}.csv").exists():  # stale fallback from an earlier run
            (self.path / f"{name}.csv").unlink()

    # ---------------------------------------------------------------- read
    def load_runs(self, include_pending: bool = True) -> pd.DataFrame:
        """The runs table (with rows not yet consolidated when ``include_pending``)."""
        frames = []
        pq, csv = self.path / "runs.parquet", self.path / "runs.csv"
        if pq.exists() and _parquet_ok():
            frames.append(pd.read_parquet(pq))
        elif csv.exists():
            frames.append(pd.read_csv(csv, keep_default_na=False, na_values=["", "nan", "NaN"]))
        if include_pending and self.pending_rows.exists():
            rows = [json.loads(p.read_text()) for p in sorted(self.pending_rows.glob("*.json"))]
            if rows:
                frames.append(pd.DataFrame(rows))
        frames = [f for f in frames if len(f)]
        if not frames:
            return pd.DataFrame()
        df = pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]
        if "finished_at" in df:
            df = df.sort_values("finished_at").drop_duplicates(list(IDENTITY), keep="last")
        return _order(df)

    def load_traces(self, include_pending: bool = True) -> pd.DataFrame:
        """All per-iteration traces (column ``key`` joins to the runs table)."""
        frames = []
        pq, csv = self.path / "traces.parquet", self.path / "traces.csv"
        if pq.exists() and _parquet_ok():
            frames.append(pd.read_parquet(pq))
        elif csv.exists():
            frames.append(pd.read_csv(csv))
        if include_pending and self.pending_traces.exists():
            for p in sorted(self.pending_traces.glob("*.*")):
                frames.append(pd.read_parquet(p) if p.suffix == ".parquet" else pd.read_csv(p))
        frames = [f for f in frames if len(f)]
        if not frames:
            return pd.DataFrame()
        df = _clean_trace(pd.concat(frames, ignore_index=True))
        return df.drop_duplicates(["key", "k"], keep="last") if "k" in df else df

    def finished_keys(self) -> set[str]:
        """Keys of every stored run (consolidated or pending)."""
        runs = self.load_runs()
        return set(runs["key"]) if len(runs) else set()

    # ------------------------------------------------------------ manifest
    def write_manifest(self, argv: list[str], settings: dict) -> dict:
        """Write ``manifest.json`` (merging the run history of earlier invocations)."""
        path = self.path / "manifest.json"
        old = json.loads(path.read_text()) if path.exists() else {}
        man = environment()
        man["settings"] = settings
        man["invocations"] = [*old.get("invocations", []),
                              {"argv": argv, "date": man["date"], "git": man["git"]}][-20:]
        write_atomic(path, json.dumps(man, indent=2, default=_json_default).encode())
        return man

    def manifest(self) -> dict:
        """The stored manifest (empty dict if none)."""
        path = self.path / "manifest.json"
        return json.loads(path.read_text()) if path.exists() else {}


_FIRST = ["key", "case", "family", "n", "m", "p", "method", "start", "seed", "status",
          "reason", "J", "J_check", "stable", "abscissa", "bound", "lqr", "lqg", "time",
          "wall", "nit", "nlyap", "nsdp", "nfev", "timeout"]


def _order(df: pd.DataFrame) -> pd.DataFrame:
    cols = [c for c in _FIRST if c in df.columns] + [c for c in df.columns if c not in _FIRST]
    return df[cols].reset_index(drop=True)


def _json_default(obj):
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], cwd=_ROOT, capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def _versions() -> dict:
    from importlib import metadata

    out = {"python": sys.version.split()[0]}
    for name in ("lmi_sof", "numpy", "scipy", "pandas", "pyarrow", "matplotlib", "cvxpy",
                 "clarabel", "control", "dask", "distributed", "tqdm"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def _blas() -> dict:
    from .runner import THREAD_ENV

    info: dict = {"child_env": dict(THREAD_ENV)}
    try:
        from threadpoolctl import threadpool_info

        info["threadpoolctl"] = threadpool_info()
        return info
    except ImportError:
        pass
    try:
        cfg = np.show_config(mode="dicts")
        deps = cfg.get("Build Dependencies", {})
        info["numpy_blas"] = {k: {kk: v.get(kk) for kk in ("name", "version")}
                              for k, v in deps.items() if k in ("blas", "lapack")}
    except Exception as exc:  # noqa: BLE001
        info["numpy_blas"] = f"unavailable: {exc}"
    info["parent_env"] = {k: os.environ.get(k) for k in THREAD_ENV}
    return info


def environment() -> dict:
    """Provenance: date, versions, git SHA and dirty flag, machine, BLAS threads, code version."""
    sha = _git("rev-parse", "HEAD")
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no"))
    return {
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "git": {"sha": sha, "dirty": dirty},
        "code_version": code_version(),
        "harness_version": HARNESS_VERSION,
        "versions": _versions(),
        "machine": {"hostname": socket.gethostname(), "platform": platform.platform(),
                    "processor": platform.processor() or platform.machine(),
                    "cpu_count": os.cpu_count()},
        "blas": _blas(),
    }
