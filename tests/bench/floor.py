#!/usr/bin/env python3
"""The least any Python resampler of a GLB must do, timed by bench_perf.py as "floor":

    python floor.py INPUT.glb OUTPUT_BYTES OUTPUT.glb

start the interpreter, import numpy, read the input, parse its JSON chunk, and
write OUTPUT_BYTES bytes (tweenkit's output size) to a temporary file in the
target folder and rename it into place, as tweenkit's writer does (no fsync unless
TWEENKIT_FSYNC=1).
No resampling, no checks, no typer. A peer ratio below this floor's is out of
reach for any tool built on Python and numpy.
"""
import json
import os
import struct
import sys

import numpy as np


def main() -> None:
    src, out_size, dst = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    with open(src, "rb") as f:
        data = f.read()
    n = struct.unpack_from("<I", data, 12)[0]
    json.loads(data[20:20 + n])
    out = np.resize(np.frombuffer(data, np.uint8), out_size)   # the right number of bytes
    tmp = dst + ".tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        view = memoryview(out)
        while view:
            view = view[os.write(fd, view):]
    finally:
        os.close(fd)
    os.replace(tmp, dst)


if __name__ == "__main__":
    main()
