"""Process-level allocator settings for the ``tweenkit`` command (never for the library).

glibc's malloc serves large blocks with ``mmap`` and returns them on ``free``,
and it trims freed memory at the top of the heap. Its dynamic threshold
adapts, but the measurement code allocates many same-sized temporaries of
up to tens of megabytes, chunk after chunk, and every new block is then fresh
pages: page faults and system time on every chunk. Blocks up to
:data:`MMAP_THRESHOLD` kept on the heap and up to :data:`TRIM_THRESHOLD` of freed
memory kept for reuse serve them from memory already faulted in, for a little
more peak memory.

With threads (:mod:`tweenkit.parallel.threads`) glibc gives each thread an
arena of its own, each keeping freed memory of its own. One arena for the
process shares the freed blocks, so the peak is lower in the same time (the
threads' allocations are large and few, so they rarely wait on its lock).
The measured figures are in tests/bench/README.md.

The settings are the environment variables ``MALLOC_MMAP_THRESHOLD_``,
``MALLOC_TRIM_THRESHOLD_`` and ``MALLOC_ARENA_MAX``, set with ``mallopt``
because the environment is read before Python starts. Variables the user set win. Other C libraries
(musl, macOS, Windows) are left alone.
"""
from __future__ import annotations

import os
import sys

#: Blocks below this come from the heap (glibc's largest allowed threshold on 64-bit).
MMAP_THRESHOLD = 32 << 20
#: Freed memory at the top of the heap kept for reuse before it is returned.
TRIM_THRESHOLD = 256 << 20

#: malloc arenas: one, shared by the measurement's threads (:mod:`tweenkit.parallel.threads`).
ARENA_MAX = 1

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD, _M_ARENA_MAX = -1, -3, -8


def tune_malloc() -> bool:
    """Apply the settings; True when glibc took them. Never raises."""
    if not sys.platform.startswith("linux") or os.environ.get("TWEENKIT_MALLOC", "") == "0":
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None)
        if not hasattr(libc, "mallopt") or not hasattr(libc, "gnu_get_libc_version"):
            return False
        done = True
        if "MALLOC_MMAP_THRESHOLD_" not in os.environ:
            done &= libc.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
        if "MALLOC_TRIM_THRESHOLD_" not in os.environ:
            done &= libc.mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
        if "MALLOC_ARENA_MAX" not in os.environ:
            done &= libc.mallopt(_M_ARENA_MAX, ARENA_MAX) == 1
        return bool(done)
    except (OSError, AttributeError, TypeError, ValueError):
        return False
