"""``tweenkit resample``: one pipeline for one file and for a tree of files.

:func:`run` takes a :class:`~tweenkit.pipelines.request.Request` whose options are a
:class:`ResampleJob`. :func:`resample_file` is the whole job for one file: load (as
every command loads, :func:`tweenkit.pipelines.inputs.load_checked`), resample onto the
frame grid, optionally reduce and measure against the *source*, write. For a folder,
a pattern or several inputs, :func:`resample_item` (the same function as its own
transaction, errors as results) is mapped over the tree with the batch runner
(:mod:`tweenkit.parallel.batch`), mirroring the input folders below the output folder.
"""
from __future__ import annotations

import glob as _glob
import os
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

from tweenkit.errors import InputError, OutputError, TweenkitError, UsageError
from tweenkit.io import USD_SUFFIXES, save
from tweenkit.io.files.atomic import transaction
from tweenkit.operations.repair import repair_notes
from tweenkit.operations.resample import (
    DEFAULTS,
    ResampleOptions,
    ResampleSummary,
    resample,
)
from tweenkit.pipelines.inputs import expand, load_checked
from tweenkit.pipelines.request import Request

if TYPE_CHECKING:  # reduce, the metrics and the batch runner are imported when a job asks for them
    from tweenkit.parallel.batch import BatchStats
    from tweenkit.io.files.atomic import WriteResult
    from tweenkit.measurement.metrics import Report
    from tweenkit.model.scene import Scene
    from tweenkit.operations.reduce import ReduceOptions, ReduceSummary
    from tweenkit.operations.repair import Repair


@dataclass(frozen=True)
class ResampleJob:
    """The options of the resample pipeline (:func:`run`), every knob with its unit.

    options: the grid and method (:class:`~tweenkit.operations.resample.ResampleOptions`).
    reduce: then drop redundant frames within these bounds *of the source curves*
    (:class:`~tweenkit.operations.reduce.ReduceOptions`), or None. measure: also measure
    the result against the source (the request's ``report``), with ``shell_distance``
    (scene units; None: the size of what each node moves). write_orient, flatten: for USD
    outputs only (:func:`tweenkit.io.usd.write.save_usd`). suffix: the container of every
    output of a tree (``.glb`` or ``.gltf``; None: each input's own). How inputs are read and where
    outputs go are the :class:`~tweenkit.pipelines.request.Request`'s.
    """

    options: ResampleOptions = DEFAULTS
    reduce: ReduceOptions | None = None
    measure: bool = False
    shell_distance: float | None = None
    write_orient: bool = False
    flatten: bool = False
    suffix: str | None = None

    def validated(self) -> "ResampleJob":
        """The same job with its options validated (UsageError naming the field otherwise)."""
        reduce = self.reduce.validated() if self.reduce is not None else None
        return replace(self, options=self.options.validated(), reduce=reduce)

    def save_options(self, output) -> dict:
        """Keyword options for :func:`tweenkit.io.save` of ``output``; UsageError when a USD
        option is set for an output that is not USD."""
        given = [name for name, on in (("`write_orient`", self.write_orient), ("`flatten`", self.flatten)) if on]
        if not given:
            return {}
        if Path(output).suffix.lower() not in USD_SUFFIXES:
            raise UsageError(f"{' and '.join(given)} only apply to USD output (.usd, .usda, .usdc, .usdz), "
                             f"not {Path(output).name}")
        return {"write_orient": self.write_orient, "flatten": self.flatten}


@dataclass
class Resampled:
    """What :func:`resample_file` did: the source and written scenes, the resample summary,
    the repairs made, the reduction summary (or None), the error report against the source
    (or None) and the write result (files and notes)."""

    source: Scene
    scene: Scene
    summary: ResampleSummary
    repairs: list[Repair]
    reduced: ReduceSummary | None
    report: Report | None
    written: WriteResult


#: Containers ``--suffix`` may choose for a resampled tree.
TREE_SUFFIXES = (".glb", ".gltf")


