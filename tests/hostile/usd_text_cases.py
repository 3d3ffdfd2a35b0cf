"""USD text layers nested deeper than usd-core's parser survives: refused before pxr parses them.

20,000 nested ``def`` blocks crash usd-core's text parser (SIGSEGV, no message), and a value in
200,000 parentheses ran for 20 minutes and took the machine's memory (the parser recurses on
nesting). ``tweenkit.io.usd.guard.text_problem`` measures the nesting first.
"""
from __future__ import annotations

from pathlib import Path

from hostile.cases import Case

ANIMATED = ('    float3 xformOp:rotateXYZ.timeSamples = { 0: (0, 0, 0), 24: (0, 90, 0) }\n'
            '    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]\n')


def nested_defs(depth: int) -> bytes:
    """A chain of ``depth`` Xforms, each inside the last, the innermost animated."""
    head = b"".join(b'def Xform "p%d"\n{\n' % i for i in range(depth))
    return b'#usda 1.0\n(\n    timeCodesPerSecond = 24\n)\n' + head + ANIMATED.encode() + b"}\n" * depth


def deep_value(depth: int) -> bytes:
    return (b'#usda 1.0\n(\n    timeCodesPerSecond = 24\n)\ndef Xform "a" (\n    customData = {\n'
            b'        double v = ' + b"(" * depth + b"1" + b")" * depth + b"\n    }\n)\n{\n"
            + ANIMATED.encode() + b"}\n")


def _write(name: str, data: bytes, args):
    def build(folder: Path):
        (folder / name).write_bytes(data)
        return args
    return build


def _sublayered(folder: Path):
    (folder / "deep.usda").write_bytes(nested_defs(20_000))
    (folder / "root.usda").write_text('#usda 1.0\n(\n    subLayers = [@./deep.usda@]\n)\n')
    return ["check", "root.usda"]


CASES = [
    Case("usda 20,000 nested defs: inspect", _write("deep.usda", nested_defs(20_000), ["inspect", "deep.usda"]), 2,
         says="brackets nest 20,00"),
    Case("usda 20,000 nested defs: resample", _write("deep.usda", nested_defs(20_000),
                                                     ["resample", "deep.usda", "-o", "o.usda", "--fps", "10"]), 2,
         says="deep.usda"),
    Case("usda value in 200,000 parentheses: gimbal", _write("v.usda", deep_value(200_000), ["gimbal", "v.usda"]), 2,
         says="brackets nest 200,00"),
    Case("usda 20,000 nested defs as a sublayer: check", _sublayered, 2, says="layer"),
    Case("usda 200 nested defs still read: inspect", _write("ok.usda", nested_defs(200), ["inspect", "ok.usda"]), 0),
]
