"""Method labels such as ``ilmi[max_sdp=200]``, checked against the library's method table.

A method label is ``name`` or ``name[key=value,...]`` (keys sorted in the canonical
label). ``name`` must be a row of :func:`lmi_sof.method_info`; the options are checked
by that row's ``check_options`` before anything runs, except the *harness options*
below, which the harness interprets itself.

**Searches**: ``search[newton]``, ``search[bfgs,starts=2]`` -- the start portfolio of
:func:`lmi_sof.search` run with the local method named first (the table's method
``"search"`` with option ``local``). Further keys are the search's own options
(``starts``, ``seed``) or, when the search has no such option, the local method's
(``search[newton,tol=1e-9]``: Newton's ``tol``). A search is a *strategy*, not a
single run: the report compares searches with searches and single runs with single
runs (:mod:`comparisons.report`). A plain ``search`` is ``search[newton]``.

``max_n``
    Size cap: cases with more states are recorded as ``skipped`` (reason given).
``max_nvar``
    Cap on the number of gain entries ``m * p`` (same effect).
``max_start``
    Largest start index run (same effect for the others): the searches of ``main`` run
    at start 0 only (``search[newton,max_start=0]``), where every method has the same
    portfolio; at ``s >= 1`` a search would only add the common start gain to it, at the
    cost of a second search per case.

The method table is read through one function, :func:`method_table`; method groups
(``all``, ``sweep``) are built from it, so a method added to the library appears in
``all`` without a change here.
"""

from __future__ import annotations

import difflib
import importlib
import os
import re
from dataclasses import dataclass, field

__all__ = ["MethodSpec", "parse_method", "parse_methods", "format_value", "method_table",
           "method_names", "method_groups", "check_method", "display_rank", "ConfigError",
           "unavailable_methods",
           "HARNESS_OPTIONS", "DISPLAY_ORDER", "SDP_SIZE_CAP", "SEARCH", "MAIN_SEARCHES",
           "is_search", "search_label"]

#: Display order of the methods the harness knows well (others follow alphabetically).
DISPLAY_ORDER = ("newton", "ilmi", "ilmi-ls", "ilmi-vk", "anderson-moore", "levine-athans",
                 "bfgs", "trust-exact", "search")

#: The table's search strategy and the local methods it runs (harness labels search[m]).
SEARCH = "search"
#: Searches of the default comparison (``main``): Newton's and BFGS's, same portfolio, at
#: start 0 only (the budget of ``main``: 3-5 minutes on 2 cores).
MAIN_SEARCHES = ("search[newton,max_start=0]", "search[bfgs,max_start=0]")

#: Options consumed by the harness, never passed to ``solve``.
HARNESS_OPTIONS = frozenset({"max_n", "max_nvar", "max_start"})

#: State-dimension cap of the SDP methods in the ``all`` and ``sweep`` groups: one SDP
#: with n = 20 takes about 0.1-1 s, the count grows with n, and the budget is per run.
SDP_SIZE_CAP = 20

#: SDP methods the cap does not apply to: ``ilmi`` solves its phase-2 steps by Riccati
#: elimination (no SDP) and runs its phase-1 SDP only up to 40 states;
#: the per-run budget bounds the rest (the aircraft converges in ~15 s, the CRM in ~50 s).
UNCAPPED = ("ilmi",)


class ConfigError(ValueError):
    """A bad case, method, option or number on the command line (one-line message)."""


_LABEL = re.compile(r"^\s*([A-Za-z0-9_.\-]+)\s*(?:\[(.*)\])?\s*$")


def _parse_value(text: str):
    """Parse an option value: int, float, bool, None or string."""
    t = text.strip()
    low = t.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    for conv in (int, float):
        try:
            return conv(t)
        except ValueError:
            pass
    return t.strip("'\"")


def format_value(value) -> str:
    """Canonical text of an option value (inverse of the parser)."""
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return repr(value)
    return str(value)


