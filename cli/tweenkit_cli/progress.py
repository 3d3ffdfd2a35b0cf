"""Progress bars of the batch commands: rich bars on stderr, only when stderr is a terminal
and ``--quiet`` is not given, started when the pipeline first reports progress (a pipeline
asks for a task only for work worth a bar: two or more files, or plots)."""
from __future__ import annotations

import sys
from contextlib import contextmanager

from .render import messages


def _stderr_is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


class BatchProgress:
    """The ``progress(stage)`` factory a pipeline takes (:func:`tweenkit.pipelines.request.run`):
    each stage's callback draws its own bar; the bars start at the first update."""

    def __init__(self, live: bool):
        self._live = live
        self._bar = None
        self._tasks: dict[str, int] = {}

    @property
    def enabled(self) -> bool:
        """Whether a bar was drawn."""
        return self._bar is not None

    def task(self, label: str):
        """A ``progress(done, total, item)`` callback for one stage, or ``None`` when disabled."""
        if not self._live:
            return None

        def update(done, total, item):
            bar = self._started()
            if label not in self._tasks:
                self._tasks[label] = bar.add_task(label, total=total)
            bar.update(self._tasks[label], total=total, completed=done)

        return update

    def _started(self):
        if self._bar is None:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            from .render import text_console

            console = text_console(sys.stderr, soft_wrap=False)
            self._bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TimeElapsedColumn(), TimeRemainingColumn(), console=console, transient=True)
            self._bar.start()
        return self._bar

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()


@contextmanager
def progress_bars(quiet: bool):
    """A :class:`BatchProgress`: live bars on stderr when stderr is a terminal and not ``quiet``;
    otherwise callbacks that are ``None`` (nothing is drawn)."""
    bars = BatchProgress(not quiet and _stderr_is_tty())
    try:
        yield bars
    finally:
        bars.close()


def finished_line(command: str, files: int, stats, shown: bool) -> None:
    """``check: 44 file(s) in 5.0 s on 2 worker processes`` on stderr, after a progress bar was shown."""
    if shown:
        messages([f"{command}: {stats.describe(files, 'file')}"])
