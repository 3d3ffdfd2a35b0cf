"""Binary USD layers are read first in a child process under a memory and time bound.

USD's crate reader (``.usdc``, and the crate members of a ``.usdz``) trusts the sizes and
counts written in the file: one changed byte of an 888-byte crate made usd-core allocate
6.4 GB, another 23.5 GB, a third aborts the process (SIGABRT) with no message at all. No
Python ``try`` can catch either, and a pipeline should not have to set a ``ulimit`` to stay
alive. So before tweenkit's own process opens a binary layer, :func:`preflight`:

1. checks the crate's bootstrap and table of contents against the file's size
   (:func:`crate_problem`: every section must lie inside the file; cheap, no pxr);
2. opens the layer in a child process (``python -I``, only pxr imported) whose address space
   may grow by at most :func:`memory_budget` bytes past what importing pxr took, and which
   must finish within :func:`time_budget` seconds. The child composes the stage the layer
   roots (so the layers it sublayers, references, pays-load and clips are read too) and reads
   every field and time sample of every layer it used, which is everything the parent's
   read can decode later. A child that dies, runs out of its memory or time, or reports a
   USD error makes one :class:`~tweenkit.errors.InputError` naming the file.

Bounds, per guarded layer: memory ``BASE_MEMORY + MEMORY_PER_BYTE × (file size)``, i.e.
512 MiB plus 64 bytes per byte of file (a 32 MB crate gets 2.5 GiB); time
``BASE_SECONDS + SECONDS_PER_MB × (file size in MB)``. The environment variable
:data:`MEMORY_ENV` replaces the memory bound (MiB) for files that legitimately expand more.

Cost: one child per binary root (or binary dependency of a text root) per process, ~0.3 s to
start (importing pxr) plus the time to read the layer once more.

Text layers (``.usda``) get no child: the text parser allocates in proportion to the text it
has read. But it recurses on nesting, and usd-core bounds no depth: 20,000 nested ``def``
blocks crash it (SIGSEGV), and a value in 200,000 parentheses ran for 20 minutes and took
the machine's memory. So :func:`text_problem` measures the deepest nesting of ``(``, ``[``
and ``{`` outside strings, asset paths and comments first (one numpy pass) and refuses a
layer nested deeper than :data:`MAX_TEXT_DEPTH`, which no exporter writes.
"""
from __future__ import annotations

import os
import re
import signal
import struct
import subprocess
import sys
from pathlib import Path

from tweenkit.errors import InputError

#: First bytes of a crate file and of a zip archive (a .usdz).
CRATE_MAGIC = b"PXR-USDC"
ZIP_MAGIC = b"PK\x03\x04"
#: Memory a guarded read may take past the child's start-up, plus per byte of file.
BASE_MEMORY = 512 << 20
MEMORY_PER_BYTE = 64
#: Environment variable replacing the memory bound, in MiB.
MEMORY_ENV = "TWEENKIT_USD_LAYER_MEMORY"
#: Wall-clock bound of a guarded read: seconds, plus seconds per MB of file.
BASE_SECONDS = 30.0
SECONDS_PER_MB = 2.0
#: A crate's table of contents holds a handful of sections (TOKENS, STRINGS, FIELDS,
#: FIELDSETS, PATHS, SPECS); more than this is not a crate usd-core wrote.
MAX_CRATE_SECTIONS = 64
#: Exit codes of the child (anything else, or a signal, is a crash).
_OK, _USD_ERROR, _NO_LAYER, _OUT_OF_MEMORY = 0, 3, 4, 9

#: Deepest nesting of (, [ and { a text layer may have (prims, dictionaries, arrays, metadata).
MAX_TEXT_DEPTH = 4096
#: What the nesting scan skips: strings (triple-quoted too), asset paths, comments.
_NOT_SYNTAX = re.compile(rb'"""(?:[^"\\]|\\.|"(?!""))*"""'
                         rb"|'''(?:[^'\\]|\\.|'(?!''))*'''"
                         rb'|"(?:[^"\\\n]|\\.)*"'
                         rb"|'(?:[^'\\\n]|\\.)*'"
                         rb"|@@@.*?@@@|@[^@\n]*@|#[^\n]*", re.S)

#: Layers already read by a child in this process: (real path, size, mtime_ns).
_guarded: set = set()


def binary_kind(path) -> str | None:
    """``"crate"`` or ``"usdz"`` when the file starts like one, else None (text, or unreadable:
    the regular reader reports that)."""
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError:
        return None
    if head.startswith(CRATE_MAGIC):
        return "crate"
    if head.startswith(ZIP_MAGIC):
        return "usdz"
    return None