@dataclass(frozen=True)
class MethodSpec:
    """One method with its options.

    Attributes
    ----------
    name : str
        Method name, a key of :func:`lmi_sof.method_info`.
    options : dict
        All options from the label (harness options included).
    """

    name: str
    options: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        """Canonical label ``name[k1=v1,k2=v2]`` with sorted keys (``search[local,k=v]``)."""
        opts = dict(self.options)
        head = []
        if self.name == SEARCH:
            head = [str(opts.pop("local", "newton"))]
        if not opts and not head:
            return self.name
        body = ",".join(head + [f"{k}={format_value(v)}" for k, v in sorted(opts.items())])
        return f"{self.name}[{body}]"

    @property
    def is_search(self) -> bool:
        """Whether this is the start-portfolio strategy (not a single run of a method)."""
        return self.name == SEARCH

    @property
    def variant(self) -> str:
        """The label without harness options: what the method computes (``ilmi[max_n=20]``
        and ``ilmi`` are one variant, ``ilmi[tau=1.0]`` another)."""
        return MethodSpec(self.name, self.solve_options).label

    @property
    def solve_options(self) -> dict:
        """Options passed on to :func:`lmi_sof.solve`.

        For a search, keys that are not the search's own go to its ``options`` (the local
        method's options).
        """
        opts = {k: v for k, v in self.options.items() if k not in HARNESS_OPTIONS}
        if self.name != SEARCH:
            return opts
        table = method_table()
        own = set(getattr(table.get(SEARCH), "options", {}) or {})
        out = {k: v for k, v in opts.items() if k in own or not own}
        out.setdefault("local", "newton")
        local = {k: v for k, v in opts.items() if own and k not in own}
        if local:
            out["options"] = {**(out.get("options") or {}), **local}
        return out

    def skip_reason(self, n: int, m: int, p: int, start: int | None = None) -> str | None:
        """Why this method is not run on a case of size ``(n, m, p)`` at ``start``, or None."""
        max_start = self.options.get("max_start")
        if max_start is not None and start is not None and start > int(max_start):
            return f"start cap: s = {start} > max_start = {max_start}"
        max_n = self.options.get("max_n")
        if max_n is not None and n > int(max_n):
            return f"size cap: n = {n} > max_n = {max_n}"
        max_nvar = self.options.get("max_nvar")
        if max_nvar is not None and m * p > int(max_nvar):
            return f"size cap: m*p = {m * p} > max_nvar = {max_nvar}"
        return None


def parse_method(label: str) -> MethodSpec:
    """Parse ``"name"`` or ``"name[k=v,...]"`` into a :class:`MethodSpec` (syntax only).

    Raises
    ------
    ConfigError
        Malformed label.
    """
    match = _LABEL.match(label)
    if not match:
        raise ConfigError(f"malformed label {label!r} (expected name or name[key=value,...])")
    name, body = match.group(1), match.group(2)
    options: dict = {}
    if body:
        for i, item in enumerate(body.split(",")):
            if not item.strip():
                continue
            if "=" not in item and name == SEARCH and i == 0:
                options["local"] = item.strip()  # search[bfgs,...]: the local method
                continue
            if "=" not in item:
                raise ConfigError(f"option {item.strip()!r} in {label!r} is not key=value")
            key, value = item.split("=", 1)
            if not key.strip():
                raise ConfigError(f"option {item.strip()!r} in {label!r} has no name")
            options[key.strip()] = _parse_value(value)
    return MethodSpec(name=name, options=options)


# ------------------------------------------------------------------ the method table
def preload_methods() -> None:
    """Import the modules named in ``COMPARISONS_PRELOAD`` (test-only methods)."""
    for mod in filter(None, os.environ.get("COMPARISONS_PRELOAD", "").split(",")):
        importlib.import_module(mod.strip())


def method_table() -> dict:
    """The library's method table, ``{name: MethodInfo}`` (:func:`lmi_sof.method_info`).

    The one place the harness asks the library which methods exist (the installed
    plug-ins of the entry-point group ``lmi_sof.methods`` included), what options they
    take (``.options``, ``.check_options``) and what they can do (``.capabilities``).
    """
    import lmi_sof

    preload_methods()
    return dict(lmi_sof.method_info())


def unavailable_methods() -> dict:
    """Installed plug-ins that failed to load, ``{name: reason}``.

    See :func:`lmi_sof.unavailable_methods`.
    """
    import lmi_sof

    preload_methods()
    return lmi_sof.unavailable_methods()


def display_rank(name: str) -> tuple:
    """Sort key of a method name (or label) in tables and legends.

    Searches come after every single run, ordered by their local method.
    """
    base = name.split("[")[0]
    variant = "" if name == base else name  # variants after the plain method
    if base == SEARCH and name != base:
        local = name[len(base) + 1:].split(",")[0].rstrip("]")
        sub = DISPLAY_ORDER.index(local) if local in DISPLAY_ORDER else len(DISPLAY_ORDER)
        return (DISPLAY_ORDER.index(SEARCH), f"{sub:03d}", variant)
    return (DISPLAY_ORDER.index(base), variant) if base in DISPLAY_ORDER else \
        (len(DISPLAY_ORDER), base, variant)


def is_search(label: str) -> bool:
    """Whether a method label is a search (the start portfolio), not a single run."""
    return str(label).split("[")[0] == SEARCH


def search_label(local: str) -> str:
    """``search[local]``."""
    return f"{SEARCH}[{local}]"


def method_names() -> list[str]:
    """Every method of the table, in display order."""
    return sorted(method_table(), key=display_rank)


def _capped(name: str, table: dict) -> str:
    caps = getattr(table[name], "capabilities", frozenset())
    capped = "needs_sdp_solver" in caps and name not in UNCAPPED
    return f"{name}[max_n={SDP_SIZE_CAP}]" if capped else name


