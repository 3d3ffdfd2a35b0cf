"""One request shape for every pipeline, as glTF-Transform's ``Session`` is one for every command.

A :class:`Request` says what one run of a pipeline works on and where its results go:

* ``inputs``: the files (or, for the batch pipelines, folders and glob patterns);
* ``options``: the pipeline's own knobs, whose type picks the pipeline
  (:data:`PIPELINES`: ``ResampleJob`` resamples, ``ReduceOptions`` reduces,
  ``CheckOptions`` checks, ``CompareOptions`` compares, ``GimbalOptions`` finds gimbal
  lock, ``ConvertOptions`` converts);
* the outputs: ``output`` (a file, or the folder of a batch resample), ``in_place``
  (the output may be the input), the side outputs ``report`` (JSON), ``html`` (a page),
  ``plot_dir`` (a folder of PNGs) and ``plot_top`` (the plots on a page, by default
  :data:`tweenkit.report.ranking.DEFAULT_PLOT_TOP`);
* ``loading`` (:class:`Loading`): how every input is read, the same for every pipeline:
  ``force``, ``uri_root`` and the work budget ``max_samples``;
* where a batch runs: ``jobs`` local worker processes, or a Dask ``scheduler``;
* ``wording``: how a page this request writes names the options (the CLI passes its
  flags); the results' own messages keep the library's names.

:func:`run` validates the request (:meth:`Request.validated`: every output checked
against every input and against each other by the output guard, before any work),
applies its loading policy and calls the pipeline's ``run(request, progress)``.
``progress(stage)`` is a progress callback factory (``"check"``, ``"plots"``,
``"gimbal"``, ``"resample"``), or None.

Names are the library's: a message names a field in backticks (`` `in_place` ``,
`` `plot_top` ``), which the CLI shows as its flag.
"""
from __future__ import annotations

import os
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from importlib import import_module
from pathlib import Path
from typing import Any, Callable

from tweenkit.errors import UsageError
from tweenkit.report.ranking import DEFAULT_PLOT_TOP

#: Options class name -> the module of :mod:`tweenkit.pipelines` whose ``run`` takes it
#: (by name, so a request imports only the pipeline it runs).
PIPELINES = {
    "ResampleJob": "resample",
    "ReduceOptions": "reduce",
    "CheckOptions": "check",
    "CompareOptions": "compare",
    "GimbalOptions": "gimbal",
    "ConvertOptions": "convert",
}

@dataclass(frozen=True)
class Loading:
    """How a pipeline reads its inputs (one policy for every pipeline).

    force: repair what has one repair and also unflip rotation keys into their
    predecessor's hemisphere (:func:`tweenkit.pipelines.inputs.load_checked`).
    uri_root: a folder a glTF's buffer and image URIs may resolve anywhere inside;
    None: ``$TWEENKIT_URI_ROOT``, else only each glTF's own folder
    (:mod:`tweenkit.io.files.resources`).
    max_samples: the work budget, samples (:mod:`tweenkit.budget`); None: its default
    or ``$TWEENKIT_MAX_SAMPLES``.
    """

    force: bool = False
    uri_root: str | None = None
    max_samples: int | None = None

    def validated(self) -> "Loading":
        from tweenkit.budget import positive_count

        root = self.uri_root
        if root is not None:
            if not Path(root).is_dir():
                raise UsageError(f"`uri_root` {root}: not a folder")
            root = os.path.realpath(root)
        samples = None if self.max_samples is None else positive_count(self.max_samples)
        return replace(self, force=bool(self.force), uri_root=root, max_samples=samples)

    @contextmanager
    def applied(self):
        """The budget and the trusted tree for the work inside: the budget as a context
        variable (passed on to worker processes by :mod:`tweenkit.parallel.batch`), the tree
        as ``$TWEENKIT_URI_ROOT`` (which every reader and local worker takes), each as it
        was again afterwards."""
        from tweenkit.budget import limit
        from tweenkit.io.files.resources import URI_ROOT_ENV

        saved = os.environ.get(URI_ROOT_ENV)
        if self.uri_root is not None:
            os.environ[URI_ROOT_ENV] = self.uri_root
        try:
            with limit(self.max_samples):
                yield self
        finally:
            if saved is None:
                os.environ.pop(URI_ROOT_ENV, None)
            else:
                os.environ[URI_ROOT_ENV] = saved


