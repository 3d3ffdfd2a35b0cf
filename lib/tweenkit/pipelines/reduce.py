"""``tweenkit reduce``: load as every command loads, drop keys under the bounds, write.

:func:`run` takes a :class:`~tweenkit.pipelines.request.Request` whose options are
:class:`~tweenkit.operations.reduce.ReduceOptions`; :func:`reduce_file` is the work: :func:`tweenkit.pipelines.inputs.load_checked`
(repairs included), :func:`tweenkit.operations.reduce.reduce_scene` against the file
itself, then one atomic write (glTF or USD, by the target's extension). The
summary's notes lead with the repairs and end with the writer's.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tweenkit.io import save
from tweenkit.io.files.atomic import WriteResult
from tweenkit.errors import UsageError
from tweenkit.operations.compact import compact_scene
from tweenkit.formats import GLTF_SUFFIXES
from tweenkit.operations.input_storage import like_input, precisions, reduction_options
from tweenkit.operations.reduce import ReduceOptions, ReduceSummary, reduce_scene
from tweenkit.operations.repair import repair_notes
from tweenkit.pipelines.inputs import load_checked
from tweenkit.pipelines.request import Request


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


def run(request: Request, progress=None) -> Reduced:
    """The reduce pipeline (:func:`tweenkit.pipelines.request.run`): ``request.input`` reduced
    under its :class:`ReduceOptions` (angles in degrees, ``max_angle_deg``) into
    ``request.output`` (or over itself with ``in_place``). A ``report`` that names the input
    or the output is refused before any work (the caller writes the report from
    :meth:`Reduced.to_dict`)."""
    target = request.target()
    request.guard(target)
    return reduce_file(request.input, target, request.options, force=request.loading.force,
                       overwrite_inputs=request.in_place)


def reduce_file(input, output, options: ReduceOptions, *, force: bool = False,
                overwrite_inputs: bool = False) -> Reduced:
    """Reduce ``input`` into ``output`` under ``options``; ``force``: as :func:`load_checked`;
    ``overwrite_inputs``: ``output`` may be ``input``."""
    input, output = Path(input), Path(output)
    options = options.validated()
    if options.compact and output.suffix.lower() not in GLTF_SUFFIXES:
        raise UsageError(f"{output}: compact output is glTF (.glb or .gltf), not {output.suffix or 'no suffix'}")
    scene, repairs = load_checked(input, force=force)
    if options.compact:
        new, summary = compact_scene(scene, options)
    else:
        found = precisions(scene, output)
        new, summary = reduce_scene(scene, reduction_options(options, found))
        summary.options = options
        new, notes = like_input(scene, new, found, options=options, summary=summary, unchanged_if_bigger=True)
        summary.notes.extend(notes)
    summary.notes[:0] = repair_notes(repairs)
    written = save(new, output, overwrite_inputs=overwrite_inputs)
    return Reduced(input, output, summary, written)