@dataclass
class ResampleResult:
    """One file of a resampled tree. ``status`` is ``"ok"`` or ``"error"``; ``message`` is the
    error (one line), or ``None``. Counts are over the resampled animations. With a reduction,
    ``reduced_keys`` is the key count written and ``bound_met`` whether every channel kept its bound."""

    input: str
    output: str | None
    status: str
    message: str | None = None
    animations: int = 0
    channels: int = 0
    keys_in: int = 0
    keys_out: int = 0
    fps: float | None = None
    method: str | None = None
    notes: list[str] = field(default_factory=list)
    reduced_keys: int | None = None
    bound_met: bool | None = None


def check_suffix(suffix) -> str | None:
    if suffix is None:
        return None
    s = str(suffix).strip().lower()
    s = s if s.startswith(".") else "." + s
    if s not in TREE_SUFFIXES:
        raise UsageError(f"`suffix` must be one of {', '.join(TREE_SUFFIXES)}, got {suffix!r}")
    return s


def _root_of(item: str) -> Path | None:
    """The folder an input's files are mirrored relative to: the folder itself, the fixed part of a
    pattern, or (for a named file) ``None`` (it goes to the top of the output folder)."""
    p = Path(item)
    if p.is_dir():
        return p
    if _glob.has_magic(str(item)) and not p.exists():  # an existing file named "[a].glb" is no pattern
        fixed = []
        for part in p.parts:
            if _glob.has_magic(part):
                break
            fixed.append(part)
        return Path(*fixed) if fixed else Path(".")
    return None


def plan_tree(inputs, outdir, suffix: str | None = None) -> tuple[list[tuple[Path, Path]], list[ResampleResult]]:
    """Output path for every input file, mirroring each input folder below ``outdir``.

    A folder's files keep their path relative to it; a pattern's, relative
    to its fixed leading folders (``assets/**/*.glb`` -> below ``assets``);
    a named file goes to the top of ``outdir``. ``suffix`` (``.glb`` or
    ``.gltf``) picks the container; by default each output keeps its input's
    extension. ``outdir`` may not be an input folder or lie inside one
    (UsageError: a second run would take the outputs for inputs).

    Returns the ``(input, output)`` pairs sorted by input path, and error
    results: inputs that name no file, outputs that two inputs would both
    write (the first in path order keeps it), and outputs that would replace
    an input of the batch.
    """

    suffix = check_suffix(suffix)
    out_root = Path(outdir)
    out_abs = _abs(out_root)
    chosen: dict[str, tuple[Path, Path]] = {}
    errors: list[ResampleResult] = []
    for item in inputs:
        root = _root_of(str(item))
        if root is not None and Path(item).is_dir():
            r = _abs(root)
            if out_abs == r or r in out_abs.parents:
                raise UsageError(f"-o {outdir}: the output folder is {'the' if out_abs == r else 'inside the'} "
                                 f"input folder {item}; choose a folder outside it")
        files, missing = expand([item])
        errors += [ResampleResult(e.file, None, "error", str(e)) for e in missing]
        for f in files:
            rel = Path(f.name) if root is None else Path(os.path.relpath(f, root))
            if not rel.parts or rel.parts[0] == "..":
                rel = Path(f.name)
            target = out_root / rel
            if suffix is not None:
                target = target.with_suffix(suffix)
            chosen.setdefault(str(f), (f, target))
    pairs = [chosen[k] for k in sorted(chosen)]
    inputs_abs = {_key(src): src for src, _ in pairs}
    kept, taken = [], {}
    for src, dst in pairs:
        key = _key(dst)
        if key in inputs_abs:
            errors.append(ResampleResult(str(src), str(dst), "error",
                                         f"{src}: refusing to overwrite the input {inputs_abs[key]} with its "
                                         "output; choose another output folder"))
        elif key in taken:
            errors.append(ResampleResult(str(src), str(dst), "error",
                                         f"{src}: output {dst} is also the output of {taken[key]}; "
                                         "rename one of them or choose a `suffix`"))
        else:
            taken[key] = src
            kept.append((src, dst))
    return kept, errors


