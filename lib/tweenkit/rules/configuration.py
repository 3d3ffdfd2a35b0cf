"""Rule configuration: ``ignore`` and ``only`` (codes or ``fnmatch`` patterns such as
``TWEENKIT_*``) and per-code severities, as :class:`RuleConfig`."""
from __future__ import annotations

import fnmatch
from dataclasses import dataclass, replace

from tweenkit.errors import BadValue
from tweenkit.rules.catalogue import CODES, RULES, RULES_BY_CODE
from tweenkit.rules.framework import LEVELS, Finding
from tweenkit.values import one_of, shown, shown_key

# ---------------------------------------------------------------------------------------------
# Configuration


def split_codes(value) -> tuple[str, ...]:
    """``"A,B"``, ``["A", "B,C"]`` or None -> ``("A", "B", "C")`` (upper-cased, blanks dropped)."""
    if value is None:
        return ()
    items = [value] if isinstance(value, str) else list(value)
    out = []
    for item in items:
        out += [p.strip().upper() for p in str(item).split(",") if p.strip()]
    return tuple(out)


def match_codes(pattern: str) -> list[str]:
    """Codes matching a code or fnmatch pattern (``TWEENKIT_*``), in rule order."""
    return [c for c in CODES if fnmatch.fnmatchcase(c, pattern.upper())]


def check_codes(patterns, what: str, entry: str | None = None) -> tuple[str, ...]:
    """Patterns that each match some code; :class:`BadValue` naming ``what`` (and ``entry``) otherwise."""
    patterns = split_codes(patterns)
    for p in patterns:
        if not match_codes(p):
            raise BadValue(what, f"unknown rule code {shown(p)}; `tweenkit rules` lists them", entry=entry, sep=": ")
    return patterns


def parse_severity(value, what: str = "`severity`") -> tuple[tuple[str, str], ...]:
    """``"A=warning,B=off"``, ``["A=warning"]``, ``{"A": "warning"}`` or ``[("A", "warning")]``
    -> ``(("A", "warning"), ...)``.

    A bad level is a :class:`BadValue` whose ``entry`` is its code; so is an unknown code
    given as a table key (``{"NOPE": "off"}``), as ``[tool.tweenkit.severity]`` gives them.
    """
    if value is None:
        return ()
    if not isinstance(value, (dict, str, list, tuple)):
        raise BadValue(what, f"must be a table of CODE = LEVEL or a list of \"CODE=LEVEL\", got {shown(value)}")
    if isinstance(value, dict):
        pairs = [(code, level, shown_key(code)) for code, level in value.items()]
    elif not isinstance(value, str) and all(isinstance(v, (tuple, list)) and len(v) == 2 for v in value):
        pairs = [(*v, None) for v in value]
    else:
        pairs = []
        for item in split_codes(value):
            code, eq, level = item.partition("=")
            if not eq:
                raise BadValue(what, f"expected CODE=LEVEL ({'|'.join(LEVELS)}), got {shown(item)}", sep=": ")
            pairs.append((code, level, None))
    out = []
    for code, level, entry in pairs:
        code = str(code).strip().upper()
        level = one_of(level, what, LEVELS, fold=str.lower, entry=entry or shown_key(code))
        check_codes([code], what, entry)
        out.append((code, level))
    return tuple(out)


@dataclass(frozen=True)
class RuleConfig:
    """Which rules run and at what severity.

    ``only`` (None: all) keeps the codes it matches; ``ignore`` drops the
    codes it matches; ``severity`` sets a level per code or pattern, in order
    (a later entry wins), and ``off`` drops the rule. Entries are codes or
    fnmatch patterns (``TWEENKIT_*``).
    """

    ignore: tuple = ()
    only: tuple | None = None
    severity: tuple = ()

    def level(self, code: str) -> str | None:
        """The effective severity of ``code``, or None when it is switched off."""
        if self.only is not None and not any(fnmatch.fnmatchcase(code, p) for p in self.only):
            return None
        if any(fnmatch.fnmatchcase(code, p) for p in self.ignore):
            return None
        rule = RULES_BY_CODE.get(code)
        level = rule.severity if rule is not None else "error"
        for pattern, lv in self.severity:
            if fnmatch.fnmatchcase(code, pattern):
                level = lv
        return None if level == "off" else level

    def apply(self, findings) -> list[Finding]:
        out = []
        for f in findings:
            lv = self.level(f.code)
            if lv is not None:
                out.append(f if lv == f.severity else replace(f, severity=lv))
        return out

    def enabled(self, rules=RULES):
        return [r for r in rules if self.level(r.code) is not None]


ALL_RULES = RuleConfig()


def make_config(ignore=None, only=None, severity=None) -> RuleConfig:
    """A validated :class:`RuleConfig` from CLI-style values (BadValue on unknown codes or levels)."""
    only_codes = check_codes(only, "`only`") if only is not None else ()
    return RuleConfig(check_codes(ignore, "`ignore`"), only_codes or None, parse_severity(severity))