def text_problem(data: bytes) -> str | None:
    """Why the text layer ``data`` is refused, or None: nesting of ``(``, ``[``, ``{`` deeper
    than :data:`MAX_TEXT_DEPTH` outside strings, asset paths and comments (with the line)."""
    import numpy as np

    if data.count(b"(") + data.count(b"[") + data.count(b"{") <= MAX_TEXT_DEPTH:
        return None   # cannot nest that deep: the common case costs three counts
    code = np.frombuffer(_NOT_SYNTAX.sub(lambda m: b" " * len(m.group(0)), data), dtype=np.uint8)
    step = np.zeros(256, np.int8)
    step[list(b"([{")], step[list(b")]}")] = 1, -1
    steps = step[code]
    where = np.flatnonzero(steps)
    depth = np.cumsum(steps[where], dtype=np.int64)
    deepest = int(depth.max(initial=0))
    if deepest <= MAX_TEXT_DEPTH:
        return None
    at = int(where[np.argmax(depth > MAX_TEXT_DEPTH)])
    line = data.count(b"\n", 0, at) + 1
    return (f"line {line}: brackets nest {deepest:,} deep, more than {MAX_TEXT_DEPTH:,} "
            "(USD's text parser recurses on nesting and crashes on such a file)")


def crate_problem(f, size: int) -> str | None:
    """Why the crate file open as ``f`` (``size`` bytes) cannot be a crate; None when its
    table of contents fits. Reads the header and the table only.

    The bootstrap is 88 bytes: magic (8), version (8), the table of contents' offset (int64),
    reserved. The table is a section count (uint64), then per section a 16-byte name and the
    section's start and size (int64). Every section must start inside the file. A size past
    its end is left to the bounded read: usd-core reads such a file (it uses the size only to
    advise the kernel, and says so), and a size that does make it allocate is stopped there."""
    f.seek(0)
    head = f.read(88)
    if len(head) < 88:
        return f"is {size} bytes, shorter than a crate's 88-byte header"
    (toc,) = struct.unpack_from("<q", head, 16)
    if not 88 <= toc <= size - 8:
        return f"its table of contents is at offset {toc}, outside the file's {size} bytes"
    f.seek(toc)
    (count,) = struct.unpack("<Q", f.read(8))
    if count > MAX_CRATE_SECTIONS or toc + 8 + 32 * count > size:
        return f"its table of contents declares {count} sections, more than the file holds"
    table = f.read(32 * count)
    for k in range(count):
        name, start, length = struct.unpack_from("<16sqq", table, 32 * k)
        label = name.split(b"\0", 1)[0].decode("ascii", "replace")
        if not 88 <= start < size:
            return f"its section {label!r} starts at offset {start}, outside the file's {size} bytes"
    return None


def memory_budget(size: int) -> int:
    """Bytes a guarded read of a ``size``-byte file may allocate (see the module docstring)."""
    given = os.environ.get(MEMORY_ENV, "").strip()
    if given:
        try:
            return max(int(float(given) * (1 << 20)), 64 << 20)
        except ValueError:
            pass  # a malformed setting falls back to the default bound
    return BASE_MEMORY + MEMORY_PER_BYTE * size


def time_budget(size: int) -> float:
    """Seconds a guarded read of a ``size``-byte file may take."""
    return BASE_SECONDS + SECONDS_PER_MB * size / 1e6