def method_groups() -> dict[str, tuple[str, ...]]:
    """Named method sets built from the method table.

    ``all`` and ``main``: every single-run method, the SDP methods except :data:`UNCAPPED`
    capped at :data:`SDP_SIZE_CAP` states (every step of ``ilmi-ls``/``ilmi-vk`` is an SDP;
    they refuse more than 60 states themselves, so they meet the aircraft and the CRM only
    in ``heavy``, as ``unsupported`` rows), then the searches: ``main`` those of
    :data:`MAIN_SEARCHES` (Newton's and BFGS's, the like-with-like comparison of the
    strategy), ``all`` one per local method (also the group ``searches``); ``sweep``:
    Newton, ILMI and two baselines, and ``search[newton]``;
    ``heavy``: Newton (the time reference), ``ilmi``, ``ilmi[tau=1.0]`` (the classical
    splitting, to show what the adaptive one buys at scale) and ``ilmi-ls``, uncapped
    (``ilmi-vk``, the classic alternation, stalls at non-stationary points already on the
    small cases and is left out there); ``descent``: every method that needs no SDP
    solver.
    """
    table = method_table()
    names = sorted(table, key=display_rank)

    def sdp(n):
        return "needs_sdp_solver" in getattr(table[n], "capabilities", frozenset())

    single = [n for n in names if n != SEARCH]
    every = tuple(_capped(n, table) for n in single)
    searches = MAIN_SEARCHES if SEARCH in table else ()
    all_searches = tuple(search_label(m) for m in _search_locals(table)) if SEARCH in table \
        else ()
    sweep = [n for n in ("newton", "ilmi", "bfgs", "anderson-moore") if n in table]
    return {"all": every + all_searches, "main": every + searches,
            "sweep": tuple(_capped(n, table) for n in sweep) + searches[:1],
            "heavy": tuple(lab for lab in ("newton", "ilmi", "ilmi[tau=1.0]", "ilmi-ls")
                           if lab.split("[")[0] in table),
            "descent": tuple(n for n in single if not sdp(n)),
            "searches": all_searches}


def _search_locals(table) -> tuple:
    """The local methods the table's search accepts (its ``local`` option's choices)."""
    opt = getattr(table[SEARCH], "options", {}).get("local")
    return tuple(getattr(opt, "choices", None) or ("newton",))


def _suggest(word: str, choices) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_method(spec: MethodSpec, table: dict | None = None) -> MethodSpec:
    """Check a parsed label against the method table; returns it unchanged.

    Raises
    ------
    ConfigError
        Unknown method (with the closest name), unknown option or bad value (the
        library's :class:`lmi_sof.errors.OptionError` message), bad size cap.
    """
    from lmi_sof.errors import OptionError

    table = method_table() if table is None else table
    broken = unavailable_methods()
    if spec.name not in table and spec.name in broken:
        raise ConfigError(f"method {spec.name!r} is unavailable: {broken[spec.name]}")
    if spec.name not in table:
        raise ConfigError(f"unknown method {spec.name!r}{_suggest(spec.name, table)}; "
                          f"available: {', '.join(sorted(table, key=display_rank))}")
    for key in HARNESS_OPTIONS & set(spec.options):
        v = spec.options[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ConfigError(f"method {spec.label!r}: harness option {key} must be an "
                              f"integer >= 0, got {v!r}")
    try:
        opts = spec.solve_options
        table[spec.name].check_options(opts)
        if spec.is_search and opts.get("local") in table:
            # the local method's own options, checked against its schema now, not at run time
            table[opts["local"]].check_options(opts.get("options") or {})
    except (OptionError, TypeError, ValueError) as exc:
        raise ConfigError(f"method {spec.label!r}: {exc}") from None
    return spec


# ---------------------------------------------------------------------- lists
def _split_top(text: str) -> list[str]:
    """Split on commas that are not inside brackets."""
    out, depth, cur = [], 0, []
    for ch in text:
        if ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        if ch == "," and depth == 0:
            out.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    out.append("".join(cur))
    return [s.strip() for s in out if s.strip()]


def expand_tokens(items: list[str] | str, *, groups, parse, key) -> list:
    """Comma-separated names and group names -> parsed specs, first occurrence kept.

    ``groups(token)`` gives the names of a group (``None`` if ``token`` is not one),
    ``parse(name)`` the spec, ``key(spec)`` what makes two specs the same.
    """
    if isinstance(items, str):
        items = [items]
    seen, unique = set(), []
    for item in items:
        for tok in _split_top(item):
            names = groups(tok)
            for spec in (parse(n) for n in (names if names is not None else [tok])):
                if key(spec) not in seen:
                    seen.add(key(spec))
                    unique.append(spec)
    return unique


def parse_methods(items: list[str] | str, *, check: bool = True) -> list[MethodSpec]:
    """Parse labels or group names (comma-separated entries allowed), checked by default.

    Raises
    ------
    ConfigError
        A malformed label, unknown method or bad option (when ``check``).
    """
    groups = method_groups()
    specs = expand_tokens(items, groups=groups.get, parse=parse_method, key=lambda s: s.label)
    if check:
        table = method_table()
        for s in specs:
            check_method(s, table)
    return specs
