"""What USD (pxr) says while tweenkit reads or writes, captured instead of printed.

USD reports problems in two ways, and neither may reach tweenkit's stderr:

* **Tf diagnostics** (warnings, statuses, errors that are not raised into
  Python): printed by Tf to stderr unless a diagnostic delegate is
  registered. While a :class:`pxr.UsdUtils.CoalescingDiagnosticDelegate` is
  alive, usd-core 26.11 prints none of them (checked) and keeps them for us.
* **Raw C/C++ output**: a few places print with ``fprintf(stderr, ...)``,
  bypassing Tf (``failed call to posix_madvise(...)`` from ``ArchMemAdvise``
  on a crate file with a corrupt section table). The only way to catch that
  is at the file-descriptor level: fd 2 is pointed at an unlinked temporary
  file while a capture is active and restored afterwards.

:func:`captured` does both, around any block of pxr calls::

    with captured() as diag:
        layer = Sdf.Layer.FindOrOpen(path)
    notes += diag.notes("reading")          # harmless warnings, bounded
    diag.first_error()                      # for a one-line error message

Captures nest (the reader inside ``convert``): one process-wide session
redirects fd 2 once; each frame gets what arrived while it was the innermost
one, so nothing is reported twice. What a frame keeps is bounded
(:data:`KEEP` messages, each cut to :data:`MAX_CHARS`; the rest only counted),
so a flood of millions of lines costs a counter, not memory or a terminal.

Not covered: while fd 2 points at the temporary file, anything *else* the
process writes to stderr lands there too (another thread's output; lines with
ANSI escapes, a progress bar's, are dropped rather than reported), and a
crash inside pxr loses its last words with the file.
"""
from __future__ import annotations

import os
import re
import sys
import tempfile
import threading
from contextlib import contextmanager
from dataclasses import dataclass, field

#: Messages a frame keeps per severity; the rest are counted.
KEEP = 5
#: Characters kept of one message.
MAX_CHARS = 300
#: Bytes of raw stderr output read back per poll (the rest is only counted, up to SCAN_BYTES).
READ_BYTES = 64 * 1024
SCAN_BYTES = 256 * 1024 * 1024

_INTERNAL = re.compile(r"pxrInternal_v\d+_\d+_\d+__pxrReserved__(?:_+pegtl)?::")
#: Noise in Tf messages: "(instantiating stage on stage @a.usda@ <0x55f2...>)" and bare pointers.
_NOISE = re.compile(r"\s*\(instantiating stage on stage @[^@]*@ <0x[0-9a-fA-F]+>\)|\s*<0x[0-9a-fA-F]+>")
#: How Tf prints a diagnostic when no delegate is registered (also seen in raw output).
_TF_LINE = re.compile(r"^(Warning|Error|Coding Error|Runtime Error|Fatal Error|Status|Failed verification)"
                      r": in \S+ at line \d+ of \S+ -- (.*)$")
_SEVERITY = {"TF_DIAGNOSTIC_WARNING_TYPE": "warning", "TF_DIAGNOSTIC_STATUS_TYPE": "status"}


def one_line(text, limit: int = MAX_CHARS) -> str:
    """``text`` on one line, pxr's internal namespace removed, cut to ``limit`` characters."""
    text = str(text)[: limit * 20]
    text = " ".join(_NOISE.sub("", _INTERNAL.sub("", text)).split())
    return text if len(text) <= limit else text[: limit - 1] + "…"


@dataclass
class Diagnostics:
    """What USD said during one :func:`captured` frame.

    ``errors``, ``warnings`` and ``output`` (raw stderr lines that are not Tf
    diagnostics) keep at most :data:`KEEP` one-line messages each;
    ``more`` counts the ones not kept. Statuses are counted only.
    """

    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    output: list[str] = field(default_factory=list)
    more: int = 0
    _session: object = field(default=None, repr=False)

    def _add(self, kind: str, text: str) -> None:
        text = one_line(text)
        if not text:
            return
        bucket = {"error": self.errors, "warning": self.warnings, "output": self.output}.get(kind)
        if bucket is None or len(bucket) >= KEEP:
            self.more += 1
            return
        bucket.append(text)

    def poll(self) -> "Diagnostics":
        """Gather what has arrived so far (call before building a message from it)."""
        if self._session is not None:
            self._session.poll()
        return self

    @property
    def empty(self) -> bool:
        return not (self.errors or self.warnings or self.output or self.more)

    def first_error(self) -> str | None:
        """The first error USD reported, else the first raw output line, else the first warning."""
        for bucket in (self.errors, self.output, self.warnings):
            if bucket:
                return bucket[0]
        return None

    def notes(self, doing: str) -> list[str]:
        """One bounded note (or none) for the CLI's ``note:`` lines, e.g. ``doing="reading a.usdc"``."""
        kept = self.errors + self.warnings + self.output
        if not kept:
            return [f"USD reported {self.more} message(s) while {doing}"] if self.more else []
        total = len(kept) + self.more
        rest = f" (and {total - 1} more)" if total > 1 else ""
        return [f"USD reported {total} message(s) while {doing}; first: {kept[0]}{rest}"]