def _abs(p) -> Path:
    return Path(os.path.abspath(p))


def _key(p) -> str:
    return os.path.normcase(os.path.abspath(p))


def run(request: Request, progress=None) -> "Resampled | ResampledTree":
    """The resample pipeline (:func:`tweenkit.pipelines.request.run`): one input file into
    ``request.output`` (or over itself with ``in_place``), or, for a folder, a glob pattern
    or several inputs (:func:`is_tree`), every file below the folder ``request.output``."""
    if is_tree(request.inputs):
        return _tree(request, progress)
    if request.options.suffix is not None:
        raise UsageError("`suffix` is for a folder, a pattern or several inputs; "
                         "for one file the `output` extension picks the container")
    target = request.target()
    job = request.options
    job.save_options(target)  # a USD option for a glTF output: refused before the work
    request.guard(target)
    job = replace(job, measure=request.report is not None)
    return resample_file(request.input, target, job, request.loading.force, request.in_place)


def is_tree(inputs) -> bool:
    """True when the inputs are a folder, a glob pattern or several inputs (the tree mode).
    A file that exists is a file, even named ``[a].glb``."""
    inputs = list(inputs)
    one = Path(inputs[0]) if len(inputs) == 1 else None
    return one is None or one.is_dir() or (_glob.has_magic(str(one)) and not one.exists())


def resample_file(src, dst, job: ResampleJob = ResampleJob(), force: bool = False,
                  overwrite_inputs: bool = False) -> Resampled:
    """Resample ``src`` into ``dst`` as ``job`` says: load (as every command loads; ``force``:
    :func:`~tweenkit.pipelines.inputs.load_checked`), resample, reduce against the source,
    measure against the source, write (``overwrite_inputs``: ``dst`` may be ``src``). Raises
    for a bad input."""

    src, dst = Path(src), Path(dst)
    scene, repairs = load_checked(src, force=force)
    new, summary = resample(scene, job.options)
    summary.notes[:0] = repair_notes(repairs)
    reduced = None
    found = {}
    if scene.format == "gltf":   # a meshopt-compressed input's new tracks stay compressed
        from tweenkit.operations.input_storage import like_input, precisions, reduction_options

        found = precisions(scene, dst)
    if job.reduce is not None:
        # The guarantee is relative to the original source, not to the frame grid.
        # reduce and the metrics are imported when asked for: a plain resample (a pipeline's
        # usual call) then starts without their imports.
        from tweenkit.operations.reduce import reduce_scene

        new, reduced = reduce_scene(new, reduction_options(job.reduce, found) if found else job.reduce,
                                    reference=scene)
        reduced.options = job.reduce
    if found:
        new, notes = like_input(scene, new, found, options=job.reduce, summary=reduced)
        summary.notes.extend(notes)
    report = None
    if job.measure or job.reduce is not None:
        from tweenkit.measurement.metrics import geometry_notes, measure
    if job.measure:
        report = measure(scene, new, shell_distance=job.shell_distance, fps=job.options.fps,
                         method=job.options.method)
        report.candidate = str(dst)
    if job.measure or job.reduce is not None:
        summary.notes.extend(geometry_notes(scene))
    extra = {"write_orient": job.write_orient, "flatten": job.flatten} \
        if dst.suffix.lower() in USD_SUFFIXES and (job.write_orient or job.flatten) else {}
    written = save(new, dst, overwrite_inputs=overwrite_inputs, **extra)
    return Resampled(scene, new, summary, repairs, reduced, report, written)


