"""Connecting to a Dask scheduler within a deadline: an address that never answers is an error in seconds.

``distributed.Client(address, timeout=T)`` bounds only the TCP connect: after
it, the comm handshake (``distributed.comm.core.connect`` reads the peer's
handshake with no timeout) waits forever on a server that accepts and never
speaks (``nc -lk 8799``). :func:`connect` bounds the *whole* start, TCP
connect, handshake and client registration, by one wall-clock deadline run
on the client's own event loop (``distributed.utils.sync``'s
``callback_timeout``, which cancels the start when it expires), sets
``distributed.comm.timeouts.connect`` to the same deadline, and then waits
for a first worker with what is left of it. A client that failed to start is
closed, so nothing is left running and nothing is printed at exit.
"""
from __future__ import annotations

import time

from tweenkit.errors import MissingDependencyError, TweenkitError

#: The pip command that installs the Dask backend.
DASK_INSTALL = "pip install 'tweenkit[dask]'"
#: Seconds the connect itself always gets, however long importing ``distributed`` took.
MIN_CONNECT = 2.0
#: Seconds a failed client gets to close.
CLOSE_TIMEOUT = 1.0


class ClusterError(TweenkitError):
    """The Dask cluster cannot take the work: unreachable, no workers, or workers without tweenkit."""


def connect(address: str, timeout: float):
    """A ``distributed.Client`` on ``address`` with at least one worker, within ``timeout`` seconds
    in all (wall clock, importing ``distributed`` included, which is slow); else :class:`ClusterError`
    saying which step failed. The connect gets at least :data:`MIN_CONNECT` s whatever the import cost."""
    deadline = time.monotonic() + timeout
    try:
        import dask
        from distributed import Client
    except ImportError as exc:
        raise MissingDependencyError(
            f"`scheduler` needs the 'distributed' package ({exc}): {DASK_INSTALL}") from None

    left = max(MIN_CONNECT, deadline - time.monotonic())

    class BoundedClient(Client):
        """A Client whose start (connect, handshake, registration) is cancelled at the deadline."""

        def start(self, **kwargs):
            try:
                return super().start(callback_timeout=left, **kwargs)
            except BaseException:
                _close(self)
                raise

    try:
        with dask.config.set({"distributed.comm.timeouts.connect": left}):
            client = BoundedClient(address, timeout=left, set_as_default=False)
    except (OSError, TimeoutError) as exc:   # asyncio.TimeoutError is TimeoutError (3.11)
        why = "" if isinstance(exc, TimeoutError) else f": {' '.join(str(exc).split()) or type(exc).__name__}"
        raise ClusterError(f"the Dask scheduler at {address} did not answer within {timeout:g} s "
                           f"(nothing listening there, or not a Dask scheduler){why}") from None
    try:
        try:
            client.wait_for_workers(1, timeout=max(0.1, deadline - time.monotonic()))
        except (OSError, TimeoutError):
            raise ClusterError(f"the Dask scheduler at {address} has no workers "
                               f"(waited until {timeout:g} s had passed)") from None
    except BaseException:
        _close(client)
        raise
    return client


def _close(client) -> None:
    try:
        client.close(timeout=CLOSE_TIMEOUT)
    except Exception:  # noqa: BLE001  (it never started: closing is best effort)
        pass
