"""Method registry with parametrised names such as ``ilmi[max_sdp=200]``.

A method label is ``name`` or ``name[key=value,...]`` (keys sorted in the canonical
label). Options are passed to :func:`lmi_sof.solve` except the *harness options*
below, which the harness interprets itself:

``max_n``
    Size cap: cases with more states are recorded as ``skipped`` (reason given).
``max_nvar``
    Cap on the number of gain entries ``m * p`` (same effect).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

__all__ = ["MethodSpec", "parse_method", "parse_methods", "format_value", "KNOWN_METHODS",
           "METHOD_GROUPS", "HARNESS_OPTIONS", "available"]

#: Every method the suite knows about, in display order.
KNOWN_METHODS = ("newton", "ilmi", "ilmi-vk", "anderson-moore", "levine-athans", "bfgs",
                 "trust-exact")

#: Options consumed by the harness, never passed to ``solve``.
HARNESS_OPTIONS = frozenset({"max_n", "max_nvar"})

#: Named method sets usable on the command line.
METHOD_GROUPS: dict[str, tuple[str, ...]] = {
    "all": ("newton", "ilmi[max_n=20]", "ilmi[accelerate=False,max_n=8,time_limit=10]",
            "ilmi-vk[max_n=20]", "anderson-moore",
            "levine-athans", "bfgs", "trust-exact"),
    "sweep": ("newton", "ilmi[max_n=20]", "bfgs", "anderson-moore"),
}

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
        Method name as registered in :func:`lmi_sof.available_methods`.
    options : dict
        All options from the label (harness options included).
    """

    name: str
    options: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        """Canonical label ``name[k1=v1,k2=v2]`` with sorted keys."""
        if not self.options:
            return self.name
        body = ",".join(f"{k}={format_value(v)}" for k, v in sorted(self.options.items()))
        return f"{self.name}[{body}]"

    @property
    def solve_options(self) -> dict:
        """Options passed on to :func:`lmi_sof.solve`."""
        return {k: v for k, v in self.options.items() if k not in HARNESS_OPTIONS}

    def skip_reason(self, n: int, m: int, p: int) -> str | None:
        """Why this method is not run on a case of size ``(n, m, p)``, or ``None``."""
        max_n = self.options.get("max_n")
        if max_n is not None and n > int(max_n):
            return f"size cap: n = {n} > max_n = {max_n}"
        max_nvar = self.options.get("max_nvar")
        if max_nvar is not None and m * p > int(max_nvar):
            return f"size cap: m*p = {m * p} > max_nvar = {max_nvar}"
        return None


def parse_method(label: str) -> MethodSpec:
    """Parse ``"name"`` or ``"name[k=v,...]"`` into a :class:`MethodSpec`.

    Raises
    ------
    ValueError
        Malformed label.
    """
    match = _LABEL.match(label)
    if not match:
        raise ValueError(f"malformed method label {label!r} (expected name or name[k=v,...])")
    name, body = match.group(1), match.group(2)
    options: dict = {}
    if body:
        for item in body.split(","):
            if not item.strip():
                continue
            if "=" not in item:
                raise ValueError(f"method option {item!r} in {label!r} is not key=value")
            key, value = item.split("=", 1)
            options[key.strip()] = _parse_value(value)
    return MethodSpec(name=name, options=options)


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


def parse_methods(items: list[str] | str) -> list[MethodSpec]:
    """Parse a list of labels or group names (comma-separated entries allowed)."""
    return expand_tokens(items, groups=METHOD_GROUPS.get, parse=parse_method,
                         key=lambda s: s.label)


def available() -> list[str]:
    """Methods registered in :mod:`lmi_sof` right now (empty list if it cannot be imported)."""
    try:
        import lmi_sof

        return list(lmi_sof.available_methods())
    except Exception:  # noqa: BLE001 - availability probe only
        return []