def resample_item(pair, job: ResampleJob = ResampleJob(), force: bool = False) -> ResampleResult:
    """The per-file function of a resampled tree: :func:`resample_file` of ``pair = (input,
    output)`` as its own transaction (the output lands complete as soon as this file is done,
    whatever happens to the rest of the batch). Never raises for a bad input: it becomes an
    ``"error"`` result."""

    src, dst = (Path(p) for p in pair)
    try:
        with transaction():
            done = resample_file(src, dst, job, force)
    except InputError as exc:
        return ResampleResult(str(src), str(dst), "error", " ".join(str(exc).split()))
    except TweenkitError as exc:
        text = " ".join(str(exc).split())
        return ResampleResult(str(src), str(dst), "error", text if text.startswith(str(src)) else f"{src}: {text}")
    summary, reduced = done.summary, done.reduced
    return ResampleResult(str(src), str(dst), "ok", None, len(summary.animations), len(summary.channels),
                          summary.keys_in, summary.keys_out,
                          summary.fps, summary.method,
                          [str(n) for n in list(summary.notes) + list(getattr(done.written, "notes", []))],
                          None if reduced is None else int(reduced.keys_out),
                          None if reduced is None else bool(reduced.bound_met))


@dataclass
class ResampledTree:
    """What a tree resample did: one result per input file (by input path), the output
    folder, and how the batch ran (:class:`~tweenkit.parallel.batch.BatchStats`)."""

    results: list[ResampleResult]
    output: Path
    stats: BatchStats


def _tree(request: Request, progress=None) -> ResampledTree:
    """``request``'s inputs mirrored below the folder ``request.output``: see :func:`plan_tree`
    for the output names and :class:`ResampleJob` for what is done to each file
    (:func:`resample_item`). The output folders are created before any work and the ones
    left empty (every file in them failed) are removed again. A bad file is an ``"error"``
    result and the batch goes on."""
    from tweenkit.formats import GLTF_SUFFIXES
    from tweenkit.parallel.batch import crash_message

    output = request.output
    if request.in_place:
        raise UsageError("`in_place` takes one file; for a folder, pattern or several inputs give `output` OUTDIR")
    if request.report is not None:
        raise UsageError("`report` takes one file; for a batch, `tweenkit check INPUT... --format json` "
                         "measures every file")
    if output is None:
        raise UsageError("a folder, a pattern or several inputs need `output` OUTDIR, the folder to write into")
    output = Path(output)
    if output.exists() and not output.is_dir():
        raise UsageError(f"`output` {output}: not a folder; a batch writes into a folder")
    if not output.exists() and output.suffix.lower() in GLTF_SUFFIXES + USD_SUFFIXES:
        raise UsageError(f"`output` {output}: a batch writes into a folder; give a folder name "
                         "(`suffix` picks the container)")
    job = request.options
    suffix = check_suffix(job.suffix)
    runner = request.runner()  # checks `jobs` / `scheduler` before any work
    if request.scheduler is not None:
        from tweenkit.parallel.batch import absolute_inputs

        output = Path(absolute_inputs([output])[0])
    pairs, errors = plan_tree(request.inputs, output, suffix)
    task = (progress or (lambda stage: None))("resample") if len(pairs) + len(errors) >= 2 else None
    created = _make_folders(output, [dst.parent for _, dst in pairs]) if pairs else []

    def failed(pair, exc):
        return ResampleResult(str(pair[0]), str(pair[1]), "error", crash_message(pair[0], exc))

    try:
        with runner:
            results = runner.map(partial(resample_item, job=job, force=request.loading.force),
                                 [(str(a), str(b)) for a, b in pairs], progress=task, on_error=failed)
    finally:
        for d in reversed(created):
            try:
                d.rmdir()  # only succeeds when nothing was written into it
            except OSError:
                pass
    return ResampledTree(sorted(results + errors, key=lambda r: r.input), output, runner.stats)


def _make_folders(outdir: Path, folders) -> list[Path]:
    """Create ``outdir`` and the given folders below it; return the ones created, parents first."""
    created: list[Path] = []
    for folder in sorted({Path(f) for f in folders} | {outdir}, key=lambda p: len(p.parts)):
        missing = [p for p in [folder, *folder.parents] if not p.exists()]
        for d in reversed(missing):
            try:
                d.mkdir()
            except FileExistsError:
                continue
            except OSError as exc:
                raise OutputError(f"{d}: cannot create folder: {exc.strerror or exc}") from None
            created.append(d)
    return created
