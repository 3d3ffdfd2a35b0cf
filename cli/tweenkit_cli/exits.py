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
