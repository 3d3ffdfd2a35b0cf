"""Exception classes. The CLI maps them to messages and exit codes in one place.

Every error that concerns a file names the file and the place in it: a JSON
pointer (RFC 6901) for glTF, a prim path for USD. ``str(error)`` is the
one-line message a user sees.
"""
from __future__ import annotations

from contextvars import ContextVar
from os import PathLike


class TweenkitError(Exception):
    """Base class of every error tweenkit raises on purpose."""


class UsageError(TweenkitError):
    """The caller asked for something impossible (bad option, bad value)."""


class BadValue(UsageError):
    """An option value that is not allowed, raised by the validators of :mod:`tweenkit.values`.

    ``name`` is where the value came from as the caller spells it (the field in
    backticks, which the CLI shows as its flag); ``problem`` says what was expected
    and what arrived ("must be a positive number, got 0"); ``entry`` is the item of
    a table-valued option (a rule code of ``severity``) or None. A caller that
    knows a better place (a ``pyproject.toml`` key) re-raises ``problem`` there.
    """

    def __init__(self, name: str, problem: str, entry: str | None = None, sep: str = " "):
        self.name, self.problem, self.entry, self.sep = name, problem, entry, sep
        super().__init__(str(self))

    def __str__(self) -> str:
        head = self.name if self.entry is None else f"{self.name} {self.entry}"
        return f"{head}{self.sep}{self.problem}"


class InputError(TweenkitError):
    """An input file is unreadable or invalid.

    ``file`` is the path as given, ``where`` a JSON pointer (``/accessors/3``)
    or a USD prim path; either may be empty when unknown.
    """

    def __init__(self, file: str | PathLike | None, where: str | None, message: str):
        self.file = str(file) if file is not None else ""
        self.where = where or ""
        self.message = message
        super().__init__(str(self))

    def __str__(self) -> str:
        parts = [p for p in (self.file, self.where) if p]
        return ": ".join(parts + [self.message])


class LimitError(InputError):
    """An input asks for more work than the limit allows (:mod:`tweenkit.budget`). Not a spec
    error: nothing about the file is wrong, and no rule explains or repairs it."""


class OutputError(TweenkitError):
    """An output could not be written; nothing was left behind."""


class MissingDependencyError(TweenkitError):
    """An optional module is needed for this job and is not installed."""


#: The input files the current work has opened, in order (see :func:`reading`).
_inputs: ContextVar[tuple] = ContextVar("tweenkit_inputs", default=())


def reading(path) -> None:
    """Record that the current work reads ``path``, so that running out of memory, which
    can strike anywhere, is still reported against the files involved (:func:`inputs`)."""
    names = _inputs.get()
    if str(path) not in names:
        _inputs.set(names + (str(path),))


def inputs(reset: bool = False) -> tuple:
    """The files :func:`reading` recorded in this context (and forget them when ``reset``)."""
    names = _inputs.get()
    if reset:
        _inputs.set(())
    return names
