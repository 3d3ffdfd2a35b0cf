"""Choice types and options shared by the commands, and the request a command makes of its pipeline."""
from __future__ import annotations

from enum import Enum


class Method(str, Enum):
    auto = "auto"
    slerp = "slerp"
    lerp = "lerp"
    euler = "euler"


class Order(str, Enum):
    XYZ = "XYZ"
    XZY = "XZY"
    YXZ = "YXZ"
    YZX = "YZX"
    ZXY = "ZXY"
    ZYX = "ZYX"


class Format(str, Enum):
    text = "text"
    json = "json"


class ReportFormat(str, Enum):
    text = "text"
    json = "json"
    csv = "csv"
    markdown = "markdown"


class CheckFormat(str, Enum):
    text = "text"
    json = "json"
    junit = "junit"
    sarif = "sarif"
    github = "github"


def uri_root_option():
    """``--uri-root DIR``: the request's ``loading.uri_root`` (:class:`tweenkit.pipelines.request.Loading`)."""
    import typer

    return typer.Option(None, "--uri-root", metavar="DIR", show_default=False,
                        help="Trust this tree: a glTF's buffer and image URIs may resolve anywhere inside DIR "
                             "(absolute paths and ../ included). Default: only the glTF's own folder.")


def quiet_option():
    import typer

    from .render import set_quiet

    return typer.Option(False, "-q", "--quiet", callback=set_quiet,
                        help="Only errors on stderr: no progress, summaries, notes or warnings.")


def verbose_option(what: str):
    import typer

    return typer.Option(False, "--verbose", help=f"Also show {what}.")


def force_option():
    import typer

    return typer.Option(False, "--force",
                        help="Also unflip rotation keys into their predecessor's hemisphere (the same rotations). "
                             "Spec errors with one repair (non-unit keys, missing min/max, byteStride) are "
                             "repaired without it.")


def max_samples_option():
    """``--max-samples N``, shared by every command that samples curves (see :mod:`tweenkit.budget`)."""
    import typer

    return typer.Option(None, "--max-samples", metavar="N", show_default=False,
                        help="Refuse work of more than N samples (default 100000000, or TWEENKIT_MAX_SAMPLES; "
                             "work held in memory at once gets N/4). Raise it for very long clips.")


def request(inputs, options, *, force: bool = False, uri_root=None, max_samples=None, **outputs):
    """The :class:`tweenkit.pipelines.request.Request` of a command: its inputs, the options of
    its pipeline, the loading flags (``--force``, ``--uri-root``, ``--max-samples``) and its
    outputs (``output``, ``in_place``, ``report``, ``html``, ``plot_dir``, ``plot_top``, ``jobs``,
    ``scheduler``). Pages name the options by their flags."""
    from tweenkit.pipelines.request import Loading, Request

    from .flags import as_flags

    loading = Loading(force=force, uri_root=None if uri_root is None else str(uri_root), max_samples=max_samples)
    return Request(tuple(inputs), options, loading=loading, wording=as_flags, **outputs)


def run(request, quiet: bool = False):
    """``(result, bars)``: ``request`` run by its pipeline (:func:`tweenkit.pipelines.request.run`)
    with progress bars on stderr (:mod:`.progress`)."""
    from tweenkit.pipelines.request import run as run_request

    from .progress import progress_bars

    with progress_bars(quiet) as bars:
        return run_request(request, bars.task), bars