@dataclass(frozen=True)
class Request:
    """One run of one pipeline (see the module docstring for each field)."""

    inputs: tuple
    options: Any
    output: Path | None = None
    in_place: bool = False
    report: Path | None = None
    html: Path | None = None
    plot_dir: Path | None = None
    plot_top: int = DEFAULT_PLOT_TOP
    loading: Loading = field(default_factory=Loading)
    jobs: int | None = None
    scheduler: str | None = None
    wording: Callable[[str], str] | None = None

    @property
    def pipeline(self) -> str:
        """The name of the pipeline the options pick (:data:`PIPELINES`)."""
        name = PIPELINES.get(type(self.options).__name__)
        if name is None:
            raise UsageError(f"Expected the options of a pipeline ({', '.join(PIPELINES)}), "
                             f"got {type(self.options).__name__}")
        return name

    @property
    def input(self) -> Path:
        """The one input of a single-file pipeline."""
        return Path(self.inputs[0])

    def validated(self) -> "Request":
        """The request as run: options and loading validated, ``plot_top`` a count, the
        inputs of a cluster run made absolute (its workers do not share our folder), and
        the ``html`` page's folder there and plots drawable (:meth:`check_pages`). Each
        pipeline then runs :meth:`guard` over its outputs once it knows its input files,
        still before the work."""
        from tweenkit.values import count

        if not self.inputs:
            raise UsageError("Expected at least one input, got none")
        options = self.options.validated()
        inputs = tuple(self.inputs)
        if self.scheduler is not None:
            from tweenkit.parallel.batch import absolute_inputs

            inputs = tuple(absolute_inputs(inputs))
        done = replace(self, inputs=inputs, options=options, loading=self.loading.validated(),
                       plot_top=count(self.plot_top, "`plot_top`"))
        done.check_pages()
        return done

    def check_pages(self) -> None:
        """The ``html`` page can be written and drawn (before the work)."""
        html = self.html
        if html is None:
            return
        from tweenkit.extras import require

        require("plots", "`html`")
        folder = html.parent if str(html.parent) else Path(".")
        if html.is_dir():
            raise UsageError(f"`html` {html}: is a folder; give a file name")
        if not folder.is_dir():
            raise UsageError(f"`html` {html}: folder {folder} does not exist")

    def guard(self, *outputs, sources=()) -> None:
        """The output guard over ``outputs`` and the side outputs, now, before the work:
        none may name one of the input files ``sources`` (a batch's files once expanded;
        by default the inputs that are files; with ``in_place``, the input may be replaced)
        or another output."""
        from tweenkit.io.files.atomic import guard_targets

        files = sources or [p for p in map(Path, self.inputs) if p.is_file()]
        guard_targets([*outputs, self.report, self.html], sources=files,
                      replace=[self.input] if self.in_place else None)

    def target(self) -> Path:
        """The file a single-file pipeline writes: ``output``, or the input with ``in_place``.
        UsageError for a missing or conflicting choice, an unknown output type, and an output
        that would replace the input without ``in_place`` (this says which flag to change; a
        side output over an input or over another output is the guard's, :meth:`guard`)."""
        from tweenkit.io import output_format

        source, output = self.input, self.output
        if self.in_place and output is not None and Path(output).resolve() != source.resolve():
            raise UsageError("`in_place` and `output` name different files; give one of them")
        if output is None and not self.in_place:
            raise UsageError("give `output` OUTPUT, or `in_place` to replace the input")
        target = source if self.in_place else Path(output)
        output_format(target)
        if not self.in_place and target.resolve() == source.resolve():
            raise UsageError(f"{target}: refusing to overwrite the input; use `in_place`")
        return target

    def runner(self):
        """The batch runner of this request (:class:`tweenkit.parallel.batch.Runner`)."""
        from tweenkit.parallel.batch import Runner

        return Runner(self.jobs, self.scheduler)


def run(request: Request, progress: Callable | None = None):
    """Run ``request`` on the pipeline its options pick; returns that pipeline's result."""
    module = import_module(f"tweenkit.pipelines.{request.pipeline}")
    request = request.validated()
    with request.loading.applied():
        return module.run(request, progress)


__all__ = ["Loading", "PIPELINES", "Request", "run"]
