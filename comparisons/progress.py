"""Progress of a sweep: header, per-run lines, a progress bar or plain lines, an honest ETA.

On a terminal: the header first, then a tqdm bar whose ETA comes from :class:`Estimator`
(per-run lines above it when asked). Elsewhere (CI, ``tee``, a pipe): one plain line
whenever every run of a case has finished, or at least every ``every`` seconds.

The ETA sums the *expected* durations of the runs left -- from earlier rows of the same
(case, method) when any are stored, else from the case size -- divides by the number of
concurrent jobs and rescales by how the finished runs compared with their expectation.
A rate-based ETA is far too low here, since the small cases finish first.
"""

from __future__ import annotations

import sys
import threading
import time
from collections import Counter

__all__ = ["Estimator", "Progress", "short", "fmt_duration"]


def short(text, width: int) -> str:
    """``text`` cut to ``width`` characters (an ellipsis marks the cut)."""
    text = str(text)
    return text if len(text) <= width else text[: width - 1] + "…"


def fmt_duration(seconds: float) -> str:
    """``42 s``, ``3 min 05 s``, ``1 h 02 min``."""
    if seconds != seconds or seconds == float("inf"):
        return "?"
    s = int(round(max(seconds, 0.0)))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"


class Estimator:
    """Expected wall time of each task and the ETA of the rest.

    Parameters
    ----------
    tasks : list of RunTask
    jobs : int
        Runs at once.
    history : dict, optional
        ``{(case, method): seconds}`` measured earlier (process wall time per run).
    """

    def __init__(self, tasks, jobs: int, history: dict | None = None):
        self.jobs = max(1, int(jobs))
        self.history = history or {}
        self.expected = {t.key: self.guess(t) for t in tasks}
        self.done_expected = 0.0
        self.left_expected = sum(self.expected.values())
        self.t0 = time.perf_counter()

    def guess(self, task) -> float:
        """Expected seconds of one run (measured before, else from the size)."""
        case0, method0 = task.case.split("[")[0], task.method.split("[")[0]
        known = None
        # this label, then the method under other options, then the case with other parameters
        for k in ((task.case, task.method), (task.case, method0), (case0, method0)):
            known = self.history.get(k)
            if known is not None:
                break
        limit = task.timeout + task.grace
        if known is not None and known == known:
            return float(min(max(known, 0.05), limit))
        n = float(task.identity.get("n") or 10)
        base = 0.5 + (n / 60.0) ** 3  # interpreter reuse + a cubic Lyapunov cost
        if task.method.split("[")[0].startswith("ilmi"):
            base *= 10.0
        return float(min(base, limit))

    def finished(self, key: str) -> None:
        e = self.expected.get(key, 0.0)
        self.done_expected += e
        self.left_expected = max(self.left_expected - e, 0.0)

    def eta(self) -> float:
        """Seconds left (``nan`` before anything finished)."""
        elapsed = time.perf_counter() - self.t0
        if self.done_expected <= 0:
            return self.left_expected / self.jobs
        # observed speed relative to the expectation, over every finished run
        scale = min(max(elapsed * self.jobs / self.done_expected, 0.1), 50.0)
        return self.left_expected * scale / self.jobs


class Progress:
    """Report a sweep's progress on ``stream`` (see the module docstring).

    Parameters
    ----------
    table : str
        Table name (line prefix).
    tasks : list of RunTask
    jobs : int
    history : dict
        Passed to :class:`Estimator`.
    quiet : bool
        Nothing at all.
    lines : bool or None
        Per-run lines (default: on a terminal only).
    every : float
        Seconds between plain progress lines when not on a terminal.
    """

    def __init__(self, table: str, tasks, jobs: int, *, history=None, quiet=False,
                 lines=None, every: float = 10.0, stream=None):
        self.stream = sys.stdout if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.quiet = quiet
        self.lines = (not quiet) and (self.tty if lines is None else lines)
        self.table, self.total = table, len(tasks)
        self.est = Estimator(tasks, jobs, history)
        self.left_per_case = Counter(t.case for t in tasks)
        self.every, self.last = every, time.perf_counter()
        self.n = 0
        self.bar = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._beat: threading.Thread | None = None

    def header(self, text: str) -> None:
        """Print the header line, then (on a terminal) start the bar below it."""
        if self.quiet:
            return
        print(f"[{self.table}] {text}", file=self.stream, flush=True)
        if self.total:
            print(f"[{self.table}] expected about {fmt_duration(self.est.eta())} "
                  f"with {self.est.jobs} job(s)", file=self.stream, flush=True)
        if not self.tty and not self.lines and self.total:
            self._beat = threading.Thread(target=self._heartbeat, daemon=True)
            self._beat.start()
        if self.tty and self.total:
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, unit="run", dynamic_ncols=True, leave=False,
                            file=self.stream,
                            bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} "
                                       "[{elapsed}{postfix}]")
            self.bar.set_postfix_str(f"ETA {fmt_duration(self.est.eta())}", refresh=True)

    def emit(self, text: str) -> None:
        if self.quiet:
            return
        with self._lock:
            if self.bar is not None:
                self.bar.write(text, file=self.stream)
            else:
                print(text, file=self.stream, flush=True)

    def _status(self, what: str) -> str:
        now = time.perf_counter()
        return (f"[{self.table}] {self.n}/{self.total} runs "
                f"({100 * self.n / max(self.total, 1):.0f}%), "
                f"{fmt_duration(now - self.est.t0)} elapsed, "
                f"ETA {fmt_duration(self.est.eta())} | {what}")

    def _heartbeat(self) -> None:
        """A plain line every ``every`` seconds without a finished run (long runs)."""
        while not self._stop.wait(min(1.0, self.every)):
            if time.perf_counter() - self.last >= self.every and self.n < self.total:
                self.last = time.perf_counter()
                self.emit(self._status("running"))

    def run_line(self, row: dict) -> None:
        """One line for a finished run (or a row written without running)."""
        if not self.lines:
            return
        J = row.get("J_check", row.get("J"))
        J = f"J={J:.6g}" if isinstance(J, float) else "J=-"
        t = row.get("time")
        t = f"{t:.3g} s" if isinstance(t, float) and t == t else "-"
        self.emit(f"{short(row['case'], 12):>12} | {short(row['method'], 24):<24} | "
                  f"s={row['start']} | {short(row.get('status', '?'), 19):<19} | "
                  f"{J:<14} | {t:>9} | nit={row.get('nit', '-')}")

    def finished(self, row: dict) -> None:
        """A run finished: update the ETA, the bar or the plain progress line."""
        self.n += 1
        self.est.finished(row.get("key", ""))
        self.run_line(row)
        case = row.get("case")
        self.left_per_case[case] -= 1
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.set_postfix_str(f"ETA {fmt_duration(self.est.eta())}", refresh=False)
            self.bar.update(1)
            return
        case_done = self.left_per_case[case] == 0
        now = time.perf_counter()
        if not self.lines and (case_done or now - self.last >= self.every or
                               self.n == self.total):
            self.last = now
            what = f"case {short(case, 24)} finished" if case_done else \
                f"last: {short(case, 16)} {short(row.get('method', ''), 24)}"
            self.emit(self._status(what))

    def close(self) -> None:
        self._stop.set()
        if self._beat is not None:
            self._beat.join(timeout=2)
            self._beat = None
        if self.bar is not None:
            self.bar.close()
            self.bar = None