_TF_BLOCK = re.compile(r"Error in '[^']*' at line \d+ in file [^:]*: ")


def tf_error_text(exc) -> str:
    """The first message of a ``pxr.Tf.ErrorException`` on one line (it can hold thousands)."""
    text = str(exc)[:20000]
    blocks = [b.strip().strip("'").strip() for b in _TF_BLOCK.split(text)]
    blocks = [b for b in blocks if b]
    return one_line(blocks[0] if blocks else text)


class _Session:
    """The process-wide capture: fd 2 -> an unlinked temporary file, plus a Tf delegate."""

    def __init__(self):
        self.frames: list[Diagnostics] = []
        self.delegate = None
        try:
            from pxr import UsdUtils

            self.delegate = UsdUtils.CoalescingDiagnosticDelegate()
        except Exception:  # noqa: BLE001 - pxr missing or without the class: fd capture still works
            self.delegate = None
        self.file = None
        self.saved = None
        self.offset = 0
        self.partial = b""
        if not hasattr(os, "pread"):  # no positional reads (Windows): Tf's messages only
            return
        _flush_std()
        try:
            self.file = tempfile.TemporaryFile(prefix="tweenkit-usd-stderr-")
        except OSError:  # no temporary file possible: Tf's messages are still captured
            return
        try:
            self.saved = os.dup(2)
        except OSError:  # fd 2 was closed: it is closed again afterwards
            self.saved = None
        os.dup2(self.file.fileno(), 2)

    def close(self) -> None:
        try:
            self.poll()
        finally:
            if self.file is not None:
                _flush_std()
                if self.saved is not None:
                    os.dup2(self.saved, 2)
                    os.close(self.saved)
                else:
                    os.close(2)
                self.file.close()
            self.delegate = None

    def poll(self) -> None:
        top = self.frames[-1] if self.frames else None
        if self.delegate is not None:
            try:
                taken = self.delegate.TakeUncoalescedDiagnostics()
            except Exception:  # noqa: BLE001
                taken = []
            for d in taken:
                if top is None:
                    continue
                kind = _SEVERITY.get(str(getattr(d, "diagnosticCodeString", "")), "error")
                if kind == "status":
                    continue
                top._add(kind, getattr(d, "commentary", "") or "")
        self._read_raw(top)

    def _read_raw(self, top) -> None:
        if self.file is None:
            return
        _flush_std()
        fd = self.file.fileno()
        end = os.fstat(fd).st_size
        if end <= self.offset:
            return
        head = os.pread(fd, min(READ_BYTES, end - self.offset), self.offset)
        data = self.partial + head
        lines = data.split(b"\n")
        self.partial = b""
        if len(head) == end - self.offset:
            self.partial = lines.pop()[:MAX_CHARS * 4]  # an unterminated last line: wait for its end
            uncounted = 0
        else:
            lines.pop()  # cut by READ_BYTES: its newline is counted with the rest
            uncounted = _count_lines(fd, self.offset + len(head), end)
        self.offset = end
        if top is None:
            return
        for raw in lines:
            _add_raw(top, raw)
        top.more += uncounted


def _add_raw(frame: Diagnostics, raw: bytes) -> None:
    if b"\x1b" in raw:  # a terminal control sequence (a progress bar drawn meanwhile): not USD's
        return
    text = raw.decode("utf-8", "replace").strip()
    if not text:
        return
    m = _TF_LINE.match(text)
    if m:
        kind = "warning" if m.group(1) == "Warning" else ("status" if m.group(1) == "Status" else "error")
        if kind != "status":
            frame._add(kind, m.group(2))
        return
    frame._add("output", text)


def _count_lines(fd: int, start: int, end: int) -> int:
    n, pos = 0, start
    stop = min(end, start + SCAN_BYTES)
    while pos < stop:
        chunk = os.pread(fd, min(1 << 20, stop - pos), pos)
        if not chunk:
            break
        n += chunk.count(b"\n")
        pos += len(chunk)
    return n


def _flush_std() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, ValueError, OSError):
            pass


_lock = threading.RLock()
_session: _Session | None = None


@contextmanager
def captured():
    """Capture USD's diagnostics and raw stderr output for the block; yields :class:`Diagnostics`.

    fd 2 is restored when the outermost capture ends, whatever happens inside.
    """
    global _session
    with _lock:
        outer = _session is None
        if outer:
            _session = _Session()
        session = _session
        session.poll()  # what arrived before belongs to the enclosing frame
        frame = Diagnostics(_session=session)
        session.frames.append(frame)
        try:
            yield frame
        finally:
            try:
                session.poll()
            finally:
                session.frames.pop()
                if outer:
                    _session = None
                    session.close()
                frame._session = None
