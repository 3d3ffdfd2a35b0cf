"""tweenkit.parallel.cluster: a scheduler address that never answers, or has nothing behind it, is a
ClusterError within the deadline, whatever step hangs (TCP connect, handshake, registration)."""
from __future__ import annotations

import threading
import time

import pytest
from hostile.batch_cases import SilentScheduler, closed_port

from tweenkit.parallel import batch, cluster

from helpers import require_module  # noqa: E402

require_module("distributed")


@pytest.mark.parametrize("kind", ["silent", "closed"])
def test_a_scheduler_that_never_answers_is_refused_within_the_deadline(kind):
    server = SilentScheduler() if kind == "silent" else None
    port = server.port if server else closed_port()
    before = {t.ident for t in threading.enumerate()}
    try:
        t0 = time.monotonic()
        with pytest.raises(cluster.ClusterError, match=r"did not answer within 3 s"):
            cluster.connect(f"tcp://127.0.0.1:{port}", 3.0)
        elapsed = time.monotonic() - t0
    finally:
        if server:
            server.close()
    assert elapsed < 3.0 + 1.5, elapsed
    if server:
        assert server.held, "the silent server saw the connection"
    time.sleep(0.2)
    left = [t for t in threading.enumerate() if t.ident not in before and t.is_alive()]
    assert not left, left   # the failed client's IO loop is stopped, not left running


def test_the_runner_bounds_connect_and_workers_by_one_deadline():
    assert batch.SCHEDULER_TIMEOUT <= 6.0   # with start-up and exit: a refusal within the README's 10 s
    server = SilentScheduler()
    try:
        t0 = time.monotonic()
        with pytest.raises(batch.ClusterError, match="did not answer"):
            with batch.Runner(scheduler=f"tcp://127.0.0.1:{server.port}", timeout=2.0) as r:
                r.map(len, ["a", "b"])
        assert time.monotonic() - t0 < 2.0 + 1.5
    finally:
        server.close()
