"""``tweenkit reduce``: load as every command loads, drop keys under the bounds, write.

:func:`reduce_file` is the whole command: :func:`tweenkit.pipelines.inputs.load_checked`
(repairs included), :func:`tweenkit.operations.reduce.reduce_scene` against the file
itself, then one atomic write (glTF or USD, by the target's extension). The
summary's notes lead with the repairs and end with the writer's.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tweenkit.errors import UsageError
from tweenkit.io import save
from tweenkit.io.files.atomic import WriteResult
from tweenkit.operations.reduce import ReduceOptions, ReduceSummary, reduce_scene
from tweenkit.operations.repair import repair_notes
from tweenkit.pipelines.inputs import load_checked


@dataclass
class Reduced:
    """What :func:`reduce_file` did: the reduction summary (notes included) and what was written."""

    input: Path
    output: Path
    summary: ReduceSummary
    written: WriteResult

    @property
    def notes(self) -> list[str]:
        return list(self.summary.notes) + list(self.written.notes)

    def to_dict(self) -> dict:
        """The ``--report`` document: input, output, then :meth:`ReduceSummary.to_dict`."""
        return {"input": str(self.input), "output": str(self.output), **self.summary.to_dict()}


def reduce_file(input, output, options: ReduceOptions, *, force: bool = False, overwrite_inputs: bool = False,
                report=None) -> Reduced:
    """Reduce ``input`` into ``output`` under ``options`` (see :class:`ReduceOptions`; angles in
    degrees, ``max_angle_deg``). ``report``: a path the caller will write the report to; refused here, before
    any work, when it names the input or the output. ``force``: as :func:`load_checked`."""
    input, output = Path(input), Path(output)
    if report is not None and Path(report).resolve() in (input.resolve(), output.resolve()):
        raise UsageError(f"`report` {report}: names the input or the output; give another file")
    options = options.validated()
    scene, repairs = load_checked(input, force=force)
    new, summary = reduce_scene(scene, options)
    summary.notes[:0] = repair_notes(repairs)
    written = save(new, output, overwrite_inputs=overwrite_inputs)
    return Reduced(input, output, summary, written)