# The child imports pxr only (no tweenkit, no numpy), sets its own address-space limit once
# the import is done (pxr's libraries and thread pools are ~1 GB of address space, which a
# limit set before exec would have to guess), and reads everything the parent could decode.
_CHILD = r"""
import os, resource, sys
os.dup2(os.open(os.devnull, os.O_WRONLY), 2)   # USD's own messages: the parent speaks
from pxr import Sdf, Tf, Usd
path, budget = sys.argv[1], int(sys.argv[2])
with open("/proc/self/status") as f:
    vm = next((int(l.split()[1]) * 1024 for l in f if l.startswith("VmSize:")), 0)
if vm:
    resource.setrlimit(resource.RLIMIT_AS, (vm + budget, vm + budget))
def read_layer(layer):
    def visit(p):
        spec = layer.GetObjectAtPath(p)
        if spec is None:
            return
        for key in spec.ListInfoKeys():
            try:
                spec.GetInfo(key)
            except TypeError:   # read in C++; only the Python value has no converter (subLayerOffsets)
                pass
        if p.IsPropertyPath():
            for t in layer.ListTimeSamplesForPath(p):
                layer.QueryTimeSample(p, t)
    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
try:
    stage = Usd.Stage.Open(path, Usd.Stage.LoadAll)
    if stage is None:
        os._exit(4)
    layers = {l.identifier: l for l in stage.GetUsedLayers()}
    for prim in stage.TraverseAll():
        clips = Usd.ClipsAPI(prim)
        for name in (clips.GetClipSets() or []) if prim.HasMetadata("clips") else []:
            for asset in clips.ComputeClipAssetPaths(name):
                layer = Sdf.Layer.FindOrOpen(asset.resolvedPath) if asset.resolvedPath else None
                if layer is not None:
                    layers.setdefault(layer.identifier, layer)
    for layer in layers.values():
        read_layer(layer)
except MemoryError:
    os._exit(9)
except Tf.ErrorException as exc:
    sys.stdout.write(str(exc)[:20000])
    sys.stdout.flush()
    os._exit(9 if "bad_alloc" in str(exc) else 3)
os._exit(0)
"""


def preflight(path, file=None) -> None:
    """Refuse ``path`` (InputError naming ``file``, default ``path``) when it is a binary USD
    layer that cannot be read within its bounds; a text layer returns at once, and so does a
    layer already guarded in this process (same size and modification time)."""
    kind = binary_kind(path)
    file = path if file is None else file
    if kind is None:
        _check_text(path, file)
        return
    try:
        st = os.stat(path)
        key = (os.path.realpath(path), st.st_size, st.st_mtime_ns)
    except OSError:
        return  # the regular reader reports it
    if key in _guarded:
        return
    label = f"layer {path}" if str(path) != str(file) else "it"
    if kind == "crate":
        with open(path, "rb") as f:
            problem = crate_problem(f, st.st_size)
        if problem:
            raise InputError(file, "", f"not a readable USD crate file: {problem}" if label == "it"
                             else f"{label} is not a readable USD crate file: {problem}")
    _run_child(path, file, st.st_size, label)
    _guarded.add(key)


def _check_text(path, file) -> None:
    """:func:`text_problem` on a text layer (once per process, as a child reads a binary one);
    an InputError naming ``file`` when it is refused."""
    try:
        st = os.stat(path)
        key = (os.path.realpath(path), st.st_size, st.st_mtime_ns)
        if key in _guarded:
            return
        with open(path, "rb") as f:
            data = f.read()
    except OSError:
        return  # the regular reader reports it
    problem = text_problem(data)
    if problem:
        label = "" if str(path) == str(file) else f"layer {path}: "
        raise InputError(file, "", f"{label}not read as USD text: {problem}")
    _guarded.add(key)


def _run_child(path, file, size: int, label: str) -> None:
    budget = memory_budget(size)
    limit = time_budget(size)
    env = dict(os.environ, PXR_WORK_THREAD_LIMIT="1", MALLOC_ARENA_MAX="1", TF_FATAL_VERIFY="0")
    mib = f"{budget / (1 << 20):.0f} MiB"
    try:
        proc = subprocess.run([sys.executable, "-I", "-c", _CHILD, str(path), str(budget)],
                              stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, env=env, timeout=limit, check=False)
    except subprocess.TimeoutExpired:
        raise InputError(file, "", f"USD could not read {label} within {limit:.0f} s (a binary layer is "
                         "read first under a time and memory bound; the file may be crafted)") from None
    if proc.returncode == _OK:
        return
    if proc.returncode == _NO_LAYER:
        return  # not a layer USD opens: the regular reader says why, in its own words
    if proc.returncode == _USD_ERROR:
        from tweenkit.io.usd.stage import tf_message  # the one place USD errors become a line

        where, msg = tf_message(RuntimeError(proc.stdout.decode("utf-8", "replace")))
        raise InputError(file, where, f"not a readable USD layer: {msg}" if label == "it"
                         else f"{label} is not a readable USD layer: {msg}")
    if proc.returncode == _OUT_OF_MEMORY:
        raise InputError(file, "", f"USD cannot read {label}: reading it needs more than {mib} of memory "
                         f"(the bound for a {size}-byte file); the file is corrupt or crafted, or "
                         f"{MEMORY_ENV}=MiB raises the bound")
    raise InputError(file, "", f"USD cannot read {label}: its reader crashed ({_death(proc.returncode)}); "
                     "the file is corrupt or crafted")


def _death(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"
