"""Choice types shared by the commands."""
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


def output_target(input, output, in_place: bool):
    """The file a single-file command writes: ``-o OUTPUT``, or the input with ``--in-place``.

    Usage errors for a missing or conflicting choice, an unknown output type, and an
    output that would replace the input without ``--in-place``.
    """
    from tweenkit import UsageError
    from tweenkit.io import output_format

    if in_place and output is not None and output.resolve() != input.resolve():
        raise UsageError("--in-place and -o name different files; give one of them")
    if output is None and not in_place:
        raise UsageError("give -o OUTPUT, or --in-place to replace the input")
    target = input if in_place else output
    output_format(target)
    if not in_place and target.resolve() == input.resolve():
        raise UsageError(f"{target}: refusing to overwrite the input; use --in-place")
    return target


def uri_root_option():
    """``--uri-root DIR``: sets ``$TWEENKIT_URI_ROOT`` for this run (``main`` restores it), which
    the reader and the local worker processes of a batch take (:mod:`tweenkit.io.files.resources`)."""
    import typer

    return typer.Option(None, "--uri-root", metavar="DIR", show_default=False, callback=_set_uri_root,
                        help="Trust this tree: a glTF's buffer and image URIs may resolve anywhere inside DIR "
                             "(absolute paths and ../ included). Default: only the glTF's own folder.")


def _set_uri_root(value):
    if value is None:
        return value
    import os
    from pathlib import Path

    from tweenkit import UsageError
    from tweenkit.io.files.resources import URI_ROOT_ENV

    if not Path(value).is_dir():
        raise UsageError(f"--uri-root {value}: not a folder")
    os.environ[URI_ROOT_ENV] = os.path.realpath(value)
    return value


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


def sample_budget(max_samples):
    """The context in which a command works: ``--max-samples`` (validated), or the default/env limit."""
    from tweenkit.budget import limit

    return limit(max_samples)
