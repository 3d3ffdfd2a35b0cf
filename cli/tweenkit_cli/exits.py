"""Exit codes, defined once (CONTRIBUTING.md): 0 success; 1 findings over a threshold
(``check``, ``gimbal``, ``compare``, a missed ``reduce`` bound); 2 a usage error or an
unreadable or invalid input. A batch exits with the worst code of its files."""
from __future__ import annotations

OK, FINDINGS, USAGE = 0, 1, 2

#: A batch file's status -> its exit code (``check``'s FileResult statuses).
BY_STATUS = {"passed": OK, "failed": FINDINGS, "error": USAGE}


def worst(statuses) -> int:
    """The exit code of a batch: the worst of its files' statuses (2, then 1, then 0)."""
    return max((BY_STATUS[s] for s in statuses), default=OK)


class Verdict(int):
    """An exit code with the reason for it: what a command returns for exit 1 (exit 2 comes
    with its error line: the boundary's, or a batch's one per bad file).
    :func:`tweenkit_cli.app.main`, the one place codes leave the CLI, prints ``reason`` as
    one line on stderr whatever ``-o``, ``--format`` or ``--quiet`` say, so no failure is
    silent. An ``int``, so callers that compare codes keep working."""

    reason: str

    def __new__(cls, code: int, reason: str):
        self = super().__new__(cls, code)
        self.reason = reason
        return self


def failed(reason: str) -> Verdict:
    """Exit 1 because of ``reason`` (one line: the limit, what exceeded it, where)."""
    return Verdict(FINDINGS, reason)


def batch(statuses, what: str) -> int:
    """The exit code of a batch (:func:`worst`): 2 when a file could not be read (its error line
    already says why, one per file), else 1 with the reason ``N of M file(s) failed: what``."""
    statuses = list(statuses)
    code = worst(statuses)
    if code != FINDINGS:
        return code
    return failed(f"{statuses.count('failed')} of {len(statuses)} file(s) failed" + (f": {what}" if what else ""))


def listed(names, shown: int = 3) -> str:
    """The first ``shown`` of ``names`` (repeats dropped), and how many more: a reason stays one line."""
    names = list(dict.fromkeys(map(str, names)))
    return ", ".join(names[:shown]) + (f", and {len(names) - shown} more" if len(names) > shown else "")
