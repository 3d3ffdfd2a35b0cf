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
